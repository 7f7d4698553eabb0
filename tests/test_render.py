"""``fcvp-rl render`` end to end, as a user runs it."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

SMALL = [
    "source=sleeve",
    "scene.steps=3",
    "scene.settle_steps=1",
    "scene.n_around=8",
    "scene.n_along=6",
    "solver.substeps=5",
]


def fcvp_rl(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fcvp_rl", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize("path", ["follow", "straight"])
def test_render_writes_gif_png_and_forces(tmp_path, path):
    proc = fcvp_rl(
        "render", *SMALL, f"scene.path={path}", f"hydra.run.dir={tmp_path}/run", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    run = tmp_path / "run"
    gif = run / "episode.gif"
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert (run / "episode.png").stat().st_size > 1000
    with open(run / "forces.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4  # settle + path steps
    assert all(float(r["body_force_N"]) >= 0 for r in rows)


def test_render_env_episode_writes_gif_and_csv(tmp_path):
    proc = fcvp_rl(
        "render",
        "episode.steps=3",
        "+env.settle_steps=2",
        "+env.substeps=10",
        f"hydra.run.dir={tmp_path}/run",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    run = tmp_path / "run"
    assert (run / "episode.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with open(run / "forces.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    assert {"arm_force_N", "ee_force_N", "dressed_ratio"} <= set(rows[0])
    assert all(0 <= float(r["dressed_ratio"]) <= 1 for r in rows)


def test_render_rejects_unknown_key_and_bad_path(tmp_path):
    proc = fcvp_rl("render", "scene.nonsense=1", cwd=tmp_path)
    assert proc.returncode != 0
    assert "nonsense" in proc.stderr
    proc = fcvp_rl(
        "render", *SMALL, "scene.path=sideways", f"hydra.run.dir={tmp_path}/r", cwd=tmp_path
    )
    assert proc.returncode != 0
    assert "scene.path must be 'follow' or 'straight'" in proc.stderr
    proc = fcvp_rl("render", "episode.policy=clever", f"hydra.run.dir={tmp_path}/p", cwd=tmp_path)
    assert proc.returncode != 0
    assert "episode.policy must be 'scripted' or 'random'" in proc.stderr


def test_render_shows_a_moving_arm():
    """With a motion family the recorded arm capsules move from frame to frame (the GIF
    draws each frame's capsules), while a still arm's stay put."""
    from hydra import compose, initialize_config_module

    from fcvp_rl.engine.render import simulate_env

    def capsules(*overrides: str):
        with initialize_config_module(config_module="fcvp_rl.configs", version_base="1.3"):
            cfg = compose("render", ["episode.steps=6", "+env.settle_steps=2",
                                     "+env.substeps=20", *overrides])  # fmt: skip
        frames = simulate_env(cfg).frames
        return [f["capsules"][0] for f in (frames[0], frames[-1])]

    first, last = capsules("+env.motion.family=drift", "+env.motion.drift_duration=1.0")
    assert (first - last).norm(dim=-1).max() > 0.01  # the hand moved by over a centimetre
    first, last = capsules()
    assert (first - last).abs().max() == 0
