"""The evaluation protocol: schedules, ``evaluate()``, summaries and ``fcvp-rl eval``."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from types import SimpleNamespace

import pytest
import torch
from torchrl.envs import StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, exploration_type

from fcvp_rl.core.checkpoint import CheckpointError
from fcvp_rl.core.metrics import episode_metrics
from fcvp_rl.core.stats import interval, separated, summarize
from fcvp_rl.engine import policies
from fcvp_rl.engine.evaluate import evaluate, write_results
from fcvp_rl.engine.policies import RandomPolicy, make_policy
from fcvp_rl.engine.rollout import validation_options
from fcvp_rl.engine.splits import HELDOUT_BODIES, TRAIN_BODIES, schedule
from fcvp_rl.envs.config import ALL_GARMENTS, Episode
from fcvp_rl.reporting.tables import FORCE_COLUMNS, table_markdown

# physics quality does not matter here: few substeps, short settling
FAST = dict(substeps=10, settle_steps=3)

# --------------------------------------------------------------------------- schedules


@pytest.mark.parametrize(
    "split, bodies, sizes",
    [("heldout", HELDOUT_BODIES, (4, 60, 180)), ("train", TRAIN_BODIES, (4, 60, 900))],
)
def test_schedule_sizes_use_only_the_splits_bodies(split, bodies, sizes):
    for size, n in zip(("smoke", "cpu", "paper"), sizes, strict=True):
        eps = schedule(split, size)
        assert len(eps) == n and len(set(eps)) == n
        assert {e.body for e in eps} <= set(bodies)
        assert {e.region for e in eps} == {0, 1, 2, 3}
        assert eps == schedule(split, size)  # the same list every time
    paper = schedule(split, "paper")
    assert {e.body for e in paper} == set(bodies)
    assert {e.garment for e in paper} == set(ALL_GARMENTS)


def test_schedule_contents_and_disjoint_splits():
    assert set(TRAIN_BODIES).isdisjoint(HELDOUT_BODIES)
    assert set(TRAIN_BODIES) | set(HELDOUT_BODIES) == set(range(54))
    # the paper's 45 training bodies per region; the held-out ones as they always were
    assert len(TRAIN_BODIES) == 45 and tuple(range(36, 45)) == HELDOUT_BODIES
    for size in ("smoke", "cpu", "paper"):
        held, train = schedule("heldout", size), schedule("train", size)
        assert {e.body for e in held}.isdisjoint(e.body for e in train)
    assert {e.body for e in schedule("heldout", "cpu")} == {36, 40, 44}
    assert schedule("heldout", "smoke") == [
        Episode(0, 36, "gown"),
        Episode(1, 36, "cardigan_1"),
        Episode(2, 36, "cardigan_2"),
        Episode(3, 36, "cardigan_3"),
    ]
    eps = schedule("heldout", "cpu", regions=(2,), garments=("gown",), elastic_scales=(0.5, 1))
    assert [(e.body, e.elastic_scale) for e in eps] == [
        (36, 0.5), (36, 1.0), (40, 0.5), (40, 1.0), (44, 0.5), (44, 1.0),
    ]  # fmt: skip


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(split="test", size="cpu"), "unknown split 'test'"),
        (dict(split="heldout", size="large"), "unknown schedule size 'large'"),
        (dict(split="heldout", size="cpu", regions=(4,)), "regions must lie in 0..3"),
        (dict(split="heldout", size="cpu", garments=("robe",)), "unknown garment"),
        (dict(split="heldout", size="cpu", regions=(1, 1)), "without repeats"),
    ],
)
def test_schedule_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        schedule(**kwargs)


# --------------------------------------------------------------------------- evaluate


def test_scripted_dresses_the_smoke_schedule_and_random_does_not():
    # Thresholds from the spread, not one trajectory: 40-step episodes of the smoke
    # schedule measured scripted 1.0 / 0.44-0.56 / 0.53-1.0 / 0.48-0.52 per region
    # (substeps 20 and 40) and random 0.0-0.46 per episode, means 0.64-0.74 against
    # 0.13-0.15; another CPU read scripted 0.69.
    eps = schedule("heldout", "smoke")
    ratios = {}
    for name in ("scripted", "random"):
        records, forces = evaluate(
            name, "sim_a", eps, num_envs=4, env_options=dict(horizon=40), progress=False
        )
        assert [r["episode"] for r in records] == [0, 1, 2, 3]
        assert [(r["region"], r["body"], r["garment"]) for r in records] == [
            (e.region, e.body, e.garment) for e in eps
        ]
        assert [r["region_name"] for r in records] == ["forward", "bent", "abducted", "lowered"]
        ratios[name] = [r["dressed_ratio"] for r in records]
    scripted, random = (sum(v) / len(v) for v in ratios.values())
    assert ratios["scripted"][0] >= 0.9  # the straight arm: dressed to the shoulder
    assert scripted >= 0.5 and random <= scripted - 0.3, ratios


def test_every_episode_recorded_once_with_safety_stops_and_a_short_last_round():
    eps = schedule("heldout", "cpu")[:7]  # 3 + 3 + 1: num_envs does not divide it
    tau, limit, horizon = 0.1, 0.5, 25
    options = dict(FAST, horizon=horizon, tau=tau, safety_limit=limit, stop_at_limit=True)
    records, forces = evaluate("random", "sim_a", eps, num_envs=3, env_options=options,
                               progress=False)  # fmt: skip
    assert [r["episode"] for r in records] == list(range(7))
    assert [(r["region"], r["body"], r["garment"]) for r in records] == [
        (e.region, e.body, e.garment) for e in eps
    ]
    stopped = [r for r in records if r["stopped"]]
    assert stopped and len(stopped) < len(records)  # random actions trip the 0.5 N stop
    for r, series in zip(records, forces, strict=True):
        f = torch.tensor(series["force"])
        assert set(series) == set(FORCE_COLUMNS)
        assert all(len(s) == r["steps"] for s in series.values())
        if r["stopped"]:  # ended at its first step over the limit, not recorded after
            assert r["steps"] < horizon and f[-1] > limit and (f[:-1] <= limit).all()
        else:
            assert r["steps"] == horizon and (f <= limit).all()
        hinge = (f - tau).clamp(min=0).mean()
        assert r["avg_force_violation"] == pytest.approx(float(hinge), rel=1e-4, abs=1e-6)
        assert r["peak_force"] == pytest.approx(float(f.max()), rel=1e-5)
        assert r["mean_force"] == pytest.approx(float(f.mean()), rel=1e-4)
        assert 0 <= r["dressed_ratio"] <= r["max_dressed_ratio"] <= 1


def test_robot_protocol_read_off_the_full_run_equals_a_run_with_the_stop_on():
    eps = schedule("heldout", "cpu")[:6]
    options = dict(FAST, horizon=25, tau=0.1, safety_limit=0.5)
    full, full_forces = evaluate("random", "sim_a", eps, num_envs=3, env_options=options,
                                 progress=False)  # fmt: skip
    stopped, _ = evaluate("random", "sim_a", eps, num_envs=3, progress=False,
                          env_options=dict(options, stop_at_limit=True))  # fmt: skip
    assert all(r["steps"] == 25 and not r["stopped"] for r in full)  # no stop: full horizon
    assert any(r["would_stop"] for r in full) and not all(r["would_stop"] for r in full)
    for a, b, series in zip(full, stopped, full_forces, strict=True):
        assert b["steps"] == a["robot_steps"] and b["stopped"] == a["would_stop"]
        for key in ("robot_steps", "robot_dressed_ratio", "robot_success", "would_stop"):
            assert a[key] == b[key], key
        assert a["robot_avg_force_violation"] == pytest.approx(b["robot_avg_force_violation"])
        f = torch.tensor(series["force"])
        assert a["avg_force_violation"] == pytest.approx(float((f - 0.1).clamp(min=0).mean()))


def test_protocols_on_a_hand_made_force_series():
    # 150 steps; the force passes the 15 N limit first at step 40 (20 N) and stays high
    force = [2.0] * 39 + [20.0] + [30.0] * 110
    ratio = [t / 150 for t in range(1, 151)]
    success = [r >= 0.85 for r in ratio]
    m = episode_metrics(force, ratio, success, tau=5.0, safety_limit=15.0, horizon=150)
    v_stop = 20.0 - 5.0
    # robot: 39 steps under tau, the stop's 15 N violation at step 40, held for 110 more
    assert m["robot_steps"] == 40
    assert m["robot_avg_force_violation"] == pytest.approx((v_stop + 110 * v_stop) / 150)
    assert m["robot_dressed_ratio"] == pytest.approx(40 / 150) and not m["robot_success"]
    # paper: every step of the horizon counts at its own force
    assert m["avg_force_violation"] == pytest.approx((v_stop + 110 * 25.0) / 150)
    assert m["dressed_ratio"] == 1.0 and m["success"] and m["would_stop"]
    assert m["above_tau"] == pytest.approx(111 / 150)
    assert m["median_force"] == 30.0 and m["peak_force"] == 30.0
    calm = episode_metrics([1.0, 6.0], [0.2, 0.3], [False, False], 5.0, 15.0, 2)
    assert not calm["would_stop"] and calm["robot_steps"] == 2
    assert calm["robot_avg_force_violation"] == calm["avg_force_violation"] == 0.5
    with pytest.raises(ValueError, match="must end at its first stop"):
        episode_metrics([1.0], [0.1], [False], 5.0, 15.0, 150)  # short, but no stop


def test_evaluate_takes_a_callable_under_deterministic_exploration_and_wraps_the_env():
    seen = []

    def still(td):
        seen.append((exploration_type(), int(td["step_count"].max())))
        td["action"] = torch.zeros(*td.batch_size, 6)
        return td

    eps = [(0, 36, "gown")]
    records, _ = evaluate(still, "sim_a", eps, env_options=dict(FAST, horizon=3), progress=False,
                          wrap_env=lambda env: TransformedEnv(env, StepCounter()))  # fmt: skip
    assert len(records) == 1 and records[0]["steps"] == 3
    assert seen == [(ExplorationType.DETERMINISTIC, t) for t in range(3)]
    # a series of the caller's own, read off each step's input and the env's "next"
    series = {"step": lambda td: td["step_count"], "next_step": lambda td: td["next", "step_count"]}
    counted = lambda env: TransformedEnv(env, StepCounter())  # noqa: E731
    _, steps = evaluate(still, "sim_a", eps, env_options=dict(FAST, horizon=3), progress=False,
                        wrap_env=counted, series=series)  # fmt: skip
    assert steps[0]["step"] == [0.0, 1.0, 2.0] and steps[0]["next_step"] == [1.0, 2.0, 3.0]
    assert set(steps[0]) == {*FORCE_COLUMNS, "step", "next_step"}
    with pytest.raises(ValueError, match=r"series \['force'\] are traced already"):
        evaluate(still, "sim_a", eps, progress=False, series={"force": lambda td: td["action"]})
    with pytest.raises(ValueError, match=r"may not set \['garments'\]"):
        evaluate(still, "sim_a", eps, env_options=dict(garments=("gown",)), progress=False)


def test_evaluate_is_repeatable():
    def once():
        return evaluate("random", "sim_b", [(1, 40, "cardigan_2")], seed=5, progress=False,
                        env_options=dict(FAST, horizon=4))  # fmt: skip

    assert once() == once()


# --------------------------------------------------------------------------- policies


def test_make_policy_errors_and_checkpoint_loading(tmp_path, monkeypatch):
    env = SimpleNamespace(device=torch.device("cpu"))
    with pytest.raises(ValueError, match="unknown policy 'scrpited'.*scripted.*random"):
        make_policy("scrpited", env)
    with pytest.raises(FileNotFoundError, match="checkpoint 'runs/none.pt' not found"):
        make_policy("runs/none.pt", env)
    assert isinstance(make_policy("random", env), RandomPolicy)
    ckpt = tmp_path / "actor.pt"
    ckpt.write_bytes(b"")  # a truncated file: a clear error, not a pickle traceback
    with pytest.raises(CheckpointError, match="actor.pt"):
        make_policy(str(ckpt), env)
    monkeypatch.setattr(policies, "load_policy", lambda path, device: ("loaded", path, device))
    assert make_policy(str(ckpt), env) == ("loaded", str(ckpt), "cpu")


def test_random_policy_is_seeded():
    from tensordict import TensorDict

    a = RandomPolicy(seed=3)(TensorDict(batch_size=[4]))["action"]
    b = RandomPolicy(seed=3)(TensorDict(batch_size=[4]))["action"]
    assert torch.equal(a, b) and a.shape == (4, 6) and a.abs().max() <= 1


# --------------------------------------------------------------------------- summaries


def _rec(region, force, ratio=0.5, seed=0):
    """A record of a hand-made force series (tau 1 N, limit 10 N, horizon = its length)."""
    m = episode_metrics(force, [ratio] * len(force), [ratio >= 0.85] * len(force), 1.0, 10.0,
                        len(force))  # fmt: skip
    return dict(m, region=region, seed=seed, stopped=False)


def test_summarize_per_region_and_across_regions_with_intervals():
    records = [_rec(0, [0.5, 2.0], 0.9), _rec(0, [0.5, 0.5], 0.5), _rec(2, [20.0, 0.0], 0.4)]
    s = summarize(records)
    assert list(s["regions"]) == ["forward", "abducted"]
    fwd, abd, every = s["regions"]["forward"], s["regions"]["abducted"], s["all"]
    assert (fwd["episodes"], abd["episodes"], every["episodes"]) == (2, 1, 3)
    assert fwd["paper"]["dressed_ratio"]["value"] == pytest.approx(0.7)
    assert fwd["paper"]["force_violation"]["value"] == pytest.approx(0.25)  # (0.5 + 0) / 2
    assert fwd["paper"]["success"]["value"] == 0.5 and fwd["paper"]["would_stop"]["value"] == 0
    assert abd["paper"]["force_violation"]["value"] == pytest.approx(9.5)
    assert abd["robot"]["force_violation"]["value"] == pytest.approx(19.0)  # 19 N held
    assert abd["robot"]["stop"]["value"] == 1.0
    # across regions: the mean of region means
    assert every["paper"]["dressed_ratio"]["value"] == pytest.approx(0.55)
    assert every["robot"]["force_violation"]["value"] == pytest.approx((0.25 + 19.0) / 2)
    for stats in (fwd, every):
        for block in (stats["paper"], stats["robot"]):
            for entry in block.values():
                low, high = entry["ci"]
                assert low <= entry["value"] + 1e-12 and entry["value"] <= high + 1e-12
    with pytest.raises(ValueError, match="no records"):
        summarize([])


def test_bootstrap_interval_covers_the_mean_and_separates_distinct_samples():
    rng = torch.Generator().manual_seed(0)
    low = [torch.rand(15, generator=rng).tolist() for _ in range(4)]  # mean 0.5
    high = [(torch.rand(15, generator=rng) + 2).tolist() for _ in range(4)]  # mean 2.5
    a, b = interval(low), interval(high)
    assert a["ci"][0] < 0.5 < a["ci"][1] and b["ci"][0] < 2.5 < b["ci"][1]
    assert separated(a, b) == -1 and separated(b, a) == 1 and separated(a, a) == 0
    assert interval(low) == a  # seeded: the same interval for the same numbers
    iqm = interval([[0.0, 0.0, 0.0, 100.0], [0.0, 0.0, 0.0, 0.0]], "iqm")
    assert iqm["value"] == 0.0  # the interquartile mean ignores the heavy tail


def test_table_names_the_split_and_puts_policies_side_by_side():
    a, b = summarize([_rec(0, [1.5], 0.9)], 0), summarize([_rec(0, [11.0], 0.1)], 0)
    table = table_markdown({"scripted": a, "random": b}, "heldout", "sim_b")
    lines = table.splitlines()
    assert "`heldout`" in lines[0] and "sim_b" in lines[0]
    assert ("| scripted | forward | 1 | 0.900 | 0.500 | 100.0% | 0.0% | 0.900 | 0.500 "
            "| 0.0% |") in lines  # fmt: skip
    assert ("| random | **all regions** | 1 | 0.100 | 10.000 | 100.0% | 100.0% | 0.100 "
            "| 10.000 | 100.0% |") in lines  # fmt: skip
    with pytest.raises(ValueError, match="not one summary"):
        table_markdown(a, "heldout")


def test_episodes_csv_has_the_keys_of_every_record_and_fcvp_stats_are_summarized(tmp_path):
    plain = [dict(policy="scripted", episode=0, **_rec(0, [0.5]))]
    fcvp = [dict(policy="fcvp", episode=0, **_rec(0, [1.5]), fcvp_infeasible_ratio=0.25,
                 fcvp_decision_time_s=0.01)]  # fmt: skip
    summary = {"scripted": summarize(plain), "fcvp": summarize(fcvp)}
    assert "fcvp" not in summary["scripted"]["all"]
    assert summary["fcvp"]["all"]["fcvp"]["infeasible_ratio"]["value"] == 0.25
    series = {k: [1.0] for k in FORCE_COLUMNS}
    paths = write_results(tmp_path, plain + fcvp, [series, series], summary, {"split": "heldout"})
    with open(paths["episodes"]) as f:
        rows = list(csv.DictReader(f))
    assert [r["fcvp_infeasible_ratio"] for r in rows] == ["", "0.25"]


# --------------------------------------------------------------------------- fcvp-rl eval


def fcvp_rl(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fcvp_rl", "eval", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_cli_eval_writes_every_file(tmp_path):
    run = tmp_path / "run"
    proc = fcvp_rl(
        "policy=scripted", "compare=[random]", "env=sim_a", "size=smoke", "num_envs=4",
        "env.horizon=5", "+env.substeps=10", "+env.settle_steps=3",
        "progress=false", f"hydra.run.dir={run}", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "| scripted | **all regions** | 4 |" in proc.stdout
    with open(run / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["policy"], r["episode"]) for r in rows] == [
        (p, str(i)) for p in ("scripted", "random") for i in range(4)
    ]
    assert {"region_name", "dressed_ratio", "avg_force_violation", "stopped"} <= set(rows[0])
    with open(run / "forces.csv") as f:
        steps = list(csv.DictReader(f))
    assert len(steps) == sum(int(r["steps"]) for r in rows)
    assert list(steps[0]) == ["policy", "seed", "episode", "step", *FORCE_COLUMNS]
    metrics = json.loads((run / "metrics.json").read_text())
    meta = metrics["meta"]
    assert (meta["policy"], meta["compare"], meta["physics"]) == ("scripted", ["random"], "sim_a")
    assert (meta["split"], meta["size"], meta["seeds"], meta["episodes"]) == ("heldout", "smoke",
                                                                              [0], 4)  # fmt: skip
    assert meta["wall_time_s"] > 0 and "git_commit" in meta
    assert meta["env_options"]["horizon"] == 5
    assert set(metrics["summary"]) == {"scripted", "random"}
    assert metrics["summary"]["scripted"]["all"]["episodes"] == 4
    assert "`heldout`" in (run / "table.md").read_text()


@pytest.mark.parametrize(
    "override, message",
    [
        ("polcy=random", "polcy"),  # a misspelt key: hydra's struct mode
        ("policy=scrpited", "unknown policy 'scrpited'"),
    ],
)
def test_cli_eval_rejects_bad_input(tmp_path, override, message):
    proc = fcvp_rl(override, f"hydra.run.dir={tmp_path}/run", cwd=tmp_path)
    assert proc.returncode != 0
    assert message in proc.stderr


def test_a_validation_env_has_the_stages_tau_history_and_safety_limit():
    from fcvp_rl.envs import load_env_config, make_env_from_config

    stage = {**load_env_config("sim_b"), "tau": 4.0, "history": 3, "safety_limit": 12.0}
    options = validation_options(stage, 40, reward={"force_weight": 0.2})
    assert options["id"] == stage["id"]  # the registered env, as the stage builds it
    env = make_env_from_config({**options, "physics": stage["physics"]}, num_envs=1, **FAST)
    task = env.task_config
    assert (task.tau, task.safety_limit, task.horizon, task.stop_at_limit) == (4.0, 12.0, 40, True)
    assert env.sensor_config.history == 3 and task.reward.force_weight == 0.2


def test_evaluation_builds_the_registered_env_its_config_names():
    """The env options' ``id`` (``configs/env``'s) picks the registered env a schedule runs
    in, so a second registered env is evaluated as it trains."""
    from fcvp_rl.envs import DressingEnv, register_env

    built = []

    @register_env("CountedDressing-v0")
    def counted(**kw):
        built.append(kw["physics"])
        return DressingEnv(**kw)

    options = dict(FAST, horizon=2, id="CountedDressing-v0")
    records, _ = evaluate("scripted", "sim_b", [(0, 36, "gown")], env_options=options,
                          progress=False)  # fmt: skip
    assert built == ["sim_b"] and len(records) == 1
    with pytest.raises(ValueError, match="unknown env 'Nope-v0'"):
        evaluate("scripted", "sim_b", [(0, 36, "gown")], env_options={**options, "id": "Nope-v0"},
                 progress=False)  # fmt: skip
