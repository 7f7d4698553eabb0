"""The committed results agree with the data they were generated from: every card's
generated part is what ``fcvp-rl card`` writes from its ``metrics.json`` (a figure) or
its ``train.json``, logs and ``policy.pt`` (a published head run) or what
``fcvp_rl.diagnose.card_markdown`` (``fcvp_rl.reach.card_markdown``) writes from a diagnostics
(an action-gap) folder's ``metrics.json``, its
hand-written discussion cites only numbers of the generated part (and of a study's
``study.md``, generated from the same ``metrics.json``), and the README's
copy of the comparison tables is the committed figure's."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from fcvp_rl.cards import train_card
from fcvp_rl.diagnose import card_markdown as diagnose_card
from fcvp_rl.reach import card_markdown as reach_card
from fcvp_rl.report import DISCUSSION, FILES, README_BLOCK, card_markdown, readme_tables

REPO = Path(__file__).resolve().parents[1]
GENERATED = sorted(
    p.parent for p in (REPO / "results").rglob(FILES["card"]) if DISCUSSION in p.read_text()
)
# a decimal or a percentage: what a discussion may only cite from the generated part
CODE = re.compile(r"`[^`\n]*`")
NUMBER = re.compile(r"(?<![\w.])\d+\.\d+%?|(?<![\w.])\d+%")


def test_the_figure_and_head_cards_are_generated():
    for name in (
        "figure",
        "multimodal",
        "force_residual",
        "multimodal_safe_rl",
        "force_model_diagnostics",
        "force_model_h3",
        "force_model_h5",
        "force_model_delta",
    ):
        assert REPO / "results" / f"{name}_cpu" in GENERATED, name


@pytest.mark.parametrize("folder", GENERATED, ids=lambda p: p.relative_to(REPO).as_posix())
def test_card_matches_its_data_and_cites_only_generated_numbers(folder):
    regenerate = f"fcvp-rl card folder={folder.relative_to(REPO)}"
    if (folder / "train.json").is_file():
        expected = train_card(folder)
    else:
        metrics = json.loads((folder / FILES["metrics"]).read_text())
        if "scores" in metrics:  # fcvp-rl diagnose: its own card, from its metrics.json
            expected = diagnose_card(metrics)
            regenerate = "fcvp_rl.report.write_generated(card, fcvp_rl.diagnose.card_markdown(...))"
        elif metrics.get("reach"):  # python -m fcvp_rl.reach: its own card too
            expected = reach_card(metrics)
            regenerate = metrics["command"]
        else:
            expected = card_markdown(metrics)
    generated, discussion = (folder / FILES["card"]).read_text().split(DISCUSSION, 1)
    assert generated.rstrip() == expected.rstrip(), f"regenerate it: {regenerate}"
    # a config value, or the paper's own number, in `...` is no result of ours
    cited = set(NUMBER.findall(CODE.sub("", discussion)))
    study = folder / "study.md"  # a study's curves: generated too (checked below)
    known = NUMBER.findall(generated + (study.read_text() if study.is_file() else ""))
    missing = sorted(n for n in cited if n not in set(known))
    assert not missing, f"the discussion cites numbers the generated part does not have: {missing}"


def test_readme_tables_are_the_committed_figures():
    readme = (REPO / "README.md").read_text()
    folder = "results/figure_cpu"
    begin, end = (line.format(folder=folder) for line in README_BLOCK)
    assert begin in readme, "the README has no generated copy of the figure's tables"
    block = readme.split(begin, 1)[1].split(end, 1)[0]
    metrics = json.loads((REPO / folder / FILES["metrics"]).read_text())
    assert block.strip() == readme_tables(metrics).strip(), (
        f"regenerate it: fcvp-rl card folder={folder} readme=README.md"
    )


STUDIES = sorted(p.parent for p in (REPO / "results").rglob("study.md"))


@pytest.mark.parametrize("folder", STUDIES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_a_studys_curves_are_generated_from_its_metrics(folder):
    from omegaconf import OmegaConf

    from fcvp_rl.study import study_markdown

    study = OmegaConf.to_container(OmegaConf.load(folder / "config.yaml").study)
    metrics = json.loads((folder / FILES["metrics"]).read_text())
    assert (folder / "study.md").read_text() == study_markdown(metrics, study) + "\n"
