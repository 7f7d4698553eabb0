"""The dressed ratio under a snag: a sleeve caught on the arm and pulled ever harder
still reads as on the arm (the cone test of :func:`~fcvp_rl.envs.task.dressed_distance`),
a round ring reads as the plane test always did, and a sleeve pulled back off the
hand reads 0."""

from __future__ import annotations

import math

import pytest
import torch

from fcvp_rl.envs import ScriptedController, make_env
from fcvp_rl.envs.task import (
    armhole,
    cone_crossing,
    dressed_distance,
    plane_crossing,
    polyline_lengths,
)

# fingertip (0,0,0) -> wrist (0.2) -> elbow (0.45) -> shoulder (0.45, 0, 0.3): bent 90 degrees
ARM = torch.tensor([[[0.0, 0, 0], [0.2, 0, 0], [0.45, 0, 0], [0.45, 0, 0.3]]])
TAU = 5.5  # N, sim B's threshold


def round_ring(centre, normal, radius=0.08, n=16):
    c, nrm = torch.tensor(centre), torch.tensor(normal)
    nrm = nrm / nrm.norm()
    u = torch.linalg.cross(nrm, torch.tensor([0.0, 1.0, 0.0]))
    u = u / u.norm()
    v = torch.linalg.cross(nrm, u)
    t = torch.arange(n) * (2 * math.pi / n)
    pts = c + radius * (t.cos()[:, None] * u + t.sin()[:, None] * v)
    return pts.unsqueeze(0), c.unsqueeze(0), nrm.unsqueeze(0)


