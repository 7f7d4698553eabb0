"""Task math: dressed distance along the arm, reward shape, gripper push-out."""

from __future__ import annotations

import torch

from fcvp_rl.envs.task import (
    RewardConfig,
    capsule_distance,
    dressed_distance,
    dressing_reward,
    polyline_face_crossings,
    push_out_of_capsules,
)

# fingertip (0,0,0) -> wrist (0.2) -> elbow (0.45) -> shoulder (0.45, 0, 0.3): bent 90 degrees
ARM = torch.tensor([[[0.0, 0, 0], [0.2, 0, 0], [0.45, 0, 0], [0.45, 0, 0.3]]])
DISTAL = torch.tensor([[-1.0, 0, 0]])  # the sleeve side of an armhole on the forearm
R = torch.tensor([0.1])


def test_dressed_distance_on_forearm_is_arclength_to_the_armhole():
    d = dressed_distance(ARM, torch.tensor([[0.3, 0.02, 0]]), DISTAL, R)
    assert torch.allclose(d, torch.tensor([0.3]), atol=1e-6)


def test_dressed_distance_on_upper_arm_counts_the_whole_forearm():
    up_distal = torch.tensor([[0.0, 0, -1.0]])
    d = dressed_distance(ARM, torch.tensor([[0.45, 0, 0.1]]), up_distal, R)
    assert torch.allclose(d, torch.tensor([0.55]), atol=1e-6)


def test_not_entered_and_outside_the_opening_are_zero():
    before = dressed_distance(ARM, torch.tensor([[-0.05, 0, 0]]), DISTAL, R)
    beside = dressed_distance(
        ARM, torch.tensor([[0.3, 0.5, 0]]), DISTAL, R
    )  # plane crossed far off
    assert before.item() == 0.0 and beside.item() == 0.0


def test_pulled_to_the_shoulder_is_fully_dressed():
    d = dressed_distance(ARM, torch.tensor([[0.45, 0, 0.32]]), torch.tensor([[0.0, 0, -1.0]]), R)
    assert torch.allclose(d, torch.tensor([0.75]), atol=1e-6)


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
