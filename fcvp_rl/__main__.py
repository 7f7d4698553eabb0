"""``python -m fcvp_rl``: the same as the ``fcvp-rl`` command."""

import sys

from fcvp_rl.cli import main

if __name__ == "__main__":
    sys.exit(main())
