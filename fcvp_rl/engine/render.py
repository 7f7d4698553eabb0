"""Simulate an episode and render it to a GIF (``fcvp-rl render``: :mod:`fcvp_rl.apps.render`).

By default (``source=env``) one :class:`~fcvp_rl.envs.DressingEnv` episode
(``episode``: garment, region, body) driven by the scripted controller (or random
actions), in the env of ``env`` (a ``configs/env`` set and its options, built and
stepped by :mod:`fcvp_rl.engine.rollout`, as ``fcvp-rl eval`` does); ``source=sleeve`` runs
the cloth solver's reference sleeve-on-a-bent-arm scene. The GIF shows the
cloth, the body and the gripper in 3D, the point cloud the policy sees (env
only) and the forces over time with the threshold lines. Per-step forces go to
``forces.csv`` beside it, the last frame to a PNG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import torch
from matplotlib.animation import PillowWriter
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from fcvp_rl.core.rng import uniform_actions
from fcvp_rl.engine.rollout import schedule_env, schedule_env_options, step_slots
from fcvp_rl.envs import Episode, ScriptedController
from fcvp_rl.envs.cloth import ClothParams
from fcvp_rl.envs.cloth.scenes import Scene, sleeve_on_bent_arm
from fcvp_rl.envs.keys import ACTION_DIM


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


@dataclass
class Recording:
    """What a render draws: per-step cloth, colliders, gripper and forces.

    Attributes:
        triangles: ``(T, 3)`` cloth triangles.
        dt: seconds per step.
        frames: per step ``pos`` ``(P, 3)``, ``capsules`` (a, b, r), ``grip``,
            ``target``, optionally ``cloud`` ``(N, 3)`` and ``cloud_class`` ``(N,)``.
        forces: per-step force series, N, named as their CSV columns.
        lines: named horizontal lines on the force panel (thresholds), N.
        title: what the episode is.
    """

    triangles: torch.Tensor
    dt: float
    frames: list[dict] = field(default_factory=list)
    forces: dict[str, list[float]] = field(default_factory=dict)
    lines: dict[str, float] = field(default_factory=dict)
    extra: dict[str, list[float]] = field(default_factory=dict)
    title: str = ""


def simulate(cfg: DictConfig) -> Recording:
    """Runs the solver's reference sleeve scene (``source=sleeve``)."""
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
    cols = scene.colliders
    capsules = (cols.capsule_a[0], cols.capsule_b[0], cols.capsule_radius[0])
    rec = Recording(
        scene.mesh.triangles,
        scene.solver.dt,
        forces={"body_force_N": [], "gripper_force_N": []},
        lines={"threshold": float(cfg.threshold)},
        title=f"sleeve, {sc.path} path",
    )
    quat = state["target_quat"]
    targets = [state["target_pos"][0]] * sc.settle_steps + list(path)
    for target in tqdm(targets, desc="simulate"):
        state, forces = scene.solver.step(state, target.view(1, 3), quat, cols)
        rec.frames.append(
            {
                "pos": state["pos"][0].clone(),
                "capsules": capsules,
                "grip": state["grip_pos"][0].clone(),
                "target": target.clone(),
            }
        )
        rec.forces["body_force_N"].append(forces["contact_force_mag"][0].sum().item())
        rec.forces["gripper_force_N"].append(forces["pin_force"][0].norm().item())
    return rec


def simulate_env(cfg: DictConfig) -> Recording:
    """Runs one :class:`~fcvp_rl.envs.DressingEnv` episode (``source=env``): ``cfg.episode``
    in the env of ``cfg.env`` (its physics and every option, as ``fcvp-rl eval`` builds it)."""

    ep = cfg.episode
    if ep.policy not in ("scripted", "random"):
        raise ValueError(f"episode.policy must be 'scripted' or 'random', got {ep.policy!r}")
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    options = {"compile_cloth": cfg.solver.compile, **schedule_env_options(env_cfg)}
    episode = Episode(int(ep.region), int(ep.body), ep.garment)
    env = schedule_env(env_cfg["physics"], [episode], 1, int(ep.seed), options)
    if ep.policy == "scripted":
        act = ScriptedController.for_env(env)
    else:
        gen = torch.Generator().manual_seed(int(ep.seed))

        def act(td):
            return td.set("action", uniform_actions((1, ACTION_DIM), gen))

    garment = env.slots.garments[ep.garment]
    physics = env_cfg["physics"]["name"]
    rec = Recording(
        garment.mesh.triangles,
        env.solver.dt,
        forces={"arm_force_N": [], "ee_force_N": []},
        lines={"tau": env.task_config.tau, "safety stop": env.task_config.safety_limit},
        extra={"dressed_ratio": []},
        title=f"{ep.garment} on body ({ep.region}, {ep.body}), {physics}, {ep.policy}",
    )
    P = garment.num_particles
    for td, _ in tqdm(step_slots(env, act, int(ep.steps)), total=int(ep.steps), desc="simulate"):
        nxt = td["next"]
        cols = env.world.colliders()
        mask = nxt["point_mask"][0]
        rec.frames.append(
            {
                "pos": env.garment_state["pos"][0, :P].clone(),
                "capsules": (cols.capsule_a[0], cols.capsule_b[0], cols.capsule_radius[0]),
                "grip": nxt["gripper_pos"][0].clone(),
                "target": env.garment_state["target_pos"][0].clone(),
                "cloud": nxt["pointcloud"][0][mask].clone(),
                "cloud_class": nxt["point_class"][0][mask].argmax(-1),
            }
        )
        rec.forces["arm_force_N"].append(nxt["arm_force"].item())
        rec.forces["ee_force_N"].append(nxt["ee_force"].norm().item())
        rec.extra["dressed_ratio"].append(nxt["dressed_ratio"].item())
    return rec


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


