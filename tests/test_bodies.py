"""Tests of the procedural bodies and of reading colliders from SAPIEN scenes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sapien
import torch

from fcvp_rl.envs.bodies import (
    ANTHROPOMETRY,
    BODIES_PER_REGION,
    CAPSULE_NAMES,
    POSE_RANGES,
    REGIONS,
    SceneColliders,
    bodies_to_colliders,
    build_body,
    make_scene,
    sample_body,
)

TORSO, SHOULDER, UPPER, FORE, HAND = range(5)
ALL_IDS = list(itertools.product(range(len(REGIONS)), range(BODIES_PER_REGION)))


@pytest.fixture(scope="module")
def all_bodies():
    return {(r, i): sample_body(r, i) for r, i in ALL_IDS}


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True)


def _seg_dist(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distance of points ``(..., 3)`` to the segment ``a``-``b``."""
    ab = b - a
    t = (((p - a) * ab).sum(-1) / (ab * ab).sum()).clamp(0, 1)
    return (p - (a + t.unsqueeze(-1) * ab)).norm(dim=-1)


def _fields(body):
    return (
        body.capsule_a,
        body.capsule_b,
        body.capsule_radius,
        body.fingertip,
        body.wrist,
        body.elbow,
        body.shoulder,
    )


def test_same_id_gives_same_body_independent_of_call_order():
    first = sample_body(1, 7, seed=3)
    for r, i in [(0, 0), (3, 44), (1, 6)]:
        sample_body(r, i, seed=3)
    torch.manual_seed(123)  # the global generator must not matter either
    again = sample_body(1, 7, seed=3)
    assert all(torch.equal(x, y) for x, y in zip(_fields(first), _fields(again), strict=True))
    assert (again.region, again.index) == (1, 7)
    for other in (sample_body(1, 8, seed=3), sample_body(1, 7, seed=4), sample_body(2, 7, seed=3)):
        assert not torch.equal(first.capsule_b, other.capsule_b)


def test_body_tensors_have_documented_shapes(all_bodies):
    body = all_bodies[(2, 5)]
    assert body.capsule_a.shape == body.capsule_b.shape == (5, 3)
    assert body.capsule_radius.shape == (5,)
    assert all(t.dtype == torch.float32 for t in _fields(body))
    assert torch.equal(body.arm_polyline[0], body.fingertip)
    assert torch.equal(body.arm_polyline[3], body.shoulder)
    assert body.arm_polyline.shape == (4, 3)


def test_every_body_is_within_its_region_pose_ranges(all_bodies):
    tol = 1e-2  # degrees, float32 round-off
    for region, ranges in enumerate(POSE_RANGES):
        bodies = [all_bodies[(region, i)] for i in range(BODIES_PER_REGION)]
        upper = _unit(torch.stack([b.elbow - b.shoulder for b in bodies]).double())
        fore = _unit(torch.stack([b.wrist - b.elbow for b in bodies]).double())
        hand = _unit(torch.stack([b.fingertip - b.wrist for b in bodies]).double())
        measured = {
            "abduction": torch.rad2deg(torch.asin(upper[:, 0])),
            "flexion": torch.rad2deg(torch.atan2(upper[:, 1], -upper[:, 2])),
            "elbow": torch.rad2deg(torch.acos((upper * fore).sum(-1).clamp(-1, 1))),
        }
        for name, (lo, hi) in ranges.items():
            angle = measured[name]
            assert angle.min() >= lo - tol and angle.max() <= hi + tol, (region, name)
            # drawn per body across the range, not one fixed pose
            assert angle.max() - angle.min() > 0.5 * (hi - lo), (region, name)
        assert torch.allclose(hand, fore, atol=1e-5)  # straight wrist


def test_regions_have_distinct_forearm_directions(all_bodies):
    means = []
    for region in range(len(REGIONS)):
        fore = torch.stack(
            [
                all_bodies[(region, i)].wrist - all_bodies[(region, i)].elbow
                for i in range(BODIES_PER_REGION)
            ]
        )
        means.append(_unit(_unit(fore).mean(0)))
    for r1, r2 in itertools.combinations(range(len(REGIONS)), 2):
        angle = math.degrees(math.acos(float((means[r1] * means[r2]).sum().clamp(-1, 1))))
        assert angle > 30.0, (REGIONS[r1], REGIONS[r2], angle)


