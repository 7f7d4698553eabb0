"""The method registry: every registered method acts through its hooks, from its yaml.

Checkpoints are stand-ins made here: an untrained vision actor saved as a policy
checkpoint, untrained heads saved as the sim-B baselines' checkpoints, and a force model
object handed to the methods that read one by an injected loader.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from fcvp_rl.baselines import (
    Method,
    Training,
    get_method,
    list_methods,
    make_method,
    register_method,
    unregister_method,
)
from fcvp_rl.baselines.sim_b_heads import HeadMethod
from fcvp_rl.baselines.vision_only import load_actor
from fcvp_rl.baselines.vision_random import UniformMix
from fcvp_rl.core.checkpoint import load_checkpoint, save_checkpoint
from fcvp_rl.engine.evaluate import evaluate
from fcvp_rl.envs import DressingEnv
from fcvp_rl.models.heads import HeadConfig, load_head_actor, make_head_actor
from fcvp_rl.models.policies import PolicyConfig, make_actor, policy_config_dict, vision_net

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "method"
FAST = dict(settle_steps=3, substeps=10)


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def policy_path(tmp_path_factory) -> str:
    """An untrained vision actor, saved as fcvp-rl train saves its policy."""
    torch.manual_seed(0)
    actor = make_actor()
    path = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    save_checkpoint(path, kind="policy", config={"policy": policy_config_dict(PolicyConfig())},
                    state={"actor": actor.state_dict()})  # fmt: skip
    return str(path)


@pytest.fixture(scope="module")
def head_paths(tmp_path_factory) -> dict[str, str]:
    """Untrained heads of either kind, saved as fcvp-rl train saves a sim-B baseline's."""
    torch.manual_seed(0)
    net = vision_net(make_actor())
    paths = {}
    for kind in ("multimodal", "residual"):
        config = HeadConfig(kind=kind, feature_dim=net.net.feature_dim)
        head = make_head_actor(config, net if kind == "multimodal" else None)
        paths[kind] = str(tmp_path_factory.mktemp("ckpt") / f"{kind}.pt")
        policy = {"head": config.to_dict(), "residual_scale": 0.5 if kind == "residual" else None}
        save_checkpoint(paths[kind], kind="sac", config={"policy": policy},
                        state={"actor": head.state_dict()}, meta={"episodes": 12})  # fmt: skip
    return paths


class ConstantForce:
    """A stand-in force model: the same predicted force for every candidate."""

    in_keys = ["pointcloud", "point_class", "point_mask", "force_history"]
    config = SimpleNamespace(past_actions=0)

    def __init__(self, force: float) -> None:
        self.force = force

    def encode(self, pointcloud, point_class, point_mask, geometry=None):
        return pointcloud.new_zeros(pointcloud.shape[0], 4)

    def predict(self, latent, force_history, actions, past_actions=None):
        mean = torch.full(actions.shape[:-1], self.force)
        return mean, torch.zeros_like(mean)


def stand_in_loader(force: float = 0.0):
    def load(path, device):
        assert path == "stand-in.pt" and device == torch.device("cpu")
        return ConstantForce(force)

    return load


def method_from_yaml(name: str, policy_path: str, head_paths=None, **more) -> Method:
    """The method from its configs/method yaml (the run's seed 0), with stand-in parts for
    whichever of the options it has."""
    cfg = OmegaConf.merge({"seed": 0}, {"method": OmegaConf.load(CONFIGS / f"{name}.yaml")})
    options = OmegaConf.to_container(cfg.method, resolve=True)
    stand_ins = dict(policy_path=policy_path, force_model_path="stand-in.pt",
                     force_model_loader=stand_in_loader()) | more  # fmt: skip
    cls = get_method(name)
    if issubclass(cls, HeadMethod) and head_paths is not None:
        stand_ins.setdefault("checkpoint_path", head_paths[cls.head_kind])
    fields = set(get_method(name).__dataclass_fields__)
    return make_method(options, **{k: v for k, v in stand_ins.items() if k in fields})


HEADS = [n for n in list_methods() if issubclass(get_method(n), HeadMethod)]


def small_env(horizon: int = 5):
    return DressingEnv(num_envs=2, garments=("gown",), horizon=horizon, **FAST)


# ------------------------------------------------------------------------- every method


def test_the_registry_holds_the_paper_methods_with_their_yaml():
    assert {"fcvp", "vision_only", "vision_random"} <= set(list_methods())
    for name in list_methods():
        assert (CONFIGS / f"{name}.yaml").is_file(), f"configs/method/{name}.yaml is missing"
        cls = get_method(name)
        assert cls.name == name and isinstance(cls.training, Training)
    assert get_method("fcvp").training.sim_b_trajectories == 225
    assert get_method("vision_only").training.sim_b_trajectories == 0


