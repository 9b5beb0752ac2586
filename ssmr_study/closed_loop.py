"""The inner loop of the offline closed loop: controller sample, record, plant periods.

Two forms, tested to give the same rows bit for bit:

* :func:`run`: any controller object with the stabilizer's interface (``compute``,
  ``advance``; a :class:`~ssmr_control.stabilizer.Stabilizer` or a peer of
  :mod:`ssmr_study.peers`) and a :class:`~ssmr_sim.driver.RobotDriver`, in Python;
* :func:`run_law`: the stabilizer's and the simulator's jitable functions
  (:mod:`ssmr_control.law`, :mod:`ssmr_sim.driver`) in one loop written in numba's subset,
  compiled by :func:`ssmr_common.jit.compile_fast` (cached) when numba is there. The same
  functions run in the nodes: nothing of the law or the plant is written twice.

:func:`ssmr_study.experiment.simulate` takes the compiled loop for the stabilizer when numba
is active, else :func:`run`.
"""

from __future__ import annotations

import functools
import math
import threading
from typing import Any

import numpy as np

from ssmr_common import jit
from ssmr_control.law import law_advance, law_compute, law_compute_at, law_reset
from ssmr_control.law_types import IDLE, Command, LawConsts, LawState, law_consts
from ssmr_control.params import ControllerParams
from ssmr_control.stabilizer import Stabilizer
from ssmr_sim.batch import driver_setup, record_plant
from ssmr_sim.driver import (
    NOISE_DRAWS,
    DriverConsts,
    DriverVec,
    RobotDriver,
    driver_advance,
    driver_command,
    driver_odometry,
    driver_push,
    plant_step,
    plant_step_at,
)
from ssmr_sim.params import SimParams
from ssmr_sim.plant import PlantConsts, PlantVec
from ssmr_study.metrics import (
    metric_command,
    metric_end,
    metric_mark,
    metric_odometry,
    metric_start,
)

#: The columns of a row (ground truth at the odometry time, then the sample's output).
COLUMNS = (
    "t", "X", "Y", "theta", "v_x", "v_y", "omega", "cmd_v_x", "cmd_omega", "kappa", "s",
    "z1", "z2", "z3", "psi1", "psi2", "xi1", "xi2", "u_omega", "tau_s", "mode",
)
Row = tuple[float, ...]
Push = tuple[float, float, float]  # (t, dx, dy): at time t the robot is moved by (dx, dy)
# in its body frame (a shove, a kidnap), between two odometry messages
_EPS = 1e-9


def run(stab: Any, drv: RobotDriver, n: int, pushes: tuple[Push, ...] = ()) -> list[Row]:
    """``n`` odometry periods of ``drv``, the controller sampled at each; ``n + 1`` rows.

    A row is the ground truth at the odometry time and the sample's output, in the order of
    :data:`COLUMNS`. With no driver condition on (``drv.trivial``), the driver is the plain
    zero-order hold and the plant is stepped directly: the same arithmetic, a third of the
    time per period.
    """
    T = drv.odom_period
    rows: list[Row] = []
    direct = drv.trivial
    plant = drv.plant
    sub = drv.substeps
    dt = drv.dt
    pending = sorted(pushes)
    for k in range(n + 1):
        t = k * T
        while pending and pending[0][0] <= t + _EPS:
            _, dx, dy = pending.pop(0)
            drv.push(dx, dy)
        st = drv.state
        if direct:
            out = stab.compute(st.X, st.Y, st.theta, T)
        else:
            meas = drv.odometry(t)
            out = stab.compute(meas.X, meas.Y, meas.theta, T)
        rows.append((
            t, st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, out.v_x, out.omega,
            out.kappa, out.s, out.z1, out.z2, out.z3, out.psi1, out.psi2, out.xi1, out.xi2,
            out.u_omega, out.tau_s, getattr(out, "mode", 0),
        ))
        if k == n:
            break
        stab.advance(T)
        if direct:
            for _ in range(sub):
                plant.step(out.v_x, out.omega, dt)
        else:
            drv.command(t, out.v_x, out.omega)
            drv.advance((k + 1) * T)
    return rows


