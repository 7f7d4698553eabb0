"""Templates rendered from data (:mod:`fcvp_rl.reporting.prose`), on hand-made rows: every
placeholder kind, the comparison words against the intervals, the literal check, and
clear errors for names that do not resolve."""

from __future__ import annotations

import json

import pytest

from fcvp_rl.reporting.folder_data import FolderData, TemplateError
from fcvp_rl.reporting.prose import check_literals, render, render_folder


def _row(label, violation, ci, ratio=0.8, stop=0.1):
    entry = {"paper": {"force_violation": {"value": violation, "ci": ci},
                       "dressed_ratio": {"value": ratio, "ci": [ratio - 0.05, ratio + 0.05]}},
             "robot": {"stop": {"value": stop, "ci": [stop / 2, stop * 2]}}}  # fmt: skip
    return {"label": label, "sim_b_trajectories": 180,
            "summary": {"all": entry, "regions": {"bent": entry}}}  # fmt: skip


METRICS = {"methods": {"a": _row("A", 0.5, [0.4, 0.6]), "b": _row("B", 2.0, [1.5, 2.5]),
                       "c": _row("C", 0.55, [0.45, 0.7], ratio=0.9)}}  # fmt: skip
DATA = FolderData.from_metrics(METRICS)


@pytest.mark.parametrize(
    "template, text",
    [
        ("{{ a.paper.force_violation }}", "0.500 [0.400, 0.600]"),
        ("{{ a.paper.force_violation.value }}", "0.500"),
        ("{{ a.paper.force_violation.high }}", "0.600"),
        ("{{ a.paper.force_violation@bent.low }}", "0.400"),
        ("{{ a.robot.stop }}", "10.0% [5.0%, 20.0%]"),
        ("{{ a.paper.force_violation.value | .1f }}", "0.5"),
        ("{{ b.label }} {{ b.sim_b_trajectories }}", "B 180"),
        ("{{ compare a b paper.force_violation }}", "lower, the intervals apart"),
        ("{{ compare b a paper.force_violation }}", "higher, the intervals apart"),
        ("{{ compare a c paper.force_violation }}", "overlapping"),
        ("{{ apart a c paper.force_violation }}", "overlapping"),
        ("{{ lower c a paper.force_violation }}", "higher"),
        ("{{ lowest paper.force_violation }}", "A"),
        ("{{ highest paper.dressed_ratio a b }}", "A"),
        ("{{ highest paper.dressed_ratio }}", "C"),
        ("{{ above a paper.force_violation }}", "B"),
        ("{{ overlapping a paper.force_violation }}", "C"),
        ("{{ below b paper.force_violation }}", "A and C"),
        ("{{ below a paper.force_violation }}", "none"),
        ("{{ count_above a paper.force_violation }}", "1"),
        ("{{ verdict b paper.force_violation }}", "A and C's intervals lie wholly below B's"),
        (
            "{{ verdict a paper.force_violation }}",
            "no row's interval lies wholly below A's, and C overlaps it",
        ),
        (
            "{{ verdict a paper.force_violation a b }}",
            "A's interval lies wholly below every other row's",
        ),
        (
            "{{ verdict c paper.force_violation }}",
            "no row's interval lies wholly below C's, and A overlaps it",
        ),
        ("{{ range paper.force_violation a c }}", "0.500-0.550"),
        ("{{ count all }}", "3"),
        ("{{ vs a.paper.force_violation b.paper.force_violation }}", "lower"),
        ("{{ ratio b.paper.force_violation a.paper.force_violation | .1f }}", "4.0"),
        ("{{ ratio metrics:methods.a.sim_b_trajectories c.paper.dressed_ratio }}", "200.00"),
        ("{{ metrics:methods.b.summary.all.paper.force_violation.ci.1 | .2f }}", "2.50"),
    ],
)
def test_each_placeholder_renders_from_the_data(template, text):
    assert render(template, DATA) == text


def test_the_comparison_word_follows_the_intervals():
    metrics = json.loads(json.dumps(METRICS))
    template = "A is {{ compare a b paper.force_violation }}."
    assert render(template, FolderData.from_metrics(metrics)) == "A is lower, the intervals apart."
    metrics["methods"]["b"]["summary"]["all"]["paper"]["force_violation"]["ci"] = [0.55, 2.5]
    assert render(template, FolderData.from_metrics(metrics)) == "A is overlapping."


