"""The settled-garment cache: a garment settled on a body, kept so a reset costs nothing."""

from __future__ import annotations

import hashlib
import importlib.resources
import json
import os
from dataclasses import asdict
from pathlib import Path

import torch
from tensordict import TensorDict

from .cloth.backend import GRAVITY
from .config import ClothConfig, Episode, PhysicsConfig, ScenarioConfig


def solver_version() -> str:
    """A digest of the cloth solver's source (torch and C++): any physics change alters it."""
    digest = hashlib.sha256()
    folder = importlib.resources.files("fcvp_rl.envs.cloth")
    files = [p for p in folder.iterdir() if p.name.endswith(".py")]
    files += [p for p in (folder / "csrc").iterdir() if p.name.endswith(".cpp")]
    for path in sorted(files, key=lambda p: p.name):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def fingerprint(
    scenario: ScenarioConfig, cloth: ClothConfig, backend: str, dt: float, slots
) -> dict:
    """Everything besides the cache key (episode, physics) that a settled state depends on.

    Args:
        scenario: body seed, insert depth and settle steps.
        cloth: substeps and iterations.
        backend: the cloth backend that runs (equal physics, not equal rounding).
        dt: seconds per step.
        slots: the env's :class:`~fcvp_rl.envs.slots.GarmentSlots` (every garment's spec).
    """
    return {
        "body_seed": scenario.body_seed,
        "insert_depth": scenario.insert_depth,
        "settle_steps": scenario.settle_steps,
        "substeps": cloth.substeps,
        "iterations": cloth.iterations,
        "cloth_backend": backend,
        "dt": dt,
        "solver_version": solver_version(),
        "garments": {n: asdict(g.spec) for n, g in slots.garments.items()},
    }


def settle(solver, state: TensorDict, colliders, body_slots: torch.Tensor, steps: int):
    """Lets garments hang from the still gripper for ``steps`` steps.

    The wrist force (the tare) and the body contact force are averaged over the last
    few steps (a slow swing averages out). With ``steps=0`` ``state`` is kept as placed
    and the tare is the garment's whole weight (what the wrist holds once it hangs
    free), the contact zero.

    Args:
        solver: the cloth solver.
        state: its state, garments placed.
        colliders: the scenes' colliders.
        body_slots: ``(B, C)`` bool, collider slots that belong to the person.
        steps: settling steps.

    Returns:
        The settled state (at rest), the tare ``(B, 3)`` and the contact ``(B,)``.
    """
    if steps == 0:  # no settled reading to take: the wrist holds the whole garment's weight
        weight = solver.model.cloth_mass * -GRAVITY[2]
        pin = torch.zeros_like(state["grip_pos"])
        pin[:, 2] = -weight
        return state, pin, torch.zeros_like(weight)
    last = min(3, steps)
    pin, contact = 0.0, 0.0
    for k in range(steps):
        state, forces = solver.step(state, state["target_pos"], state["target_quat"], colliders)
        if k >= steps - last:
            pin = pin + forces["pin_force"] / last
            contact = contact + (forces["contact_force_mag"] * body_slots).sum(-1) / last
    state["vel"] = torch.zeros_like(state["vel"])
    state["grip_vel"] = torch.zeros_like(state["grip_vel"])
    return state, pin, contact


class SettledCache:
    """Settled states per (episode, physics set), with what they were settled under.

    An entry is the cloth state after settling (batch ``[]``), the wrist force that
    the reset tares away ``(3,)`` and the body contact force ``()``. The fingerprint
    holds everything else a settled state depends on (body seed, insert depth, settle
    steps, substeps, iterations, backend, dt, the solver's source and every garment's
    spec); a saved file with another fingerprint is refused.

    Args:
        fingerprint: a JSON-serialisable description of the settling settings.
    """

    def __init__(self, fingerprint: dict) -> None:
        self.fingerprint = json.loads(json.dumps(fingerprint))  # as it reads back from disk
        self._entries: dict[tuple[Episode, PhysicsConfig], tuple] = {}

    def __contains__(self, key: tuple[Episode, PhysicsConfig]) -> bool:
        return key in self._entries

    def __getitem__(self, key: tuple[Episode, PhysicsConfig]) -> tuple:
        return self._entries[key]

    def __setitem__(self, key: tuple[Episode, PhysicsConfig], entry: tuple) -> None:
        self._entries[key] = entry

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self):
        return iter(self._entries)

    def keys(self):
        return self._entries.keys()

    def save(self, path: str | Path) -> int:
        """Writes the cache to ``path`` atomically; returns its size."""
        path = Path(path)
        states = {
            json.dumps([asdict(episode), asdict(physics)]): {
                "state": state.to_dict(),
                "tare": tare,
                "contact": contact,
            }
            for (episode, physics), (state, tare, contact) in self._entries.items()
        }
        tmp = path.with_name(path.name + ".tmp")
        torch.save({"fingerprint": self.fingerprint, "states": states}, tmp)
        os.replace(tmp, path)  # a reader never sees half a file
        return len(states)

    def load(self, path: str | Path, device: torch.device | str = "cpu") -> int:
        """Adds the states saved by :meth:`save`; returns how many.

        Raises:
            ValueError: if the file is unreadable or its fingerprint differs (the
                message names the differing settings); the cache is left unchanged.
        """
        try:
            payload = torch.load(path, weights_only=True)
            fingerprint, states = payload["fingerprint"], payload["states"]
        except Exception as err:  # noqa: BLE001 - any failure to read means a bad file
            raise ValueError(f"cannot read the settled-state cache {path}: {err}") from err
        mine = self.fingerprint
        differ = sorted(k for k in mine if k != "garments" and fingerprint.get(k) != mine[k])
        theirs = fingerprint.get("garments", {})
        differ += [
            f"garment {name}"
            for name, spec in mine["garments"].items()
            if theirs.get(name, spec) != spec
        ]
        if differ:
            raise ValueError(f"settled-state cache {path} was made with other settings: {differ}")
        loaded = {}
        for key, entry in states.items():
            episode, physics = json.loads(key)
            loaded[(Episode(**episode), PhysicsConfig(**physics))] = (
                TensorDict(entry["state"], batch_size=[]).to(device),
                entry["tare"].to(device),
                entry["contact"].to(device),
            )
        self._entries.update(loaded)
        return len(loaded)
