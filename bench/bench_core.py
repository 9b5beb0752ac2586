#!/usr/bin/env python3
"""Core benchmarks, no ROS: controller step, plant step, offline closed loop.

1. Controller step: time per sample of ``Stabilizer.step`` (compute + advance) replayed
   along the poses of the paper's Gamma = 8 run (so every branch, saturated or not, is
   taken as often as in the run), for ``discretization: continuous`` and ``sampled``,
   against a straightforward numpy implementation of the continuous law written here
   (checked to give the same commands to 1e-9 before it is timed).
2. Plant step: steps per second of the kinematic plant (Coulomb exact, Coulomb Moreau,
   tanh) and of the dynamic plant, fed the commands of the same run at the 2 kHz step.
3. Offline closed loop: ``simulate()`` of config/paper_gamma8.yaml, 10 s at 2 kHz, wall
   time and multiple of real time.
4. The simulator side compiled by numba (:mod:`ssmr_sim.batch`, when numba is on): plant
   steps per second of ``run_plant`` against the plain-Python plants of 2.; the driver and
   plant through the commands of a closed-loop run (``run_driver``) against the same loop
   over the plain-Python classes (the paper's 10 s, and ``minitracker.yaml``'s 20 s with its
   driver conditions); and what compiling costs in a fresh process: importing numba, the
   first call with an empty cache (compiling) and with a filled one (loading).

Every figure is the median over ``--repeats`` passes of the CPU time of this thread (gc off
while timing, like timeit); wall-clock medians are given beside them. Ratios are taken
between figures of the same run. The machine is shared: lean on the ratios.

    .venv/bin/python bench/bench_core.py [--repeats 7] [--duration 10] [--json FILE]

``SSMR_NUMBA=0`` skips 4.; the header says which path is on (``ssmr_common.jit.describe``).

``--spin closed_loop|controller|sampled`` runs only that workload over and over for
``--seconds``, for a sampling profiler to attach to, e.g.
``py-spy record -r 1000 -f raw -o prof.raw --pid PID``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from ssmr_common import jit  # noqa: E402
from ssmr_control.params import ControllerParams  # noqa: E402
from ssmr_control.stabilizer import Stabilizer  # noqa: E402
from ssmr_sim.driver import RobotDriver, make_plant  # noqa: E402
from ssmr_study import closed_loop  # noqa: E402
from ssmr_study.experiment import load_params, simulate  # noqa: E402

CONFIG = ROOT / "config" / "paper_gamma8.yaml"
MINITRACKER = ROOT / "config" / "minitracker.yaml"
RATE = 2000.0  # the paper's control rate (Hz)

# Targets of issues 7 and 12.
TARGET_SPEEDUP = 5.0  # core at least this many times faster than the numpy baseline
TARGET_STEP_US = 10.0  # core step below this (us), CPython
TARGET_REALTIME = 2000.0  # offline closed loop, paper scenario: this multiple of real time
TARGET_REALTIME_MINI = 1000.0  # the same, minitracker.yaml (sampled law, dynamic, driver)
# Issue 20: shares of the C reference's speed (bench/c_reference), paper scenario.
TARGET_SHARE_LOOP = 0.80  # closed_loop.run_law
TARGET_SHARE_SIMULATE = 0.70  # simulate(), metrics included; minitracker.yaml: of its quiet loop


# -- the baseline: the continuous law written the obvious way with numpy ---------------------
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


class NumpyStabilizer:
    """(21)-(22), (28)-(30), (33), (32), (47)-(50) and the exact rotation of (29), in numpy.

    What one writes first from the paper: 2-vectors as ``np.array``, ``J`` as a matrix,
    ``Psi`` and ``Psi'`` as ``np.diag``, products with ``@``. Same state as the core
    (``xi``, ``tau_s``, unwrapped heading error), same corrected saturation.
    """

    def __init__(self, p: ControllerParams) -> None:
        self.p = p
        self.goal = np.array(p.goal, dtype=float)
        self.psi0 = np.array(p.psi0, dtype=float)
        self.alpha = np.array(p.alpha, dtype=float)
        self.eps = np.array(p.epsilon[:2], dtype=float)
        self.eps3 = p.epsilon[2]
        self.xi = np.array(p.xi0, dtype=float)
        self.tau_s = 0.0
        self.theta_err = None
        self.theta_prev = 0.0
        self.kappa = 1.0
        self.u_omega = 0.0

    def compute(self, X: float, Y: float, theta: float) -> np.ndarray:
        p = self.p
        q_err = np.array([X, Y, theta]) - self.goal
        if self.theta_err is None:
            th = np.arctan2(np.sin(q_err[2]), np.cos(q_err[2]))
        else:
            d = theta - self.theta_prev
            th = self.theta_err + np.arctan2(np.sin(d), np.cos(d))
        self.theta_err = th
        self.theta_prev = theta
        c, s = np.cos(theta), np.sin(theta)
        x2, w = np.array([[c, s], [s, -c]]) @ q_err[:2]  # (21)
        x = np.array([th, x2])  # x*
        x3 = -th * x2 + 2.0 * w  # (22)
        e = self.psi0 * np.exp(-self.alpha * self.tau_s)
        Psi = np.diag(e + self.eps)  # (44)
        dPsi = np.diag(-self.alpha * e)  # d Psi / d tau_s
        xi = self.xi
        xd = Psi @ xi  # (28)
        z = x - xd  # (30)
        z3 = x3 + xd @ _J @ x
        gain = p.k2 + p.rho ** 2 / (p.rho * abs(z3) + self.eps3)
        u_omega = (gain * z3 + xi @ Psi @ _J @ dPsi @ xi + 2.0 * p.k1 * (x @ _J @ xd)) / (
            np.linalg.det(Psi) * (xi @ xi))  # (33)
        xd_dot = dPsi @ xi + u_omega * (Psi @ _J @ xi)
        u = -p.k1 * z + xd_dot  # (32)
        eta = np.array([u[1] + u[0] * w, u[0]])  # (v_x, omega), inverse of (23)
        s_ = abs(eta[0] * eta[1]) / p.gamma  # (48)
        kappa = 1.0
        if s_ > 1.0:  # (50), corrected
            if p.scaling == "paper":
                kappa = 1.0 / s_
            elif p.scaling == "sqrt":
                kappa = 1.0 / np.sqrt(s_)
        if p.v_max > 0.0 and abs(eta[0]) * kappa > p.v_max:
            kappa = p.v_max / abs(eta[0])
        if p.omega_max > 0.0 and abs(eta[1]) * kappa > p.omega_max:
            kappa = p.omega_max / abs(eta[1])
        self.kappa = kappa
        self.u_omega = u_omega
        return kappa * eta  # (47)

    def advance(self, T: float) -> None:
        phase = self.kappa * self.u_omega * T  # (51)
        c, s = np.cos(phase), np.sin(phase)
        self.xi = np.array([[c, -s], [s, c]]) @ self.xi  # (29), exact
        self.tau_s += self.kappa * T  # (49)

    def step(self, X: float, Y: float, theta: float, T: float) -> np.ndarray:
        cmd = self.compute(X, Y, theta)
        self.advance(T)
        return cmd


# -- timing helpers --------------------------------------------------------------------------
def timed(fn, repeats: int) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of ``fn()`` for each of ``repeats`` passes, gc off (as timeit).

    CPU is this thread's time: it leaves out the time the (shared) machine gave to others.
    """
    out = []
    for _ in range(repeats):
        gc.collect()
        was = gc.isenabled()
        gc.disable()
        try:
            c0 = time.thread_time()
            t0 = time.perf_counter()
            fn()
            t1 = time.perf_counter()
            out.append((t1 - t0, time.thread_time() - c0))
        finally:
            if was:
                gc.enable()
    return out


