"""The simulator side alone, offline and compiled: the driver and plant through given commands.

:func:`run_driver_py` drives the jitable driver and plant functions of :mod:`ssmr_sim.driver`
exactly as :func:`ssmr_tools.closed_loop.run` drives a :class:`~ssmr_sim.driver.RobotDriver`:
at each odometry time ``t = k T`` the odometry is measured, command ``k`` is sent at ``t``,
and the plant advances to ``(k + 1) T``; with every driver condition off (``trivial``) the
plant is stepped directly, ``substeps`` times per period. It is written once, in the subset
numba compiles; :data:`run_driver` is that function compiled (:func:`ssmr_common.jit.
compile_fast`, cached), or the same function when numba is off (``SSMR_NUMBA=0`` or not
installed). Both give the rows of a :class:`RobotDriver` run bit for bit (tested).

Use::

    s = driver_setup(sim, len(commands) + 1)        # consts, initial states, buffers, noise
    rows = run_driver(*s, commands)                 # (n + 1, len(COLUMNS)) float64

The same pieces make a full closed loop: see :func:`run_driver_py` for the calls.
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ssmr_common.jit import compile_fast

from .driver import (
    HIST_STRIDE,
    NOISE_DRAWS,
    ODOM_OK,
    QUEUE_STRIDE,
    DriverConsts,
    DriverVec,
    Odometry,
    draw_noise,
    driver_advance,
    driver_command,
    driver_consts,
    driver_odometry,
    driver_start,
    hist_capacity,
    odometry_status,
    plant_step,
    queue_capacity,
)
from .params import SimParams
from .plant import PlantConsts, PlantVec, make_plant

#: The columns of :func:`run_driver`'s rows: time, ground truth, the odometry message, the
#: command applied over the last step and the plant's step twist.
COLUMNS = ("t", "X", "Y", "theta", "v_x", "v_y", "omega", "stamp", "odom_X", "odom_Y",
           "odom_theta", "odom_v_x", "odom_v_y", "odom_omega", "applied_v", "applied_w",
           "twist_v", "twist_w")


class DriverSetup(NamedTuple):
    """Everything the driver functions take, for one run (:func:`driver_setup`)."""

    dc: DriverConsts
    pc: PlantConsts
    ds: DriverVec  # at time 0, the start pose recorded
    ps: PlantVec  # at rest at initial_pose
    queue: np.ndarray  # float64, QUEUE_STRIDE per command on its way
    hist: np.ndarray  # float64, HIST_STRIDE per odometry sample kept
    noise: np.ndarray  # float64, NOISE_DRAWS per odometry message (empty when not noisy)


def driver_setup(sim: SimParams, messages: int, odom_rate: float | None = None) -> DriverSetup:
    """Constants, initial states, buffers and the noise draws of ``messages`` odometry
    messages for a run of ``sim`` (``odom_rate`` overrides its rate, as in ``simulate``)."""
    if odom_rate is not None:
        sim = replace(sim, odom_rate=float(odom_rate))
    dc = driver_consts(sim)
    plant = make_plant(sim)
    ps = PlantVec(*(float(x) for x in plant.vec()))  # one signature for numba: all floats
    queue = np.zeros(QUEUE_STRIDE * queue_capacity(dc))
    hist = np.zeros(HIST_STRIDE * hist_capacity(dc))
    ds = driver_start(dc, ps, hist)
    noise = np.array(draw_noise(sim.seed, messages) if dc.noisy else [], dtype=np.float64)
    return DriverSetup(dc, plant.consts, ds, ps, queue, hist, noise)


def run_driver_py(dc: DriverConsts, pc: PlantConsts, ds: DriverVec, ps: PlantVec,
                  queue: np.ndarray, hist: np.ndarray, noise: np.ndarray,
                  commands: np.ndarray) -> np.ndarray:
    """``len(commands)`` odometry periods, command ``k`` sent at ``k T``: ``n + 1`` rows.

    ``commands`` is ``(n, 2)`` float64 (v_x, omega); ``queue`` and ``hist`` are used in place.
    """
    n = commands.shape[0]
    rows = np.empty((n + 1, len(COLUMNS)))
    T = dc.odom_period
    av = 0.0
    aw = 0.0
    for k in range(n + 1):
        t = k * T
        if dc.trivial:  # the odometry is the ground truth now, as closed_loop.run takes it
            m = Odometry((k * dc.substeps) * dc.dt, ps.X, ps.Y, ps.theta, ps.v_x, ps.v_y,
                         ps.omega)
        else:
            if odometry_status(dc, ds, hist, t) != ODOM_OK:
                raise ValueError("odometry outside the plant's history")
            m = driver_odometry(dc, ds, hist, t, noise, NOISE_DRAWS * k)
            av, aw = ds.applied_v, ds.applied_w
        r = rows[k]
        r[0] = t
        r[1] = ps.X
        r[2] = ps.Y
        r[3] = ps.theta
        r[4] = ps.v_x
        r[5] = ps.v_y
        r[6] = ps.omega
        for c in range(7):
            r[7 + c] = m[c]
        r[14] = av
        r[15] = aw
        r[16] = ps.twist_v
        r[17] = ps.twist_w
        if k == n:
            break
        v = commands[k, 0]
        w = commands[k, 1]
        if dc.trivial:
            for _ in range(dc.substeps):
                ps = plant_step(pc, ps, v, w, dc.dt)
            av, aw = v, w
        else:
            ds = driver_command(dc, ds, queue, t, v, w)
            ds, ps = driver_advance(dc, pc, ds, ps, queue, hist, (k + 1) * T)
    return rows


#: :func:`run_driver_py`, compiled by numba when it is on (see :mod:`ssmr_common.jit`).
run_driver = compile_fast(run_driver_py)


def run_plant_py(pc: PlantConsts, ps: PlantVec, inputs: np.ndarray) -> np.ndarray:
    """The plant alone: one :func:`~ssmr_sim.driver.plant_step` per row ``(v_x, omega, dt)``
    of ``inputs``; one row of the :class:`~ssmr_sim.plant.PlantVec` after each."""
    out = np.empty((inputs.shape[0], len(ps)))
    for k in range(inputs.shape[0]):
        ps = plant_step(pc, ps, inputs[k, 0], inputs[k, 1], inputs[k, 2])
        for c in range(len(ps)):
            out[k, c] = ps[c]
    return out


#: :func:`run_plant_py`, compiled when numba is on.
run_plant = compile_fast(run_plant_py)


def open_loop(sim: SimParams, commands: np.ndarray, odom_rate: float | None = None, *,
              compiled: bool = True) -> np.ndarray:
    """:func:`run_driver` of ``sim`` through ``commands`` (``compiled=False``: the plain
    function, whichever path is on)."""
    cmd = np.ascontiguousarray(commands, dtype=np.float64).reshape(-1, 2)
    s = driver_setup(sim, len(cmd) + 1, odom_rate)
    return (run_driver if compiled else run_driver_py)(*s, cmd)
