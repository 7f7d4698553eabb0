"""The SAPIEN side of the dressing env: one scene per slot, its body and its gripper."""

from __future__ import annotations

import sapien
import torch

from .bodies import Body, SceneColliders, build_body, make_scene, quat_x_to, sample_body
from .cloth import Colliders

GRIPPER = "gripper"  # entity name; excluded from the cloth's colliders
BODY = "body"  # entity-name prefix of the person's capsules: arm_force sums these
ARM_CAPSULES = (2, 3, 4)  # Body capsules upper arm, forearm, hand: the arm cloud's
HAND = 4


class SceneBatch:
    """``B`` SAPIEN scenes (``PhysxCpuSystem``, no render system), one person and one
    kinematic gripper each; the cloth collides with every collision shape in them.

    Args:
        num_envs: ``B``.
        body_seed: seed of the procedural body shapes.
        device: where collider tensors live.

    Attributes:
        scenes: the SAPIEN scenes; add entities to them, then call :meth:`refresh`.
        bodies: the :class:`~fcvp_rl.envs.bodies.Body` in each scene (``None`` before one).
        body_slots: ``(B, C)`` bool, which collider slots belong to the person (valid
            after :meth:`colliders`).
    """

    def __init__(self, num_envs: int, body_seed: int, device: torch.device) -> None:
        self.body_seed, self.device = body_seed, device
        self.scenes = [make_scene() for _ in range(num_envs)]
        self.grippers = []
        for scene in self.scenes:
            builder = scene.create_actor_builder()
            builder.add_sphere_collision(radius=0.02)
            self.grippers.append(builder.build_kinematic(name=GRIPPER))
        self.bodies: list[Body | None] = [None] * num_envs
        self._ids: list[tuple[int, int] | None] = [None] * num_envs
        self._entities: list[list[sapien.Entity]] = [[] for _ in range(num_envs)]
        self._reader: SceneColliders | None = None

    def set_body(self, i: int, region: int, index: int) -> None:
        """Puts body ``(region, index)`` in scene ``i`` (nothing to do if it is there)."""
        if self._ids[i] == (region, index):
            return
        for entity in self._entities[i]:
            entity.remove_from_scene()
        body = sample_body(region, index, seed=self.body_seed)
        self._entities[i] = build_body(self.scenes[i], body, name=BODY)
        self.bodies[i], self._ids[i] = body, (region, index)
        self.refresh()

    def refresh(self) -> None:
        """Walks the scenes for collision shapes again on the next :meth:`colliders`."""
        self._reader = None

    def colliders(self) -> Colliders:
        """The cloth's colliders as the scenes hold them now (every pose read afresh)."""
        if self._reader is None:
            self._reader = SceneColliders(self.scenes, exclude=(GRIPPER,), device=self.device)
            self.body_slots = torch.tensor(
                [[n.startswith(BODY + "/") for n in row] for row in self._reader.names],
                device=self.device,
            )
        return self._reader.read()

    def arm_capsules(self, envs: list[int]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """End points ``(n, 3, 3)`` x 2 and radii ``(n, 3)`` of the arm capsules of ``envs``
        (upper arm, forearm, hand): what the arm cloud is sampled on."""
        caps = list(ARM_CAPSULES)
        arm = [self.bodies[i] for i in envs]
        return tuple(
            torch.stack([getattr(b, k)[caps] for b in arm]).to(self.device)
            for k in ("capsule_a", "capsule_b", "capsule_radius")
        )

    def move_arms(self, envs: list[int], a: torch.Tensor, b: torch.Tensor) -> None:
        """Poses the arm capsules (upper arm, forearm, hand) of ``envs``: axes from ``a``
        to ``b`` ``(n, 3, 3)``, as :func:`~fcvp_rl.envs.bodies.build_body` poses them (the
        limbs are rigid: only their poses change)."""
        a, b = a.detach().double().cpu().numpy(), b.detach().double().cpu().numpy()
        for i, ends_a, ends_b in zip(envs, a, b, strict=True):
            for c, pa, pb in zip(ARM_CAPSULES, ends_a, ends_b, strict=True):
                self._entities[i][c].set_pose(sapien.Pose(0.5 * (pa + pb), quat_x_to(pb - pa)))

    def move_grippers(self, pos: torch.Tensor, quat: torch.Tensor) -> None:
        """Poses the gripper entities: ``pos`` ``(B, 3)``, ``quat`` ``(B, 4)`` wxyz."""
        pos, quat = pos.detach().cpu().numpy(), quat.detach().cpu().numpy()
        for gripper, p, q in zip(self.grippers, pos, quat, strict=True):
            gripper.set_pose(sapien.Pose(p, q))