def stats(per: list[tuple[float, float]], scale: float = 1.0) -> dict:
    """Medians and minima of the CPU and wall times, times ``scale``.

    The headline is the CPU median: on a shared machine the wall time also counts the
    time the scheduler gave to other processes.
    """
    v = [w * scale for w, _ in per]
    c = [x * scale for _, x in per]
    return {"cpu_median": statistics.median(c), "cpu_min": min(c),
            "wall_median": statistics.median(v), "wall_min": min(v), "repeats": len(v)}


def replay_controller(make, poses, T):
    """A pass over ``poses`` with a fresh controller from ``make()``: ``step`` per sample."""

    def run():
        stab = make()
        step = stab.step
        for X, Y, th in poses:
            step(X, Y, th, T)

    return run


def per_sample_ns(make, poses, T) -> np.ndarray:
    """Each sample's step timed alone (perf_counter_ns, its own overhead subtracted)."""
    clock = time.perf_counter_ns
    over = min(-(clock() - clock()) for _ in range(2000))
    stab = make()
    step = stab.step
    out = np.empty(len(poses))
    gc.disable()
    try:
        for i, (X, Y, th) in enumerate(poses):
            t0 = clock()
            step(X, Y, th, T)
            out[i] = clock() - t0 - over
    finally:
        gc.enable()
    return out


# -- 1. controller step -----------------------------------------------------------------------
def check_baseline(ctrl: ControllerParams, poses, T, expected_cmds) -> dict:
    """The core replays the run's commands exactly; the baseline matches them to 1e-9.

    The baseline is given the core's state (xi, tau_s, heading error) before each sample,
    so the check compares the equations, not the drift of two runs: free-running, the two
    differ by rounding that the z3 loop (gain ~ 1 per sample at 2 kHz) amplifies (reported).
    """
    core = Stabilizer(ctrl)
    base = NumpyStabilizer(ctrl)
    free = NumpyStabilizer(ctrl)
    worst = 0.0
    drift = 0.0
    for i, (X, Y, th) in enumerate(poses):
        base.xi = np.array([core.xi1, core.xi2])
        base.tau_s = core.tau_s
        st = core.state
        base.theta_err = st.th_err if st.has_th else None
        base.theta_prev = st.th_prev
        out = core.step(X, Y, th, T)
        ref = (out.v_x, out.omega)
        if i < len(expected_cmds):
            assert ref == tuple(expected_cmds[i]), f"replay differs from the run at sample {i}"
        cmd = base.step(X, Y, th, T)
        for a, b in zip(ref, cmd):
            err = abs(a - float(b)) / max(1.0, abs(a))
            worst = max(worst, err)
            assert err <= 1e-9, f"baseline differs at sample {i}: core {ref}, numpy {tuple(cmd)}"
        for a, b in zip(ref, free.step(X, Y, th, T)):
            drift = max(drift, abs(a - float(b)) / max(1.0, abs(a)))
    return {"samples": len(poses), "max_rel_difference": worst, "tolerance": 1e-9,
            "free_running_max_rel_difference": drift}


