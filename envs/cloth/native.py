"""The cloth substeps in C++ (``csrc/substeps.cpp``), built on first use with the
system's C++ compiler and called through ctypes, which releases the GIL.

The build takes a few seconds and is cached per source and compiler flags under
``$FCVP_RL_CACHE`` (default ``~/.cache/fcvp_rl``); nothing is compiled per batch shape.
The physics is the torch path's (:class:`~fcvp_rl.envs.cloth.ClothSolver`); the
tests step both on the same states and compare.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import torch
from torch import Tensor

SOURCE = Path(__file__).with_name("csrc") / "substeps.cpp"
FLAGS = ["-O3", "-march=native", "-std=c++17", "-shared", "-fPIC"]
_lock = threading.Lock()
_library: ctypes.CDLL | None = None

_f, _i64, _u8 = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int64), ctypes.c_void_p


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
        ("f_pin", _f),
        ("f_vec", _f),
        ("f_mag", _f),
    ]


def _cpu_flags() -> str:
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor()
    return next((line for line in info.splitlines() if line.startswith("flags")), "")


def cache_dir() -> Path:
    return Path(os.environ.get("FCVP_RL_CACHE", Path.home() / ".cache" / "fcvp_rl"))


def library() -> ctypes.CDLL:
    """The compiled substeps, built once per source and flags (thread-safe).

    Raises:
        RuntimeError: when no C++ compiler is found or the build fails (its output
            is in the message).
    """
    global _library
    with _lock:
        if _library is not None:
            return _library
        compiler = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
        if compiler is None:
            raise RuntimeError("no C++ compiler found (set CXX or install g++)")
        source = SOURCE.read_bytes()
        # -march=native code runs only on CPUs like this one: key it by their features too
        key = " ".join([compiler, *FLAGS, platform.machine(), _cpu_flags()])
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
        lib.fcvp_cloth_advance.argtypes = [ctypes.POINTER(_Model), ctypes.POINTER(_Step)]
        lib.fcvp_cloth_advance.restype = None
        _library = lib
        return lib


def _ptr(t: Tensor, kind):
    return ctypes.cast(t.data_ptr(), kind)


class NativeSubsteps:
    """A chunk's model tables laid out for the C++ substeps.

    Args:
        tables: name -> tensor, the :class:`_Model` arrays (kept alive here).
        sizes: name -> int, the :class:`_Model` sizes.
    """

    def __init__(self, tables: dict[str, Tensor], sizes: dict[str, int]) -> None:
        self._lib = library()
        self._tables = {}
        for name, t in tables.items():
            dtype = {torch.bool: torch.uint8}.get(t.dtype, t.dtype)
            self._tables[name] = t.detach().to("cpu", dtype).contiguous()
        kinds = dict(_Model._fields_)
        self._model = _Model(
            **sizes,
            **{name: _ptr(t, kinds[name]) for name, t in self._tables.items()},
        )

    def advance(self, sizes: dict[str, int | float], arrays: dict[str, Tensor]) -> None:
        """Runs ``S`` substeps; ``x``, ``v``, ``gp``, ``gv`` and the force sums in
        ``arrays`` (contiguous CPU tensors) are updated in place."""
        kinds = dict(_Step._fields_)
        step = _Step(**sizes, **{name: _ptr(t, kinds[name]) for name, t in arrays.items()})
        self._lib.fcvp_cloth_advance(ctypes.byref(self._model), ctypes.byref(step))
