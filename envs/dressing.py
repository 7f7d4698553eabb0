"""The batched robot-assisted dressing environment, a TorchRL ``EnvBase``."""

from __future__ import annotations

import importlib.resources
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import sapien
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from tqdm import tqdm

from .bodies import BODIES_PER_REGION, REGIONS, Body, SceneColliders, build_body, make_scene
from .bodies import sample_body as _sample_body
from .cloth import ClothModel, ClothParams, ClothSolver, axis_angle_to_quat, quat_mul
from .garments import GARMENTS, Garment, make_garment
from .pointcloud import CameraConfig, PointCloudSensor, assemble_cloud, sample_capsule_surface
from .task import (
    RewardConfig,
    capsule_distance,
    dressed_distance,
    dressing_reward,
    polyline_face_crossings,
    polyline_lengths,
    push_out_of_capsules,
)

ARM_CAPSULES = (2, 3, 4)  # Body capsules upper arm, forearm, hand: the arm cloud's
GRIPPER = "gripper"  # entity name; excluded from the cloth's colliders
TIP_CLEARANCE = 0.01  # m beyond the hand's radius behind the fingertip: arm_through_cloth
BODY = "body"  # entity-name prefix of the person's capsules: arm_force sums these


@dataclass(frozen=True)
class PhysicsConfig:
    """A physics set: how one simulator's cloth differs from another's.

    Args:
        name: the set's name (``sim_a``, ``sim_b``, ...), part of the settle cache key.
        stiffness_scale: multiplies the garment's stretch and bending moduli.
        density_scale: multiplies the garment's areal density.
        damping: velocity damping, 1/s.
        friction_static: static Coulomb coefficient, cloth on body.
        friction_dynamic: dynamic Coulomb coefficient.
        grip_stiffness: impedance of the robot's grasp, N/m.
        grip_damping: its damper, N s/m.
        tether_slack: slack of the long-range tethers to the grasp (``None``: none).
            Jacobi iterations alone cannot carry a hanging garment's weight
            through many edges (it would hang at 2-4x strain beside the grasp);
            tethers with 10% slack hold it, and stay slack while the cloth drapes.
    """

    name: str = "sim_a"
    stiffness_scale: float = 1.0
    density_scale: float = 1.0
    damping: float = 0.5
    friction_static: float = 0.5
    friction_dynamic: float = 0.4
    grip_stiffness: float = 200.0
    grip_damping: float = 12.0
    tether_slack: float | None = 0.1

    @classmethod
    def from_name(cls, name: str) -> PhysicsConfig:
        """Loads the ``physics`` block of ``configs/env/<name>.yaml``."""
        return _as_dataclass(cls, load_env_config(name)["physics"], "physics")

    def cloth_params(self, garment: Garment, elastic_scale: float = 1.0) -> ClothParams:
        """The solver parameters of ``garment`` under this physics set."""
        base = garment.params()
        return replace(
            base,
            density=base.density * self.density_scale,
            stiffness_scale=base.stiffness_scale * self.stiffness_scale * elastic_scale,
            damping=self.damping,
            friction_static=self.friction_static,
            friction_dynamic=self.friction_dynamic,
            grip_stiffness=self.grip_stiffness,
            grip_damping=self.grip_damping,
            tether_slack=self.tether_slack,
        )


def load_env_config(name: str) -> dict:
    """The packaged env config ``configs/env/<name>.yaml`` as a dict."""
    folder = importlib.resources.files("fcvp_rl.configs") / "env"
    names = sorted(
        p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml")
    )
    if name not in names:
        raise ValueError(f"unknown physics set {name!r}; packaged: {names}")
    return OmegaConf.to_container(OmegaConf.create((folder / f"{name}.yaml").read_text()))


