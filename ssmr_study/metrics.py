"""Metrics of a stabilization run, from arrays: the offline runner and the bag tools share it.

Inputs are what a real run has: odometry (time, pose, body twist) and the commands sent.
The velocity limits are judged on the commands (what the saturation guarantees), the skid
(``v_y``, ``x_ICR``) on the odometry twist (what the robot did).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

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


class MetricAcc(NamedTuple):
    """:func:`metric_values` part way through its samples (:func:`metric_start`)."""

    head_from: int  # index from which the heading error stays within eps1
    pos_from: int  # the same for the position error and the bound
    dist0: float
    max_dist: float
    path: float
    max_vy: float
    out_time: float  # time with x_ICR outside [-a, b] (the last sample's weight apart)
    total_time: float
    head: float  # the last sample's heading and position errors
    dist: float
    rest_vx: float
    rest_w: float
    n_rest: int
    max_vxw: float
    max_vx: float
    max_w: float
    first: int  # the first marked sample, -1: none
    px: float  # the last sample's position (the path's next step)
    py: float


@jitable
def metric_start() -> MetricAcc:
    return MetricAcc(0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0,
                     -1, 0.0, 0.0)


@jitable(inline=True)  # once per sample: in the table's pass and in the compiled closed loop
def metric_odometry(acc: MetricAcc, k: int, X: float, Y: float, theta: float, v_y: float,
                    omega: float, last: bool, w: float, gx: float, gy: float, gth: float,
                    eps1: float, bound: float, a: float, b: float) -> MetricAcc:
    """``acc`` with odometry sample ``k``; ``w`` the time to the next (unless ``last``)."""
    dx = X - gx
    dy = Y - gy
    dist = math.sqrt(dx * dx + dy * dy)
    head = heading_err(theta, gth)
    dist0 = acc.dist0
    max_dist = acc.max_dist
    if k == 0:
        dist0 = dist
        max_dist = dist
    elif dist > max_dist:
        max_dist = dist
    head_from = k + 1 if head > eps1 else acc.head_from
    pos_from = k + 1 if dist > bound else acc.pos_from
    path = acc.path
    if k > 0:
        sx = X - acc.px
        sy = Y - acc.py
        path += math.sqrt(sx * sx + sy * sy)
    vy = abs(v_y)
    max_vy = vy if vy > acc.max_vy else acc.max_vy
    total_time = acc.total_time
    out_time = acc.out_time
    if not last:
        total_time += w
        if icr_outside(v_y, omega, a, b):
            out_time += w
    return MetricAcc(head_from, pos_from, dist0, max_dist, path, max_vy, out_time, total_time,
                     head, dist, acc.rest_vx, acc.rest_w, acc.n_rest, acc.max_vxw, acc.max_vx,
                     acc.max_w, acc.first, X, Y)


@jitable(inline=True)
def metric_command(acc: MetricAcc, t: float, v_x: float, omega: float,
                   start: float) -> MetricAcc:
    """``acc`` with the command sent at ``t``; ``start``: where the rest window begins."""
    cv = abs(v_x)
    cw = abs(omega)
    cvw = abs(v_x * omega)
    max_vx = cv if cv > acc.max_vx else acc.max_vx
    max_w = cw if cw > acc.max_w else acc.max_w
    max_vxw = cvw if cvw > acc.max_vxw else acc.max_vxw
    rest_vx, rest_w, n_rest = acc.rest_vx, acc.rest_w, acc.n_rest
    if t >= start:
        rest_vx += cv
        rest_w += cw
        n_rest += 1
    return MetricAcc(acc.head_from, acc.pos_from, acc.dist0, acc.max_dist, acc.path,
                     acc.max_vy, acc.out_time, acc.total_time, acc.head, acc.dist, rest_vx,
                     rest_w, n_rest, max_vxw, max_vx, max_w, acc.first, acc.px, acc.py)


@jitable(inline=True)
def metric_mark(acc: MetricAcc, k: int, mark: float, marked: float) -> MetricAcc:
    """``acc`` with sample ``k``'s mark (the first one equal to ``marked`` is kept)."""
    if acc.first >= 0 or mark != marked:
        return acc
    return MetricAcc(acc.head_from, acc.pos_from, acc.dist0, acc.max_dist, acc.path,
                     acc.max_vy, acc.out_time, acc.total_time, acc.head, acc.dist,
                     acc.rest_vx, acc.rest_w, acc.n_rest, acc.max_vxw, acc.max_vx, acc.max_w,
                     k, acc.px, acc.py)


