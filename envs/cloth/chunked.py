"""A batch stepped as chunks of envs, each chunk its own backend in its own thread.

Compiled CPU kernels and the C++ substeps release the GIL, so on 2 cores two
chunks ran a 16-env batch 1.5-1.8x faster than one. Envs never interact, so a
chunked step equals the unchunked one bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import torch
from tensordict import TensorDict
from torch import Tensor

from .backend import Backend
from .colliders import Colliders
from .model import ClothModel


class ChunkedBackend(Backend):
    """Splits the model into ``workers`` chunks of envs and steps them in threads.

    Args:
        model: the whole batch.
        workers: number of chunks, at most one per env (clamped).
        make_part: builds the backend of one chunk's model.

    Raises:
        ValueError: for ``workers < 1``.

    Examples:
        >>> from fcvp_rl.envs.cloth import ClothModel, tube_mesh
        >>> from fcvp_rl.envs.cloth.backend import StepConfig
        >>> from fcvp_rl.envs.cloth.torch_backend import TorchBackend
        >>> model = ClothModel.from_meshes(tube_mesh(0.06, 0.3, 12, 10), torch.arange(3),
        ...                                num_envs=5)
        >>> chunked = ChunkedBackend(model, 2, lambda m: TorchBackend(m, StepConfig()))
        >>> [(lo, hi) for lo, hi, _ in chunked.parts]
        [(0, 2), (2, 5)]
    """

    def __init__(
        self, model: ClothModel, workers: int, make_part: Callable[[ClothModel], Backend]
    ) -> None:
        if workers < 1:
            raise ValueError(f"need workers >= 1, got {workers}")
        B = model.num_envs
        workers = min(workers, B)
        bounds = [round(k * B / workers) for k in range(workers + 1)]
        self.parts = [
            (lo, hi, make_part(model.chunk(lo, hi)))
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        super().__init__(model, self.parts[0][2].config)
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="cloth")
        self._warm: set[int] = set()  # collider counts every part has compiled for

    @property
    def name(self) -> str:
        """``"cpp"`` where every chunk runs the C++ substeps, else ``"torch"``."""
        return "cpp" if all(part.name == "cpp" for _, _, part in self.parts) else "torch"

    @property
    def compiles(self) -> bool:
        return any(part.compiles for _, _, part in self.parts)

    def advance(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        def run(part: tuple[int, int, Backend]) -> tuple[TensorDict, TensorDict]:
            lo, hi, backend = part
            return backend.advance(
                state[lo:hi], target_pos[lo:hi], target_quat[lo:hi], colliders.chunk(lo, hi)
            )

        if not self.compiles or colliders.num_colliders in self._warm:
            outs = list(self._pool.map(run, self.parts))
        else:  # compiling is not thread-safe: a new collider count steps serially
            outs = [run(part) for part in self.parts]
            self._warm.add(colliders.num_colliders)
        states, forces = zip(*outs, strict=True)
        return torch.cat(states), torch.cat(forces)
