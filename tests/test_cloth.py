"""Physics and API tests of the batched XPBD cloth solver."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch
from tensordict import TensorDict
from torch import Tensor

from fcvp_rl.envs.cloth import (
    ClothMesh,
    ClothModel,
    ClothParams,
    ClothSolver,
    Colliders,
    box_sdf,
    box_time_of_impact,
    capsule_sdf,
    capsule_time_of_impact,
    grid_mesh,
    segment_capsule_sdf,
    segment_crosses_triangle,
    tube_mesh,
)
from fcvp_rl.envs.cloth.backend import StepConfig
from fcvp_rl.envs.cloth.scenes import (
    bent_arm,
    draped_sheet,
    hanging_tube,
    min_capsule_distance,
    random_pin_motion,
    sleeve_on_bent_arm,
)
from fcvp_rl.envs.cloth.torch_backend import TorchBackend

G = 9.81
BACKENDS = ["torch", "cpp"]


# ---------------------------------------------------------------- meshes


def test_mesh_topology_and_masses():
    mesh = grid_mesh(0.3, 0.2, 7, 5)
    assert mesh.edges.shape == (6 * 5 + 7 * 4 + 6 * 4, 2)  # rows, columns, diagonals
    assert mesh.bend_pairs.shape == (len(mesh.edges) - 2 * (6 + 4), 2)  # interior edges
    assert torch.all(mesh.edges[:, 0] < mesh.edges[:, 1])
    assert mesh.vertex_area.sum().item() == pytest.approx(0.06, rel=1e-5)
    model = ClothModel.from_meshes(mesh, torch.tensor([0]), ClothParams(density=0.25), num_envs=1)
    assert model.cloth_mass.item() == pytest.approx(0.25 * 0.06, rel=1e-5)


def test_tube_mesh_is_closed_around():
    mesh = tube_mesh(0.05, 0.3, 12, 6)
    assert mesh.vertex_area.sum().item() == pytest.approx(2 * math.pi * 0.05 * 0.3, rel=0.02)
    # a tube has boundary only at its two rims: every other edge bends
    assert len(mesh.bend_pairs) == len(mesh.edges) - 2 * 12


def test_mesh_rejects_bad_input():
    verts = torch.rand(4, 3)
    with pytest.raises(ValueError, match="indices"):
        ClothMesh.from_triangles(verts, torch.tensor([[0, 1, 7]]))
    with pytest.raises(ValueError, match="no triangle"):
        ClothMesh.from_triangles(verts, torch.tensor([[0, 1, 2]]))
    with pytest.raises(ValueError, match="degenerate"):
        ClothMesh.from_triangles(torch.zeros(3, 3), torch.tensor([[0, 1, 2]]))


def test_params_reject_bad_values():
    with pytest.raises(ValueError, match="density"):
        ClothParams(density=0.0)
    with pytest.raises(ValueError, match="friction_static"):
        ClothParams(friction_static=-1.0)
    with pytest.raises(ValueError, match="damping"):
        ClothParams(damping=math.nan)


def test_colliders_sdf():
    a = torch.zeros(1, 1, 3)
    b = torch.tensor([[[1.0, 0.0, 0.0]]])
    pts = torch.tensor([[[0.5, 0.0, 0.3], [-0.2, 0.0, 0.0], [0.5, 0.05, 0.0]]])
    d, n = capsule_sdf(pts, a, b, torch.tensor([[0.1]]))
    assert d[0].tolist() == pytest.approx([0.2, 0.1, -0.05], abs=1e-6)
    assert n[0, 0].tolist() == pytest.approx([0, 0, 1], abs=1e-6)
    d, n = box_sdf(
        pts, torch.zeros(1, 1, 3), torch.eye(3).view(1, 1, 3, 3), torch.tensor([[[0.6, 0.1, 0.1]]])
    )
    assert d[0].tolist() == pytest.approx([0.2, -0.1, -0.05], abs=1e-6)
    assert n[0, 2].tolist() == pytest.approx([0, 1, 0], abs=1e-6)


def test_time_of_impact_matches_geometry():
    # a point 0.5 m above a unit capsule along x, moving straight down 1 m
    start = torch.tensor([0.5, 0.0, 0.5]).view(1, 1, 1, 3)
    move = torch.tensor([0.0, 0.0, -1.0]).view(1, 1, 1, 3)
    a, b = torch.zeros(1, 1, 1, 3), torch.tensor([1.0, 0.0, 0.0]).view(1, 1, 1, 3)
    toi = capsule_time_of_impact(start, move, a, b, torch.tensor([[[0.1]]]))
    assert toi.item() == pytest.approx(0.4, abs=1e-6)  # side of the cylinder
    beyond = torch.tensor([1.05, 0.0, 0.5]).view(1, 1, 1, 3)  # over the b end cap
    toi = capsule_time_of_impact(beyond, move, a, b, torch.tensor([[[0.1]]]))
    assert toi.item() == pytest.approx(0.5 - math.sqrt(0.1**2 - 0.05**2), abs=1e-6)
    miss = torch.tensor([1.5, 0.0, 0.5]).view(1, 1, 1, 3)
    assert math.isinf(capsule_time_of_impact(miss, move, a, b, torch.tensor([[[0.1]]])).item())
    toi = box_time_of_impact(
        start,
        move,
        torch.zeros(1, 1, 1, 3),
        torch.eye(3).view(1, 1, 1, 3, 3),
        torch.tensor([0.6, 0.1, 0.2]).view(1, 1, 1, 3),
    )
    assert toi.item() == pytest.approx(0.3, abs=1e-6)


# ---------------------------------------------------------------- forces


@pytest.mark.parametrize("backend", BACKENDS)
def test_hanging_tube_pin_force_equals_weight(backend):
    scene = hanging_tube(params=ClothParams(damping=3.0), backend=backend)
    state, force = scene.hold_for(80, 20, lambda f: f["pin_force"][0])
    weight = scene.solver.model.cloth_mass.item() * G
    assert force[2].item() == pytest.approx(-weight, rel=0.05)  # pulls the gripper down
    assert force.norm().item() == pytest.approx(weight, rel=0.05)
    assert force[:2].norm().item() < 0.05 * weight
    assert state["vel"].norm(dim=-1).max().item() < 0.05  # settled


@pytest.mark.parametrize("backend", BACKENDS)
def test_draped_sheet_rests_its_weight_on_the_capsule(backend):
    scene = draped_sheet(params=ClothParams(damping=3.0), backend=backend)
    state, force = scene.hold_for(60, 15, lambda f: f["contact_force"][0, 0])
    weight = scene.solver.model.cloth_mass.item() * G
    # the cloth pushes the capsule down with the weight it carries (all of it: no ground)
    assert -force[2].item() == pytest.approx(weight, rel=0.10)
    assert state["pos"][0, :, 2].min().item() < -0.05  # it really drapes over the sides
    assert min_capsule_distance(state["pos"], scene.colliders) > 0.0


# (backend, elbow bend, pull per step); the torch backend at 2 cm/step only (its 60 steps
# take seconds; the backends agree in test_cpp_backend_steps_like_torch)
ELBOW_CASES = [
    *[(backend, bend, 0.02) for backend in BACKENDS for bend in (45.0, 90.0)],
    ("cpp", 45.0, 0.05),
    pytest.param(
        "cpp",
        90.0,
        0.05,
        marks=pytest.mark.xfail(
            strict=True,
            raises=AssertionError,
            reason="known limit (docs/cloth.md): pulled 5 cm/step into a 90 deg elbow, a particle "
            "gets inside the forearm from step 36 (358 N, 24x the env's safety stop), up to "
            "32 mm deep by step 60",
        ),
    ),
]


@pytest.mark.parametrize(("backend", "bend_deg", "speed"), ELBOW_CASES)
def test_sleeve_snags_on_bent_elbow_without_tunnelling(backend, bend_deg, speed):
    """Pulling a sleeve straight along the forearm into a bent elbow for 60 steps: the
    body force rises in every 5-step window, and every particle keeps at least half its
    margin from the limbs (none gets inside)."""
    scene = sleeve_on_bent_arm(bend_deg=bend_deg, n_around=16, n_along=14, backend=backend)
    state = scene.state
    for _ in range(5):
        state, _ = scene.hold(state)
    thickness = scene.solver.model.params_list[0].thickness
    body_force = []
    for step in range(60):
        target = state["target_pos"] + torch.tensor([speed, 0.0, 0.0])
        state, forces = scene.solver.step(state, target, state["target_quat"], scene.colliders)
        body_force.append(forces["contact_force_mag"].sum().item())
        gap = min_capsule_distance(state["pos"], scene.colliders)
        assert gap > 0.5 * thickness, f"step {step}: a particle {1e3 * gap:.1f} mm from a limb"
    windows = torch.tensor(body_force).view(12, 5).mean(-1)
    assert torch.all(windows[1:] > windows[:-1] + 5.0), windows  # keeps rising
    assert body_force[-1] > 150.0
    # the gripper stays outside the arm, held back by the snag
    gripper_gap = min_capsule_distance(state["grip_pos"].view(1, 1, 3), scene.colliders)
    assert gripper_gap > -thickness
    assert (state["target_pos"] - state["grip_pos"]).norm().item() > 0.5


def _sheet_on_incline(tilt_deg: float, backend: str) -> tuple[ClothSolver, Colliders, Tensor]:
    """A free 20 cm sheet just above the top face of a wide box tilted ``tilt_deg`` about
    y; returns the solver, the box and the face's outward normal."""
    prm = ClothParams()
    ang = math.radians(tilt_deg)
    c, s = math.cos(ang), math.sin(ang)
    rot = torch.tensor([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    half = torch.tensor([1.0, 0.5, 0.05])  # room to slide for the whole test
    sheet = grid_mesh(0.2, 0.2, 9, 9)
    lift = torch.tensor([0.0, 0.0, half[2] + prm.thickness + 0.002])
    mesh = ClothMesh.from_triangles((sheet.vertices + lift) @ rot.T, sheet.triangles)
    model = ClothModel.from_meshes(mesh, torch.zeros(0, dtype=torch.long), prm, num_envs=1)
    box = Colliders.build(1, boxes=(torch.zeros(1, 1, 3), rot.view(1, 1, 3, 3), half.view(1, 1, 3)))
    return ClothSolver(model, backend=backend), box, rot[:, 2]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("tilt_deg", [15.0, 24.0, 29.0, 35.0])
def test_friction_on_an_incline_is_coulomb(tilt_deg, backend):
    # the box's force on a sheet resting on its tilted top face, split into the part
    # along the face's normal and the friction along it: below tan = mu_s the sheet
    # sticks and friction carries the weight's slope part; above it, the sheet slides
    # and friction is mu_k times the normal force
    solver, box, normal = _sheet_on_incline(tilt_deg, backend)
    prm = solver.model.params_list[0]
    weight = solver.model.cloth_mass.item() * G
    ang = math.radians(tilt_deg)
    state, f_n, f_t, slip = solver.init_state(), [], [], []
    for step in range(6):
        state, forces = solver.step(state, state["target_pos"], state["target_quat"], box)
        on_cloth = -forces["contact_force"][0, 0]
        along = on_cloth @ normal
        if step >= 2:  # landed in the first step
            f_n.append(along.item())
            f_t.append((on_cloth - along * normal).norm().item())
            slip.append(state["vel"][0].mean(0).norm().item())
    f_n, f_t = torch.tensor(f_n), torch.tensor(f_t)
    assert torch.all(f_t <= prm.friction_static * f_n + 1e-3 * weight)
    torch.testing.assert_close(f_n, torch.full_like(f_n, weight * math.cos(ang)), rtol=0.02, atol=0)
    if math.tan(ang) < prm.friction_static:
        torch.testing.assert_close(
            f_t, torch.full_like(f_t, weight * math.sin(ang)), rtol=0.02, atol=0
        )
        assert max(slip) < 1e-3
    else:
        ratio = f_t / f_n
        torch.testing.assert_close(
            ratio, torch.full_like(ratio, prm.friction_dynamic), atol=0.01, rtol=0
        )
        assert slip[-1] > slip[0] > 0.1  # sliding down, faster and faster


# ---------------------------------------------------------------- robustness


def test_random_pin_motion_is_stable():
    scene = sleeve_on_bent_arm(num_envs=8, n_around=12, n_along=10)
    gen = torch.Generator().manual_seed(1)
    for _ in range(3):  # short episodes from rest
        state = scene.state
        for _ in range(12):
            pos, quat = random_pin_motion(state, gen, max_translation=0.05, max_rotation_deg=10)
            state, forces = scene.solver.step(state, pos, quat, scene.colliders)
            assert torch.isfinite(state["pos"]).all()
            assert torch.isfinite(forces["contact_force_mag"]).all()
        assert state["vel"].norm(dim=-1).max().item() < 5.0  # well below the 10 m/s cap


def test_batch_independence():
    batched = sleeve_on_bent_arm(num_envs=8, n_around=12, n_along=10)
    single = sleeve_on_bent_arm(num_envs=1, n_around=12, n_along=10)
    gen = torch.Generator().manual_seed(2)
    state_b, state_s = batched.state, single.state
    for _ in range(8):
        pos, quat = random_pin_motion(state_b, gen, 0.05, 10.0)
        state_b, f_b = batched.solver.step(state_b, pos, quat, batched.colliders)
        state_s, f_s = single.solver.step(state_s, pos[5:6], quat[5:6], single.colliders)
        torch.testing.assert_close(state_b["pos"][5:6], state_s["pos"], atol=1e-6, rtol=0)
        torch.testing.assert_close(
            f_b["contact_force"][5:6], f_s["contact_force"], atol=1e-4, rtol=1e-5
        )


@pytest.mark.parametrize("backend", BACKENDS)
def test_worker_threads_step_chunks_like_one_solver(backend):
    scene = sleeve_on_bent_arm(num_envs=5, n_around=12, n_along=10, backend=backend)
    threaded = ClothSolver(scene.solver.model, workers=2, backend=backend)
    assert [(lo, hi) for lo, hi, _ in threaded._impl.parts] == [(0, 2), (2, 5)]
    gen = torch.Generator().manual_seed(3)
    state_1 = state_2 = scene.state
    for _ in range(6):
        pos, quat = random_pin_motion(state_1, gen, 0.05, 10.0)
        state_1, f_1 = scene.solver.step(state_1, pos, quat, scene.colliders)
        state_2, f_2 = threaded.step(state_2, pos, quat, scene.colliders)
    assert state_2.batch_size == (5,) and f_2.batch_size == (5,)
    torch.testing.assert_close(state_2, state_1, atol=0, rtol=0)
    torch.testing.assert_close(f_2, f_1, atol=0, rtol=0)
    with pytest.raises(ValueError, match="workers"):
        ClothSolver(scene.solver.model, workers=0)


def test_different_garments_share_a_batch():
    meshes = [tube_mesh(0.07, 0.3, 12, 8), grid_mesh(0.3, 0.3, 9, 9)]
    pins = [torch.tensor([0, 1]), torch.tensor([0, 1, 2])]
    params = [ClothParams(), ClothParams(density=0.3, stiffness_scale=0.5)]
    model = ClothModel.from_meshes(meshes, pins, params)
    assert model.num_particles == 96 and model.num_pins == 3
    solver = ClothSolver(model)
    state = solver.init_state()
    for _ in range(30):
        state, forces = solver.step(
            state, state["target_pos"], state["target_quat"], Colliders.build(2)
        )
    assert torch.isfinite(state["pos"]).all()
    # padding particles never move
    torch.testing.assert_close(state["pos"][1, 81:], model.rest_positions[1, 81:])
    assert (forces["pin_force"][:, 2] < 0).all()


def _mixed_batch() -> tuple[list[ClothMesh], list[torch.Tensor], list[ClothParams]]:
    """A sleeve around the bent arm's forearm, a sheet over it and a tethered, finer
    sleeve: different particle, pin and constraint counts, one with tethers."""
    sleeve = tube_mesh(0.075, 0.3, 12, 10)
    sleeve = ClothMesh.from_triangles(
        sleeve.vertices - torch.tensor([0.08, 0, 0]), sleeve.triangles
    )
    sheet = grid_mesh(0.3, 0.3, 9, 9)
    sheet = ClothMesh.from_triangles(sheet.vertices + torch.tensor([0.1, 0, 0.06]), sheet.triangles)
    fine = tube_mesh(0.07, 0.25, 14, 9)
    fine = ClothMesh.from_triangles(fine.vertices - torch.tensor([0.05, 0, 0]), fine.triangles)
    meshes = [sleeve, sheet, fine]
    pins = [torch.tensor([108, 109, 119]), torch.tensor([0, 1]), torch.tensor([112, 113, 114, 125])]
    params = [
        ClothParams(),
        ClothParams(density=0.3, stiffness_scale=0.5),
        ClothParams(tether_slack=0.05),
    ]
    return meshes, pins, params


def _assert_same_model(a: ClothModel, b: ClothModel) -> None:
    for name, value in vars(a).items():
        other = getattr(b, name)
        if isinstance(value, torch.Tensor | TensorDict):
            torch.testing.assert_close(other, value, atol=0, rtol=0, msg=name)
        else:
            assert other == value, name


@pytest.mark.parametrize("backend", BACKENDS)
def test_stacked_single_env_models_step_like_one_built_batch(backend):
    meshes, pins, params = _mixed_batch()
    built = ClothModel.from_meshes(meshes, pins, params, num_particles=130, num_pins=5)
    envs = zip(meshes, pins, params, strict=True)
    singles = [ClothModel.from_meshes(*env, num_envs=1) for env in envs]
    stacked = ClothModel.stack(singles, num_particles=130, num_pins=5)
    _assert_same_model(stacked, built)
    assert (stacked.num_particles, stacked.num_pins) == (130, 5)
    solvers = [ClothSolver(m, backend=backend) for m in (built, stacked)]
    cols, _ = bent_arm(3)
    gen = torch.Generator().manual_seed(7)
    states = [s.init_state() for s in solvers]
    for _ in range(4):
        pos, quat = random_pin_motion(states[0], gen, 0.05, 10.0)
        out = [s.step(state, pos, quat, cols) for s, state in zip(solvers, states, strict=True)]
        torch.testing.assert_close(out[1], out[0], atol=0, rtol=0)
        states = [o[0] for o in out]


def test_stack_inverts_chunk_and_checks_padding():
    meshes, pins, params = _mixed_batch()
    model = ClothModel.from_meshes(meshes, pins, params)
    _assert_same_model(ClothModel.stack([model.chunk(0, 1), model.chunk(1, 3)]), model)
    _assert_same_model(ClothModel.stack([model.chunk(0, 2), model.chunk(2, 3)]), model)
    with pytest.raises(ValueError, match="num_particles"):
        ClothModel.stack([model], num_particles=model.num_particles - 1)
    with pytest.raises(ValueError, match="num_pins"):
        ClothModel.stack([model], num_pins=3)
    with pytest.raises(ValueError, match="num_particles"):
        ClothModel.from_meshes(meshes, pins, params, num_particles=100)
    with pytest.raises(ValueError, match="at least one"):
        ClothModel.stack([])


def test_nan_input_raises_naming_env_and_keeps_state():
    scene = sleeve_on_bent_arm(num_envs=4, n_around=12, n_along=10)
    state = scene.state
    before = state.clone()
    target = state["target_pos"].clone()
    target[2, 1] = math.nan
    with pytest.raises(ValueError, match=r"env\(s\) \[2\]"):
        scene.solver.step(state, target, state["target_quat"], scene.colliders)
    quat = state["target_quat"].clone()
    quat[3, 0] = math.inf
    with pytest.raises(ValueError, match=r"env\(s\) \[3\]"):
        scene.solver.step(state, state["target_pos"], quat, scene.colliders)
    fields = scene.colliders.__dict__.items()  # a still scene's velocities are None
    bad = Colliders(**{k: v if v is None else v.clone() for k, v in fields})
    bad.capsule_radius[1, 0] = math.nan
    with pytest.raises(ValueError, match=r"capsule_radius is NaN/inf in env\(s\) \[1\]"):
        scene.solver.step(state, state["target_pos"], state["target_quat"], bad)
    with pytest.raises(ValueError, match="shape"):
        scene.solver.step(state, state["target_pos"][:2], state["target_quat"], scene.colliders)
    assert (state == before).all()
    # the other envs step on normally afterwards
    state, _ = scene.hold(state)
    assert torch.isfinite(state["pos"]).all()


def test_partial_reset_from_cached_states():
    scene = sleeve_on_bent_arm(num_envs=4, n_around=12, n_along=10)
    cached = scene.state
    state = cached
    gen = torch.Generator().manual_seed(3)
    for _ in range(3):
        state, _ = scene.solver.step(state, *random_pin_motion(state, gen), scene.colliders)
    reset = torch.tensor([True, False, True, False])
    state = state.clone()
    state[reset] = cached[reset]
    assert (state[0] == cached[0]).all()
    assert not torch.equal(state["pos"][1], cached["pos"][1])


def test_grasped_patch_follows_commanded_rotation():
    scene = hanging_tube(params=ClothParams(damping=3.0))
    state = scene.state
    quarter = torch.tensor([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    for _ in range(20):
        state, _ = scene.solver.step(state, state["target_pos"], quarter, scene.colliders)
    pins = scene.solver.model.pin_index[0]
    rim = state["pos"][0, pins] - state["grip_pos"][0]
    # the patch started along +-y around the gripper: after 90 deg about z it lies along x
    spread = rim[:, :2].abs().amax(0)
    assert spread[0] > 3 * spread[1]


def test_tethers_limit_stretch():
    loose = hanging_tube(params=ClothParams(damping=3.0))
    tight = hanging_tube(params=ClothParams(damping=3.0, tether_slack=0.02))
    lengths = []
    for scene in (loose, tight):
        state = scene.state
        for _ in range(40):
            state, forces = scene.hold(state)
        lengths.append(-state["pos"][0, :, 2].min().item())
    assert lengths[1] < lengths[0]
    assert lengths[1] < 0.5 * 1.06 + 0.07 * 2  # rest length (+ slack), plus the rim tilt


def test_compiled_matches_eager():
    scene = sleeve_on_bent_arm(num_envs=2, n_around=8, n_along=5)
    compiled = ClothSolver(scene.solver.model, compile=True)
    gen = torch.Generator().manual_seed(4)
    pos, quat = random_pin_motion(scene.state, gen)
    s_e, f_e = scene.solver.step(scene.state, pos, quat, scene.colliders)
    s_c, f_c = compiled.step(scene.state, pos, quat, scene.colliders)
    torch.testing.assert_close(s_c["pos"], s_e["pos"], atol=1e-5, rtol=0)
    torch.testing.assert_close(f_c["pin_force"], f_e["pin_force"], atol=1e-3, rtol=1e-4)


def _arm_and_box(num_envs: int) -> Colliders:
    """The bent arm's capsules plus a tilted box under the forearm (a table)."""
    arm, _ = bent_arm(num_envs)
    rot = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.96, -0.28], [0.0, 0.28, 0.96]])
    return Colliders.build(
        num_envs,
        capsules=(arm.capsule_a, arm.capsule_b, arm.capsule_radius),
        boxes=(
            torch.tensor([0.1, 0.0, -0.16]).expand(num_envs, 1, 3),
            rot.expand(num_envs, 1, 3, 3),
            torch.tensor([0.3, 0.3, 0.05]).expand(num_envs, 1, 3),
        ),
    )


def _swung(cols: Colliders, step: int, deg_per_step: float) -> Colliders:
    """``cols`` with the arm's capsules (0, 1: forearm, upper arm) turned about the
    shoulder, around world y, by ``deg_per_step`` per step, ``step`` steps on."""
    ang = math.radians(deg_per_step * step)
    c, s = math.cos(ang), math.sin(ang)
    rot = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    shoulder = cols.capsule_b[:, 1:2]
    a, b = cols.capsule_a.clone(), cols.capsule_b.clone()
    a[:, :2] = shoulder + (a[:, :2] - shoulder) @ rot.T
    b[:, :2] = shoulder + (b[:, :2] - shoulder) @ rot.T
    return replace(cols, capsule_a=a, capsule_b=b)


# torch and C++ stepped from the same states: (params, solver keywords, mixed garments
# padded to 130 particles and 5 pins, whether the keep-sides rule undoes motion, degrees
# the arm swings about its shoulder per step)
CPP_CASES = {
    "sleeves": (ClothParams(), {}, False, False, 0.0),
    "tethers": (ClothParams(tether_slack=0.05), {}, False, False, 0.0),
    "40_substeps_2_iterations": (
        ClothParams(),
        {"substeps": 40, "iterations": 2},
        False,
        False,
        0.0,
    ),
    "mixed_garments_padded": (None, {}, True, False, 0.0),
    # held rigidly (compliance 0), the sleeves are dragged over the limbs: the keep-sides
    # rule has to undo faces crossing an axis
    "rigid_grip": (ClothParams(grip_stiffness=math.inf), {}, False, True, 0.0),
    # moving colliders: the arm swings down through the sleeve, its hand at 0.5 m/s
    "moving_arm": (ClothParams(), {}, False, True, -5.0),
    "moving_arm_rigid_grip": (ClothParams(grip_stiffness=math.inf), {}, False, True, -5.0),
}


@pytest.mark.parametrize("case", list(CPP_CASES))
def test_cpp_backend_steps_like_torch(case):
    # same states in, same states and forces out (to float rounding) and the same count
    # of keep-sides undos, step after step, with the gripper swept into limbs and cloth
    # on a box, the arm still or swinging
    params, solver_kw, mixed, undoes, swing = CPP_CASES[case]
    if mixed:
        meshes, pins, params = _mixed_batch()
        model = ClothModel.from_meshes(meshes, pins, params, num_particles=130, num_pins=5)
    else:
        model = sleeve_on_bent_arm(num_envs=3, n_around=12, n_along=10, params=params).solver.model
    torch_, cpp = (ClothSolver(model, backend=b, **solver_kw) for b in BACKENDS)
    assert cpp.backend == "cpp" and torch_.backend == "torch"
    still = _arm_and_box(3)
    cols = still
    gen = torch.Generator().manual_seed(5)
    state = torch_.init_state()
    undone = 0.0
    for step in range(8):
        if swing:
            cols = _swung(still, step + 1, swing).moved_from(_swung(still, step, swing), cpp.dt)
        pos, quat = random_pin_motion(state, gen, 0.05, 10.0)
        pos = pos - torch.tensor([0.0, 0.0, 0.03])  # down, towards the box
        s_t, f_t = torch_.step(state, pos, quat, cols)
        s_c, f_c = cpp.step(state, pos, quat, cols)
        h = cpp.dt / cpp.substeps  # rounding can flip a contact from sticking to sliding
        for key, atol in (
            ("pos", 2e-4),
            ("vel", 2e-4 / h),
            ("grip_pos", 2e-4),
            ("grip_vel", 2e-4 / h),
        ):
            torch.testing.assert_close(s_c[key], s_t[key], atol=atol, rtol=0)
        for key in ("pin_force", "contact_force", "contact_force_mag"):
            torch.testing.assert_close(f_c[key], f_t[key], atol=2e-2, rtol=1e-3)
        torch.testing.assert_close(f_c["sides_undone"], f_t["sides_undone"], atol=0, rtol=0)
        undone += f_t["sides_undone"].sum().item()
        state = s_t
    assert f_t["contact_force_mag"][:, 3].sum() > 0.1  # the box carries cloth
    assert (undone > 0) == undoes, undone


@pytest.mark.parametrize("backend", BACKENDS)
def test_capsules_moving_at_zero_speed_step_like_static_ones(backend):
    # the moving-collider path (relative sweeps, friction and keep-sides) reduces to the
    # static one bit for bit when nothing moves
    scene = sleeve_on_bent_arm(num_envs=2, n_around=12, n_along=10)
    solver = ClothSolver(scene.solver.model, backend=backend)
    still = _arm_and_box(2)
    gen = torch.Generator().manual_seed(1)
    state = solver.init_state()
    for _ in range(3):
        pos, quat = random_pin_motion(state, gen, 0.05, 10.0)
        s_static, f_static = solver.step(state, pos, quat, still)
        s_moving, f_moving = solver.step(state, pos, quat, still.moved_from(still, solver.dt))
        torch.testing.assert_close(s_moving, s_static, atol=0, rtol=0)
        torch.testing.assert_close(f_moving, f_static, atol=0, rtol=0)
        state = s_static


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_fast_swinging_arm_carries_its_sleeve_without_tunnelling(backend):
    # the arm swings 5 degrees a step (its hand at 0.5 m/s, 1.2 mm a substep): the sleeve
    # on it stays outside every capsule
    scene = sleeve_on_bent_arm(num_envs=1, n_around=12, n_along=10)
    solver = ClothSolver(scene.solver.model, backend=backend)
    still = bent_arm(1)[0]
    state = solver.init_state()
    for step in range(10):
        cols = _swung(still, step + 1, -5.0).moved_from(_swung(still, step, -5.0), solver.dt)
        state, _ = solver.step(state, state["target_pos"], state["target_quat"], cols)
        dist, _ = capsule_sdf(
            state["pos"].unsqueeze(2), cols.capsule_a.unsqueeze(1), cols.capsule_b.unsqueeze(1),
            cols.capsule_radius.unsqueeze(1),
        )  # fmt: skip
        assert dist.amin() > -2e-3, (step, dist.amin())


@pytest.mark.parametrize("change", ["swap", "drop"])
def test_native_structs_must_match_the_cpp_ones(monkeypatch, change):
    import ctypes

    from fcvp_rl.envs.cloth import cpp_backend

    lib = cpp_backend.library()  # loading checks the layout
    layout = cpp_backend._layout(cpp_backend._Model, cpp_backend._Step)
    assert lib.fcvp_cloth_layout().decode() == layout
    # a one-sided change (fields in another order, one missing) fails loudly on loading,
    # and the solver does not fall back to torch on it
    fields = list(cpp_backend._Step._fields_)
    fields = [fields[1], fields[0], *fields[2:]] if change == "swap" else fields[:-1]
    step = type("_Step", (ctypes.Structure,), {"_fields_": fields})
    monkeypatch.setattr(cpp_backend, "_Step", step)
    monkeypatch.setattr(cpp_backend, "_library", None)
    with pytest.raises(cpp_backend.CppLayoutError, match="Step"):
        cpp_backend.library()
    model = sleeve_on_bent_arm(num_envs=1, n_around=8, n_along=5).solver.model
    with pytest.raises(cpp_backend.CppLayoutError):
        ClothSolver(model, backend="cpp")


def test_cpp_source_takes_the_shared_constants_from_python():
    import shutil
    import subprocess

    from fcvp_rl.envs.cloth import cpp_backend
    from fcvp_rl.envs.cloth.constants import CPP_DEFINES, SIDE_PASSES

    assert f"-DFCVP_SIDE_PASSES={SIDE_PASSES}" in cpp_backend.FLAGS
    assert all(f"-D{k}={v}" in cpp_backend.FLAGS for k, v in CPP_DEFINES.items())
    compiler = shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        pytest.skip("no C++ compiler")
    bare = subprocess.run(
        [compiler, "-fsyntax-only", "-std=c++17", str(cpp_backend.SOURCE)],
        capture_output=True,
        text=True,
    )
    assert bare.returncode != 0 and "constants.py" in bare.stderr


def test_cpp_backend_falls_back_to_torch_without_a_compiler(monkeypatch, tmp_path):
    from fcvp_rl.envs.cloth import cpp_backend

    monkeypatch.setattr(cpp_backend, "_library", None)
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("FCVP_RL_CACHE", str(tmp_path))
    scene = sleeve_on_bent_arm(num_envs=1, n_around=8, n_along=5)
    with pytest.warns(RuntimeWarning, match="C\\+\\+ cloth substeps unavailable"):
        solver = ClothSolver(scene.solver.model, backend="cpp")
    assert solver.backend == "torch"
    state, _ = solver.step(
        scene.state, scene.state["target_pos"], scene.state["target_quat"], scene.colliders
    )
    assert torch.isfinite(state["pos"]).all()
    with pytest.raises(ValueError, match="backend"):
        ClothSolver(scene.solver.model, backend="warp")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu():
    cpu = sleeve_on_bent_arm(num_envs=2, n_around=12, n_along=10)
    gpu = sleeve_on_bent_arm(num_envs=2, n_around=12, n_along=10, device="cuda")
    s_c, s_g = cpu.state, gpu.state
    for _ in range(5):
        target = s_c["target_pos"] + torch.tensor([0.02, 0.0, 0.0])
        s_c, _ = cpu.solver.step(s_c, target, s_c["target_quat"], cpu.colliders)
        s_g, _ = gpu.solver.step(s_g, target.cuda(), s_g["target_quat"], gpu.colliders)
    torch.testing.assert_close(s_g["pos"].cpu(), s_c["pos"], atol=1e-3, rtol=0)


def _poke_sheet(
    edge_collision: bool, steps: int = 25, backend: str = "torch"
) -> tuple[list[int], list[float]]:
    """A hanging sheet (3 cm edges) pulled onto the rounded tip of a 1.2 cm rod aimed
    between its particles: faces the rod's axis passes through, body force, per step."""
    grid = grid_mesh(0.3, 0.3, 11, 11)
    verts = torch.stack([torch.zeros(len(grid.vertices)), *grid.vertices[:, :2].T], -1)
    mesh = ClothMesh.from_triangles(verts, grid.triangles)
    top = torch.nonzero(verts[:, 2] > 0.149).flatten()
    model = ClothModel.from_meshes(mesh, top, ClothParams(stretch_modulus=300.0), num_envs=1)
    solver = ClothSolver(model, edge_collision=edge_collision, backend=backend)
    a, b = torch.tensor([[[0.062, 0.015, 0.015]]]), torch.tensor([[[0.6, 0.015, 0.015]]])
    rod = Colliders.build(1, capsules=(a, b, torch.full((1, 1), 0.012)))
    state, crossed, force = solver.init_state(), [], []
    for _ in range(steps):
        target = state["target_pos"] + torch.tensor([[0.02, 0.0, 0.0]])
        state, forces = solver.step(state, target, state["target_quat"], rod)
        x = state["pos"][0][mesh.triangles]  # (T, 3 corners, 3)
        hit = segment_crosses_triangle(a[0, 0], b[0, 0] - a[0, 0], *x.unbind(1))
        crossed.append(int(hit.sum()))
        force.append(forces["contact_force_mag"].sum().item())
    return crossed, force


@pytest.mark.parametrize("backend", BACKENDS)
def test_thin_rod_tip_tents_cloth_instead_of_slipping_between_particles(backend):
    # particle collision alone: the rod slides between particles, touching none
    crossed, force = _poke_sheet(edge_collision=False, backend=backend)
    assert crossed[-1] > 0 and max(force) < 0.05
    # edges and faces collide too: the sheet tents over the tip and the load keeps rising
    crossed, force = _poke_sheet(edge_collision=True, backend=backend)
    assert max(crossed) == 0
    assert force[-1] > 2.0 and force[-1] > force[-10] > force[5]


def test_keep_sides_tests_the_face_at_a_thin_limb_among_many_longer_ones():
    # 200 faces; the right half is stretched 3x, so more than 64 faces have longer
    # edges than the one a 1 cm rod's axis passes through near the left edge
    mesh = grid_mesh(0.3, 0.3, 11, 11)
    model = ClothModel.from_meshes(mesh, torch.tensor([0]), num_envs=1)
    solver = TorchBackend(model, StepConfig())
    pos = mesh.vertices.clone()
    pos[:, 0] = torch.where(pos[:, 0] > 0, 3 * pos[:, 0], pos[:, 0])
    centroid = pos[mesh.triangles].mean(1)
    pierced = int((centroid[:, :2] - torch.tensor([-0.14, 0.0])).norm(dim=-1).argmin())
    tip = centroid[pierced]
    rod = Colliders.build(
        1,
        capsules=(
            (tip - torch.tensor([0.0, 0.0, 0.2])).view(1, 1, 3),
            (tip + torch.tensor([0.0, 0.0, 0.2])).view(1, 1, 3),
            torch.full((1, 1), 0.01),
        ),
    )
    cols = (
        rod.capsule_a.permute(2, 0, 1),
        rod.capsule_b.permute(2, 0, 1),
        rod.capsule_radius,
        rod.capsule_active,
    )
    soa = pos.T.unsqueeze(1)  # (3, B=1, P)
    flat = solver._face_candidates(soa, soa, cols)
    crossing = solver._crossings(soa, cols, flat)
    assert crossing.sum() == 1
    corners = flat.view(-1, 3)[crossing[0].any(-1)]
    assert set(corners.flatten().tolist()) == set(mesh.triangles[pierced].tolist())


def test_keep_sides_candidates_hold_every_face_crossing_at_any_mix_of_old_and_new():
    # the undo passes test faces whose corners are partly back at the substep's start:
    # candidates ranked once, for x and xp together, must hold every face crossing then
    mesh = grid_mesh(0.3, 0.3, 31, 31)  # 1800 faces, 64 candidates
    model = ClothModel.from_meshes(mesh, torch.tensor([0]), num_envs=1)
    solver = TorchBackend(model, StepConfig())
    gen = torch.Generator().manual_seed(0)
    x = mesh.vertices.T.unsqueeze(1).clone()  # (3, 1, P)
    xp = x + torch.tensor([0.03, 0.0, 0.0]).view(3, 1, 1)
    xp = xp + 0.005 * torch.randn(x.shape, generator=gen)
    rods = [((dx, dy, -0.2), (dx + 0.05, dy, 0.2)) for dx, dy in [(-0.1, 0.0), (0.05, 0.08)]]
    rod = Colliders.build(
        1,
        capsules=(
            torch.tensor([r[0] for r in rods]).view(1, 2, 3),
            torch.tensor([r[1] for r in rods]).view(1, 2, 3),
            torch.full((1, 2), 0.01),
        ),
    )
    cols = tuple(
        t.permute(2, 0, 1) if t.dim() == 3 else t
        for t in (rod.capsule_a, rod.capsule_b, rod.capsule_radius, rod.capsule_active)
    )
    flat = solver._face_candidates(x, xp, cols)
    every = model.faces.reshape(1, -1)
    for _ in range(50):
        back = torch.rand(1, x.shape[-1], generator=gen) < 0.5
        out = torch.where(back.unsqueeze(0), x, xp)
        crossing = solver._crossings(out, cols, every)[0].any(-1)
        crossed = {tuple(f) for f in model.faces[0][crossing].tolist()}
        assert crossed, "each rod passes through the sheet"
        assert crossed <= {tuple(f) for f in flat.view(-1, 3).tolist()}


def test_segment_capsule_distance_matches_dense_sampling():
    gen = torch.Generator().manual_seed(0)
    p, q, a, b = (torch.rand(200, 3, generator=gen) for _ in range(4))
    radius = torch.full((200,), 0.1)
    dist, normal, s = segment_capsule_sdf(p, q, a, b, radius)
    u = torch.linspace(0, 1, 401).view(1, -1, 1)
    samples = p.unsqueeze(1) + u * (q - p).unsqueeze(1)  # (200, 401, 3)
    dense, _ = capsule_sdf(samples, a.unsqueeze(1), b.unsqueeze(1), radius.unsqueeze(1))
    torch.testing.assert_close(dist, dense.amin(1), atol=2e-3, rtol=0)
    # the normal points from the axis to the segment's closest point
    closest = p + s.unsqueeze(-1) * (q - p)
    d_closest, n_closest = capsule_sdf(closest, a, b, radius)
    torch.testing.assert_close(d_closest, dist, atol=1e-4, rtol=0)
    torch.testing.assert_close(normal, n_closest, atol=1e-3, rtol=0)
