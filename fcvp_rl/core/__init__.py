"""The core every layer reads: the regions and bodies (``layout``), the paper's numbers
(``paper``), the metrics and their intervals (``stats``), checkpoints (``checkpoint``),
random streams (``rng``) and a built-in method's options, read from its packaged yaml
(``options``). It imports nothing else of the package; ``layout``, ``paper`` and ``stats``
import no torch, so reporting may read them."""
