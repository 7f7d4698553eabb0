"""Tests of the depth-camera point cloud sensor (:mod:`fcvp_rl.envs.pointcloud`)."""

from __future__ import annotations

import math

import pytest
import torch

from fcvp_rl.envs.pointcloud import (
    CameraConfig,
    PointCloudSensor,
    _segment_hits_capsules,
    assemble_cloud,
    sample_capsule_surface,
)

CAM = CameraConfig()
R = CAM.rotation  # camera from world, rows are the camera axes
EYE = torch.tensor(CAM.position)


def to_world(pc: torch.Tensor) -> torch.Tensor:
    """Camera-frame points to world."""
    return EYE + pc @ R


def to_camera(pw: torch.Tensor) -> torch.Tensor:
    return (pw - EYE) @ R.T


def sheet(depth: float, size: float, n: int, dx: float = 0.0, dy: float = 0.0):
    """A square grid sheet facing the camera at ``depth``, shifted by (dx, dy) in the image
    plane; returns world particles (P, 3) and triangles (T, 3)."""
    s = torch.linspace(-size / 2, size / 2, n)
    gy, gx = torch.meshgrid(s + dy, s + dx, indexing="ij")
    pc = torch.stack([gx, gy, torch.full_like(gx, depth)], -1).reshape(-1, 3)
    i, j = torch.meshgrid(torch.arange(n - 1), torch.arange(n - 1), indexing="ij")
    v0 = (i * n + j).flatten()
    quads = torch.stack([v0, v0 + 1, v0 + n, v0 + n + 1], -1)
    tris = torch.cat([quads[:, [0, 1, 2]], quads[:, [1, 3, 2]]])
    return to_world(pc), tris


def batch_of(*meshes):
    """Stacks meshes into (B, P, 3), (B, T, 3), (B, T), padding triangles with junk."""
    P = max(m[0].shape[0] for m in meshes)
    T = max(m[1].shape[0] for m in meshes)
    pos = torch.stack([torch.cat([p, p[:1].expand(P - p.shape[0], 3)]) for p, _ in meshes])
    tris = torch.stack([torch.cat([t, torch.full((T - t.shape[0], 3), 10**6)]) for _, t in meshes])
    mask = torch.stack([torch.arange(T) < t.shape[0] for _, t in meshes])
    return pos, tris, mask


def no_capsules(B: int):
    return (
        torch.zeros(B, 1, 3),
        torch.zeros(B, 1, 3),
        torch.zeros(B, 1),
        torch.zeros(B, 1, dtype=torch.bool),
    )


