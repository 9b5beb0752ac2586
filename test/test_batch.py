"""The simulator's cores compiled by numba give the recorded runs bit for bit, as plain Python does.

Three paths over the same jitable functions, each against ``test/data/sim_reference.npz``
(recorded from the plain-Python implementation before the cores became jitable):

* :data:`ssmr_sim.batch.run_driver`, compiled: the driver and plant through the recorded
  commands, as ``closed_loop.run`` drives them;
* :func:`ssmr_sim.batch.run_driver_py`, the same function run by the interpreter;
* :data:`ssmr_sim.batch.run_plant` (and a loop of ``torque_step``), compiled and interpreted,
  over the steps of the direct cases (the plant alone, steps of 0.5 ms to 0.2 s).
"""

import numpy as np
import pytest
import sim_reference as ref

from ssmr_common import jit
from ssmr_sim import batch
from ssmr_sim.dynamic import torque_step
from ssmr_sim.params import SimParams
from ssmr_sim.plant import PlantVec

CMDS, DIGESTS, SAMPLED = ref.load()
needs_numba = pytest.mark.skipif(not jit.enabled(), reason=f"no compiled path: {jit.describe()}")


def _same(name: str, rows: np.ndarray) -> None:
    ref.assert_same(name, rows, SAMPLED, DIGESTS)


@needs_numba
def test_run_driver_is_compiled():
    assert jit.is_compiled(batch.run_driver)
    assert not jit.is_compiled(batch.run_driver_py)


@pytest.mark.slow
@needs_numba
@pytest.mark.parametrize("name", list(ref.DRIVER_CASES))
def test_compiled_driver_runs_are_the_recorded_ones(name):
    fields, key = ref.DRIVER_CASES[name]
    _same(name, batch.open_loop(SimParams(**fields), CMDS[key]))


@pytest.mark.parametrize("name", list(ref.DRIVER_CASES))
def test_interpreted_driver_runs_are_the_recorded_ones(name):
    fields, key = ref.DRIVER_CASES[name]
    _same(name, batch.open_loop(SimParams(**fields), CMDS[key], compiled=False))


def test_the_odometry_rate_override_is_that_of_simulate():
    fields, key = ref.DRIVER_CASES["exact_gamma40"]
    sim = SimParams(**fields)
    rows = batch.open_loop(sim, CMDS[key][:50], odom_rate=500.0, compiled=False)
    assert rows[1, 0] == 1.0 / 500.0 and rows.shape == (51, len(batch.COLUMNS))


def _torque_steps_py(pc, ps, inputs, out):
    """Each input row (tau_left, tau_right, h): one ``torque_step``."""
    for k in range(inputs.shape[0]):
        ps = torque_step(pc, ps, inputs[k, 0], inputs[k, 1], inputs[k, 2])
        for c in range(len(ps)):
            out[k, c] = ps[c]
    return out


_torque_steps = jit.compile_fast(_torque_steps_py)


@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_numba), False],
                         ids=["compiled", "interpreted"])
@pytest.mark.parametrize("name", ref.DIRECT_CASES)
def test_plant_steps_are_the_recorded_ones(name, compiled):
    kind, inputs = ref.direct_inputs(name, CMDS)
    p = ref.direct_plant(kind)
    if name == "dynamic_torque":
        ps = PlantVec(*(float(x) for x in p.vec()))
        out = np.empty((len(inputs), len(ps)))
        (_torque_steps if compiled else _torque_steps_py)(p.consts, ps, inputs, out)
    else:
        out = batch.plant_rows(p.consts, p.vec(), inputs, compiled=compiled)
    f = PlantVec._fields
    cols = [f.index(k) for k in ("X", "Y", "theta", "v_x", "v_y", "omega", "twist_v",
                                 "twist_w")]
    if kind["model"] == "dynamic":
        cols += [f.index(k) for k in ("tau_left", "tau_right", "work_in", "work_friction")]
    _same(name, out[:, cols])
