"""The cloth solver's reference scenes, measured: the reference table of docs/cloth.md.

Each row is a scene of :mod:`fcvp_rl.envs.cloth.scenes` (what ``tests/test_cloth.py``
asserts on) with the solver's defaults (``substeps=20``, ``iterations=1``, no
tethers) unless a row says otherwise:

- a 0.5 m tube hanging from a 3-particle grasp: pin force against the weight, and
  its stretch under its own weight (mean edge strain, the largest edge stretch);
- a 0.4 m sheet draped on a horizontal capsule: vertical contact force against the
  weight;
- a sleeve pulled straight along the forearm into a bent elbow (45 and 90 degrees,
  with torso) at 2 and 5 cm per step for 60 steps: the body force at the start and
  the end, whether it rose in every 5-step window, and how deep any particle got
  inside a capsule.

    python bench/reference.py
    python bench/reference.py --backend torch
"""

from __future__ import annotations

import argparse

import torch

from fcvp_rl.envs.cloth import ClothParams
from fcvp_rl.envs.cloth.scenes import (
    draped_sheet,
    hanging_tube,
    min_capsule_distance,
    sleeve_on_bent_arm,
)

G = 9.81


def depth_inside(pos: torch.Tensor, colliders) -> float:
    """How far the deepest particle is inside any capsule, m (0 if none is)."""
    return max(0.0, -min_capsule_distance(pos, colliders))


def tube_rows(backend: str, iterations: int) -> list[str]:
    scene = hanging_tube(params=ClothParams(damping=3.0), backend=backend, iterations=iterations)
    state, force = scene.hold_for(80, 20, lambda f: f["pin_force"][0])
    weight = scene.solver.model.cloth_mass.item() * G
    edges = scene.mesh.edges
    rest = (scene.mesh.vertices[edges[:, 0]] - scene.mesh.vertices[edges[:, 1]]).norm(dim=-1)
    pos = state["pos"][0]
    stretch = (pos[edges[:, 0]] - pos[edges[:, 1]]).norm(dim=-1) / rest
    rows = [
        f"tube {weight / G * 1e3:.0f} g hanging (iterations={iterations}): pin force "
        f"{force.norm():.3f} N = {force.norm() / weight:.3f} x weight, "
        f"{-force[2] / force.norm():.3f} of it downwards",
        f"  its stretch: mean edge strain {100 * (stretch.mean() - 1):.1f}%, "
        f"largest edge {stretch.max():.2f}x its rest length",
    ]
    return rows


def sheet_row(backend: str) -> str:
    scene = draped_sheet(params=ClothParams(damping=3.0), backend=backend)
    state, force = scene.hold_for(60, 15, lambda f: f["contact_force"][0, 0])
    weight = scene.solver.model.cloth_mass.item() * G
    return (
        f"sheet draped on a capsule: vertical contact force {-force[2] / weight:.3f} x weight, "
        f"deepest particle {1e3 * depth_inside(state['pos'], scene.colliders):.1f} mm inside"
    )


def sleeve_row(backend: str, bend_deg: float, speed: float, steps: int = 60) -> str:
    scene = sleeve_on_bent_arm(bend_deg=bend_deg, n_around=16, n_along=14, backend=backend)
    state = scene.state
    for _ in range(5):
        state, _ = scene.hold(state)
    body, deepest = [], 0.0
    for _ in range(steps):
        target = state["target_pos"] + torch.tensor([speed, 0.0, 0.0])
        state, forces = scene.solver.step(state, target, state["target_quat"], scene.colliders)
        body.append(forces["contact_force_mag"].sum().item())
        deepest = max(deepest, depth_inside(state["pos"], scene.colliders))
    windows = torch.tensor(body[steps % 5 :]).view(-1, 5).mean(-1)
    rising = bool(torch.all(windows[1:] > windows[:-1]))
    thickness = scene.solver.model.params_list[0].thickness
    return (
        f"sleeve into a {bend_deg:.0f} deg elbow at {100 * speed:.0f} cm/step: body force "
        f"{body[0]:.1f} N -> {body[-1]:.1f} N over {steps} steps, "
        f"{'rising in every' if rising else 'NOT rising in every'} 5-step window; deepest "
        f"particle {1e3 * deepest:.1f} mm inside a capsule (margin {1e3 * thickness:.0f} mm)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["cpp", "torch"], default="cpp")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for iterations in (1, 2):
        print("\n".join(tube_rows(args.backend, iterations)), flush=True)
    print(sheet_row(args.backend), flush=True)
    for speed in (0.02, 0.05):
        for bend in (45.0, 90.0):
            print(sleeve_row(args.backend, bend, speed), flush=True)


if __name__ == "__main__":
    main()
