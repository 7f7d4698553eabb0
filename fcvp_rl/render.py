"""``fcvp-rl render``: simulate a cloth scene and render it to a GIF.

The GIF shows the cloth, the colliders and the gripper in 3D beside a panel of
the force on the body and at the gripper over time, with the threshold line.
Per-step forces go to ``forces.csv`` beside it, the last frame to a PNG.
"""

from __future__ import annotations

import csv
import logging
import math
from pathlib import Path

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.envs.cloth import ClothParams
from fcvp_rl.envs.cloth.scenes import Scene, sleeve_on_bent_arm

log = logging.getLogger(__name__)


def gripper_path(scene: Scene, kind: str, speed: float, steps: int) -> torch.Tensor:
    """Gripper targets ``(steps, 3)`` moving ``speed`` metres per step.

    ``straight`` pulls along the forearm into the elbow; ``follow`` keeps the
    gripper at the sleeve's radius on the outside of the bend, along the
    forearm and then up the upper arm.
    """
    start = scene.state["target_pos"][0]
    if kind == "straight":
        return start + speed * torch.arange(1, steps + 1).unsqueeze(-1) * torch.tensor(
            [1.0, 0.0, 0.0]
        )
    if kind != "follow":
        raise ValueError(f"scene.path must be 'follow' or 'straight', got {kind!r}")
    info = scene.info
    elbow, shoulder = info["elbow"], info["shoulder"]
    up = shoulder - elbow
    up = up / up.norm()
    ang = math.radians(info["bend_deg"])
    n_fore = torch.tensor([0.0, 0.0, 1.0])
    n_upper = torch.tensor([-math.sin(ang), 0.0, math.cos(ang)])
    corner = n_fore + n_upper
    d = info["sleeve_radius"]
    waypoints = torch.stack(
        [
            start,
            elbow + d * corner / corner.norm(),
            shoulder - 0.06 * up + d * n_upper,
        ]
    )
    seg = waypoints[1:] - waypoints[:-1]
    cum = torch.cat([torch.zeros(1), seg.norm(dim=-1).cumsum(0)])
    s = (speed * torch.arange(1, steps + 1)).clamp(max=float(cum[-1]))
    k = (torch.searchsorted(cum, s, right=True) - 1).clamp(max=len(seg) - 1)
    frac = (s - cum[k]) / (cum[k + 1] - cum[k])
    return waypoints[k] + frac.unsqueeze(-1) * seg[k]


def simulate(cfg: DictConfig) -> tuple[Scene, dict[str, list]]:
    """Runs the scene; returns it and per-step positions and forces (env 0)."""
    params = ClothParams(**OmegaConf.to_container(cfg.cloth, resolve=True))
    sc = cfg.scene
    scene = sleeve_on_bent_arm(
        bend_deg=sc.bend_deg,
        n_around=sc.n_around,
        n_along=sc.n_along,
        params=params,
        substeps=cfg.solver.substeps,
        iterations=cfg.solver.iterations,
        compile=cfg.solver.compile,
    )
    path = gripper_path(scene, sc.path, sc.speed, sc.steps)
    state = scene.state
    record = {"pos": [], "grip": [], "target": [], "body_force": [], "grip_force": []}
    quat = state["target_quat"]
    targets = [state["target_pos"][0]] * sc.settle_steps + list(path)
    for target in tqdm(targets, desc="simulate"):
        state, forces = scene.solver.step(state, target.view(1, 3), quat, scene.colliders)
        record["pos"].append(state["pos"][0].clone())
        record["grip"].append(state["grip_pos"][0].clone())
        record["target"].append(target.clone())
        record["body_force"].append(forces["contact_force_mag"][0].sum().item())
        record["grip_force"].append(forces["pin_force"][0].norm().item())
    return scene, record


