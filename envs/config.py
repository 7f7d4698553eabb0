"""The dressing env's configuration: physics, scenario, task, sensor and cloth dataclasses.

:class:`~fcvp_rl.envs.dressing.DressingEnv` takes one of each (or a mapping of its
fields), and flat keywords (``garments=...``, ``tau=...``) that :func:`split_options`
routes to the group owning the field, so ``make_env("Dressing-v0", tau=2.0)`` and
the flat yaml files of ``configs/env/`` keep working.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import torch
from omegaconf import OmegaConf

from .bodies import BODIES_PER_REGION, REGIONS
from .cloth import ClothParams
from .garments import GARMENTS, Garment
from .motion import MotionConfig
from .pointcloud import CameraConfig
from .task import RewardConfig

ALL_GARMENTS = ("gown", "cardigan_1", "cardigan_2", "cardigan_3", "cardigan_4")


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
        return as_dataclass(cls, load_env_config(name)["physics"], "physics")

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


@dataclass(frozen=True)
class Episode:
    """What one episode of one env slot dresses: a body, a garment, its elasticity, and
    how the arm moves.

    Args:
        region: arm-pose region, ``0..3``.
        body: body shape within the region, ``0 .. BODIES_PER_REGION - 1``.
        garment: a garment name of :data:`~fcvp_rl.envs.garments.GARMENTS`.
        elastic_scale: spring scale of the garment (the elastic family).
        motion_seed: what the arm's motion draws (:func:`~fcvp_rl.envs.motion.plan_motion`:
            the drift's target, the lift's step, the tremor's direction) under the
            scenario's :class:`~fcvp_rl.envs.motion.MotionConfig`; sampled episodes draw
            it when the arm moves, else it is 0. The settled garment does not depend on
            it (the arm is still at reset).
    """

    region: int
    body: int
    garment: str
    elastic_scale: float = 1.0
    motion_seed: int = 0

    @classmethod
    def parse(cls, entry: Episode | Sequence | Mapping) -> Episode:
        """An episode from ``(region, body, garment[, elastic_scale[, motion_seed]])`` or
        a mapping."""
        if isinstance(entry, Episode):
            return entry
        if isinstance(entry, Mapping):
            return cls(**entry)
        if isinstance(entry, str) or len(entry) not in (3, 4, 5):
            raise ValueError(
                "an episode is (region, body, garment[, elastic_scale[, motion_seed]]), "
                f"got {entry!r}"
            )
        region, body, garment, *rest = entry
        scale, seed = (*rest, 1.0, 0)[:2]
        return cls(int(region), int(body), str(garment), float(scale), int(seed))

    @property
    def settled_key(self) -> Episode:
        """This episode as the settled-state cache knows it: without its motion."""
        return replace(self, motion_seed=0)


@dataclass(frozen=True)
class ScenarioConfig:
    """Which bodies and garments episodes dress, and how a garment is put on.

    Args:
        garments: garment names episodes sample from; every slot may hold any of them
            (the cloth is padded to the largest).
        elastic_scales: spring scales sampled per episode (the elastic family).
        regions: arm-pose regions to sample bodies from.
        body_indices: body shapes to sample within each region (default all of them).
        episodes: a deterministic schedule of :class:`Episode` entries (or tuples
            ``(region, body, garment[, elastic_scale[, motion_seed]])``) that resets walk
            through in order, slot by slot, cycling; ``None``: sample from the fields
            above.
        motion: how the arm moves during an episode:
            :class:`~fcvp_rl.envs.motion.MotionConfig`, its fields, or a family name
            (``"none"``, the default: still; ``"drift"``, ``"lift"``, ``"tremor"``).
        body_seed: seed of the procedural body shapes.
        insert_depth: how far behind the fingertip the armhole starts, m.
        settle_steps: steps the garment settles at reset, held by the gripper.
    """

    garments: tuple[str, ...] = ALL_GARMENTS
    elastic_scales: tuple[float, ...] = (1.0,)
    regions: tuple[int, ...] = (0, 1, 2, 3)
    body_indices: tuple[int, ...] = tuple(range(BODIES_PER_REGION))
    episodes: tuple[Episode, ...] | None = None
    motion: MotionConfig = field(default_factory=MotionConfig)
    body_seed: int = 0
    insert_depth: float = 0.06
    settle_steps: int = 15

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise once
        set_(self, "garments", tuple(self.garments))
        set_(self, "elastic_scales", tuple(float(s) for s in self.elastic_scales))
        set_(self, "regions", tuple(int(r) for r in self.regions))
        set_(self, "body_indices", tuple(int(i) for i in self.body_indices))
        if self.episodes is not None:
            set_(self, "episodes", tuple(Episode.parse(e) for e in self.episodes))
        motion = MotionConfig(self.motion) if isinstance(self.motion, str) else self.motion
        set_(self, "motion", as_dataclass(MotionConfig, motion, "motion"))
        named = self.garments + tuple(e.garment for e in self.episodes or ())
        unknown = sorted(set(named) - set(GARMENTS))
        if not self.garments or unknown:
            raise ValueError(f"unknown garment(s) {unknown}; known: {sorted(GARMENTS)}")
        regions = self.regions + tuple(e.region for e in self.episodes or ())
        if not self.regions or any(r not in range(len(REGIONS)) for r in regions):
            raise ValueError(f"regions must be a non-empty subset of 0..{len(REGIONS) - 1}")
        bodies = self.body_indices + tuple(e.body for e in self.episodes or ())
        if not self.body_indices or any(i not in range(BODIES_PER_REGION) for i in bodies):
            raise ValueError(f"body indices must lie in 0..{BODIES_PER_REGION - 1}")
        if not self.elastic_scales or min(self.elastic_scales) <= 0:
            raise ValueError("elastic_scales must be a non-empty list of positive scales")
        if self.episodes is not None and not self.episodes:
            raise ValueError("episodes must list at least one episode (or be None)")
        if self.settle_steps < 0:
            raise ValueError(f"settle_steps must be >= 0, got {self.settle_steps}")

    def sample(self, generator: torch.Generator) -> Episode:
        """A uniformly sampled episode: region, body, garment and elastic scale, and the
        motion's seed where the arm moves (a still arm draws nothing more)."""

        def pick(options):
            return options[int(torch.randint(len(options), (1,), generator=generator))]

        episode = Episode(
            pick(self.regions), pick(self.body_indices), pick(self.garments),
            pick(self.elastic_scales),
        )  # fmt: skip
        if not self.motion.moving:
            return episode
        seed = int(torch.randint(2**31 - 1, (1,), generator=generator))
        return replace(episode, motion_seed=seed)

    def all_episodes(self) -> list[Episode]:
        """The schedule, or every region x body x garment x elastic scale, without repeats."""
        if self.episodes is not None:
            return list(dict.fromkeys(self.episodes))
        return [
            Episode(r, b, g, e)
            for r in self.regions
            for b in self.body_indices
            for g in self.garments
            for e in self.elastic_scales
        ]

    @property
    def garment_names(self) -> tuple[str, ...]:
        """Every garment an episode may use, schedule included, in a stable order."""
        named = self.garments + tuple(e.garment for e in self.episodes or ())
        return tuple(dict.fromkeys(named))


