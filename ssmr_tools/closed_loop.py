"""The inner loop of the offline closed loop: controller sample, record, plant periods.

Plain typed Python with no numpy, so that it compiles with the cores when the package is
built with mypyc (``SSMR_MYPYC=1``, see setup.py); :func:`ssmr_tools.experiment.simulate`
wraps it.
"""

from __future__ import annotations

from ssmr_control.stabilizer import Stabilizer
from ssmr_sim.driver import RobotDriver

Row = tuple[float, float, float, float, float, float, float, float, float, float, float,
            float, float, float, float, float, float, float, float, float]


Push = tuple[float, float, float]  # (t, dx, dy): at time t the robot is moved by (dx, dy)
# in its body frame (a shove, a kidnap), between two odometry messages


def run(stab: Stabilizer, drv: RobotDriver, n: int,
        pushes: tuple[Push, ...] = ()) -> list[Row]:
    """``n`` odometry periods of ``drv``, the controller sampled at each; ``n + 1`` rows.

    A row is the ground truth at the odometry time and the sample's output, in the order of
    :data:`ssmr_tools.experiment.COLUMNS`. With no driver condition on (``drv.trivial``),
    the driver is the plain zero-order hold and the plant is stepped directly: the same
    arithmetic, a third of the time per period.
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
        while pending and pending[0][0] <= t + 1e-9:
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
            out.u_omega, out.tau_s,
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