def _frame_quat(rot: torch.Tensor) -> torch.Tensor:
    """wxyz quaternion of a rotation matrix ``(3, 3)`` (Shepperd's method, via scipy-free math)."""
    m = rot.double()
    tr = m.trace()
    if tr > 0:
        s = math.sqrt(float(tr) + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(torch.argmax(torch.diagonal(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(float(1.0 + m[i, i] - m[j, j] - m[k, k])) * 2
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = torch.tensor([float(x) for x in q])
    return (q / q.norm()).float()


def garment_placement(body: Body, insert_depth: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Rotation ``(3, 3)`` and translation ``(3,)`` from the garment frame to the world.

    The armhole ring (the garment frame's x = 0 plane) sits ``insert_depth``
    behind the fingertip around the fingers, its normal (garment +x, into the
    sleeve) along the hand toward the fingertip, and the grasped shoulder seam
    (garment +z) as far up as the arm allows.
    """
    x = body.fingertip - body.wrist
    x = x / x.norm()
    up = torch.tensor([0.0, 0.0, 1.0])
    z = up - (up @ x) * x
    if z.norm() < 0.2:  # hand pointing almost straight up or down: seam toward the body's back
        back = torch.tensor([0.0, -1.0, 0.0])
        z = back - (back @ x) * x
    z = z / z.norm()
    y = torch.linalg.cross(z, x)
    rot = torch.stack([x, y, z], dim=1)
    return rot, body.fingertip - insert_depth * x


class DressingEnv(EnvBase):
    """Robot-assisted dressing of one arm, batched over ``num_envs`` SAPIEN scenes.

    **Task Description.** A robot gripper holds a garment (a hospital gown or
    a cardigan) by the shoulder seam of its armhole; the person's arm, a
    kinematic body of capsules in a SAPIEN scene, is held still in a pose. The
    robot must pull the sleeve from the fingertip up to the shoulder by moving
    its gripper: each action is a 6D delta, translation (``max_translation``
    metres per unit) and axis-angle rotation (``max_rotation_deg`` per unit),
    in the world frame, at 10 steps per second. The cloth is the batched XPBD
    solver of :mod:`fcvp_rl.envs.cloth` colliding with every collision shape of
    the scene (read from SAPIEN each step, so added shapes collide too); the
    gripper entity is excluded. The gripper's commanded position stops
    ``gripper_margin`` outside the body.

    **Randomizations.** Per env and per reset, from the env's own seeded
    generator: the body, uniformly over ``regions`` x ``body_indices`` (4 arm-pose
    regions x 45 procedural body shapes, :mod:`fcvp_rl.envs.bodies`), or the
    next entry of ``bodies`` when a fixed list is given; sensor noise (if the
    camera has any). Each env slot keeps its garment (``garments`` cycled over the
    slots) and elastic scale for the env's lifetime (fixed batched shapes).
    The garment is placed with its armhole around the fingers and settles under
    gravity, held by the gripper, for ``settle_steps`` steps; settled states are
    cached per (body, garment, elastic scale, physics), so a repeated reset
    costs no simulation.

    **Success Conditions.** ``dressed_ratio >= success_ratio``: the armhole has
    passed the elbow and most of the upper arm (``terminated``). The episode also
    terminates on the hard safety stop, ``force > safety_limit`` (15 N, as in
    the paper's human study), and is truncated at ``horizon`` steps.

    **Forces.** ``ee_force``: the force the garment exerts on the gripper, as
    a wrist sensor reads it, tared at reset (the settled garment's weight is
    subtracted). ``arm_force``: the sum of contact force magnitudes (normal and
    friction) on all body colliders. ``force`` is the constrained quantity:
    ``arm_force`` or ``|ee_force|`` (``force_key``). ``cost``:
    ``max(0, force - tau)`` (``cost_type="hinge"``) or ``1[force > tau]``
    (``"indicator"``); ``force_violation`` is always the hinge.

    **Actions.** ``(6,)`` in ``[-1, 1]``. Out-of-range actions are clipped to
    the box; NaN/inf or a wrong shape raises ``ValueError`` before anything moves.

    **Observations** (see DESIGN.md section 4): ``pointcloud``,
    ``point_class``, ``point_mask`` (garment cloud from the camera, the whole
    arm sampled at reset, one gripper point), ``ee_force``, ``arm_force``,
    ``force``, ``cost``, ``dressed_ratio``, ``force_violation``, ``success``,
    ``arm_through_cloth`` (how many cloth faces the arm polyline passes through,
    from behind the fingertip's rounded end: 0 while the arm is inside the
    sleeve as it should be; particle collision lets a limb poke through coarse
    cloth, and this makes it measurable), and
    privileged state for scripted controllers and analysis:
    ``gripper_pos``, ``gripper_quat``, ``arm_polyline`` (fingertip, wrist,
    elbow, shoulder), ``armhole_center``, ``armhole_normal``.

    Args:
        num_envs: batch size ``B``.
        physics: a physics set name (``configs/env/<name>.yaml``), a mapping or
            a :class:`PhysicsConfig`.
        garments: garment names, cycled over the env slots.
        elastic_scales: per-slot spring scale (the elastic family), cycled; 1 by default.
        regions: arm-pose regions to sample bodies from.
        body_indices: body shapes to sample within each region (default all 45).
        bodies: a fixed list of ``(region, index)`` that resets walk through in
            order, instead of sampling (evaluation over every body).
        body_seed: seed of the procedural body shapes.
        seed: seed of per-env randomization.
        horizon: steps before truncation.
        force_key: ``"arm_force"`` or ``"ee_force"`` (its norm).
        tau: force threshold of the constraint, N. 1 N sits above every step of the
            scripted controller (99th percentile 0.51 N) and below the 99th
            percentile of random actions (2.3 N); calibrate it to your setup.
        safety_limit: force that stops the episode, N.
        cost_type: ``"hinge"`` or ``"indicator"``.
        success_ratio: dressed ratio that counts as success.
        reward: :class:`~fcvp_rl.envs.task.RewardConfig` or its fields.
        camera: :class:`~fcvp_rl.envs.pointcloud.CameraConfig` or its fields.
        garment_points: garment points in the cloud.
        arm_points: arm points in the cloud.
        voxel_size: voxel size of the garment cloud, m.
        max_translation: metres per unit of translation action.
        max_rotation_deg: degrees per unit of rotation action.
        gripper_margin: how far outside the body surface the gripper stops, m.
        insert_depth: how far behind the fingertip the armhole starts, m.
        settle_steps: steps the garment settles at reset.
        substeps: cloth substeps per env step. 40: with 20 (softer cloth per
            substep) a cardigan's sleeve snags on the fingertip in most scripted
            episodes, with 30 in every bent-arm one (the gown is fine with 20, at
            twice the speed).
        iterations: cloth constraint iterations per substep (1: with tethers a
            second one barely changes the drape and costs 1.3x).
        cloth_backend: ``"cpp"``: the cloth substeps in C++, built in seconds on
            first use (needs a C++ compiler; falls back to torch with a warning);
            ``"torch"``: the torch solver (any device); ``"auto"``: ``"cpp"`` on
            the CPU, ``"torch"`` elsewhere. The C++ substeps ran ``bench/env.py``'s
            16-env batch 3.2x faster than compiled torch.
        compile_cloth: ``torch.compile`` the torch backend's substep (3-5x faster
            than eager after a 60-150 s compile per batch shape, cached on disk).
            Not ``compile``: TorchRL's ``EnvBase`` takes that keyword to compile
            the whole env.
        cloth_workers: threads that step the cloth, each a chunk of the envs
            (see :class:`~fcvp_rl.envs.cloth.ClothSolver`); 2 suits a 2-core
            machine; 1 where several env processes share the cores. Results do
            not depend on it.
        device: torch device.

    Examples:
        >>> env = DressingEnv(num_envs=2, garments=("gown",), regions=(0,), settle_steps=2)
        >>> td = env.rollout(3)
        >>> td["next", "pointcloud"].shape
        torch.Size([2, 3, 385, 3])
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(
        self,
        num_envs: int = 1,
        physics: str | Mapping | PhysicsConfig = "sim_a",
        garments: Sequence[str] = ("gown", "cardigan_1", "cardigan_2", "cardigan_3", "cardigan_4"),
        elastic_scales: Sequence[float] | None = None,
        regions: Sequence[int] = (0, 1, 2, 3),
        body_indices: Sequence[int] | None = None,
        bodies: Sequence[tuple[int, int]] | None = None,
        body_seed: int = 0,
        seed: int = 0,
        horizon: int = 150,
        force_key: str = "arm_force",
        tau: float = 1.0,
        safety_limit: float = 15.0,
        cost_type: str = "hinge",
        success_ratio: float = 0.85,
        reward: RewardConfig | Mapping | None = None,
        camera: CameraConfig | Mapping | None = None,
        garment_points: int = 256,
        arm_points: int = 128,
        voxel_size: float = 0.02,
        max_translation: float = 0.025,
        max_rotation_deg: float = 5.0,
        gripper_margin: float = 0.02,
        insert_depth: float = 0.06,
        settle_steps: int = 15,
        substeps: int = 40,
        iterations: int = 1,
        cloth_backend: str = "auto",
        compile_cloth: bool = False,
        cloth_workers: int = 2,
        device: str | torch.device = "cpu",
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.physics = _as_physics(physics)
        self.reward_config = _as_dataclass(RewardConfig, reward, "reward")
        if self.reward_config.force_threshold is None:
            self.reward_config = replace(self.reward_config, force_threshold=tau)
        self.camera = _as_dataclass(CameraConfig, camera, "camera")
        if force_key not in ("arm_force", "ee_force"):
            raise ValueError(f"force_key must be 'arm_force' or 'ee_force', got {force_key!r}")
        if cost_type not in ("hinge", "indicator"):
            raise ValueError(f"cost_type must be 'hinge' or 'indicator', got {cost_type!r}")
        if cloth_backend not in ("auto", "cpp", "torch"):
            raise ValueError(
                f"cloth_backend must be 'auto', 'cpp' or 'torch', got {cloth_backend!r}"
            )
        if cloth_backend == "auto":
            cloth_backend = "cpp" if torch.device(device).type == "cpu" else "torch"
        unknown = sorted(set(garments) - set(GARMENTS))
        if not garments or unknown:
            raise ValueError(f"unknown garment(s) {unknown}; known: {sorted(GARMENTS)}")
        regions = tuple(int(r) for r in regions)
        if not regions or any(r not in range(len(REGIONS)) for r in regions):
            raise ValueError(f"regions must be a non-empty subset of 0..{len(REGIONS) - 1}")
        body_indices = tuple(range(BODIES_PER_REGION) if body_indices is None else body_indices)
        if not body_indices or any(i not in range(BODIES_PER_REGION) for i in body_indices):
            raise ValueError(f"body_indices must lie in 0..{BODIES_PER_REGION - 1}")
        self.num_envs = num_envs
        self.regions, self.body_indices = regions, body_indices
        self.bodies = [tuple(b) for b in bodies] if bodies is not None else None
        self.body_seed = body_seed
        self.horizon, self.force_key, self.tau = horizon, force_key, tau
        self.safety_limit, self.cost_type, self.success_ratio = (
            safety_limit,
            cost_type,
            success_ratio,
        )
        self.max_translation = max_translation
        self.max_rotation = math.radians(max_rotation_deg)
        self.gripper_margin, self.insert_depth = gripper_margin, insert_depth
        self.settle_steps = settle_steps

        # Garments: one per slot for the env's lifetime, so batched shapes never change.
        scales = list(elastic_scales) if elastic_scales is not None else [1.0]
        self.garment_names = [garments[i % len(garments)] for i in range(num_envs)]
        self.elastic_scales = [float(scales[i % len(scales)]) for i in range(num_envs)]
        self.garments = [make_garment(n) for n in self.garment_names]
        params = [
            self.physics.cloth_params(g, s)
            for g, s in zip(self.garments, self.elastic_scales, strict=True)
        ]
        model = ClothModel.from_meshes(
            [g.mesh for g in self.garments], [g.grasp for g in self.garments], params, device=device
        )
        self.solver = ClothSolver(
            model,
            dt=0.1,
            substeps=substeps,
            iterations=iterations,
            compile=compile_cloth,
            workers=cloth_workers,
            backend=cloth_backend,
        )
        dev = self.device
        triangles, tri_mask = _pad([g.mesh.triangles for g in self.garments])
        self._triangles, self._tri_mask = triangles.to(dev), tri_mask.to(dev)
        ring, ring_mask = _pad([g.armhole for g in self.garments], repeat_last=True)
        self._ring, self._ring_maskf = ring.to(dev), ring_mask.float().to(dev)
        self._particle_mask = model.mass > 0
        rest = model.rest_positions
        _, normal, _ = self._armhole(rest, sign=torch.ones(num_envs, device=rest.device))
        self._ring_sign = torch.sign(normal[:, 0])  # so the normal points into the sleeve
        self.sensor = PointCloudSensor(
            self.camera, num_points=garment_points, voxel_size=voxel_size, device=device
        )
        self.garment_points, self.arm_points = garment_points, arm_points
        self.num_points = garment_points + arm_points + 1

        self.scenes = [make_scene() for _ in range(num_envs)]
        self._grippers = [self._add_gripper(s) for s in self.scenes]
        self._body_entities: list[list] = [[] for _ in range(num_envs)]
        self.body_ids: list[tuple[int, int] | None] = [None] * num_envs
        self._bodies: list[Body | None] = [None] * num_envs
        self._colliders: SceneColliders | None = None
        self._settled: dict[tuple, tuple[TensorDict, torch.Tensor, torch.Tensor]] = {}
        self._schedule = 0
        B = num_envs
        self._state = self.solver.init_state()
        self._tare = torch.zeros(B, 3, device=self.device)
        self._contact = torch.zeros(B, device=self.device)  # body force of the settled garment
        self._arm_cloud = torch.zeros(B, arm_points, 3, device=self.device)
        self._arm_mask = torch.zeros(B, arm_points, dtype=torch.bool, device=self.device)
        self._polyline = torch.zeros(B, 4, 3, device=self.device)
        self._tip_clearance = torch.zeros(B, device=self.device)
        self._steps = torch.zeros(B, dtype=torch.long, device=self.device)
        self._make_specs()
        self._set_seed(seed)

    # ------------------------------------------------------------------ specs

    def _make_specs(self) -> None:
        B, Np, dev = self.num_envs, self.num_points, self.device
        f32 = torch.float32

        def vec(*shape, dtype=f32):
            return Unbounded(shape=(B, *shape), dtype=dtype, device=dev)

        self.observation_spec = Composite(
            pointcloud=vec(Np, 3),
            point_class=Bounded(0, 1, shape=(B, Np, 3), dtype=f32, device=dev),
            point_mask=vec(Np, dtype=torch.bool),
            ee_force=vec(3),
            arm_force=vec(1),
            force=vec(1),
            cost=vec(1),
            dressed_ratio=Bounded(0, 1, shape=(B, 1), dtype=f32, device=dev),
            force_violation=vec(1),
            success=vec(1, dtype=torch.bool),
            arm_through_cloth=vec(1),
            gripper_pos=vec(3),
            gripper_quat=vec(4),
            arm_polyline=vec(4, 3),
            armhole_center=vec(3),
            armhole_normal=vec(3),
            shape=(B,),
            device=dev,
        )
        self.action_spec = Bounded(-1, 1, shape=(B, 6), dtype=f32, device=dev)
        self.reward_spec = Unbounded(shape=(B, 1), dtype=f32, device=dev)
        flag = Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(B,), device=dev
        )

    # ------------------------------------------------------------------ scenes

    @staticmethod
    def _add_gripper(scene: sapien.Scene) -> sapien.Entity:
        builder = scene.create_actor_builder()
        builder.add_sphere_collision(radius=0.02)
        return builder.build_kinematic(name=GRIPPER)

    def _set_body(self, i: int, region: int, index: int) -> None:
        if self.body_ids[i] == (region, index):
            return
        for entity in self._body_entities[i]:
            entity.remove_from_scene()
        body = _sample_body(region, index, seed=self.body_seed)
        self._body_entities[i] = build_body(self.scenes[i], body, name=BODY)
        self._bodies[i], self.body_ids[i] = body, (region, index)
        self.refresh_colliders()

    def refresh_colliders(self) -> None:
        """Walks the SAPIEN scenes for collision shapes again on the next step.

        Call it after adding or removing entities in :attr:`scenes` (a chair, a
        robot link): they then collide with the cloth. Moving an entity needs
        no call, poses are read every step.
        """
        self._colliders = None

    def _read_colliders(self):
        if self._colliders is None:
            self._colliders = SceneColliders(self.scenes, exclude=(GRIPPER,), device=self.device)
            names = self._colliders.names
            self._body_slots = torch.tensor(
                [[n.startswith(BODY + "/") for n in row] for row in names], device=self.device
            )
        return self._colliders.read()

    def _sync_grippers(self, state: TensorDict) -> None:
        pos = state["grip_pos"].detach().cpu().numpy()
        quat = state["target_quat"].detach().cpu().numpy()
        for gripper, p, q in zip(self._grippers, pos, quat, strict=True):
            gripper.set_pose(sapien.Pose(p, q))

    # ------------------------------------------------------------------ seeding

    def _set_seed(self, seed: int | None) -> None:
        seed = 0 if seed is None else int(seed)
        self._rngs = [torch.Generator().manual_seed(seed * 7919 + i) for i in range(self.num_envs)]
        self._noise_rng = torch.Generator(device=self.device).manual_seed(seed)
        self._schedule = 0

    # ------------------------------------------------------------------ reset

    def _next_body(self, i: int) -> tuple[int, int]:
        if self.bodies is not None:
            body = self.bodies[self._schedule % len(self.bodies)]
            self._schedule += 1
            return body
        rng = self._rngs[i]
        region = self.regions[int(torch.randint(len(self.regions), (1,), generator=rng))]
        index = self.body_indices[int(torch.randint(len(self.body_indices), (1,), generator=rng))]
        return region, index

    def _cache_key(self, i: int) -> tuple:
        return (*self.body_ids[i], self.garment_names[i], self.elastic_scales[i], self.physics)

    def _placed(self, envs: list[int]) -> TensorDict:
        """The current state with the garments of ``envs`` placed on their bodies, at rest."""
        pos = self._state["pos"].clone()
        grip_quat = self._state["target_quat"].clone()
        rest = self.solver.model.rest_positions
        for i in envs:
            rot, shift = garment_placement(self._bodies[i], self.insert_depth)
            rot, shift = rot.to(self.device), shift.to(self.device)
            pos[i] = rest[i] @ rot.T + shift
            grip_quat[i] = _frame_quat(rot).to(self.device)
        fresh = self.solver.init_state(pos=pos, grip_quat=grip_quat)
        keep = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        keep[envs] = True
        return fresh.where(keep, self._state)

    def _settle(self, envs: list[int]) -> None:
        """Places and settles the garments of ``envs`` on their (new) bodies, filling the cache."""
        state = self._placed(envs)
        colliders = self._read_colliders()
        pin = torch.zeros(self.num_envs, 3, device=self.device)
        contact = torch.zeros(self.num_envs, device=self.device)
        last = min(3, self.settle_steps)
        for k in range(self.settle_steps):
            state, forces = self.solver.step(
                state, state["target_pos"], state["target_quat"], colliders
            )
            if k >= self.settle_steps - last:  # tare on the last few steps: a slow swing averages
                pin = pin + forces["pin_force"] / last
                body = forces["contact_force_mag"] * self._body_slots
                contact = contact + body.sum(-1) / last
        state["vel"] = torch.zeros_like(state["vel"])
        state["grip_vel"] = torch.zeros_like(state["grip_vel"])
        for i in envs:
            self._settled[self._cache_key(i)] = (
                state[i].clone(),
                pin[i].clone(),
                contact[i].clone(),
            )

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            envs = list(range(self.num_envs))
        else:
            envs = torch.nonzero(mask.reshape(self.num_envs)).flatten().tolist()
        for i in envs:
            self._set_body(i, *self._next_body(i))
        missing = [i for i in envs if self._cache_key(i) not in self._settled]
        if missing and self.settle_steps > 0:
            self._settle(missing)
        for i in envs:
            key = self._cache_key(i)
            if key in self._settled:
                cached, tare, contact = self._settled[key]
                self._state[i] = cached
                self._tare[i] = tare
                self._contact[i] = contact
            else:  # settle_steps == 0: start from the placed rest shape
                self._settle_free(i)
            body = self._bodies[i]
            self._polyline[i] = body.arm_polyline.to(self.device)
            self._tip_clearance[i] = float(body.capsule_radius[ARM_CAPSULES[-1]]) + TIP_CLEARANCE
            self._steps[i] = 0
        idx = torch.tensor(envs, device=self.device)
        cols = self._read_colliders()
        arm = [self._bodies[i] for i in envs]
        cloud = sample_capsule_surface(
            torch.stack([b.capsule_a[list(ARM_CAPSULES)] for b in arm]).to(self.device),
            torch.stack([b.capsule_b[list(ARM_CAPSULES)] for b in arm]).to(self.device),
            torch.stack([b.capsule_radius[list(ARM_CAPSULES)] for b in arm]).to(self.device),
            torch.ones(len(envs), len(ARM_CAPSULES), dtype=torch.bool, device=self.device),
            self.arm_points,
            generator=self._noise_rng,
        )
        self._arm_cloud[idx] = cloud
        self._arm_mask[idx] = True
        self._sync_grippers(self._state)
        out = self._observe(cols, {"pin_force": self._tare, "contact": self._contact})
        del out["reward"]
        return out

    def _settle_free(self, i: int) -> None:
        self._state[i] = self._placed([i])[i]
        self._tare[i] = 0.0
        self._contact[i] = 0.0

    # ------------------------------------------------------------------ step

    def _check_action(self, action: torch.Tensor) -> torch.Tensor:
        if action.shape != (self.num_envs, 6):
            raise ValueError(
                f"action must have shape ({self.num_envs}, 6), got {tuple(action.shape)}"
            )
        bad = ~torch.isfinite(action).all(-1)
        if bool(bad.any()):
            raise ValueError(f"action is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}")
        return action.clamp(-1, 1)  # out-of-range actions are clipped to the action box

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._check_action(tensordict.get("action").to(self.device, torch.float32))
        cols = self._read_colliders()
        state = self._state
        target = state["target_pos"] + self.max_translation * action[:, :3]
        target = push_out_of_capsules(target, *_capsule_tuple(cols), self.gripper_margin)
        turn = axis_angle_to_quat(self.max_rotation * action[:, 3:])
        quat = quat_mul(turn, state["target_quat"])
        self._state, forces = self.solver.step(state, target, quat, cols)
        self._sync_grippers(self._state)
        self._steps += 1
        out = self._observe(
            cols,
            {
                "pin_force": forces["pin_force"],
                "contact": (forces["contact_force_mag"] * self._body_slots).sum(-1),
            },
        )
        return out

    # ------------------------------------------------------------------ observation

    def _armhole(self, pos: torch.Tensor, sign: torch.Tensor | None = None):
        """Centre ``(B, 3)``, unit normal into the sleeve ``(B, 3)`` and radius ``(B,)``."""
        B = pos.shape[0]
        ring = pos.gather(1, self._ring.unsqueeze(-1).expand(B, -1, 3))
        w = self._ring_maskf.unsqueeze(-1)
        centre = (ring * w).sum(1) / w.sum(1)
        rel = ring - centre.unsqueeze(1)
        # vector area of the (padded by repeating its last vertex) ordered ring
        area = torch.linalg.cross(rel, rel.roll(-1, dims=1)).sum(1)
        sign = self._ring_sign if sign is None else sign
        normal = sign.unsqueeze(-1) * area / area.norm(dim=-1, keepdim=True).clamp(min=1e-9)
        radius = (rel.norm(dim=-1) * self._ring_maskf).sum(1) / self._ring_maskf.sum(1)
        return centre, normal, radius

    def _observe(self, cols, forces: Mapping[str, torch.Tensor]) -> TensorDict:
        B, dev = self.num_envs, self.device
        state = self._state
        pos = state["pos"]
        ee_force = forces["pin_force"] - self._tare
        arm_force = forces["contact"].unsqueeze(-1)
        force = arm_force if self.force_key == "arm_force" else ee_force.norm(dim=-1, keepdim=True)
        violation = (force - self.tau).clamp(min=0)
        cost = violation if self.cost_type == "hinge" else (force > self.tau).float()

        centre, normal, radius = self._armhole(pos)
        poly = self._polyline
        dressed = dressed_distance(poly, centre, normal, radius)
        seg, cum = polyline_lengths(poly)
        arm_length = cum[:, -1]
        forearm = cum[:, 2]  # fingertip -> wrist -> elbow
        capsules = _capsule_tuple(cols)
        gap = capsule_distance(state["grip_pos"], *capsules)
        reward = dressing_reward(
            dressed,
            dressed > 0,
            (poly[:, 0] - centre).norm(dim=-1),
            forearm,
            gap,
            force.squeeze(-1),
            self.reward_config,
        )
        ratio = (dressed / arm_length).clamp(0, 1).unsqueeze(-1)
        # from behind the fingertip's rounded end: cloth capping the fingertip (pushed
        # along, as it should be) is not cloth the hand has poked through
        tip = poly[:, 1] - poly[:, 0]
        inner = poly.clone()
        inner[:, 0] = poly[:, 0] + self._tip_clearance.unsqueeze(-1) * tip / tip.norm(
            dim=-1, keepdim=True
        )
        pierced = polyline_face_crossings(inner, pos, self._triangles, self._tri_mask)
        success = ratio >= self.success_ratio
        stop = force > self.safety_limit
        truncated = (self._steps >= self.horizon).unsqueeze(-1) & ~(success | stop)
        terminated = success | stop

        # the sensor sees real particles only: padding takes the env's first particle
        seen = torch.where(self._particle_mask.unsqueeze(-1), pos, pos[:, :1])
        garment = self.sensor.garment_cloud(
            seen, self._triangles, self._tri_mask, capsules, generator=self._noise_rng
        )
        cloud, point_class, point_mask = assemble_cloud(
            garment, (self._arm_cloud, self._arm_mask), state["grip_pos"]
        )
        return TensorDict(
            {
                "pointcloud": cloud,
                "point_class": point_class,
                "point_mask": point_mask,
                "ee_force": ee_force,
                "arm_force": arm_force,
                "force": force,
                "cost": cost,
                "dressed_ratio": ratio,
                "force_violation": violation,
                "success": success,
                "arm_through_cloth": pierced.float().unsqueeze(-1),
                "gripper_pos": state["grip_pos"].clone(),
                "gripper_quat": state["target_quat"].clone(),
                "arm_polyline": poly.clone(),
                "armhole_center": centre,
                "armhole_normal": normal,
                "reward": reward.unsqueeze(-1),
                "done": terminated | truncated,
                "terminated": terminated,
                "truncated": truncated,
            },
            batch_size=[B],
            device=dev,
        )

    # ------------------------------------------------------------------ extras

    @property
    def garment_state(self) -> TensorDict:
        """The cloth solver's current state (positions, velocities, gripper), batch ``[B]``."""
        return self._state

    def settle_all(self) -> int:
        """Settles every (body, garment slot) this env can reset to, filling the cache.

        Bodies are the ``bodies`` list or ``regions`` x ``body_indices``; slots with
        the same garment share the work, ``B`` settles at a time. Afterwards the
        env must be reset. Pair it with :meth:`save_settled` to pay this once.

        Returns:
            The number of states settled (0 when all were cached already).
        """
        bodies = self.bodies or [(r, i) for r in self.regions for i in self.body_indices]
        groups: dict[tuple, list[int]] = {}
        for i in range(self.num_envs):
            groups.setdefault((self.garment_names[i], self.elastic_scales[i]), []).append(i)
        work: dict[int, list[tuple[int, int]]] = {i: [] for i in range(self.num_envs)}
        for (garment, scale), slots in groups.items():
            todo = [b for b in bodies if (*b, garment, scale, self.physics) not in self._settled]
            for k, body in enumerate(todo):
                work[slots[k % len(slots)]].append(body)
        done = 0
        for _ in tqdm(range(max(len(w) for w in work.values())), desc="settle", leave=False):
            envs = [i for i in range(self.num_envs) if work[i]]
            for i in envs:
                self._set_body(i, *work[i].pop(0))
            self._settle(envs)
            done += len(envs)
        return done

    def _fingerprint(self) -> dict:
        """Everything besides the cache key that a settled state depends on."""
        return {
            "body_seed": self.body_seed,
            "insert_depth": self.insert_depth,
            "settle_steps": self.settle_steps,
            "substeps": self.solver.substeps,
            "iterations": self.solver.iterations,
            "cloth_backend": self.solver.backend,  # equal physics, not equal rounding
            "particles": {
                n: g.num_particles for n, g in zip(self.garment_names, self.garments, strict=True)
            },
        }

    def save_settled(self, path: str | Path) -> int:
        """Writes the settled-state cache to ``path`` atomically; returns its size."""
        path = Path(path)
        states = {
            json.dumps([*key[:4], asdict(key[4])]): {
                "state": state.to_dict(),
                "tare": tare,
                "contact": contact,
            }
            for key, (state, tare, contact) in self._settled.items()
        }
        payload = {"fingerprint": self._fingerprint(), "states": states}
        tmp = path.with_name(path.name + ".tmp")
        torch.save(payload, tmp)
        os.replace(tmp, path)  # a reader never sees half a file
        return len(states)

    def load_settled(self, path: str | Path) -> int:
        """Adds the settled states saved by :meth:`save_settled` to the cache.

        Raises:
            ValueError: if the file is unreadable or was written by an env whose
                settling differs (body seed, insert depth, settle steps, substeps,
                iterations, cloth backend or garment meshes); the cache is left
                unchanged.
        """
        try:
            payload = torch.load(path, weights_only=True)
            fingerprint, states = payload["fingerprint"], payload["states"]
        except Exception as err:  # noqa: BLE001 - any failure to read means a bad file
            raise ValueError(f"cannot read the settled-state cache {path}: {err}") from err
        mine = self._fingerprint()
        differ = sorted(k for k in mine if k != "particles" and fingerprint.get(k) != mine[k])
        theirs = fingerprint.get("particles", {})
        differ += [
            f"particles of {n}" for n, p in mine["particles"].items() if theirs.get(n, p) != p
        ]
        if differ:
            raise ValueError(f"settled-state cache {path} was made with other settings: {differ}")
        loaded = {}
        for key, entry in states.items():
            region, index, garment, scale, physics = json.loads(key)
            state = TensorDict(entry["state"], batch_size=[]).to(self.device)
            loaded[(region, index, garment, scale, PhysicsConfig(**physics))] = (
                state,
                entry["tare"].to(self.device),
                entry["contact"].to(self.device),
            )
        self._settled.update(loaded)
        return len(loaded)


def _as_physics(physics: str | Mapping | PhysicsConfig) -> PhysicsConfig:
    if isinstance(physics, str):
        return PhysicsConfig.from_name(physics)
    return _as_dataclass(PhysicsConfig, physics, "physics")


def _as_dataclass(cls, value, what: str):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown {what} key(s) {unknown}; known: {sorted(known)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})


def _capsule_tuple(cols) -> tuple[torch.Tensor, ...]:
    return cols.capsule_a, cols.capsule_b, cols.capsule_radius, cols.capsule_active


def _pad(index_lists: Sequence[torch.Tensor], repeat_last: bool = False):
    """Stacks index tensors of different lengths, ``(B, N, ...)`` and a mask ``(B, N)``."""
    n = max(len(t) for t in index_lists)
    out, mask = [], []
    for t in index_lists:
        t = torch.as_tensor(t, dtype=torch.long)
        edge = t[-1:] if repeat_last else t[:1]
        out.append(torch.cat([t, edge.expand(n - len(t), *t.shape[1:])]))
        mask.append(torch.arange(n) < len(t))
    return torch.stack(out), torch.stack(mask)


__all__ = ["DressingEnv", "PhysicsConfig", "garment_placement", "load_env_config"]
