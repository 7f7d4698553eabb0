"""Seeded random streams of their own, for samplers that must not touch the global RNG, and
the uniform actions drawn from them: :func:`uniform_actions` on the action box and
:func:`mix_uniform`, the mixture the force model's data is collected with (``fcvp-rl
collect``), Vision with Random Actions acts with and FCVP draws its candidates from.
"""

from __future__ import annotations

from collections.abc import Sequence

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


def uniform_actions(
    shape: Sequence[int], generator: torch.Generator, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Actions uniform on ``[-1, 1]^D``, drawn on the generator's device.

    Args:
        shape: ``(*B, D)``.
        generator: the draws' stream (its device is where they are made).
        dtype: their floating type.

    Examples:
        >>> a = uniform_actions((1000, 6), torch.Generator().manual_seed(0))
        >>> a.shape, bool(a.abs().max() <= 1), abs(float(a.mean())) < 0.05
        (torch.Size([1000, 6]), True, True)
    """
    u = torch.rand(tuple(shape), generator=generator, device=generator.device, dtype=dtype)
    return u.mul_(2).sub_(1)


def mix_uniform(
    action: torch.Tensor, p: float, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Replaces each action, with probability ``p``, by a uniform one from ``[-1, 1]^D``.

    The uniform actions are drawn first, then the replacement flags, both on the
    generator's device in ``action``'s dtype, both whatever ``p`` (so the stream does not
    depend on it); the results are moved to ``action``'s device.

    Args:
        action: ``(*B, D)`` the policy's actions.
        p: replacement probability.
        generator: the draws' stream.

    Returns:
        ``(mixed (*B, D), uniform (*B,) bool)``: the actions, and which were replaced.

    Examples:
        >>> g = torch.Generator().manual_seed(0)
        >>> a, u = mix_uniform(torch.zeros(1000, 6), 0.1, g)
        >>> bool((a[~u] == 0).all()), bool(a[u].abs().max() <= 1), round(float(u.float().mean()), 1)
        (True, True, 0.1)
    """
    uniform = uniform_actions(action.shape, generator, action.dtype).to(action.device)
    draw = torch.rand(action.shape[:-1], generator=generator, device=generator.device,
                      dtype=action.dtype)  # fmt: skip
    flag = (draw < p).to(action.device)
    return torch.where(flag.unsqueeze(-1), uniform, action), flag


__all__ = ["LazyGenerator", "mix_uniform", "uniform_actions"]
