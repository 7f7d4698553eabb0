"""Triangle meshes for the cloth solver: topology, rest lengths and masses.

Garment generators only produce vertices and triangles; :class:`ClothMesh`
derives everything the solver needs (unique edges, bending pairs, per-vertex
areas). :func:`grid_mesh` and :func:`tube_mesh` build the generic shapes that
tests and benchmarks use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class ClothMesh:
    """Topology and rest geometry of one piece of cloth.

    Args:
        vertices: ``(P, 3)`` rest positions, metres.
        triangles: ``(T, 3)`` vertex indices.
        edges: ``(E, 2)`` unique undirected triangle edges, ``i < j``.
        bend_pairs: ``(Q, 2)`` the two vertices opposite each interior edge.
        edge_area: ``(E,)`` area carried by each edge (a third of each
            adjacent triangle), m^2.
        bend_area: ``(Q,)`` area of the two triangles of each bending pair.
        vertex_area: ``(P,)`` area lumped to each vertex (a third of each
            adjacent triangle), m^2.

    Examples:
        >>> mesh = grid_mesh(0.3, 0.2, 7, 5)
        >>> mesh.num_particles, mesh.edges.shape[1]
        (35, 2)
        >>> round(float(mesh.vertex_area.sum()), 6)
        0.06
    """

    vertices: Tensor
    triangles: Tensor
    edges: Tensor
    bend_pairs: Tensor
    edge_area: Tensor
    bend_area: Tensor
    vertex_area: Tensor

    @property
    def num_particles(self) -> int:
        return self.vertices.shape[0]

    @classmethod
    def from_triangles(cls, vertices: Tensor, triangles: Tensor) -> ClothMesh:
        """Builds a mesh from vertices and triangles.

        Args:
            vertices: ``(P, 3)`` rest positions.
            triangles: ``(T, 3)`` vertex indices; every vertex must belong to
                a triangle with non-zero area (it would have no mass).

        Raises:
            ValueError: on bad shapes, out-of-range indices, degenerate
                triangles or vertices that no triangle uses.
        """
        vertices = torch.as_tensor(vertices, dtype=torch.float64)
        triangles = torch.as_tensor(triangles, dtype=torch.long)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices must be (P, 3), got {tuple(vertices.shape)}")
        if triangles.ndim != 2 or triangles.shape[1] != 3:
            raise ValueError(f"triangles must be (T, 3), got {tuple(triangles.shape)}")
        num = vertices.shape[0]
        if triangles.numel() == 0 or triangles.min() < 0 or triangles.max() >= num:
            raise ValueError(f"triangle indices must lie in [0, {num})")

        corners = vertices[triangles]  # (T, 3, 3)
        cross = torch.linalg.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        tri_area = 0.5 * cross.norm(dim=-1)
        if bool((tri_area <= 1e-12).any()):
            bad = torch.nonzero(tri_area <= 1e-12).flatten()[:5].tolist()
            raise ValueError(f"degenerate (zero-area) triangles, e.g. {bad}")

        vertex_area = torch.zeros(num, dtype=torch.float64)
        vertex_area.index_add_(0, triangles.flatten(), (tri_area / 3).repeat_interleave(3))
        if bool((vertex_area <= 0).any()):
            bad = torch.nonzero(vertex_area <= 0).flatten()[:5].tolist()
            raise ValueError(f"vertices used by no triangle (no mass), e.g. {bad}")

        # Half-edges: side k of triangle t joins corners (k, k+1) and faces corner k+2.
        a = triangles
        b = triangles.roll(-1, dims=1)
        opposite = triangles.roll(-2, dims=1)
        half = torch.stack([torch.minimum(a, b), torch.maximum(a, b)], -1).reshape(-1, 2)
        edges, edge_of_half = torch.unique(half, dim=0, return_inverse=True)
        edge_area = torch.zeros(edges.shape[0], dtype=torch.float64)
        edge_area.index_add_(0, edge_of_half, (tri_area / 3).repeat_interleave(3))

        # An interior (manifold) edge has exactly two half-edges: pair their opposite corners.
        order = torch.argsort(edge_of_half, stable=True)
        counts = torch.bincount(edge_of_half, minlength=edges.shape[0])
        first = torch.cumsum(counts, 0) - counts
        interior = torch.nonzero(counts == 2).flatten()
        opp_sorted = opposite.reshape(-1)[order]
        tri_sorted = torch.arange(triangles.shape[0]).repeat_interleave(3)[order]
        bend_pairs = torch.stack([opp_sorted[first[interior]], opp_sorted[first[interior] + 1]], -1)
        bend_area = (
            tri_area[tri_sorted[first[interior]]] + tri_area[tri_sorted[first[interior] + 1]]
        )

        return cls(
            vertices=vertices.float(),
            triangles=triangles,
            edges=edges,
            bend_pairs=bend_pairs,
            edge_area=edge_area.float(),
            bend_area=bend_area.float(),
            vertex_area=vertex_area.float(),
        )


def _quad_triangles(rows: int, cols: int, wrap: bool) -> Tensor:
    """Triangles of a ``rows x cols`` vertex lattice, alternating diagonals."""
    ncol = cols if wrap else cols - 1
    r, c = torch.meshgrid(torch.arange(rows - 1), torch.arange(ncol), indexing="ij")
    v00 = r * cols + c
    v01 = r * cols + (c + 1) % cols
    v10 = (r + 1) * cols + c
    v11 = (r + 1) * cols + (c + 1) % cols
    flip = ((r + c) % 2 == 1).unsqueeze(-1)
    t1 = torch.where(flip, torch.stack([v00, v01, v11], -1), torch.stack([v00, v01, v10], -1))
    t2 = torch.where(flip, torch.stack([v00, v11, v10], -1), torch.stack([v01, v11, v10], -1))
    return torch.cat([t1.reshape(-1, 3), t2.reshape(-1, 3)])


def grid_mesh(width: float, height: float, nx: int, ny: int) -> ClothMesh:
    """A flat rectangular sheet in the xy plane, centred at the origin.

    Args:
        width: extent along x, metres.
        height: extent along y, metres.
        nx: vertices along x (>= 2).
        ny: vertices along y (>= 2).

    Returns:
        The mesh; vertex ``j * nx + i`` sits at column ``i``, row ``j``.
    """
    if nx < 2 or ny < 2:
        raise ValueError("grid_mesh needs nx, ny >= 2")
    xs = torch.linspace(-width / 2, width / 2, nx, dtype=torch.float64)
    ys = torch.linspace(-height / 2, height / 2, ny, dtype=torch.float64)
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    verts = torch.stack([gx, gy, torch.zeros_like(gx)], -1).reshape(-1, 3)
    return ClothMesh.from_triangles(verts, _quad_triangles(ny, nx, wrap=False))


def tube_mesh(radius: float, length: float, n_around: int, n_along: int) -> ClothMesh:
    """An open cylinder (a sleeve) around the +x axis, from ``x=0`` to ``x=length``.

    Args:
        radius: tube radius, metres.
        length: tube length, metres.
        n_around: vertices around each ring (>= 3).
        n_along: rings along the axis (>= 2).

    Returns:
        The mesh; vertex ``ring * n_around + k`` is at angle ``2 pi k / n_around``
        measured from +z towards +y, so ``k = 0`` is the top of each ring.
    """
    if n_around < 3 or n_along < 2:
        raise ValueError("tube_mesh needs n_around >= 3 and n_along >= 2")
    theta = torch.arange(n_around, dtype=torch.float64) * (2 * math.pi / n_around)
    xs = torch.linspace(0.0, length, n_along, dtype=torch.float64)
    gx, gt = torch.meshgrid(xs, theta, indexing="ij")
    verts = torch.stack([gx, radius * gt.sin(), radius * gt.cos()], -1).reshape(-1, 3)
    return ClothMesh.from_triangles(verts, _quad_triangles(n_along, n_around, wrap=True))