@pytest.mark.parametrize(
    "centre, normal",
    [
        ([0.1, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ([0.3, 0.02, -0.01], [-1.0, 0.0, 0.3]),  # tilted 17 degrees
        ([0.35, 0.0, 0.0], [-1.0, 0.5, 0.0]),  # tilted 27 degrees
        ([0.45, 0.0, 0.15], [0.0, 0.0, -1.0]),  # on the upper arm
    ],
)
def test_a_round_ring_reads_as_the_plane_test_and_the_cone_agrees(centre, normal):
    ring, c, n = round_ring(centre, normal)
    plane = plane_crossing(ARM, ring, c, n)
    assert plane.item() > 0
    assert torch.equal(dressed_distance(ARM, ring, c, n), plane)
    # a flat ring's widened cone is its opening's plane: the same crossing
    assert torch.allclose(cone_crossing(ARM, ring, c, n), plane, atol=1e-6)


def test_neither_test_counts_a_ring_before_the_hand_or_beside_the_arm():
    for centre in ([-0.05, 0.0, 0.0], [0.3, 0.2, 0.0]):
        ring, c, n = round_ring(centre, [-1.0, 0.0, 0.0])
        assert cone_crossing(ARM, ring, c, n).item() == 0.0
        assert dressed_distance(ARM, ring, c, n).item() == 0.0


# The armhole ring and the arm of the snag below (sim B, region 3, body 40, cardigan_4,
# seed 0, the scripted controller, step 30), rounded to the millimetre: the sleeve caught
# at the lowered arm's elbow, pulled at 40 N. The fitted plane lies nearly along the
# upper arm, which crosses it outside the projected ring.
SNAG_RING = torch.tensor([[
    [0.286, 0.066, 1.385], [0.308, 0.046, 1.385], [0.324, 0.061, 1.365], [0.335, 0.070, 1.335],
    [0.344, 0.072, 1.297], [0.357, 0.093, 1.278], [0.370, 0.117, 1.255], [0.383, 0.142, 1.236],
    [0.400, 0.169, 1.134], [0.319, 0.203, 1.170], [0.300, 0.164, 1.258], [0.315, 0.150, 1.282],
    [0.298, 0.136, 1.305], [0.295, 0.126, 1.340], [0.286, 0.110, 1.367], [0.274, 0.093, 1.387],
]])  # fmt: skip
SNAG_ARM = torch.tensor(
    [[[0.539, 0.458, 0.899], [0.459, 0.329, 1.016], [0.346, 0.147, 1.180], [0.217, 0.0, 1.407]]]
)


def test_a_snagged_ring_still_counts_the_arm_inside_it():
    centre, normal, _ = armhole(SNAG_RING, torch.ones(1, 16), torch.ones(1))
    length = polyline_lengths(SNAG_ARM)[1][:, -1]
    assert plane_crossing(SNAG_ARM, SNAG_RING, centre, normal).item() == 0.0
    ratio = dressed_distance(SNAG_ARM, SNAG_RING, centre, normal) / length
    assert ratio.item() == pytest.approx(0.54, abs=0.02)  # 0.575 before the snag


# Snags of the scripted controller in sim B, stop off, seed 0: each sleeve catches on the
# arm between 50% and 60% and the force then rises past 300 N. Region 3, body 40 is the
# reproduction of the bug (the old ratio fell from 0.575 to 0 at step 25, in one step).
SNAGS = [(3, 40, "cardigan_4"), (1, 6, "cardigan_2"), (1, 8, "cardigan_4"),
         (1, 5, "cardigan_2"), (1, 10, "cardigan_2"), (1, 24, "cardigan_2")]  # fmt: skip
SNAG_STEPS = 70


def scripted_run(episodes, steps, pull_back_after=None):
    """Ratios, plane-test ratios and arm forces ``(B, steps)`` of the scripted
    controller in sim B (stop off); from ``pull_back_after`` on, the gripper moves
    out along the forearm, past the fingertip, instead."""
    env = make_env(
        "Dressing-v0", num_envs=len(episodes), physics="sim_b", seed=0, cloth_workers=1,
        episodes=episodes, stop_at_limit=False,
    )  # fmt: skip
    base = getattr(env, "base_env", env)
    controller = ScriptedController.for_env(env)
    td = env.reset()
    ratio, plane, force = [], [], []
    for step in range(steps):
        td = controller(td)
        if pull_back_after is not None and step >= pull_back_after:
            arm = td["arm_polyline"]
            out = arm[:, 0] - arm[:, 1]  # wrist -> fingertip
            td["action"] = torch.cat([out / out.norm(dim=-1, keepdim=True), 0 * out], -1)
        td = env.step(td)["next"]
        slot = base.slots.tables
        ring = base._state["pos"].gather(1, slot["ring"].unsqueeze(-1).expand(-1, -1, 3))
        centre, normal, _ = armhole(ring, slot["ring_weight"], slot["ring_sign"])
        length = polyline_lengths(td["arm_polyline"])[1][:, -1]
        plane.append(plane_crossing(td["arm_polyline"], ring, centre, normal) / length)
        ratio.append(td["dressed_ratio"].squeeze(-1))
        force.append(td["arm_force"].squeeze(-1))
    return torch.stack(ratio, 1), torch.stack(plane, 1).clamp(0, 1), torch.stack(force, 1)


def test_a_sleeve_snagged_on_the_arm_keeps_its_ratio_while_the_force_rises():
    ratio, plane, force = scripted_run(SNAGS, SNAG_STEPS)
    snagged = 0
    for i in range(len(SNAGS)):
        above = force[i] > TAU
        # the snag: from this step on the force stays above tau to the end
        held = above.flip(0).cumprod(0).flip(0).bool()
        if not held.any() or not held[-1]:
            continue
        start = int(held.nonzero()[0])
        pre = ratio[i, : start + 1].max()
        if pre < 0.3:
            continue
        snagged += 1
        # the measure of before fell to 0 in some of them; the ratio holds (the
        # controller only dresses on, and on another CPU's path it may get further)
        assert (pre - ratio[i, start:]).max() < 0.1, (SNAGS[i], ratio[i, start:])
    # measured: all 6 snag here; another CPU's cloth can take another path
    assert snagged >= 3
    # and the plane test alone loses some of them (3 here)
    lost = (plane < 0.02) & (plane.cummax(1).values > 0.3)
    assert lost.any(1).sum() >= 1


def test_a_sleeve_pulled_back_off_the_hand_reads_zero():
    episodes = [(0, 2, "gown"), (2, 7, "cardigan_1"), (0, 12, "cardigan_3")]
    ratio, _, _ = scripted_run(episodes, 60, pull_back_after=12)
    assert (ratio[:, 11] > 0.1).all()  # on the forearm when the pull back starts
    assert (ratio[:, -1] == 0).sum() >= 2, ratio[:, -1]
