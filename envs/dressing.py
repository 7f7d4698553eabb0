"""The batched robot-assisted dressing environment, a TorchRL ``EnvBase``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, ExcludeTransform, TransformedEnv
from tqdm import tqdm

from .bodies import pose_arm
from .cloth import axis_angle_to_quat, quat_mul
from .config import (
    ALL_GARMENTS,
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
from .keys import ACTION_DIM, METRIC_KEYS, POLICY_KEYS, PRIVILEGED_KEYS, observation_spec
from .motion import carry_with_capsules, joint_angles, plan_motion
from .pointcloud import PointCloudSensor, assemble_cloud, sample_capsule_surface
from .scene_batch import HAND, SceneBatch
from .settled import SettledCache, fingerprint, settle
from .slots import GarmentSlots
from .task import DressingTask, arm_through_cloth, capsule_distance, push_out_of_capsules

DT = 0.1  # s per env step


class DressingEnv(EnvBase):
    """Robot-assisted dressing of one arm, batched over ``num_envs`` SAPIEN scenes.

    **Task Description.** A robot gripper holds a garment (a hospital gown or a
    cardigan) by the shoulder seam of its armhole; the person's arm, kinematic capsules
    in a SAPIEN scene, is held still in a pose, or moves during the episode
    (``motion``: a drift, a lift or a tremor of the shoulder and elbow,
    :mod:`fcvp_rl.envs.motion`; the cloth takes the capsules as moving colliders, and
    the arm polyline, the dressed ratio and the arm cloud follow them). The robot pulls
    the sleeve from the fingertip to the shoulder: each action is a 6D world-frame
    delta, translation (``max_translation`` m per unit) and axis-angle rotation
    (``max_rotation_deg`` per unit), at 10 steps/s; the commanded position stops
    ``gripper_margin`` outside the body. The cloth (:mod:`fcvp_rl.envs.cloth`) collides
    with every collision shape of the scene but the gripper, read from SAPIEN each step.
    Reward, success, the safety stop and the episode rule are
    :class:`~fcvp_rl.envs.task.DressingTask`'s.

    **Randomizations.** Per slot and reset, from the slot's seeded generator: the body
    (``regions`` x ``body_indices``: 4 arm poses x 54 shapes), the garment (any slot
    holds any of ``garments``) and its elastic scale, and what a moving arm's motion
    draws (its ``motion_seed``); or the next :class:`Episode` of the ``episodes``
    schedule, slot by slot. The garment is placed with its armhole
    around the fingers and settles, held, for ``settle_steps``; settled states are
    cached per (episode, physics), so a repeated reset costs no simulation.

    **Success Conditions.** ``success`` once ``dressed_ratio >= success_ratio`` has
    been reached (the armhole past the elbow, up most of the upper arm); a metric,
    the episode runs to ``horizon``. Only the safety stop, ``force > safety_limit``
    (15 N, as in the paper's study), terminates early (or success, ``end_on_success``).

    **Forces.** ``ee_force``: what the garment exerts on the gripper (a wrist sensor),
    tared at reset; ``force_history`` its last ``history`` readings, newest last, zeros
    before the first step. ``arm_force``: the summed contact force magnitudes on the
    body. ``force`` (constrained): ``arm_force`` or ``|ee_force|`` (``force_key``);
    ``cost``: ``max(0, force - tau)`` or ``1[force > tau]`` (``cost_type``).

    **Keys** form three groups, :attr:`policy_keys` (what a real robot senses),
    :attr:`privileged_keys` (ground truth) and :attr:`metric_keys`
    (:mod:`fcvp_rl.envs.keys`); :meth:`policy_view` hides all but the first.
    Actions outside ``[-1, 1]`` are clipped; NaN/inf or a wrong shape raises.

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
        self.motion = self.scenario.motion
        self.motion.check_substeps(DT, self.cloth_config.substeps)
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
        self.cache = SettledCache(
            fingerprint(self.scenario, self.cloth_config, self.solver.backend, DT, self.slots)
        )
        B, A, N = num_envs, self.sensor_config.arm_points, self.sensor_config.history
        self._state = self.solver.init_state()
        self._tare = torch.zeros(B, 3, device=dev)
        self._arm_cloud = torch.zeros(B, A, 3, device=dev)
        self._polyline = torch.zeros(B, 4, 3, device=dev)
        self._hand_radius = torch.zeros(B, device=dev)
        self._history = torch.zeros(B, N, 3, device=dev)
        # a moving arm: each slot's body (shoulder, segment lengths, own pose), its
        # motion's plan, and its arm capsules (axes, radii) as posed now
        f64 = {"dtype": torch.float64, "device": dev}
        self._shoulder, self._segments = torch.zeros(B, 3, **f64), torch.zeros(B, 3, **f64)
        self._joints0, self._plan = torch.zeros(B, 3, **f64), torch.zeros(B, 5, **f64)
        self._arm_axes = torch.zeros(B, 2, 3, 3, device=dev)
        self._arm_radius = torch.zeros(B, 3, device=dev)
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
        B, dev = self.num_envs, self.device
        self.observation_spec = observation_spec(
            B, self.num_points, self.sensor_config.history, dev
        )
        self.action_spec = Bounded(-1, 1, shape=(B, ACTION_DIM), dtype=torch.float32, device=dev)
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
        """Puts each slot's episode in place: its body in the scene (a moving arm in its
        own pose, its motion planned), its garment in the solver."""
        for i, ep in episodes.items():
            self.world.set_body(i, ep.region, ep.body)
            self.episodes[i] = ep
        self.slots.use([m if e is None else (e.garment, e.elastic_scale)
                        for e, m in zip(self.episodes, self.slots.mix, strict=True)])  # fmt: skip
        if self.motion.moving and episodes:
            self._plan_motion(list(episodes))

    # ------------------------------------------------------------------ the moving arm

    def _plan_motion(self, envs: list[int]) -> None:
        """Draws the motion of the episodes of ``envs`` and poses their arms as built."""
        dev = self.device
        for i in envs:
            body, ep = self.world.bodies[i], self.episodes[i]
            self._shoulder[i] = body.shoulder.to(dev, torch.float64)
            self._segments[i] = body.arm_segments.to(dev)
            self._joints0[i] = body.joints.to(dev)
            self._plan[i] = plan_motion(self.motion, ep.region, body.joints, ep.motion_seed, DT)
        a, b, r = self.world.arm_capsules(envs)
        self.world.move_arms(envs, a, b)
        idx = torch.tensor(envs, device=dev)
        self._arm_axes[idx] = torch.stack([a, b], 1)
        self._arm_radius[idx] = r

    def _pose_arms(self, envs: list[int], steps: torch.Tensor, carry_cloud: bool) -> None:
        """Poses the moving arms of ``envs`` where their motion has them ``steps`` ``(n,)``
        steps into the episode: the SAPIEN capsules, the polyline and (``carry_cloud``)
        the arm cloud, which moves with its capsules."""
        idx = torch.tensor(envs, device=self.device)
        t = steps.to(torch.float64) * DT
        q = joint_angles(self.motion.family, self._joints0[idx], self._plan[idx], t)
        a, b, line = (
            x.float() for x in pose_arm(self._shoulder[idx], self._segments[idx],
                                        self._hand_radius[idx], q)
        )  # fmt: skip
        # at step 0 the arm is exactly as built (the kinematics would round it otherwise)
        still = (steps == 0).view(-1, 1, 1)
        a0, b0, _ = self.world.arm_capsules(envs)
        built = torch.stack([self.world.bodies[i].arm_polyline for i in envs]).to(self.device)
        a, b = torch.where(still, a0, a), torch.where(still, b0, b)
        line = torch.where(still, built, line)
        if carry_cloud:
            old = self._arm_axes[idx]
            self._arm_cloud[idx] = carry_with_capsules(
                self._arm_cloud[idx], old[:, 0], old[:, 1], self._arm_radius[idx], a, b
            )
        self.world.move_arms(envs, a, b)
        self._arm_axes[idx] = torch.stack([a, b], 1)
        self._polyline[idx] = line

    # ------------------------------------------------------------------ seeding and schedules

    def _set_seed(self, seed: int | None) -> None:
        seed = 0 if seed is None else int(seed)
        self._rngs = [torch.Generator().manual_seed(seed * 7919 + i) for i in range(self.num_envs)]
        self._noise_rng = torch.Generator(device=self.device).manual_seed(seed)
        self._schedule = 0

    def _next_episode(self, i: int) -> Episode:
        schedule = self.scenario.episodes
        if schedule is None:
            return self.scenario.sample(self._rngs[i])
        self._schedule += 1
        return schedule[(self._schedule - 1) % len(schedule)]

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
        return self.episodes[i].settled_key, self.physics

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
            self._hand_radius[i] = float(body.capsule_radius[HAND])
        idx = torch.tensor(envs, device=self.device)
        self.task.reset(idx)
        self._history[idx] = 0.0
        a, b, r = self.world.arm_capsules(envs)
        on = torch.ones(r.shape, dtype=torch.bool, device=self.device)
        n = self.sensor_config.arm_points
        self._arm_cloud[idx] = sample_capsule_surface(a, b, r, on, n, generator=self._noise_rng)
        self.world.move_grippers(self._state["grip_pos"], self._state["target_quat"])
        out = self._observe(self.world.colliders(), self._tare, contact, advance=False)
        del out["reward"]
        for key in ("done", "terminated", "truncated"):
            out[key][idx] = False
        return out

    # ------------------------------------------------------------------ step

    def _check_action(self, action: torch.Tensor) -> torch.Tensor:
        if action.shape != (self.num_envs, ACTION_DIM):
            raise ValueError(
                f"action must have shape ({self.num_envs}, {ACTION_DIM}), got {tuple(action.shape)}"
            )
        bad = ~torch.isfinite(action).all(-1)
        if bool(bad.any()):
            raise ValueError(f"action is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}")
        return action.clamp(-1, 1)  # out-of-range actions are clipped to the action box

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._check_action(tensordict.get("action").to(self.device, torch.float32))
        cols = self.world.colliders()
        if self.motion.moving:  # the arm moves to its next pose over this step
            self._pose_arms(list(range(self.num_envs)), self.task.steps + 1, carry_cloud=True)
            cols = self.world.colliders().moved_from(cols, DT)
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
        poly = self._polyline
        metrics, geometry = self.task.evaluate(
            poly, ring, slot["ring_weight"], slot["ring_sign"], ee_force, contact, advance
        )
        capsules = _capsule_tuple(cols)
        gap = capsule_distance(state["grip_pos"], *capsules)
        reward = self.task.compute_dense_reward(metrics, geometry, gap)
        pierced = arm_through_cloth(
            poly, self._hand_radius, pos, slot["triangles"], slot["tri_mask"]
        )
        # the sensor sees real particles only: padding takes the env's first particle
        seen = torch.where(slot["particle_mask"].unsqueeze(-1), pos, pos[:, :1])
        # the partial view: the arm points the camera sees now, from the garment's depths
        arm = self._arm_cloud if self.sensor_config.arm_view == "partial" else None
        observed = self.sensor.garment_cloud(
            seen, slot["triangles"], slot["tri_mask"], capsules, generator=self._noise_rng, arm=arm
        )
        garment = observed[:2]
        if arm is None:
            arm_mask = torch.ones(self._arm_cloud.shape[:2], dtype=torch.bool, device=self.device)
        else:
            arm_mask = observed[2]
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
                "armhole_center": geometry["armhole_center"],
                "armhole_normal": geometry["armhole_normal"],
                "region": ids[:, :1],
                "body": ids[:, 1:],
                "garment": slot["garment"].unsqueeze(-1),
                "elastic_scale": torch.tensor(
                    [[e.elastic_scale] for e in episodes], device=self.device
                ),
                **metrics,
                "arm_through_cloth": pierced,
                "arm_visible_share": arm_mask.float().mean(-1, keepdim=True),
                "reward": reward,
                **self.task.dones(metrics),
            },
            batch_size=[self.num_envs],
            device=self.device,
        )

    # ------------------------------------------------------------------ state

    def get_state(self) -> TensorDict:
        """Everything that determines each slot's future, batch ``[B]`` (after ManiSkill's
        ``get_state_dict``): :meth:`set_state` puts it back, here or in another env.

        Entries: ``cloth`` (the solver state, :attr:`garment_state`: positions,
        velocities, the gripper body, the grasp and the last command), ``tare`` ``(3,)``,
        ``force_history`` ``(N, 3)``, ``arm_cloud`` ``(A, 3)`` (sampled at reset),
        ``task`` (the episode statistics of :class:`~fcvp_rl.envs.task.DressingTask`:
        ``steps``, ``max_ratio``), ``episode`` (``region``, ``body``, ``garment`` (its
        index in :data:`~fcvp_rl.envs.config.ALL_GARMENTS`), ``elastic_scale``, float64
        so it returns exactly, ``motion_seed``) and the random streams. A moving arm's
        state is its motion (the episode's ``motion_seed`` under the env's ``motion``)
        at the step ``steps``: :meth:`set_state` poses it there; the arm cloud moves
        with it and is saved as it is now. Of those, ``episode_rng`` is each
        slot's own generator (what its next reset samples); ``noise_rng`` (the sensor's
        generator: point cloud noise, dropout, subsampling, the arm cloud at reset) and
        ``schedule`` (the position in the ``episodes`` schedule) belong to the whole
        batch: the sensor draws once for all slots, so a slot's cloud can depend on the
        others whenever it draws. Those two are stored in every row alike, and only a
        restore of all slots puts them back.

        The arm polyline and the hand radius follow from the episode's body (and its
        motion), the garment
        tables from its garment; the cache of settled states is no slot's state.

        Returns:
            A new TensorDict (no view of the env's tensors), on the env's device.

        Raises:
            RuntimeError: before the first reset (a slot without an episode).

        Examples:
            >>> env = DressingEnv(num_envs=2, garments=("gown",), regions=(0,), settle_steps=2)
            >>> td = env.reset()
            >>> state = env.get_state()
            >>> state.batch_size, state["cloth", "pos"].shape[-1]
            (torch.Size([2]), 3)
        """
        if any(e is None for e in self.episodes):
            raise RuntimeError("get_state: reset the env first (a slot holds no episode)")
        B, dev = self.num_envs, self.device
        eps = self.episodes

        def rows(generator: torch.Generator) -> torch.Tensor:
            return generator.get_state().to(dev).expand(B, -1).clone()

        return TensorDict(
            {
                "cloth": self._state.clone(),
                "tare": self._tare.clone(),
                "force_history": self._history.clone(),
                "arm_cloud": self._arm_cloud.clone(),
                "task": TensorDict(
                    steps=self.task.steps.clone(),
                    max_ratio=self.task.max_ratio.clone(),
                    batch_size=[B],
                ),
                "episode": TensorDict(
                    region=torch.tensor([e.region for e in eps], device=dev),
                    body=torch.tensor([e.body for e in eps], device=dev),
                    garment=torch.tensor([ALL_GARMENTS.index(e.garment) for e in eps], device=dev),
                    elastic_scale=torch.tensor(
                        [e.elastic_scale for e in eps], dtype=torch.float64, device=dev
                    ),
                    motion_seed=torch.tensor([e.motion_seed for e in eps], device=dev),
                    batch_size=[B],
                ),
                "episode_rng": torch.stack([g.get_state() for g in self._rngs]).to(dev),
                "noise_rng": rows(self._noise_rng),
                "schedule": torch.full((B,), self._schedule, device=dev),
            },
            batch_size=[B],
            device=dev,
        )

    def set_state(
        self, state: TensorDictBase, envs: Sequence[int] | torch.Tensor | None = None
    ) -> None:
        """Puts a :meth:`get_state` state back, into the same slots or others.

        Slot ``envs[j]`` takes row ``j`` of ``state``, its episode included: the slot's
        body is put in its SAPIEN scene and its garment in the solver, as a reset does
        (no settling: the cloth comes with the state). Stepping it then goes on as the
        saved slot went on, bit for bit, with the same actions. The batch's own streams
        (``noise_rng``, ``schedule``) are put back, from row 0, only when ``envs`` covers
        every slot: the other slots draw from them too. Call it between steps, as a
        reset; the next step's observation is of the restored state.

        Args:
            state: from :meth:`get_state` of an env with the same options (a slice or a
                gather of one: ``state[[0, 0, 0]]``), batch ``[len(envs)]``.
            envs: the slots to restore, distinct; ``None``: all, in order.

        Raises:
            ValueError: for a batch size that does not match ``envs``, repeated slots,
                shapes of another configuration or a garment this env does not hold.

        Examples:
            >>> import torch
            >>> env = DressingEnv(num_envs=3, garments=("gown",), settle_steps=2, substeps=10)
            >>> td = env.reset()
            >>> env.set_state(env.get_state()[[0, 0]], envs=[1, 2])  # slot 0, three times
            >>> out = env.step(td.set("action", torch.zeros(3, 6)))["next"]
            >>> bool((out["force"] == out["force"][0]).all())
            True
        """
        B, dev = self.num_envs, self.device
        idx = torch.arange(B) if envs is None else torch.as_tensor(envs, dtype=torch.long)
        idx = idx.flatten().cpu()
        if state.batch_size != (len(idx),):
            raise ValueError(
                f"set_state: a state of batch {tuple(state.batch_size)} for {len(idx)} slot(s)"
            )
        if len(set(idx.tolist())) != len(idx) or not all(0 <= i < B for i in idx.tolist()):
            raise ValueError(f"set_state: envs must be distinct slots of 0..{B - 1}, got {idx}")
        state = state.to(dev)
        ep = {k: v.tolist() for k, v in state["episode"].items()}
        episodes = {}
        for j, i in enumerate(idx.tolist()):
            garment = ALL_GARMENTS[ep["garment"][j]]
            if garment not in self.slots.garments:
                raise ValueError(
                    f"set_state: garment {garment!r} is not one of this env's "
                    f"{sorted(self.slots.garments)}"
                )
            episodes[i] = Episode(ep["region"][j], ep["body"][j], garment, ep["elastic_scale"][j],
                                  ep["motion_seed"][j])  # fmt: skip
        own = {"tare": self._tare, "force_history": self._history,
               "arm_cloud": self._arm_cloud, ("cloth", "pos"): self._state["pos"]}  # fmt: skip
        for key, tensor in own.items():
            if state.get(key).shape[1:] != tensor.shape[1:]:
                raise ValueError(
                    f"set_state: {key} of shape {tuple(state.get(key).shape[1:])}, this env's "
                    f"is {tuple(tensor.shape[1:])} (another configuration)"
                )
        self._use_episodes(episodes)
        at = idx.to(dev)
        self._state[at] = state["cloth"]
        self._tare[at] = state["tare"]
        self._history[at] = state["force_history"]
        self._arm_cloud[at] = state["arm_cloud"]
        self.task.steps[at] = state["task", "steps"]
        self.task.max_ratio[at] = state["task", "max_ratio"]
        rng = state["episode_rng"].cpu()
        for j, i in enumerate(idx.tolist()):
            self._rngs[i].set_state(rng[j].clone())
            body = self.world.bodies[i]
            self._polyline[i] = body.arm_polyline.to(dev)
            self._hand_radius[i] = float(body.capsule_radius[HAND])
        if self.motion.moving:
            self._pose_arms(idx.tolist(), self.task.steps[at], carry_cloud=False)
        if len(idx) == B:
            self._noise_rng.set_state(state["noise_rng"][0].cpu().clone())
            self._schedule = int(state["schedule"][0])
        self.world.move_grippers(self._state["grip_pos"], self._state["target_quat"])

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
        todo = [e for e in dict.fromkeys(e.settled_key for e in self.scenario.all_episodes())
                if (e, self.physics) not in self.cache]  # fmt: skip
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
            if self.motion.moving:  # the arms back where their episodes have them now
                envs = [i for i, e in enumerate(before) if e is not None]
                if envs:
                    self._pose_arms(envs, self.task.steps[envs], carry_cloud=False)
        return len(todo)

    def save_settled(self, path: str | Path) -> int:
        """Writes the settled-state cache to ``path`` atomically; returns its size."""
        return self.cache.save(path)

    def load_settled(self, path: str | Path) -> int:
        """Adds the settled states saved by :meth:`save_settled` to the cache.

        Raises:
            ValueError: if the file is unreadable or its settings differ (see
                :class:`~fcvp_rl.envs.settled.SettledCache`); the cache is left unchanged.
        """
        return self.cache.load(path, self.device)


def _capsule_tuple(cols) -> tuple[torch.Tensor, ...]:
    return cols.capsule_a, cols.capsule_b, cols.capsule_radius, cols.capsule_active


__all__ = ["DressingEnv"]
