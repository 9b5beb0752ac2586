"""Metrics of a stabilization run, from arrays: the offline runner and the bag tools share it.

Inputs are what a real run has: odometry (time, pose, body twist) and the commands sent.
The velocity limits are judged on the commands (what the saturation guarantees), the skid
(``v_y``, ``x_ICR``) on the odometry twist (what the robot did).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssmr_common import jit
from ssmr_common.jit import jitable
from ssmr_control.params import position_bound

REST_WINDOW = 5.0  # s: the end of a run over which "at rest" is judged
ICR_OMEGA_MIN = 0.05  # rad/s: below this x_ICR = -v_y/omega is meaningless
_ICR_TOL = 1e-6  # m: an axle that sticks has x_ICR on the bound up to rounding
_TWO_PI = 2.0 * math.pi


@dataclass
class RunData:
    """Time series of one run. Odometry: ``t, X, Y, theta, v_x, v_y, omega``; commands:
    ``cmd_t, cmd_v_x, cmd_omega``. ``tau_s``: last scaled time, if known."""

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    theta: np.ndarray
    v_x: np.ndarray
    v_y: np.ndarray
    omega: np.ndarray
    cmd_t: np.ndarray
    cmd_v_x: np.ndarray
    cmd_omega: np.ndarray
    tau_s: float | None = None


@jitable
def heading_err(theta: float, goal_theta: float) -> float:
    """|theta - goal_theta| wrapped to [0, pi] (rad)."""
    y = theta - goal_theta + math.pi
    if not 0.0 <= y < _TWO_PI:  # else y % 2 pi is y itself, exactly (and costs a call)
        y = y % _TWO_PI
    return abs(y - math.pi)


@jitable
def icr_outside(v_y: float, omega: float, a: float, b: float) -> bool:
    """|omega| > 0.05 rad/s and x_ICR = -v_y/omega outside [-a, b] (2), (17)."""
    if not abs(omega) > ICR_OMEGA_MIN:
        return False
    x_icr = -v_y / omega
    return x_icr < -a - _ICR_TOL or x_icr > b + _ICR_TOL


def heading_error(theta: np.ndarray, goal_theta: float) -> np.ndarray:
    """:func:`heading_err` of each sample."""
    return np.array([heading_err(float(x), goal_theta) for x in np.ravel(theta)])


def icr_outside_mask(v_y: np.ndarray, omega: np.ndarray, a: float, b: float) -> np.ndarray:
    """:func:`icr_outside` of each sample."""
    return np.array([icr_outside(float(v), float(w), a, b)
                     for v, w in zip(np.ravel(v_y), np.ravel(omega))], dtype=bool)


def settle_time(t: np.ndarray, err: np.ndarray, bound: float) -> float | None:
    """First time after which ``err <= bound`` holds until the end; None if it never does."""
    outside = np.nonzero(err > bound)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


@jitable
def metric_values(t: Any, X: Any, Y: Any, theta: Any, v_y: Any, omega: Any, cmd_t: Any,
                  cmd_v_x: Any, cmd_omega: Any, gx: float, gy: float, gth: float,
                  eps1: float, bound: float, a: float, b: float, rest_window: float,
                  mark: Any, marked: float
                  ) -> tuple[float, float, int, int, float, float, float, float, float, int,
                             float, float, float, float, float, int]:
    """The numbers of :func:`compute_metrics`, in one pass over the samples (at least one).

    ``(final heading error, final position error, index from which the heading error stays
    within eps1 (-1: never), the same for the position error and ``bound``, start distance,
    max distance, path length, mean |cmd v_x| and |cmd omega| over the last ``rest_window``
    s, the commands in that window, max |v_x omega|, max |v_x|, max |omega| of the commands,
    max |v_y|, the fraction of the time with x_ICR outside [-a, b], the first index k with
    mark[k] == marked (-1: none; ``mark`` may be empty))``. Each sample weighs the time until
    the next; the last the median of those. The odometry, the commands and ``mark`` are read
    in the same pass (a table's rows are read once), each sum in sample order. Plain
    arithmetic only (no hypot, sums in order): compiled or not, the same numbers to the bit.
    """
    n = len(t)
    m = len(cmd_t)
    n_mark = len(mark)
    dts = np.empty(max(n - 1, 0))  # each sample's weight, the last one's apart
    head_from = 0
    pos_from = 0
    dist0 = 0.0
    max_dist = 0.0
    path = 0.0
    max_vy = 0.0
    out_time = 0.0
    total_time = 0.0
    head = 0.0
    dist = 0.0
    rest_vx = 0.0
    rest_w = 0.0
    n_rest = 0
    max_vxw = 0.0
    max_vx = 0.0
    max_w = 0.0
    start = cmd_t[m - 1] - rest_window if m > 0 else 0.0
    first = -1
    for k in range(max(n, m, n_mark)):
        if k < n:
            dx = X[k] - gx
            dy = Y[k] - gy
            dist = math.sqrt(dx * dx + dy * dy)
            head = heading_err(theta[k], gth)
            if k == 0:
                dist0 = dist
                max_dist = dist
            elif dist > max_dist:
                max_dist = dist
            if head > eps1:
                head_from = k + 1
            if dist > bound:
                pos_from = k + 1
            if k > 0:
                sx = X[k] - X[k - 1]
                sy = Y[k] - Y[k - 1]
                path += math.sqrt(sx * sx + sy * sy)
            vy = abs(v_y[k])
            if vy > max_vy:
                max_vy = vy
            if k + 1 < n:
                w = t[k + 1] - t[k]
                dts[k] = w
                total_time += w
                if icr_outside(v_y[k], omega[k], a, b):
                    out_time += w
        if k < m:
            cv = abs(cmd_v_x[k])
            cw = abs(cmd_omega[k])
            cvw = abs(cmd_v_x[k] * cmd_omega[k])
            if cv > max_vx:
                max_vx = cv
            if cw > max_w:
                max_w = cw
            if cvw > max_vxw:
                max_vxw = cvw
            if cmd_t[k] >= start:
                rest_vx += cv
                rest_w += cw
                n_rest += 1
        if first < 0 and k < n_mark and mark[k] == marked:
            first = k
    w = np.median(dts) if n >= 2 else 1.0
    total_time += w
    if icr_outside(v_y[n - 1], omega[n - 1], a, b):
        out_time += w
    return (head, dist, head_from if head_from < n else -1, pos_from if pos_from < n else -1,
            dist0, max_dist, path, rest_vx, rest_w, n_rest, max_vxw, max_vx, max_w, max_vy,
            out_time / total_time if total_time > 0.0 else math.nan, first)


@jitable
def table_values(rows: Any, cols: tuple[int, int, int, int, int, int, int, int, int, int],
                 gx: float, gy: float, gth: float, eps1: float, bound: float, a: float,
                 b: float, rest_window: float, failed: float) -> Any:
    """:func:`metric_values` of a table of rows (the odometry and the commands on one time
    base, as the offline closed loop records them), ``mark`` its mode column and ``marked``
    ``failed``. ``cols``: the columns ``t, X, Y, theta, v_y, omega, cmd_v_x, cmd_omega,
    tau_s, mode``. One call from Python, no column copied (:func:`compute_table_metrics`)."""
    t = rows[:, cols[0]]
    return metric_values(t, rows[:, cols[1]], rows[:, cols[2]], rows[:, cols[3]],
                         rows[:, cols[4]], rows[:, cols[5]], t, rows[:, cols[6]],
                         rows[:, cols[7]], gx, gy, gth, eps1, bound, a, b, rest_window,
                         rows[:, cols[9]], failed)


_compiled: dict[str, Any] = {}


def _compiled_fn(name: str, fn: Any) -> Any:
    """``fn`` compiled when numba is already active in this process (after a compiled closed
    loop), else ``fn`` itself (a bag report need not load numba)."""
    if not jit.active():
        return fn
    out = _compiled.get(name)
    if out is None:
        out = _compiled[name] = jit.compile_fast(fn, error_model="numpy", nogil=True)
    return out


def _metric_values() -> Any:
    """:func:`metric_values`, compiled if numba is active (:func:`_compiled_fn`)."""
    return _compiled_fn("metric_values", metric_values)


def _col(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)  # a column of a table stays a view (no copy)


def compute_metrics(
    run: RunData, goal: tuple[float, float, float], *, epsilon, k2: float, gamma: float,
    a: float, b: float, control_rate: float | None,
) -> dict[str, Any]:
    """The metrics of a run, as plain JSON types (None where undefined)."""
    gx, gy, gth = goal
    bound = position_bound(epsilon, k2)
    t = _col(run.t)
    cols = [t, *(_col(x) for x in (run.X, run.Y, run.theta, run.v_y, run.omega, run.cmd_t,
                                   run.cmd_v_x, run.cmd_omega))]
    fn = _metric_values()
    if fn is metric_values:  # interpreted: Python floats are five times faster than numpy's
        cols = [c.tolist() for c in cols]
    values = fn(*cols, float(gx), float(gy), float(gth), float(epsilon[0]), float(bound),
                float(a), float(b), REST_WINDOW, cols[0][:0], 0.0)  # no mark
    return _as_dict(values, t, len(run.cmd_t), bound, run.tau_s, gamma, control_rate)


#: The columns :func:`compute_table_metrics` reads, in the order of :func:`table_values`.
TABLE_COLUMNS = ("t", "X", "Y", "theta", "v_y", "omega", "cmd_v_x", "cmd_omega", "tau_s",
                 "mode")


def compute_table_metrics(
    rows: np.ndarray, columns: tuple[str, ...], goal: tuple[float, float, float], *, epsilon,
    k2: float, gamma: float, a: float, b: float, control_rate: float | None, failed: int,
) -> dict[str, Any]:
    """:func:`compute_metrics` of a table of rows (``columns`` names them; the commands on the
    odometry's time base, ``tau_s`` the last scaled time), plus ``failed`` (a row's mode is
    ``failed``) and ``failed_at`` (the first such row's time, else None): the same numbers
    to the bit, in one compiled call when numba is active (:func:`table_values`)."""
    cols = _table_columns(tuple(columns))
    fn = _compiled_fn("table_values", table_values)
    if fn is table_values:  # interpreted: on Python floats (compute_metrics)
        c = {name: rows[:, i] for name, i in zip(TABLE_COLUMNS, cols)}
        run = RunData(c["t"], c["X"], c["Y"], c["theta"], rows[:, columns.index("v_x")],
                      c["v_y"], c["omega"], c["t"], c["cmd_v_x"], c["cmd_omega"],
                      float(c["tau_s"][-1]))
        m = compute_metrics(run, goal, epsilon=epsilon, k2=k2, gamma=gamma, a=a, b=b,
                            control_rate=control_rate)
        hit = np.nonzero(c["mode"] == failed)[0]
        first = int(hit[0]) if hit.size else -1
    else:
        gx, gy, gth = goal
        bound = position_bound(epsilon, k2)
        values = fn(rows, cols, float(gx), float(gy), float(gth), float(epsilon[0]),
                    float(bound), float(a), float(b), REST_WINDOW, float(failed))
        first = values[-1]
        m = _as_dict(values, rows[:, cols[0]], len(rows), bound, float(rows[-1, cols[8]]),
                     gamma, control_rate)
    m["failed"] = first >= 0
    m["failed_at"] = float(rows[first, cols[0]]) if first >= 0 else None
    return m


@functools.lru_cache(maxsize=8)
def _table_columns(columns: tuple[str, ...]) -> tuple[int, ...]:
    return tuple(columns.index(c) for c in TABLE_COLUMNS)


def _as_dict(values: tuple, t: np.ndarray, m: int, bound: float, tau_s: float | None,
             gamma: float, control_rate: float | None) -> dict[str, Any]:
    """The numbers of :func:`metric_values` as the metrics' JSON types (None where
    undefined); ``m``: the number of commands."""
    (head, dist, head_from, pos_from, dist0, max_dist, path, rest_vx, rest_w, n_rest, max_vxw,
     max_vx, max_w, max_vy, icr_frac, _) = values
    head_settle = None if head_from < 0 else float(t[head_from])
    pos_settle = None if pos_from < 0 else float(t[pos_from])
    return {
        "final_heading_error": float(head),
        "final_position_error": float(dist),
        "heading_settle_time": head_settle,
        "position_settle_time": pos_settle,
        # Both bounds held from here on (None: one of them never settles).
        "settle_time": None if head_settle is None or pos_settle is None else max(
            head_settle, pos_settle),
        "position_bound": bound,
        "start_distance": float(dist0),
        "max_distance": float(max_dist),  # farthest from the goal
        "path_length": float(path),
        # The commands over the last REST_WINDOW s: ~0 for a robot that rests at its goal.
        "rest_mean_abs_vx": float(rest_vx / n_rest) if n_rest else None,
        "rest_mean_abs_omega": float(rest_w / n_rest) if n_rest else None,
        "max_abs_vx_omega": float(max_vxw) if m else None,
        "max_abs_vx": float(max_vx) if m else None,
        "max_abs_omega": float(max_w) if m else None,
        "max_abs_vy": float(max_vy),
        "icr_outside_fraction": float(icr_frac),
        "final_scaled_time": None if tau_s is None else float(tau_s),
        "gamma": float(gamma),
        "control_rate": None if control_rate is None else float(control_rate),
        "duration": float(t[-1] - t[0]),
        "samples": int(len(t)),
    }


def converged(m: dict[str, Any], epsilon1: float) -> bool:
    """Both errors inside their bounds at the end (the paper's (45)-(46))."""
    return m["final_heading_error"] <= epsilon1 and m["final_position_error"] <= m[
        "position_bound"
    ]


def fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)
