"""Time scaling (49)-(52): a saturated run, re-timed by tau_s, is the unsaturated run."""

import numpy as np
import pytest

from ssmr_control.params import ControllerParams
from ssmr_control.stabilizer import Stabilizer
from ssmr_sim.friction import Segment
from ssmr_sim.plant import pose_increment


def _unicycle_run(p, T, duration):
    """Kinematic unicycle (19) with v_y = 0, the controller sampled every T."""
    stab = Stabilizer(p)
    X, Y, th = 0.0, 1.0, 0.0
    rows = []
    for k in range(int(round(duration / T))):
        out = stab.step(X, Y, th, T)
        rows.append((k * T, out.tau_s, X, Y, th, out.kappa))
        dz = pose_increment(th, out.v_x, out.omega, Segment(T, 0.0, 0.0))
        X, Y, th = X + dz.real, Y + dz.imag, th + out.omega * T
    return np.array(rows)


@pytest.mark.slow
def test_saturated_run_retimed_matches_unsaturated():
    T = 1e-4
    free = _unicycle_run(ControllerParams(gamma=1e9), T, 3.0)
    sat = _unicycle_run(ControllerParams(gamma=2.0), T, 10.0)
    assert free[:, 5].min() == 1.0
    assert sat[:, 5].min() < 0.05  # strongly saturated
    sel = sat[:, 1] <= 3.0 - T
    tau = sat[sel, 1]
    assert tau[-1] > 2.5
    for col in (2, 3, 4):
        ref = np.interp(tau, free[:, 0], free[:, col])
        err = np.max(np.abs(ref - sat[sel, col]))
        assert err < 2e-3, (col, err)
    # and it is not trivially close: the two runs differ in real time
    assert np.max(np.abs(np.interp(sat[sel, 0], free[:, 0], free[:, 2]) - sat[sel, 2])) > 0.1
