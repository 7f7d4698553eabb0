"""``fcvp-rl figure``: the comparison pipeline writes every artefact, from a trained
pipeline (smoke scale, tiny budgets) or from the committed checkpoints."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fcvp_rl.baselines import get_method, list_methods
from fcvp_rl.core.checkpoint import load_checkpoint

REPO = Path(__file__).resolve().parents[1]
TINY = ["env.horizon=4", "+env.settle_steps=3", "num_envs=4", "progress=false"]


def fcvp_rl_figure(*args: str, cwd) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


def check_artefacts(run: Path, methods: list[str], figure_files) -> dict:
    figure_files(run)  # every file (conftest.py)
    metrics = json.loads((run / "metrics.json").read_text())
    assert list(metrics["methods"]) == methods
    table = (run / "table.md").read_text()
    for name in methods:
        assert f"| {name} |" in table
    return metrics


def test_figure_smoke_trains_every_part_and_writes_every_artefact(tmp_path, figure_files):
    run = tmp_path / "run"
    stages = '["env.horizon=4","+env.settle_steps=3"]'
    proc = fcvp_rl_figure("scale=smoke", f"stage_overrides={stages}", *TINY,
                          f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    defaults = ["fcvp", "vision_only", "vision_random", "force_only", "multimodal",
                "force_residual", "multimodal_safe_rl"]  # fmt: skip
    # the figure's default list: every method but the privileged (sim-only) upper bounds
    assert sorted(defaults) == [n for n in list_methods() if not get_method(n).training.privileged]
    metrics = check_artefacts(run, defaults, figure_files)
    meta = metrics["meta"]
    assert meta["train"] and meta["split"] == "heldout" and meta["physics"] == "sim_b"
    assert len(meta["stages"]) == 6  # vision policy, data, force model, three RL heads
    for part in ("vision_only", "force_model", "multimodal", "force_residual"):
        assert Path(meta["parts"][part]).is_file() and str(run) in meta["parts"][part]
    residual = load_checkpoint(meta["parts"]["force_residual"], "sac")["config"]["policy"]
    assert residual["residual_scale"] == 0.5  # the reach it acts at, checked when it acts
    trajectories = {k: m["sim_b_trajectories"] for k, m in metrics["methods"].items()}
    assert trajectories["vision_only"] == 0 and trajectories["fcvp"] == 8  # collect size=smoke
    assert trajectories["multimodal"] > 0 and trajectories["force_only"] == trajectories["fcvp"]
    # resume=true on the same folder: every stage is done, the rows evaluated before are
    # kept, and only the new one is evaluated
    new_row = "+variants.fcvp_k2={method:fcvp,num_candidates:2}"
    proc = fcvp_rl_figure("scale=smoke", f"stage_overrides={stages}", *TINY, "resume=true",
                          "methods=[fcvp,multimodal]", new_row, f"hydra.run.dir={run}",
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics_again = check_artefacts(run, ["fcvp", "multimodal", "fcvp_k2"], figure_files)
    again = metrics_again["meta"]
    assert again["stages"] == []
    for part in ("vision_only", "force_model", "multimodal"):
        assert again["parts"][part] == meta["parts"][part]
    kept = {n: r["reused"] for n, r in again["rows"].items()}
    assert kept == {"fcvp": True, "multimodal": True, "fcvp_k2": False}
    for name in ("fcvp", "multimodal"):
        assert again["rows"][name] == {**meta["rows"][name], "reused": True}
        assert metrics_again["methods"][name] == metrics["methods"][name]
    assert again["rows"]["fcvp_k2"]["key"] != again["rows"]["fcvp"]["key"]
    assert "- **Kept** (`resume=true`" in (run / "card.md").read_text()


def test_figure_from_committed_checkpoints_evaluates_only(tmp_path, figure_files):
    run = tmp_path / "run"
    proc = fcvp_rl_figure("scale=smoke", "train=false", "methods=[fcvp,vision_only,force_only]",
                          "paper=false", *TINY, f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = check_artefacts(run, ["fcvp", "vision_only", "force_only"], figure_files)
    parts = metrics["meta"]["parts"]
    assert parts["vision_only"] == str(REPO / "results/vision_only_cpu/policy.pt")
    assert metrics["meta"]["stages"] == [] and metrics["paper"] is None
    assert metrics["methods"]["fcvp"]["sim_b_trajectories"] == 180


def test_parts_of_several_training_seeds_act_at_their_evaluation_seeds(tmp_path, figure_files):
    """``checkpoints.<part>: [one file per training seed]``: the k-th evaluation seed acts
    with the k-th file; its records carry the training seed (the hierarchical bootstrap's
    level), and the table says how many seeds a row has."""
    shipped = REPO / "results/fcvp_cpu/force_model/force_model.pt"
    second = tmp_path / "force_model_s1.pt"  # another seed's file (the same weights)
    second.write_bytes(shipped.read_bytes())
    run = tmp_path / "run"
    proc = fcvp_rl_figure("scale=smoke", "train=false", "methods=[force_only,vision_only]",
                          f"checkpoints.force_model=[{shipped},{second}]", "seeds=[0,1]",
                          "paper=false", *TINY, f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = check_artefacts(run, ["force_only", "vision_only"], figure_files)
    force_only, vision_only = (metrics["methods"][n] for n in ("force_only", "vision_only"))
    assert force_only["train_seeds"] == 2 and vision_only["train_seeds"] == 1
    assert force_only["sim_b_trajectories"] == 180  # the mean per training seed
    with open(run / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    seeds = {name: {(r["seed"], r["train_seed"]) for r in rows if r["policy"] == name}
             for name in ("force_only", "vision_only")}  # fmt: skip
    assert seeds["force_only"] == {("0", "0"), ("1", "1")}  # seed k acts with file k
    assert seeds["vision_only"] == {("0", ""), ("1", "")}
    assert "training seeds" in (run / "table.md").read_text()

    proc = fcvp_rl_figure("scale=smoke", "train=false", "methods=[force_only]",
                          f"checkpoints.force_model=[{shipped},{second}]", "seeds=[0,1,2]",
                          *TINY, f"hydra.run.dir={tmp_path}/bad", cwd=tmp_path)  # fmt: skip
    assert proc.returncode != 0 and "as many evaluation seeds" in proc.stderr


TOY_TRAINED = '''
"""A toy trained method: it "trains" by trying constant actions in the env and keeping the
one that dresses furthest; it acts by executing that action."""
from dataclasses import dataclass

import torch
from omegaconf import OmegaConf
from tensordict.nn import TensorDictModule

from fcvp_rl.baselines import Method, Training, budget, register_method
from fcvp_rl.envs import make_env_from_config


class Constant(torch.nn.Module):
    def __init__(self, action):
        super().__init__()
        self.register_buffer("action", action)

    def forward(self, ee_force):
        return self.action.expand(*ee_force.shape[:-1], 6)


@register_method("toy_trained")
@dataclass
class ToyTrained(Method):
    training = Training(sims=("sim_b",), data="constant actions tried in sim B",
                        sim_b_trajectories=3)
    training_keys = ("candidates",)  # read by train only
    checkpoint_path: str | None = None

    @classmethod
    def train(cls, cfg, out):
        steps = budget(cfg)["steps"]
        candidates = torch.tensor(cfg.method.candidates, dtype=torch.float32)
        env = make_env_from_config(OmegaConf.to_container(cfg.env, resolve=True),
                                   num_envs=len(candidates), seed=int(cfg.seed))
        td = env.reset()
        for _ in range(steps):
            td = env.step(td.set("action", candidates))["next"].clone()
        best = candidates[td["dressed_ratio"].squeeze(-1).argmax()]
        torch.save({"action": best}, out / "policy.pt")
        return {"artifact": str(out / "policy.pt"), "steps": steps, "action": best.tolist()}

    def make_policy(self, env):
        action = torch.load(self.checkpoint_path, weights_only=True)["action"]
        return TensorDictModule(Constant(action), in_keys=["ee_force"], out_keys=["action"])
'''

TOY_TRAINED_YAML = """name: toy_trained
checkpoint_path: null
candidates: [[0, 0, 1, 0, 0, 0], [0, 0, -1, 0, 0, 0], [1, 0, 0, 0, 0, 0]]
budgets:
  smoke: {steps: 2}
  cpu: {steps: 20}
  paper: {steps: 150}