@dataclass(frozen=True)
class TaskConfig:
    """Episode rules, the force constraint, the reward and the action scale.

    Args:
        horizon: steps per episode; every episode runs to it unless the safety stop
            (or ``end_on_success``) ends it first.
        end_on_success: also terminate when ``success`` is first reached (the scripted
            benches use it); off, success is a metric only, as in the paper's trials.
        force_key: ``"arm_force"`` or ``"ee_force"`` (its norm): the constrained ``force``.
        tau: force threshold of the constraint, N (``bench/forces.py`` measures the
            per-step force distributions to choose it from).
        safety_limit: force that stops the episode, N (15 N in the paper's human study).
        stop_at_limit: whether passing ``safety_limit`` terminates the episode (as on a
            person, and in training); off, the episode runs on to ``horizon`` and
            ``safety_stop`` only flags the steps past the limit. The evaluation turns
            it off and reads both protocols off the full episode
            (:mod:`fcvp_rl.core.stats`).
        cost_type: ``"hinge"`` (``max(0, force - tau)``) or ``"indicator"``
            (``1[force > tau]``).
        success_ratio: dressed ratio that counts as success.
        reward: :class:`~fcvp_rl.envs.task.RewardConfig` or its fields.
        max_translation: metres per unit of translation action.
        max_rotation_deg: degrees per unit of rotation action.
        gripper_margin: how far outside the body surface the gripper stops, m.
    """

    horizon: int = 150
    end_on_success: bool = False
    force_key: str = "arm_force"
    tau: float = 1.0
    safety_limit: float = 15.0
    stop_at_limit: bool = True
    cost_type: str = "hinge"
    success_ratio: float = 0.85
    reward: RewardConfig = field(default_factory=RewardConfig)
    max_translation: float = 0.025
    max_rotation_deg: float = 5.0
    gripper_margin: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "reward", as_dataclass(RewardConfig, self.reward, "reward"))
        if self.force_key not in ("arm_force", "ee_force"):
            raise ValueError(f"force_key must be 'arm_force' or 'ee_force', got {self.force_key!r}")
        if self.cost_type not in ("hinge", "indicator"):
            raise ValueError(f"cost_type must be 'hinge' or 'indicator', got {self.cost_type!r}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not 0 <= self.tau < self.safety_limit:
            raise ValueError(f"need 0 <= tau < safety_limit, got {self.tau}, {self.safety_limit}")


@dataclass(frozen=True)
class SensorConfig:
    """The point cloud and the force history a policy sees.

    Args:
        camera: :class:`~fcvp_rl.envs.pointcloud.CameraConfig` or its fields.
        garment_points: garment points in the cloud.
        arm_points: arm points in the cloud (sampled over the whole arm at reset).
        voxel_size: voxel size of the garment cloud, m.
        history: ``force_history`` length N: the past N ``ee_force`` readings.
        arm_view: ``"full"``: every arm point is shown, as if the whole arm were seen;
            ``"partial"``: only those the camera sees each step (not behind the garment,
            not on the body's far side: ``PointCloudSensor.arm_visible``), the others
            masked out, as a depth camera sees an arm being dressed.
    """

    camera: CameraConfig = field(default_factory=CameraConfig)
    garment_points: int = 256
    arm_points: int = 128
    voxel_size: float = 0.02
    history: int = 5
    arm_view: str = "full"

    def __post_init__(self) -> None:
        object.__setattr__(self, "camera", as_dataclass(CameraConfig, self.camera, "camera"))
        if self.history < 1:
            raise ValueError(f"history must be >= 1, got {self.history}")
        if self.arm_view not in ARM_VIEWS:
            raise ValueError(f"arm_view must be one of {ARM_VIEWS}, got {self.arm_view!r}")

    @property
    def num_points(self) -> int:
        """Points per cloud: garment, arm and one gripper point."""
        return self.garment_points + self.arm_points + 1


ARM_VIEWS = ("full", "partial")
"""What the arm cloud shows (:class:`SensorConfig`'s ``arm_view``)."""


@dataclass(frozen=True)
class ClothConfig:
    """How the cloth is stepped.

    Args:
        substeps: cloth substeps per env step. 40: with 20 (softer cloth per substep)
            a cardigan's sleeve snags on the fingertip in most scripted episodes, with
            30 in every bent-arm one (the gown is fine with 20, at twice the speed).
        iterations: constraint iterations per substep (1: with tethers a second one
            barely changes the drape and costs 1.3x).
        cloth_backend: ``"cpp"``: the substeps in C++, built in seconds on first use
            (needs a C++ compiler; falls back to torch with a warning); ``"torch"``:
            the torch solver (any device); ``"auto"``: ``"cpp"`` on the CPU, else
            ``"torch"``. The C++ substeps ran ``bench/env.py``'s 16-env batch 3.2x
            faster than compiled torch.
        compile_cloth: ``torch.compile`` the torch backend's substep (3-5x faster than
            eager after a compile per batch shape and garment mix, cached on disk).
            Not ``compile``: TorchRL's ``EnvBase`` takes that keyword.
        cloth_workers: threads that step the cloth, each a chunk of the envs; 2 suits
            a 2-core machine, 1 where several env processes share the cores.
    """

    substeps: int = 40
    iterations: int = 1
    cloth_backend: str = "auto"
    compile_cloth: bool = False
    cloth_workers: int = 2

    def __post_init__(self) -> None:
        if self.cloth_backend not in ("auto", "cpp", "torch"):
            raise ValueError(
                f"cloth_backend must be 'auto', 'cpp' or 'torch', got {self.cloth_backend!r}"
            )


GROUPS = {
    "scenario": ScenarioConfig,
    "task": TaskConfig,
    "sensor": SensorConfig,
    "cloth": ClothConfig,
}


def split_options(groups: Mapping[str, Any], options: Mapping[str, Any]) -> dict[str, dataclass]:
    """Builds the four config groups from group values and flat field keywords.

    Args:
        groups: ``{"scenario": ..., "task": ..., ...}``, each a dataclass, a mapping
            of its fields or ``None``.
        options: flat keywords, each a field of exactly one group (``tau``,
            ``garments``, ...); they override the group's value.

    Raises:
        ValueError: for a keyword that is no group's field, naming the known ones.
    """
    owner = {f.name: name for name, cls in GROUPS.items() for f in fields(cls)}
    unknown = sorted(set(options) - set(owner))
    if unknown:
        raise ValueError(f"unknown env option(s) {unknown}; known: {sorted(owner)}")
    out = {}
    for name, cls in GROUPS.items():
        base = as_dataclass(cls, groups.get(name), name)
        mine = {k: _plain(v) for k, v in options.items() if owner[k] == name}
        out[name] = replace(base, **mine) if mine else base
    return out


def as_dataclass(cls, value, what: str):
    """``value`` as ``cls``: itself, ``cls()`` for ``None``, or ``cls(**mapping)`` checked."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{what} must be a {cls.__name__} or a mapping, got {value!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown {what} key(s) {unknown}; known: {sorted(known)}")
    return cls(**{k: _plain(v) for k, v in value.items()})


def _plain(value):
    """Lists (yaml, hydra) as tuples, so frozen configs hash and compare."""
    if isinstance(value, list):
        return tuple(_plain(v) for v in value)
    return value


def as_physics(physics: str | Mapping | PhysicsConfig) -> PhysicsConfig:
    """A physics set from its name (``configs/env/<name>.yaml``), a mapping or itself."""
    if isinstance(physics, str):
        return PhysicsConfig.from_name(physics)
    return as_dataclass(PhysicsConfig, physics, "physics")


def load_env_config(name: str) -> dict:
    """The packaged env config ``configs/env/<name>.yaml`` as a dict, composed as hydra
    composes ``env=<name>``: the yamls of its defaults list (``_common``: what the sets
    share) and its own keys (``_self_``) merged in that order.

    Raises:
        ValueError: for a name that is not a packaged physics set (``_``-prefixed yamls
            are shared parts, not sets).
    """
    folder = importlib.resources.files("fcvp_rl.configs") / "env"
    names = sorted(
        p.name.removesuffix(".yaml")
        for p in folder.iterdir()
        if p.name.endswith(".yaml") and not p.name.startswith("_")
    )
    if name not in names:
        raise ValueError(f"unknown physics set {name!r}; packaged: {names}")
    return OmegaConf.to_container(_compose_env_config(folder, name), throw_on_missing=True)


def _compose_env_config(folder, name: str):
    """``<folder>/<name>.yaml`` with its defaults list resolved (entries: yamls of the same
    folder and ``_self_``, which hydra appends when it is not listed)."""
    own = OmegaConf.create((folder / f"{name}.yaml").read_text())
    defaults = list(own.pop("defaults", []))
    if "_self_" not in defaults:
        defaults.append("_self_")
    if not all(isinstance(d, str) for d in defaults):
        raise ValueError(f"configs/env/{name}.yaml: defaults may only name yamls of configs/env")
    return OmegaConf.merge(*(own if d == "_self_" else _compose_env_config(folder, d)
                             for d in defaults))  # fmt: skip
