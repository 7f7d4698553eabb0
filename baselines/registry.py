"""The method registry: one ``@register_method("name")`` class per compared method.

A method says how it is trained (:class:`Training`: which simulators, which data, how many
sim-B trajectories, which trained parts it uses) and how it acts, through two hooks that
:func:`fcvp_rl.engine.evaluate.evaluate` calls on the env it builds:

- ``wrap_env(env) -> env``: the env the method acts in (FCVP adds its action filter);
- ``make_policy(env) -> TensorDictModule``: the policy that writes ``action`` there.

A method that trains something of its own names its trainer, ``Training.trainer``
(``"module:function"``), or defines ``train(cfg, out) -> summary`` (a classmethod):
``fcvp-rl train method=<name>`` calls it with the composed config
(its yaml is ``cfg.method``, its budgets ``cfg.method.budgets.<scale>``:
:func:`budget`) and the run folder, and it returns a summary whose ``artifact`` is
the file it wrote (``policy.pt``). ``fcvp-rl figure train=true`` trains the parts named
in ``Training.uses`` first (:data:`PART_OPTIONS`) and hands their files to the method's
options.

A method class is a dataclass whose fields are its acting options: the keys of its
``configs/method/<name>.yaml`` (paths to checkpoints, thresholds, seeds), less
``name``, ``budgets`` and the keys only its trainer reads (``training_keys``). A
built-in method's values live only in that yaml: its fields have no defaults (an
injected test hook, such as ``force_model_loader``, keeps its own), :func:`make_method`
fills what a config leaves out from the packaged yaml (:mod:`fcvp_rl.core.options`)
and :meth:`Method.from_config` refuses a config that lacks one. A plugin's class may
keep Python defaults. Adding a baseline is one file in ``baselines/`` with a registered
class and one yaml; ``tests/test_methods.py`` runs every registered method and
``tests/test_method_options.py`` holds every built-in one to its yaml.

Examples:
    >>> from dataclasses import dataclass
    >>> from fcvp_rl.engine.policies import RandomPolicy
    >>> @register_method("demo_random")
    ... @dataclass
    ... class DemoRandom(Method):
    ...     training = Training(sims=(), data="none", sim_b_trajectories=0)
    ...     seed: int = 0
    ...     def make_policy(self, env):
    ...         return RandomPolicy(self.seed)
    >>> "demo_random" in list_methods()
    True
    >>> make_method({"name": "demo_random", "seed": 3})
    DemoRandom(seed=3)
    >>> make_method("demo_random", sed=3)
    Traceback (most recent call last):
    ...
    ValueError: unknown key(s) ['sed'] for method 'demo_random'; known: ['seed']
    >>> DemoRandom.has_trainer()
    False
    >>> unregister_method("demo_random")
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from fcvp_rl.algos.sac import TRAINING_COST
from fcvp_rl.core.options import has_method_yaml, method_options, method_yaml

PART_OPTIONS = {"vision_only": "policy_path", "force_model": "force_model_path"}
"""A trained part a method may use (``Training.uses``) -> the method option that takes its
file: ``vision_only``'s ``policy.pt`` (the vision policy ``pi_v``, trained by ``fcvp-rl
train method=vision_only``) and ``force_model.pt`` (the force dynamics model, trained by
``fcvp-rl train-force-model`` on sim-B data collected with ``pi_v``)."""


@dataclass(frozen=True)
class Training:
    """How a method is trained (the paper's table reports ``sim_b_trajectories``).

    Args:
        sims: the simulators it trains in, in order (``("sim_a",)``, ``("sim_a", "sim_b")``).
        data: what it trains on, in words.
        sim_b_trajectories: sim-B training trajectories per pose region at the paper's
            budget (what a run of ours used: :meth:`Method.used_sim_b_trajectories`).
        uses: the trained parts it reuses, keys of :data:`PART_OPTIONS` (FCVP uses
            ``vision_only``'s policy and the force model).
        privileged: it reads simulator state a robot cannot have (an oracle, an upper
            bound): sim only, marked so in ``fcvp-rl methods`` and in tables.
        trainer: ``"module:function"`` of the method's own trainer, called as
            ``function(cls, cfg, out)`` (:meth:`Method.train`); named, not imported, because
            the trainers (:mod:`fcvp_rl.training`) sit above the methods. ``None``: the
            method trains nothing of its own, unless it overrides :meth:`Method.train`.
    """

    sims: tuple[str, ...]
    data: str
    sim_b_trajectories: int
    uses: tuple[str, ...] = ()
    privileged: bool = False
    trainer: str | None = None


def _required(field: dataclasses.Field) -> bool:
    """Whether a dataclass field must be given: it has neither a default nor a factory."""
    no_default = field.default is dataclasses.MISSING
    return field.init and no_default and field.default_factory is dataclasses.MISSING


class Method:
    """Base of a registered method; subclasses are dataclasses of their acting options."""

    name: ClassVar[str] = ""
    """Set by :func:`register_method`."""
    training: ClassVar[Training]
    training_keys: ClassVar[tuple[str, ...]] = ()
    """Keys of the method's yaml that only its trainer reads (ignored when acting), besides
    ``budgets``."""

    @classmethod
    def train(cls, cfg: DictConfig, out: Path) -> dict[str, Any]:
        """Trains the method's own part (``fcvp-rl train method=<name>``).

        Args:
            cfg: the composed ``configs/train.yaml``: ``cfg.method`` is the method's yaml
                (:func:`budget` reads its budget at ``cfg.scale``), ``cfg.env`` the
                simulator, ``cfg.seed``, ``cfg.resume``, ``cfg.progress``, ``cfg.num_envs``.
            out: the run folder.

        Returns:
            A summary (written to ``train.json``) whose ``artifact`` is the trained file.

        By default it calls ``Training.trainer``; a plugin may override it instead.
        """
        if cls.training.trainer is None:
            raise NotImplementedError(f"method {cls.name!r} trains nothing of its own")
        module, _, function = cls.training.trainer.partition(":")
        return getattr(importlib.import_module(module), function)(cls, cfg, out)

    @classmethod
    def has_trainer(cls) -> bool:
        """Whether the method names a trainer (``Training.trainer``) or defines :meth:`train`."""
        overridden = cls.train.__func__ is not Method.train.__func__
        return overridden or cls.training.trainer is not None

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None = None, **overrides: Any) -> Method:
        """The method from its yaml block (or any mapping) and keyword overrides.

        Strict: every option without a default must be given (a built-in method's come
        from its yaml: :func:`make_method` fills them in).

        Args:
            config: the method's yaml block (``name``, options, ``budgets``, its
                ``training_keys``) or any mapping of options.
            overrides: more options, over ``config``'s.

        Raises:
            ValueError: for a ``name`` of another method, keys it does not know, or
                options it needs that neither gives.
        """
        values = {**(config or {}), **overrides}
        name = values.pop("name", cls.name)
        if name != cls.name:
            raise ValueError(f"config names method {name!r}, not {cls.name!r}")
        for key in ("budgets", *cls.training_keys):
            values.pop(key, None)
        fields = dataclasses.fields(cls)
        known = sorted(f.name for f in fields)
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} for method {cls.name!r}; known: {known}")
        missing = sorted(f.name for f in fields if f.name not in values and _required(f))
        if missing:
            where = "its class has no default"
            if has_method_yaml(cls.name):
                where = f"{method_yaml(cls.name)} gives them (make_method fills them in from it)"
            raise ValueError(f"missing option(s) {missing} for method {cls.name!r}: {where}")
        return cls(**values)

    def wrap_env(self, env: EnvBase) -> EnvBase:
        """The env the method acts in; by default ``env`` itself."""
        return env

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        """The policy acting in ``env`` (the output of :meth:`wrap_env`)."""
        raise NotImplementedError(f"method {self.name!r} has no make_policy")

    def is_privileged(self) -> bool:
        """Whether this configuration reads what a robot cannot have (simulator state or an
        unsensed force): ``Training.privileged``, or what its trained parts read."""
        return self.training.privileged

    def used_sim_b_trajectories(self) -> int | None:
        """The sim-B trajectories (all regions) that this configuration's trained parts
        were trained on, read from their checkpoints; ``None`` when unknown.

        By default ``0`` for a method that trains nothing in sim B, else ``None``;
        methods with sim-B checkpoints read the count from them.
        """
        return 0 if self.training.sim_b_trajectories == 0 else None

    def used_sim_b_frames(self) -> int | None:
        """The sim-B env steps those trajectories hold (counted alike for every method:
        a collection's steps, a head's frames to its checkpoint); ``None`` when unknown.

        By default ``0`` for a method that trains nothing in sim B, else ``None``.
        """
        return 0 if self.training.sim_b_trajectories == 0 else None

    def used_sim_b_cost(self) -> dict[str, float] | None:
        """What those sim-B steps cost the person while the method learned or collected
        its data (:data:`~fcvp_rl.algos.sac.TRAINING_COST`'s keys: the summed violation,
        N, the steps past the safety limit, the peak force, N); ``None`` when unknown.

        By default nothing for a method that trains nothing in sim B, else ``None``.
        """

        return dict(TRAINING_COST) if self.training.sim_b_trajectories == 0 else None


METHODS: dict[str, type[Method]] = {}
"""Registered name -> method class."""

M = TypeVar("M", bound=type[Method])


def register_method(name: str) -> Callable[[M], M]:
    """Class decorator: registers a :class:`Method` subclass under ``name``.

    Raises:
        ValueError: if ``name`` is taken.
        TypeError: if the class is not a :class:`Method` dataclass or has no ``training``.
    """

    def register(cls: M) -> M:
        if name in METHODS:
            raise ValueError(f"method {name!r} is already registered ({METHODS[name].__name__})")
        if not (
            isinstance(cls, type) and issubclass(cls, Method) and dataclasses.is_dataclass(cls)
        ):
            raise TypeError(f"@register_method({name!r}) needs a Method dataclass, got {cls!r}")
        if not isinstance(getattr(cls, "training", None), Training):
            raise TypeError(f"method {name!r} must say how it is trained: training = Training(...)")
        fields = {f.name for f in dataclasses.fields(cls)}
        for part in cls.training.uses:
            if PART_OPTIONS.get(part) not in fields:
                raise TypeError(
                    f"method {name!r} uses {part!r}: uses takes {sorted(PART_OPTIONS)}, each"
                    f" with its option ({PART_OPTIONS}) as a field"
                )
        cls.name = name
        METHODS[name] = cls
        return cls

    return register


def unregister_method(name: str) -> None:
    """Removes a registered method (for tests and interactive sessions)."""
    METHODS.pop(name, None)


def list_methods() -> list[str]:
    """The registered method names, sorted."""
    return sorted(METHODS)


def get_method(name: str) -> type[Method]:
    """The class registered as ``name``.

    Raises:
        ValueError: for an unknown name, listing the registered ones.
    """
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; registered methods: {list_methods()}")
    return METHODS[name]


def load_plugins(plugins: Sequence[str | Path]) -> None:
    """Imports modules that register methods from outside this package.

    Args:
        plugins: python files (``path/to/my_method.py``) or importable module names
            (``my_lab.baselines``); each is imported once.

    Raises:
        FileNotFoundError: a ``.py`` path that does not exist.
        ImportError: a module that cannot be imported.
    """
    for plugin in map(str, plugins):
        if not plugin.endswith(".py"):
            importlib.import_module(plugin)
            continue
        path = Path(plugin).resolve()
        if not path.is_file():
            raise FileNotFoundError(f"plugin {plugin} does not exist")
        name = f"fcvp_rl_plugin_{path.stem}_{abs(hash(str(path))):x}"
        if name in sys.modules:
            continue
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise


def budget(cfg: DictConfig) -> dict[str, Any]:
    """The trained method's budget at the run's scale: ``cfg.method.budgets[cfg.scale.name]``.

    Raises:
        ValueError: when the method's yaml has no budget for that scale.
    """
    return scale_budget(cfg.method.get("budgets"), cfg.scale.name,
                        f"configs/method/{cfg.method.name}.yaml")  # fmt: skip


def scale_budget(budgets: DictConfig | None, scale: str, where: str) -> dict[str, Any]:
    """``budgets[scale]`` as plain data; ``where`` names the yaml in the error.

    Raises:
        ValueError: when ``budgets`` has no entry for ``scale``.
    """
    budgets = budgets or {}
    if scale not in budgets:
        raise ValueError(f"{where} has no budgets.{scale}: {sorted(budgets)}")
    return OmegaConf.to_container(budgets[scale], resolve=True)


def make_method(config: str | Mapping[str, Any], **overrides: Any) -> Method:
    """A method from its name or its yaml block (``name`` plus options), with overrides.

    The options the mapping leaves out are the packaged ``configs/method/<name>.yaml``'s
    (``${seed}`` at 0), where a built-in method's values live; a plugin's without a
    packaged yaml are its class's defaults.

    Args:
        config: a registered name, or a mapping with ``name`` and the method's options.
        overrides: more options (for tests: injected loaders).
    """
    values = {"name": config} if isinstance(config, str) else dict(config)
    if "name" not in values:
        raise ValueError(f"a method config needs a 'name' (one of {list_methods()})")
    cls = get_method(values["name"])
    if has_method_yaml(cls.name):
        values = {**method_options(cls.name), **values}
    return cls.from_config(values, **overrides)


__all__ = [
    "METHODS",
    "PART_OPTIONS",
    "Method",
    "Training",
    "budget",
    "get_method",
    "list_methods",
    "load_plugins",
    "make_method",
    "register_method",
    "unregister_method",
]


def methods_table() -> str:
    """The registered methods as a markdown table: how each trains and what it reuses."""
    rows = ["| method | trains in | on | sim-B trajectories per region (the paper's) | uses |"
            " its own training | privileged |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name in list_methods():
        cls = get_method(name)
        t = cls.training
        uses = ", ".join(t.uses) or "-"
        own = f"`fcvp-rl train method={name}`" if cls.has_trainer() else "-"
        privileged = "yes: sim only" if t.privileged else "-"
        rows.append(f"| {name} | {', '.join(t.sims)} | {t.data} | {t.sim_b_trajectories} | {uses} |"
                    f" {own} | {privileged} |")  # fmt: skip
    return "\n".join(rows)