def test_anthropometry_within_documented_ranges(all_bodies):
    bodies = list(all_bodies.values())

    def stack(f):
        return torch.tensor([f(b) for b in bodies], dtype=torch.float64)

    measured = {
        "shoulder_height": stack(lambda b: float(b.shoulder[2])),
        "shoulder_half_width": stack(lambda b: float(b.shoulder[0])),
        "upper_arm_length": stack(lambda b: b.upper_arm_length),
        "forearm_length": stack(lambda b: b.forearm_length),
        "hand_length": stack(lambda b: float((b.fingertip - b.wrist).norm())),
        "upper_arm_radius": stack(lambda b: float(b.capsule_radius[UPPER])),
        "forearm_radius": stack(lambda b: float(b.capsule_radius[FORE])),
        "hand_radius": stack(lambda b: float(b.capsule_radius[HAND])),
        "torso_radius": stack(lambda b: float(b.capsule_radius[TORSO])),
    }
    assert set(measured) == set(ANTHROPOMETRY)
    for name, (lo, hi) in ANTHROPOMETRY.items():
        value = measured[name]
        assert value.min() >= lo - 1e-5 and value.max() <= hi + 1e-5, name
        assert value.max() - value.min() > 0.5 * (hi - lo), name  # varies across bodies
    assert (measured["torso_radius"] <= measured["shoulder_half_width"] - 0.05 + 1e-6).all()
    for b in bodies:
        hand = float((b.fingertip - b.wrist).norm())
        assert b.arm_length == pytest.approx(b.upper_arm_length + b.forearm_length + hand)
        assert b.shoulder[1] == 0 and b.capsule_a[TORSO, :2].abs().max() == 0


def test_capsules_follow_the_arm_points(all_bodies):
    for b in all_bodies.values():
        assert torch.allclose(b.capsule_a[UPPER], b.shoulder)
        assert torch.allclose(b.capsule_b[UPPER], b.elbow)
        assert torch.allclose(b.capsule_a[FORE], b.elbow)
        assert torch.allclose(b.capsule_b[FORE], b.wrist)
        assert torch.allclose(b.capsule_a[HAND], b.wrist)
        # the hand's end cap ends at the fingertip
        tip = b.capsule_b[HAND] + b.capsule_radius[HAND] * _unit(b.fingertip - b.wrist)
        assert torch.allclose(tip, b.fingertip, atol=1e-6)
        assert torch.allclose(b.capsule_b[SHOULDER], b.shoulder)
        torso_axis = b.capsule_b[TORSO] - b.capsule_a[TORSO]
        assert torso_axis[:2].abs().max() == 0 and torso_axis[2] > 0.4  # vertical
        shoulder_axis = b.capsule_b[SHOULDER] - b.capsule_a[SHOULDER]
        assert shoulder_axis[2].abs() < 1e-6 and shoulder_axis[0] > 0.1  # horizontal, to +x
        ratio = b.capsule_radius[SHOULDER] / b.capsule_radius[UPPER]
        assert 1.0 <= ratio <= 1.2


def test_arm_is_clear_of_the_torso(all_bodies):
    s = torch.linspace(0, 1, 21).unsqueeze(-1)
    for (region, index), b in all_bodies.items():
        ta, tb, rt = b.capsule_a[TORSO], b.capsule_b[TORSO], b.capsule_radius[TORSO]
        tip_clearance = _seg_dist(b.fingertip, ta, tb) - rt
        assert tip_clearance > 0.3, (region, index, float(tip_clearance))
        for cap in (FORE, HAND):
            axis = b.capsule_a[cap] + s * (b.capsule_b[cap] - b.capsule_a[cap])
            gap = _seg_dist(axis, ta, tb) - rt - b.capsule_radius[cap]
            assert gap.min() > 0.02, (region, index, CAPSULE_NAMES[cap])
        # the upper arm may touch the torso only right at the shoulder joint
        upper = b.elbow - b.shoulder
        axis = b.shoulder + (0.05 + s * (upper.norm() - 0.05)) * _unit(upper)
        gap = _seg_dist(axis, ta, tb) - rt - b.capsule_radius[UPPER]
        assert gap.min() > 0.0, (region, index, "upper_arm")
        # the arm points away from the torso axis, so a sleeve slides toward the shoulder
        radial = [float(p[:2].norm()) for p in (b.elbow, b.wrist, b.fingertip)]
        assert radial[0] < radial[1] < radial[2], (region, index, radial)


@pytest.mark.parametrize(
    ("region", "index", "match"),
    [(4, 0, "region"), (-1, 0, "region"), (0, BODIES_PER_REGION, "index"), (2, -1, "index")],
)
def test_bad_region_or_index_raises(region, index, match):
    with pytest.raises(ValueError, match=match):
        sample_body(region, index)


def test_bodies_to_colliders_stacks_the_capsules(all_bodies):
    bodies = [all_bodies[(0, 1)], all_bodies[(3, 2)]]
    cols = bodies_to_colliders(bodies)
    assert cols.capsule_a.shape == (2, 5, 3) and cols.num_boxes == 0
    assert torch.equal(cols.capsule_b[1], bodies[1].capsule_b)
    assert torch.equal(cols.capsule_radius[0], bodies[0].capsule_radius)
    assert bool(cols.capsule_active.all())


def _scenes_with_bodies(bodies):
    scenes = [make_scene() for _ in bodies]
    for scene, body in zip(scenes, bodies, strict=True):
        build_body(scene, body)
    return scenes


