"""The simulator side alone, offline and compiled: the driver and plant through given commands.

:func:`run_driver_py` drives the jitable driver and plant functions of :mod:`ssmr_sim.driver`
exactly as :func:`ssmr_study.closed_loop.run` drives a :class:`~ssmr_sim.driver.RobotDriver`:
at each odometry time ``t = k T`` the odometry is measured, command ``k`` is sent at ``t``,
and the plant advances to ``(k + 1) T``; with every driver condition off (``trivial``) the
plant is stepped directly, ``substeps`` times per period. It is written once, in the subset
numba compiles; :data:`run_driver` is that function compiled (:func:`ssmr_common.jit.
compile_fast`, cached), or the same function when numba is off (``SSMR_NUMBA=0`` or not
installed). Both give the rows of a :class:`RobotDriver` run bit for bit (tested).

Use::

    s = driver_setup(sim, len(commands) + 1)        # consts, initial states, buffers, noise
    rows = np.empty((len(commands) + 1, len(COLUMNS)))
    run_driver(*s, commands, rows)                  # commands: (n, 2) float64
    # or all at once: rows = open_loop(sim, commands)

A setup serves one run (the buffers are used in place). Interpreted, the same function runs
on Python lists (``driver_setup(..., lists=True)``): numpy's scalars would make the
interpreter five times slower.

The same pieces make a full closed loop: see :func:`run_driver_py` for the calls.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import numpy as np

from ssmr_common import jit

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
    make_plant,
    odometry_status,
    plant_step,
    queue_capacity,
)
from .params import SIM_SPEC, SimParams
from .plant import PlantConsts, PlantVec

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
    queue: Any  # float64 array (lists: a list), QUEUE_STRIDE per command on its way
    hist: Any  # HIST_STRIDE per odometry sample kept
    noise: Any  # NOISE_DRAWS per odometry message (empty when not noisy)


def driver_setup(sim: SimParams, messages: int, odom_rate: float | None = None, *,
                 lists: bool = False) -> DriverSetup:
    """Constants, initial states, buffers and the noise draws of ``messages`` odometry
    messages for a run of ``sim`` (``odom_rate`` overrides its rate, as in ``simulate``);
    the buffers as numpy arrays (for compiled code) or, ``lists``, Python lists."""
    dc, pc, ps = _consts(sim, None if odom_rate is None else float(odom_rate))
    nq = QUEUE_STRIDE * queue_capacity(dc)
    nh = HIST_STRIDE * hist_capacity(dc)
    if lists:
        queue, hist = [0.0] * nq, [0.0] * nh
    else:
        queue, hist = np.zeros(nq), np.zeros(nh)
    ds = driver_start(dc, ps, hist)
    if dc.noisy:
        noise = draw_noise(sim.seed, messages, lists=lists)
    else:
        noise = [] if lists else np.empty(0)
    return DriverSetup(dc, pc, ds, ps, queue, hist, noise)


@functools.lru_cache(maxsize=64)
def _consts(sim: SimParams, odom_rate: float | None) -> tuple[DriverConsts, PlantConsts,
                                                              PlantVec]:
    """The constants and the initial plant state of a run of ``sim`` (immutable: kept for
    the next run of the same parameters, as a sweep's or a benchmark's runs are; building
    them is a third of a compiled run's set-up)."""
    if odom_rate is not None:  # checked as replace(sim, odom_rate=...) would, alone
        odom_rate = SIM_SPEC["odom_rate"].check(odom_rate)
    dc = driver_consts(sim, odom_rate)
    plant = make_plant(sim)
    ps = PlantVec(*(float(x) for x in plant.vec()))  # one signature for numba: all floats
    return dc, plant.consts, ps


@jit.jitable
def record_plant(r: Any, t: float, ps: PlantVec) -> None:
    """The first columns of a record row (``r``, changed in place): ``t``, then the plant's
    pose (X, Y, theta) and body twist (v_x, v_y, omega), as :data:`COLUMNS` and the closed
    loop's rows both begin."""
    r[0] = t
    r[1] = ps.X
    r[2] = ps.Y
    r[3] = ps.theta
    r[4] = ps.v_x
    r[5] = ps.v_y
    r[6] = ps.omega


def run_driver_py(dc: DriverConsts, pc: PlantConsts, ds: DriverVec, ps: PlantVec,
                  queue: Any, hist: Any, noise: Any, commands: Any, rows: Any) -> Any:
    """``len(commands)`` odometry periods, command ``k`` sent at ``k T``: ``n + 1`` rows.

    ``commands``: ``(n, 2)`` (v_x, omega); ``rows``: ``(n + 1, len(COLUMNS))``, filled and
    returned; numpy arrays (compiled) or lists of lists. ``queue``, ``hist`` change in place.
    """
    n = len(commands)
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
        record_plant(r, t, ps)
        for c in range(7):
            r[7 + c] = m[c]
        r[14] = av
        r[15] = aw
        r[16] = ps.twist_v
        r[17] = ps.twist_w
        if k == n:
            break
        v = commands[k][0]
        w = commands[k][1]
        if dc.trivial:
            for _ in range(dc.substeps):
                ps = plant_step(pc, ps, v, w, dc.dt)
            av, aw = v, w
        else:
            ds = driver_command(dc, ds, queue, t, v, w)
            ds, ps = driver_advance(dc, pc, ds, ps, queue, hist, (k + 1) * T)
    return rows




def run_plant_py(pc: PlantConsts, ps: PlantVec, inputs: Any, out: Any) -> Any:
    """The plant alone: one :func:`~ssmr_sim.driver.plant_step` per row ``(v_x, omega, dt)``
    of ``inputs``; row ``k`` of ``out`` (filled and returned) the
    :class:`~ssmr_sim.plant.PlantVec` after step ``k``. Arrays or lists, as run_driver."""
    for k in range(len(inputs)):
        row = inputs[k]
        ps = plant_step(pc, ps, row[0], row[1], row[2])
        o = out[k]
        for c in range(len(ps)):
            o[c] = ps[c]
    return out


#: The compiled entry points, made on first use (importing this module does not import
#: numba): ``run_driver`` is :func:`run_driver_py` compiled when numba is on (see
#: :mod:`ssmr_common.jit`), ``run_plant`` :func:`run_plant_py`.
_LAZY = {"run_driver": run_driver_py, "run_plant": run_plant_py}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        fn = globals()[name] = jit.compile_fast(_LAZY[name])
        return fn
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _entry(name: str) -> Any:
    return globals().get(name) or __getattr__(name)


def open_loop(sim: SimParams, commands: Any, odom_rate: float | None = None, *,
              compiled: bool = True) -> np.ndarray:
    """:func:`run_driver` of ``sim`` through ``commands``, as an ``(n + 1, 18)`` array.

    Compiled when numba is on and ``compiled``; else the plain function, on lists.
    """
    cmd = np.ascontiguousarray(commands, dtype=np.float64).reshape(-1, 2)
    n = len(cmd)
    if compiled and jit.is_compiled(fn := _entry("run_driver")):
        rows = np.empty((n + 1, len(COLUMNS)))
        return fn(*driver_setup(sim, n + 1, odom_rate), cmd, rows)
    rows = [[0.0] * len(COLUMNS) for _ in range(n + 1)]
    run_driver_py(*driver_setup(sim, n + 1, odom_rate, lists=True), cmd.tolist(), rows)
    return np.array(rows, dtype=np.float64)


def plant_rows(pc: PlantConsts, ps: PlantVec, inputs: Any, *, compiled: bool = True
               ) -> np.ndarray:
    """:func:`run_plant` over ``inputs`` ``(n, 3)``, as an ``(n, 14)`` array (see open_loop)."""
    inp = np.ascontiguousarray(inputs, dtype=np.float64).reshape(-1, 3)
    ps = PlantVec(*(float(x) for x in ps))
    if compiled and jit.is_compiled(fn := _entry("run_plant")):
        return fn(pc, ps, inp, np.empty((len(inp), len(ps))))
    return np.array(run_plant_py(pc, ps, inp.tolist(), [[0.0] * len(ps) for _ in inp]))
