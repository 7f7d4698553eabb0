"""PointNet++ nets and ops: brute-force references, masking, invariance, geometry reuse."""

from __future__ import annotations

import math

import pytest
import torch

from fcvp_rl.models.nets import (
    PRESETS,
    PointNet2Encoder,
    PointNet2Seg,
    PointNetConfig,
    SALevel,
    ball_query,
    farthest_point_sample,
    gather,
    knn,
)

GARMENT, ARM = 256, 128
N = GARMENT + ARM + 1  # the env's layout: garment rows (some padding), arm rows, gripper last
GRIPPER = N - 1


def dressing_cloud(
    batch: int, real_garment: tuple[int, ...] = (256, 200), seed: int = 0
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A cloud shaped like the env's: a draped sheet, a capsule arm, the gripper point.

    Garment rows past ``real_garment[b]`` are padding (mask False, xyz and class zero).
    """
    g = torch.Generator().manual_seed(seed)
    u, v = torch.rand(batch, GARMENT, generator=g), torch.rand(batch, GARMENT, generator=g)
    sheet = torch.stack([0.3 + 0.05 * torch.sin(6 * u), 0.5 * u, 0.9 + 0.4 * v], -1)
    t, phi = torch.rand(batch, ARM, generator=g), 2 * math.pi * torch.rand(batch, ARM, generator=g)
    radius = 0.06 - 0.03 * t
    arm = torch.stack([0.25 + radius * phi.cos(), 0.7 * t, 1.2 + radius * phi.sin()], -1)
    gripper = torch.tensor([0.3, 0.55, 1.3]).expand(batch, 1, 3)
    xyz = torch.cat([sheet, arm, gripper], 1)
    labels = torch.cat([torch.zeros(GARMENT), torch.ones(ARM), torch.full((1,), 2.0)]).long()
    mask = torch.ones(batch, N, dtype=torch.bool)
    for b in range(batch):
        mask[b, real_garment[b % len(real_garment)] : GARMENT] = False
    xyz = xyz * mask[..., None]
    point_class = torch.eye(3)[labels].expand(batch, N, 3) * mask[..., None]
    return xyz, point_class, mask


@pytest.fixture(scope="module")
def cloud() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return dressing_cloud(2)


@pytest.fixture(scope="module")
def nets() -> tuple[PointNet2Encoder, PointNet2Seg]:
    torch.manual_seed(0)
    return PointNet2Encoder(3, 16), PointNet2Seg(3, 5)


def random_masked(batch: int, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    xyz = torch.rand(batch, n, 3, generator=g)
    mask = torch.rand(batch, n, generator=g) < 0.7
    mask[:, 0] = True
    return xyz, mask


# ---------------------------------------------------------------------------------------
# Ops against brute force
# ---------------------------------------------------------------------------------------


def test_gather_matches_advanced_indexing() -> None:
    points = torch.randn(3, 10, 4)
    idx = torch.randint(10, (3, 5, 2))
    expected = points[torch.arange(3)[:, None, None], idx]
    assert torch.equal(gather(points, idx), expected)
    assert torch.equal(gather(points, idx.to(torch.int16)), expected)


@pytest.mark.parametrize("m", [8, 40])  # 40 > the real points of every cloud
def test_farthest_point_sample_picks_the_farthest_each_step(m: int) -> None:
    xyz, mask = random_masked(3, 30, seed=1)
    idx, valid = farthest_point_sample(xyz, mask, m)
    assert idx.shape == valid.shape == (3, m)
    for b in range(3):
        real = mask[b].nonzero().squeeze(1).tolist()
        centroid = xyz[b, real].mean(0)
        expected = [max(real, key=lambda i: (xyz[b, i] - centroid).norm().item())]
        while len(expected) < min(m, len(real)):
            left = [i for i in real if i not in expected]
            nearest = torch.cdist(xyz[b, left], xyz[b, expected]).min(1).values
            expected.append(left[nearest.argmax().item()])
        n = len(expected)
        assert idx[b, :n].tolist() == expected
        assert valid[b, :n].all() and not valid[b, n:].any()
        assert (idx[b, n:] == expected[0]).all()  # repeats of the first pick, never padding


def test_farthest_point_sample_start() -> None:
    xyz, mask = random_masked(2, 20, seed=2)
    idx, _ = farthest_point_sample(xyz, mask, 5, start=torch.tensor([0, 0]))
    assert idx[:, 0].tolist() == [0, 0]


def test_ball_query_returns_the_nearest_within_the_radius() -> None:
    xyz, mask = random_masked(2, 60, seed=3)
    centres = torch.rand(2, 12, 3)
    radius, k = 0.3, 8
    idx, valid = ball_query(xyz, mask, centres, radius, k)
    assert idx.shape == valid.shape == (2, 12, k)
    assert gather(mask, idx).all(), "a padded point was grouped"
    d = (gather(xyz, idx) - centres[:, :, None]).norm(dim=-1)
    assert (d[valid] <= radius + 1e-6).all()
    for b in range(2):
        for c in range(12):
            dist = (xyz[b] - centres[b, c]).norm(dim=-1).masked_fill(~mask[b], math.inf)
            order = dist.argsort()
            inside = [i for i in order.tolist() if dist[i] <= radius][:k]
            assert sorted(idx[b, c, valid[b, c]].tolist()) == sorted(inside)
            assert (idx[b, c, len(inside) :] == order[0]).all()  # padded with the nearest


def test_ball_query_with_more_slots_than_points() -> None:
    xyz, mask = random_masked(1, 5, seed=4)
    idx, valid = ball_query(xyz, mask, xyz[:, :2], radius=10.0, k=9)
    assert idx.shape == (1, 2, 9)
    assert valid.sum(-1).tolist() == [[mask.sum().item()] * 2]
    assert gather(mask, idx).all()


def test_knn_matches_brute_force() -> None:
    xyz, mask = random_masked(2, 50, seed=5)
    query = torch.rand(2, 7, 3)
    idx = knn(query, xyz, mask, k=3)
    dist = torch.cdist(query, xyz).masked_fill(~mask[:, None], math.inf)
    assert torch.equal(idx, dist.topk(3, largest=False).indices)


def test_knn_with_fewer_real_points_than_k() -> None:
    xyz = torch.rand(1, 6, 3)
    mask = torch.tensor([[False, True, False, False, True, False]])
    idx = knn(torch.rand(1, 4, 3), xyz, mask, k=3)
    assert (idx[..., :2].sort(-1).values == torch.tensor([1, 4])).all()  # both real points
    assert not gather(mask, idx[..., 2]).any()  # then a padded one, not a repeat
    assert knn(torch.rand(1, 4, 3), xyz[:, :2], mask[:, :2], k=3).shape == (1, 4, 2)


# ---------------------------------------------------------------------------------------
# Nets
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["cpu", "paper"])
def test_output_shapes(preset: str) -> None:
    batch = 2 if preset == "cpu" else 1  # the paper preset is big
    xyz, cls, mask = dressing_cloud(batch)
    enc, seg = PointNet2Encoder(3, 7, preset), PointNet2Seg(3, 5, preset)
    gripper = torch.full((batch, 1), GRIPPER)
    with torch.no_grad():
        assert enc(xyz, cls, mask).shape == (batch, 7)
        assert seg(xyz, cls, mask).shape == (batch, N, 5)
        assert seg(xyz, cls, mask, query=gripper).shape == (batch, 1, 5)
        features = seg.features_at(xyz, cls, mask, query=gripper)
    assert features.shape == (batch, 1, seg.feature_dim)
    assert seg.feature_dim == PRESETS[preset].fp[-1][-1]


def test_leading_batch_dims(cloud, nets) -> None:
    enc, seg = nets
    xyz, cls, mask = (t.expand(3, *t.shape) for t in cloud)
    query = torch.full((3, 2, 1), GRIPPER)
    with torch.no_grad():
        assert enc(xyz, cls, mask).shape == (3, 2, 16)
        assert seg(xyz, cls, mask, query=query).shape == (3, 2, 1, 5)
        geometry = seg.geometry(xyz, mask)
        assert geometry.batch_size == (3, 2)
        assert torch.equal(seg(xyz, cls, mask, geometry, query), seg(xyz, cls, mask, query=query))
        one = xyz[0, 0], cls[0, 0], mask[0, 0]  # a single cloud, no batch dims
        assert enc(*one, seg.geometry(one[0], one[2])).shape == (16,)
        assert seg(*one, query=query[0, 0]).shape == (1, 5)


def test_permutation_invariance(cloud, nets) -> None:
    enc, seg = nets
    xyz, cls, mask = cloud
    perm = torch.stack(
        [torch.randperm(N, generator=torch.Generator().manual_seed(b)) for b in range(2)]
    )
    pxyz, pcls, pmask = gather(xyz, perm), gather(cls, perm), gather(mask, perm)
    gripper = (perm == GRIPPER).nonzero()[:, 1:]  # where the gripper point went, (B, 1)
    with torch.no_grad():
        torch.testing.assert_close(enc(pxyz, pcls, pmask), enc(xyz, cls, mask))
        full, pfull = seg(xyz, cls, mask), seg(pxyz, pcls, pmask)
        real = pmask.unsqueeze(-1).expand_as(pfull)
        torch.testing.assert_close(pfull[real], gather(full, perm)[real])
        at_gripper = seg(pxyz, pcls, pmask, query=gripper)
        torch.testing.assert_close(at_gripper, full[:, GRIPPER:])


def test_padding_is_ignored(cloud, nets) -> None:
    enc, seg = nets
    xyz, cls, mask = cloud
    pad = ~mask.unsqueeze(-1)
    junk_xyz = torch.where(pad, torch.randn_like(xyz) * 5, xyz)
    junk_xyz[1, -ARM - 2] = math.nan  # a padded row of the second cloud
    junk_cls = torch.where(pad, torch.randn_like(cls), cls)
    with torch.no_grad():
        assert torch.equal(enc(junk_xyz, junk_cls, mask), enc(xyz, cls, mask))
        full, junk = seg(xyz, cls, mask), seg(junk_xyz, junk_cls, mask)
        assert torch.equal(junk[mask], full[mask])
        assert junk.isfinite().all()
        # 20 more padding rows inside the garment block
        wide = [torch.cat([t[:, :100], torch.zeros_like(t[:, :20]), t[:, 100:]], 1) for t in cloud]
        torch.testing.assert_close(enc(*wide), enc(xyz, cls, mask))
        torch.testing.assert_close(seg(*wide)[wide[2]], full[mask])


def test_few_real_points(nets) -> None:
    """Fewer real points than centroids: the repeats are padding at the next level."""
    enc, seg = nets
    xyz, cls, mask = dressing_cloud(2)
    mask[:, 10:-1] = False  # 10 garment points and the gripper
    geometry = seg.geometry(xyz, mask)
    assert geometry["sa0", "mask"].sum(-1).tolist() == [11, 11]
    assert gather(mask, geometry["sa0", "centres"]).all()
    with torch.no_grad():
        assert enc(xyz, cls, mask, geometry).isfinite().all()
        assert seg(xyz, cls, mask, geometry).isfinite().all()


def test_geometry_reuse_is_exact(cloud, nets) -> None:
    enc, seg = nets
    xyz, cls, mask = cloud
    geometry = seg.geometry(xyz, mask)
    keys = {(f"sa{i}", k) for i in range(2) for k in ("centres", "mask", "neighbours")}
    assert set(geometry.keys(True, True)) == keys | {("fp0", "knn"), ("fp1", "knn")}
    assert geometry["fp0", "knn"].shape == (2, N, 3)
    gripper = torch.full((2, 1), GRIPPER)
    compact = geometry.apply(lambda t: t.to(torch.int16) if t.dtype == torch.long else t)
    with torch.no_grad():
        for g in (geometry, compact):  # the encoder reads the seg net's geometry
            assert torch.equal(enc(xyz, cls, mask, g), enc(xyz, cls, mask))
            assert torch.equal(seg(xyz, cls, mask, g), seg(xyz, cls, mask))
            assert torch.equal(seg(xyz, cls, mask, g, gripper), seg(xyz, cls, mask, query=gripper))
    # per-transition geometry, stacked as a replay buffer would, is the batched one
    single = torch.stack([seg.geometry(xyz[b], mask[b]) for b in range(2)])
    assert (single == geometry).all()


def test_query_equals_full_output(cloud, nets) -> None:
    _, seg = nets
    xyz, cls, mask = cloud
    query = torch.tensor([[GRIPPER, 0, 300], [5, GRIPPER, 260]])
    with torch.no_grad():
        full = seg(xyz, cls, mask)
        torch.testing.assert_close(seg(xyz, cls, mask, query=query), gather(full, query))


@pytest.mark.parametrize("kind", ["encoder", "seg"])
def test_training_reduces_a_regression_loss(cloud, kind: str) -> None:
    xyz, cls, mask = cloud
    torch.manual_seed(0)
    net = PointNet2Encoder(3, 4) if kind == "encoder" else PointNet2Seg(3, 4)
    kwargs = {} if kind == "encoder" else {"query": torch.full((2, 1), GRIPPER)}
    target = torch.randn(4)
    geometry = net.geometry(xyz, mask)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(8):
        loss = (net(xyz, cls, mask, geometry, **kwargs) - target).square().mean()
        opt.zero_grad()
        loss.backward()
        losses.append(loss.item())
        opt.step()
    grads = [p.grad for p in net.parameters()]
    assert all(g is not None and g.isfinite().all() and g.abs().sum() > 0 for g in grads)
    assert losses[-1] < 0.5 * losses[0]


def test_config_validation() -> None:
    level = SALevel(16, 0.1, 8, (8,))
    with pytest.raises(ValueError, match="fp levels"):
        PointNetConfig(sa=(level,), global_mlp=(8,), fp=((8,),))
    with pytest.raises(ValueError, match="at least one layer"):
        PointNetConfig(sa=(level,), global_mlp=(), fp=((8,), (8,)))
    with pytest.raises(ValueError, match="unknown preset"):
        PointNet2Encoder(3, 4, preset="gpu")
    small = PointNetConfig(sa=(level,), global_mlp=(8,), fp=((8,), (4,)))
    xyz, cls, mask = dressing_cloud(1)
    assert PointNet2Seg(3, 2, small)(xyz, cls, mask).shape == (1, N, 2)