def visible(points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The real points of one env, camera frame."""
    return to_camera(points[mask])


def coverage(pc: torch.Tensor, targets: torch.Tensor, radius: float) -> float:
    """Share of target points (camera frame) with a cloud point within ``radius``."""
    if pc.shape[0] == 0:
        return 0.0
    return (torch.cdist(targets, pc).min(1).values < radius).float().mean().item()


def grid_targets(depth, lo, hi, n=12, dx=0.0):
    s = torch.linspace(lo, hi, n)
    gy, gx = torch.meshgrid(s, s + dx, indexing="ij")
    return torch.stack([gx, gy, torch.full_like(gx, depth)], -1).reshape(-1, 3)


def test_camera_frame_and_intrinsics():
    fx, fy, cx, cy = CAM.intrinsics
    assert (cx, cy) == (424.0, 240.0)
    assert fx == pytest.approx(424 / math.tan(math.radians(43.5)))
    # Orthonormal, right-handed, looking at look_at, image level (x axis horizontal).
    assert torch.allclose(R @ R.T, torch.eye(3), atol=1e-6)
    assert torch.det(R) == pytest.approx(1.0, abs=1e-5)
    target = to_camera(torch.tensor(CAM.look_at))
    assert target[:2].abs().max() < 1e-5 and target[2] > 1.0
    assert abs(R[0, 2]) < 1e-6 and R[1, 2] < 0  # image x level, image y points down
    u, v, z = PointCloudSensor().project(torch.tensor(CAM.look_at))
    assert (float(u), float(v)) == pytest.approx((cx, cy), abs=1e-3)


def test_shapes_dtypes_determinism_and_padding():
    cam = CameraConfig(depth_noise=0.005, dropout=0.2)
    sensor = PointCloudSensor(cam, num_points=128)
    pos, tris, tmask = batch_of(sheet(1.0, 0.4, 15), sheet(1.1, 0.1, 5), sheet(5.0, 0.3, 5))

    def run(seed):
        g = torch.Generator().manual_seed(seed)
        return sensor.garment_cloud(pos, tris, tmask, no_capsules(3), generator=g)

    points, mask = run(0)
    assert points.shape == (3, 128, 3) and points.dtype == torch.float32
    assert mask.shape == (3, 128) and mask.dtype == torch.bool
    again, mask_again = run(0)
    assert torch.equal(points, again) and torch.equal(mask, mask_again)
    other, _ = run(1)
    assert not torch.equal(points, other)
    counts = mask.sum(1)
    assert counts[0] == 128  # big sheet: more voxels than points, subsampled
    assert 0 < counts[1] < 128  # small sheet: all its voxels, the rest padding
    assert counts[2] == 0  # beyond far
    assert (points[~mask] == 0).all()
    # Real points first.
    assert torch.equal(mask, torch.arange(128) < counts[:, None])


def test_depth_noise_grows_the_depth_spread():
    pos, tris, tmask = batch_of(sheet(1.0, 0.3, 12))
    for noise, lo, hi in ((0.0, 0.0, 1e-4), (0.01, 0.002, 0.02)):
        sensor = PointCloudSensor(CameraConfig(depth_noise=noise), num_points=1024)
        g = torch.Generator().manual_seed(0)
        points, mask = sensor.garment_cloud(pos, tris, tmask, no_capsules(1), generator=g)
        z = visible(points[0], mask[0])[:, 2]
        assert lo <= float((z - 1.0).abs().mean()) <= hi


@pytest.mark.parametrize("tilt_deg", [0.0, 60.0])
def test_sheet_facing_camera_is_seen(tilt_deg):
    """Seen whole, also when tilted: one layer does not hide itself in the z-buffer."""
    sensor = PointCloudSensor(num_points=2048)
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    tilt = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about the image y axis
    centre = torch.tensor([0.0, 0.0, 1.0])
    flat, tris = sheet(0.0, 0.4, 21)
    pos = to_world(to_camera(flat) @ tilt.T + centre)
    points, mask = sensor.garment_cloud(*batch_of((pos, tris)), no_capsules(1))
    pc = visible(points[0], mask[0])
    local = (pc - centre) @ tilt  # back to the sheet's own frame
    assert pc.shape[0] > 200
    assert local[:, 2].abs().max() < 0.01
    assert local[:, :2].abs().max() < 0.2 + 1e-4
    targets = grid_targets(0.0, -0.19, 0.19) @ tilt.T + centre
    assert coverage(pc, targets, 0.025) > 0.95


def test_back_layer_is_hidden_by_front_layer():
    sensor = PointCloudSensor(num_points=4096)
    back = sheet(1.2, 0.4, 21)
    front = sheet(0.9, 0.4, 21)
    aside = sheet(0.9, 0.4, 21, dx=0.6)
    pos, tris, tmask = batch_of(front, aside)
    pos = torch.cat([pos, back[0].expand(2, -1, -1)], 1)
    P = front[0].shape[0]
    tris = torch.cat([tris, (back[1] + P).expand(2, -1, -1)], 1)
    tmask = torch.cat([tmask, torch.ones(2, back[1].shape[0], dtype=torch.bool)], 1)
    points, mask = sensor.garment_cloud(pos, tris, tmask, no_capsules(2))

    pc = visible(points[0], mask[0])
    on_back = (pc[:, 2] - 1.2).abs() < 0.01
    assert on_back.sum() <= 3
    assert (pc[:, 2] - 0.9).abs().lt(0.01).sum() > 200

    pc = visible(points[1], mask[1])
    on_back = (pc[:, 2] - 1.2).abs() < 0.01
    assert on_back.sum() > 200
    assert coverage(pc[on_back], grid_targets(1.2, -0.19, 0.19), 0.025) > 0.95


def point_segment_distance(p, a, b):
    ab = b - a
    t = (((p - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-12)).clamp(0, 1)
    return (p - (a + t[..., None] * ab)).norm(dim=-1)


def test_capsule_shadows_the_sheet():
    sensor = PointCloudSensor(num_points=4096)
    pos, tris, tmask = batch_of(sheet(1.0, 0.6, 31))
    # A horizontal bar, a sphere (a == b) and an inactive capsule that would hide everything.
    a = to_world(torch.tensor([[-0.6, 0.0, 0.6], [0.15, 0.15, 0.6], [0.0, 0.0, 0.5]]))
    b = to_world(torch.tensor([[0.6, 0.0, 0.6], [0.15, 0.15, 0.6], [0.0, 0.0, 0.5]]))
    radius = torch.tensor([0.04, 0.03, 0.5])
    active = torch.tensor([True, True, False])
    caps = (a[None], b[None], radius[None], active[None])
    points, mask = sensor.garment_cloud(pos, tris, tmask, caps)
    pw = points[0][mask[0]]
    assert pw.shape[0] > 300

    # No returned point's camera ray passes through an active capsule (5 mm slack for the
    # voxel means near the shadow edge).
    steps = torch.linspace(0, 1, 400)[:, None, None]
    along = EYE + steps * (pw - EYE)  # (400, N, 3)
    for c in range(2):
        d = point_segment_distance(along, a[c], b[c]).min(0).values
        assert (d > radius[c] - 0.005).all()

    # The shadows exist in the input, and the rest of the sheet is still seen.
    pc = to_camera(pw)
    bar_shadow = grid_targets(1.0, -0.25, 0.25, n=20)
    bar_shadow[:, 1] = bar_shadow[:, 1] * 0.05 / 0.25
    assert coverage(pc, bar_shadow, 0.01) == 0.0
    lit = grid_targets(1.0, -0.28, 0.28, n=20)
    lit = lit[(lit[:, 1].abs() > 0.1) & ((lit[:, :2] - 0.25).norm(dim=-1) > 0.08)]
    assert coverage(pc, lit, 0.025) > 0.95


def test_points_outside_view_or_depth_range_are_dropped():
    sensor = PointCloudSensor(num_points=4096, voxel_size=0.05, samples_per_triangle=0)
    far = sheet(3.5, 1.0, 11)
    near = sheet(0.1, 0.05, 11)
    behind = sheet(-1.0, 1.0, 11)
    wide = sheet(1.0, 4.0, 101)
    pos, tris, tmask = batch_of(far, near, behind, wide)
    points, mask = sensor.garment_cloud(pos, tris, tmask, no_capsules(4))
    assert mask[:3].sum() == 0
    alone, alone_mask = sensor.garment_cloud(*batch_of(far), no_capsules(1))
    assert alone.shape == (1, 4096, 3) and not alone_mask.any() and (alone == 0).all()
    pc = visible(points[3], mask[3])
    fx, fy, cx, cy = CAM.intrinsics
    u = fx * pc[:, 0] / pc[:, 2] + cx
    v = fy * pc[:, 1] / pc[:, 2] + cy
    # Voxel means may move a little past the image border.
    margin = 0.05 * fx
    assert (u > -margin).all() and (u < CAM.width + margin).all()
    assert (v > -margin).all() and (v < CAM.height + margin).all()
    half_w = math.tan(math.radians(CAM.fov_deg[0]) / 2)
    assert (pc[:, 0] / pc[:, 2]).abs().max() > half_w - 0.05  # the view reaches its edges


def random_plane_particles(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    xy = (torch.rand(n, 2, generator=g) - 0.5) * 0.3
    return to_world(torch.cat([xy, torch.ones(n, 1)], 1))


def voxel_keys(p: torch.Tensor, size: float) -> list[tuple[int, int, int]]:
    return [tuple(k) for k in (p / size).floor().long().tolist()]


def test_voxel_downsampling_one_mean_per_voxel():
    pos = random_plane_particles(2000, seed=3)
    no_tris = torch.zeros(1, 0, 3, dtype=torch.long)
    sensor = PointCloudSensor(num_points=4096, voxel_size=0.02)
    points, mask = sensor.garment_cloud(
        pos[None], no_tris, torch.zeros(1, 0, dtype=torch.bool), no_capsules(1)
    )
    groups: dict[tuple[int, int, int], list[int]] = {}
    for i, k in enumerate(voxel_keys(pos, 0.02)):
        groups.setdefault(k, []).append(i)
    got = points[0][mask[0]]
    assert got.shape[0] == len(groups)
    keys = voxel_keys(got, 0.02)
    assert set(keys) == set(groups)
    for k, p in zip(keys, got, strict=True):
        assert torch.allclose(p, pos[groups[k]].mean(0), atol=1e-5)


def test_subsampling_keeps_distinct_voxels():
    pos = random_plane_particles(2000, seed=4)[None]
    no_tris = torch.zeros(1, 0, 3, dtype=torch.long)
    tmask = torch.zeros(1, 0, dtype=torch.bool)
    full = set(voxel_keys(pos[0], 0.02))
    sensor = PointCloudSensor(num_points=64, voxel_size=0.02)
    picks = []
    for seed in (0, 1):
        g = torch.Generator().manual_seed(seed)
        points, mask = sensor.garment_cloud(pos, no_tris, tmask, no_capsules(1), generator=g)
        assert mask.all()
        keys = voxel_keys(points[0], 0.02)
        assert len(set(keys)) == 64 and set(keys) <= full
        picks.append(set(keys))
    assert picks[0] != picks[1]


def test_batch_envs_are_independent():
    sensor = PointCloudSensor(num_points=2048)
    meshes = [sheet(0.8 + 0.1 * i, 0.3 + 0.05 * i, 12 + 3 * i, dx=0.05 * i) for i in range(4)]
    pos, tris, tmask = batch_of(*meshes)
    a = to_world(torch.tensor([[-0.3, 0.02 * i, 0.5] for i in range(4)]))[:, None]
    b = to_world(torch.tensor([[0.3, 0.02 * i, 0.5] for i in range(4)]))[:, None]
    caps = (a, b, torch.full((4, 1), 0.03), torch.ones(4, 1, dtype=torch.bool))
    points, mask = sensor.garment_cloud(pos, tris, tmask, caps)
    assert (mask.sum(1) < 2048).all()
    alone = batch_of(meshes[2])
    p2, m2 = sensor.garment_cloud(*alone, tuple(c[2:3] for c in caps))
    assert torch.equal(m2[0], mask[2])
    assert torch.allclose(p2[0], points[2], atol=1e-6)
    assert not torch.allclose(points[1], points[2])


def test_nan_positions_raise_naming_the_env():
    pos, tris, tmask = batch_of(*[sheet(1.0, 0.2, 5)] * 4)
    pos[2, 7, 1] = float("nan")
    with pytest.raises(ValueError, match=r"env\(s\) \[2\]"):
        PointCloudSensor().garment_cloud(pos, tris, tmask, no_capsules(4))


def test_capsule_surface_samples():
    r = 0.03
    a = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [0.0, -1, 0]]]).repeat(2, 1, 1)
    b = a + torch.tensor([[[0.2, 0, 0], [0.4, 0, 0], [0.0, 0, 0.3], [0.0, 0, 0]]])
    b[1, 0] = a[1, 0]  # env 1: capsule 0 is a sphere
    radius = torch.full((2, 4), r)
    active = torch.tensor([[True, True, False, True], [True, True, False, False]])
    g = torch.Generator().manual_seed(0)
    pts = sample_capsule_surface(a, b, radius, active, 20000, generator=g)
    assert pts.shape == (2, 20000, 3)

    dist = point_segment_distance(pts[:, :, None], a[:, None], b[:, None])  # (B, N, C)
    err = (dist - r).abs()
    owner = err.argmin(-1)
    assert err.min(-1).values.max() < 1e-4
    assert not (owner == 2).any()  # inactive
    assert not (owner[1] == 3).any()

    def area(length):
        return 2 * math.pi * r * length + 4 * math.pi * r * r

    n0 = (owner[0] == 0).sum().item()
    n1 = (owner[0] == 1).sum().item()
    n3 = (owner[0] == 3).sum().item()
    assert n1 / n0 == pytest.approx(area(0.4) / area(0.2), rel=0.06)
    assert n3 / n0 == pytest.approx(area(0.0) / area(0.2), rel=0.08)
    # Within capsule 1: cylinder vs caps by area, and uniform along the axis.
    p1 = pts[0][owner[0] == 1]
    t = (p1[:, 0] - 1.0) / 0.4
    on_cyl = (t > 0) & (t < 1)
    assert on_cyl.float().mean().item() == pytest.approx(0.4 / (0.4 + 2 * r), abs=0.02)
    hist = torch.histc(t[on_cyl], bins=4, min=0, max=1) / on_cyl.sum()
    assert (hist - 0.25).abs().max() < 0.03

    with pytest.raises(ValueError, match=r"env\(s\) \[1\]"):
        sample_capsule_surface(a, b, radius, active & torch.tensor([[True], [False]]), 10)


def test_assemble_cloud():
    B, Ng, Na = 2, 5, 4
    g_pts = torch.rand(B, Ng, 3) + 1
    g_mask = torch.tensor([[True] * 5, [True, True, False, False, False]])
    a_pts = torch.rand(B, Na, 3) + 1
    a_mask = torch.tensor([[True] * 4, [True, True, True, False]])
    gripper = torch.tensor([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    cloud, cls, mask = assemble_cloud((g_pts, g_mask), (a_pts, a_mask), gripper)
    assert cloud.shape == (B, Ng + Na + 1, 3) and cls.shape == (B, Ng + Na + 1, 3)
    assert cls.dtype == torch.float32 and mask.dtype == torch.bool
    assert torch.equal(mask, torch.cat([g_mask, a_mask, torch.ones(B, 1, dtype=torch.bool)], 1))
    assert torch.equal(cloud[:, -1], gripper)
    assert torch.equal(cloud[0, :Ng], g_pts[0]) and torch.equal(cloud[0, Ng:-1], a_pts[0])
    expected = torch.tensor([0] * Ng + [1] * Na + [2])
    assert torch.equal(cls[0], torch.nn.functional.one_hot(expected, 3).float())
    assert (cls[~mask] == 0).all() and (cloud[~mask] == 0).all()
    assert (cls[mask].sum(-1) == 1).all()


def test_segment_capsule_test_matches_brute_force():
    g = torch.Generator().manual_seed(0)
    B, S, C = 2, 500, 4
    start = torch.rand(B, 3, generator=g)
    seg = torch.randn(B, S, 3, generator=g)
    a = start[:, None] + torch.randn(B, C, 3, generator=g) * 0.7
    b = a + torch.randn(B, C, 3, generator=g) * 0.5
    b[:, 1] = a[:, 1]  # a sphere
    b[:, 2] = a[:, 2] + 0.4 * seg[:, :1].squeeze(1)  # parallel to segment 0
    radius = torch.rand(B, C, generator=g) * 0.3 + 0.05
    active = torch.ones(B, C, dtype=torch.bool)
    active[1, 3] = False
    hit = _segment_hits_capsules(start, seg, a, b, radius, active)

    steps = torch.linspace(0, 1, 1001)
    along = start[:, None, None] + steps[:, None] * seg[:, :, None]  # (B, S, 1001, 3)
    gap = torch.stack(
        [
            point_segment_distance(along, a[:, None, None, k], b[:, None, None, k]).amin(-1)
            - radius[:, None, k]
            + torch.where(active[:, None, k], 0.0, 1e6)
            for k in range(C)
        ],
        -1,
    ).amin(-1)
    clear = gap.abs() > 1e-3  # away from the tangent cases the sampling cannot resolve
    assert clear.float().mean() > 0.95
    assert 0.05 < hit.float().mean() < 0.9
    assert torch.equal(hit[clear], (gap < 0)[clear])


def test_the_partial_arm_view_hides_the_far_side_and_what_the_garment_covers():
    """An arm capsule's points: the camera sees those facing it, none of the far side, and
    none once a sheet of cloth hangs between them and the camera."""
    sensor = PointCloudSensor(num_points=4096)
    a, b = to_world(torch.tensor([[-0.15, 0.0, 1.0]])), to_world(torch.tensor([[0.15, 0.0, 1.0]]))
    radius, on = torch.full((1, 1), 0.04), torch.ones(1, 1, dtype=torch.bool)
    body = (a[None], b[None], radius, on)
    torch.manual_seed(0)
    arm = sample_capsule_surface(a[None], b[None], radius, on, 400)
    far_sheet = sheet(2.0, 0.1, 5, dx=1.0)  # a garment out of the way
    seen = sensor.arm_visible(arm, *batch_of(far_sheet), body)[0]
    # the axis lies at depth 1.0 m: nearer points face the camera, farther ones do not
    depth = to_camera(arm[0])[:, 2]
    facing, behind = depth < 1.0 - 0.005, depth > 1.0 + 0.005
    assert seen[facing].float().mean() > 0.9 and not seen[behind].any()
    assert 0.3 < seen.float().mean() < 0.7  # about half the surface faces the camera
    cover = sheet(0.8, 0.5, 41)  # cloth between the camera and the whole arm
    through = sensor.arm_visible(arm, *batch_of(cover), body)[0]
    assert through.float().mean() < 0.02  # only where a z-buffer cell holds no cloth sample