"""


def test_a_toy_trained_method_from_a_temporary_file_trains_through_figure(tmp_path, figure_files):
    """README, Add a baseline: a trained method is one file and one yaml, outside the
    package; ``figure train=true`` runs its trainer as a stage and evaluates its output."""
    (tmp_path / "toy_trained.py").write_text(TOY_TRAINED)
    (tmp_path / "configs" / "method").mkdir(parents=True)
    (tmp_path / "configs" / "method" / "toy_trained.yaml").write_text(TOY_TRAINED_YAML)
    run = tmp_path / "run"
    stages = '["env.horizon=4","+env.settle_steps=3","+env.substeps=10"]'
    proc = fcvp_rl_figure("scale=smoke", "train=true", "methods=[toy_trained]", "paper=false",
                          f"plugins=[{tmp_path / 'toy_trained.py'}]",
                          f"hydra.searchpath=[file://{tmp_path / 'configs'}]",
                          f"stage_overrides={stages}", *TINY, f"hydra.run.dir={run}",
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = check_artefacts(run, ["toy_trained"], figure_files)
    (command,) = metrics["meta"]["stages"]  # its own stage only: it uses no other part
    assert command.startswith("fcvp-rl train ") and " method=toy_trained env=sim_b " in command
    card = json.loads((run / "train" / "toy_trained" / "train.json").read_text())
    assert card["result"]["steps"] == 2  # budgets.smoke of its yaml
    assert card["result"]["action"] in [[0, 0, 1, 0, 0, 0], [0, 0, -1, 0, 0, 0], [1, 0, 0, 0, 0, 0]]
    assert metrics["meta"]["parts"]["toy_trained"] == str(run / "train/toy_trained/policy.pt")


def test_the_stages_follow_what_each_method_uses(tmp_path):
    """``train=true`` trains a used part before its users, and only what is used."""
    from hydra import compose, initialize_config_module

    from fcvp_rl.pipeline.stages import plan_stages

    def names(*methods: str) -> list[str]:
        with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
            cfg = compose("figure", overrides=[f"methods=[{','.join(methods)}]"])
        return [stage.name for stage in plan_stages(cfg, tmp_path)]

    assert names("vision_random") == ["vision_only"]
    assert names("force_only") == ["vision_only", "collect", "force_model"]
    assert names("multimodal", "fcvp") == ["vision_only", "collect", "force_model", "multimodal"]
    assert names("force_residual", "vision_only") == ["vision_only", "force_residual"]
    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        cfg = compose("figure", overrides=["methods=[fcvp,force_residual]"])
    stages = {stage.name: stage for stage in plan_stages(cfg, tmp_path)}
    policy = f"method.policy_path={tmp_path / 'vision_only' / 'policy.pt'}"
    assert policy in stages["force_residual"].args
    assert f"policy={tmp_path / 'vision_only' / 'policy.pt'}" in stages["collect"].args
    assert f"data={tmp_path / 'data_sim_b'}" in stages["force_model"].args


def test_resume_trains_again_a_stage_whose_output_is_gone(tmp_path):
    """A committed results folder keeps a stage's ``train.json`` but may lack the model it
    made: resuming there trains that stage again instead of skipping to a missing file."""
    from fcvp_rl.pipeline.stages import Stage, finished

    folder = tmp_path / "force_model"
    stage = Stage("force_model", ("train-force-model",), folder / "force_model.pt",
                  folder / "train.json")  # fmt: skip
    assert not finished(stage)  # never ran
    folder.mkdir()
    stage.done.write_text("{}")
    assert not finished(stage)  # its record, not its model
    stage.output.write_bytes(b"model")
    assert finished(stage)


def test_a_stages_own_overrides_win_over_the_figures(tmp_path, monkeypatch):
    """A study's part may set what the figure sets for every stage (``seed``, a budget):
    the part's value is the one its command runs with (hydra takes the last)."""
    import fcvp_rl.pipeline.stages as stages

    ran = []
    folder = tmp_path / "force_model_s1"

    def stage_run(args, log_path, launcher=None) -> None:  # the stage, as if it trained
        ran.append(args)
        folder.mkdir()
        (folder / "force_model.pt").touch()

    monkeypatch.setattr(stages, "_stage", stage_run)
    stage = stages.Stage("force_model_s1",
                         ("train-force-model", "data=d", "seed=1", "budgets.cpu.epochs=2"),
                         folder / "force_model.pt", folder / "train.json")  # fmt: skip
    cfg = _figure_cfg("seed=0", 'stage_overrides=["budgets.cpu.epochs=6"]')
    stages.train_parts(cfg, tmp_path, [stage])
    (args,) = ran
    assert args[0] == "train-force-model"
    assert [a for a in args if a.startswith("seed=")][-1] == "seed=1"
    assert [a for a in args if a.startswith("budgets.cpu.epochs=")][-1] == "budgets.cpu.epochs=2"


