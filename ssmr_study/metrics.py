"""Metrics of a stabilization run, from arrays: the offline runner and the bag tools share it.

Inputs are what a real run has: odometry (time, pose, body twist) and the commands sent.
The velocity limits are judged on the commands (what the saturation guarantees), the skid
(``v_y``, ``x_ICR``) on the odometry twist (what the robot did).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssmr_control.params import position_bound

REST_WINDOW = 5.0  # s: the end of a run over which "at rest" is judged
ICR_OMEGA_MIN = 0.05  # rad/s: below this x_ICR = -v_y/omega is meaningless
_ICR_TOL = 1e-6  # m: an axle that sticks has x_ICR on the bound up to rounding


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


def heading_error(theta: np.ndarray, goal_theta: float) -> np.ndarray:
    return np.abs((np.asarray(theta) - goal_theta + np.pi) % (2 * np.pi) - np.pi)


def settle_time(t: np.ndarray, err: np.ndarray, bound: float) -> float | None:
    """First time after which ``err <= bound`` holds until the end; None if it never does."""
    outside = np.nonzero(err > bound)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


def icr_outside_mask(v_y: np.ndarray, omega: np.ndarray, a: float, b: float) -> np.ndarray:
    """Samples where |omega| > 0.05 rad/s and x_ICR = -v_y/omega is outside [-a, b] (2), (17)."""
    turning = np.abs(omega) > ICR_OMEGA_MIN
    with np.errstate(divide="ignore", invalid="ignore"):
        x_icr = np.where(turning, -v_y / np.where(turning, omega, 1.0), 0.0)
    return turning & ((x_icr < -a - _ICR_TOL) | (x_icr > b + _ICR_TOL))


def _durations(t: np.ndarray) -> np.ndarray:
    """Weight of each sample: the time until the next one (the last gets the median)."""
    if len(t) < 2:
        return np.ones_like(t)
    d = np.diff(t)
    return np.append(d, np.median(d))


def compute_metrics(
    run: RunData, goal: tuple[float, float, float], *, epsilon, k2: float, gamma: float,
    a: float, b: float, control_rate: float | None,
) -> dict[str, Any]:
    """The metrics of a run, as plain JSON types (None where undefined)."""
    gx, gy, gth = goal
    pos_err = np.hypot(run.X - gx, run.Y - gy)
    head_err = heading_error(run.theta, gth)
    bound = position_bound(epsilon, k2)
    vxw = np.abs(run.cmd_v_x * run.cmd_omega)
    outside = icr_outside_mask(run.v_y, run.omega, a, b)
    dur = _durations(run.t)

    def mx(x):
        return float(np.max(np.abs(x))) if len(x) else None

    def mean_abs(x):
        return float(np.mean(np.abs(x))) if len(x) else None

    head_settle = settle_time(run.t, head_err, epsilon[0])
    pos_settle = settle_time(run.t, pos_err, bound)
    rest = run.cmd_t >= run.cmd_t[-1] - REST_WINDOW if len(run.cmd_t) else run.cmd_t > 0
    return {
        "final_heading_error": float(head_err[-1]),
        "final_position_error": float(pos_err[-1]),
        "heading_settle_time": head_settle,
        "position_settle_time": pos_settle,
        # Both bounds held from here on (None: one of them never settles).
        "settle_time": None if head_settle is None or pos_settle is None else max(
            head_settle, pos_settle),
        "position_bound": bound,
        "start_distance": float(pos_err[0]),
        "max_distance": float(np.max(pos_err)),  # farthest from the goal
        "path_length": float(np.sum(np.hypot(np.diff(run.X), np.diff(run.Y)))),
        # The commands over the last REST_WINDOW s: ~0 for a robot that rests at its goal.
        "rest_mean_abs_vx": mean_abs(run.cmd_v_x[rest]),
        "rest_mean_abs_omega": mean_abs(run.cmd_omega[rest]),
        "max_abs_vx_omega": mx(vxw),
        "max_abs_vx": mx(run.cmd_v_x),
        "max_abs_omega": mx(run.cmd_omega),
        "max_abs_vy": mx(run.v_y),
        "icr_outside_fraction": float(np.sum(dur[outside]) / np.sum(dur)),
        "final_scaled_time": None if run.tau_s is None else float(run.tau_s),
        "gamma": float(gamma),
        "control_rate": None if control_rate is None else float(control_rate),
        "duration": float(run.t[-1] - run.t[0]),
        "samples": int(len(run.t)),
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
