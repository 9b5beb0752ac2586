"""Properties of the pure cores for generated inputs (Hypothesis; see props.py for profiles).

* The laws (``discretization`` 'continuous', the paper's, and 'sampled'), through the public
  API only (``Stabilizer(ControllerParams(...))``, ``compute``/``advance``, ``step``): for
  any pose and goal in the declared range and any parameters of CONTROLLER_SPEC, over a
  few samples, the command is finite, within ``v_max``/``omega_max`` when they are set, and
  ``|v_x omega| <= Gamma (1 + 1e-9)`` when the scaling is on ('paper', 'sqrt').
* The plants (``make_plant``, kinematic and dynamic, Coulomb exact/Moreau and tanh, with
  any SimParams of SIM_SPEC) and the same through RobotDriver: never NaN for finite
  bounded commands.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from ssmr_control.params import CONTROLLER_SPEC, ControllerParams
from ssmr_control.stabilizer import Stabilizer
from ssmr_sim.driver import RobotDriver, make_plant
from ssmr_sim.params import SIM_SPEC, SimParams

from props import coordinate, examples, typed_params

TOL = 1e-9
#: Absolute slack at the scale of subnormal numbers: kappa = v_max / |v_x| is subnormal when
#: v_max is (the spec allows any v_max > 0), and loses relative precision there.
TINY = 1e-300
poses = st.tuples(coordinate(CONTROLLER_SPEC), coordinate(CONTROLLER_SPEC),
                  coordinate(CONTROLLER_SPEC))
#: Sample periods (s): 1 MHz to 1 Hz (the node integrates at most max_period, 0.25 s default).
periods = st.floats(min_value=1e-6, max_value=1.0)


def check_command(p: ControllerParams, v_x: float, omega: float) -> None:
    assert math.isfinite(v_x) and math.isfinite(omega), (v_x, omega)
    if p.v_max > 0.0:
        assert abs(v_x) <= p.v_max * (1.0 + TOL) + TINY, (v_x, p.v_max)
    if p.omega_max > 0.0:
        assert abs(omega) <= p.omega_max * (1.0 + TOL) + TINY, (omega, p.omega_max)
    if p.scaling in ("paper", "sqrt"):
        assert abs(v_x * omega) <= p.gamma * (1.0 + TOL) + TINY, (v_x, omega, p.gamma)


def unicycle(X: float, Y: float, theta: float, v: float, w: float, T: float):
    """The pose after ``T`` s of ``(v, w)`` held (the kinematics (19) without skid)."""
    th = theta + w * T
    if abs(w * T) > 1e-9:
        return X + v / w * (math.sin(th) - math.sin(theta)), \
            Y - v / w * (math.cos(th) - math.cos(theta)), th
    return X + v * T * math.cos(theta), Y + v * T * math.sin(theta), th


@pytest.mark.slow
@examples(150)
@given(p=typed_params(ControllerParams, CONTROLLER_SPEC), pose=poses,
       T=periods, n=st.integers(1, 4), use_step=st.booleans(),
       jumps=st.lists(poses, min_size=4, max_size=4), jump=st.booleans())
@example(p=ControllerParams(), pose=(0.0, 1.0, 0.0), T=5e-4, n=4, use_step=False,
         jumps=[(0.0, 0.0, 0.0)] * 4, jump=False)  # the paper's case
@example(p=ControllerParams(discretization="sampled", v_max=0.3, omega_max=3.0,
                            z3_bandwidth=10.0),
         pose=(0.0, 1.0, 0.0), T=0.02, n=4, use_step=True, jumps=[(0.0, 0.0, 0.0)] * 4,
         jump=False)  # config/minitracker.yaml
def test_laws_give_finite_commands_within_the_limits(p, pose, T, n, use_step, jumps, jump):
    stab = Stabilizer(p)
    X, Y, th = pose
    for k in range(n):
        if use_step:
            out = stab.step(X, Y, th, T)
        else:
            out = stab.compute(X, Y, th, T)
        check_command(p, out.v_x, out.omega)
        assert math.isfinite(out.tau_s) and out.tau_s >= 0.0
        if not use_step:
            stab.advance(T)
        # Next pose: where the command takes the robot, or anywhere (odometry jumps).
        X, Y, th = jumps[k] if jump else unicycle(X, Y, th, out.v_x, out.omega, T)
        if not all(map(math.isfinite, (X, Y, th))) or max(abs(X), abs(Y)) > 1e6:
            break  # left the declared range of poses


commands = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))


def _state_ok(st_) -> bool:
    return all(map(math.isfinite, (st_.X, st_.Y, st_.theta, st_.v_x, st_.v_y, st_.omega)))


@examples(60)
@given(sim=typed_params(SimParams, SIM_SPEC), cmds=st.lists(commands, min_size=1, max_size=5),
       dt=st.floats(min_value=1e-6, max_value=0.1))
def test_plants_never_produce_nan(sim, cmds, dt):
    plant = make_plant(sim)
    for v, w in cmds:
        st_ = plant.step(v, w, dt)
        assert _state_ok(st_), (sim, v, w, st_)


@examples(40)
@given(sim=typed_params(SimParams, SIM_SPEC), cmds=st.lists(commands, min_size=1, max_size=5))
def test_robot_driver_never_produces_nan(sim, cmds):
    drv = RobotDriver(make_plant(sim), sim)
    # An odometry period, or 20 plant steps if that is shorter (a 1 Hz odometry over a
    # 1 MHz plant is a million steps per period: correct, but too slow for the suite).
    span = min(drv.odom_period, 20 * drv.dt)
    t = 0.0
    for v, w in cmds:
        drv.command(t, v, w)
        t += span
        assert _state_ok(drv.advance(t))
        m = drv.odometry(drv.time)
        assert all(map(math.isfinite, m)), m