def test_a_stage_that_finishes_without_a_file_it_promises_fails_naming_it(
    tmp_path, monkeypatch
):
    """A head's training that never reaches a snapshot count exits 0; the figure stops
    there, naming the snapshot, not when a row loads it after the other stages."""
    import fcvp_rl.pipeline.stages as stages

    folder = tmp_path / "head"

    def stage_run(args, log_path, launcher=None) -> None:  # trains, writes no snapshot
        folder.mkdir()
        (folder / "policy.pt").touch()

    monkeypatch.setattr(stages, "_stage", stage_run)
    shot = folder / "finetune" / "snapshots" / "episodes_80.pt"
    stage = stages.Stage("head", ("train", "method=multimodal"), folder / "policy.pt",
                         folder / "train.json", (shot,))  # fmt: skip
    with pytest.raises(RuntimeError, match="stage head finished without .*episodes_80.pt"):
        stages.train_parts(_figure_cfg(), tmp_path, [stage])


def test_a_rows_key_follows_its_files_contents_not_their_place(tmp_path):
    """``resume=true`` keeps a row only while its key holds: a checkpoint moved (a clone in
    another folder) keeps it, one retrained in place changes it, and so does the schedule."""
    from fcvp_rl.baselines import make_method
    from fcvp_rl.pipeline.cache import row_key

    def key(path: Path, episodes: list) -> str:
        method = make_method({"name": "vision_only", "policy_path": str(path)})
        return row_key(method, {"physics": "sim_b"}, episodes, [0], 4)

    first, moved = tmp_path / "a.pt", tmp_path / "b.pt"
    first.write_bytes(b"weights")
    moved.write_bytes(b"weights")
    before = key(first, [{"body": 30}])
    assert key(moved, [{"body": 30}]) == before
    assert key(first, [{"body": 31}]) != before
    first.write_bytes(b"weights, retrained")
    assert key(first, [{"body": 30}]) != before


