"""Batched, pure-torch depth-camera point cloud sensor (stands in for a RealSense D435i).

The garment cloud is what a fixed depth camera sees of the cloth: surface samples
(particles plus fixed barycentric points per triangle) projected through a pinhole,
occluded by the body capsules (analytic segment-capsule test) and by the cloth itself
(a coarse z-buffer), optionally noised, voxel-downsampled, then resampled to a fixed
count with a mask. The arm cloud is sampled once from the capsule surfaces, and
:func:`assemble_cloud` builds the observation keys of docs/keys.md.

Everything is batched over ``B`` envs and runs on any torch device; world frame z up,
metres. Randomness (depth noise, dropout, the subset kept when an env has more voxels
than ``num_points``) comes from the ``generator`` argument, or from torch's global RNG
when it is ``None``; with the default zero noise and dropout, an env whose voxel count
fits ``num_points`` gets a cloud that does not depend on the RNG at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

# Packs (env, ix, iy, iz) into one int64 key: 16 bits per voxel coordinate (+-655 m at
# 2 cm voxels) and 15 bits for the env index.
_KEY_BITS = 16
_KEY_OFFSET = 1 << (_KEY_BITS - 1)
_KEY_MAX_ENVS = 1 << 15
_EPS = 1e-9


@dataclass(frozen=True)
class CameraConfig:
    """Pose, intrinsics and noise of the depth camera.

    The default pose looks at the right arm of a person standing at the origin facing
    +y (their right is +x): the camera stands 1.2 m away, front-right, at shoulder
    height, aimed at the arm region around ``(0.25, 0.3, 1.2)``.

    Args:
        position: camera centre, world frame, metres.
        look_at: point on the optical axis, world frame.
        width: image width, pixels (D435i depth stream: 848).
        height: image height, pixels (480).
        fov_deg: horizontal and vertical field of view, degrees (D435i depth: 87 x 58).
        near: closest depth returned, metres.
        far: farthest depth returned, metres.
        depth_noise: std of the depth noise at 1 m, metres; it grows with ``z^2`` as for
            a stereo camera.
        dropout: probability that a visible point is lost.
        occlusion_pixel: side of a z-buffer cell, pixels. Coarse, because the cloth is
            seen as sparse surface samples: a fine buffer would let the back layer show
            through the gaps between front samples.
        occlusion_depth: a sample is visible if its depth is within this of the nearest
            sample of its z-buffer cell, metres; covers the depth spread of one tilted
            layer within a cell and stays below the gap between two layers of a sleeve.
        occluder_margin: the camera ray is tested against the capsules only up to this
            depth before the point, metres, so cloth lying on the arm is not hidden by
            the arm it lies on.

    Examples:
        >>> cam = CameraConfig()
        >>> fx, fy, cx, cy = cam.intrinsics
        >>> round(fx, 1), round(fy, 1), cx, cy
        (446.8, 433.0, 424.0, 240.0)
        >>> cam.rotation.shape
        torch.Size([3, 3])
    """

    position: tuple[float, float, float] = (0.9, 1.3, 1.35)
    look_at: tuple[float, float, float] = (0.25, 0.3, 1.2)
    width: int = 848
    height: int = 480
    fov_deg: tuple[float, float] = (87.0, 58.0)
    near: float = 0.2
    far: float = 3.0
    depth_noise: float = 0.0
    dropout: float = 0.0
    occlusion_pixel: int = 8
    occlusion_depth: float = 0.03
    occluder_margin: float = 0.01

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """Pinhole ``(fx, fy, cx, cy)`` in pixels, from the image size and field of view."""
        fx = self.width / 2 / math.tan(math.radians(self.fov_deg[0]) / 2)
        fy = self.height / 2 / math.tan(math.radians(self.fov_deg[1]) / 2)
        return fx, fy, self.width / 2, self.height / 2

    @property
    def rotation(self) -> Tensor:
        """``(3, 3)`` float32 camera-from-world rotation; rows are the camera axes in world.

        OpenCV convention: x right, y down in the image, z along the optical axis. "Up" is
        world +z, so the image is level (the camera must not look straight up or down).
        """
        eye = torch.tensor(self.position, dtype=torch.float64)
        forward = torch.tensor(self.look_at, dtype=torch.float64) - eye
        forward = forward / forward.norm()
        right = torch.linalg.cross(forward, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
        if right.norm() < 1e-6:
            raise ValueError("CameraConfig: the camera must not look along the world z axis")
        right = right / right.norm()
        down = torch.linalg.cross(forward, right)
        return torch.stack([right, down, forward]).float()


def _triangle_barycentrics(k: int) -> Tensor:
    """``(k, 3)`` fixed barycentric coordinates spread over a triangle.

    A golden-ratio lattice on the unit square, stratified along u, mapped onto the
    triangle by the area-preserving square-to-triangle map.
    """
    i = torch.arange(k, dtype=torch.float64)
    u = (i + 0.5) / max(k, 1)
    v = torch.frac(0.5 + i * (math.sqrt(5.0) - 1.0) / 2.0)
    su = u.sqrt()
    return torch.stack([1.0 - su, su * (1.0 - v), su * v], -1).float()


def _segment_hits_capsules(
    start: Tensor, seg: Tensor, a: Tensor, b: Tensor, radius: Tensor, active: Tensor
) -> Tensor:
    """Whether each segment ``start -> start + seg`` touches any active capsule of its env.

    Closest points between two segments (Ericson, Real-Time Collision Detection 5.1.9):
    s from the two lines, t optimal for s, clamped, then s optimal for t, clamped. This
    also covers parallel segments and spheres (``a == b``, where any t works) without
    branches. Everything per (env, capsule, segment) is a scalar built from two dot
    products, laid out ``(B, C, S)`` so that broadcasts run along contiguous memory.

    Args:
        start: ``(B, 3)`` common start point (the camera centre).
        seg: ``(B, S, 3)`` segment vectors.
        a: ``(B, C, 3)`` capsule axis start.
        b: ``(B, C, 3)`` capsule axis end.
        radius: ``(B, C)``.
        active: ``(B, C)`` bool.

    Returns:
        ``(B, S)`` bool.
    """
    C = a.shape[1]
    d2 = b - a
    r = start[:, None] - a
    e = (d2 * d2).sum(-1, keepdim=True)  # (B, C, 1)
    inv_e = 1.0 / e.clamp_min(_EPS)
    f = (d2 * r).sum(-1, keepdim=True)
    # |r - t d2|^2 - radius^2; inactive capsules get a huge radius offset: never hit.
    rad2 = torch.where(active, radius * radius, -1e6)[..., None]
    rr = (r * r).sum(-1, keepdim=True) - rad2
    dots = torch.cat([r, d2], 1) @ seg.transpose(1, 2)  # (B, 2C, S)
    c, bb = dots[:, :C], dots[:, C:]
    aa = (seg * seg).sum(-1)[:, None]  # (B, 1, S)
    inv_a = 1.0 / aa.clamp_min(_EPS)

    bb_e = bb * inv_e
    denom = torch.addcmul(aa, bb_e, bb, value=-1.0).clamp_min_(_EPS)
    s = torch.addcmul(-c, bb_e, f).div_(denom).clamp_(0.0, 1.0)
    t = torch.addcmul(f * inv_e, bb_e, s).clamp_(0.0, 1.0)
    s_free = torch.addcmul(-c * inv_a, bb * inv_a, t)  # optimal s for t, unclamped
    s = s_free.clamp(0.0, 1.0)
    # |r + s d1 - t d2|^2 = |r - t d2|^2 + aa s (s - 2 s_free), as s_free zeroes the gradient.
    gap = torch.addcmul(-2.0 * f, t, e).mul_(t).add_(rr)
    gap += s.sub(s_free, alpha=2.0).mul_(s).mul_(aa)
    return gap.amin(1) < 0


class PointCloudSensor:
    """The garment cloud a fixed depth camera sees, batched over envs.

    Args:
        camera: pose, intrinsics, noise.
        num_points: fixed number of garment points per env; unused rows are zero padding
            with mask ``False``, never repeats.
        voxel_size: voxel edge for the downsampling, metres.
        samples_per_triangle: surface samples per triangle, at fixed barycentric
            coordinates, in addition to the particles.
        device: where the camera constants live; inputs on another device are handled by
            moving the constants (a no-op when they match).

    Examples:
        >>> import torch
        >>> sensor = PointCloudSensor(num_points=64)
        >>> pos = torch.tensor([[[0.25, 0.3, 1.2], [0.27, 0.3, 1.2], [0.25, 0.3, 1.25]]])
        >>> tris = torch.tensor([[[0, 1, 2]]])
        >>> no_body = (torch.zeros(1, 1, 3), torch.zeros(1, 1, 3), torch.zeros(1, 1),
        ...            torch.zeros(1, 1, dtype=torch.bool))
        >>> points, mask = sensor.garment_cloud(pos, tris, torch.ones(1, 1, dtype=torch.bool),
        ...                                     no_body)
        >>> points.shape, mask.shape, bool(mask.any())
        (torch.Size([1, 64, 3]), torch.Size([1, 64]), True)
    """

    def __init__(
        self,
        camera: CameraConfig = CameraConfig(),  # noqa: B008 (frozen, so a shared default is safe)
        num_points: int = 256,
        voxel_size: float = 0.02,
        samples_per_triangle: int = 2,
        device: torch.device | str = "cpu",
    ) -> None:
        if num_points < 1 or voxel_size <= 0 or samples_per_triangle < 0:
            raise ValueError(
                "PointCloudSensor: need num_points >= 1, voxel_size > 0, samples_per_triangle >= 0"
            )
        self.camera = camera
        self.num_points = num_points
        self.voxel_size = voxel_size
        self.samples_per_triangle = samples_per_triangle
        self.device = torch.device(device)
        self._rotation = camera.rotation.to(self.device)
        self._origin = torch.tensor(camera.position, dtype=torch.float32, device=self.device)
        self._bary = _triangle_barycentrics(samples_per_triangle).to(self.device)
        px = camera.occlusion_pixel
        self._cells_x = -(-camera.width // px)
        self._cells_y = -(-camera.height // px)

    def project(self, points: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Pixel coordinates and depth of world points.

        Args:
            points: ``(..., 3)`` world frame.

        Returns:
            ``u`` (column), ``v`` (row), both in pixels, and the depth ``z`` along the
            optical axis, each of shape ``(...)``.
        """
        R = self._rotation.to(points)
        pc = (points - self._origin.to(points)) @ R.T
        z = pc[..., 2]
        fx, fy, cx, cy = self.camera.intrinsics
        z_safe = torch.where(z.abs() > _EPS, z, torch.full_like(z, _EPS))
        return fx * pc[..., 0] / z_safe + cx, fy * pc[..., 1] / z_safe + cy, z

    def surface_samples(
        self, pos: Tensor, triangles: Tensor, tri_mask: Tensor
    ) -> tuple[Tensor, Tensor]:
        """Particles plus fixed barycentric points of the real triangles.

        Args:
            pos: ``(B, P, 3)``.
            triangles: ``(B, T, 3)`` long.
            tri_mask: ``(B, T)`` bool.

        Returns:
            ``(B, P + T * samples_per_triangle, 3)`` points and their validity mask.
        """
        B, P, _ = pos.shape
        k = self.samples_per_triangle
        valid_p = torch.ones(B, P, dtype=torch.bool, device=pos.device)
        if k == 0 or triangles.shape[1] == 0:
            return pos, valid_p
        T = triangles.shape[1]
        # Padded triangles may hold junk indices; point them at particle 0.
        idx = torch.where(tri_mask[..., None], triangles, torch.zeros_like(triangles))
        idx = idx + P * torch.arange(B, device=pos.device)[:, None, None]
        # Corner-major gather, so one (k, 3) @ (3, B*T*3) product gives all samples.
        corners = pos.reshape(B * P, 3).index_select(0, idx.permute(2, 0, 1).flatten())
        tri_pts = self._bary.to(pos) @ corners.reshape(3, B * T * 3)
        tri_pts = tri_pts.reshape(k, B, T, 3).transpose(0, 1).reshape(B, k * T, 3)
        valid_t = tri_mask.repeat(1, k)
        return torch.cat([pos, tri_pts], 1), torch.cat([valid_p, valid_t], 1)

    def garment_cloud(
        self,
        pos: Tensor,
        triangles: Tensor,
        tri_mask: Tensor,
        capsules: tuple[Tensor, Tensor, Tensor, Tensor],
        generator: torch.Generator | None = None,
        arm: Tensor | None = None,
    ) -> tuple[Tensor, ...]:
        """The visible garment points, voxel-downsampled and resampled to ``num_points``.

        Args:
            pos: ``(B, P, 3)`` particle positions, world frame.
            triangles: ``(B, T, 3)`` long, per env; padded triangles have ``tri_mask``
                ``False``.
            tri_mask: ``(B, T)`` bool.
            capsules: occluders (the body): ``a (B, C, 3)``, ``b (B, C, 3)``,
                ``radius (B, C)``, ``active (B, C)`` bool.
            generator: source of the depth noise, the dropout and the subset kept when an
                env has more voxels than ``num_points``; torch's global RNG when ``None``.
            arm: ``(B, A, 3)`` arm points: also which of them the camera sees
                (:meth:`arm_visible`, from the same depth buffer, computed once).

        Returns:
            ``points (B, num_points, 3)`` (zeros where padded) and ``mask (B, num_points)``
            bool, then, with ``arm``, the arm points seen ``(B, A)`` bool. Real points
            come first in each env, in voxel-key order, so without noise, dropout or
            subsampling the same state gives the same cloud, whatever the rest of the
            batch. The random draws are shared across the batch, so with
            them an env's cloud also depends on the other envs.

        Raises:
            ValueError: if a particle position is NaN or infinite; names the env(s).

        Examples:
            >>> import torch
            >>> sensor = PointCloudSensor(num_points=8)
            >>> pos = torch.full((2, 1, 3), float("nan"))
            >>> no_body = (torch.zeros(2, 0, 3), torch.zeros(2, 0, 3), torch.zeros(2, 0),
            ...            torch.zeros(2, 0, dtype=torch.bool))
            >>> sensor.garment_cloud(pos, torch.zeros(2, 0, 3, dtype=torch.long),
            ...                      torch.zeros(2, 0, dtype=torch.bool), no_body)
            Traceback (most recent call last):
            ...
            ValueError: garment_cloud: non-finite particle positions in env(s) [0, 1]
        """
        B = pos.shape[0]
        if B > _KEY_MAX_ENVS:
            raise ValueError(f"garment_cloud: at most {_KEY_MAX_ENVS} envs per call")
        bad = ~torch.isfinite(pos).flatten(1).all(1)
        if bool(bad.any()):
            envs = bad.nonzero().flatten().tolist()
            raise ValueError(f"garment_cloud: non-finite particle positions in env(s) {envs}")
        cam = self.camera
        device = pos.device
        origin = self._origin.to(pos)

        pts, valid = self.surface_samples(pos, triangles, tri_mask)
        u, v, z = self.project(pts)
        valid = valid & self._in_view(u, v, z)

        # Self-occlusion: nearest depth per (env, cell) over all in-view samples, also those
        # the body hides, since cloth behind the arm still covers cloth behind it.
        cell = self._cells(u, v)
        zbuf = self._depth_buffer(cell, z, valid)
        valid = valid & (z <= zbuf[cell] + cam.occlusion_depth)
        seen = None if arm is None else self._arm_seen(arm, zbuf, capsules)

        # The body test costs one segment-capsule test per sample and capsule: run it on
        # the z-buffer survivors only, moved to the front of each env's rows.
        pts, z, valid = _compact(valid, pts, z)
        ray = pts - origin
        seg = ray * (1.0 - cam.occluder_margin / z.clamp_min(cam.near))[..., None]
        a, b, radius, active = capsules
        if a.shape[1] > 0:
            valid = valid & ~_segment_hits_capsules(origin.expand(B, 3), seg, a, b, radius, active)

        if cam.depth_noise > 0:
            noise = torch.randn(z.shape, generator=generator, device=device, dtype=z.dtype)
            # Move along the ray so the pixel stays put and only the depth changes.
            pts = origin + ray * (1.0 + noise * cam.depth_noise * z)[..., None]
        if cam.dropout > 0:
            keep = torch.rand(z.shape, generator=generator, device=device, dtype=z.dtype)
            valid = valid & (keep >= cam.dropout)

        cloud = self._voxel_resample(pts, valid, generator)
        return cloud if seen is None else (*cloud, seen)

    def _in_view(self, u: Tensor, v: Tensor, z: Tensor) -> Tensor:
        cam = self.camera
        return (
            (z >= cam.near)
            & (z <= cam.far)
            & (u >= 0)
            & (u < cam.width)
            & (v >= 0)
            & (v < cam.height)
        )

    def _cells(self, u: Tensor, v: Tensor) -> Tensor:
        """Each ``(B, S)`` pixel's occlusion cell, numbered across the batch."""
        px = self.camera.occlusion_pixel
        cu = (u / px).floor().clamp(0, self._cells_x - 1).long()
        cv = (v / px).floor().clamp(0, self._cells_y - 1).long()
        num_cells = self._cells_x * self._cells_y
        return (
            cv * self._cells_x + cu + num_cells * torch.arange(u.shape[0], device=u.device)[:, None]
        )

    def _depth_buffer(self, cell: Tensor, z: Tensor, valid: Tensor) -> Tensor:
        """The nearest valid depth per occlusion cell (``inf`` where none falls)."""
        num_cells = self._cells_x * self._cells_y * z.shape[0]
        zbuf = torch.full((num_cells,), math.inf, dtype=z.dtype, device=z.device)
        return zbuf.scatter_reduce_(0, cell.flatten(), torch.where(valid, z, math.inf).flatten(),
                                    "amin")  # fmt: skip

    def arm_visible(
        self,
        arm: Tensor,
        pos: Tensor,
        triangles: Tensor,
        tri_mask: Tensor,
        capsules: tuple[Tensor, Tensor, Tensor, Tensor],
    ) -> Tensor:
        """Which arm points the camera sees: in view, not behind the garment (its samples'
        depth buffer, as the garment's own occlusion) and not behind the body (the
        segment from the camera stops ``occluder_margin`` short of the point, so a point
        on the capsules' near side is seen and one on their far side is not).

        Args:
            arm: ``(B, A, 3)`` arm points on the capsule surfaces.
            pos, triangles, tri_mask: the garment, as :meth:`garment_cloud` takes it.
            capsules: the body (``a``, ``b``, ``radius``, ``active``).

        Returns:
            ``(B, A)`` bool.

        Examples:
            >>> import torch
            >>> sensor = PointCloudSensor()
            >>> toward = torch.tensor(sensor.camera.position) - torch.tensor([0.25, 0.3, 1.2])
            >>> toward = 0.05 * toward / toward.norm()  # 5 cm from the axis, camera side
            >>> centre = torch.tensor([[[0.25, 0.3, 1.2]]])
            >>> on = torch.ones(1, 1, dtype=torch.bool)
            >>> body = (centre, centre, torch.full((1, 1), 0.05), on)  # a sphere
            >>> arm = torch.stack([centre[0, 0] + toward, centre[0, 0] - toward])[None]
            >>> no_cloth = (torch.zeros(1, 1, 3), torch.zeros(1, 0, 3, dtype=torch.long),
            ...             torch.zeros(1, 0, dtype=torch.bool))
            >>> sensor.arm_visible(arm, *no_cloth, body).tolist()  # the near side, not the far
            [[True, False]]
        """
        pts, valid = self.surface_samples(pos, triangles, tri_mask)
        u, v, z = self.project(pts)
        return self._arm_seen(
            arm, self._depth_buffer(self._cells(u, v), z, valid & self._in_view(u, v, z)), capsules
        )

    def _arm_seen(self, arm: Tensor, zbuf: Tensor, capsules: tuple) -> Tensor:
        """:meth:`arm_visible` given the garment's depth buffer."""
        cam = self.camera
        au, av, az = self.project(arm)
        seen = self._in_view(au, av, az) & (az <= zbuf[self._cells(au, av)] + cam.occlusion_depth)
        origin = self._origin.to(arm)
        seg = (arm - origin) * (1.0 - cam.occluder_margin / az.clamp_min(cam.near))[..., None]
        a, b, radius, active = capsules
        if a.shape[1] > 0:
            seen = seen & ~_segment_hits_capsules(
                origin.expand(arm.shape[0], 3), seg, a, b, radius, active
            )
        return seen

    def _voxel_resample(
        self, pts: Tensor, valid: Tensor, generator: torch.Generator | None
    ) -> tuple[Tensor, Tensor]:
        """One mean point per occupied (env, voxel), then at most ``num_points`` per env."""
        B, N = pts.shape[0], self.num_points
        device = pts.device
        env_s = torch.arange(B, device=device)[:, None].expand_as(valid)[valid]
        p = pts[valid]
        q = ((p / self.voxel_size).floor().long() + _KEY_OFFSET).clamp(0, (1 << _KEY_BITS) - 1)
        key = env_s << (3 * _KEY_BITS)
        key = key | (q[:, 0] << (2 * _KEY_BITS)) | (q[:, 1] << _KEY_BITS) | q[:, 2]
        keys, inverse, counts = torch.unique(key, return_inverse=True, return_counts=True)
        U = keys.shape[0]
        means = torch.zeros(U, 3, dtype=pts.dtype, device=device).index_add_(0, inverse, p)
        means = means / counts[:, None].to(pts.dtype)
        env_u = keys >> (3 * _KEY_BITS)

        # Voxels are sorted by env (the key's top bits), so per-env ranges are contiguous.
        per_env = torch.bincount(env_u, minlength=B)
        rank = torch.arange(U, device=device) - (torch.cumsum(per_env, 0) - per_env)[env_u]
        if bool((per_env > N).any()):
            # A uniform random subset of N voxels per env: the N best random scores.
            score = torch.full((B, int(per_env.max())), -1.0, dtype=pts.dtype, device=device)
            score[env_u, rank] = torch.rand(U, generator=generator, device=device, dtype=pts.dtype)
            chosen = torch.zeros_like(score, dtype=torch.bool)
            chosen.scatter_(1, score.topk(N, dim=1).indices, True)
            keep = chosen[env_u, rank]
        else:
            keep = torch.ones(U, dtype=torch.bool, device=device)
        kept_per_env = per_env.clamp(max=N)
        kept_before = torch.cumsum(kept_per_env, 0) - kept_per_env
        slot = torch.cumsum(keep, 0) - 1 - kept_before[env_u]
        # Dropped voxels go to one spare row that is cut off afterwards.
        target = torch.where(keep, env_u * N + slot, B * N)
        out = torch.zeros(B * N + 1, 3, dtype=pts.dtype, device=device)
        out[target] = means
        mask = torch.zeros(B * N + 1, dtype=torch.bool, device=device)
        mask[target] = True
        return out[:-1].reshape(B, N, 3), mask[:-1].reshape(B, N)


