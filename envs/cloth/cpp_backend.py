"""The cloth substeps in C++ (``csrc/substeps.cpp``), built on first use with the
system's C++ compiler and called through ctypes, which releases the GIL.

The build takes a few seconds and is cached per source and compiler flags under
``$FCVP_RL_CACHE`` (default ``~/.cache/fcvp_rl``); nothing is compiled per batch shape.
The physics is the torch backend's (:mod:`.torch_backend`); the tests step both on the
same states and compare.
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import os
import platform
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import Tensor

from .backend import GRAVITY, Backend, StepConfig, capsule_path, step_results
from .colliders import Colliders
from .constants import CPP_DEFINES
from .model import ClothModel
from .rotations import quat_to_matrix, slerp

SOURCE = Path(__file__).with_name("csrc") / "substeps.cpp"
# a fixed instruction set, not -march=native: native code rounds differently from CPU to
# CPU (FMA where there is one) and gained little: bench/cloth.py's sleeve, P=600, builds
# alternating on a loaded 2-core AMD EPYC, x86-64-v2 ran at 0.96x native's median speed
# at B=1 and 0.87x at B=16 (per round, paired: 0.97x, 0.94x)
_ARCH = ["-march=x86-64-v2"] if platform.machine() in ("x86_64", "AMD64") else []
FLAGS = ["-O3", *_ARCH, "-std=c++17", "-shared", "-fPIC"] + [
    f"-D{name}={value}" for name, value in CPP_DEFINES.items()
]
_lock = threading.Lock()
_library: ctypes.CDLL | None = None

_f, _i64 = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int64)
_u8 = ctypes.POINTER(ctypes.c_uint8)
# the type letters of fcvp_cloth_layout() (csrc/substeps.cpp, Tag<>)
_TAGS = {ctypes.c_int64: "q", ctypes.c_float: "f", _f: "F", _i64: "Q", _u8: "U"}


class CppLayoutError(Exception):
    """The compiled structs differ from :class:`_Model` and :class:`_Step`: one side
    of the bridge changed without the other. Not a build failure, so the solver
    does not fall back to torch on it."""


class _Model(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_int64)
        for name in ("B", "P", "K", "E", "T", "num_colors", "num_jacobi")
        + ("iterations", "edge_collision")
    ] + [
        ("mass", _f),
        ("free", _f),
        ("pin_index", _i64),
        ("pin_mask", _u8),
        ("body_mass", _f),
        ("patch_mass", _f),
        ("damping", _f),
        ("mu_s", _f),
        ("mu_k", _f),
        ("thickness", _f),
        ("grip_compliance", _f),
        ("grip_damping", _f),
        ("max_speed", _f),
        ("color_start", _i64),
        ("gs_i", _i64),
        ("gs_j", _i64),
        ("gs_rest", _f),
        ("gs_wi", _f),
        ("gs_wj", _f),
        ("gs_full", _f),
        ("jac_i", _i64),
        ("jac_j", _i64),
        ("jac_rest", _f),
        ("jac_wi", _f),
        ("jac_wj", _f),
        ("jac_scale", _f),
        ("jac_unilateral", _u8),
        ("edges", _i64),
        ("faces", _i64),
    ]


class _Step(ctypes.Structure):
    _fields_ = [
        ("S", ctypes.c_int64),
        ("Nc", ctypes.c_int64),
        ("Nb", ctypes.c_int64),
        ("h", ctypes.c_float),
        ("gravity", _f),
        ("x", _f),
        ("v", _f),
        ("gp", _f),
        ("gv", _f),
        ("rels", _f),
        ("targets", _f),
        ("v_target", _f),
        ("cap_a", _f),
        ("cap_b", _f),
        ("cap_r", _f),
        ("cap_on", _u8),
        ("box_c", _f),
        ("box_rot", _f),
        ("box_half", _f),
        ("box_on", _u8),
        ("cap_a_path", _f),
        ("cap_b_path", _f),
        ("f_pin", _f),
        ("f_vec", _f),
        ("f_mag", _f),
        ("sides_undone", _f),
    ]


def _layout(*structs: type[ctypes.Structure]) -> str:
    """``structs`` as ``fcvp_cloth_layout()`` describes the C++ ones."""
    return ";".join(
        f"{s.__name__.lstrip('_')}({ctypes.sizeof(s)}):"
        + ",".join(f"{name}@{getattr(s, name).offset}{_TAGS[kind]}" for name, kind in s._fields_)
        for s in structs
    )


def _check_layout(lib: ctypes.CDLL) -> None:
    """Raises :class:`CppLayoutError` where the library's structs are not ours."""
    lib.fcvp_cloth_layout.restype = ctypes.c_char_p
    built = lib.fcvp_cloth_layout().decode()
    ours = _layout(_Model, _Step)
    if built != ours:
        fields = (x.replace(";", ",").split(",") for x in (built, ours))
        diff = [
            f"  C++ {c!r} != Python {p!r}"
            for c, p in itertools.zip_longest(*fields, fillvalue="-")
            if c != p
        ]
        raise CppLayoutError(
            f"{SOURCE.name}'s Model/Step structs do not match cpp_backend.py's ctypes structs "
            "(change both together); first differences:\n" + "\n".join(diff[:5])
        )