@jitable
def metric_end(acc: MetricAcc, n: int, v_y: float, omega: float, a: float, b: float,
               dts: Any) -> tuple[float, float, int, int, float, float, float, float, float,
                                  int, float, float, float, float, float, int]:
    """The numbers of :func:`metric_values` from ``acc`` after ``n`` odometry samples (at
    least one); ``v_y``, ``omega``: the last one's; ``dts``: the ``n - 1`` periods, whose
    median the last sample weighs."""
    w = np.median(dts) if n >= 2 else 1.0
    total_time = acc.total_time + w
    out_time = acc.out_time
    if icr_outside(v_y, omega, a, b):
        out_time += w
    return (acc.head, acc.dist, acc.head_from if acc.head_from < n else -1,
            acc.pos_from if acc.pos_from < n else -1, acc.dist0, acc.max_dist, acc.path,
            acc.rest_vx, acc.rest_w, acc.n_rest, acc.max_vxw, acc.max_vx, acc.max_w,
            acc.max_vy, out_time / total_time if total_time > 0.0 else math.nan, acc.first)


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
    in the same pass (a table's rows are read once), each sum in sample order, sample by
    sample through :class:`MetricAcc` (the compiled closed loop takes the same steps as it
    records its rows). Plain arithmetic only (no hypot, sums in order): compiled or not, the
    same numbers to the bit.
    """
    n = len(t)
    m = len(cmd_t)
    n_mark = len(mark)
    dts = np.empty(max(n - 1, 0))  # each sample's weight, the last one's apart
    start = cmd_t[m - 1] - rest_window if m > 0 else 0.0
    acc = metric_start()
    for k in range(max(n, m, n_mark)):
        if k < n:
            w = 0.0
            if k + 1 < n:
                w = t[k + 1] - t[k]
                dts[k] = w
            acc = metric_odometry(acc, k, X[k], Y[k], theta[k], v_y[k], omega[k], k + 1 >= n,
                                  w, gx, gy, gth, eps1, bound, a, b)
        if k < m:
            acc = metric_command(acc, cmd_t[k], cmd_v_x[k], cmd_omega[k], start)
        if k < n_mark:
            acc = metric_mark(acc, k, mark[k], marked)
    return metric_end(acc, n, v_y[n - 1], omega[n - 1], a, b, dts)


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
    if fn is not table_values:
        mc = metric_consts(goal, epsilon=epsilon, k2=k2, a=a, b=b, failed=failed)
        return table_metrics(fn(rows, cols, *mc), rows, columns, mc[4], gamma, control_rate)
    # Interpreted: on Python floats (compute_metrics).
    c = {name: rows[:, i] for name, i in zip(TABLE_COLUMNS, cols)}
    run = RunData(c["t"], c["X"], c["Y"], c["theta"], rows[:, columns.index("v_x")], c["v_y"],
                  c["omega"], c["t"], c["cmd_v_x"], c["cmd_omega"], float(c["tau_s"][-1]))
    m = compute_metrics(run, goal, epsilon=epsilon, k2=k2, gamma=gamma, a=a, b=b,
                        control_rate=control_rate)
    hit = np.nonzero(c["mode"] == failed)[0]
    return _with_failed(m, int(hit[0]) if hit.size else -1, c["t"])


def metric_consts(goal: tuple[float, float, float], *, epsilon, k2: float, a: float, b: float,
                  failed: int) -> tuple[float, ...]:
    """The constants of :func:`table_values` after ``rows, cols`` (and of the compiled
    closed loop's metrics): ``gx, gy, gth, eps1, bound, a, b, rest_window, marked``."""
    gx, gy, gth = goal
    return (float(gx), float(gy), float(gth), float(epsilon[0]),
            float(position_bound(epsilon, k2)), float(a), float(b), REST_WINDOW, float(failed))


def table_metrics(values: tuple, rows: np.ndarray, columns: tuple[str, ...], bound: float,
                  gamma: float, control_rate: float | None) -> dict[str, Any]:
    """The metrics' dict of :func:`table_values`' numbers for ``rows`` (named by
    ``columns``), ``failed`` and ``failed_at`` included (:func:`compute_table_metrics`)."""
    cols = _table_columns(tuple(columns))
    t = rows[:, cols[0]]
    m = _as_dict(values, t, len(rows), bound, float(rows[-1, cols[8]]), gamma, control_rate)
    return _with_failed(m, values[-1], t)


def _with_failed(m: dict[str, Any], first: int, t: np.ndarray) -> dict[str, Any]:
    """``m`` with ``failed`` and ``failed_at`` (the time of row ``first``; -1: none)."""
    m["failed"] = first >= 0
    m["failed_at"] = float(t[first]) if first >= 0 else None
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