def _add_gripper(scene):
    builder = scene.create_actor_builder()
    builder.add_capsule_collision(radius=0.02, half_length=0.03)
    builder.set_initial_pose(sapien.Pose([0.5, 0.5, 1.0]))
    return builder.build_kinematic(name="gripper")


def test_scene_colliders_read_the_built_bodies(all_bodies):
    bodies = [all_bodies[(0, 3)], all_bodies[(1, 4)], all_bodies[(2, 5)]]
    scenes = _scenes_with_bodies(bodies)
    reader = SceneColliders(scenes)
    cols = reader.read()
    expected = bodies_to_colliders(bodies)
    # a is the capsule's -x end, b its +x end: the same orientation as the Body's
    torch.testing.assert_close(cols.capsule_a, expected.capsule_a, atol=1e-5, rtol=0)
    torch.testing.assert_close(cols.capsule_b, expected.capsule_b, atol=1e-5, rtol=0)
    torch.testing.assert_close(cols.capsule_radius, expected.capsule_radius, atol=1e-6, rtol=0)
    assert bool(cols.capsule_active.all()) and cols.num_boxes == 0
    assert reader.names == [[f"body/{n}" for n in CAPSULE_NAMES]] * 3
    cols.validate(3)


def test_extra_shapes_pad_the_other_scenes_and_the_gripper_is_excluded(all_bodies):
    bodies = [all_bodies[(3, i)] for i in range(3)]
    scenes = _scenes_with_bodies(bodies)
    for scene in scenes:
        _add_gripper(scene)
    chair = scenes[1].create_actor_builder()
    chair.add_sphere_collision(pose=sapien.Pose([0.0, 0.0, 0.1]), radius=0.07)
    chair.add_box_collision(pose=sapien.Pose([0.2, 0.0, 0.0]), half_size=[0.1, 0.2, 0.3])
    quarter_z = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    chair.set_initial_pose(sapien.Pose([0.0, -0.6, 0.5], quarter_z))
    chair.build_static(name="chair")

    cols = SceneColliders(scenes, exclude=("gripper",)).read()
    cols.validate(3)
    assert cols.num_capsules == 6 and cols.num_boxes == 1  # 5 body capsules + 1 sphere
    assert cols.capsule_active.tolist() == [[True] * 5 + [s == 1] for s in range(3)]
    assert cols.box_active.tolist() == [[False], [True], [False]]
    # the sphere sits 0.1 above the chair's origin; the box 0.2 along its x, turned to +y
    torch.testing.assert_close(cols.capsule_a[1, 5], torch.tensor([0.0, -0.6, 0.6]))
    torch.testing.assert_close(cols.capsule_b[1, 5], cols.capsule_a[1, 5])
    assert float(cols.capsule_radius[1, 5]) == pytest.approx(0.07)
    torch.testing.assert_close(cols.box_center[1, 0], torch.tensor([0.0, -0.4, 0.5]))
    rot = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    torch.testing.assert_close(cols.box_rot[1, 0], rot, atol=1e-6, rtol=0)
    torch.testing.assert_close(cols.box_half[1, 0], torch.tensor([0.1, 0.2, 0.3]))
    # padding never collides: zero size
    assert float(cols.capsule_radius[0, 5]) == 0 and float(cols.box_half[2].abs().sum()) == 0

    reader = SceneColliders(scenes, exclude=("gripper",))
    assert reader.names[1] == [f"body/{n}" for n in CAPSULE_NAMES] + ["chair", "chair"]
    assert reader.names[0][5:] == ["", ""]
    with_gripper = SceneColliders(scenes)
    assert with_gripper.read().num_capsules == 7
    assert "gripper" in with_gripper.names[0]


def test_read_follows_entities_moved_with_set_pose(all_bodies):
    body = all_bodies[(1, 1)]
    scene = make_scene()
    entities = build_body(scene, body)
    reader = SceneColliders([scene])
    before = reader.read()
    forearm = entities[FORE]
    shift = np.array([0.0, 0.1, -0.2])
    forearm.set_pose(sapien.Pose(forearm.pose.p + shift, forearm.pose.q))
    after = reader.read()
    offset = torch.tensor(shift, dtype=torch.float32)
    torch.testing.assert_close(after.capsule_a[0, FORE], before.capsule_a[0, FORE] + offset)
    torch.testing.assert_close(after.capsule_b[0, FORE], before.capsule_b[0, FORE] + offset)
    others = [c for c in range(5) if c != FORE]
    torch.testing.assert_close(after.capsule_a[0, others], before.capsule_a[0, others])
    # turning the vertical torso's local x from +z to -z swaps its ends
    torso = entities[TORSO]
    x_to_minus_z = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
    torso.set_pose(sapien.Pose(torso.pose.p, x_to_minus_z))
    turned = reader.read()
    torch.testing.assert_close(turned.capsule_a[0, TORSO], before.capsule_b[0, TORSO])
    torch.testing.assert_close(turned.capsule_b[0, TORSO], before.capsule_a[0, TORSO])