def _capsule_surface(a, b, r, n=12):
    axis = b - a
    length = float(axis.norm())
    w = axis / max(length, 1e-9)
    u = torch.linalg.cross(w, torch.tensor([0.0, 0.0, 1.0]))
    if u.norm() < 1e-6:
        u = torch.linalg.cross(w, torch.tensor([0.0, 1.0, 0.0]))
    u = u / u.norm()
    v = torch.linalg.cross(w, u)
    theta = torch.linspace(0, 2 * math.pi, n)
    t = torch.linspace(0, 1, 2)
    ring = r * (torch.cos(theta)[:, None] * u + torch.sin(theta)[:, None] * v)  # (n, 3)
    pts = a + t[None, :, None] * axis + ring[:, None, :]  # (n, 2, 3)
    return pts[..., 0].numpy(), pts[..., 1].numpy(), pts[..., 2].numpy()


def render_gif(scene: Scene, record: dict, cfg: DictConfig, out: Path) -> None:
    """Draws every recorded step into ``out`` (GIF) and the last one beside it (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    tris = scene.mesh.triangles.numpy()
    cols = scene.colliders
    dt = scene.solver.dt
    times = [dt * (i + 1) for i in range(len(record["pos"]))]
    fig = plt.figure(figsize=(10, 4.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    axf = fig.add_subplot(1, 2, 2)
    everything = torch.cat(
        [torch.stack(record["pos"]).reshape(-1, 3), cols.capsule_a[0], cols.capsule_b[0]]
    )
    lo, hi = everything.amin(0) - 0.05, everything.amax(0) + 0.05
    span = float((hi - lo).max())
    centre = (hi + lo) / 2
    writer = PillowWriter(fps=cfg.fps)
    with writer.saving(fig, str(out), dpi=80):
        for i in tqdm(range(len(times)), desc="render"):
            ax3.cla()
            for c in range(cols.num_capsules):
                x, y, z = _capsule_surface(
                    cols.capsule_a[0, c], cols.capsule_b[0, c], float(cols.capsule_radius[0, c])
                )
                ax3.plot_surface(x, y, z, color="tan", alpha=0.35, linewidth=0)
            p = record["pos"][i].numpy()
            ax3.plot_trisurf(
                p[:, 0],
                p[:, 1],
                p[:, 2],
                triangles=tris,
                color="tab:blue",
                alpha=0.75,
                linewidth=0.1,
                edgecolor="navy",
            )
            g, t = record["grip"][i].numpy(), record["target"][i].numpy()
            ax3.scatter(*g, color="red", s=40, label="gripper")
            ax3.scatter(*t, color="black", marker="x", s=30, label="target")
            for k, setter in enumerate((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim)):
                setter(float(centre[k]) - span / 2, float(centre[k]) + span / 2)
            ax3.set_box_aspect((1, 1, 1))
            ax3.view_init(elev=18, azim=-70)
            ax3.set_title(f"t = {times[i]:.1f} s")
            ax3.legend(loc="upper left", fontsize=7)
            axf.cla()
            axf.plot(times[: i + 1], record["body_force"][: i + 1], label="on the body")
            axf.plot(times[: i + 1], record["grip_force"][: i + 1], label="at the gripper")
            axf.axhline(cfg.threshold, color="red", linestyle="--", label="threshold")
            axf.set_xlim(0, times[-1])
            top = max(max(record["body_force"]), max(record["grip_force"]), cfg.threshold)
            axf.set_ylim(0, 1.1 * top)
            axf.set_xlabel("time (s)")
            axf.set_ylabel("force (N)")
            axf.legend(loc="upper left", fontsize=8)
            fig.tight_layout()
            writer.grab_frame()
    fig.savefig(out.with_suffix(".png"), dpi=100)
    plt.close(fig)


def run(cfg: DictConfig) -> Path:
    """Simulates and renders; returns the GIF's path."""
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    scene, record = simulate(cfg)
    with open(out_dir / "forces.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["step", "time_s", "body_force_N", "gripper_force_N"])
        for i, (fb, fg) in enumerate(zip(record["body_force"], record["grip_force"], strict=True)):
            writer.writerow([i, round(scene.solver.dt * (i + 1), 3), f"{fb:.4f}", f"{fg:.4f}"])
    gif = out_dir / cfg.output
    render_gif(scene, record, cfg, gif)
    log.info(
        "peak force on the body %.2f N, at the gripper %.2f N",
        max(record["body_force"]),
        max(record["grip_force"]),
    )
    print(f"wrote {gif}")
    return gif