@pytest.mark.parametrize("name", list_methods())
def test_every_method_acts_on_the_policy_view(name, policy_path, head_paths):
    method = method_from_yaml(name, policy_path, head_paths)
    env = method.wrap_env(small_env().policy_view())  # reading a privileged key would fail
    check_env_specs(env)
    policy = method.make_policy(env)
    with torch.no_grad():
        td = env.rollout(2, policy=policy)
    assert td["action"].shape == (2, 2, 6) and td["action"].abs().max() <= 1
    assert torch.isfinite(td["next", "reward"]).all()


@pytest.mark.parametrize("name", list_methods())
def test_every_method_runs_through_evaluate(name, policy_path, head_paths):
    method = method_from_yaml(name, policy_path, head_paths)

    def once():
        return evaluate(method, "sim_b", [(0, 36, "gown")], progress=False,
                        env_options=dict(FAST, horizon=3))  # fmt: skip

    (records, forces), (again, _) = once(), once()
    assert len(records) == 1 and records[0]["steps"] == 3 and len(forces[0]["force"]) == 3
    untimed = [{k: v for k, v in r.items() if k != "fcvp_decision_time_s"} for r in records]
    assert untimed == [{k: v for k, v in r.items() if k != "fcvp_decision_time_s"} for r in again]
    with pytest.raises(ValueError, match="pass no wrap_env"):
        evaluate(method, "sim_b", [(0, 36, "gown")], wrap_env=lambda env: env, progress=False)


@pytest.mark.parametrize("force, ratio", [(0.0, 0.0), (100.0, 1.0)])
def test_fcvp_records_its_infeasible_ratio_and_decision_time(force, ratio, policy_path):
    method = method_from_yaml("fcvp", policy_path, force_model_loader=stand_in_loader(force))
    records, _ = evaluate(method, "sim_b", [(0, 36, "gown"), (1, 36, "gown")], num_envs=2,
                          env_options=dict(FAST, horizon=3), progress=False)  # fmt: skip
    for record in records:
        assert record["fcvp_infeasible_ratio"] == ratio
        assert 0 < record["fcvp_decision_time_s"] < 1.0
        excess = record["fcvp_infeasible_excess_n"]  # the prediction over the env's tau, 1 N
        assert excess == pytest.approx(force - 1.0) if ratio else math.isnan(excess)


def test_the_fcvp_method_takes_the_envs_tau_or_its_own(policy_path):
    env = small_env().policy_view()
    assert method_from_yaml("fcvp", policy_path).wrap_env(env).transform.tau == 1.0
    own = method_from_yaml("fcvp", policy_path, tau=2.5, num_candidates=8, margin=0.5)
    transform = own.wrap_env(small_env()).transform
    assert (transform.tau, transform.num_candidates, transform.margin) == (2.5, 8, 0.5)


def test_missing_checkpoints_are_clear_errors():
    env = small_env()
    with pytest.raises(ValueError, match="set policy_path"):
        make_method("vision_only").make_policy(env)
    with pytest.raises(ValueError, match="set force_model_path"):
        make_method("fcvp").wrap_env(env)
    for name in HEADS:
        with pytest.raises(ValueError, match="set checkpoint_path"):
            make_method(name).make_policy(env)


def test_the_sim_b_baselines_report_the_trajectories_they_trained_on(head_paths):
    assert make_method("multimodal").used_sim_b_trajectories() is None
    method = make_method("force_residual", checkpoint_path=head_paths["residual"])
    assert method.used_sim_b_trajectories() == 12
    assert make_method("vision_only").used_sim_b_trajectories() == 0


def test_a_residual_head_acts_only_at_the_reach_it_was_trained_with(policy_path, head_paths):
    env = small_env()
    method = make_method("force_residual", policy_path=policy_path,
                         checkpoint_path=head_paths["residual"], residual_scale=1.0)  # fmt: skip
    with pytest.raises(ValueError, match=r"trained with residual_scale=0.5.*has 1.0"):
        method.make_policy(method.wrap_env(env))
    method = make_method("force_residual", policy_path=policy_path,
                         checkpoint_path=head_paths["residual"], residual_scale=0.5)  # fmt: skip
    method.make_policy(method.wrap_env(env))


