#!/usr/bin/env python3
"""The stabilizer against the controllers a skid-steer user would pick instead, same run.

Every controller runs on the package's own plant, driver and metrics
(``ssmr_study.experiment.simulate``), with the same velocity limits (0.3 m/s, 3 rad/s)
and the same goal tolerances, from the same starts and noise seeds:

* ``stabilizer``: the oscillator stabilizer as ``config/minitracker.yaml`` sets it;
* ``paper settings``: the same sampled-data law with the paper's gains, schedule and
  scaling and none of the extensions (what ``minitracker.yaml`` used to be);
* ``turn-drive-turn``, ``graceful`` (Nav2's Graceful Controller law), ``polar`` (Aicardi et
  al.): :mod:`ssmr_study.peers`.

Conditions: ``minitracker`` (``config/minitracker.yaml``: dynamic plant, 50 Hz odometry,
20 ms command delay, noise) and ``paper50`` (the paper's idealised kinematic plant of
``config/paper_gamma8.yaml``, Gamma = 8, at 50 Hz). Every run is judged with the same
bounds, the paper's: heading into eps1 = 0.05 rad, position into the bound (46) of eps = 0.05,
k2 = 5 (0.0716 m). A second run per start pushes the robot 0.2 m sideways once it rests
(``--push-at``) and asks whether it is back within 1 cm and 0.01 rad within 5 s.

    .venv/bin/python bench/bench_peers.py [--seeds 8] [--workers 2] [--json FILE]
        [--controllers ...] [--conditions ...] [--starts ...] [--set NODE.NAME=VALUE ...]

Prints the table of medians per start and the issue's criteria for the stabilizer against
turn-drive-turn, run by run; the JSON holds every run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

from ssmr_control.params import ControllerParams  # noqa: E402
from ssmr_study import peers  # noqa: E402
from ssmr_study.experiment import load_params, simulate  # noqa: E402
from ssmr_study.metrics import compute_metrics  # noqa: E402

MINITRACKER = ROOT / "config" / "minitracker.yaml"
PAPER = ROOT / "config" / "paper_gamma8.yaml"

#: name -> start pose (X, Y, theta); goal at the origin.
STARTS = {
    "S1": (0.0, 1.0, 0.0),  # the paper's: pure lateral
    "S2": (0.0, 0.3, 0.0),  # small, pure lateral
    "S3": (1.0, 0.0, 0.0),  # goal straight behind
    "S4": (0.0, 0.0, math.pi / 2),  # turn in place
    "far": (-2.0, 1.2, 0.6),
    "behind_turned": (-0.8, 0.4, 2.6),  # goal behind, heading 2.6 rad off
    "near": (0.02, -0.015, 0.04),  # almost there
}
CONTROLLERS = ("stabilizer", "paper settings", "turn-drive-turn", "graceful", "polar")
CONDITIONS = ("minitracker", "paper50")
DURATION = 20.0  # s
PUSH = 0.2  # m, sideways (body y)
PUSH_RECOVERY = 5.0  # s
V_MAX, OMEGA_MAX = 0.3, 3.0
#: Goal tolerances of every controller (the stabilizer's goal_tolerance must match).
XY_TOL, YAW_TOL = 0.005, 0.005
#: Judging bounds, the same for every controller: the paper's eps and k2.
JUDGE = dict(epsilon=(0.05, 0.05, 0.05), k2=5.0)
FINAL_POS, FINAL_YAW = 0.01, 0.01  # "ends within 1 cm and 0.01 rad"
REST_VX, REST_OMEGA = 0.005, 0.01  # "at rest": means over the last 5 s
#: The law's own settings before the extensions (the old config/minitracker.yaml).
PAPER_SETTINGS = dict(
    gamma=8.0, rho=10.0, k1=5.0, k2=5.0, epsilon=[0.05, 0.05, 0.05],
    psi0=[math.pi / 2, 2.0], alpha=[2.0, 2.0], xi0=[0.0, -1.0], scaling="paper",
    discretization="sampled", z3_bandwidth=10.0, psi0_from_error=False, z3_deadband=0.0,
    initial_rotation_tolerance=0.0, goal_tolerance=[0.0, 0.0], reengage_tolerance=[0.0, 0.0])


def setup(controller: str, condition: str, start: str, seed: int,
          overrides: dict[str, Any]):
    """(ControllerParams, SimParams, controller object or None) of one run."""
    o: dict[str, Any] = {"ssmr_sim.initial_pose": list(STARTS[start]), "ssmr_sim.seed": seed}
    if condition == "minitracker":
        ctrl, sim = load_params([str(MINITRACKER)], {**o, **overrides})
    else:
        # The paper's plant (no noise, no delay, no limits) at 50 Hz, with the stabilizer's
        # controller settings of minitracker.yaml.
        mt_ctrl, _ = load_params([str(MINITRACKER)], overrides)
        _, sim = load_params([str(PAPER)], {**o, "ssmr_sim.odom_rate": 50.0})
        ctrl = mt_ctrl
    if controller == "paper settings":
        ctrl = ctrl.replace(**PAPER_SETTINGS)
    lim = peers.PeerLimits(goal=ctrl.goal, v_max=V_MAX, omega_max=OMEGA_MAX,
                           xy_tolerance=XY_TOL, yaw_tolerance=YAW_TOL)
    obj = {"turn-drive-turn": peers.TurnDriveTurn, "graceful": peers.GracefulController,
           "polar": peers.PolarController}.get(controller)
    return ctrl, sim, (obj(lim) if obj else None)


def one(task: tuple) -> dict[str, Any]:
    controller, condition, start, seed, push_at, overrides = task
    ctrl, sim, obj = setup(controller, condition, start, seed, overrides)
    duration = DURATION if push_at is None else push_at + PUSH_RECOVERY + 5.0
    pushes = () if push_at is None else ((push_at, 0.0, PUSH),)
    t0 = time.process_time()
    res = simulate(ctrl, sim, duration, controller=obj, pushes=pushes)
    cpu = time.process_time() - t0
    m = compute_metrics(res.run_data(), ctrl.goal, **JUDGE, gamma=ctrl.gamma, a=sim.a,
                        b=sim.b, control_rate=sim.odom_rate)
    row: dict[str, Any] = {"controller": controller, "condition": condition, "start": start,
                           "seed": seed, "cpu_s": cpu, **m}
    row["converged"] = m["settle_time"] is not None
    if push_at is not None:
        t = res.column("t")
        err = [(math.hypot(x - ctrl.goal[0], y - ctrl.goal[1]),
                abs(math.remainder(th - ctrl.goal[2], 2 * math.pi)))
               for x, y, th in zip(res.column("X"), res.column("Y"), res.column("theta"))]
        outside = [k for k, (e, h) in enumerate(err) if e > FINAL_POS or h > FINAL_YAW]
        back = t[outside[-1] + 1] if outside and outside[-1] + 1 < len(t) else (
            None if outside else float(t[0]))
        rec = None if back is None else max(0.0, float(back) - push_at)
        row.update(push_at=push_at, recovery_time=rec,
                   recovered=rec is not None and rec <= PUSH_RECOVERY)
    return row


#: Leave-one-out variants of the stabilizer (``--ablation``): what each change buys.
ABLATION = {
    "minitracker.yaml (all on)": {},
    "without the goal hold": {"ssmr_controller.goal_tolerance": [0.0, 0.0],
                              "ssmr_controller.reengage_tolerance": [0.0, 0.0]},
    "without the z3 dead band": {"ssmr_controller.z3_deadband": 0.0},
    "without the initial rotation": {"ssmr_controller.initial_rotation_tolerance": 0.0},
    "without the fitted oscillator (xi0, psi0 of the paper)": {
        "ssmr_controller.psi0_from_error": False,
        "ssmr_controller.psi0": [math.pi / 2, 2.0]},
    "the paper's scaling eta/s instead of eta/sqrt(s)": {"ssmr_controller.scaling": "paper"},
    "the paper's gains and schedule (k1, alpha, eps, z3 cap 10)": {
        "ssmr_controller.k1": 5.0, "ssmr_controller.alpha": [2.0, 2.0],
        "ssmr_controller.epsilon": [0.05, 0.05, 0.05], "ssmr_controller.z3_bandwidth": 10.0},
}


def criteria(stab: dict, tdt: dict, gamma: float) -> dict[str, bool]:
    """Issue 10's bar for one stabilizer run against turn-drive-turn's same scenario."""
    st, tt = stab["settle_time"], tdt["settle_time"]
    return {
        "converged": stab["converged"],
        "settle<=1.25x": st is not None and tt is not None and st <= 1.25 * tt + 1e-9,
        "settle<=1.25x+0.5s": st is not None and tt is not None and st <= 1.25 * tt + 0.5,
        "at rest": stab["rest_mean_abs_vx"] <= REST_VX
        and stab["rest_mean_abs_omega"] <= REST_OMEGA,
        "within 1 cm, 0.01 rad": stab["final_position_error"] <= FINAL_POS
        and stab["final_heading_error"] <= FINAL_YAW,
        "path<=1.5x+5cm": stab["path_length"] <= 1.5 * tdt["path_length"] + 0.05,
        "excursion<=1.2x+0.1m": stab["max_distance"] <= 1.2 * stab["start_distance"] + 0.1,
        "ICR>=99.9%, |v w|<=Gamma": stab["icr_outside_fraction"] <= 1e-3
        and stab["max_abs_vx_omega"] <= gamma * (1 + 1e-9),
    }


def fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def med(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return statistics.median(vals) if vals else None


def headlines(data: dict) -> list[tuple[str, str, str]]:
    """The summary rows of this benchmark's JSON: [figure, value, baseline or target]
    (bench/run_all.py prints them)."""
    rows: list[tuple[str, str, str]] = []
    for cond, v in data["verdicts"].items():
        every = min(k for name_, k in v.items() if name_ not in ("runs",
                    "turn-drive-turn recovers"))
        rows.append((f"stabilizer vs turn-drive-turn, {cond}: runs meeting every criterion",
                     f"{every}/{v['runs']}",
                     "turn-drive-turn recovers from a push: "
                     f"{v.get('turn-drive-turn recovers', '-')}"))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    ap.add_argument("--starts", nargs="+", default=list(STARTS), choices=list(STARTS))
    ap.add_argument("--push-at", type=float, default=15.0,
                    help="time of the sideways push in the push runs (s); 0 = no push runs")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.NAME=VALUE",
                    help="override a parameter of minitracker.yaml for every run")
    ap.add_argument("--ablation", action="store_true",
                    help="also run the stabilizer without each of its changes (minitracker)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    import yaml

    overrides = {k: yaml.safe_load(v) for k, _, v in (s.partition("=") for s in args.set)}
    tasks = [(c, cond, s, seed, None, overrides) for cond in args.conditions
             for s in args.starts for c in args.controllers for seed in range(args.seeds)]
    if args.push_at > 0:
        tasks += [(c, "minitracker", s, seed, args.push_at, overrides)
                  for s in args.starts for c in args.controllers
                  if c in ("stabilizer", "turn-drive-turn") for seed in range(args.seeds)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        rows = list(ex.map(one, tasks, chunksize=4))
    wall = time.perf_counter() - t0
    gamma = ControllerParams.from_dict({}).gamma
    runs = [r for r in rows if "push_at" not in r]
    pushed = [r for r in rows if "push_at" in r]

    print(f"{len(rows)} runs in {wall:.1f} s wall on {args.workers} workers")
    cols = ("heading / position settle (s)", "path (m)", "farthest (m)", "final (mm, mrad)",
            "rest |v_x|, |omega|", "converged")
    for cond in args.conditions:
        print(f"\n## {cond} (medians over {args.seeds} seeds)\n")
        print("| start | controller | " + " | ".join(cols) + " |")
        print("|---|---|" + "---|" * len(cols))
        for s in args.starts:
            for c in args.controllers:
                rs = [r for r in runs if (r["condition"], r["start"], r["controller"])
                      == (cond, s, c)]
                conv = sum(r["converged"] for r in rs)
                print(f"| {s} | {c} | {fmt(med(rs, 'heading_settle_time'))} / "
                      f"{fmt(med(rs, 'position_settle_time'))} | {fmt(med(rs, 'path_length'))} |"
                      f" {fmt(med(rs, 'max_distance'))} | "
                      f"{fmt(1e3 * med(rs, 'final_position_error'), 2)}, "
                      f"{fmt(1e3 * med(rs, 'final_heading_error'), 2)} | "
                      f"{fmt(med(rs, 'rest_mean_abs_vx'), 2)}, "
                      f"{fmt(med(rs, 'rest_mean_abs_omega'), 2)} | {conv}/{len(rs)} |")

    verdicts: dict[str, dict[str, int]] = {}
    failures: list[str] = []
    if "stabilizer" in args.controllers and "turn-drive-turn" in args.controllers:
        for cond in args.conditions:
            key = {(r["start"], r["seed"]): r for r in runs
                   if r["condition"] == cond and r["controller"] == "turn-drive-turn"}
            tally: dict[str, int] = {}
            n = 0
            for r in runs:
                if r["condition"] != cond or r["controller"] != "stabilizer":
                    continue
                n += 1
                for name, ok in criteria(r, key[(r["start"], r["seed"])], gamma).items():
                    tally[name] = tally.get(name, 0) + ok
                    if not ok and cond == "minitracker":
                        failures.append(f"{r['start']} seed {r['seed']}: {name}")
            if cond == "minitracker" and pushed:
                ps = [r for r in pushed if r["controller"] == "stabilizer"]
                tally["recovers from a 0.2 m push in 5 s"] = sum(r["recovered"] for r in ps)
                for r in ps:
                    if not r["recovered"]:
                        failures.append(f"{r['start']} seed {r['seed']}: push")
                tdt = [r for r in pushed if r["controller"] == "turn-drive-turn"]
                tally["turn-drive-turn recovers"] = sum(r["recovered"] for r in tdt)
            verdicts[cond] = {"runs": n, **tally}
            print(f"\n## stabilizer against turn-drive-turn, {cond}: runs meeting each"
                  f" criterion (of {n})\n")
            for name, k in tally.items():
                print(f"- {name}: {k}")
        if failures:
            print("\nminitracker runs that miss a criterion:", "; ".join(failures[:40]))

    ablation: dict[str, dict[str, Any]] = {}
    if args.ablation and "turn-drive-turn" in args.controllers:
        tdt = {(r["start"], r["seed"]): r for r in runs
               if r["condition"] == "minitracker" and r["controller"] == "turn-drive-turn"}
        with ProcessPoolExecutor(args.workers) as ex:
            for label, change in ABLATION.items():
                ts = [("stabilizer", "minitracker", s, seed, None, {**overrides, **change})
                      for s in args.starts for seed in range(args.seeds)]
                rs = list(ex.map(one, ts, chunksize=4))
                tally = {name: 0 for name in criteria(rs[0], tdt[(rs[0]["start"], 0)], gamma)}
                every = 0
                for r in rs:
                    c = criteria(r, tdt[(r["start"], r["seed"])], gamma)
                    for name, ok in c.items():
                        tally[name] += ok
                    every += all(v for k, v in c.items() if k != "settle<=1.25x+0.5s")
                ratio = [r["settle_time"] / max(tdt[(r["start"], r["seed"])]["settle_time"], 0.1)
                         for r in rs if r["settle_time"] is not None]
                ablation[label] = {"runs": len(rs), "all_criteria": every, **tally,
                                   "median_settle_ratio_to_tdt": (statistics.median(ratio)
                                                                  if ratio else None),
                                   "median_path_m": med(rs, "path_length"),
                                   "median_final_mm": 1e3 * med(rs, "final_position_error")}
        print(f"\n## what each change buys: the stabilizer without it, minitracker,"
              f" {args.seeds} seeds x {len(args.starts)} starts\n")
        print("| variant | every criterion | converged | settle <= 1.25x TDT | at rest |"
              " within 1 cm, 0.01 rad | path <= 1.5x TDT + 5 cm | median settle / TDT's |")
        print("|---|---|---|---|---|---|---|---|")
        for label, a in ablation.items():
            print(f"| {label} | {a['all_criteria']}/{a['runs']} | {a['converged']} |"
                  f" {a['settle<=1.25x']} | {a['at rest']} | {a['within 1 cm, 0.01 rad']} |"
                  f" {a['path<=1.5x+5cm']} | {fmt(a['median_settle_ratio_to_tdt'])} |")

    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        out = {
            "command": "bench/bench_peers.py " + " ".join(argv if argv is not None
                                                         else sys.argv[1:]),
            "seeds": args.seeds, "wall_s": wall, "starts": STARTS, "judge": JUDGE,
            "verdicts": verdicts, "failures": failures, "ablation": ablation, "runs": rows}
        out["headlines"] = headlines(out)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