def bench_controller(ctrl, sim, duration, repeats) -> dict:
    T = 1.0 / RATE
    res = {}
    runs = {}
    for disc, rate in (("continuous", RATE), ("sampled", RATE), ("sampled", 50.0)):
        p = ctrl.replace(discretization=disc)
        r = simulate(p, sim, duration, rate)
        poses = [tuple(map(float, row)) for row in
                 np.column_stack([r.column("X"), r.column("Y"), r.column("theta")])]
        runs[(disc, rate)] = (p, poses, r)
    # The loop itself, with a no-op step: part of every figure below.
    p, poses, r = runs[("continuous", RATE)]

    class Nop:
        def step(self, X, Y, th, T):
            return None

    loop = stats(timed(replay_controller(Nop, poses, T), repeats), 1e6 / len(poses))
    res["loop_overhead_us"] = loop
    cmds = np.column_stack([r.column("cmd_v_x"), r.column("cmd_omega")])
    res["baseline_check"] = check_baseline(p, poses, T, [tuple(map(float, c)) for c in cmds])
    kap = r.column("kappa")
    res["trajectory"] = {"samples": len(poses), "saturated_fraction": float(np.mean(kap < 1.0))}
    n_base = min(len(poses), 5000)  # the baseline is slow: a prefix is plenty
    base = stats(timed(replay_controller(lambda: NumpyStabilizer(p), poses[:n_base], T), repeats),
                 1e6 / n_base)
    core = stats(timed(replay_controller(lambda: Stabilizer(p), poses, T), repeats),
                 1e6 / len(poses))
    res["numpy_baseline_us"] = base
    res["continuous_us"] = core
    res["speedup_vs_numpy"] = base["cpu_median"] / core["cpu_median"]
    res["speedup_vs_numpy_wall"] = base["wall_median"] / core["wall_median"]
    # The same prefix as the baseline (the first 2.5 s, mostly saturated): like for like.
    core_pre = stats(timed(replay_controller(lambda: Stabilizer(p), poses[:n_base], T), repeats),
                     1e6 / n_base)
    res["continuous_prefix_us"] = core_pre
    res["speedup_vs_numpy_same_prefix"] = base["cpu_median"] / core_pre["cpu_median"]
    dist = per_sample_ns(lambda: Stabilizer(p), poses, T) / 1e3
    res["continuous_per_sample_us"] = _pct(dist)
    for key, (disc, rate) in (("sampled_2khz", ("sampled", RATE)),
                              ("sampled_50hz", ("sampled", 50.0))):
        ps, poses_s, rs = runs[(disc, rate)]
        Ts = 1.0 / rate
        st = stats(timed(replay_controller(lambda ps=ps: Stabilizer(ps), poses_s, Ts), repeats),
                   1e6 / len(poses_s))
        d = per_sample_ns(lambda ps=ps: Stabilizer(ps), poses_s, Ts) / 1e3
        res[key] = {"rate_hz": rate, "samples": len(poses_s),
                    "saturated_fraction": float(np.mean(rs.column("kappa") < 1.0)),
                    "us": st, "per_sample_us": _pct(d),
                    "ratio_to_continuous": st["cpu_median"] / core["cpu_median"]}
    return res


def _pct(a: np.ndarray) -> dict:
    return {f"p{q}": float(np.percentile(a, q)) for q in (50, 90, 99)} | {"max": float(a.max())}


# -- 2. plant step ----------------------------------------------------------------------------
PLANT_KINDS = {
    "coulomb_exact": dict(model="kinematic", friction="coulomb", coulomb_step="exact"),
    "coulomb_moreau": dict(model="kinematic", friction="coulomb", coulomb_step="moreau"),
    "tanh": dict(model="kinematic", friction="tanh"),
    "dynamic": dict(model="dynamic"),
}


def bench_plants(sim, cmds, repeats) -> dict:
    dt = 1.0 / sim.step_rate
    kinds = PLANT_KINDS
    res = {"dt": dt, "steps": len(cmds)}
    for name, change in kinds.items():
        try:
            sp = dataclasses.replace(sim, **change)
            make_plant(sp)
        except (ImportError, TypeError, ValueError) as exc:  # dynamic model not there (yet)
            res[name] = {"skipped": f"{type(exc).__name__}: {exc}"}
            continue

        def run(sp=sp):
            step = make_plant(sp).step
            for v, w in cmds:
                step(v, w, dt)

        t = timed(run, repeats)
        us = stats(t, 1e6 / len(cmds))
        res[name] = {"us_per_step": us, "steps_per_s": 1e6 / us["cpu_median"]}
    ref = res["coulomb_exact"]["us_per_step"]["cpu_median"]
    for name in kinds:
        if "us_per_step" in res[name]:
            res[name]["ratio_to_coulomb_exact"] = res[name]["us_per_step"]["cpu_median"] / ref
    return res