CLASS_COLOURS = ("tab:blue", "tan", "red")  # garment, arm, gripper


def render_gif(rec: Recording, out: Path, fps: int) -> None:
    """Draws every recorded step into ``out`` (GIF) and the last one beside it (PNG)."""

    matplotlib.use("Agg")

    tris = rec.triangles.numpy()
    times = [rec.dt * (i + 1) for i in range(len(rec.frames))]
    has_cloud = "cloud" in rec.frames[0]
    panels = 3 if has_cloud else 2
    fig = plt.figure(figsize=(5 * panels, 4.6))
    ax3 = fig.add_subplot(1, panels, 1, projection="3d")
    axc = fig.add_subplot(1, panels, 2, projection="3d") if has_cloud else None
    axf = fig.add_subplot(1, panels, panels)
    a, b, _ = rec.frames[0]["capsules"]
    arm = torch.cat([a, b])
    everything = torch.cat([torch.stack([f["pos"] for f in rec.frames]).reshape(-1, 3), arm])
    lo, hi = everything.amin(0) - 0.05, everything.amax(0) + 0.05
    span = float((hi - lo).max())
    centre = (hi + lo) / 2
    top = max(max(max(v) for v in rec.forces.values()), *rec.lines.values())

    def frame_axes(ax, title: str) -> None:
        for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(float(centre[k]) - span / 2, float(centre[k]) + span / 2)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=18, azim=-60)
        ax.set_title(title, fontsize=9)

    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi=80):
        for i in tqdm(range(len(times)), desc="render"):
            frame = rec.frames[i]
            ax3.cla()
            ca, cb, cr = frame["capsules"]
            for c in range(len(cr)):
                if float(cr[c]) <= 0:
                    continue
                x, y, z = _capsule_surface(ca[c], cb[c], float(cr[c]))
                ax3.plot_surface(x, y, z, color="tan", alpha=0.35, linewidth=0)
            p = frame["pos"].numpy()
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
            g, t = frame["grip"].numpy(), frame["target"].numpy()
            ax3.scatter(*g, color="red", s=40, label="gripper")
            ax3.scatter(*t, color="black", marker="x", s=30, label="target")
            ratio = rec.extra.get("dressed_ratio")
            status = f", dressed {ratio[i]:.2f}" if ratio else ""
            frame_axes(ax3, f"{rec.title}\nt = {times[i]:.1f} s{status}")
            ax3.legend(loc="upper left", fontsize=7)
            if axc is not None:
                axc.cla()
                cloud, cls = frame["cloud"].numpy(), frame["cloud_class"].numpy()
                colours = [CLASS_COLOURS[k] for k in cls]
                axc.scatter(cloud[:, 0], cloud[:, 1], cloud[:, 2], c=colours, s=4)
                frame_axes(axc, "point cloud (garment / arm / gripper)")
            axf.cla()
            for name, series in rec.forces.items():
                axf.plot(times[: i + 1], series[: i + 1], label=name)
            for (name, value), colour in zip(rec.lines.items(), ("red", "black"), strict=False):
                axf.axhline(value, color=colour, linestyle="--", label=name)
            axf.set_xlim(0, times[-1])
            axf.set_ylim(0, 1.1 * top)
            axf.set_xlabel("time (s)")
            axf.set_ylabel("force (N)")
            axf.legend(loc="upper left", fontsize=8)
            fig.tight_layout()
            writer.grab_frame()
    fig.savefig(out.with_suffix(".png"), dpi=100)
    plt.close(fig)


