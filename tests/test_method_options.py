"""Each value declared once: a built-in method's options live only in its
``configs/method/<name>.yaml``.

Its dataclass fields have no defaults (injected test hooks aside), its yaml names exactly
those fields (less ``name``, ``budgets`` and its ``training_keys``), ``make_method(name)``
is the method its yaml builds, and the transforms and planners the methods build take
their defaults from the same yaml.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from omegaconf import OmegaConf

from fcvp_rl.baselines import get_method, list_methods, make_method
from fcvp_rl.baselines.force_only import ForceOnlyPolicy, arm_ends, progression_axis
from fcvp_rl.baselines.registry import Method, Training, register_method, unregister_method
from fcvp_rl.baselines.vision_random import UniformMix
from fcvp_rl.core.options import method_options
from fcvp_rl.engine.reach import THRESHOLDS
from fcvp_rl.transforms import FCVPTransform

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "method"

HOOKS = {"force_model_loader"}
"""Fields that are injected test hooks, not options: they keep their Python defaults."""

BUILT_IN = sorted(
    name for name in list_methods() if get_method(name).__module__.startswith("fcvp_rl.baselines.")
)


def yaml_block(name: str, seed: int = 0) -> dict[str, Any]:
    """The method's yaml as the apps compose it (``${seed}`` the run's), read directly."""
    cfg = OmegaConf.merge({"seed": seed}, {"method": OmegaConf.load(CONFIGS / f"{name}.yaml")})
    return OmegaConf.to_container(cfg.method, resolve=True)


def acting_keys(name: str) -> set[str]:
    """The yaml's keys that are acting options."""
    cls = get_method(name)
    return set(yaml_block(name)) - {"name", "budgets", *cls.training_keys}


def defaulted(cls: type) -> list[str]:
    """The fields of ``cls`` that are options and yet carry a Python default."""
    return sorted(
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in HOOKS
        and (f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING)
    )


def signature_defaults(function) -> dict[str, Any]:
    """``function``'s parameters that have a default -> that default."""
    parameters = inspect.signature(function).parameters.values()
    return {p.name: p.default for p in parameters if p.default is not inspect.Parameter.empty}


def test_the_built_in_methods_are_the_packaged_ones():
    assert sorted(path.stem for path in CONFIGS.glob("*.yaml")) == BUILT_IN
    assert len(BUILT_IN) == 8


@pytest.mark.parametrize("name", BUILT_IN)
def test_a_methods_values_live_only_in_its_yaml(name):
    cls = get_method(name)
    assert defaulted(cls) == [], f"{cls.__name__} declares defaults: its yaml holds them"
    fields = {f.name for f in dataclasses.fields(cls)} - HOOKS
    assert acting_keys(name) == fields
    for seed in (0, 5):
        options = method_options(name, seed=seed)
        assert options == {k: v for k, v in yaml_block(name, seed).items()
                           if k not in ("name", "budgets")}  # fmt: skip
    assert make_method(name) == cls.from_config(yaml_block(name))
    if "seed" in fields:  # the run's seed reaches a method built from its name
        assert make_method({"name": name, "seed": 5}) == cls.from_config(yaml_block(name, 5))


def test_the_check_fails_on_a_method_with_a_python_default():
    @dataclass
    class Defaulted(Method):
        training = Training(sims=(), data="none", sim_b_trajectories=0)
        tau: float | None
        seed: int = 0
        force_model_loader: Any = None

    assert defaulted(Defaulted) == ["seed"]


def test_the_filters_and_planners_defaults_are_their_methods_yaml():
    fcvp = yaml_block("fcvp")
    defaults = signature_defaults(FCVPTransform.__init__)
    assert defaults.pop("action_key") == "action"
    assert set(defaults) == {"num_candidates", "uniform_prob", "margin", "kappa",
                             "resample_rounds", "seed"}  # fmt: skip
    assert defaults == {k: fcvp[k] for k in defaults}
    force_only = yaml_block("force_only")
    defaults = signature_defaults(ForceOnlyPolicy.__init__)
    defaults.pop("max_translation")  # the env's, not the method's
    assert set(defaults) == acting_keys("force_only") - {"force_model_path"}
    assert defaults == {k: force_only[k] for k in defaults}
    for function in (progression_axis, arm_ends):
        defaults = signature_defaults(function)
        assert defaults and defaults == {k: force_only[k] for k in defaults}
    vision_random = yaml_block("vision_random")
    defaults = signature_defaults(UniformMix.__init__)
    assert defaults == {k: vision_random[k] for k in ("uniform_prob", "seed")}
    reach = yaml_block("force_residual")["residual_scale"]
    assert (reach, 2 * reach) == THRESHOLDS


def test_a_missing_option_is_a_clear_error():
    fcvp = get_method("fcvp")
    with pytest.raises(ValueError, match=r"missing option\(s\) \['margin'\] for method 'fcvp': "
                                         r"configs/method/fcvp.yaml gives them"):  # fmt: skip
        fcvp.from_config({k: v for k, v in yaml_block("fcvp").items() if k != "margin"})
    every = sorted(acting_keys("fcvp"))
    with pytest.raises(ValueError, match=re.escape(f"missing option(s) {every} for method 'fcvp'")):
        fcvp.from_config({"name": "fcvp"})
    # make_method fills what a mapping leaves out from the yaml; an unknown key stays an error
    partial = make_method({"name": "fcvp", "force_model_path": "m.pt"})
    assert partial == fcvp.from_config(yaml_block("fcvp"), force_model_path="m.pt")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['sed'\] for method 'fcvp'"):
        make_method("fcvp", sed=3)


def test_a_plugin_without_a_packaged_yaml_keeps_its_python_defaults():
    @register_method("plugin_probe")
    @dataclass
    class Probe(Method):
        training = Training(sims=(), data="none", sim_b_trajectories=0)
        seed: int = 0

    try:
        assert make_method("plugin_probe") == Probe(seed=0)
        assert make_method({"name": "plugin_probe", "seed": 2}).seed == 2
    finally:
        unregister_method("plugin_probe")
