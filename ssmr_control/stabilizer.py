"""The practical oscillator stabilizer of Kozlowski and Pazderski, sampled (no ROS).

A thin object over the functions of :mod:`ssmr_control.law` (one source of the law for
the node, the offline runs and the compiled loop): it holds the parameters, the state and
the last command. Use::

    stab = Stabilizer(params)
    out = stab.compute(X, Y, theta, T)  # command for the current pose (law + saturation)
    ...hold out.v_x, out.omega for T seconds...
    stab.advance(T)                     # exact update of xi and tau_s over the period
    # or both at once: out = stab.step(X, Y, theta, T)

The equations, the sampled-data law and the extensions (fitted oscillator, initial
rotation, z3 dead band, goal hold) are described in :mod:`ssmr_control.law`.
"""

from __future__ import annotations

from .law import MOVING_ALLOWANCE, law_advance, law_compute, law_reset
from .law_types import (
    ALIGNING,
    APPROACHING,
    FAILED,
    HOLDING,
    IDLE,
    MODE_NAMES,
    TRACKING,
    TURNING,
    Command,
    LawState,
    law_consts,
)
from .params import ControllerParams

__all__ = ["ALIGNING", "APPROACHING", "FAILED", "HOLDING", "MODE_NAMES", "PROGRESS_FAILED",
           "TRACKING", "TURNING", "Command", "Output", "Stabilizer"]

#: Why the controller stopped in mode FAILED (``.format(params)``: the node's diagnostics).
PROGRESS_FAILED = ("no progress: the error did not shrink by progress_distance ="
                   " {0.progress_distance:g} m within progress_timeout = {0.progress_timeout:g} s,"
                   " or, while moving, not below its best within"
                   f" {MOVING_ALLOWANCE:g} progress_timeouts"
                   " (blocked, stalled or too heavy for its torque): stopped until a new goal,"
                   " a reset or a push out of reengage_tolerance")

#: One sample's command and internals (the name the node and tools use).
Output = Command


class Stabilizer:
    """Sampled practical stabilizer: (21)-(23), (28)-(29), (32)-(33), (44), (47)-(52)."""

    def __init__(self, params: ControllerParams) -> None:
        self.params = params
        self._c = law_consts(params)
        self.out: Command = IDLE
        self.reset()

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Restart the oscillator and the gain schedule (a new goal, a stop, a time jump)."""
        self.state: LawState = law_reset(self._c)

    def set_params(self, params: ControllerParams) -> None:
        """Change gains or limits on the fly; a new goal also restarts (see :meth:`reset`)."""
        new_goal = params.goal != self.params.goal or params.xi0 != self.params.xi0
        self.params = params
        self._c = law_consts(params)
        if new_goal:
            self.reset()

    @property
    def mode(self) -> int:
        """TRACKING, HOLDING, ALIGNING, APPROACHING, FAILED or TURNING (:data:`MODE_NAMES`)."""
        return self.state.mode

    # The oscillator (29) and the scaled time (49), readable and settable (tests, a resumed run).
    @property
    def xi1(self) -> float:
        return self.state.xi1

    @xi1.setter
    def xi1(self, value: float) -> None:
        self.state = self.state._replace(xi1=value)

    @property
    def xi2(self) -> float:
        return self.state.xi2

    @xi2.setter
    def xi2(self, value: float) -> None:
        self.state = self.state._replace(xi2=value)

    @property
    def tau_s(self) -> float:
        return self.state.tau

    @tau_s.setter
    def tau_s(self, value: float) -> None:
        self.state = self.state._replace(tau=value)

    # -- one sample ----------------------------------------------------------------------
    def compute(self, X: float, Y: float, theta: float, period: float | None = None) -> Command:
        """The command for the pose ``(X, Y, theta)`` (odom frame) at the current state.

        ``period`` is the hold time expected for this command; only the sampled-data law
        (``discretization='sampled'``) uses it.
        """
        self.state, self.out = law_compute(self._c, self.state, self.out, X, Y, theta,
                                           -1.0 if period is None else period)
        return self.out

    def advance(self, T: float) -> None:
        """Integrate (29) and (49) exactly over ``T`` seconds of held command."""
        self.state = law_advance(self.state, T)

    def step(self, X: float, Y: float, theta: float, T: float) -> Command:
        """:meth:`compute` then :meth:`advance` over ``T``."""
        out = self.compute(X, Y, theta, T)
        self.advance(T)
        return out
