"""The C reference of the paper scenario's loop (paper_loop.c): build it, run it.

:func:`build` compiles ``paper_loop.c`` with the system's ``cc`` (``$CC`` if set) and flags
that keep IEEE semantics (``-O2 -ffp-contract=off``, no ``-ffast-math``) into a shared
library in ``$XDG_CACHE_HOME/ssmr_stabilizer/c_reference/`` keyed by the source, the flags
and the compiler's version, and loads it (ctypes); None when there is no compiler.
:meth:`CLoop.run` runs it on a (ControllerParams, SimParams) pair of the paper's kind (the
continuous law with no extension, the kinematic plant with exact Coulomb friction, no driver
condition) with the constants the Python side computes, and returns its rows: those of
``ssmr_study.closed_loop.run_law``, to the bit (test/test_c_reference.py). Called in this
process, it is timed like the Python loops, in turn with them.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).resolve().with_name("paper_loop.c")
CFLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c11", "-D_GNU_SOURCE",
          "-shared", "-fPIC")
NCOL = 21  # closed_loop.COLUMNS


def compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc`` on the PATH; None when there is none."""
    return shutil.which(os.environ.get("CC") or "cc")


class CLoop:
    """The loaded library; :meth:`args` and :meth:`run` for one configuration."""

    def __init__(self, lib: Path, cc: str) -> None:
        self.path = lib
        self.cc = cc
        self._lib = ctypes.CDLL(str(lib))
        self._fn = self._lib.paper_loop
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = (ctypes.c_void_p, ctypes.c_void_p)

    @staticmethod
    def args(ctrl, sim, n: int, rate: float) -> np.ndarray:
        """The 32 constants of ``n`` periods at ``rate`` Hz (see paper_loop.c)."""
        from ssmr_control.law_types import law_consts
        from ssmr_sim.driver import driver_consts
        from ssmr_sim.plant import LAW_EXACT, MODEL_KINEMATIC, kinematic_consts

        lc = law_consts(ctrl)
        dc = driver_consts(replace(sim, odom_rate=float(rate)))
        if (lc.sampled or lc.from_error or lc.rotation_tol > 0.0 or lc.deadband > 0.0
                or lc.holds or not dc.trivial
                or getattr(sim, "model", "kinematic") != "kinematic"):
            raise ValueError("the C reference runs the paper's case only: continuous law, no"
                             " extension, kinematic plant, no driver condition")
        pc = kinematic_consts(sim.robot, sim.friction, sim.tanh_slope, sim.coulomb_step)
        if pc.model != MODEL_KINEMATIC or pc.law != LAW_EXACT:
            raise ValueError("the C reference has exact Coulomb friction only")
        return np.array([n, dc.odom_period, dc.substeps, dc.dt, *sim.initial_pose, pc.a, pc.b,
                         pc.f_rear, pc.f_front, lc.gx, lc.gy, lc.gth, lc.gamma, lc.rho, lc.k1,
                         lc.k2, lc.e1, lc.e2, lc.e3, lc.a1, lc.a2, lc.p01, lc.p02, lc.xi01,
                         lc.xi02, lc.scaling, lc.v_max, lc.omega_max], dtype=np.float64)

    def call(self, args: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The loop alone: fills ``rows`` ((n + 1) x NCOL, C order) and returns it."""
        if self._fn(args.ctypes.data, rows.ctypes.data) != 0:
            raise ValueError("paper_loop refused its arguments")
        return rows

    def run(self, ctrl, sim, duration: float, rate: float) -> np.ndarray:
        """The rows ``(n + 1, NCOL)`` of ``duration`` s at ``rate`` Hz."""
        n = int(round(duration * rate))
        a = self.args(ctrl, sim, n, rate)
        return self.call(a, np.empty((n + 1, NCOL), dtype=np.float64))


def build() -> CLoop | None:
    """The library, compiled once per source, flags and compiler; None without ``cc``."""
    cc = compiler()
    if cc is None:
        return None
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    key = hashlib.sha256(SOURCE.read_bytes() + version.encode() + " ".join(CFLAGS).encode())
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    lib = (Path(base) / "ssmr_stabilizer" / "c_reference"
           / f"paper_loop-{key.hexdigest()[:16]}.so")
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        tmp = lib.with_name(f"{lib.stem}.{os.getpid()}.so")
        subprocess.run([cc, *CFLAGS, "-o", str(tmp), str(SOURCE), "-lm"], check=True)
        tmp.replace(lib)
    return CLoop(lib, cc)
