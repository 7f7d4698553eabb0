"""The core every layer reads: the regions and bodies (``layout``), the paper's numbers
(``paper``), the metrics and their intervals (``stats``), checkpoints (``checkpoint``) and
random streams (``rng``). It imports nothing else of the package; ``layout``, ``paper`` and
``stats`` import no torch, so reporting may read them."""