def test_a_head_strays_from_pi_v_only_as_far_as_its_kind_allows(policy_path, head_paths, tmp_path):
    from fcvp_rl.engine.reach import action_gaps, by_region, summarize
    from fcvp_rl.envs import Episode

    episodes, options = [Episode(0, 36, "gown"), Episode(1, 36, "gown")], dict(horizon=3, **FAST)
    same = make_method("multimodal", policy_path=policy_path,
                       checkpoint_path=head_paths["multimodal"])  # fmt: skip
    assert summarize(action_gaps(same, "sim_b", episodes, options))["mean_gap"] < 1e-6  # pi_v
    config = HeadConfig(kind="residual", feature_dim=vision_net(make_actor()).net.feature_dim)
    head = make_head_actor(config)
    with torch.no_grad():
        head.module[0].module.mlp[-1].bias[:6].fill_(5.0)  # every residual at tanh(5): ~1
    path = tmp_path / "far.pt"
    save_checkpoint(path, kind="sac", config={"policy": {"head": config.to_dict(),
                                                         "residual_scale": 0.5}},
                    state={"actor": head.state_dict()})  # fmt: skip
    far = make_method("force_residual", policy_path=policy_path, checkpoint_path=str(path))
    gaps = action_gaps(far, "sim_b", episodes, options, num_envs=1)  # two rounds of one
    assert [g["gap"].numel() for g in gaps] == [3, 3]  # every step: no force past the limit
    gap = torch.cat([g["gap"] for g in gaps])
    assert gap.max() <= 0.5 + 1e-6 and gap.min() > 0  # the residual's reach bounds the gap
    regions = by_region(gaps, episodes)
    assert list(regions) == ["forward", "bent", "all"] and regions["all"]["steps"] == 6
    assert regions["all"]["share_above"]["0.5"] == 0.0


def test_vision_only_acts_in_its_mode_and_vision_random_replaces_with_probability_p(
    policy_path,
):
    env = small_env()
    td = env.reset()
    with set_exploration_type(ExplorationType.RANDOM):  # the mode even where others sample
        mode = method_from_yaml("vision_only", policy_path).make_policy(env)(td.clone())
    assert torch.allclose(mode["action"], mode["loc"].tanh())
    for p, replaced in ((0.0, False), (1.0, True)):
        policy = method_from_yaml("vision_random", policy_path, uniform_prob=p).make_policy(env)
        assert isinstance(policy, UniformMix)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = policy(td.clone())["action"]
        assert torch.allclose(action, mode["action"]) != replaced


# ------------------------------------------------------------------------- the registry


def test_an_unknown_method_lists_the_registered_ones():
    listed = str(list_methods()).replace("[", r"\[").replace("]", r"\]")
    with pytest.raises(ValueError, match=f"unknown method 'fcpv'; registered methods: {listed}"):
        make_method("fcpv")
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        get_method("nope")
    with pytest.raises(ValueError, match="needs a 'name'"):
        make_method({"tau": 1.0})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['kapa'\] for method 'fcvp'"):
        make_method({"name": "fcvp", "kapa": 1.0})
    with pytest.raises(ValueError, match="names method 'fcvp', not 'vision_only'"):
        get_method("vision_only").from_config({"name": "fcvp"})


def test_registering_checks_the_entry():
    @dataclass
    class NoTraining(Method):
        pass

    class NotADataclass(Method):
        training = Training(sims=(), data="none", sim_b_trajectories=0)

    with pytest.raises(ValueError, match="'fcvp' is already registered"):
        register_method("fcvp")(get_method("fcvp"))
    with pytest.raises(TypeError, match="training = Training"):
        register_method("no_training")(NoTraining)
    with pytest.raises(TypeError, match="needs a Method dataclass"):
        register_method("not_a_dataclass")(NotADataclass)

    @dataclass
    class UsesWithoutItsOption(Method):
        training = Training(sims=(), data="none", sim_b_trajectories=0, uses=("force_model",))

    with pytest.raises(TypeError, match="uses 'force_model'"):
        register_method("uses_without_its_option")(UsesWithoutItsOption)
    for name in ("no_training", "not_a_dataclass", "uses_without_its_option"):
        assert name not in list_methods()
    unregister_method("never_registered")  # a no-op


# ------------------------------------------------------------------------- fcvp-rl eval


