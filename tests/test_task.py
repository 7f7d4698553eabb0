"""Task math: dressed distance along the arm through the armhole ring, reward shape, the
episode rule and the safety stop, gripper push-out."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from fcvp_rl.envs.config import TaskConfig
from fcvp_rl.envs.task import (
    DressingTask,
    RewardConfig,
    armhole,
    capsule_distance,
    dressed_distance,
    dressing_reward,
    polyline_face_crossings,
    push_out_of_capsules,
)

# fingertip (0,0,0) -> wrist (0.2) -> elbow (0.45) -> shoulder (0.45, 0, 0.3): bent 90 degrees
ARM = torch.tensor([[[0.0, 0, 0], [0.2, 0, 0], [0.45, 0, 0], [0.45, 0, 0.3]]])
DISTAL = torch.tensor([[-1.0, 0, 0]])  # the sleeve side of an armhole on the forearm


def ring(centre, normal, radius=0.1, stretch=(1.0, 1.0), n=16, pad=0):
    """``(1, n + pad, 3)`` ring around ``centre`` in the plane normal to ``normal``,
    stretched along its two in-plane axes; padding repeats the last vertex."""
    c, nrm = torch.tensor(centre), torch.tensor(normal)
    u = torch.linalg.cross(nrm, torch.tensor([0.0, 1.0, 0.0]))
    if u.norm() < 1e-6:
        u = torch.linalg.cross(nrm, torch.tensor([1.0, 0.0, 0.0]))
    u = u / u.norm()
    v = torch.linalg.cross(nrm, u)
    t = torch.arange(n) * (2 * math.pi / n)
    pts = c + radius * (stretch[0] * t.cos()[:, None] * u + stretch[1] * t.sin()[:, None] * v)
    pts = torch.cat([pts, pts[-1:].expand(pad, 3)])
    return pts.unsqueeze(0), c.unsqueeze(0), nrm.unsqueeze(0)


def test_dressed_distance_on_forearm_is_arclength_to_the_armhole():
    d = dressed_distance(ARM, *ring([0.3, 0.02, 0.0], [-1.0, 0, 0]))
    assert torch.allclose(d, torch.tensor([0.3]), atol=1e-6)


def test_dressed_distance_on_upper_arm_counts_the_whole_forearm():
    d = dressed_distance(ARM, *ring([0.45, 0.0, 0.1], [0.0, 0, -1.0]))
    assert torch.allclose(d, torch.tensor([0.55]), atol=1e-6)


def test_not_entered_and_outside_the_opening_are_zero():
    before = dressed_distance(ARM, *ring([-0.05, 0.0, 0.0], [-1.0, 0, 0]))
    beside = dressed_distance(ARM, *ring([0.3, 0.5, 0.0], [-1.0, 0, 0]))  # plane crossed far off
    assert before.item() == 0.0 and beside.item() == 0.0


def test_pulled_to_the_shoulder_is_fully_dressed():
    d = dressed_distance(ARM, *ring([0.45, 0.0, 0.32], [0.0, 0, -1.0]))
    assert torch.allclose(d, torch.tensor([0.75]), atol=1e-6)


def test_a_ring_stretched_by_a_snag_still_counts_the_crossing():
    # stretched to 2x along one axis, the arm passing 1.8 radii off the centre: inside
    # the ring, outside any circle of its mean radius (~1.5 r) with the old 10% reach
    r, c, n = ring([0.3, 0.0, -0.18], [-1.0, 0, 0], stretch=(2.0, 1.0), pad=5)
    d = dressed_distance(ARM, r, c, n)
    assert torch.allclose(d, torch.tensor([0.3]), atol=1e-6)
    _, _, mean_radius = armhole(r, (torch.arange(21) < 16).float()[None], torch.ones(1))
    assert 1.1 * mean_radius.item() < 0.18
    # the same ring, moved so the arm passes outside it: nothing dressed
    r, c, n = ring([0.3, 0.0, -0.25], [-1.0, 0, 0], stretch=(2.0, 1.0), pad=5)
    assert dressed_distance(ARM, r, c, n).item() == 0.0


def test_a_garment_pulled_off_the_hand_reports_zero():
    # the armhole beyond the fingertip, facing the arm: the whole arm is outside the sleeve
    d = dressed_distance(ARM, *ring([-0.1, 0.0, 0.0], [-1.0, 0, 0], stretch=(2.0, 2.0)))
    assert d.item() == 0.0


def test_reward_rises_with_progress_and_weights_the_upper_arm():
    cfg = RewardConfig(force_threshold=1.0)
    dressed = torch.tensor([0.0, 0.2, 0.45, 0.55])
    entered = dressed > 0
    zeros = torch.zeros(4)
    r = dressing_reward(
        dressed, entered, torch.full((4,), 0.05), torch.full((4,), 0.45), torch.ones(4), zeros, cfg
    )
    assert (r.diff() > 0).all()
    assert torch.allclose(r[3] - r[2], torch.tensor(cfg.upper_arm_weight * 0.1))
    pushed = dressing_reward(
        dressed, entered, zeros + 0.05, zeros + 0.45, zeros, zeros + cfg.force_threshold + 4, cfg
    )
    assert (pushed < r).all()  # proximity and force penalties
    far = dressing_reward(zeros[:1], entered[:1], zeros[:1] + 5.0, zeros[:1] + 0.45,
                          torch.ones(1), zeros[:1], cfg)  # fmt: skip
    assert far.item() == pytest.approx(-cfg.entry_gap_cap)  # the pre-entry term is capped


STRAIGHT = torch.tensor([[0.0, 0, 0], [0.25, 0, 0], [0.5, 0, 0], [1.0, 0, 0]])  # 1 m long


def _evaluate(task, ratios, forces, advance=True):
    """Metrics of a straight 1 m arm with its armhole at ``ratios`` along it."""
    rings = torch.cat([ring([r, 0.0, 0.0], [-1.0, 0, 0])[0] for r in ratios])
    n = len(ratios)
    metrics, _ = task.evaluate(
        STRAIGHT.expand(n, 4, 3),
        rings,
        torch.ones(rings.shape[:2]),
        torch.ones(n),  # the ring winds around its normal, into the sleeve
        torch.zeros(n, 3),
        torch.tensor(forces),
        advance,
    )
    return metrics


def test_episodes_run_to_the_horizon_and_success_is_a_kept_metric():
    task = DressingTask(TaskConfig(horizon=3, success_ratio=0.8, tau=1.0), num_envs=2)
    task.reset(torch.arange(2))
    m = _evaluate(task, [0.9, 0.5], [0.0, 0.0])
    assert m["success"].squeeze(-1).tolist() == [True, False]
    assert not task.dones(m)["done"].any()  # success does not end the episode
    m = _evaluate(task, [0.6, 0.5], [0.0, 0.0])  # the sleeve slips back: success is kept
    assert m["success"].squeeze(-1).tolist() == [True, False]
    assert m["max_dressed_ratio"].squeeze(-1).tolist() == pytest.approx([0.9, 0.5])
    assert m["dressed_ratio"].squeeze(-1).tolist() == pytest.approx([0.6, 0.5])
    m = _evaluate(task, [0.6, 0.5], [0.0, 0.0])
    dones = task.dones(m)
    assert dones["truncated"].all() and not dones["terminated"].any()
    ends = DressingTask(TaskConfig(horizon=3, success_ratio=0.8, end_on_success=True), 1)
    ends.reset(torch.arange(1))
    assert ends.dones(_evaluate(ends, [0.9], [0.0]))["terminated"].all()


def test_the_safety_stop_terminates_and_is_never_cheaper_than_going_on():
    cfg = TaskConfig(horizon=10, tau=1.0, safety_limit=15.0)
    task = DressingTask(cfg, num_envs=2)
    task.reset(torch.arange(2))
    m = _evaluate(task, [0.9, 0.9], [16.0, 14.9])  # a success and a stop at once: env 0
    dones = task.dones(m)
    assert dones["terminated"].squeeze(-1).tolist() == [True, False]
    assert m["success"].all() and m["safety_stop"].squeeze(-1).tolist() == [True, False]
    geometry = {"dressed": torch.zeros(2), "fingertip_gap": torch.full((2,), 5.0),
                "forearm_length": torch.full((2,), 0.45)}  # fmt: skip
    reward = task.compute_dense_reward(m, geometry, torch.zeros(2)).squeeze(-1)
    # env 1 goes on at the worst a step can pay; env 0's stop pays at least the 9 steps left
    assert reward[1].item() >= task.worst_step
    assert reward[0].item() <= reward[1].item() + 9 * task.worst_step
    assert m["force_violation"].squeeze(-1).tolist() == pytest.approx([15.0, 13.9])


@pytest.mark.parametrize(("cost_type", "expected"), [("hinge", [0.0, 2.5]), ("indicator", [0, 1])])
def test_cost_is_the_hinge_or_the_indicator_over_tau(cost_type, expected):
    task = DressingTask(TaskConfig(tau=1.5, cost_type=cost_type), num_envs=2)
    task.reset(torch.arange(2))
    m = _evaluate(task, [0.1, 0.1], [1.0, 4.0])
    assert m["cost"].squeeze(-1).tolist() == pytest.approx(expected)


def test_push_out_keeps_the_gripper_a_margin_outside_the_body():
    a, b = torch.tensor([[[0.0, 0, 0]]]), torch.tensor([[[1.0, 0, 0]]])
    r, on = torch.tensor([[0.05]]), torch.tensor([[True]])
    points = torch.tensor([[0.5, 0.0, 0.03]])
    out = push_out_of_capsules(points, a, b, r, on, margin=0.02)
    assert torch.allclose(capsule_distance(out, a, b, r, on), torch.tensor([0.02]), atol=1e-6)
    far = torch.tensor([[0.5, 0.0, 0.3]])
    assert torch.equal(push_out_of_capsules(far, a, b, r, on, margin=0.02), far)


def test_face_crossings_count_an_arm_through_a_sheet_not_through_a_hole():
    from fcvp_rl.envs.cloth import grid_mesh

    sheet = grid_mesh(0.4, 0.4, 5, 5)  # in the z = 0 plane, centred on the origin
    pos = sheet.vertices.unsqueeze(0)
    tris = sheet.triangles.unsqueeze(0)
    through = torch.tensor([[[0.01, 0.02, 0.3], [0.01, 0.02, -0.3], [0.3, 0.3, -0.3]]])
    beside = through + torch.tensor([1.0, 0.0, 0.0])
    mask = torch.ones(1, tris.shape[1], dtype=torch.bool)
    assert polyline_face_crossings(through, pos, tris, mask).item() == 1
    assert polyline_face_crossings(beside, pos, tris, mask).item() == 0
    assert polyline_face_crossings(through, pos, tris, ~mask).item() == 0


def _evaluate_forces(task, ee_force, arm_force, ratio=0.1):
    """Metrics of the straight arm (armhole at ``ratio``) with the given wrist and arm forces."""
    n = len(arm_force)
    rings = torch.cat([ring([ratio, 0.0, 0.0], [-1.0, 0, 0])[0]] * n)
    metrics, _ = task.evaluate(STRAIGHT.expand(n, 4, 3), rings, torch.ones(rings.shape[:2]),
                               torch.ones(n), torch.tensor(ee_force), torch.tensor(arm_force),
                               True)  # fmt: skip
    return metrics


@pytest.mark.parametrize(("cost_type", "cost"), [("hinge", [3.5, 0.0]), ("indicator", [1.0, 0.0])])
def test_the_ee_force_key_constrains_the_wrist_force_norm(cost_type, cost):
    cfg = TaskConfig(force_key="ee_force", tau=1.5, safety_limit=4.0, cost_type=cost_type)
    task = DressingTask(cfg, num_envs=2)
    task.reset(torch.arange(2))
    # |ee_force| = 5 and 1; the arm forces are the other way round
    m = _evaluate_forces(task, [[3.0, 0.0, 4.0], [0.0, -0.6, 0.8]], [0.0, 10.0])
    assert m["force"].squeeze(-1).tolist() == pytest.approx([5.0, 1.0])
    assert m["arm_force"].squeeze(-1).tolist() == pytest.approx([0.0, 10.0])  # still reported
    assert m["force_violation"].squeeze(-1).tolist() == pytest.approx([3.5, 0.0])
    assert m["cost"].squeeze(-1).tolist() == pytest.approx(cost)
    assert m["safety_stop"].squeeze(-1).tolist() == [True, False]
    assert task.dones(m)["terminated"].squeeze(-1).tolist() == [True, False]
    # the default key reads the arm force on the same state
    arm = DressingTask(replace(cfg, force_key="arm_force"), num_envs=2)
    arm.reset(torch.arange(2))
    m = _evaluate_forces(arm, [[3.0, 0.0, 4.0], [0.0, -0.6, 0.8]], [0.0, 10.0])
    assert m["force"].squeeze(-1).tolist() == pytest.approx([0.0, 10.0])
    assert m["safety_stop"].squeeze(-1).tolist() == [False, True]


def test_a_partial_reset_restarts_only_the_envs_it_names():
    task = DressingTask(TaskConfig(horizon=3, success_ratio=0.8), num_envs=3)
    task.reset(torch.arange(3))
    _evaluate(task, [0.9, 0.7, 0.3], [0.0, 0.0, 0.0])
    _evaluate(task, [0.5, 0.6, 0.4], [0.0, 0.0, 0.0])
    task.reset(torch.tensor([1]))
    assert task.steps.tolist() == [2, 0, 2]
    assert task.max_ratio.tolist() == pytest.approx([0.9, 0.0, 0.4])
    m = _evaluate(task, [0.2, 0.1, 0.2], [0.0, 0.0, 0.0])
    assert m["max_dressed_ratio"].squeeze(-1).tolist() == pytest.approx([0.9, 0.1, 0.4])
    assert m["success"].squeeze(-1).tolist() == [True, False, False]  # env 0 keeps its success
    dones = task.dones(m)
    assert dones["truncated"].squeeze(-1).tolist() == [True, False, True]  # env 1: step 1 of 3