def run_law_py(lc: LawConsts, ls: LawState, cmd: Command, dc: DriverConsts, pc: PlantConsts,
               ds: DriverVec, ps: PlantVec, queue: Any, hist: Any, noise: Any, n: int,
               pushes: Any, rows: Any) -> Any:
    """:func:`run` for the stabilizer, on its functions: fills ``rows`` (``n + 1`` by
    ``len(COLUMNS)``) and returns it. ``pushes``: ``(m, 3)`` rows ``(t, dx, dy)``, by time."""
    return _loop(lc, ls, cmd, dc, pc, ds, ps, queue, hist, noise, n, pushes, rows, False,
                 (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), np.empty(0))[0]


def run_law_measured_py(lc: LawConsts, ls: LawState, cmd: Command, dc: DriverConsts,
                        pc: PlantConsts, ds: DriverVec, ps: PlantVec, queue: Any, hist: Any,
                        noise: Any, n: int, pushes: Any, rows: Any, mc: Any) -> Any:
    """:func:`run_law_py`, and the numbers of :func:`ssmr_study.metrics.table_values` of its
    rows, taken row by row as they are written (the same steps, so the same numbers to the
    bit, without a second pass over 3 MB of rows). ``mc``: ``(gx, gy, gth, eps1, bound, a,
    b, rest_window, marked)``."""
    return _loop(lc, ls, cmd, dc, pc, ds, ps, queue, hist, noise, n, pushes, rows, True, mc,
                 np.empty(n))


@jit.jitable(inline=True)  # into the two loops above, each with its own constant measure
def _loop(lc: LawConsts, ls: LawState, cmd: Command, dc: DriverConsts, pc: PlantConsts,
          ds: DriverVec, ps: PlantVec, queue: Any, hist: Any, noise: Any, n: int, pushes: Any,
          rows: Any, measure: bool, mc: Any, dts: Any) -> Any:
    """The closed loop of :func:`run_law_py`; with ``measure`` the metrics too (``dts``:
    ``n`` floats of room for the periods)."""
    T = dc.odom_period
    j = 0
    acc = metric_start()
    start = n * T - mc[7]  # the rest window: the last rest_window s of commands
    for k in range(n + 1):
        t = k * T
        while j < len(pushes) and pushes[j, 0] <= t + _EPS:
            ds, ps = driver_push(dc, ds, ps, hist, pushes[j, 1], pushes[j, 2])
            j += 1
        cth = sth = 0.0
        if dc.trivial:
            # The law's (21) and the plant's first step start from the same pose: the
            # heading's cos and sin once for both (C's compiler finds that; numba does not).
            cth, sth = math.cos(ps.theta), math.sin(ps.theta)
            ls, cmd = law_compute_at(lc, ls, cmd, ps.X, ps.Y, ps.theta, cth, sth, T)
        else:
            m = driver_odometry(dc, ds, hist, t, noise, NOISE_DRAWS * k)
            ls, cmd = law_compute(lc, ls, cmd, m.X, m.Y, m.theta, T)
        r = rows[k]
        record_plant(r, t, ps)
        r[7] = cmd.v_x
        r[8] = cmd.omega
        r[9] = cmd.kappa
        r[10] = cmd.s
        r[11] = cmd.z1
        r[12] = cmd.z2
        r[13] = cmd.z3
        r[14] = cmd.psi1
        r[15] = cmd.psi2
        r[16] = cmd.xi1
        r[17] = cmd.xi2
        r[18] = cmd.u_omega
        r[19] = cmd.tau_s
        r[20] = cmd.mode
        if measure:
            w = 0.0
            if k < n:
                w = (k + 1) * T - t  # the next row's t less this one's
                dts[k] = w
            acc = metric_odometry(acc, k, r[1], r[2], r[3], r[5], r[6], k == n, w, mc[0],
                                  mc[1], mc[2], mc[3], mc[4], mc[5], mc[6])
            acc = metric_command(acc, t, r[7], r[8], start)
            acc = metric_mark(acc, k, r[20], mc[8])
        if k == n:
            break
        ls = law_advance(ls, T)
        if dc.trivial:
            ps = plant_step_at(pc, ps, cth, sth, cmd.v_x, cmd.omega, dc.dt)  # substeps >= 1
            for _ in range(dc.substeps - 1):
                ps = plant_step(pc, ps, cmd.v_x, cmd.omega, dc.dt)
        else:
            ds = driver_command(dc, ds, queue, t, cmd.v_x, cmd.omega)
            ds, ps = driver_advance(dc, pc, ds, ps, queue, hist, (k + 1) * T)
    if measure:
        return rows, metric_end(acc, n + 1, rows[n, 5], rows[n, 6], mc[5], mc[6], dts)
    return rows, metric_end(acc, 1, 0.0, 0.0, mc[5], mc[6], dts)  # no metrics: no median


