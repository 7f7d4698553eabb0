"""Tests of the procedural garments: geometry, topology, materials and hanging physics."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from fcvp_rl.envs.cloth import ClothModel, ClothSolver, Colliders, axis_angle_to_quat
from fcvp_rl.envs.cloth.rotations import quat_to_matrix
from fcvp_rl.envs.garments import (
    GARMENTS,
    Garment,
    GarmentSpec,
    armhole_frame,
    elastic_family,
    make_garment,
)

G = 9.81
CARDIGANS = ["cardigan_1", "cardigan_2", "cardigan_3", "cardigan_4"]


@pytest.fixture(scope="module")
def garments() -> dict[str, Garment]:
    return {name: make_garment(name) for name in GARMENTS}


def num_components(num: int, edges: torch.Tensor) -> int:
    """Connected components of the edge graph, by min-label propagation."""
    label = torch.arange(num)
    src = torch.cat([edges[:, 0], edges[:, 1]])
    dst = torch.cat([edges[:, 1], edges[:, 0]])
    for _ in range(num):
        new = label.scatter_reduce(0, dst, label[src], reduce="amin")
        if torch.equal(new, label):
            break
        label = new
    return len(torch.unique(label))


def x_lines_hit(corners: torch.Tensor, yz: torch.Tensor) -> torch.Tensor:
    """``(L,)`` whether each infinite line parallel to x through ``(0, y, z)`` hits any
    triangle of ``corners`` ``(T, 3, 3)``: the point must lie inside the triangle's
    projection onto the yz plane (edge-on triangles, parallel to x, never count)."""
    tri = corners[None, :, :, 1:].double()  # (1, T, 3, 2)
    p = yz[:, None, None, :].double()  # (L, 1, 1, 2)
    edge = tri.roll(-1, dims=2) - tri
    rel = p - tri
    side = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]  # (L, T, 3)
    inside = (side >= 0).all(-1) | (side <= 0).all(-1)
    return (inside & (side != 0).any(-1)).any(-1)


# ---------------------------------------------------------------- construction


@pytest.mark.parametrize("name", list(GARMENTS))
def test_every_garment_builds_one_valid_connected_mesh(garments, name):
    g = garments[name]
    P = g.mesh.num_particles
    assert 400 <= P <= 900
    assert bool((g.mesh.vertex_area > 0).all())
    assert num_components(P, g.mesh.edges) == 1
    # sleeve and panel partition the vertices; the panel lies towards -x, the sleeve in [0, L]
    both = torch.cat([g.sleeve, g.panel]).sort().values
    assert torch.equal(both, torch.arange(P))
    x = g.mesh.vertices[:, 0]
    assert bool((x[g.panel] < 0).all())
    assert x[g.sleeve].min().item() == pytest.approx(0.0, abs=1e-6)
    assert x[g.sleeve].max().item() == pytest.approx(g.spec.sleeve_length, abs=1e-6)
    # the panel is sewn to the armhole: some panel vertex shares an edge with a ring vertex
    on_ring = torch.isin(g.mesh.edges, g.armhole)
    on_panel = torch.isin(g.mesh.edges, g.panel)
    assert bool((on_ring[:, 0] & on_panel[:, 1] | on_ring[:, 1] & on_panel[:, 0]).any())
    assert g.mass == pytest.approx(g.spec.density * g.mesh.vertex_area.sum().item(), rel=1e-5)


@pytest.mark.parametrize("name", list(GARMENTS))
def test_armhole_and_cuff_rings_are_ordered_and_round(garments, name):
    g, spec = garments[name], garments[name].spec
    edges = {tuple(e) for e in g.mesh.edges.tolist()}
    verts = g.mesh.vertices
    for ring, x, radius in (
        (g.armhole, 0.0, spec.armhole_radius),
        (g.cuff, spec.sleeve_length, spec.cuff_radius),
    ):
        ring_list = ring.tolist()
        assert len(set(ring_list)) == len(ring_list) >= 8
        pairs = zip(ring_list, ring_list[1:] + ring_list[:1], strict=True)
        assert all((min(a, b), max(a, b)) in edges for a, b in pairs)
        pts = verts[ring]
        assert pts[:, 0].sub(x).abs().max().item() < 1e-6
        dist = pts[:, 1:].norm(dim=-1)
        assert dist.mean().item() == pytest.approx(radius, rel=0.10)
        assert (dist - radius).abs().max().item() < 0.10 * radius
    # the grasped patch is on the armhole's top and holds its topmost vertex
    assert 3 <= len(g.grasp) <= 6
    assert bool(torch.isin(g.grasp, g.armhole).all())
    top = g.armhole[verts[g.armhole, 2].argmax()]
    assert top.item() in g.grasp.tolist()
    assert verts[g.grasp, 2].min().item() > 0.8 * spec.armhole_radius


def test_line_hit_helper_detects_a_covered_opening():
    # one triangle spanning the opening and one edge-on (parallel to x) beside it
    covering = torch.tensor([[[-0.1, -0.2, -0.2], [-0.1, 0.2, -0.2], [-0.1, 0.0, 0.2]]])
    edge_on = torch.tensor([[[0.0, 0.0, -0.1], [0.3, 0.0, -0.1], [0.0, 0.1, -0.1]]])
    origin = torch.zeros(1, 2)
    assert x_lines_hit(covering, origin).item()
    assert not x_lines_hit(edge_on, origin).item()


@pytest.mark.parametrize("name", list(GARMENTS))
def test_armhole_opening_is_not_covered(garments, name):
    g = garments[name]
    corners = g.mesh.vertices[g.mesh.triangles]
    # the arm's axis, and lines around it half way to the ring, must all pass through
    ang = torch.arange(8) * (2 * math.pi / 8)
    offset = 0.5 * g.spec.armhole_radius * torch.stack([ang.cos(), ang.sin()], -1)
    lines = torch.cat([torch.zeros(1, 2), offset])
    assert not x_lines_hit(corners, lines).any().item()


def test_gown_is_heavier_with_a_shorter_wider_stiffer_sleeve(garments):
    gown = garments["gown"]
    for name in CARDIGANS:
        cardigan = garments[name]
        assert gown.mass > cardigan.mass
        assert gown.spec.sleeve_length < cardigan.spec.sleeve_length
        assert gown.spec.armhole_radius > cardigan.spec.armhole_radius
        assert gown.spec.cuff_radius > cardigan.spec.cuff_radius
        ratio = cardigan.spec.stretch_modulus / gown.spec.stretch_modulus
        assert 0.3 <= ratio <= 0.6
        assert cardigan.spec.sleeve_length >= 0.45
    # the four cardigans differ from each other in shape
    shapes = {(garments[n].spec.sleeve_length, garments[n].spec.armhole_radius) for n in CARDIGANS}
    assert len(shapes) == len(CARDIGANS)


def test_params_carry_spec_scale_and_overrides():
    g = make_garment("cardigan_2", stiffness_scale=0.4)
    prm = g.params(damping=2.5)
    assert prm.density == g.spec.density
    assert prm.stretch_modulus == g.spec.stretch_modulus
    assert prm.bend_modulus == g.spec.bend_modulus
    assert prm.stiffness_scale == 0.4
    assert prm.damping == 2.5
    assert g.params(stiffness_scale=1.2).stiffness_scale == 1.2


def test_bad_names_scales_and_specs_raise():
    with pytest.raises(ValueError, match="cardigan_1"):
        make_garment("poncho")
    for scale in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="stiffness_scale"):
            make_garment("gown", stiffness_scale=scale)
    with pytest.raises(ValueError, match="cuff_radius"):
        dataclasses.replace(GARMENTS["gown"], cuff_radius=0.0)
    custom = dataclasses.replace(GARMENTS["cardigan_1"], name="custom", sleeve_length=0.3)
    assert isinstance(custom, GarmentSpec)
    g = make_garment(custom)
    assert g.mesh.vertices[g.cuff, 0].max().item() == pytest.approx(0.3, abs=1e-6)


# ---------------------------------------------------------------- armhole frame


def test_armhole_frame_on_rest_mesh(garments):
    for g in garments.values():
        centre, normal, radius = armhole_frame(g.mesh.vertices, g.armhole)
        assert centre.norm().item() < 1e-6
        assert torch.allclose(normal, torch.tensor([1.0, 0.0, 0.0]), atol=1e-5)
        assert radius.item() == pytest.approx(g.spec.armhole_radius, rel=1e-4)


def test_armhole_frame_follows_rigid_motion_batched(garments):
    g = garments["cardigan_3"]
    gen = torch.Generator().manual_seed(0)
    B = 4
    rot = quat_to_matrix(axis_angle_to_quat(torch.randn(B, 3, generator=gen)))  # (B, 3, 3)
    shift = torch.randn(B, 3, generator=gen)
    pos = torch.einsum("bij,pj->bpi", rot, g.mesh.vertices) + shift[:, None]  # (B, P, 3)
    centre, normal, radius = armhole_frame(pos, g.armhole)
    assert centre.shape == (B, 3) and normal.shape == (B, 3) and radius.shape == (B,)
    assert torch.allclose(centre, shift, atol=1e-5)
    assert torch.allclose(normal, rot[:, :, 0], atol=1e-5)  # the image of +x
    assert torch.allclose(radius, torch.full((B,), g.spec.armhole_radius), rtol=1e-4)
    # any leading dims
    c2, n2, r2 = armhole_frame(pos.reshape(2, 2, -1, 3), g.armhole)
    assert torch.allclose(c2.reshape(B, 3), centre)
    assert torch.allclose(n2.reshape(B, 3), normal)
    assert torch.allclose(r2.reshape(B), radius)


# ---------------------------------------------------------------- physics


@pytest.fixture
def one_thread():
    # Many small kernels: on a shared 2-core machine one thread is several times faster.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_garments_hang_from_the_grasp_with_their_weight(garments, one_thread):
    gs = [garments["gown"], garments["cardigan_3"]]
    model = ClothModel.from_meshes(
        [g.mesh for g in gs], [g.grasp for g in gs], [g.params(damping=3.0) for g in gs]
    )
    solver = ClothSolver(model, dt=0.1, substeps=20)
    state = solver.init_state()
    colliders = Colliders.build(len(gs))
    readings = []
    for _ in range(30):
        state, forces = solver.step(state, state["target_pos"], state["target_quat"], colliders)
        readings.append(forces["pin_force"])
    assert bool(torch.isfinite(state["pos"]).all())
    force = torch.stack(readings[-5:]).mean(0)  # (B, 3)
    weight = torch.tensor([g.mass for g in gs]) * G
    assert torch.allclose(model.cloth_mass, weight / G, rtol=1e-4)
    assert torch.allclose(force.norm(dim=-1), weight, rtol=0.10)
    assert bool((force[:, 2] < -0.9 * weight).all())  # it pulls the gripper down
    # the garment hangs below the gripper: everything fell, the grasp stayed
    for b, g in enumerate(gs):
        pos = state["pos"][b, : g.num_particles]
        assert pos[g.panel, 2].mean().item() < -0.2
        held = pos[g.grasp] - g.mesh.vertices[g.grasp]
        assert held.norm(dim=-1).max().item() < 0.05


# ---------------------------------------------------------------- elastic family


def test_elastic_family_is_seeded_and_in_range():
    family = elastic_family(50, seed=3)
    assert family == elastic_family(50, seed=3)
    assert family != elastic_family(50, seed=4)
    assert len(family) == 50
    names = [n for n, _ in family]
    scales = torch.tensor([s for _, s in family])
    assert set(names) <= set(GARMENTS)
    assert set(CARDIGANS) <= set(names)
    assert bool(((scales >= 0.3) & (scales <= 1.5)).all())
    assert scales.max() - scales.min() > 0.8  # spread over the range, not one value
    narrow = elastic_family(10, seed=0, low=0.5, high=0.6, names=["cardigan_4"])
    assert {n for n, _ in narrow} == {"cardigan_4"}
    assert all(0.5 <= s <= 0.6 for _, s in narrow)
    g = make_garment(*family[0])
    assert g.params().stiffness_scale == pytest.approx(family[0][1])
    with pytest.raises(ValueError):
        elastic_family(5, names=["poncho"])
    with pytest.raises(ValueError):
        elastic_family(5, low=1.0, high=0.5)
