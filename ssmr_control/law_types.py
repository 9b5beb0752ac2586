"""The law's types: its constants, state and command as NamedTuples of plain numbers.

One module of its own, so that :mod:`ssmr_control.law` and :mod:`ssmr_control.sampled` both
import it and neither imports the other. numba compiles functions over these types (no
classes of our own: :mod:`ssmr_common.jit`).
"""

from __future__ import annotations

from typing import NamedTuple

from .params import ControllerParams

TRACKING = 0  #: the law (21)-(33) drives the robot to the goal
HOLDING = 1  #: inside goal_tolerance: zero command until pushed out of reengage_tolerance
ALIGNING = 2  #: the law turns the robot in place to face the goal (initial rotation)
APPROACHING = 3  #: the law drives the robot to the goal's position, facing it
FAILED = 4  #: no progress within progress_timeout: zero command until a new goal, a reset or a push
TURNING = 5  #: at the goal's position: a turn in place to the goal's heading (the last leg in
#: steps under accel_max or for a goal heading far off the approach's; the hold's)
MODE_NAMES = ("tracking", "holding", "aligning", "approaching", "failed", "turning")

SCALING_CODES = {"paper": 0, "sqrt": 1, "none": 2}


class LawConsts(NamedTuple):
    """A :class:`ControllerParams` as plain numbers (:func:`law_consts`)."""

    gx: float  # goal (m, m, rad)
    gy: float
    gth: float
    gamma: float
    rho: float
    k1: float
    k2: float
    e1: float  # epsilon
    e2: float
    e3: float
    a1: float  # alpha
    a2: float
    p01: float  # psi0 (or [swing, reach] with from_error)
    p02: float
    xi01: float  # xi0
    xi02: float
    scaling: int  # SCALING_CODES
    v_max: float
    omega_max: float
    sampled: bool  # discretization 'sampled'
    z3_bandwidth: float
    from_error: bool  # psi0_from_error
    deadband: float  # z3_deadband
    rotation_tol: float  # initial_rotation_tolerance
    holds: bool
    tol_xy: float  # goal_tolerance
    tol_yaw: float
    re_xy: float  # reengage_tolerance
    re_yaw: float
    acc_v: float  # accel_max[0] (m/s^2), 0 = none
    acc_w: float  # accel_max[1] (rad/s^2), 0 = none
    prog_d: float  # progress_distance (m)
    prog_t: float  # progress_timeout (s), 0 = no progress check
    lat: float  # latency (s), 0 = none
    plain: bool  # none of the extensions that act before the law: law_compute is (21)-(52)


class LawState(NamedTuple):
    """The controller's state between samples."""

    xi1: float  # the oscillator (29), a unit vector
    xi2: float
    tau: float  # scaled time tau_s (49) since the start (s)
    th_err: float  # theta~, unwrapped across the +-pi cut
    th_prev: float  # the heading of the last sample
    has_th: bool  # th_err is defined (false right after a start)
    rate: float  # phase of xi to advance per second of real time (kappa u_omega)
    dtau: float  # kappa: scaled time per second of real time
    g10: float  # psi_i(0) - eps_i of this start (44)
    g20: float
    lgx: float  # the goal the law runs to (the initial rotation has its own)
    lgy: float
    lgth: float
    mode: int
    fresh: bool  # fit at the next sample (it needs the pose)
    outside: int  # samples in a row with z3 outside twice its band, the schedule spent; in
    # HOLDING the samples at rest so far (< 0: judged, law._at_rest)
    p_d: float  # progress check: distance to the goal at the last progress (m)
    p_y: float  # and the heading error to the leg's heading then (rad)
    p_t: float  # time since the last progress (s); < 0: not armed
    p_e: float  # time since the error last shrank (s): moving alone is progress this long at most
    fx: float  # the pose the progress check last measured from, or where it failed (the
    # push that ends the failure is from it); in HOLDING the mean pose at rest
    fy: float
    fth: float


class Command(NamedTuple):
    """One sample's command and internals (for diagnostics and recording)."""

    v_x: float  # saturated command kappa * v_x (m/s)
    omega: float  # saturated command kappa * omega (rad/s)
    v_x_nominal: float  # eta before scaling (in scaled time)
    omega_nominal: float
    s: float  # (48)
    kappa: float  # (50), corrected
    x1: float
    x2: float
    x3: float
    z1: float
    z2: float
    z3: float
    psi1: float
    psi2: float
    xi1: float
    xi2: float
    u_omega: float  # (33), per unit of scaled time (rad)
    tau_s: float  # (49) (s)
    theta_err: float  # unwrapped theta~ (rad)
    z3_residual: float  # sampled law: z3(+) minus its target (0: met exactly)
    mode: int  # TRACKING, HOLDING, ALIGNING, APPROACHING, FAILED or TURNING

    @property
    def saturated(self) -> bool:
        return self.kappa < 1.0


#: The command before any sample: at rest, kappa 1.
IDLE = Command(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, TRACKING)


def law_consts(p: ControllerParams) -> LawConsts:
    """The :class:`LawConsts` of validated parameters."""
    return LawConsts(
        float(p.goal[0]), float(p.goal[1]), float(p.goal[2]), float(p.gamma), float(p.rho),
        float(p.k1), float(p.k2), float(p.epsilon[0]), float(p.epsilon[1]),
        float(p.epsilon[2]), float(p.alpha[0]), float(p.alpha[1]), float(p.psi0[0]),
        float(p.psi0[1]), float(p.xi0[0]), float(p.xi0[1]), SCALING_CODES[p.scaling],
        float(p.v_max), float(p.omega_max), p.discretization == "sampled",
        float(p.z3_bandwidth), bool(p.psi0_from_error), float(p.z3_deadband),
        float(p.initial_rotation_tolerance), bool(p.holds), float(p.goal_tolerance[0]),
        float(p.goal_tolerance[1]), float(p.reengage_tolerance[0]),
        float(p.reengage_tolerance[1]), float(p.accel_max[0]), float(p.accel_max[1]),
        float(p.progress_distance), float(p.progress_timeout), float(p.latency),
        not (p.latency > 0.0 or p.holds or p.psi0_from_error
             or p.initial_rotation_tolerance > 0.0 or p.progress_timeout > 0.0))