_compiled: dict[str, Any] = {}


def run_law(ctrl: ControllerParams, sim: SimParams, n: int, odom_rate: float | None = None,
            pushes: tuple[Push, ...] = (), rows: np.ndarray | None = None) -> np.ndarray:
    """``n`` odometry periods of the stabilizer on the simulated robot, through the
    compiled loop (interpreted when numba is off): the rows of :func:`run`, as an array
    (``rows`` if given: at least ``n + 1`` rows of float64, filled and returned sliced)."""
    return _run_law(ctrl, sim, n, odom_rate, pushes, rows, None)[0]


def run_law_measured(ctrl: ControllerParams, sim: SimParams, n: int,
                     odom_rate: float | None, pushes: tuple[Push, ...], rows: np.ndarray | None,
                     mc: tuple[float, ...]) -> tuple[np.ndarray, tuple]:
    """:func:`run_law` and the numbers of :func:`ssmr_study.metrics.table_values` of its rows
    for the metric constants ``mc`` (``gx, gy, gth, eps1, bound, a, b, rest_window,
    marked``), taken in the loop as the rows are written."""
    return _run_law(ctrl, sim, n, odom_rate, pushes, rows, mc)


def _run_law(ctrl: ControllerParams, sim: SimParams, n: int, odom_rate: float | None,
             pushes: tuple[Push, ...], rows: np.ndarray | None,
             mc: tuple[float, ...] | None) -> tuple[np.ndarray, tuple]:
    key = "run_law" if mc is None else "run_law_measured"
    fn = _compiled.get(key + "_call")
    if fn is None:
        # No zero test before each division (the parameters' ranges exclude a zero divisor):
        # 4 % of the loop's time.
        _compiled[key] = jit.compile_fast(run_law_py if mc is None else run_law_measured_py,
                                          error_model="numpy", nogil=True)
        fn = _compiled[key + "_call"] = jit.direct(_compiled[key])
    s = driver_setup(sim, n + 1, odom_rate=odom_rate)
    lc, ls = _law_start(ctrl)
    push = np.array(sorted(pushes), dtype=np.float64).reshape(-1, 3) if pushes else _NO_PUSH
    if rows is None:
        rows = np.empty((n + 1, len(COLUMNS)), dtype=np.float64)
    else:
        rows = rows[:n + 1]
    if mc is None:
        return fn(lc, ls, IDLE, *s, n, push, rows), ()
    return fn(lc, ls, IDLE, *s, n, push, rows, mc)


_NO_PUSH = np.empty((0, 3), dtype=np.float64)  # every run without a push: nothing in it to change


@functools.lru_cache(maxsize=64)
def _law_start(ctrl: ControllerParams) -> tuple[LawConsts, LawState]:
    """The law's constants and initial state for ``ctrl`` (immutable: kept for the next run)."""
    lc = law_consts(ctrl)
    return lc, law_reset(lc)


_scratch = threading.local()


def scratch_rows(n: int) -> np.ndarray:
    """This thread's reusable buffer of at least ``n`` rows (grown as needed), for runs
    whose rows are not kept (a sweep keeps the metrics): a fresh array per run would cost
    its page faults each time where the allocator returns big blocks to the system at once
    (as Dask's workers ask it to: ``MALLOC_TRIM_THRESHOLD_=65536``, 860 faults and 1.7 ms
    of a 3 ms paper run)."""
    buf = getattr(_scratch, "rows", None)
    if buf is None or len(buf) < n:
        buf = _scratch.rows = np.empty((max(n, 1), len(COLUMNS)), dtype=np.float64)
    return buf


def run_objects(ctrl: ControllerParams, sim: SimParams, n: int, odom_rate: float | None = None,
                pushes: tuple[Push, ...] = (), controller: Any = None) -> np.ndarray:
    """The same through the objects (:func:`run`): any controller, no compilation."""
    from ssmr_sim.driver import make_plant

    drv = RobotDriver(make_plant(sim), sim, odom_rate=odom_rate)
    stab = controller if controller is not None else Stabilizer(ctrl)
    return np.array(run(stab, drv, n, pushes))