def cache_dir() -> Path:
    return Path(os.environ.get("FCVP_RL_CACHE", Path.home() / ".cache" / "fcvp_rl"))


def library() -> ctypes.CDLL:
    """The compiled substeps, built once per source and flags (thread-safe).

    Raises:
        RuntimeError: when no C++ compiler is found or the build fails (its output
            is in the message).
        CppLayoutError: when the compiled structs differ from the ctypes ones.
    """
    global _library
    with _lock:
        if _library is not None:
            return _library
        compiler = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
        if compiler is None:
            raise RuntimeError("no C++ compiler found (set CXX or install g++)")
        source = SOURCE.read_bytes()
        key = " ".join([compiler, *FLAGS, platform.machine()])
        key = hashlib.sha256(source + key.encode()).hexdigest()[:16]
        target = cache_dir() / f"substeps-{key}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
                built = Path(tmp) / target.name
                run = subprocess.run(
                    [compiler, *FLAGS, str(SOURCE), "-o", str(built)],
                    capture_output=True,
                    text=True,
                )
                if run.returncode != 0:
                    raise RuntimeError(f"building {SOURCE.name} failed:\n{run.stderr}")
                os.replace(built, target)  # atomic: a parallel build never sees half a file
        lib = ctypes.CDLL(str(target))
        _check_layout(lib)
        lib.fcvp_cloth_advance.argtypes = [ctypes.POINTER(_Model), ctypes.POINTER(_Step)]
        lib.fcvp_cloth_advance.restype = None
        _library = lib
        return lib


def _ptr(t: Tensor, kind):
    return ctypes.cast(t.data_ptr(), kind)