def fcvp_rl_eval(*args: str, cwd) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # one torch thread, as in this process
    return subprocess.run([sys.executable, "-m", "fcvp_rl", "eval", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_cli_eval_runs_a_method_beside_a_policy(tmp_path, policy_path):
    run = tmp_path / "run"
    proc = fcvp_rl_eval(
        "method=vision_random", f"method.policy_path={policy_path}", "compare=[random]",
        "size=smoke", "num_envs=4", "env.horizon=3", "+env.substeps=10",
        "+env.settle_steps=3", "progress=false", f"hydra.run.dir={run}", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "| vision_random | **all regions** | 4 |" in proc.stdout
    with open(run / "episodes.csv") as f:
        assert [r["policy"] for r in csv.DictReader(f)] == ["vision_random"] * 4 + ["random"] * 4
    meta = OmegaConf.load(run / "metrics.json")["meta"]
    assert meta["policy"] == "vision_random" and meta["method"]["uniform_prob"] == 0.1


TOY_METHOD = """
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModuleBase

from fcvp_rl.baselines import Method, Training, register_method


class Constant(TensorDictModuleBase):
    in_keys, out_keys = ["pointcloud"], ["action"]

    def __init__(self, value):
        super().__init__()
        self.value = value

    def forward(self, td):
        return td.set("action", torch.full((*td.batch_size, 6), self.value))


@register_method("toy")
@dataclass
class Toy(Method):
    training = Training(sims=(), data="none", sim_b_trajectories=0)
    value: float = 0.0

    def make_policy(self, env):
        return Constant(self.value)
"""


def test_a_toy_method_from_a_temporary_file_runs_through_cli_eval(tmp_path):
    """README, Add a baseline: a method file and its yaml outside the package."""
    (tmp_path / "toy.py").write_text(TOY_METHOD)
    (tmp_path / "configs" / "method").mkdir(parents=True)
    (tmp_path / "configs" / "method" / "toy.yaml").write_text("name: toy\nvalue: 0.25\n")
    run = tmp_path / "run"
    proc = fcvp_rl_eval(
        "method=toy", f"plugins=[{tmp_path / 'toy.py'}]",
        f"hydra.searchpath=[file://{tmp_path / 'configs'}]", "size=smoke", "num_envs=4",
        "env.horizon=3", "+env.substeps=10", "+env.settle_steps=3", "progress=false",
        f"hydra.run.dir={run}", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "| toy | **all regions** | 4 |" in proc.stdout
    assert OmegaConf.load(run / "metrics.json")["meta"]["method"] == {"name": "toy", "value": 0.25}
    with open(run / "episodes.csv") as f:
        assert [r["policy"] for r in csv.DictReader(f)] == ["toy"] * 4
    assert "toy" not in list_methods()  # it lived in the subprocess only


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("method=vision_only", "policy=random"), "give policy= or method=, not both"),
        (("method=fcvp", "method.kapa=1"), "kapa"),  # hydra's struct mode
        (("method=fcvp",), "set force_model_path"),
    ],
)
def test_cli_eval_method_errors(tmp_path, overrides, message):
    proc = fcvp_rl_eval(*overrides, "size=smoke", "env.horizon=2", "+env.substeps=10",
                        "+env.settle_steps=3", f"hydra.run.dir={tmp_path}/run",
                        cwd=tmp_path)  # fmt: skip
    assert proc.returncode != 0
    assert message in proc.stderr


def test_the_methods_table_lists_every_registered_method() -> None:
    from fcvp_rl.baselines.registry import methods_table

    table = methods_table()
    for name in list_methods():
        assert f"| {name} |" in table
        trainer = f"`fcvp-rl train method={name}`"
        assert (trainer in table) == get_method(name).has_trainer()
    assert {n for n in list_methods() if get_method(n).has_trainer()} == {"vision_only", *HEADS}
    assert "force_model" not in list_methods()  # a part, trained by fcvp-rl train-force-model


def test_fcvp_filters_a_heads_distribution_as_a_safety_layer(policy_path, head_paths, tmp_path):
    """With ``proposal_path`` the filter samples the head, not ``pi_v``: with every candidate
    feasible it executes the head's mode (candidate 0); a residual head is refused."""
    torch.manual_seed(1)
    payload = load_checkpoint(head_paths["multimodal"], "sac")
    actor = load_head_actor(head_paths["multimodal"])
    with torch.no_grad():  # a head that left pi_v: its force branch reads the force
        for p in actor.parameters():
            p.add_(0.05 * torch.randn_like(p))
    strayed = tmp_path / "strayed.pt"
    save_checkpoint(strayed, kind="sac", config=payload["config"],
                    state={"actor": actor.state_dict()})  # fmt: skip
    method = method_from_yaml("fcvp", policy_path, proposal_path=str(strayed))
    env = method.wrap_env(small_env().policy_view())
    policy = method.make_policy(env)
    td = env.reset()
    td["force_history"] = torch.rand_like(td["force_history"])  # the head's branch reads it
    td = policy(td)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        mode = actor(td.clone())["action"]
    executed = env.step(td)["next", "fcvp_action"]
    assert torch.allclose(executed, mode, atol=1e-5)
    vision = load_actor(policy_path, env)(td.clone())["loc"].tanh()
    assert not torch.allclose(executed, vision, atol=1e-3)  # not pi_v's mode
    with pytest.raises(ValueError, match="residual head"):
        method_from_yaml("fcvp", policy_path, proposal_path=head_paths["residual"]).make_policy(env)
