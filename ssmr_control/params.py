"""Parameters of the stabilizer and of the controller node, validated into a typed object."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from ssmr_common.params import Param, ParameterError, Spec, check_fields, from_spec

_POS = dict(lo=0.0, lo_open=True)
# Gains and decay rates: above these the law's arithmetic can overflow for poses in range (tested by
# test_properties_core.py); far beyond anything a robot needs.
_GAIN = dict(lo=0.0, lo_open=True, hi=1e4)
# Ultimate bounds and schedule widths (rad, m): below 1e-6 the product psi1 psi2 of (33) can
# underflow to 0 and u_omega overflow.
_WIDTH = dict(lo=1e-6, hi=1e3)

#: Every parameter of the ``ssmr_controller`` node (the offline runner reads the same).
CONTROLLER_SPEC = Spec([
    Param("goal", [0.0, 0.0, 0.0], "goal pose [X, Y, theta] in the odom frame (m, m, rad)",
          length=3, lo=-1e6, hi=1e6),
    Param("gamma", 8.0, "Gamma (18): the bound on |v_x omega| (m/s^2)", **_POS),
    Param("rho", 10.0, "rho: bound on the skid disturbance |d| = 2|v_y| (m/s)", **_GAIN),
    Param("k1", 5.0, "k1 of (32) (1/s)", **_GAIN),
    Param("k2", 5.0, "k2 of (33) (1/s)", **_GAIN),
    Param("epsilon", [0.05, 0.05, 0.05], "[eps1, eps2, eps3]: limits of psi_i (44) and eps3 of (33)",
          length=3, **_WIDTH),
    Param("psi0", [math.pi / 2, 2.0], "[psi10, psi20]: initial excess of psi_i (44); with"
          " psi0_from_error: [heading swing of a sweep (rad), largest psi2 of a sweep (m)]",
          length=2, **_WIDTH),
    Param("alpha", [2.0, 2.0], "[alpha1, alpha2]: decay rates of psi_i (44) (1/s)",
          length=2, **_GAIN),
    Param("xi0", [0.0, -1.0], "[xi1, xi2]: initial oscillator state (29), a unit vector",
          length=2, lo=-1.0, hi=1.0),
    Param("scaling", "paper", "input scaling (47)-(50): 'paper' (eta/s), 'sqrt' (eta/sqrt(s)),"
          " 'none'", choices=("paper", "sqrt", "none")),
    Param("v_max", 0.0, "limit on |v_x| folded into kappa (m/s), 0 = none", lo=0.0),
    Param("omega_max", 0.0, "limit on |omega| folded into kappa (rad/s), 0 = none", lo=0.0),
    Param("discretization", "continuous",
          "'continuous': the paper's law sampled as is; 'sampled': the sampled-data law",
          choices=("continuous", "sampled")),
    Param("z3_bandwidth", 0.0, "sampled law: cap on the z3 loop gain k2 + rho^2/(rho|z3| + eps3)"
          " (1/s); a finite cap keeps odometry noise and delay from driving the oscillator,"
          " 0 = none (the exact discretisation of (37))", lo=0.0),
    # Extensions of the paper's law, all off by default (see ssmr_control/stabilizer.py).
    Param("psi0_from_error", False, "at each (re)start, fit xi0 and the amplitudes psi_i(0) to"
          " the error, with psi0 as the shape [rad, m] of the ellipse, instead of the fixed xi0 and"
          " psi0 (no start transient; false = the paper)"),
    Param("z3_deadband", 0.0, "half-width of a dead band on z3 (m): inside it the z3 loop (33)"
          " leaves the oscillator alone, so odometry noise does not drive it; 0 = none",
          lo=0.0, hi=1.0),
    Param("initial_rotation_tolerance", 0.0, "rotate in place to face the goal (or to put it"
          " straight behind) first when its bearing is farther off than this (rad) and it is"
          " farther than reengage_tolerance[0]; 0 = off", lo=0.0, hi=math.pi),
    Param("goal_tolerance", [0.0, 0.0], "[xy (m), yaw (rad)]: hold (command zero) once the"
          " pose is this close to the goal; judged again on the mean pose at rest, which"
          " turns in place again if 1.5x the yaw off, and drives again if 1.75x the xy off;"
          " [0, 0] = never hold (the paper)",
          length=2, lo=0.0, hi=10.0),
    Param("reengage_tolerance", [0.0, 0.0], "[xy (m), yaw (rad)]: leave the hold and restart"
          " when the pose is pushed farther than this from the goal; each > goal_tolerance when"
          " holding is on", length=2, lo=0.0, hi=10.0),
    Param("accel_max", [0.0, 0.0], "[a_v (m/s^2), a_omega (rad/s^2)]: the command never"
          " changes by more than a T from one sample to the next (T the period); the time"
          " scaling (47)-(50) slows so that the law's state follows the command sent (a"
          " downstream velocity smoother or driver with the same or looser limits changes"
          " nothing); 0 = none", length=2, lo=0.0, hi=1e4),
    Param("progress_distance", 0.02, "progress check (Nav2's required_movement_radius): the"
          " distance to the goal must shrink by this (or the heading error by this over 0.1 m,"
          " in rad) within progress_timeout (m)", lo=0.0, lo_open=True, hi=10.0),
    Param("progress_timeout", 0.0, "progress check (Nav2's movement_time_allowance): no"
          " progress for this long (s) stops the robot in mode 'failed' (diagnostics ERROR)"
          " until a new goal, a reset or a push out of reengage_tolerance; at least two"
          " odometry periods; 0 = off", lo=0.0, hi=1e4),
    Param("latency", 0.0, "the delay from a pose to the effect of the command computed from"
          " it (s): the odometry's age plus the command's way to the wheels; the law acts on"
          " the pose predicted that far ahead with the last command (a Smith predictor,"
          " unicycle kinematics (1) with v_y = 0); 0 = none", lo=0.0, hi=1.0),
    # Node-level parameters (the shell): ignored by the pure core.
    Param("stamped", False, "publish geometry_msgs/TwistStamped instead of Twist",
          read_only=True),
    Param("odom_timeout", 0.5, "command a stop when no odometry came for this long (s)", **_POS),
    Param("odom_frame", "odom", "frame of the odometry pose and of the goal"),
    Param("base_frame", "base_link", "child frame of the odometry"),
    Param("enabled", True, "control on at start; the 'enable' service switches it"),
    Param("max_period", 0.25, "longest odometry interval integrated; longer restarts (s)", **_POS),
    Param("lockstep", False, "the simulator runs in lock-step: cmd_vel keeps every command"
          " until each reader has it (a recorder loses none); false (real time): only the"
          " newest, so that a slow driver is never handed a backlog", read_only=True),
    Param("managed", False, "a lifecycle (managed) node: starts unconfigured, commands only"
          " once configured and activated (ros2 lifecycle set, or a lifecycle manager);"
          " false: starts active", read_only=True),
    Param("max_goal_distance", 5.0, "refuse a goal (goal_pose or a new goal parameter) farther"
          " than this from the current pose (m); the goal at start-up is checked against the"
          " first odometry (too far: no motion, diagnostics ERROR); 0 = no limit",
          lo=0.0, hi=1e6),
])


@dataclass(frozen=True)
class ControllerParams:
    """Typed, immutable parameters of the stabilizer core (names after the paper)."""

    goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gamma: float = 8.0
    rho: float = 10.0
    k1: float = 5.0
    k2: float = 5.0
    epsilon: tuple[float, float, float] = (0.05, 0.05, 0.05)
    psi0: tuple[float, float] = (math.pi / 2, 2.0)
    alpha: tuple[float, float] = (2.0, 2.0)
    xi0: tuple[float, float] = (0.0, -1.0)
    scaling: str = "paper"
    v_max: float = 0.0
    omega_max: float = 0.0
    discretization: str = "continuous"
    z3_bandwidth: float = 0.0
    psi0_from_error: bool = False
    z3_deadband: float = 0.0
    initial_rotation_tolerance: float = 0.0
    goal_tolerance: tuple[float, float] = (0.0, 0.0)
    reengage_tolerance: tuple[float, float] = (0.0, 0.0)
    accel_max: tuple[float, float] = (0.0, 0.0)
    progress_distance: float = 0.02
    progress_timeout: float = 0.0
    latency: float = 0.0

    @property
    def holds(self) -> bool:
        """A goal hold is configured (goal_tolerance not [0, 0])."""
        return self.goal_tolerance[0] > 0.0 or self.goal_tolerance[1] > 0.0

    def __post_init__(self) -> None:
        check_fields(self, CONTROLLER_SPEC)
        check_consistency(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, strict: bool = True) -> ControllerParams:
        """Validate ``values`` (a ROS-style parameter dict) against :data:`CONTROLLER_SPEC`."""
        return from_spec(cls, CONTROLLER_SPEC, values, strict)

    def replace(self, **changes: Any) -> ControllerParams:
        """A copy with ``changes``, each validated."""
        merged = {f.name: getattr(self, f.name) for f in fields(self)}
        merged.update(changes)
        return ControllerParams.from_dict(merged)

    def position_bound(self) -> float:
        """Bound on the position error, (46) with |x3| <= sqrt(eps3/k2) from (38).

        (38), V1' <= -k2 z3^2 + eps3 = -2 k2 V1 + eps3, gives z3^2/2 -> eps3/(2 k2), i.e.
        |z3| <= sqrt(eps3/k2); the printed (39), (45) drop the factor 2.
        """
        return position_bound(self.epsilon, self.k2, corrected=True)


def position_bound(epsilon, k2: float, corrected: bool = True) -> float:
    """(46): ``sqrt((e1^2/4 + 1) e2^2 + e1 e2 x3/2 + x3^2/4)`` with ``x3`` the bound on |x3|.

    From the inverse of (21)-(22): ``|q~*|^2 = x2^2 + ((x3 + x1 x2)/2)^2``. ``corrected``
    takes ``x3 = sqrt(eps3/k2)``, else the printed ``sqrt(eps3/(2 k2))``.
    """
    e1, e2, e3 = epsilon
    x3 = math.sqrt(e3 / k2) if corrected else math.sqrt(e3 / (2.0 * k2))
    return math.sqrt((0.25 * e1 * e1 + 1.0) * e2 * e2 + 0.5 * e1 * e2 * x3 + 0.25 * x3 * x3)


def check_progress_timeout(timeout: float, period: float) -> None:
    """``progress_timeout`` (on) must span at least two odometry periods of ``period`` s."""
    if timeout > 0.0 and period > 0.0 and timeout < 2.0 * period:
        raise ParameterError(
            "progress_timeout", f"must be 0 (off) or at least two odometry periods, >= "
            f"{2.0 * period:.4g} s (got {timeout:g})")


def check_consistency(p: ControllerParams) -> None:
    """Checks that involve more than one value (the spec checks each one alone)."""
    n = math.hypot(*p.xi0)
    if abs(n - 1.0) > 1e-6:
        raise ParameterError("xi0", f"must be a unit vector, |xi0| = 1 (got |xi0| = {n:.6g})")
    if p.holds:
        for i, what in enumerate(("xy", "yaw")):
            if not p.reengage_tolerance[i] > p.goal_tolerance[i]:
                raise ParameterError(
                    "reengage_tolerance",
                    f"reengage_tolerance[{i}] ({what}) must be > goal_tolerance[{i}] ="
                    f" {p.goal_tolerance[i]:g} when holding is on (got"
                    f" {p.reengage_tolerance[i]:g})")
    if p.psi0_from_error:
        return  # psi0 is then a shape, fitted to the error at each start
    for i in range(2):
        if p.psi0[i] <= p.epsilon[i]:
            raise ParameterError(
                "psi0",
                f"psi0[{i}] must be > epsilon[{i}] = {p.epsilon[i]:g}, so that the schedule (44)"
                f" starts wider than its limit (got {p.psi0[i]:g})",
            )