class CppBackend(Backend):
    """The substeps in C++ on the CPU: the model's tables laid out once for
    ``csrc/substeps.cpp``, each step one call for every substep.

    Args:
        model: the envs it steps, on the CPU.
        config: how a step is divided.

    Raises:
        ValueError: for a model on another device.
        RuntimeError, OSError: where the C++ code cannot be built (see :func:`library`).

    Examples:
        >>> from fcvp_rl.envs.cloth import ClothModel, tube_mesh
        >>> model = ClothModel.from_meshes(tube_mesh(0.06, 0.3, 12, 10), torch.arange(3),
        ...                                num_envs=2)
        >>> CppBackend(model, StepConfig()).name
        'cpp'
    """

    name = "cpp"

    def __init__(self, model: ClothModel, config: StepConfig) -> None:
        if model.device.type != "cpu":
            raise ValueError(f"the cpp backend runs on the CPU, the model is on {model.device}")
        super().__init__(model, config)
        self._lib = library()
        self._h = config.h(model.device)
        self._fracs = config.fracs(model.device)
        self._gravity = torch.tensor(GRAVITY)
        prm = model.params
        tables = model.constraint_tables(self._h)
        cs = tables.colors
        color_start = torch.tensor([0] + [len(c[0]) for c in cs]).cumsum(0)
        gs = [torch.cat([c[k] for c in cs]) if cs else torch.zeros(0) for k in range(6)]
        ci, cj, rest, unilateral, wi, wj, scale = tables.jacobi
        arrays = {
            "mass": model.mass,
            "free": model.free.float(),
            "pin_index": model.pin_index,
            "pin_mask": model.pin_mask,
            "body_mass": model.body_mass,
            "patch_mass": model.patch_mass,
            "damping": prm["damping"],
            "mu_s": prm["friction_static"],
            "mu_k": prm["friction_dynamic"],
            "thickness": prm["thickness"],
            "grip_compliance": prm["grip_compliance"],
            "grip_damping": prm["grip_damping"],
            "max_speed": prm["max_speed"],
            "color_start": color_start,
            "gs_i": gs[0].long(),
            "gs_j": gs[1].long(),
            "gs_rest": gs[2],
            "gs_wi": gs[3],
            "gs_wj": gs[4],
            "gs_full": gs[5],
            "jac_i": ci,
            "jac_j": cj,
            "jac_rest": rest,
            "jac_wi": wi,
            "jac_wj": wj,
            "jac_scale": scale,
            "jac_unilateral": unilateral,
            "edges": model.edges,
            "faces": model.faces,
        }
        self._tables = {}  # kept alive here: the struct points into them
        for name, t in arrays.items():
            dtype = {torch.bool: torch.uint8}.get(t.dtype, t.dtype)
            dtype = torch.float32 if t.is_floating_point() else dtype
            self._tables[name] = t.detach().to("cpu", dtype).contiguous()
        sizes = {
            "B": model.num_envs,
            "P": model.num_particles,
            "K": model.num_pins,
            "E": model.edges.shape[1],
            "T": model.faces.shape[1],
            "num_colors": len(cs),
            "num_jacobi": len(ci),
            "iterations": config.iterations,
            "edge_collision": int(config.edge_collision),
        }
        kinds = dict(_Model._fields_)
        self._struct = _Model(
            **sizes, **{name: _ptr(t, kinds[name]) for name, t in self._tables.items()}
        )

    def advance(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        """The torch backend's step in C++: the same targets and offsets, laid out
        ``(..., 3)``."""
        B, S, C = self.model.num_envs, self.config.substeps, colliders.num_colliders
        start_pos = state["target_pos"]
        targets = start_pos + self._fracs.view(S, 1, 1) * (target_pos - start_pos)  # (S, B, 3)
        rots = quat_to_matrix(slerp(state["target_quat"], target_quat, self._fracs))
        offset = state["pin_offset"]

        def read(t: Tensor, dtype: torch.dtype = torch.float32) -> Tensor:  # C-ready input
            return t.detach().to(dtype).contiguous()

        def own(t: Tensor) -> Tensor:  # a private copy, which the C++ updates in place
            return read(t).clone()

        arrays = {
            "gravity": self._gravity,
            "x": own(state["pos"]),
            "v": own(state["vel"]),
            "gp": own(state["grip_pos"]),
            "gv": own(state["grip_vel"]),
            "rels": read(torch.einsum("sbij,bkj->sbki", rots, offset)),  # (S, B, K, 3)
            "targets": read(targets),
            "v_target": read((target_pos - start_pos) / self.config.dt),
            "cap_a": read(colliders.capsule_a),
            "cap_b": read(colliders.capsule_b),
            "cap_r": read(colliders.capsule_radius),
            "cap_on": read(colliders.capsule_active, torch.uint8),
            "box_c": read(colliders.box_center),
            "box_rot": read(colliders.box_rot),
            "box_half": read(colliders.box_half),
            "box_on": read(colliders.box_active, torch.uint8),
            "f_pin": torch.zeros(B, 3),
            "f_vec": torch.zeros(B, C, 3),
            "f_mag": torch.zeros(B, C),
            "sides_undone": torch.zeros(B),
        }
        path = capsule_path(colliders, self.config)  # None (null pointers): static capsules
        if path is not None:
            arrays["cap_a_path"], arrays["cap_b_path"] = (read(p) for p in path)
        kinds = dict(_Step._fields_)
        step = _Step(
            S=S,
            Nc=colliders.num_capsules,
            Nb=colliders.num_boxes,
            h=float(self._h),
            **{name: _ptr(t, kinds[name]) for name, t in arrays.items()},
        )
        self._lib.fcvp_cloth_advance(ctypes.byref(self._struct), ctypes.byref(step))
        return step_results(
            state,
            target_pos,
            target_quat,
            tuple(arrays[k] for k in ("x", "v", "gp", "gv")),
            tuple(arrays[k] for k in ("f_pin", "f_vec", "f_mag")),
            arrays["sides_undone"],
            S,
        )
