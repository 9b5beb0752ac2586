"""The metrics compiled and interpreted: the same numbers to the bit.

``simulate()`` computes its metrics in the compiled closed loop as it writes the rows when
numba is active (``closed_loop.run_law_measured``), ``measure()`` in one compiled call over
the rows (``metrics.table_values``), and interpreted otherwise (``compute_metrics`` on Python floats,
the mode column searched by numpy); a bag report runs ``compute_metrics`` on its own arrays,
whose commands need not share the odometry's time base. Both paths come from one source,
``metric_values`` (its steps, ``metric_odometry``, ``metric_command``, ``metric_mark``, are
what the loop takes); these tests hold them equal, ``failed`` and ``failed_at`` included.
"""

import json
import math

import numpy as np
import pytest
from test_jit import _python

from ssmr_common import jit
from ssmr_control.law_types import FAILED
from ssmr_study import metrics
from ssmr_study.experiment import COLUMNS, load_params, measure, run_loop, simulate

from conftest import ROOT

needs_numba = pytest.mark.skipif(not jit.enabled(), reason=f"no compiled path: {jit.describe()}")

PAPER = str(ROOT / "config" / "paper_gamma8.yaml")
MINI = str(ROOT / "config" / "minitracker.yaml")
# (files, overrides, duration, control rate): the paper's run, a run whose progress check
# fires (failed_at set), a noisy run with driver conditions.
CASES = [
    ([PAPER], {}, 10.0, 2000.0),
    ([MINI], {"ssmr_sim.initial_pose": [0.0, 1.0, 0.0], "ssmr_sim.mass": 1.6}, 10.0, None),
    ([MINI], {"ssmr_sim.initial_pose": [1.2, -0.9, -2.0]}, 20.0, None),
]

_RUN = """
import json, sys
from ssmr_study.experiment import load_params, simulate
cases = json.loads(sys.argv[1])
out = []
for files, over, dur, rate in cases:
    ctrl, sim = load_params(files, over)
    out.append(simulate(ctrl, sim, dur, rate, compiled=False).metrics)
print(json.dumps(out))
"""


@needs_numba
def test_simulate_metrics_compiled_equal_the_pure_python_ones():
    got = []
    for files, over, dur, rate in CASES:
        ctrl, sim = load_params(files, over)
        res = simulate(ctrl, sim, dur, rate)
        assert "run_law_measured" in metrics_loop_keys()  # the compiled path ran
        got.append(res.metrics)
    assert got[1]["failed"] and got[1]["failed_at"] is not None  # the case meant to fail
    assert not got[0]["failed"] and got[0]["failed_at"] is None
    code = "import sys\nsys.argv[1:] = [" + repr(json.dumps(CASES)) + "]\n" + _RUN
    plain = json.loads(_python(code, env={"SSMR_NUMBA": "0"}))
    # json's floats are their shortest repr: equal text is equal bits.
    assert [json.dumps(m) for m in got] == [json.dumps(m) for m in plain]


def _bag_like(seed: int) -> metrics.RunData:
    """Odometry at a jittery ~50 Hz and commands at another rate, as a bag holds them."""
    rng = np.random.default_rng(seed)
    n, m = 700, 530
    t = np.cumsum(rng.uniform(0.015, 0.025, n))
    cmd_t = np.sort(rng.uniform(t[0], t[-1], m))
    th = np.cumsum(rng.normal(0.0, 0.3, n))  # wraps past +-pi many times
    return metrics.RunData(t, np.cumsum(rng.normal(0, 0.01, n)), np.cumsum(rng.normal(0, 0.01, n)),
                           th, rng.normal(0, 0.3, n), rng.normal(0, 0.02, n),
                           rng.normal(0, 1.0, n), cmd_t, rng.normal(0, 0.3, m),
                           rng.normal(0, 1.0, m), 3.5)


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_metric_values_compiled_equal_interpreted_on_other_time_bases(seed):
    run = _bag_like(seed)
    cols = [run.t, run.X, run.Y, run.theta, run.v_y, run.omega, run.cmd_t, run.cmd_v_x,
            run.cmd_omega]
    consts = (0.01, -0.02, 0.3, 0.1, 0.05, 0.039, 0.037, metrics.REST_WINDOW)
    mark = np.where(np.arange(len(run.t)) >= 444, 3.0, 0.0)
    jit.enabled()  # numba active: _compiled_fn compiles
    fast = metrics._compiled_fn("metric_values", metrics.metric_values)
    assert jit.is_compiled(fast)
    for mk, want_first in ((mark, 444), (mark[:0], -1)):
        plain = metrics.metric_values(*(c.tolist() for c in cols), *consts, mk.tolist(), 3.0)
        compiled = fast(*cols, *consts, mk, 3.0)
        assert plain[-1] == compiled[-1] == want_first
        assert len(plain) == len(compiled) == 16
        for p, c in zip(plain, compiled):
            assert (math.isnan(p) and math.isnan(c)) or (
                np.float64(p).tobytes() == np.float64(c).tobytes()), (p, c)


@needs_numba
def test_table_metrics_are_compute_metrics_of_the_same_rows():
    ctrl, sim = load_params([MINI], {"ssmr_sim.initial_pose": [0.0, 1.0, 0.0],
                                     "ssmr_sim.mass": 1.6})
    res = simulate(ctrl, sim, 10.0)
    want = metrics.compute_metrics(res.run_data(), ctrl.goal, epsilon=ctrl.epsilon, k2=ctrl.k2,
                                   gamma=ctrl.gamma, a=sim.a, b=sim.b,
                                   control_rate=sim.odom_rate)
    failed = np.nonzero(res.column("mode") == FAILED)[0]
    want["failed"] = bool(failed.size)
    want["failed_at"] = float(res.column("t")[failed[0]]) if failed.size else None
    assert want["failed"]
    got = metrics.compute_table_metrics(res.data, COLUMNS, ctrl.goal, epsilon=ctrl.epsilon,
                                        k2=ctrl.k2, gamma=ctrl.gamma, a=sim.a, b=sim.b,
                                        control_rate=sim.odom_rate, failed=FAILED)
    assert json.dumps(got) == json.dumps(want) == json.dumps(res.metrics)


@needs_numba
@pytest.mark.parametrize("case", range(len(CASES)))
def test_the_loops_metrics_are_the_table_pass_to_the_bit(case):
    files, over, duration, rate = CASES[case]
    ctrl, sim = load_params(files, over)
    fused = simulate(ctrl, sim, duration, rate)  # the metrics taken in the loop
    table = measure(run_loop(ctrl, sim, duration, rate))  # one pass over the rows
    assert np.array_equal(fused.data, table.data)
    assert json.dumps(fused.metrics, sort_keys=True) == json.dumps(table.metrics, sort_keys=True)
    assert metrics._compiled.get("table_values") is not None  # measure()'s compiled pass


def metrics_loop_keys():
    from ssmr_study import closed_loop

    return closed_loop._compiled.keys()