def _compact(valid: Tensor, pts: Tensor, z: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Moves each env's valid samples to the front, cutting to the largest count.

    Args:
        valid: ``(B, S)`` bool.
        pts: ``(B, S, 3)``.
        z: ``(B, S)``.

    Returns:
        ``pts (B, M, 3)``, ``z (B, M)`` and ``valid (B, M)``, ``M`` the largest count;
        rows past an env's count are copies of its first sample, marked invalid.
    """
    B, S = valid.shape
    count = valid.sum(1)
    M = int(count.max()) if B > 0 else 0
    slot = torch.where(valid, torch.cumsum(valid, 1) - 1, M)
    src = torch.zeros(B, M + 1, dtype=torch.long, device=valid.device)
    src.scatter_(1, slot, torch.arange(S, device=valid.device).expand(B, S))
    flat = (src[:, :M] + S * torch.arange(B, device=valid.device)[:, None]).flatten()
    pts = pts.reshape(B * S, 3).index_select(0, flat).reshape(B, M, 3)
    z = z.flatten().index_select(0, flat).reshape(B, M)
    return pts, z, torch.arange(M, device=valid.device) < count[:, None]


def sample_capsule_surface(
    a: Tensor,
    b: Tensor,
    radius: Tensor,
    active: Tensor,
    num_points: int,
    generator: torch.Generator | None = None,
) -> Tensor:
    """Points uniformly on the surfaces of the active capsules of each env.

    A capsule is picked with probability proportional to its area, then a point on its
    cylinder or on its two hemispherical caps, again by area. Points of one capsule that
    lie inside another capsule of the same env (at the joints) are kept: the union's
    inner surface is a small share of the area and keeping them avoids a mask.

    Args:
        a: ``(B, C, 3)`` axis start of each capsule.
        b: ``(B, C, 3)`` axis end.
        radius: ``(B, C)``.
        active: ``(B, C)`` bool; inactive capsules get no points.
        num_points: points per env.
        generator: random source; torch's global RNG when ``None``.

    Returns:
        ``(B, num_points, 3)``.

    Raises:
        ValueError: if an env has no active capsule of positive area.

    Examples:
        >>> import torch
        >>> a, b = torch.zeros(1, 1, 3), torch.tensor([[[0.3, 0.0, 0.0]]])
        >>> pts = sample_capsule_surface(a, b, torch.full((1, 1), 0.04),
        ...                              torch.ones(1, 1, dtype=torch.bool), 100)
        >>> pts.shape
        torch.Size([1, 100, 3])
    """
    B, C, _ = a.shape
    device, dtype = a.device, a.dtype
    axis = b - a
    length = axis.norm(dim=-1)
    cyl_area = 2 * math.pi * radius * length
    cap_area = 4 * math.pi * radius * radius
    area = torch.where(active, cyl_area + cap_area, torch.zeros_like(radius))
    empty = area.sum(-1) <= 0
    if bool(empty.any()):
        envs = empty.nonzero().flatten().tolist()
        raise ValueError(f"sample_capsule_surface: no active capsule in env(s) {envs}")

    pick = torch.multinomial(area, num_points, replacement=True, generator=generator)
    pa = torch.gather(a, 1, pick[..., None].expand(-1, -1, 3))
    cr = torch.gather(axis, 1, pick[..., None].expand(-1, -1, 3))
    r = torch.gather(radius, 1, pick)[..., None]
    cyl_share = torch.gather(cyl_area / (cyl_area + cap_area).clamp_min(_EPS), 1, pick)

    rand = torch.rand(B, num_points, 3, generator=generator, device=device, dtype=dtype)
    normal = torch.randn(B, num_points, 3, generator=generator, device=device, dtype=dtype)
    normal = normal / normal.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    axis_len = cr.norm(dim=-1, keepdim=True)
    # Unit axis; a sphere (a == b) gets an arbitrary one, its cylinder has zero area.
    x_unit = torch.tensor([1.0, 0.0, 0.0], device=device, dtype=dtype).expand_as(cr)
    w = torch.where(axis_len > _EPS, cr / axis_len.clamp_min(_EPS), x_unit)

    # Cylinder: a ring direction perpendicular to the axis, from a random normal.
    radial = normal - (normal * w).sum(-1, keepdim=True) * w
    radial_len = radial.norm(dim=-1, keepdim=True)
    fallback = torch.linalg.cross(w, torch.roll(w, 1, -1) + 0.5)
    radial = torch.where(
        radial_len > 1e-6,
        radial / radial_len.clamp_min(_EPS),
        fallback / fallback.norm(dim=-1, keepdim=True).clamp_min(_EPS),
    )
    on_cyl = pa + rand[..., :1] * cr + r * radial
    # Caps: a uniform sphere direction; the half facing away from b sits at a, the rest at b.
    toward_b = (normal * w).sum(-1, keepdim=True) > 0
    on_cap = torch.where(toward_b, pa + cr, pa) + r * normal
    return torch.where((rand[..., 1] < cyl_share)[..., None], on_cyl, on_cap)


def assemble_cloud(
    garment: tuple[Tensor, Tensor], arm: tuple[Tensor, Tensor], gripper: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """The observation point cloud: garment, arm, then one gripper point.

    Args:
        garment: ``(B, Ng, 3)`` points and ``(B, Ng)`` bool mask.
        arm: ``(B, Na, 3)`` points and ``(B, Na)`` bool mask.
        gripper: ``(B, 3)`` gripper position.

    Returns:
        ``pointcloud (B, Np, 3)`` with ``Np = Ng + Na + 1`` (padding rows zero),
        ``point_class (B, Np, 3)`` float one-hot in order [garment, arm, gripper] (padding
        rows all zero) and ``point_mask (B, Np)`` bool.

    Examples:
        >>> import torch
        >>> g = (torch.ones(2, 4, 3), torch.tensor([[True] * 4, [True, False, False, False]]))
        >>> arm = (torch.zeros(2, 3, 3), torch.ones(2, 3, dtype=torch.bool))
        >>> cloud, cls, mask = assemble_cloud(g, arm, torch.zeros(2, 3))
        >>> cloud.shape, cls[1, -1].tolist(), int(mask[1].sum())
        (torch.Size([2, 8, 3]), [0.0, 0.0, 1.0], 5)
    """
    g_pts, g_mask = garment
    a_pts, a_mask = arm
    B = gripper.shape[0]
    g_mask = g_mask.to(torch.bool)
    a_mask = a_mask.to(torch.bool)
    g_mask_1 = torch.ones(B, 1, dtype=torch.bool, device=gripper.device)
    mask = torch.cat([g_mask, a_mask, g_mask_1], 1)
    points = torch.cat([g_pts, a_pts.to(g_pts), gripper[:, None].to(g_pts)], 1)
    points = torch.where(mask[..., None], points, torch.zeros_like(points))
    labels = torch.cat(
        [
            torch.zeros(B, g_pts.shape[1], dtype=torch.long, device=gripper.device),
            torch.ones(B, a_pts.shape[1], dtype=torch.long, device=gripper.device),
            torch.full((B, 1), 2, dtype=torch.long, device=gripper.device),
        ],
        1,
    )
    point_class = torch.nn.functional.one_hot(labels, 3).to(g_pts.dtype) * mask[..., None]
    return points, point_class, mask
