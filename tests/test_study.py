"""``fcvp-rl figure +study=<name>``: a study's rows run on the figure's protocol and its
curves are written (``study.md``, ``study.png``) from ``metrics.json``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from fcvp_rl.envs.bodies import REGIONS
from fcvp_rl.reporting.study import (
    TRAJECTORIES,
    check_study,
    curve_style,
    plot_study,
    study_markdown,
    xs,
)

TINY = ["env.horizon=4", "+env.settle_steps=3", "num_envs=4", "progress=false"]


def _smoke_study(tmp_path, name: str, *extra: str):
    """Runs ``fcvp-rl figure +study=<name>`` at smoke size on the committed checkpoints
    (``extra``: more overrides) and returns its run folder."""
    run = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", f"+study={name}",
                           "size=smoke", "train=false", *TINY, *extra, f"hydra.run.dir={run}"],
                          cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run


def test_the_system_study_runs_at_smoke_size_and_writes_its_curves(tmp_path, figure_files):
    run = _smoke_study(tmp_path, "system")
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study)
    metrics = json.loads((run / "metrics.json").read_text())
    rows = {r for curve in study["curves"].values() for r in curve["rows"]}
    assert rows == set(metrics["methods"])  # every row of every curve ran, nothing else
    table = (run / "study.md").read_text()
    assert table == study_markdown(metrics, study) + "\n"  # generated from metrics.json
    assert table.count("\n| K |") == 4 and table.count("\n| margin (N) |") == 3
    figure_files(run, extra=("study.md", "study.png"))
    for row in rows:  # the FCVP system metrics reach every row
        assert set(metrics["methods"][row]["summary"]["all"]["fcvp"]) >= {
            "infeasible_ratio",
            "decision_time_s",
        }


def test_the_margin_tuning_study_runs_on_training_bodies_only(tmp_path, figure_files):
    import csv

    from fcvp_rl.engine.splits import TRAIN_BODIES

    run = _smoke_study(tmp_path, "margin_tuning")
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["meta"]["split"] == "train"  # tuning never sees a held-out body
    with open(run / "episodes.csv") as f:
        assert {int(r["body"]) for r in csv.DictReader(f)} <= set(TRAIN_BODIES)
    margins = {row: v.get("margin", 0.0) for row, v in metrics["meta"]["variants"].items()
               if v["method"] == "fcvp"}  # fmt: skip
    assert sorted(margins.values()) == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study)
    assert set(metrics["methods"]) == {r for c in study["curves"].values() for r in c["rows"]}
    assert (run / "study.md").read_text() == study_markdown(metrics, study) + "\n"
    figure_files(run, extra=("study.md", "study.png"))


def test_a_study_naming_missing_rows_fails_before_any_work():
    study = {"name": "x", "curves": {"K": {"x": [16, 64], "rows": ["fcvp_k16", "fcvp"]}},
             "metrics": ["paper.dressed_ratio"]}  # fmt: skip
    with pytest.raises(ValueError, match=r"names rows \['fcvp_k16'\]"):
        check_study(study, ["fcvp"])
    study["curves"]["K"]["x"] = [16]
    with pytest.raises(ValueError, match="1 x values for 2 rows"):
        check_study(study, ["fcvp", "fcvp_k16"])


def test_curves_in_sim_b_trajectories_read_each_rows_count_and_share_one_axis(tmp_path):
    def row(trajectories, value):
        summary = {"paper": {"dressed_ratio": {"value": value, "ci": [value - 0.1, value + 0.1]}}}
        return {"sim_b_trajectories": trajectories, "summary": {"all": summary}}

    metrics = {"methods": {"f5": row(40, 0.8), "f10": row(60, 0.85), "rl": row(300, 0.7),
                           "v": row(None, 0.9)}}  # fmt: skip
    study = {"name": "d", "overlay": True, "metrics": ["paper.dressed_ratio"],
             "curves": {"fcvp": {"x": TRAJECTORIES, "rows": ["f5", "f10"]},
                        "rl": {"x": TRAJECTORIES, "rows": ["rl"]}}}  # fmt: skip
    check_study(study, ["f5", "f10", "rl"])
    assert xs(metrics, study["curves"]["fcvp"]) == [10, 15]  # per region: 4 regions
    assert "| rl | 75.0 | rl | 0.7000 [0.6000, 0.8000] |" in study_markdown(metrics, study)
    plot_study(metrics, study, tmp_path / "study.png")
    assert (tmp_path / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    styles = [tuple(curve_style(k).values()) for k in range(17)]  # data_efficiency draws 17
    assert len(set(styles)) == len(styles)  # no two curves of an overlay look alike
    study["curves"]["rl"]["rows"] = ["v"]  # a row that trained nothing it can count
    with pytest.raises(ValueError, match="no sim-B trajectories"):
        study_markdown(metrics, study)


def _model_field(name: str):
    def read(path: str):
        from fcvp_rl.models.force_model import load_force_model

        return getattr(load_force_model(path).config, name)

    return read


STUDY_PARTS = {  # study -> what each part varies, read off its checkpoint, and the values
    "history": (_model_field("history"), [3, 5, 7]),
}
"""The study trained end to end below; the others that train force models share its code
path, and their plans are checked without training (the adaptation study's smoke run
covers curves over the trajectories its parts read)."""

PLANNED_PARTS = {  # study -> the curve, the override each part's stage sets, and its values
    "past_actions": ("past actions M", "model.past_actions", [0, 1, 3, 5]),
    "data_efficiency": ("fcvp", "trajectories_per_region", [5, 10, 20, 35]),
}


@pytest.mark.parametrize("name", sorted(PLANNED_PARTS))
def test_a_studys_plan_trains_each_part_as_its_curve_varies_and_each_row_takes_its_own(name):
    from hydra import compose, initialize_config_module

    from fcvp_rl.pipeline.rows import build_methods
    from fcvp_rl.pipeline.stages import part_outputs, study_stages

    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        cfg = compose("figure", [f"+study={name}"])
    parts = {k: str(v) for k, v in cfg.checkpoints.items()}
    stages = {s.name: s for s in study_stages(cfg, Path("run/train"), parts)}
    assert stages["collect"].args[0] == "collect"  # the parts' own data, collected once
    outputs = part_outputs(list(stages.values()))
    methods = build_methods(cfg, {**parts, **outputs})
    curve, key, values = PLANNED_PARTS[name]
    rows = cfg.study.curves[curve].rows
    for value, row in zip(values, rows, strict=True):
        part = cfg.variants[row].parts.force_model
        assert f"{key}={value}" in stages[part].args
        assert f"data={stages['collect'].output}" in stages[part].args
        assert methods[row].force_model_path == outputs[part] == f"run/train/{part}/force_model.pt"


@pytest.mark.parametrize("name", sorted(STUDY_PARTS))
def test_a_study_trains_its_own_force_models_and_each_row_takes_its_own(
    tmp_path, name, figure_files
):
    run = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    stages = '["env.horizon=4","+env.settle_steps=3"]'  # the collection of the parts' data
    launcher = ["stage_launcher.cluster=local"]  # its stages: jobs of submitit's local executor
    proc = subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", f"+study={name}",
                           "size=smoke", "scale=smoke", "train=false", f"stage_overrides={stages}",
                           "methods=[]", *launcher, *TINY, f"hydra.run.dir={run}"],
                          cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = sorted((run / "train" / "submitit").glob("*_result.pkl"))
    assert len(jobs) == len(STUDY_PARTS[name][1]) + 1  # + the collection
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study)
    metrics = json.loads((run / "metrics.json").read_text())
    read, values = STUDY_PARTS[name]
    (curve,) = study["curves"].values()
    assert set(curve["rows"]) == set(metrics["methods"])  # its rows only
    assert xs(metrics, curve) == (values if curve["x"] != TRAJECTORIES else [
        metrics["methods"][row]["sim_b_trajectories"] / len(REGIONS) for row in curve["rows"]
    ])  # fmt: skip
    for value, row in zip(values, curve["rows"], strict=True):
        part = metrics["meta"]["variants"][row]["parts"]["force_model"]
        path = metrics["meta"]["parts"][part]
        assert path == str(run / "train" / part / "force_model.pt")  # trained by the study
        assert read(path) == value
    assert (run / "study.md").read_text() == study_markdown(metrics, study) + "\n"
    figure_files(run, extra=("study.md", "study.png"))
    assert any(c.startswith("fcvp-rl collect") for c in metrics["meta"]["stages"])


def test_a_variant_naming_a_part_nobody_trains_fails_before_any_work():
    from hydra import compose, initialize_config_module

    from fcvp_rl.pipeline.rows import build_methods

    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        variant = "+variants.f={method:fcvp,parts:{force_model:nope}}"
        cfg = compose("figure", ["methods=[]", variant])
    with pytest.raises(ValueError, match=r"variant 'f': parts .* trained parts"):
        build_methods(cfg, {"vision_only": "v.pt", "force_model": "f.pt"})


def test_the_elasticity_study_trains_on_seen_scales_and_tests_on_both(tmp_path, figure_files):
    import csv

    run = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # a budget override reaches the force model's stage and not the collection's
    stages = '["env.horizon=4","+env.settle_steps=3","budgets.smoke.epochs=1"]'
    proc = subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", "+study=elasticity",
                           "size=smoke", "scale=smoke", "train=false", f"stage_overrides={stages}",
                           *TINY, f"hydra.run.dir={run}"],
                          cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study)
    seen, unseen = study["seen"], study["unseen"]
    assert len(seen) == 40 and len(unseen) == 10 and not set(seen) & set(unseen)
    assert min(seen + unseen) == 0.3 and max(seen + unseen) == 1.5
    meta = json.loads((run / "train" / "data_elasticity" / "meta.json").read_text())
    assert [e[3] for e in meta["schedule"]] == seen[: len(meta["schedule"])]  # seen, in turn
    episodes = list(csv.DictReader((run / "episodes.csv").open()))
    for row, scales in (("fcvp_seen", seen), ("fcvp_unseen", unseen),
                        ("vision_only_unseen", unseen)):  # fmt: skip
        got = [float(e["elastic_scale"]) for e in episodes if e["policy"] == row]
        assert got == scales[: len(got)], row
    metrics = json.loads((run / "metrics.json").read_text())
    assert (run / "study.md").read_text() == study_markdown(metrics, study) + "\n"
    figure_files(run, extra=("study.md", "study.png"))
    trained = json.loads((run / "train" / "force_model_elastic" / "train.json").read_text())
    assert trained["result"]["epochs"] == 1


def test_the_threshold_study_scores_each_row_at_its_own_tau(tmp_path, figure_files):
    run = _smoke_study(tmp_path, "threshold")
    metrics = json.loads((run / "metrics.json").read_text())
    taus = {row: v["env"]["tau"] for row, v in metrics["meta"]["variants"].items()}
    assert sorted(set(taus.values())) == [4.0, 5.5, 7.0]
    # one force model, three thresholds: FCVP's violation is read against each row's tau,
    # so the same episodes of Vision Only violate more at a lower tau
    vision = {taus[r]: metrics["methods"][r]["summary"]["all"]["paper"]
              for r in ("vision_only_tau4", "vision_only_tau55", "vision_only_tau7")}  # fmt: skip
    assert vision[4.0]["force_violation"]["value"] >= vision[7.0]["force_violation"]["value"]
    assert vision[4.0]["above_tau"]["value"] >= vision[7.0]["above_tau"]["value"]
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study)
    assert (run / "study.md").read_text() == study_markdown(metrics, study) + "\n"
    figure_files(run, extra=("study.md", "study.png"))


def test_a_row_env_option_the_figure_lacks_fails_before_any_work(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fcvp_rl", "figure", "methods=[]", "size=smoke",
                           "+variants.x={method:vision_only,env:{physics:sim_a}}",
                           f"hydra.run.dir={tmp_path / 'run'}"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode != 0 and "variant 'x': env options ['physics']" in proc.stderr


def test_the_adaptation_study_plans_the_new_domains_data_force_models_and_heads():
    """Sim-C data collected once; each force model fine-tuned from the sim-B one on its n
    trajectories; each head adapted by RL from its sim-B weights, its snapshots parts of
    their own that the rows take; every row built before any work."""
    from hydra import compose, initialize_config_module

    from fcvp_rl.pipeline.rows import build_methods
    from fcvp_rl.pipeline.stages import part_outputs, study_stages

    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        cfg = compose("figure", ["+study=adaptation", "env=sim_c"])
    parts = {k: str(v) for k, v in cfg.checkpoints.items()}
    stages = study_stages(cfg, Path("run/train"), parts)
    assert [s.name for s in stages] == ["collect_adaptation", "force_model_c_n5",
                                        "force_model_c_n10", "force_model_c_n20",
                                        "multimodal_c", "multimodal_safe_rl_c"]  # fmt: skip
    assert "env=sim_c" in stages[0].args
    fine_tune = stages[1].args
    assert "trajectories_per_region=5" in fine_tune
    assert f"init_from={cfg.checkpoints.force_model}" in fine_tune
    assert "data=run/train/data_adaptation" in fine_tune
    head = stages[-1].args
    assert head[0] == "train" and "env=sim_c" in head
    assert f"method.checkpoint_path={cfg.checkpoints.multimodal_safe_rl}" in head
    outputs = part_outputs(stages)
    snapshot = "run/train/multimodal_safe_rl_c/finetune/snapshots/episodes_80.pt"
    assert outputs["multimodal_safe_rl_c@episodes_80"] == snapshot
    methods = build_methods(cfg, {**parts, **outputs})
    assert methods["multimodal_safe_rl_n20"].checkpoint_path == snapshot
    assert methods["fcvp_n10"].force_model_path == "run/train/force_model_c_n10/force_model.pt"
    assert methods["multimodal"].checkpoint_path == parts["multimodal"]  # zero-shot: sim B's


def test_the_adaptation_study_runs_every_stage_at_smoke_scale(tmp_path, figure_files):
    """From another folder than the repository (the committed parts resolved by
    ``${part:...}``), at ``scale=smoke``: sim C collected, each force model fine-tuned on
    its n, each head adapted by RL with its snapshots, every row evaluated in sim C."""
    run = _smoke_study(tmp_path, "adaptation", "env=sim_c", "scale=smoke",
                       "stage_overrides=['env.horizon=4','+env.settle_steps=3','num_envs=4']")
    metrics = json.loads((run / "metrics.json").read_text())
    study = OmegaConf.to_container(OmegaConf.load(run / "config.yaml").study, resolve=True)
    rows = {r for curve in study["curves"].values() for r in curve["rows"]}
    assert rows | {"fcvp", "vision_only", "multimodal", "multimodal_safe_rl"} == set(
        metrics["methods"])  # fmt: skip
    train = run / "train"
    assert json.loads((train / "data_adaptation" / "meta.json").read_text())["physics"][
        "name"] == "sim_c"  # fmt: skip
    for n in (5, 10, 20):  # fine-tuned from the committed sim-B model
        card = json.loads((train / f"force_model_c_n{n}" / "train.json").read_text())
        assert card["config"]["init_from"].endswith("fcvp_cpu/force_model/force_model.pt")
    for head in ("multimodal_c", "multimodal_safe_rl_c"):
        assert sorted(p.name for p in (train / head / "finetune" / "snapshots").iterdir()) == [
            "episodes_2.pt", "episodes_4.pt", "episodes_8.pt"]  # fmt: skip
    assert (run / "study.md").read_text() == study_markdown(metrics, study) + "\n"
    figure_files(run, extra=("study.md", "study.png"))


def test_the_moving_arm_study_runs_each_family_with_the_partial_view_and_plans_its_data():
    """Every row acts in an env of its own motion family, each with the partial view of the
    arm; the retrained force model learns from data collected with the arm drifting."""
    from hydra import compose, initialize_config_module

    from fcvp_rl.envs.motion import MOTION_FAMILIES
    from fcvp_rl.pipeline.rows import build_methods, figure_rows, row_env
    from fcvp_rl.pipeline.stages import part_outputs, study_stages

    with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
        cfg = compose("figure", ["+study=moving_arm"])
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    families = {}
    for row in figure_rows(cfg):
        env = row_env(cfg, env_cfg, row)
        assert env["arm_view"] == "partial"
        families.setdefault(env["motion"], []).append(row)
    assert sorted(families) == sorted(MOTION_FAMILIES)
    assert all(len(rows) == 5 for rows in families.values())  # FCVP twice, Vision Only, 2 heads
    parts = {k: str(v) for k, v in cfg.checkpoints.items()}
    stages = study_stages(cfg, Path("run/train"), parts)
    assert [s.name for s in stages] == ["collect_moving_arm", "force_model_moving"]
    assert "+env.motion=drift" in stages[0].args and "+env.arm_view=partial" in stages[0].args
    methods = build_methods(cfg, {**parts, **part_outputs(stages)})
    retrained = methods["fcvp_moving_tremor"].force_model_path
    assert retrained.endswith("force_model_moving/force_model.pt")
    assert methods["fcvp_tremor"].force_model_path == parts["force_model"]