def test_a_still_arms_episodes_key_as_before_episodes_had_a_motion_seed():
    """The committed figures' rows stay reusable (``resume=true``): a still arm's episode
    keys as it did before ``Episode.motion_seed`` existed; a moving arm's keys its seed."""
    from fcvp_rl.baselines import make_method
    from fcvp_rl.envs import Episode
    from fcvp_rl.pipeline.cache import row_key

    method = make_method({"name": "vision_random"})

    def key(episodes: list) -> str:
        return row_key(method, {"physics": "sim_b"}, episodes, [0], 4)

    old = "Episode(region=1, body=40, garment='gown', elastic_scale=1.0)"
    assert key([Episode(1, 40, "gown")]) == key([old])
    assert key([Episode(1, 40, "gown", motion_seed=3)]) != key([old])


def test_the_committed_figure_resumes_without_evaluating_a_row():
    """``fcvp-rl figure resume=true`` with the committed figure's own config keeps every
    row: a method option added since, left unset, and the still arm's episodes key as the
    rows were evaluated (re-evaluating them is an hour on 2 cores)."""
    from omegaconf import OmegaConf

    from fcvp_rl.apps.figure import row_keys

    folder = REPO / "results" / "figure_cpu"
    stored = json.loads((folder / "metrics.json").read_text())["meta"]["rows"]
    keys = row_keys(OmegaConf.load(folder / "config.yaml"))
    assert keys == {name: row["key"] for name, row in stored.items()}


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("methods=[fcvp,fcpv]",), "unknown method 'fcpv'"),
        (("+method_options.fcvp.kapa=1",), "unknown key(s) ['kapa'] for method 'fcvp'"),
        (("+method_options.force_only.seed=1", "methods=[fcvp]"), "does not list"),
    ],
)
def test_figure_rejects_bad_methods_before_any_work(tmp_path, overrides, message):
    proc = fcvp_rl_figure("scale=smoke", *overrides, *TINY, f"hydra.run.dir={tmp_path}/run",
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode != 0 and message in proc.stderr
    assert not (tmp_path / "run" / "train").exists()


def _figure_cfg(*overrides: str):
    from hydra import compose, initialize_config_module

    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        return compose("figure", overrides=list(overrides))


def test_variants_are_rows_of_their_method_with_other_options():
    from fcvp_rl.pipeline.rows import build_methods
    from fcvp_rl.pipeline.stages import plan_stages

    cfg = _figure_cfg(
        "methods=[fcvp,fcvp_oracle]",
        "+method_options.fcvp.num_candidates=16",
        "+variants.fcvp_h3={method:fcvp,force_model_path:h3.pt}",
        "+variants.fcvp_oracle_h3={method:fcvp_oracle,lookahead:3,num_candidates:8}",
    )
    parts = {"vision_only": "pi.pt", "force_model": "h1.pt"}
    methods = build_methods(cfg, parts, seed=2)
    assert list(methods) == ["fcvp", "fcvp_oracle", "fcvp_h3", "fcvp_oracle_h3"]
    assert [type(m).name for m in methods.values()] == ["fcvp", "fcvp_oracle"] * 2
    fcvp, h3 = methods["fcvp"], methods["fcvp_h3"]
    assert (fcvp.force_model_path, h3.force_model_path) == ("h1.pt", "h3.pt")
    assert fcvp.num_candidates == h3.num_candidates == 16  # method_options reach its variants
    assert h3.policy_path == "pi.pt" and h3.seed == 2  # parts and the seed as for its method
    oracle = methods["fcvp_oracle_h3"]
    assert (oracle.lookahead, oracle.num_candidates, methods["fcvp_oracle"].lookahead) == (3, 8, 1)
    assert type(oracle).training.privileged and not type(h3).training.privileged
    # a variant's parts by the part's name or by its method's file option (a head's
    # snapshot of every training seed, the figure's equal-data row)
    cfg = _figure_cfg(
        "methods=[multimodal]",
        "+variants.fcvp_fm2={method:fcvp,parts:{force_model:fm2}}",
        "+variants.mm_16k={method:multimodal,parts:{checkpoint_path:mm_16k}}",
    )
    parts = {"vision_only": "pi.pt", "force_model": "h1.pt", "fm2": "h2.pt",
             "multimodal": "mm.pt", "mm_16k": "mm_16k.pt"}  # fmt: skip
    methods = build_methods(cfg, parts)
    assert methods["fcvp_fm2"].force_model_path == "h2.pt"
    assert (methods["multimodal"].checkpoint_path, methods["mm_16k"].checkpoint_path) == (
        "mm.pt", "mm_16k.pt")  # fmt: skip
    stages = plan_stages(_figure_cfg("methods=[vision_only]", "+variants.f={method:fcvp}"), Path())
    assert [stage.name for stage in stages] == ["vision_only", "collect", "force_model"]


def test_a_variants_own_files_are_found_from_any_folder(tmp_path, monkeypatch):
    """A variant's ``checkpoint_path`` under ``results/`` resolves as the figure's parts do."""
    from fcvp_rl.pipeline.rows import REPO, build_methods

    monkeypatch.chdir(tmp_path)
    shipped = "results/multimodal_cpu/policy.pt"
    variant = f"+variants.head={{method:multimodal,checkpoint_path:{shipped}}}"
    cfg = _figure_cfg("methods=[vision_only]", variant)
    head = build_methods(cfg, {"vision_only": "pi.pt"})["head"]
    assert head.checkpoint_path == str(REPO / shipped)
    assert head.used_sim_b_trajectories() > 0  # the file's own count, read from its meta


@pytest.mark.parametrize(
    "variant, message",
    [
        ("+variants.x={method:fcpv}", "unknown method 'fcpv'"),
        ("+variants.x={method:fcvp,kapa:1}", "unknown key(s) ['kapa'] for method 'fcvp'"),
        ("+variants.x={force_model_path:a.pt}", "needs a method"),
        ("+variants.fcvp={method:fcvp}", "the name of a row"),
        ("+variants.x={method:fcvp,name:force_only}", "given by method"),
    ],
)
def test_bad_variants_are_rejected_when_the_rows_are_built(variant, message):
    from fcvp_rl.pipeline.rows import build_methods

    with pytest.raises(ValueError) as err:
        build_methods(_figure_cfg("methods=[fcvp]", variant), {})
    assert message in str(err.value)


def test_a_variant_row_of_a_privileged_method_is_marked_in_the_table_and_card(tmp_path):
    run = tmp_path / "run"
    proc = fcvp_rl_figure("scale=smoke", "train=false", "methods=[vision_only]", "paper=false",
                          "+variants.oracle_h2={method:fcvp_oracle,lookahead:2,num_candidates:2}",
                          *TINY, f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((run / "metrics.json").read_text())
    assert list(metrics["methods"]) == ["vision_only", "oracle_h2"]
    row = metrics["methods"]["oracle_h2"]
    assert row["label"] == "oracle_h2 (privileged)" and row["privileged"]
    assert not metrics["methods"]["vision_only"]["privileged"]
    assert "| oracle_h2 (privileged) |" in (run / "table.md").read_text()
    card = (run / "card.md").read_text()
    assert "**Variant** `oracle_h2`: `fcvp_oracle` with lookahead = 2" in card
    assert "**Privileged** (oracle_h2 (privileged))" in card


def test_a_figure_stopped_by_a_failing_row_resumes_after_the_rows_it_finished(tmp_path):
    """The second row's checkpoint is corrupt: the run stops there, keeping the first row;
    resumed with a good checkpoint it evaluates the second only, then drops what it kept."""
    from fcvp_rl.pipeline.cache import PARTIAL

    run = tmp_path / "run"
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    rows = ["methods=[vision_random,multimodal]", "paper=false", *TINY, f"hydra.run.dir={run}",
            "resume=true"]
    proc = fcvp_rl_figure(f"checkpoints.multimodal={bad}", *rows, cwd=tmp_path)
    assert proc.returncode != 0 and "bad.pt" in proc.stderr
    assert [p.name for p in (run / PARTIAL).iterdir()] == ["vision_random.json"]
    assert not (run / "metrics.json").exists()
    proc = fcvp_rl_figure(*rows, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    meta = json.loads((run / "metrics.json").read_text())["meta"]
    assert meta["rows"]["vision_random"]["reused"] and not meta["rows"]["multimodal"]["reused"]
    assert not (run / PARTIAL).exists()
