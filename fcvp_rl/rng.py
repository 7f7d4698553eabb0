"""A seeded random stream of its own, for samplers that must not touch the global RNG."""

from __future__ import annotations

import torch


class LazyGenerator:
    """A ``torch.Generator`` seeded with ``seed``, made on the device it is first asked
    for (torch samples only from a generator on the tensor's own device) and made again,
    from the seed, when the device changes.

    Args:
        seed: the stream's seed.

    Examples:
        >>> a, b = LazyGenerator(3), LazyGenerator(3)
        >>> cpu = torch.device("cpu")
        >>> torch.equal(torch.rand(2, generator=a.on(cpu)), torch.rand(2, generator=b.on(cpu)))
        True
    """

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)
        self._generator: torch.Generator | None = None

    def on(self, device: torch.device) -> torch.Generator:
        """The stream on ``device``."""
        if self._generator is None or self._generator.device != device:
            self._generator = torch.Generator(device).manual_seed(self.seed)
        return self._generator


__all__ = ["LazyGenerator"]
