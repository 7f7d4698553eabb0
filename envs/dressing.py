"""The batched robot-assisted dressing environment, a TorchRL ``EnvBase``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, ExcludeTransform, TransformedEnv
from tqdm import tqdm

from .cloth import axis_angle_to_quat, quat_mul
from .config import (
    ClothConfig,
    Episode,
    PhysicsConfig,
    ScenarioConfig,
    SensorConfig,
    TaskConfig,
    as_physics,
    split_options,
)
from .garments import _frame_quat, garment_placement
from .pointcloud import PointCloudSensor, assemble_cloud, sample_capsule_surface
from .scene_batch import SceneBatch
from .settled import SettledCache, settle, solver_version
from .slots import GarmentSlots
from .task import (
    DressingTask,
    armhole,
    capsule_distance,
    dressed_distance,
    polyline_face_crossings,
    polyline_lengths,
    push_out_of_capsules,
)

ARM_CAPSULES = (2, 3, 4)  # Body capsules upper arm, forearm, hand: the arm cloud's
TIP_CLEARANCE = 0.01  # m beyond the hand's radius behind the fingertip: arm_through_cloth
DT = 0.1  # s per env step

POLICY_KEYS = (
    "pointcloud", "point_class", "point_mask", "ee_force", "force_history",
    "gripper_pos", "gripper_quat",
)  # fmt: skip
PRIVILEGED_KEYS = (
    "arm_polyline", "armhole_center", "armhole_normal", "region", "body", "garment",
    "elastic_scale",
)  # fmt: skip
METRIC_KEYS = (
    "dressed_ratio", "max_dressed_ratio", "success", "safety_stop", "arm_force", "force",
    "force_violation", "cost", "arm_through_cloth",
)  # fmt: skip


class DressingEnv(EnvBase):
    """Robot-assisted dressing of one arm, batched over ``num_envs`` SAPIEN scenes.

    **Task Description.** A robot gripper holds a garment (a hospital gown or a
    cardigan) by the shoulder seam of its armhole; the person's arm, a kinematic body
    of capsules in a SAPIEN scene, is held still in a pose. The robot must pull the
    sleeve from the fingertip up to the shoulder by moving its gripper: each action is
    a 6D delta, translation (``max_translation`` metres per unit) and axis-angle
    rotation (``max_rotation_deg`` per unit), in the world frame, at 10 steps per
    second. The cloth is the batched XPBD solver of :mod:`fcvp_rl.envs.cloth`
    colliding with every collision shape of the scene (read from SAPIEN each step, so
    added shapes collide too); the gripper entity is excluded. The gripper's
    commanded position stops ``gripper_margin`` outside the body. The task (reward,
    success, the safety stop, the episode rule) is :class:`~fcvp_rl.envs.task.DressingTask`.

    **Randomizations.** Per slot and per reset, from the slot's own seeded generator:
    the body (uniformly over ``regions`` x ``body_indices``: 4 arm-pose regions x 45
    procedural shapes), the garment (over ``garments``; any slot can hold any garment)
    and its elastic scale (over ``elastic_scales``); or the next :class:`Episode` of
    the ``episodes`` schedule, walked in order slot by slot. Sensor noise (if the
    camera has any). The garment is placed with its armhole around the fingers and
    settles under gravity, held by the gripper, for ``settle_steps`` steps; settled
    states are cached per (episode, physics) (:class:`~fcvp_rl.envs.settled.SettledCache`),
    so a repeated reset costs no simulation.

    **Success Conditions.** ``success`` once ``dressed_ratio >= success_ratio`` (the
    armhole has passed the elbow and most of the upper arm) has been reached; a
    metric: the episode runs to ``horizon`` (``truncated``). Only the hard safety stop,
    ``force > safety_limit`` (15 N, as in the paper's human study), terminates early
    (or success, with ``end_on_success=True``).

    **Forces.** ``ee_force``: the force the garment exerts on the gripper, as a wrist
    sensor reads it, tared at reset (the settled garment's weight is subtracted).
    ``arm_force``: the sum of contact force magnitudes (normal and friction) on all
    body colliders. ``force`` is the constrained quantity: ``arm_force`` or
    ``|ee_force|`` (``force_key``). ``cost``: ``max(0, force - tau)`` (``"hinge"``) or
    ``1[force > tau]`` (``"indicator"``); ``force_violation`` is always the hinge.
    ``force_history``: the past ``history`` ``ee_force`` readings, newest last, zeros
    before an episode's first step.

    **Keys** come in three groups (:attr:`policy_keys`, :attr:`privileged_keys`,
    :attr:`metric_keys`): what a real robot senses, simulator ground truth for
    scripted teachers and asymmetric critics, and the quantities rewards, costs and
    evaluation use. :meth:`policy_view` hides all but the first.

    **Actions.** ``(6,)`` in ``[-1, 1]``. Out-of-range actions are clipped to the box;
    NaN/inf or a wrong shape raises ``ValueError`` before anything moves.

    Args:
        num_envs: batch size ``B``.
        physics: a physics set name (``configs/env/<name>.yaml``), a mapping or a
            :class:`~fcvp_rl.envs.config.PhysicsConfig`.
        scenario: :class:`~fcvp_rl.envs.config.ScenarioConfig` (bodies, garments,
            schedules, settling) or its fields.
        task: :class:`~fcvp_rl.envs.config.TaskConfig` (horizon, ``tau``, safety stop,
            reward, action scale) or its fields.
        sensor: :class:`~fcvp_rl.envs.config.SensorConfig` (camera, cloud sizes,
            force history) or its fields.
        cloth: :class:`~fcvp_rl.envs.config.ClothConfig` (substeps, backend, threads)
            or its fields.
        seed: seed of per-slot randomization.
        device: torch device.
        **options: any field of the four groups by name (``garments=``, ``tau=``,
            ``substeps=``, ...), over the group's value; an unknown name is an error.

    Examples:
        >>> env = DressingEnv(num_envs=2, garments=("gown",), regions=(0,), settle_steps=2)
        >>> td = env.rollout(3)
        >>> td["next", "pointcloud"].shape
        torch.Size([2, 3, 385, 3])
        >>> "arm_polyline" in env.policy_view().reset().keys()
        False
    """

    metadata = {"render_modes": [], "render_fps": 10}
    policy_keys = POLICY_KEYS
    privileged_keys = PRIVILEGED_KEYS
    metric_keys = METRIC_KEYS

    def __init__(
        self,
        num_envs: int = 1,
        physics: str | Mapping | PhysicsConfig = "sim_a",
        scenario: ScenarioConfig | Mapping | None = None,
        task: TaskConfig | Mapping | None = None,
        sensor: SensorConfig | Mapping | None = None,
        cloth: ClothConfig | Mapping | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
        **options,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        cfg = split_options({"scenario": scenario, "task": task, "sensor": sensor, "cloth": cloth},
                            options)  # fmt: skip
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.physics = as_physics(physics)
        self.scenario, self.task_config = cfg["scenario"], cfg["task"]
        self.sensor_config, self.cloth_config = cfg["sensor"], cfg["cloth"]
        self.num_envs, dev = num_envs, self.device
        self.task = DressingTask(self.task_config, num_envs, dev)
        self.max_translation = self.task_config.max_translation
        self.max_rotation = math.radians(self.task_config.max_rotation_deg)
        self.slots = GarmentSlots(
            self.scenario.garment_names, self.physics, self.cloth_config, DT, dev
        )
        garments = self.scenario.garments
        self.slots.use([(garments[i % len(garments)], 1.0) for i in range(num_envs)])
        self.world = SceneBatch(num_envs, self.scenario.body_seed, dev)
        self.episodes: list[Episode | None] = [None] * num_envs
        self.sensor = PointCloudSensor(
            self.sensor_config.camera,
            num_points=self.sensor_config.garment_points,
            voxel_size=self.sensor_config.voxel_size,
            device=dev,
        )
        self.num_points = self.sensor_config.num_points
        self.cache = SettledCache(self._fingerprint())
        B, A, N = num_envs, self.sensor_config.arm_points, self.sensor_config.history
        self._state = self.solver.init_state()
        self._tare = torch.zeros(B, 3, device=dev)
        self._arm_cloud = torch.zeros(B, A, 3, device=dev)
        self._polyline = torch.zeros(B, 4, 3, device=dev)
        self._tip_clearance = torch.zeros(B, device=dev)
        self._history = torch.zeros(B, N, 3, device=dev)
        self._make_specs()
        self._set_seed(seed)

    @property
    def solver(self):
        """The cloth solver of the slots' current garments."""
        return self.slots.solver

    @property
    def scenes(self) -> list:
        """The SAPIEN scenes, one per slot; call :meth:`refresh_colliders` after adding
        an entity (a chair, a robot link): it then collides with the cloth. Moving an
        entity needs no call, poses are read every step."""
        return self.world.scenes

    def refresh_colliders(self) -> None:
        """Walks the SAPIEN scenes for collision shapes again on the next step."""
        self.world.refresh()

    # ------------------------------------------------------------------ specs and views

    def _make_specs(self) -> None:
        B, Np, N, dev = self.num_envs, self.num_points, self.sensor_config.history, self.device

        def vec(*shape, dtype=torch.float32):
            return Unbounded(shape=(B, *shape), dtype=dtype, device=dev)

        unit = Bounded(0, 1, shape=(B, 1), dtype=torch.float32, device=dev)
        shapes = {
            "pointcloud": vec(Np, 3),
            "point_class": Bounded(0, 1, shape=(B, Np, 3), dtype=torch.float32, device=dev),
            "point_mask": vec(Np, dtype=torch.bool),
            "ee_force": vec(3),
            "force_history": vec(N, 3),
            "gripper_pos": vec(3),
            "gripper_quat": vec(4),
            "arm_polyline": vec(4, 3),
            "armhole_center": vec(3),
            "armhole_normal": vec(3),
            "region": vec(1, dtype=torch.long),
            "body": vec(1, dtype=torch.long),
            "garment": vec(1, dtype=torch.long),
            "elastic_scale": vec(1),
            "dressed_ratio": unit,
            "max_dressed_ratio": unit.clone(),
            "success": vec(1, dtype=torch.bool),
            "safety_stop": vec(1, dtype=torch.bool),
        }
        shapes.update({k: vec(1) for k in METRIC_KEYS if k not in shapes})
        self.observation_spec = Composite(shapes, shape=(B,), device=dev)
        self.action_spec = Bounded(-1, 1, shape=(B, 6), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded(shape=(B, 1), dtype=torch.float32, device=dev)
        flag = Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(B,), device=dev
        )

    def policy_view(self, keep: Sequence[str] = ()) -> TransformedEnv:
        """This env with only what a real robot senses: privileged and metric keys removed.

        Args:
            keep: metric keys a learner needs as a training signal (``"cost"`` for
                safe RL), kept beside ``reward`` and the done flags.
        """
        hidden = [k for k in (*PRIVILEGED_KEYS, *METRIC_KEYS) if k not in keep]
        return TransformedEnv(self, ExcludeTransform(*hidden))

    def _use_episodes(self, episodes: Mapping[int, Episode]) -> None:
        """Puts each slot's episode in place: its body in the scene, its garment in the solver."""
        for i, ep in episodes.items():
            self.world.set_body(i, ep.region, ep.body)
            self.episodes[i] = ep
        self.slots.use([m if e is None else (e.garment, e.elastic_scale)
                        for e, m in zip(self.episodes, self.slots.mix, strict=True)])  # fmt: skip

    # ------------------------------------------------------------------ seeding and schedules

    def _set_seed(self, seed: int | None) -> None:
        seed = 0 if seed is None else int(seed)
        self._rngs = [torch.Generator().manual_seed(seed * 7919 + i) for i in range(self.num_envs)]
        self._noise_rng = torch.Generator(device=self.device).manual_seed(seed)
        self._schedule = 0

    def _next_episode(self, i: int) -> Episode:
        s = self.scenario
        if s.episodes is not None:
            episode = s.episodes[self._schedule % len(s.episodes)]
            self._schedule += 1
            return episode

        def pick(options):
            return options[int(torch.randint(len(options), (1,), generator=self._rngs[i]))]

        region, body = pick(s.regions), pick(s.body_indices)
        return Episode(region, body, pick(s.garments), pick(s.elastic_scales))

    # ------------------------------------------------------------------ settling and reset

    def _placed(self, envs: list[int]) -> TensorDict:
        """The current state with the garments of ``envs`` placed on their bodies, at rest."""
        pos, grip_quat = self._state["pos"].clone(), self._state["target_quat"].clone()
        rest = self.solver.model.rest_positions
        for i in envs:
            rot, shift = garment_placement(self.world.bodies[i], self.scenario.insert_depth)
            pos[i] = rest[i] @ rot.T.to(self.device) + shift.to(self.device)
            grip_quat[i] = _frame_quat(rot).to(self.device)
        keep = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        keep[envs] = True
        return self.solver.init_state(pos=pos, grip_quat=grip_quat).where(keep, self._state)

    def _settle(self, envs: list[int]) -> None:
        """Places and settles the garments of ``envs`` on their bodies, filling the cache."""
        cols = self.world.colliders()
        state, tare, contact = settle(
            self.solver, self._placed(envs), cols, self.world.body_slots, self.scenario.settle_steps
        )
        for i in envs:
            self.cache[self._cache_key(i)] = (state[i].clone(), tare[i].clone(), contact[i].clone())

    def _cache_key(self, i: int) -> tuple[Episode, PhysicsConfig]:
        return self.episodes[i], self.physics

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            envs = list(range(self.num_envs))
        else:
            envs = torch.nonzero(mask.reshape(self.num_envs)).flatten().tolist()
        self._use_episodes({i: self._next_episode(i) for i in envs})
        missing = [i for i in envs if self._cache_key(i) not in self.cache]
        if missing:
            self._settle(missing)
        contact = torch.zeros(self.num_envs, device=self.device)
        for i in envs:
            self._state[i], self._tare[i], contact[i] = self.cache[self._cache_key(i)]
            body = self.world.bodies[i]
            self._polyline[i] = body.arm_polyline.to(self.device)
            self._tip_clearance[i] = float(body.capsule_radius[ARM_CAPSULES[-1]]) + TIP_CLEARANCE
        idx = torch.tensor(envs, device=self.device)
        self.task.reset(idx)
        self._history[idx] = 0.0
        arm = [self.world.bodies[i] for i in envs]
        caps = list(ARM_CAPSULES)
        self._arm_cloud[idx] = sample_capsule_surface(
            torch.stack([b.capsule_a[caps] for b in arm]).to(self.device),
            torch.stack([b.capsule_b[caps] for b in arm]).to(self.device),
            torch.stack([b.capsule_radius[caps] for b in arm]).to(self.device),
            torch.ones(len(envs), len(caps), dtype=torch.bool, device=self.device),
            self.sensor_config.arm_points,
            generator=self._noise_rng,
        )
        self.world.move_grippers(self._state["grip_pos"], self._state["target_quat"])
        out = self._observe(self.world.colliders(), self._tare, contact, advance=False)
        del out["reward"]
        for key in ("done", "terminated", "truncated"):
            out[key][idx] = False
        return out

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
        cols = self.world.colliders()
        state = self._state
        target = state["target_pos"] + self.max_translation * action[:, :3]
        margin = self.task_config.gripper_margin
        target = push_out_of_capsules(target, *_capsule_tuple(cols), margin)
        quat = quat_mul(axis_angle_to_quat(self.max_rotation * action[:, 3:]), state["target_quat"])
        self._state, forces = self.solver.step(state, target, quat, cols)
        self.world.move_grippers(self._state["grip_pos"], self._state["target_quat"])
        contact = (forces["contact_force_mag"] * self.world.body_slots).sum(-1)
        return self._observe(cols, forces["pin_force"], contact, advance=True)

    def _observe(self, cols, pin_force, contact, advance: bool) -> TensorDict:
        state, slot = self._state, self.slots.tables
        pos = state["pos"]
        ee_force = pin_force - self._tare
        if advance:
            self._history = torch.cat([self._history[:, 1:], ee_force.unsqueeze(1)], 1)
        ring = pos.gather(1, slot["ring"].unsqueeze(-1).expand(-1, -1, 3))
        centre, normal, _ = armhole(ring, slot["ring_weight"], slot["ring_sign"])
        poly = self._polyline
        dressed = dressed_distance(poly, ring, centre, normal)
        _, cum = polyline_lengths(poly)
        metrics = self.task.evaluate(dressed, cum[:, -1], ee_force, contact, advance)
        capsules = _capsule_tuple(cols)
        reward = self.task.compute_dense_reward(
            metrics,
            dressed,
            (poly[:, 0] - centre).norm(dim=-1),
            cum[:, 2],  # fingertip -> wrist -> elbow
            capsule_distance(state["grip_pos"], *capsules),
        )
        # from behind the fingertip's rounded end: cloth capping the fingertip (pushed
        # along, as it should be) is not cloth the hand has poked through
        tip = poly[:, 1] - poly[:, 0]
        inner = poly.clone()
        inner[:, 0] = poly[:, 0] + self._tip_clearance.unsqueeze(-1) * tip / tip.norm(
            dim=-1, keepdim=True
        )
        pierced = polyline_face_crossings(inner, pos, slot["triangles"], slot["tri_mask"])
        # the sensor sees real particles only: padding takes the env's first particle
        seen = torch.where(slot["particle_mask"].unsqueeze(-1), pos, pos[:, :1])
        garment = self.sensor.garment_cloud(
            seen, slot["triangles"], slot["tri_mask"], capsules, generator=self._noise_rng
        )
        arm_mask = torch.ones(self._arm_cloud.shape[:2], dtype=torch.bool, device=self.device)
        cloud, point_class, point_mask = assemble_cloud(
            garment, (self._arm_cloud, arm_mask), state["grip_pos"]
        )
        episodes = self.episodes
        ids = torch.tensor([[e.region, e.body] for e in episodes], device=self.device)
        return TensorDict(
            {
                "pointcloud": cloud,
                "point_class": point_class,
                "point_mask": point_mask,
                "ee_force": ee_force,
                "force_history": self._history.clone(),
                "gripper_pos": state["grip_pos"].clone(),
                "gripper_quat": state["target_quat"].clone(),
                "arm_polyline": poly.clone(),
                "armhole_center": centre,
                "armhole_normal": normal,
                "region": ids[:, :1],
                "body": ids[:, 1:],
                "garment": slot["garment"].unsqueeze(-1),
                "elastic_scale": torch.tensor(
                    [[e.elastic_scale] for e in episodes], device=self.device
                ),
                **metrics,
                "arm_through_cloth": pierced.float().unsqueeze(-1),
                "reward": reward,
                **self.task.dones(metrics),
            },
            batch_size=[self.num_envs],
            device=self.device,
        )

    # ------------------------------------------------------------------ extras

    @property
    def garment_state(self) -> TensorDict:
        """The cloth solver's current state (positions, velocities, gripper), batch ``[B]``."""
        return self._state

    def settle_all(self) -> int:
        """Settles every episode this env can reset to, filling the cache.

        Episodes are the ``episodes`` schedule or every combination of ``regions`` x
        ``body_indices`` x ``garments`` x ``elastic_scales``, ``B`` at a time. The slots'
        current episodes and cloth states are put back afterwards, so the env goes on
        as it was. Pair it with :meth:`save_settled` to pay this once.

        Returns:
            The number of states settled (0 when all were cached already).
        """
        s = self.scenario
        todo = s.episodes or [
            Episode(r, b, g, e)
            for r in s.regions
            for b in s.body_indices
            for g in s.garments
            for e in s.elastic_scales
        ]
        todo = list(dict.fromkeys(e for e in todo if (e, self.physics) not in self.cache))
        before, mix, state = list(self.episodes), self.slots.mix, self._state.clone()
        B = self.num_envs
        for start in tqdm(range(0, len(todo), B), desc="settle", leave=False):
            chunk = todo[start : start + B]
            self._use_episodes(dict(enumerate(chunk)))
            self._settle(list(range(len(chunk))))
        if todo:  # put the slots back as they were (a slot never reset stays unset)
            self._use_episodes({i: e for i, e in enumerate(before) if e is not None})
            self.episodes = before
            self.slots.use(mix)
            self._state = state
        return len(todo)

    def _fingerprint(self) -> dict:
        """Everything besides the cache key that a settled state depends on."""
        return {
            "body_seed": self.scenario.body_seed,
            "insert_depth": self.scenario.insert_depth,
            "settle_steps": self.scenario.settle_steps,
            "substeps": self.cloth_config.substeps,
            "iterations": self.cloth_config.iterations,
            "cloth_backend": self.solver.backend,  # equal physics, not equal rounding
            "dt": DT,
            "solver_version": solver_version(),
            "garments": {n: asdict(g.spec) for n, g in self.slots.garments.items()},
        }

    def save_settled(self, path: str | Path) -> int:
        """Writes the settled-state cache to ``path`` atomically; returns its size."""
        return self.cache.save(path)

    def load_settled(self, path: str | Path) -> int:
        """Adds the settled states saved by :meth:`save_settled` to the cache.

        Raises:
            ValueError: if the file is unreadable or was written by an env whose
                settling differs (body seed, insert depth, settle steps, substeps,
                iterations, cloth backend, dt, the solver's source or a garment's spec);
                the cache is left unchanged.
        """
        return self.cache.load(path, self.device)


def _capsule_tuple(cols) -> tuple[torch.Tensor, ...]:
    return cols.capsule_a, cols.capsule_b, cols.capsule_radius, cols.capsule_active


__all__ = [
    "METRIC_KEYS",
    "POLICY_KEYS",
    "PRIVILEGED_KEYS",
    "DressingEnv",
]