# -- 3. offline closed loop -------------------------------------------------------------------
def bench_closed_loop(ctrl, sim, duration, repeats) -> dict:
    """The closed loop, compiled (``closed_loop.run_law``, what ``simulate()`` runs for the
    stabilizer) against the plain-Python object loop (``closed_loop.run_objects``), same run,
    same rows (checked). Metrics are not timed (``simulate()`` adds them)."""
    mc, ms = load_params([str(MINITRACKER)])
    cases = {
        "paper_gamma8_continuous": (ctrl, sim, duration, RATE),
        "paper_gamma8_sampled": (ctrl.replace(discretization="sampled"), sim, duration, RATE),
        "paper_gamma8_dynamic": (ctrl, dataclasses.replace(sim, model="dynamic"), duration,
                                 RATE),
        "minitracker_20s": (mc, ms, 20.0, ms.odom_rate),
    }
    res: dict = {"path": jit.describe(), "control_rate_hz": RATE,
                 "step_rate_hz": sim.step_rate}
    for name, (c, s, dur, rate) in cases.items():
        n = int(round(dur * rate))
        fast = closed_loop.run_law(c, s, n, rate)  # compiled or loaded from the cache
        plain = closed_loop.run_objects(c, s, n, rate)
        same = bool(np.array_equal(fast.view(np.int64), plain.view(np.int64)))
        # A compiled run takes milliseconds: many passes, so that the median is not one
        # pass the (shared) host slowed down; the plain runs take 0.2-1 s each.
        tf = stats(timed(lambda c=c, s=s, n=n, r=rate: closed_loop.run_law(c, s, n, r),
                         5 * repeats))
        tp = stats(timed(lambda c=c, s=s, n=n, r=rate: closed_loop.run_objects(c, s, n, r),
                         max(3, repeats // 2)))
        res[name] = {"duration_s": dur, "rate_hz": rate, "bit_identical": same,
                     "compiled_s": tf, "plain_s": tp,
                     "realtime_multiple": dur / tf["cpu_median"],
                     "plain_realtime_multiple": dur / tp["cpu_median"],
                     "speedup": tp["cpu_median"] / tf["cpu_median"],
                     "us_per_control_period": tf["cpu_median"] * 1e6 / n}
    res["c_reference"] = share_of_c(ctrl, sim, duration, 10 * repeats)
    res["minitracker_noise"] = share_of_quiet(mc, ms, 20.0, 10 * repeats)
    res["compile"] = compile_costs("closed_loop")
    return res


def paired(fns: dict, passes: int) -> dict:
    """CPU time of each of ``fns`` (name -> callable), the callables taking turns pass by
    pass (so that a busy spell of the shared machine slows them all alike): medians."""
    t: dict = {k: [] for k in fns}
    for _ in range(passes):
        for k, f in fns.items():
            gc.collect()
            gc.disable()
            try:
                c0 = time.thread_time()
                f()
                t[k].append(time.thread_time() - c0)
            finally:
                gc.enable()
    return {k: {"cpu_median": statistics.median(v), "cpu_min": min(v), "passes": len(v)}
            for k, v in t.items()}


def share_of_c(ctrl, sim, duration: float, passes: int) -> dict:
    """The paper scenario as C (bench/c_reference, called in this thread), the compiled
    loop (``closed_loop.run_law``, its set-up included) and ``simulate()`` (loop + metrics),
    in turn: each as a share of C's speed (C's time / its time). The C rows are checked
    equal to simulate()'s, bit for bit, first."""
    import c_reference

    if not jit.enabled():
        return {"skipped": f"the compiled loop is off ({jit.describe()})"}
    loop = c_reference.build()
    if loop is None:
        print("C reference skipped: no C compiler (cc)", flush=True)
        return {"skipped": "no C compiler (cc)"}
    n = int(round(duration * RATE))
    out: dict = {"library": str(loop.path), "compiler": loop.cc,
                 "cflags": " ".join(c_reference.CFLAGS)}
    for name, c in (("paper_gamma8", ctrl), ("paper_gamma40", ctrl.replace(gamma=40.0))):
        args = loop.args(c, sim, n, RATE)
        rows = np.empty((n + 1, c_reference.NCOL))
        data = simulate(c, sim, duration, RATE).data
        same = bool(np.array_equal(loop.call(args, rows).view(np.int64), data.view(np.int64)))
        t = paired({"c": lambda a=args, r=rows: loop.call(a, r),
                    "run_law": lambda c=c: closed_loop.run_law(c, sim, n, RATE),
                    "simulate": lambda c=c: simulate(c, sim, duration, RATE)}, passes)
        cs = t["c"]["cpu_median"]
        out[name] = {"bit_identical": same, "times": t,
                     "c_realtime_multiple": duration / cs,
                     "run_law_share": cs / t["run_law"]["cpu_median"],
                     "simulate_share": cs / t["simulate"]["cpu_median"],
                     "loadavg": os.getloadavg()[0]}
    return out


def share_of_quiet(mc, ms, duration: float, passes: int) -> dict:
    """minitracker.yaml: ``simulate()`` (its noise and the metrics included) against the
    compiled loop of the same run without noise or metrics, in turn."""
    if not jit.enabled():
        return {"skipped": f"the compiled loop is off ({jit.describe()})"}
    quiet = dataclasses.replace(ms, odom_noise_position=0.0, odom_noise_heading=0.0,
                                odom_noise_linear=0.0, odom_noise_angular=0.0)
    n = int(round(duration * ms.odom_rate))
    t = paired({"quiet_loop": lambda: closed_loop.run_law(mc, quiet, n, ms.odom_rate),
                "noisy_loop": lambda: closed_loop.run_law(mc, ms, n, ms.odom_rate),
                "simulate": lambda: simulate(mc, ms, duration)}, passes)
    q = t["quiet_loop"]["cpu_median"]
    return {"duration_s": duration, "times": t,
            "noisy_loop_share": q / t["noisy_loop"]["cpu_median"],
            "simulate_share": q / t["simulate"]["cpu_median"], "loadavg": os.getloadavg()[0]}


# -- 4. the simulator side compiled by numba ---------------------------------------------------
def plain_open_loop(sim, cmds) -> None:
    """The driver and plant through ``cmds`` as closed_loop.run drives them (no controller):
    the plain-Python classes, what :func:`ssmr_sim.batch.run_driver` compiles."""
    drv = RobotDriver(make_plant(sim), sim)
    if drv.trivial:
        step, sub, dt = drv.plant.step, drv.substeps, drv.dt
        for v, w in cmds:
            for _ in range(sub):
                step(v, w, dt)
        return
    T = drv.odom_period
    for k, (v, w) in enumerate(cmds):
        t = k * T
        drv.odometry(t)
        drv.command(t, v, w)
        drv.advance((k + 1) * T)


# A fresh interpreter: import numba, import the compiled module, call it twice.
_COMPILE_CHILD = """
import json, os, time
c, w = [time.process_time()], [time.perf_counter()]
def mark():
    c.append(time.process_time())
    w.append(time.perf_counter())
if os.environ.get("SSMR_NUMBA") != "0":
    import numba
mark()
if os.environ["WORKLOAD"] == "closed_loop":
    from ssmr_control.params import ControllerParams
    from ssmr_sim.params import SimParams
    from ssmr_study import closed_loop
    mark()
    ctrl = ControllerParams(discretization="sampled", psi0_from_error=True, z3_deadband=0.005,
                            goal_tolerance=(0.005, 0.005), reengage_tolerance=(0.03, 0.05),
                            initial_rotation_tolerance=0.1, v_max=0.3, omega_max=3.0)
    sim = SimParams(model="dynamic", cmd_delay=0.02, odom_rate=50.0, odom_noise_position=0.001,
                    initial_pose=(0.0, 1.0, 0.0))
    closed_loop.run_law(ctrl, sim, 50)
    mark()
    closed_loop.run_law(ctrl, sim, 50)
    mark()
    fn = closed_loop._compiled["run_law"]
else:
    from ssmr_sim import batch
    from ssmr_sim.params import SimParams
    mark()
    sim = SimParams(model="dynamic", cmd_delay=0.02, odom_rate=50.0, odom_noise_position=0.001)
    batch.open_loop(sim, [[0.2, 1.0]] * 50)
    mark()
    batch.open_loop(sim, [[0.2, 1.0]] * 50)
    mark()
    fn = batch.run_driver
st = getattr(fn, "stats", None)
out = {"cache_hits": sum(st.cache_hits.values()) if st else 0,
       "cache_misses": sum(st.cache_misses.values()) if st else 0}
for i, k in enumerate(("import_numba", "import_batch", "first_call", "second_call")):
    out[k + "_s"] = w[i + 1] - w[i]
    out[k + "_cpu_s"] = c[i + 1] - c[i]
print(json.dumps(out))
"""


def _compile_child(env: dict) -> dict:
    e = dict(os.environ, **env)
    r = subprocess.run([sys.executable, "-c", _COMPILE_CHILD], env=e, cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    return json.loads(r.stdout)


def compile_costs(workload: str = "driver", warm_runs: int = 3) -> dict:
    """Start-up of ``run_driver`` (``workload`` 'driver') or of the closed loop ``run_law``
    ('closed_loop') in fresh processes: pure Python, numba with an empty cache (cold: it
    compiles and writes the cache), then with that cache (warm, median)."""
    res = {"pure_python": _compile_child({"SSMR_NUMBA": "0", "WORKLOAD": workload})}
    with tempfile.TemporaryDirectory() as d:
        env = {"SSMR_NUMBA_CACHE_DIR": d, "WORKLOAD": workload}
        res["cold"] = _compile_child(env)
        warm = [_compile_child(env) for _ in range(warm_runs)]
        res["warm"] = {k: statistics.median(w[k] for w in warm) for k in warm[0]}
        res["cache_bytes"] = sum(p.stat().st_size for p in Path(d).rglob("*") if p.is_file())
    for e in res.values():
        if isinstance(e, dict):
            for u in ("s", "cpu_s"):
                e["start_" + u] = sum(e[f"{k}_{u}"] for k in ("import_numba", "import_batch",
                                                              "first_call"))
    return res


def bench_compiled(sim, cmds, plant_res: dict, duration: float, repeats: int) -> dict:
    """Section 4 (see the module docstring); ratios against the plain figures of this run."""
    if not jit.enabled():
        return {"skipped": jit.describe()}
    from ssmr_sim import batch

    res: dict = {"path": jit.describe(), "plant": {}, "open_loop": {}}
    dt = 1.0 / sim.step_rate
    inputs = np.column_stack([np.asarray(cmds, dtype=float), np.full(len(cmds), dt)])
    for name, change in PLANT_KINDS.items():
        p = make_plant(dataclasses.replace(sim, **change))
        pc, ps = p.consts, p.vec()
        batch.plant_rows(pc, ps, inputs)  # compiled or loaded from the cache: not timed
        us = stats(timed(lambda pc=pc, ps=ps: batch.plant_rows(pc, ps, inputs), repeats),
                   1e6 / len(inputs))
        plain = plant_res[name]["steps_per_s"]
        res["plant"][name] = {"us_per_step": us, "steps_per_s": 1e6 / us["cpu_median"],
                              "plain_steps_per_s": plain,
                              "speedup": 1e6 / us["cpu_median"] / plain}
    mc, ms = load_params([str(MINITRACKER)])
    mini = simulate(mc, ms, 2.0 * duration, None)
    mini_cmds = np.column_stack([mini.column("cmd_v_x"), mini.column("cmd_omega")])[:-1]
    few = max(3, repeats // 2)
    for name, s, c in (("paper_gamma8", sim, np.asarray(cmds[:-1], dtype=float)),
                       ("minitracker", ms, mini_cmds)):
        n = len(c)
        sim_s = n / s.odom_rate
        cl = c.tolist()
        plain = stats(timed(lambda s=s, cl=cl: plain_open_loop(s, cl), few))
        interp = stats(timed(lambda s=s, c=c: batch.open_loop(s, c, compiled=False), few))
        batch.open_loop(s, c)  # compiled or loaded: not timed
        fast = stats(timed(lambda s=s, c=c: batch.open_loop(s, c), repeats))
        setup = stats(timed(lambda s=s, n=n: batch.driver_setup(s, n + 1), repeats))
        steps = n * max(1, round(s.step_rate / s.odom_rate))
        res["open_loop"][name] = {
            "sim_s": sim_s, "periods": n, "plant_steps": steps, "plain_s": plain,
            "interpreted_s": interp, "compiled_s": fast, "setup_s": setup,
            "plain_realtime_multiple": sim_s / plain["cpu_median"],
            "compiled_realtime_multiple": sim_s / fast["cpu_median"],
            "compiled_ns_per_plant_step": 1e9 * fast["cpu_median"] / steps,
            "speedup": plain["cpu_median"] / fast["cpu_median"]}
    res["compile"] = compile_costs()
    return res


def machine() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model or platform.processor(), "cores": os.cpu_count(),
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "numpy": np.__version__, "platform": platform.platform(),
            "jit": jit.describe(), "loadavg_at_start": list(os.getloadavg())}


def spin(target: str, ctrl, sim, duration: float, seconds: float) -> None:
    """Run one workload over and over for ``seconds`` (a profiler attaches meanwhile)."""
    if target == "closed_loop":
        def work():
            simulate(ctrl, sim, duration, RATE)
    else:
        p = ctrl.replace(discretization="continuous" if target == "controller" else "sampled")
        r = simulate(p, sim, duration, RATE)
        poses = np.column_stack([r.column("X"), r.column("Y"), r.column("theta")]).tolist()
        work = replay_controller(lambda: Stabilizer(p), poses, 1.0 / RATE)
    print(f"spinning {target} for {seconds:g} s, pid {os.getpid()}", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        work()


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    c = data["controller"]
    rows.append(("controller step, continuous (us CPU)",
                 f"{c['continuous_us']['cpu_median']:.2f}",
                 f"numpy baseline {c['numpy_baseline_us']['cpu_median']:.1f} us: "
                 f"{c['speedup_vs_numpy']:.1f}x faster (target >= 5x, < 10 us)"))
    for k, label in (("sampled_2khz", "2 kHz"), ("sampled_50hz", "50 Hz")):
        s = c[k]
        rows.append((f"controller step, sampled, {label} (us CPU)",
                     f"{s['us']['cpu_median']:.2f}",
                     f"p50 {s['per_sample_us']['p50']:.1f}, p99 "
                     f"{s['per_sample_us']['p99']:.1f} us; {s['ratio_to_continuous']:.1f}x "
                     "continuous"))
    for k, e in data["plant"].items():
        if isinstance(e, dict) and "steps_per_s" in e:
            rows.append((f"plant step {k} (steps/s)", f"{e['steps_per_s']:.0f}",
                         f"{e['ratio_to_coulomb_exact']:.2f}x the time of coulomb_exact"))
    for k, e in data["closed_loop"].items():
        if isinstance(e, dict) and "realtime_multiple" in e:
            target = {"paper_gamma8_continuous": " (target >= 2000x)",
                      "minitracker_20s": " (target >= 1000x)"}.get(k, "")
            rows.append((f"closed loop {k}, compiled (x real time)",
                         f"{e['realtime_multiple']:.0f}",
                         f"{1e3 * e['compiled_s']['cpu_median']:.2f} ms CPU; plain Python "
                         f"{e['plain_realtime_multiple']:.1f}x: {e['speedup']:.1f}x faster,"
                         f" identical rows {e['bit_identical']}" + target))
    cr = data["closed_loop"].get("c_reference", {})
    if "skipped" in cr:
        rows.append(("closed loop as a share of C's speed", "-", cr["skipped"]))
    for k in ("paper_gamma8", "paper_gamma40") if "skipped" not in cr else ():
        e = cr[k]
        tt = e["times"]
        rows.append((f"{k} run_law, share of C's speed", f"{100 * e['run_law_share']:.0f} %",
                     f"C {1e3 * tt['c']['cpu_median']:.2f} ms, run_law "
                     f"{1e3 * tt['run_law']['cpu_median']:.2f} ms CPU; rows identical "
                     f"{e['bit_identical']}; load {e['loadavg']:.1f} (target >= 80 %)"))
        rows.append((f"{k} simulate() with metrics, share of C's speed",
                     f"{100 * e['simulate_share']:.0f} %",
                     f"simulate {1e3 * tt['simulate']['cpu_median']:.2f} ms CPU (target >= 70 %)"))
    mn = data["closed_loop"].get("minitracker_noise", {})
    if "skipped" not in mn and mn:
        tt = mn["times"]
        rows.append(("minitracker 20 s simulate() (noise, metrics), share of its quiet loop",
                     f"{100 * mn['simulate_share']:.0f} %",
                     f"quiet loop {1e3 * tt['quiet_loop']['cpu_median']:.2f} ms, simulate "
                     f"{1e3 * tt['simulate']['cpu_median']:.2f} ms CPU; load "
                     f"{mn['loadavg']:.1f} (target >= 70 %)"))
    cm = data.get("compiled", {})
    for k, e in cm.get("plant", {}).items():
        rows.append((f"plant step {k}, numba (steps/s)", f"{e['steps_per_s']:.0f}",
                     f"{e['speedup']:.1f}x the plain-Python plant"))
    for k, e in cm.get("open_loop", {}).items():
        rows.append((f"driver + plant {k}, numba (x real time)",
                     f"{e['compiled_realtime_multiple']:.0f}",
                     f"{e['speedup']:.1f}x the classes ({e['plain_realtime_multiple']:.0f}x)"))
    if "compile" in cm:
        c = cm["compile"]
        rows.append(("numba start-up: empty cache / cached (CPU s)",
                     f"{c['cold']['start_cpu_s']:.2f} / {c['warm']['start_cpu_s']:.2f}",
                     f"import numba + ssmr_sim.batch + first run_driver; pure Python "
                     f"{c['pure_python']['start_cpu_s']:.2f}"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="passes per figure; medians (7)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--params", type=Path, default=CONFIG)
    ap.add_argument("--json", type=Path, metavar="FILE")
    ap.add_argument("--spin", choices=("closed_loop", "controller", "sampled"),
                    help="only run this workload over and over (to profile it)")
    ap.add_argument("--seconds", type=float, default=30.0, help="how long --spin runs (30)")
    args = ap.parse_args(argv)
    ctrl, sim = load_params([str(args.params)])
    if args.spin:
        spin(args.spin, ctrl, sim, args.duration, args.seconds)
        return 0
    res = {"command": " ".join(["bench/bench_core.py", *(argv if argv is not None
                                                           else sys.argv[1:])]),
           "machine": machine(), "params": str(args.params), "repeats": args.repeats}
    t0 = time.perf_counter()
    c = bench_controller(ctrl, sim, args.duration, args.repeats)
    res["controller"] = c
    r = simulate(ctrl, sim, args.duration, RATE)
    cmds = [(float(v), float(w)) for v, w in zip(r.column("cmd_v_x"), r.column("cmd_omega"))]
    res["plant"] = bench_plants(sim, cmds, args.repeats)
    res["closed_loop"] = bench_closed_loop(ctrl, sim, args.duration, args.repeats)
    res["compiled"] = bench_compiled(sim, cmds, res["plant"], args.duration, args.repeats)
    res["elapsed_s"] = time.perf_counter() - t0
    res["machine"]["loadavg_at_end"] = list(os.getloadavg())
    targets = {
        "controller_speedup_vs_numpy": [c["speedup_vs_numpy"], TARGET_SPEEDUP, ">="],
        "controller_step_us": [c["continuous_us"]["cpu_median"], TARGET_STEP_US, "<"],
        "closed_loop_realtime_multiple": [
            res["closed_loop"]["paper_gamma8_continuous"]["realtime_multiple"], TARGET_REALTIME,
            ">="],
        "closed_loop_minitracker_realtime_multiple": [
            res["closed_loop"]["minitracker_20s"]["realtime_multiple"], TARGET_REALTIME_MINI,
            ">="],
    }
    cr, mn = res["closed_loop"]["c_reference"], res["closed_loop"]["minitracker_noise"]
    if "skipped" not in cr:
        targets["run_law_share_of_c"] = [cr["paper_gamma8"]["run_law_share"], TARGET_SHARE_LOOP,
                                         ">="]
        targets["simulate_share_of_c"] = [cr["paper_gamma8"]["simulate_share"],
                                          TARGET_SHARE_SIMULATE, ">="]
    if "skipped" not in mn:
        targets["minitracker_simulate_share_of_quiet_loop"] = [
            mn["simulate_share"], TARGET_SHARE_SIMULATE, ">="]
    res["targets"] = {k: {"value": v, "target": t, "op": op,
                          "met": v >= t if op == ">=" else v < t}
                      for k, (v, t, op) in targets.items()}
    show(res)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        res["headlines"] = headlines(res)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def show(res: dict) -> None:
    m = res["machine"]
    print(f"{m['cpu']}, {m['cores']} cores, {m['implementation']} {m['python']}, numpy "
          f"{m['numpy']}, load {m['loadavg_at_start'][0]:.2f} -> {m['loadavg_at_end'][0]:.2f}"
          f"; fast path: {m['jit']}")
    c = res["controller"]
    tr = c["trajectory"]
    print(f"\n1. controller step (compute + advance), paper Gamma = 8 poses, {tr['samples']} samples"
          f" at 2 kHz, {100 * tr['saturated_fraction']:.1f} % saturated; median of "
          f"{res['repeats']} passes")
    print(f"   numpy baseline == core to {c['baseline_check']['max_rel_difference']:.1e} (rel)"
          f" over {c['baseline_check']['samples']} samples")
    rows = [
        ("numpy baseline, continuous (first 5000)", c["numpy_baseline_us"], None),
        ("core, continuous (first 5000)", c["continuous_prefix_us"], None),
        ("core, continuous", c["continuous_us"], c["continuous_per_sample_us"]),
        ("core, sampled, 2 kHz", c["sampled_2khz"]["us"], c["sampled_2khz"]["per_sample_us"]),
        ("core, sampled, 50 Hz", c["sampled_50hz"]["us"], c["sampled_50hz"]["per_sample_us"]),
        ("python loop alone (no-op step)", c["loop_overhead_us"], None),
    ]
    print(f"   {'us per step':42}{'cpu':>8}{'cpu min':>8}{'wall':>8}{'wall min':>9}"
          f"{'p50':>8}{'p99':>8}{'max':>9}")
    for name, s, d in rows:
        tail = (f"{d['p50']:8.2f}{d['p99']:8.2f}{d['max']:9.1f}" if d else "")
        print(f"   {name:42}{s['cpu_median']:8.2f}{s['cpu_min']:8.2f}{s['wall_median']:8.2f}"
              f"{s['wall_min']:9.2f}{tail}")
    print("   (cpu, wall: medians over the passes; p50, p99, max: each sample timed alone, wall"
          " clock, so p99 and max include preemption)")
    print(f"   speed-up core / numpy: {c['speedup_vs_numpy']:.1f}x whole run "
          f"({c['speedup_vs_numpy_wall']:.1f}x in wall time), "
          f"{c['speedup_vs_numpy_same_prefix']:.1f}x same samples (target >= {TARGET_SPEEDUP:g}x);"
          f" core step {c['continuous_us']['cpu_median']:.2f} us (target < {TARGET_STEP_US:g} us)")
    p = res["plant"]
    print(f"\n2. plant step, dt = {p['dt'] * 1e3:g} ms, the run's {p['steps']} commands replayed")
    print(f"   {'us per step':18}{'cpu':>8}{'cpu min':>8}{'wall':>8}{'steps/s':>11}{'x exact':>9}")
    for name in ("coulomb_exact", "coulomb_moreau", "tanh", "dynamic"):
        e = p[name]
        if "skipped" in e:
            print(f"   {name:18} skipped: {e['skipped']}")
            continue
        u = e["us_per_step"]
        print(f"   {name:18}{u['cpu_median']:8.2f}{u['cpu_min']:8.2f}{u['wall_median']:8.2f}"
              f"{e['steps_per_s']:11.0f}"
              f"{e['ratio_to_coulomb_exact']:9.2f}")
    cl = res["closed_loop"]
    print(f"\n3. offline closed loop ({cl['path']}): compiled run_law against the plain-Python"
          " object loop, same rows")
    print(f"   {'':26}{'compiled ms':>12}{'x real time':>13}{'plain ms':>10}{'x real time':>13}"
          f"{'speed-up':>10}{'identical':>11}")
    for name in ("paper_gamma8_continuous", "paper_gamma8_sampled", "paper_gamma8_dynamic",
                 "minitracker_20s"):
        e = cl[name]
        print(f"   {name:26}{1e3 * e['compiled_s']['cpu_median']:12.2f}"
              f"{e['realtime_multiple']:13.0f}{1e3 * e['plain_s']['cpu_median']:10.1f}"
              f"{e['plain_realtime_multiple']:13.1f}{e['speedup']:9.1f}x"
              f"{str(e['bit_identical']):>11}")
    cr = cl["c_reference"]
    if "skipped" in cr:
        print(f"   C reference: skipped ({cr['skipped']})")
    else:
        print(f"   as a share of C's speed (bench/c_reference, {cr['cflags']}), CPU medians of"
              " passes in turn:")
        for k in ("paper_gamma8", "paper_gamma40"):
            e = cr[k]
            tt = e["times"]
            print(f"   {k:14} C {1e3 * tt['c']['cpu_median']:.2f} ms ({e['c_realtime_multiple']:.0f}x"
                  f" real time); run_law {1e3 * tt['run_law']['cpu_median']:.2f} ms"
                  f" = {100 * e['run_law_share']:.0f} %; simulate()"
                  f" {1e3 * tt['simulate']['cpu_median']:.2f} ms"
                  f" = {100 * e['simulate_share']:.0f} %; rows identical"
                  f" {e['bit_identical']}; load {e['loadavg']:.1f}")
    mn = cl["minitracker_noise"]
    if "skipped" not in mn:
        tt = mn["times"]
        print(f"   minitracker.yaml 20 s: loop without noise {1e3 * tt['quiet_loop']['cpu_median']:.2f}"
              f" ms; with noise {1e3 * tt['noisy_loop']['cpu_median']:.2f} ms"
              f" ({100 * mn['noisy_loop_share']:.0f} %); simulate()"
              f" {1e3 * tt['simulate']['cpu_median']:.2f} ms"
              f" ({100 * mn['simulate_share']:.0f} %)")
    cc = cl["compile"]
    print("   start-up of the closed loop in a fresh process, CPU s: "
          + "; ".join(f"{k} {cc[k]['start_cpu_s']:.2f} (first call {cc[k]['first_call_cpu_s']:.2f})"
                      for k in ("pure_python", "cold", "warm")))
    show_compiled(res["compiled"])
    print("\ntargets:")
    for k, t in res["targets"].items():
        print(f"   {k:32} {t['value']:9.2f} {t['op']} {t['target']:g}: "
              f"{'met' if t['met'] else 'NOT met'}")


def show_compiled(cm: dict) -> None:
    if "skipped" in cm:
        print(f"\n4. compiled simulator side: skipped ({cm['skipped']})")
        return
    print(f"\n4. simulator side compiled by numba ({cm['path']})")
    print(f"   plant alone (batch.run_plant), the commands of 2.  {'us/step':>9}{'steps/s':>12}"
          f"{'plain steps/s':>15}{'speed-up':>10}")
    for name, e in cm["plant"].items():
        print(f"   {name:48}{e['us_per_step']['cpu_median']:9.3f}{e['steps_per_s']:12.0f}"
              f"{e['plain_steps_per_s']:15.0f}{e['speedup']:9.1f}x")
    print("   driver + plant through a run's commands (CPU s): the classes (plain), run_driver"
          " interpreted on lists, compiled (incl. setup), setup alone")
    print(f"   {'':44}{'plain':>9}{'interp.':>9}{'compiled':>10}{'setup':>9}"
          f"{'x real time':>13}{'(plain)':>9}{'speed-up':>10}")
    for name, e in cm["open_loop"].items():
        label = f"{name}, {e['sim_s']:g} s, {e['plant_steps']} steps"
        print(f"   {label:44}{e['plain_s']['cpu_median']:9.4f}"
              f"{e['interpreted_s']['cpu_median']:9.4f}{e['compiled_s']['cpu_median']:10.5f}"
              f"{e['setup_s']['cpu_median']:9.5f}{e['compiled_realtime_multiple']:13.0f}"
              f"{e['plain_realtime_multiple']:9.1f}{e['speedup']:9.1f}x")
    c = cm["compile"]
    print("   start-up in a fresh process, CPU s (wall s): import numba + import ssmr_sim.batch +"
          " first call")
    for k in ("pure_python", "cold", "warm"):
        e = c[k]
        print(f"   {k:12} " + " + ".join(f"{e[p + '_cpu_s']:.2f} ({e[p + '_s']:.2f})" for p in
                                          ("import_numba", "import_batch", "first_call"))
              + f" = {e['start_cpu_s']:.2f} ({e['start_s']:.2f}) s; second call "
              f"{1e3 * e['second_call_cpu_s']:.1f} ms"
              + (f"; cache hits {e['cache_hits']:g}, misses {e['cache_misses']:g}"
                 if k != "pure_python" else ""))
    print(f"   cache on disk: {c['cache_bytes'] / 1024:.0f} KiB")


if __name__ == "__main__":
    sys.exit(main())


_held_domains: dict = {}


def lock_domain(domains) -> int:
    """A ROS_DOMAIN_ID of ``domains`` that no other process on this machine holds.

    Each id is a lock file (``flock``, in the directory the tests use, $SSMR_DOMAIN_LOCKS or
    /tmp/ssmr_ros_domains), held until this process ends: two benchmarks side by side never
    see each other's nodes.
    """
    import fcntl

    folder = Path(os.environ.get("SSMR_DOMAIN_LOCKS", "/tmp/ssmr_ros_domains"))
    folder.mkdir(parents=True, exist_ok=True)
    for domain in domains:
        f = open(folder / f"{domain}.lock", "w")  # noqa: SIM115 - held until exit
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held_domains[domain] = f
        return domain
    raise RuntimeError(f"every ROS domain of {domains} is held by another process ({folder})")
