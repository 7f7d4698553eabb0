"""PointNet++ (Qi et al., NeurIPS 2017) in pure torch, for padded point clouds with a mask.

The nets read the dressing env's policy view: ``pointcloud (B, N, 3)`` (world frame,
metres), ``point_class (B, N, 3)`` (one-hot garment/arm/gripper) as features, and
``point_mask (B, N)``. Padded rows (mask False) never reach an output: they are never
picked by farthest point sampling, never grouped by a ball query, never interpolated
from, and their xyz and features are zeroed on entry, so even NaN there is harmless.
Outputs at padded rows are finite and meaningless.

Everything that depends only on the cloud (farthest point sampling, ball queries,
interpolation neighbours) is the *geometry* of a net: :meth:`geometry` computes it as a
TensorDict that a replay buffer can store with each transition, and ``forward(...,
geometry=td)`` then skips it; the outputs are the same as without it.

Two choices differ from the reference CUDA ops so that the nets are invariant to the
order of the points: sampling starts at the real point farthest from the cloud's
centroid (not at index 0), and a ball query keeps the ``k`` *nearest* points within the
radius (not the first ``k`` in index order). No batch normalisation: it would mix
padded rows and other clouds into the statistics, and actors run at batch 1.

Examples:
    >>> import torch
    >>> from fcvp_rl.models.nets import PointNet2Encoder, PointNet2Seg
    >>> xyz, cls = torch.rand(2, 385, 3), torch.eye(3)[torch.randint(3, (2, 385))]
    >>> mask = torch.ones(2, 385, dtype=torch.bool)
    >>> actor = PointNet2Seg(in_features=3, out_features=12)
    >>> critic = PointNet2Encoder(in_features=3, out_features=64)
    >>> geometry = actor.geometry(xyz, mask)  # both nets read it: same preset, same SA levels
    >>> actor(xyz, cls, mask, geometry=geometry, query=torch.full((2, 1), 384)).shape
    torch.Size([2, 1, 12])
    >>> critic(xyz, cls, mask, geometry=geometry).shape
    torch.Size([2, 64])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torch import Tensor, nn

__all__ = [
    "PRESETS",
    "FeaturePropagation",
    "GlobalSetAbstraction",
    "PointNet2Encoder",
    "PointNet2Seg",
    "PointNetConfig",
    "SALevel",
    "SetAbstraction",
    "ball_query",
    "compact",
    "farthest_point_sample",
    "gather",
    "knn",
]

# Keeps inverse-distance weights finite when a query point is one of its neighbours.
_EPS = 1e-10


# ---------------------------------------------------------------------------------------
# Ops
# ---------------------------------------------------------------------------------------


def gather(points: Tensor, idx: Tensor) -> Tensor:
    """Rows of ``points`` at per-cloud indices, as one flat ``index_select``.

    Args:
        points: ``(B, N, *C)`` values.
        idx: ``(B, *I)`` indices into the ``N`` rows of the same cloud, any integer dtype
            (a replay buffer may store geometry as int16).

    Returns:
        ``(B, *I, *C)``: ``out[b, i...] = points[b, idx[b, i...]]``.

    Examples:
        >>> points = torch.arange(12.0).reshape(2, 3, 2)
        >>> gather(points, torch.tensor([[2, 0], [1, 1]]))
        tensor([[[4., 5.],
                 [0., 1.]],
        <BLANKLINE>
                [[8., 9.],
                 [8., 9.]]])
    """
    B, N = points.shape[:2]
    offset = torch.arange(B, device=idx.device).mul_(N).view(B, *(1,) * (idx.dim() - 1))
    flat = (idx.long() + offset).reshape(-1)
    out = points.reshape(B * N, *points.shape[2:]).index_select(0, flat)
    return out.reshape(*idx.shape, *points.shape[2:])


def compact(geometry: TensorDict) -> TensorDict:
    """A :meth:`PointNet2Encoder.geometry` with its indices as int16 (every preset's
    fit), the masks as they are: a quarter of the memory, for storing it per transition."""
    return geometry.apply(lambda x: x if x.dtype == torch.bool else x.to(torch.int16))


def _distance(a: Tensor, b: Tensor) -> Tensor:
    """``(B, M, N)`` distances, computed from coordinate differences (``cdist`` without
    its ``|a|^2 - 2 a.b + |b|^2`` matmul path): exact at small distances, and each entry
    is computed alone, so reordering the points reorders the result bit for bit."""
    return torch.cdist(a, b, compute_mode="donot_use_mm_for_euclid_dist")


def farthest_point_sample(
    xyz: Tensor, mask: Tensor, m: int, start: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """Farthest point sampling over the real points of each cloud.

    Each pick is the real, not yet picked point farthest from all previous picks. A cloud
    with fewer than ``m`` real points gets all of them, then repeats of its first pick,
    flagged invalid, so the next level treats them as padding.

    Args:
        xyz: ``(B, N, 3)`` points.
        mask: ``(B, N)`` bool, True for real points.
        m: number of picks.
        start: ``(B,)`` index of the first pick. Default: the real point farthest from
            the centroid of the real points, which does not depend on point order.

    Returns:
        ``idx (B, m)`` long indices into ``N``, never of a padded point (unless a cloud
        has none), and ``valid (B, m)`` bool, False for the repeats.

    Examples:
        >>> xyz = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0.4, 0, 0], [9, 9, 9]]])
        >>> mask = torch.tensor([[True, True, True, False]])
        >>> farthest_point_sample(xyz, mask, 4)
        (tensor([[1, 0, 2, 1]]), tensor([[ True,  True,  True, False]]))
    """
    B, N, _ = xyz.shape
    if start is None:
        w = mask.unsqueeze(-1).to(xyz.dtype)
        centroid = (xyz * w).sum(1, keepdim=True) / w.sum(1, keepdim=True).clamp_min(1)
        start = (xyz - centroid).square().sum(-1).masked_fill(~mask, -1).argmax(1)
    rows = torch.arange(B, device=xyz.device)
    planes = xyz.permute(2, 0, 1).contiguous()  # (3, B, N): 3x faster steps than (B, N, 3)
    # Squared distance to the nearest pick so far; -1 marks padded and picked points,
    # which the max then never returns while a real point is left.
    dist = torch.full((B, N), math.inf, dtype=xyz.dtype, device=xyz.device)
    dist.masked_fill_(~mask, -1)
    picks, best = [start], [mask[rows, start]]
    current = start
    for _ in range(m - 1):
        dist[rows, current] = -1
        step = (planes - planes[:, rows, current, None]).square_().sum(0)
        torch.minimum(dist, step, out=dist)
        value, current = dist.max(1)
        picks.append(current)
        best.append(value >= 0)
    idx, valid = torch.stack(picks, 1), torch.stack(best, 1)
    return torch.where(valid, idx, idx[:, :1]), valid


def ball_query(
    xyz: Tensor, mask: Tensor, centres: Tensor, radius: float, k: int
) -> tuple[Tensor, Tensor]:
    """The ``k`` nearest real points within ``radius`` of each centre.

    Slots beyond the points found hold the nearest real point (the centre itself when it
    is a point of the cloud), so a max-pool over all ``k`` slots is the max-pool over the
    neighbours found.

    Args:
        xyz: ``(B, N, 3)`` points.
        mask: ``(B, N)`` bool, True for real points.
        centres: ``(B, M, 3)`` ball centres.
        radius: ball radius, same unit as ``xyz``.
        k: neighbours per centre.

    Returns:
        ``idx (B, M, k)`` long indices into ``N``, nearest first, never of a padded point
        (unless a cloud has none), and ``valid (B, M, k)`` bool, True where the point is
        within ``radius``.

    Examples:
        >>> xyz = torch.tensor([[[0.0, 0, 0], [0.1, 0, 0], [0.05, 0, 0], [0.02, 0, 0]]])
        >>> mask = torch.tensor([[True, True, True, False]])
        >>> ball_query(xyz, mask, xyz[:, :1], radius=0.06, k=3)
        (tensor([[[0, 2, 0]]]), tensor([[[ True,  True, False]]]))
    """
    N = xyz.shape[1]
    d = _distance(centres, xyz).masked_fill_(~mask[:, None], math.inf)
    d, idx = d.topk(min(k, N), dim=-1, largest=False, sorted=True)
    valid = d <= radius
    if k > N:
        valid = torch.cat([valid, valid.new_zeros(*valid.shape[:-1], k - N)], -1)
        idx = torch.cat([idx, idx[..., :1].expand(*idx.shape[:-1], k - N)], -1)
    return torch.where(valid, idx, idx[..., :1]), valid


def knn(query: Tensor, xyz: Tensor, mask: Tensor, k: int) -> Tensor:
    """Indices of the ``k`` nearest real points of each query point, nearest first.

    ``k`` successive minima, for the small ``k`` of interpolation: twice as fast as
    ``topk`` for ``k = 3``.

    Args:
        query: ``(B, Q, 3)`` query points.
        xyz: ``(B, N, 3)`` points.
        mask: ``(B, N)`` bool, True for real points.
        k: neighbours per query.

    Returns:
        ``(B, Q, min(k, N))`` long indices into ``N``, distinct. Where a cloud has fewer
        than ``k`` real points the last slots hold padded ones; interpolation gives them
        zero weight.

    Examples:
        >>> xyz = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0.2, 0, 0]]])
        >>> knn(torch.tensor([[[0.9, 0, 0]]]), xyz, torch.tensor([[True, True, False]]), k=2)
        tensor([[[1, 0]]])
    """
    # padded points rank after every real point and before any taken point (inf), so the
    # k picks are distinct
    d = _distance(query, xyz).masked_fill_(~mask[:, None], torch.finfo(xyz.dtype).max)
    nearest = []
    for _ in range(min(k, xyz.shape[1])):
        idx = d.argmin(-1, keepdim=True)
        d.scatter_(-1, idx, math.inf)
        nearest.append(idx)
    return torch.cat(nearest, -1)


# ---------------------------------------------------------------------------------------
# Layers
# ---------------------------------------------------------------------------------------


def _mlp(in_features: int, widths: tuple[int, ...]) -> nn.Sequential:
    """Linear layers with ReLUs between them, none after the last (callers apply it after
    the max-pool: ``max(relu(x)) = relu(max(x))``, on k times fewer values).

    The ReLUs work in place (a Linear's backward needs its input, not its output); run it
    on 2-D input (:func:`_per_row`), where a Linear's output is not a view.
    """
    layers: list[nn.Module] = []
    for width in widths:
        layers += [nn.Linear(in_features, width), nn.ReLU(inplace=True)]
        in_features = width
    return nn.Sequential(*layers[:-1])


def _after_first(widths: tuple[int, ...]) -> nn.Module:
    """The layers after a first Linear that callers split off (see SetAbstraction)."""
    return nn.Sequential(nn.ReLU(), *_mlp(widths[0], widths[1:])) if widths[1:] else nn.Identity()


def _per_row(mlp: nn.Module, x: Tensor) -> Tensor:
    """``mlp`` on the rows of ``x``, flattened to 2-D: a Linear's output on N-D input is a
    view, and an in-place op on a view costs autograd copies of the whole tensor."""
    return mlp(x.reshape(-1, x.shape[-1])).reshape(*x.shape[:-1], -1)


class SetAbstraction(nn.Module):
    """Group the neighbours of each centroid, run a shared MLP, max-pool (one SA level).

    The grouped input of a neighbour ``j`` of centroid ``c`` is ``[(x_j - x_c) / r, f_j]``
    (relative xyz in radius units, so every level sees inputs of order 1). The first
    layer is linear, so it is applied per point before grouping and the centroid's share
    subtracted after: ``W [(x_j - x_c) / r, f_j] = W [x_j / r, f_j] - W_xyz x_c / r``;
    this runs it on ``N`` rows instead of ``M * k``.

    Args:
        in_features: feature width ``C`` of the input points.
        radius: ball radius ``r``, metres.
        widths: shared MLP widths; the output width is ``widths[-1]``.

    Examples:
        >>> sa = SetAbstraction(in_features=3, radius=0.1, widths=(8, 16))
        >>> xyz, mask = torch.rand(2, 50, 3), torch.ones(2, 50, dtype=torch.bool)
        >>> centres, _ = farthest_point_sample(xyz, mask, 10)
        >>> neighbours, _ = ball_query(xyz, mask, gather(xyz, centres), 0.1, k=4)
        >>> sa(xyz, torch.rand(2, 50, 3), centres, neighbours).shape
        torch.Size([2, 10, 16])
    """

    def __init__(self, in_features: int, radius: float, widths: tuple[int, ...]) -> None:
        super().__init__()
        self.radius = radius
        self.first = nn.Linear(3 + in_features, widths[0])
        self.rest = _after_first(widths)

    def forward(self, xyz: Tensor, features: Tensor, centres: Tensor, neighbours: Tensor) -> Tensor:
        """Features of the centroids.

        Args:
            xyz: ``(B, N, 3)`` input points.
            features: ``(B, N, C)`` their features.
            centres: ``(B, M)`` centroid indices into ``N``.
            neighbours: ``(B, M, k)`` neighbour indices into ``N`` (from :func:`ball_query`).

        Returns:
            ``(B, M, widths[-1])``.
        """
        scaled = xyz / self.radius
        per_point = self.first(torch.cat([scaled, features], -1))
        shift = gather(scaled, centres) @ self.first.weight[:, :3].T
        grouped = gather(per_point, neighbours) - shift.unsqueeze(2)
        return _per_row(self.rest, grouped).max(2).values.relu_()


class GlobalSetAbstraction(nn.Module):
    """Group all: a shared MLP over ``[f_i, x_i]`` of every real point, max-pooled.

    Absolute xyz enters here (as in PyG's PointNet++), which is where the net learns
    where things are; the SA levels before only see relative xyz.

    Args:
        in_features: feature width of the input points.
        widths: MLP widths; the output width is ``widths[-1]``.

    Examples:
        >>> gsa = GlobalSetAbstraction(in_features=4, widths=(8, 16))
        >>> mask = torch.tensor([[True, False, True]])
        >>> gsa(torch.rand(1, 3, 3), torch.rand(1, 3, 4), mask).shape
        torch.Size([1, 16])
    """

    def __init__(self, in_features: int, widths: tuple[int, ...]) -> None:
        super().__init__()
        self.mlp = _mlp(in_features + 3, widths)

    def forward(self, xyz: Tensor, features: Tensor, mask: Tensor) -> Tensor:
        """One feature per cloud.

        Args:
            xyz: ``(B, N, 3)`` points.
            features: ``(B, N, C)`` their features.
            mask: ``(B, N)`` bool, True for real points.

        Returns:
            ``(B, widths[-1])``; zero for a cloud without real points.
        """
        h = _per_row(self.mlp, torch.cat([features, xyz], -1))
        return h.masked_fill(~mask.unsqueeze(-1), -math.inf).max(1).values.relu_()


class FeaturePropagation(nn.Module):
    """Interpolate coarse features onto finer points, concatenate skip features, MLP.

    Interpolation is inverse squared distance over the ``k`` nearest real coarse points
    (as in Qi et al. and PyG's ``knn_interpolate``). The first layer is linear, so it runs
    on the coarse points before interpolating. With ``knn=None`` the coarse level is one
    global feature per cloud, broadcast to every fine point.

    Args:
        coarse_features: feature width of the coarse points.
        skip_features: feature width of the fine points (the skip connection).
        widths: MLP widths; the output width is ``widths[-1]``.

    Examples:
        >>> fp = FeaturePropagation(coarse_features=8, skip_features=3, widths=(16,))
        >>> coarse_xyz, fine_xyz = torch.rand(2, 5, 3), torch.rand(2, 20, 3)
        >>> coarse_mask = torch.ones(2, 5, dtype=torch.bool)
        >>> neighbours = knn(fine_xyz, coarse_xyz, coarse_mask, k=3)
        >>> fp(torch.rand(2, 5, 8), torch.rand(2, 20, 3), coarse_xyz, coarse_mask,
        ...    fine_xyz, neighbours).shape
        torch.Size([2, 20, 16])
        >>> fp(torch.rand(2, 8), torch.rand(2, 20, 3)).shape  # from a global feature
        torch.Size([2, 20, 16])
    """

    def __init__(self, coarse_features: int, skip_features: int, widths: tuple[int, ...]) -> None:
        super().__init__()
        self.coarse = nn.Linear(coarse_features, widths[0])
        self.skip = nn.Linear(skip_features, widths[0], bias=False)
        self.rest = _after_first(widths)

    def forward(
        self,
        coarse: Tensor,
        skip: Tensor,
        coarse_xyz: Tensor | None = None,
        coarse_mask: Tensor | None = None,
        fine_xyz: Tensor | None = None,
        knn: Tensor | None = None,
    ) -> Tensor:
        """Features of the fine points.

        Args:
            coarse: ``(B, M, Cc)`` coarse features, or ``(B, Cc)`` one global feature.
            skip: ``(B, Q, Cs)`` features of the fine points.
            coarse_xyz: ``(B, M, 3)`` coarse points (not needed for a global feature).
            coarse_mask: ``(B, M)`` bool, True for real coarse points.
            fine_xyz: ``(B, Q, 3)`` fine points.
            knn: ``(B, Q, k)`` indices of their nearest coarse points (:func:`knn`).

        Returns:
            ``(B, Q, widths[-1])``.
        """
        projected = self.coarse(coarse)
        if knn is None:
            interpolated = projected.unsqueeze(1)
        else:
            d2 = (gather(coarse_xyz, knn) - fine_xyz.unsqueeze(2)).square().sum(-1)
            w = gather(coarse_mask, knn) / (d2 + _EPS)
            w = w / w.sum(-1, keepdim=True).clamp_min(_EPS)
            interpolated = (gather(projected, knn) * w.unsqueeze(-1)).sum(2)
        return _per_row(self.rest, interpolated + self.skip(skip)).relu()


# ---------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SALevel:
    """One set abstraction level.

    Args:
        centroids: farthest point samples taken from the level's input points.
        radius: ball query radius, metres.
        k: neighbours per centroid (the nearest within ``radius``).
        mlp: shared MLP widths.
    """

    centroids: int
    radius: float
    k: int
    mlp: tuple[int, ...]


@dataclass(frozen=True)
class PointNetConfig:
    """Widths and sampling of a PointNet++ (see :data:`PRESETS`).

    Args:
        sa: set abstraction levels, fine to coarse.
        global_mlp: widths of the group-all level.
        fp: feature propagation widths, coarse to fine, one entry per SA level plus one:
            ``fp[0]`` brings the global feature onto the last SA level's centroids,
            ``fp[-1]`` brings features onto the input points (segmentation net only).
        interpolation_k: coarse neighbours per interpolated point.

    Examples:
        >>> PRESETS["cpu"].sa[0].centroids, PRESETS["paper"].global_mlp
        (128, (256, 512, 1024))
    """

    sa: tuple[SALevel, ...]
    global_mlp: tuple[int, ...]
    fp: tuple[tuple[int, ...], ...]
    interpolation_k: int = 3

    def __post_init__(self) -> None:
        if not self.sa:
            raise ValueError("need at least one sa level")
        if len(self.fp) != len(self.sa) + 1:
            raise ValueError(f"need {len(self.sa) + 1} fp levels for {len(self.sa)} sa levels")
        widths = [level.mlp for level in self.sa] + [self.global_mlp, *self.fp]
        if not all(widths):
            raise ValueError("every MLP needs at least one layer")


# Radii, from the env's reset clouds (16 envs, 263-385 real points, a ~0.3 x 1 x 0.5 m
# box; cloth and arm points ~2 cm apart, limb radii 3-6 cm). A radius is at least the
# covering radius of its level's centroids (the farthest any point lies from its nearest
# centroid), so every point falls in some ball, and about 1.5x the centroid spacing, so
# balls overlap. cpu: 128 centroids lie 3.9 cm apart (covering radius <= 3.8 cm); r = 6
# cm, about a limb's cross-section, holds a median 13 points (p90 25), so k = 16 rarely
# truncates. 32 centroids lie 8.7 cm apart (covering <= 8.7 cm); r = 15 cm, a wrist-to-
# elbow scale, holds a median 23 of the 128 (the nearest 16 are kept). paper: the ratios
# 0.5 and 0.25 (PyG's example, as used by Wang et al. 2023) give 192 and 48 centroids
# here, 3.0 and 7.1 cm apart (covering <= 2.8 and 7.1 cm), so the prior work's r = 5 and
# 10 cm fit this scale as they are; k = 64 is theirs (balls hold a median 9 and 17; the
# extra slots repeat the nearest point).
PRESETS: dict[str, PointNetConfig] = {
    "cpu": PointNetConfig(
        sa=(SALevel(128, 0.06, 16, (32, 32, 64)), SALevel(32, 0.15, 16, (64, 64, 128))),
        global_mlp=(128, 256),
        fp=((128,), (64,), (64, 64)),
    ),
    "paper": PointNetConfig(
        sa=(SALevel(192, 0.05, 64, (64, 64, 128)), SALevel(48, 0.10, 64, (128, 128, 256))),
        global_mlp=(256, 512, 1024),
        fp=((256, 256), (256, 128), (128, 128, 128)),
    ),
}


def _config(preset: str | PointNetConfig) -> PointNetConfig:
    if isinstance(preset, PointNetConfig):
        return preset
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}")
    return PRESETS[preset]


# ---------------------------------------------------------------------------------------
# Nets
# ---------------------------------------------------------------------------------------


def _flatten(
    xyz: Tensor, mask: Tensor, features: Tensor | None = None
) -> tuple[Tensor, Tensor, Tensor | None, torch.Size]:
    """One batch dim; padded rows zeroed so nothing in them (not even NaN) propagates."""
    batch, N = mask.shape[:-1], mask.shape[-1]
    mask = mask.reshape(-1, N)
    pad = ~mask.unsqueeze(-1)
    xyz = xyz.reshape(-1, N, 3).masked_fill(pad, 0)
    if features is not None:
        features = features.reshape(-1, N, features.shape[-1]).masked_fill(pad, 0)
    return xyz, mask, features, batch


class _PointNet2(nn.Module):
    """The set abstraction levels and the geometry shared by the encoder and the seg net."""

    def __init__(self, in_features: int, preset: str | PointNetConfig) -> None:
        super().__init__()
        self.config = _config(preset)
        self.in_features = in_features
        self.sa = nn.ModuleList()
        widths = [in_features]
        for level in self.config.sa:
            self.sa.append(SetAbstraction(widths[-1], level.radius, level.mlp))
            widths.append(level.mlp[-1])
        self.global_sa = GlobalSetAbstraction(widths[-1], self.config.global_mlp)
        self._level_widths = widths

    def geometry(self, xyz: Tensor, mask: Tensor) -> TensorDict:
        """Sampling and neighbour indices of every level; they depend only on the cloud.

        Keys, for SA level ``i`` (its input is level ``i``: the cloud for ``i = 0``,
        level ``i - 1``'s centroids after), ``M`` centroids and ``k`` neighbours:
        ``("sa<i>", "centres") (*B, M)`` long indices into level ``i``,
        ``("sa<i>", "mask") (*B, M)`` bool (False for repeats, when a cloud has fewer
        real points than ``M``), ``("sa<i>", "neighbours") (*B, M, k)`` long indices into
        level ``i``. The segmentation net adds ``("fp<i>", "knn") (*B, N_i, 3)``: the
        nearest level ``i + 1`` centroids of each level ``i`` point.

        Indices may be stored in any integer dtype (int16 fits every preset); extra keys
        are ignored, so an encoder reads a segmentation net's geometry of the same preset.

        Args:
            xyz: ``(*B, N, 3)`` points.
            mask: ``(*B, N)`` bool, True for real points.

        Returns:
            A TensorDict with batch size ``*B``.
        """
        flat_xyz, flat_mask, _, batch = _flatten(xyz, mask)
        return self._geometry(flat_xyz, flat_mask).reshape(batch)

    def _geometry(self, xyz: Tensor, mask: Tensor, query: Tensor | None = None) -> TensorDict:
        """:meth:`geometry` of flat ``(B, N, 3)`` clouds; ``query`` is the seg net's."""
        geometry = TensorDict(batch_size=mask.shape[:1], device=mask.device)
        for i, level in enumerate(self.config.sa):
            centres, centre_mask = farthest_point_sample(xyz, mask, level.centroids)
            centre_xyz = gather(xyz, centres)
            neighbours, _ = ball_query(xyz, mask, centre_xyz, level.radius, level.k)
            geometry[f"sa{i}"] = {"centres": centres, "mask": centre_mask, "neighbours": neighbours}
            xyz, mask = centre_xyz, centre_mask
        return geometry

    def _levels(
        self, xyz: Tensor, features: Tensor, mask: Tensor, geometry: TensorDict
    ) -> tuple[list[tuple[Tensor, Tensor, Tensor]], Tensor]:
        """``(xyz, features, mask)`` of every level, input first, and the global feature."""
        levels = [(xyz, features, mask)]
        for i, sa in enumerate(self.sa):
            centres = geometry[f"sa{i}", "centres"]
            features = sa(xyz, features, centres, geometry[f"sa{i}", "neighbours"])
            xyz, mask = gather(xyz, centres), geometry[f"sa{i}", "mask"]
            levels.append((xyz, features, mask))
        return levels, self.global_sa(xyz, features, mask)


class PointNet2Encoder(_PointNet2):
    """PointNet++ classification-style encoder: one latent per cloud (critics, force model).

    Args:
        in_features: per-point feature width (3 for the env's one-hot ``point_class``).
        out_features: latent width.
        preset: a :data:`PRESETS` name or a :class:`PointNetConfig`; ``fp`` is unused.

    Examples:
        >>> enc = PointNet2Encoder(in_features=3, out_features=32)
        >>> xyz, cls = torch.rand(4, 100, 3), torch.rand(4, 100, 3)
        >>> mask = torch.rand(4, 100) < 0.8
        >>> enc(xyz, cls, mask).shape
        torch.Size([4, 32])
        >>> geometry = enc.geometry(xyz, mask)
        >>> sorted(geometry.keys()), sorted(geometry["sa0"].keys())
        (['sa0', 'sa1'], ['centres', 'mask', 'neighbours'])
        >>> geometry["sa0", "neighbours"].shape  # 128 centroids, 16 neighbours each
        torch.Size([4, 128, 16])
        >>> torch.equal(enc(xyz, cls, mask, geometry=geometry), enc(xyz, cls, mask))
        True
    """

    def __init__(
        self, in_features: int, out_features: int, preset: str | PointNetConfig = "cpu"
    ) -> None:
        super().__init__(in_features, preset)
        self.head = nn.Linear(self.config.global_mlp[-1], out_features)

    def forward(
        self, xyz: Tensor, features: Tensor, mask: Tensor, geometry: TensorDict | None = None
    ) -> Tensor:
        """Latent of each cloud.

        Args:
            xyz: ``(*B, N, 3)`` points, metres.
            features: ``(*B, N, in_features)`` per-point features.
            mask: ``(*B, N)`` bool, True for real points.
            geometry: :meth:`geometry` of these clouds, or None to compute it.

        Returns:
            ``(*B, out_features)``.
        """
        xyz, mask, features, batch = _flatten(xyz, mask, features)
        geometry = self._geometry(xyz, mask) if geometry is None else geometry.reshape(-1)
        _, latent = self._levels(xyz, features, mask, geometry)
        return self.head(latent).reshape(*batch, -1)


class PointNet2Seg(_PointNet2):
    """PointNet++ segmentation net: an output per point, or only at query points.

    The vision actor reads its action at the gripper point: with ``query`` the finest
    feature propagation runs only at the query points.

    Args:
        in_features: per-point feature width (3 for the env's one-hot ``point_class``).
        out_features: output width per point.
        preset: a :data:`PRESETS` name or a :class:`PointNetConfig`.

    Examples:
        >>> seg = PointNet2Seg(in_features=3, out_features=6)
        >>> xyz, cls = torch.rand(2, 100, 3), torch.rand(2, 100, 3)
        >>> mask = torch.ones(2, 100, dtype=torch.bool)
        >>> seg(xyz, cls, mask).shape
        torch.Size([2, 100, 6])
        >>> gripper = torch.full((2, 1), 99)
        >>> out = seg(xyz, cls, mask, query=gripper)
        >>> out.shape, seg.features_at(xyz, cls, mask, query=gripper).shape
        (torch.Size([2, 1, 6]), torch.Size([2, 1, 64]))
        >>> torch.allclose(out, seg(xyz, cls, mask)[:, 99:], atol=1e-6)
        True
        >>> seg.geometry(xyz, mask)["fp0", "knn"].shape
        torch.Size([2, 100, 3])
    """

    def __init__(
        self, in_features: int, out_features: int, preset: str | PointNetConfig = "cpu"
    ) -> None:
        super().__init__(in_features, preset)
        # the input points' skip is [xyz, features]: absolute xyz there (as in Qi et al.'s
        # part segmentation) lets a point's output relate its own position to the global
        # feature's, e.g. where the arm is relative to the gripper
        widths, coarse = self._level_widths.copy(), self.config.global_mlp[-1]
        widths[0] += 3
        self.fp = nn.ModuleList()
        for skip, fp_widths in zip(reversed(widths), self.config.fp, strict=True):
            self.fp.append(FeaturePropagation(coarse, skip, fp_widths))
            coarse = fp_widths[-1]
        self.feature_dim = coarse
        self.head = nn.Linear(coarse, out_features)

    def _geometry(self, xyz: Tensor, mask: Tensor, query: Tensor | None = None) -> TensorDict:
        """Adds the interpolation neighbours; with ``query``, those of the input points
        only at the query points (what forward needs when it computes the geometry)."""
        geometry = super()._geometry(xyz, mask)
        level_xyz, level_mask = [xyz], [mask]
        for i in range(len(self.sa)):
            level_xyz.append(gather(level_xyz[-1], geometry[f"sa{i}", "centres"]))
            level_mask.append(geometry[f"sa{i}", "mask"])
        k = self.config.interpolation_k
        for i in range(len(self.sa)):
            fine = level_xyz[i] if i or query is None else gather(xyz, query)
            geometry[f"fp{i}", "knn"] = knn(fine, level_xyz[i + 1], level_mask[i + 1], k)
        return geometry

    def features_at(
        self,
        xyz: Tensor,
        features: Tensor,
        mask: Tensor,
        geometry: TensorDict | None = None,
        query: Tensor | None = None,
    ) -> Tensor:
        """Per-point features before the output layer (what a frozen-encoder mode stores).

        Args:
            xyz: ``(*B, N, 3)`` points, metres.
            features: ``(*B, N, in_features)`` per-point features.
            mask: ``(*B, N)`` bool, True for real points.
            geometry: :meth:`geometry` of these clouds, or None to compute it.
            query: ``(*B, Q)`` long indices of the points to read, or None for all.

        Returns:
            ``(*B, N, feature_dim)``, or ``(*B, Q, feature_dim)`` with ``query``.
        """
        xyz, mask, features, batch = _flatten(xyz, mask, features)
        if query is not None:
            query = query.reshape(xyz.shape[0], -1)
        if geometry is None:
            geometry = self._geometry(xyz, mask, query)
            finest_knn = geometry["fp0", "knn"]
        else:
            geometry = geometry.reshape(-1)
            finest_knn = geometry["fp0", "knn"]
            if query is not None:
                finest_knn = gather(finest_knn, query)
        levels, h = self._levels(xyz, features, mask, geometry)
        for j, fp in enumerate(self.fp):
            i = len(self.sa) - j  # the level this FP brings features onto
            fine_xyz, skip, _ = levels[i]
            if j == 0:
                h = fp(h, skip)
                continue
            coarse_xyz, _, coarse_mask = levels[i + 1]
            neighbours = geometry[f"fp{i}", "knn"] if i else finest_knn
            if i == 0:
                if query is not None:
                    fine_xyz, skip = gather(fine_xyz, query), gather(skip, query)
                skip = torch.cat([fine_xyz, skip], -1)
            h = fp(h, skip, coarse_xyz, coarse_mask, fine_xyz, neighbours)
        return h.reshape(*batch, *h.shape[1:])

    def forward(
        self,
        xyz: Tensor,
        features: Tensor,
        mask: Tensor,
        geometry: TensorDict | None = None,
        query: Tensor | None = None,
    ) -> Tensor:
        """Outputs per point, or at the query points.

        Args:
            xyz: ``(*B, N, 3)`` points, metres.
            features: ``(*B, N, in_features)`` per-point features.
            mask: ``(*B, N)`` bool, True for real points.
            geometry: :meth:`geometry` of these clouds, or None to compute it.
            query: ``(*B, Q)`` long indices of the points to read (the gripper point is
                the env's last, ``N - 1``), or None for all.

        Returns:
            ``(*B, N, out_features)``, or ``(*B, Q, out_features)`` with ``query``.
        """
        return self.head(self.features_at(xyz, features, mask, geometry, query))