@pytest.mark.parametrize(
    "line, literal",
    [
        ("FCVP's violation is 0.474 N.", "0.474"),
        ("it stops in 3% of episodes", "3%"),
        ("after 28-64 trajectories", "28-64"),
        ("the intervals are apart", "apart"),
        ("the two overlap", "overlap"),
        ("not distinguishable from it", "distinguishable"),
    ],
)
def test_a_literal_outside_a_placeholder_is_refused_naming_its_line(line, literal):
    with pytest.raises(TemplateError, match=rf"t.md:2: '{literal}\w*' is literal"):
        render("A first line.\n" + line, DATA, where="t.md")


def test_backticks_and_placeholders_may_hold_what_prose_may_not():
    check_literals("the paper's `2.65` at `tau = 5.4 N`, ours {{ a.paper.force_violation }}")
    check_literals("3 seeds, K = 64 candidates, 15 N")
    check_literals("{{ lowest paper.force_violation }} is lowest.")
    check_literals("The intervals of {{ overlapping a paper.force_violation }} overlap A's.")
    check_literals("Those of {{ below a paper.force_violation }} lie wholly below, apart.")
    with pytest.raises(TemplateError, match="'lowest' is literal"):
        check_literals("FCVP is lowest.")
    # the deciding placeholder must be in the same sentence
    with pytest.raises(TemplateError, match="'apart' is literal"):
        check_literals("{{ below a paper.force_violation }} lie below. B and C are apart.")


@pytest.mark.parametrize(
    "template, error",
    [
        ("{{ z.paper.force_violation }}", "no row 'z'"),
        ("{{ a.paper.nothing }}", "no metric 'paper.nothing'"),
        ("{{ a.sim.force_violation }}", "protocol one of"),
        ("{{ frobnicate a b }}", "unknown function 'frobnicate'"),
        ("{{ compare a b }}", "compare takes"),
        ("{{ train:wall_s }}", "no train.json here"),
        ("{{ metrics:methods.a.nope }}", "no key 'nope'"),
        ("{{ }}", "an empty placeholder"),
    ],
)
def test_a_placeholder_that_does_not_resolve_names_itself(template, error):
    with pytest.raises(TemplateError, match=error):
        render("line one\n" + template, DATA, where="t.md")


def test_a_folder_renders_its_json_files_logs_and_other_folders(tmp_path):
    run = tmp_path / "results" / "run"
    (run / "logs" / "finetune" / "logs" / "scalars" / "eval").mkdir(parents=True)
    (tmp_path / "pyproject.toml").write_text("")
    (run / "train.json").write_text(json.dumps({"wall_s": 125.0, "result": {"frames": 4000}}))
    (run / "sub").mkdir()
    (run / "sub" / "metrics.json").write_text(json.dumps(METRICS))
    (run / "sub" / "table.md").write_text("| a |\n|---|\n")
    (run / "logs/finetune/logs/scalars/eval/score.csv").write_text("1000,0.2\n2000,0.7\n3000,0.5\n")
    (tmp_path / "results" / "other").mkdir()
    (tmp_path / "results" / "other" / "metrics.json").write_text(json.dumps(METRICS))
    (run / "card.template.md").write_text(
        "{{ train:wall_s | .0f }} s, {{ train:result.frames }} frames; best "
        "{{ log:finetune/eval/score@max }} at {{ log:finetune/eval/score@argmax }}, "
        "{{ log:finetune/eval/score@<=2500 }} by 2500; "
        "{{ sub/metrics:methods.a.label }}; {{ @results/other lowest paper.force_violation }}\n"
        "{{ include sub/table.md }}\n"
    )
    assert render_folder(run) == (
        "125 s, 4000 frames; best 0.700 at 2000, 0.700 by 2500; A; A\n| a |\n|---|\n"
    )
    assert render_folder(run, "readme.template.md") is None


def test_filters_dotted_keys_and_config(tmp_path):
    (tmp_path / "pyproject.toml").write_text("")
    (tmp_path / "metrics.json").write_text(
        json.dumps({"summary": {"a/policy.pt": {"x": 0.0571}}, "n": 180, **METRICS})
    )
    (tmp_path / "config.yaml").write_text("study:\n  values: [16, 1024]\n")
    data = FolderData.load(tmp_path)
    assert render("{{ metrics:summary.[a/policy.pt].x | mul 1000 | .0f }} ms", data) == "57 ms"
    assert render("{{ metrics:n | div 4 | .0f }} per region", data) == "45 per region"
    assert render("K from {{ config:study.values.0 }} to {{ config:study.values.-1 }}", data) == (
        "K from 16 to 1024"
    )
    assert render("{{ a.paper.force_violation.value | mul 2 }}", data) == "1.000"
    with pytest.raises(TemplateError, match="div takes a number"):
        render("{{ metrics:n | div four }}", data)
