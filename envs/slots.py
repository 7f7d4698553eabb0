"""Env slots that hold any garment: padded tables and the cloth solver of the current mix."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .cloth import ClothModel, ClothSolver
from .config import ALL_GARMENTS, ClothConfig, PhysicsConfig
from .garments import make_garment
from .task import armhole


class GarmentSlots:
    """The garments of ``B`` env slots, any garment in any slot.

    Every garment is padded to the largest particle and grasp counts of ``names``, so
    the cloth state keeps its shapes ``(B, P, 3)`` whatever the slots hold. A single-env
    :class:`~fcvp_rl.envs.cloth.ClothModel` is built once per (garment, elastic scale)
    and the batch model is stacked from them when the mix changes (a reset that changes
    no slot's garment rebuilds nothing).

    Args:
        names: the garments slots may hold.
        physics: the physics set their materials follow.
        cloth: how the solver steps.
        dt: seconds per env step.
        device: torch device.

    Attributes:
        solver: the :class:`~fcvp_rl.envs.cloth.ClothSolver` of the current mix.
        tables: per-slot padded tables of the current mix (batch ``B`` first):
            ``triangles``, ``tri_mask``, ``ring`` (the armhole, its last vertex
            repeated as padding), ``ring_weight``, ``ring_sign`` (turns the ring's vector
            area into the into-the-sleeve normal), ``particle_mask`` and ``garment``
            (its index in :data:`~fcvp_rl.envs.config.ALL_GARMENTS`).
    """

    def __init__(
        self,
        names: Sequence[str],
        physics: PhysicsConfig,
        cloth: ClothConfig,
        dt: float,
        device: torch.device,
    ) -> None:
        self.garments = {n: make_garment(n) for n in names}
        self.physics, self.cloth, self.dt, self.device = physics, cloth, dt, device
        backend = cloth.cloth_backend
        self.backend = (
            ("cpp" if device.type == "cpu" else "torch") if backend == "auto" else backend
        )
        gs = self.garments.values()
        self.num_particles = max(g.num_particles for g in gs)
        self.num_pins = max(len(g.grasp) for g in gs)
        self._per_garment = self._garment_tables()
        self._models: dict[tuple[str, float], ClothModel] = {}
        self.mix: list[tuple[str, float]] = []
        self.solver: ClothSolver | None = None
        self.tables: dict[str, torch.Tensor] = {}

    def use(self, mix: Sequence[tuple[str, float]]) -> None:
        """Holds garment ``mix[i][0]`` at elastic scale ``mix[i][1]`` in slot ``i``."""
        mix = [(g, float(s)) for g, s in mix]
        if mix == self.mix:
            return
        c = self.cloth
        self.solver = ClothSolver(
            ClothModel.stack([self._model(*m) for m in mix]),
            dt=self.dt,
            substeps=c.substeps,
            iterations=c.iterations,
            compile=c.compile_cloth,
            workers=c.cloth_workers,
            backend=self.backend,
        )
        self.mix = mix
        order = list(self.garments)
        index = torch.tensor([order.index(g) for g, _ in mix], device=self.device)
        self.tables = {k: v[index] for k, v in self._per_garment.items()}

    def _model(self, garment: str, scale: float) -> ClothModel:
        if (garment, scale) not in self._models:
            g = self.garments[garment]
            self._models[(garment, scale)] = ClothModel.from_meshes(
                [g.mesh],
                [g.grasp],
                [self.physics.cloth_params(g, scale)],
                num_particles=self.num_particles,
                num_pins=self.num_pins,
                device=self.device,
            )
        return self._models[(garment, scale)]

    def _garment_tables(self) -> dict[str, torch.Tensor]:
        """One row per garment of every per-slot table, padded."""
        gs = list(self.garments.values())
        P = self.num_particles
        T = max(len(g.mesh.triangles) for g in gs)
        R = max(len(g.armhole) for g in gs)
        rows: dict[str, list] = {
            k: [] for k in ("triangles", "tri_mask", "ring", "ring_weight", "particle_mask")
        }
        rest = torch.zeros(len(gs), P, 3)
        for k, g in enumerate(gs):
            tri, ring = g.mesh.triangles.long(), g.armhole.long()
            rows["triangles"].append(torch.cat([tri, tri[:1].expand(T - len(tri), 3)]))
            rows["tri_mask"].append(torch.arange(T) < len(tri))
            rows["ring"].append(torch.cat([ring, ring[-1:].expand(R - len(ring))]))
            rows["ring_weight"].append((torch.arange(R) < len(ring)).float())
            rows["particle_mask"].append(torch.arange(P) < g.num_particles)
            rest[k, : g.num_particles] = g.mesh.vertices
        tables = {k: torch.stack(v) for k, v in rows.items()}
        ring = rest.gather(1, tables["ring"].unsqueeze(-1).expand(-1, -1, 3))
        _, normal, _ = armhole(ring, tables["ring_weight"], torch.ones(len(gs)))
        tables["ring_sign"] = torch.sign(normal[:, 0])  # the rest sleeve runs along +x
        tables["garment"] = torch.tensor([ALL_GARMENTS.index(g.name) for g in gs])
        return {k: v.to(self.device) for k, v in tables.items()}
