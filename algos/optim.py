"""The supervised trainers' gradient step (DAgger's imitation, the force model's
regression): refused on a non-finite loss, before it reaches the weights."""

from __future__ import annotations

from collections.abc import Iterable

import torch


def guarded_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor,
                 parameters: Iterable[torch.Tensor], grad_clip: float, what: str,
                 at: str) -> float:  # fmt: skip
    """One step on ``loss``, its gradient norm clipped to ``grad_clip``; returns the loss.

    Args:
        optimizer: the optimizer of ``parameters``.
        loss: a scalar.
        parameters: what the gradient is clipped over.
        grad_clip: the largest gradient norm.
        what: the loss's name in the error; at: where training is, in the error.

    Raises:
        FloatingPointError: a NaN or infinite loss (the weights are left as they were).

    Examples:
        >>> w = torch.nn.Parameter(torch.ones(2))
        >>> opt = torch.optim.SGD([w], lr=0.5)
        >>> guarded_step(opt, (w**2).sum(), [w], 10.0, "demo", "update 0")
        2.0
        >>> w.tolist()
        [0.0, 0.0]
        >>> guarded_step(opt, w.sum() / 0 * 0, [w], 10.0, "demo", "update 1")
        Traceback (most recent call last):
        ...
        FloatingPointError: demo loss is nan at update 1
    """
    if not torch.isfinite(loss):
        raise FloatingPointError(f"{what} loss is {loss.item()} at {at}")
    optimizer.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(parameters, grad_clip)
    optimizer.step()
    return loss.item()


__all__ = ["guarded_step"]
