"""The committed results agree with the data they were generated from: every card is,
byte for byte, what ``fcvp-rl card`` writes from its folder's data (the generated part of
its kind, then its ``card.template.md`` rendered), no template or README paragraph carries
a measured number or an interval word outside a placeholder, and the README's blocks are
the committed folders' tables and rendered paragraphs."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from fcvp_rl.apps.card import card_markdown_for
from fcvp_rl.reporting.files import (
    DISCUSSION,
    FILES,
    README_BLOCK,
    README_PROSE,
    card_text,
    readme_tables,
)
from fcvp_rl.reporting.prose import README_TEMPLATE, TEMPLATE, check_literals, render_folder
from fcvp_rl.reporting.report import write_card

REPO = Path(__file__).resolve().parents[1]
CARDS = sorted(p.parent for p in (REPO / "results").rglob(FILES["card"]))
README = (REPO / "README.md").read_text()


def test_the_figure_and_head_cards_are_generated():
    for name in ("figure", "multimodal", "force_residual", "multimodal_safe_rl", "fcvp",
                 "vision_only", "tau_calibration", "force_model_diagnostics", "force_model_h3",
                 "force_model_h5", "force_model_delta"):  # fmt: skip
        assert REPO / "results" / f"{name}_cpu" in CARDS, name


@pytest.mark.parametrize("folder", CARDS, ids=lambda p: p.relative_to(REPO).as_posix())
def test_card_is_what_the_card_command_writes_from_its_data(folder):
    expected = card_text(folder, card_markdown_for(folder))
    assert (folder / FILES["card"]).read_text() == expected, (
        f"regenerate it: fcvp-rl card folder={folder.relative_to(REPO)}"
    )


@pytest.mark.parametrize(
    "template",
    sorted([*(REPO / "results").rglob(TEMPLATE), *(REPO / "results").rglob(README_TEMPLATE)]),
    ids=lambda p: p.relative_to(REPO).as_posix(),
)
def test_a_template_carries_no_literal_measured_number(template):
    check_literals(template.read_text(), str(template))  # raises, naming the line


def _blocks(lines: tuple[str, str]) -> dict[str, str]:
    first, *rest = re.escape(lines[0]).split(re.escape("{folder}"))
    begin = first + "".join(f"{group}{part}" for group, part in zip(
        ["(?P<folder>[^ ]+?)", *["(?P=folder)"] * (len(rest) - 1)], rest, strict=True))  # fmt: skip
    found = {}
    for match in re.finditer(begin, README):
        folder = match.group("folder")
        end = lines[1].format(folder=folder)
        found[folder] = README[match.end() :].split(end, 1)[0]
    return found


def test_readme_tables_are_the_committed_figures():
    blocks = _blocks(README_BLOCK)
    assert "results/figure_cpu" in blocks, "the README has no generated copy of the figure's tables"
    for folder, block in blocks.items():
        metrics = json.loads((REPO / folder / FILES["metrics"]).read_text())
        assert block.strip() == readme_tables(metrics).strip(), (
            f"regenerate it: fcvp-rl card folder={folder} readme=README.md"
        )


def test_readme_paragraphs_are_rendered_from_their_folders():
    blocks = _blocks(README_PROSE)
    assert "results/figure_cpu" in blocks
    for folder, block in blocks.items():
        rendered = render_folder(REPO / folder, README_TEMPLATE)
        assert rendered is not None, f"{folder} has no {README_TEMPLATE}"
        assert block.strip() == rendered.strip(), (
            f"regenerate it: fcvp-rl card folder={folder} readme=README.md"
        )


def test_the_rest_of_the_readme_carries_no_literal_measured_number():
    text = README
    for lines in (README_BLOCK, README_PROSE):
        for _folder, block in _blocks(lines).items():
            text = text.replace(block, "\n")
    text = re.sub(r"```.*?```", "", text, flags=re.S)  # commands and code
    check_literals(text, "README.md")


STUDIES = sorted(p.parent for p in (REPO / "results").rglob("study.md"))


@pytest.mark.parametrize("folder", STUDIES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_a_studys_curves_are_generated_from_its_metrics(folder):
    from omegaconf import OmegaConf

    from fcvp_rl.reporting.study import study_markdown

    study = OmegaConf.to_container(OmegaConf.load(folder / "config.yaml").study)
    metrics = json.loads((folder / FILES["metrics"]).read_text())
    assert (folder / "study.md").read_text() == study_markdown(metrics, study) + "\n"


# ------------------------------------------------------------ the discussion follows the data


def _copy_figure(tmp_path: Path) -> tuple[Path, dict]:
    copy = tmp_path / "figure_cpu"
    shutil.copytree(REPO / "results" / "figure_cpu", copy)
    return copy, json.loads((copy / FILES["metrics"]).read_text())


def _discussion(folder: Path) -> str:
    write_card(folder)
    return (folder / FILES["card"]).read_text().split(DISCUSSION, 1)[1]


def test_a_changed_number_changes_the_discussion_everywhere_it_stood(tmp_path):
    copy, metrics = _copy_figure(tmp_path)
    entry = metrics["methods"]["fcvp"]["summary"]["all"]["paper"]["force_violation"]
    old = f"{entry['value']:.3f}"
    before = _discussion(copy)
    assert old in before
    entry["value"] = 0.0123
    (copy / FILES["metrics"]).write_text(json.dumps(metrics))
    after = _discussion(copy)
    assert before.count(old) == after.count("0.012") and old not in after


def test_intervals_moved_apart_and_together_flip_the_comparison_words(tmp_path):
    copy, metrics = _copy_figure(tmp_path)
    rows = metrics["methods"]
    phrase = "violation each is {}"
    before = _discussion(copy)
    word = "overlapping" if phrase.format("overlapping") in before else "lower, the intervals apart"
    assert phrase.format(word) in before
    # multimodal's violation interval moved wholly below Vision Only's, or onto it
    vision = rows["vision_only"]["summary"]["all"]["paper"]["force_violation"]
    moved = ({"value": 1.0, "ci": [0.9, 1.1]} if word == "overlapping"
             else {"value": vision["value"], "ci": list(vision["ci"])})  # fmt: skip
    rows["multimodal"]["summary"]["all"]["paper"]["force_violation"] = moved
    (copy / FILES["metrics"]).write_text(json.dumps(metrics))
    flipped = "lower, the intervals apart" if word == "overlapping" else "overlapping"
    assert phrase.format(flipped) in _discussion(copy)


def test_a_heads_seeds_card_says_where_each_seed_stopped_and_what_it_cost(tmp_path):
    for seed, reason in ((0, "converged"), (1, "frame cap")):
        run = tmp_path / "head" / f"s{seed}"
        run.mkdir(parents=True)
        (run / "policy.pt").write_bytes(b"")
        finetune = {"frames": 80000 + seed, "episodes": 600, "best_score": 0.81,
                    "wall_s": 3600.0, "stop_reason": reason,
                    "training_cost": {"violation_sum": 1234.5, "limit_passes": 17,
                                      "peak_force": 33.3}}  # fmt: skip
        (run / "train.json").write_text(
            json.dumps({"seed": seed, "result": {"finetune": finetune}})
        )
    card = card_markdown_for(tmp_path / "head")
    assert "one head, 2 training seeds" in card
    assert (
        "| [`s0`](s0/card.md) | 0 | converged | 80000 | 600 | 0.810 | 60 | 1234.5 | 17 | 33.3 |"
        in card
    )
    assert "| 1 | frame cap | 80001 |" in card
    assert "curves.png" not in card  # until fcvp-rl curves has drawn them
    logs = tmp_path / "head" / "s2" / "logs" / "finetune" / "logs" / "scalars"
    for kind, name, rows in (("train", "reward", "800,0.1\n1600,0.2\n"),
                             ("train", "episodes", "800,16\n1600,29\n"),
                             ("eval", "score", "1600,0.7\n"),
                             ("cost", "violation_sum", "800,1.0\n1600,2.5\n")):  # fmt: skip
        (logs / kind).mkdir(parents=True, exist_ok=True)
        (logs / kind / f"{name}.csv").write_text(rows)
    running = card_markdown_for(tmp_path / "head")  # a seed still training: its logs so far
    row = (
        "| `s2` | 2 | still training (logs to 1600 frames) | 1600 | 29 | 0.700 | - | 2.5 | - | - |"
    )
    assert "3 training seeds" in running and row in running
    (tmp_path / "head" / "curves.png").write_bytes(b"")
    assert "![learning curves](curves.png)" in card_markdown_for(tmp_path / "head")
