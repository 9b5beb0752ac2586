#!/usr/bin/env python3
"""Every controller under real drive-stack conditions, on goals and starts it was not tuned on.

Goals are drawn anywhere (X, Y in [-5, 5] m, any heading) and starts 0.03-2 m from them at
any heading, from a fixed seed (``--seed``); each runs with ``--seeds`` noise seeds. Every
controller (the stabilizer as ``config/minitracker.yaml`` sets it, and the peers of
:mod:`ssmr_study.peers`: turn-drive-turn, Nav2's Graceful law, the polar law) runs the same
scenario on the same plant, driver and noise, through ``ssmr_study.experiment.simulate``
(the compiled loop for the stabilizer), under each condition:

* ``nominal``: config/minitracker.yaml as it is;
* ``accel 1/6``, ``accel 2.5/3.2``: the simulator's acceleration limits (m/s^2, rad/s^2; the
  second is Nav2's velocity smoother default) with the stabilizer's ``accel_max`` set to them;
* ``accel 1/6, accel_max +20%``, ``accel 2.5/3.2, accel_max +20%``: the same limits, the
  stabilizer told 20 % looser ones (a user who got them slightly wrong);
* ``lag``: 50 ms command delay + 20 ms odometry delay; ``lag_70ms.yaml``: the same lag, the
  stabilizer with config/lag_70ms.yaml over minitracker.yaml (k1 12, latency 0.04);
* ``noise x3``: odometry noise three times minitracker.yaml's;
* ``20 Hz``: odometry (and control) at 20 Hz;
* ``slippery``: lateral friction mu halved;
* ``mass +20%``;
* ``stuck (mass 1.6)``: a robot too heavy for its torque: judged only on the progress check
  (it must fire in every run here, and in none of the other conditions).

The peers get the same velocity limits and goal tolerances (bench_peers.py) and their own
defaults otherwise (they are not told the acceleration limits). Each run is judged by issue
10's criteria against turn-drive-turn on the same scenario (``bench_peers.criteria``; where
turn-drive-turn never settles, the settle criteria ask for a settle within the run), and a
second run per scenario (stabilizer and turn-drive-turn, first noise seed) pushes the robot
0.2 m sideways at ``--push-at`` s and asks that it is back within 1 cm and 0.01 rad in 5 s.

    nice .venv/bin/python bench/bench_robustness.py [--goals 32] [--seeds 4] [--workers 2]
        [--conditions ...] [--controllers ...] [--set ssmr_controller.NAME=VALUE]
        [--reuse-peers FILE] [--json FILE] [--plot DIR]

``--reuse-peers FILE``: take the peers' runs from an earlier JSON with the same scenarios
(the peers do not change when the stabilizer does). Prints the table and writes the JSON
(default bench/results/robustness.json) with a top-level ``headlines`` list of
``[figure, value, baseline_or_target]`` rows, and plots the stabilizer's worst runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]

import bench_peers as bp  # noqa: E402

from ssmr_study import peers  # noqa: E402
from ssmr_study.experiment import load_params, simulate  # noqa: E402
from ssmr_study.metrics import compute_metrics  # noqa: E402

MINITRACKER = ROOT / "config" / "minitracker.yaml"
CONTROLLERS = ("stabilizer", "turn-drive-turn", "graceful", "polar")
DURATION = 25.0  # s
STUCK = "stuck (mass 1.6)"


LAG = {"ssmr_sim.cmd_delay": 0.05, "ssmr_sim.odom_delay": 0.02}  # s


def _accel(a_v: float, a_w: float, told: float) -> dict[str, Any]:
    return {"ssmr_sim.linear_max_acceleration": a_v, "ssmr_sim.angular_max_acceleration": a_w,
            "ssmr_controller.accel_max": [told * a_v, told * a_w]}


def _overlay(name: str) -> dict[str, Any]:
    """The controller settings of a config overlay (config/NAME), as ``--set`` keys."""
    doc = yaml.safe_load((ROOT / "config" / name).read_text())
    return {f"ssmr_controller.{k}": v
            for k, v in doc["/**/ssmr_controller"]["ros__parameters"].items()}


def _noise(k: float) -> dict[str, Any]:
    _, sim = load_params([str(MINITRACKER)])
    return {f"ssmr_sim.odom_noise_{n}": k * getattr(sim, f"odom_noise_{n}")
            for n in ("position", "heading", "linear", "angular")}


def conditions() -> dict[str, dict[str, Any]]:
    _, sim = load_params([str(MINITRACKER)])
    return {
        "nominal": {},
        "accel 1/6": _accel(1.0, 6.0, 1.0),
        "accel 2.5/3.2": _accel(2.5, 3.2, 1.0),
        "accel 1/6, accel_max +20%": _accel(1.0, 6.0, 1.2),
        "accel 2.5/3.2, accel_max +20%": _accel(2.5, 3.2, 1.2),
        "lag 50+20 ms": LAG,
        "lag 50+20 ms, lag_70ms.yaml": {**LAG, **_overlay("lag_70ms.yaml")},
        "noise x3": _noise(3.0),
        "20 Hz odometry": {"ssmr_sim.odom_rate": 20.0},
        "slippery (mu/2)": {"ssmr_sim.mu": [0.5 * m for m in sim.mu]},
        "mass +20%": {"ssmr_sim.mass": 1.2 * sim.mass},
        STUCK: {"ssmr_sim.mass": 1.6},
    }


def scenarios(n: int, seed: int) -> list[tuple[list[float], list[float]]]:
    """``n`` (goal, start) pairs: goals anywhere, starts 0.03-2 m away, any headings."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        gx, gy = rng.uniform(-5.0, 5.0, 2)
        gth = rng.uniform(-math.pi, math.pi)
        r = rng.uniform(0.03, 2.0)
        a = rng.uniform(-math.pi, math.pi)
        th = rng.uniform(-math.pi, math.pi)
        out.append(([float(gx), float(gy), float(gth)],
                    [float(gx + r * math.cos(a)), float(gy + r * math.sin(a)), float(th)]))
    return out


def setup(controller: str, cond: dict[str, Any], goal, start, seed: int):
    o = {**cond, "ssmr_sim.initial_pose": start, "ssmr_sim.seed": seed,
         "ssmr_controller.goal": goal}
    ctrl, sim = load_params([str(MINITRACKER)], o)
    lim = peers.PeerLimits(goal=tuple(goal), v_max=bp.V_MAX, omega_max=bp.OMEGA_MAX,
                           xy_tolerance=bp.XY_TOL, yaw_tolerance=bp.YAW_TOL)
    obj = {"turn-drive-turn": peers.TurnDriveTurn, "graceful": peers.GracefulController,
           "polar": peers.PolarController}.get(controller)
    return ctrl, sim, (obj(lim) if obj else None)


def one(task: tuple) -> dict[str, Any]:
    controller, cname, cond, k, goal, start, seed, push_at = task
    ctrl, sim, obj = setup(controller, cond, goal, start, seed)
    duration = DURATION if push_at is None else push_at + bp.PUSH_RECOVERY + 5.0
    pushes = () if push_at is None else ((push_at, 0.0, bp.PUSH),)
    t0 = time.process_time()
    res = simulate(ctrl, sim, duration, controller=obj, pushes=pushes)
    cpu = time.process_time() - t0
    m = compute_metrics(res.run_data(), ctrl.goal, **bp.JUDGE, gamma=ctrl.gamma, a=sim.a,
                        b=sim.b, control_rate=sim.odom_rate)
    row: dict[str, Any] = {"controller": controller, "condition": cname, "scenario": k,
                           "seed": seed, "goal": goal, "start": start, "cpu_s": cpu, **m,
                           "failed": res.metrics["failed"], "failed_at": res.metrics["failed_at"]}
    row["converged"] = m["settle_time"] is not None
    if push_at is not None:
        err_xy = np.hypot(res.column("X") - goal[0], res.column("Y") - goal[1])
        err_th = np.abs(np.remainder(res.column("theta") - goal[2] + math.pi, 2 * math.pi)
                        - math.pi)
        t = res.column("t")
        out = np.nonzero((err_xy > bp.FINAL_POS) | (err_th > bp.FINAL_YAW))[0]
        if out.size == 0:
            rec = 0.0
        elif out[-1] + 1 < len(t):
            rec = max(0.0, float(t[out[-1] + 1]) - push_at)
        else:
            rec = None
        row.update(push_at=push_at, recovery_time=rec,
                   recovered=rec is not None and rec <= bp.PUSH_RECOVERY)
    return row


def judge(r: dict, tdt: dict, gamma: float) -> dict[str, bool]:
    """bench_peers.criteria, and where turn-drive-turn never settles, a settle in the run."""
    c = bp.criteria(r, tdt, gamma)
    if tdt["settle_time"] is None:
        c["settle<=1.25x"] = c["settle<=1.25x+0.5s"] = r["settle_time"] is not None
    return c


#: The criteria a run must meet (issue 10's; the strict settle ratio is reported, not required).
REQUIRED = ("converged", "settle<=1.25x+0.5s", "at rest", "within 1 cm, 0.01 rad",
            "path<=1.5x+5cm", "excursion<=1.2x+0.1m", "ICR>=99.9%, |v w|<=Gamma")


def plot_worst(rows: list[dict], out: Path, n: int = 4) -> list[str]:
    """Trajectories of the stabilizer's ``n`` worst runs (final error), rerun for their rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = conditions()
    stab = [r for r in rows if r["controller"] == "stabilizer" and "push_at" not in r
            and r["condition"] != STUCK]
    worst = sorted(stab, key=lambda r: -(r["final_position_error"]
                                         + 0.1 * r["final_heading_error"]))[:n]
    fig, axes = plt.subplots(1, len(worst), figsize=(4 * len(worst), 4), squeeze=False)
    names = []
    for ax, r in zip(axes[0], worst):
        for c in ("stabilizer", "turn-drive-turn"):
            ctrl, sim, obj = setup(c, conds[r["condition"]], r["goal"], r["start"], r["seed"])
            res = simulate(ctrl, sim, DURATION, controller=obj)
            ax.plot(res.column("X"), res.column("Y"), label=c, lw=1)
        g, s = r["goal"], r["start"]
        ax.plot(*g[:2], "k*", ms=10)
        ax.plot(*s[:2], "ko", ms=5)
        ax.quiver([s[0], g[0]], [s[1], g[1]], [math.cos(s[2]), math.cos(g[2])],
                  [math.sin(s[2]), math.sin(g[2])], width=0.006, scale=12)
        ax.set_aspect("equal")
        ax.set_title(f"{r['condition']}, scenario {r['scenario']} seed {r['seed']}\n"
                     f"final {1e3 * r['final_position_error']:.0f} mm,"
                     f" {1e3 * r['final_heading_error']:.0f} mrad", fontsize=8)
        ax.legend(fontsize=7)
        names.append(f"{r['condition']}/{r['scenario']}/{r['seed']}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return names


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=32)
    ap.add_argument("--seeds", type=int, default=4, help="noise seeds per scenario (4)")
    ap.add_argument("--seed", type=int, default=19, help="seed of the goals and starts (19)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--conditions", nargs="+", default=None, metavar="NAME")
    ap.add_argument("--push-at", type=float, default=15.0, help="0: no push runs")
    ap.add_argument("--set", action="append", default=[], metavar="ssmr_controller.NAME=VALUE",
                    help="a stabilizer setting for every condition that does not set it itself")
    ap.add_argument("--reuse-peers", type=Path, default=None, metavar="FILE")
    ap.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "robustness.json")
    ap.add_argument("--plot", type=Path, default=None,
                    help="the worst runs' figure (docs/img/robustness_worst.png; with --quick,"
                         " beside the JSON)")
    ap.add_argument("--quick", action="store_true",
                    help="4 goals, 1 noise seed (bench/run_all.py's modest run)")
    args = ap.parse_args(argv)
    if "turn-drive-turn" not in args.controllers:  # every criterion is judged against it
        ap.error("--controllers must include turn-drive-turn: the criteria are judged against"
                 " its run of the same scenario")
    if args.quick:
        args.goals, args.seeds = 4, 1
    if args.plot is None:
        args.plot = (args.json.with_suffix(".png") if args.quick
                     else ROOT / "docs" / "img" / "robustness_worst.png")
    conds = conditions()
    for kv in args.set:  # the stabilizer's own settings, under every condition that leaves them
        key, _, value = kv.partition("=")
        if not key.startswith("ssmr_controller.") or not value:
            ap.error(f"--set: want ssmr_controller.NAME=VALUE (got {kv!r})")
        for cond in conds.values():
            cond.setdefault(key, yaml.safe_load(value))
    names = args.conditions or list(conds)
    for n in names:
        if n not in conds:
            ap.error(f"--conditions: unknown {n!r}; one of {list(conds)}")
    scen = scenarios(args.goals, args.seed)
    seeds = list(range(args.seeds))
    reused: dict[tuple, dict] = {}
    if args.reuse_peers and args.reuse_peers.exists():
        old = json.loads(args.reuse_peers.read_text())
        if old.get("scenarios") == json.loads(json.dumps(scen)):
            reused = {(r["controller"], r["condition"], r["scenario"], r["seed"],
                       r.get("push_at")): r for r in old["runs"] if r["controller"] != "stabilizer"}
    tasks = []
    for cn in names:
        for k, (g, s) in enumerate(scen):
            for seed in seeds:
                for c in args.controllers:
                    if (c, cn, k, seed, None) not in reused:
                        tasks.append((c, cn, conds[cn], k, g, s, seed, None))
            if args.push_at > 0 and cn != STUCK:
                for c in ("stabilizer", "turn-drive-turn"):
                    if c in args.controllers and (c, cn, k, 0, args.push_at) not in reused:
                        tasks.append((c, cn, conds[cn], k, g, s, 0, args.push_at))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        rows = list(ex.map(one, tasks, chunksize=8))
    rows += [r for key, r in reused.items() if key[1] in names and key[0] in args.controllers]
    wall = time.perf_counter() - t0
    gamma = load_params([str(MINITRACKER)])[0].gamma
    runs = [r for r in rows if "push_at" not in r]
    pushed = {(r["controller"], r["condition"], r["scenario"]): r for r in rows if "push_at" in r}
    tdt = {(r["condition"], r["scenario"], r["seed"]): r for r in runs
           if r["controller"] == "turn-drive-turn"}
    print(f"{len(tasks)} runs in {wall:.0f} s wall on {args.workers} workers"
          f" ({len(rows) - len(tasks)} peer runs reused); {args.goals} scenarios x"
          f" {args.seeds} seeds per condition")

    table: dict[str, dict[str, Any]] = {}
    for cn in names:
        table[cn] = {}
        for c in args.controllers:
            rs = [r for r in runs if (r["condition"], r["controller"]) == (cn, c)]
            e: dict[str, Any] = {"runs": len(rs), "failed": sum(r["failed"] for r in rs)}
            if cn != STUCK and "turn-drive-turn" in args.controllers:
                tally = dict.fromkeys(REQUIRED, 0)
                every = 0
                miss: dict[str, int] = {}
                for r in rs:
                    j = judge(r, tdt[(cn, r["scenario"], r["seed"])], gamma)
                    for name in REQUIRED:
                        tally[name] += j[name]
                    ok = all(j[name] for name in REQUIRED)
                    every += ok
                    for name in REQUIRED:
                        if not j[name]:
                            miss[name] = miss.get(name, 0) + 1
                e.update(all_criteria=every, **tally)
                e["median_final_mm"] = 1e3 * bp.med(rs, "final_position_error")
                e["median_path_m"] = bp.med(rs, "path_length")
                e["within_1cm"] = tally["within 1 cm, 0.01 rad"]
                ps = [pushed[(c, cn, k)] for k in range(len(scen)) if (c, cn, k) in pushed]
                if ps:
                    e["push_recovered"] = sum(p["recovered"] for p in ps)
                    e["push_runs"] = len(ps)
            table[cn][c] = e

    print("\n## runs meeting every criterion of issue 10 against turn-drive-turn (and, in"
          " brackets, ending within 1 cm and 0.01 rad at rest)\n")
    print("| condition | " + " | ".join(args.controllers) + " |")
    print("|---|" + "---|" * len(args.controllers))
    for cn in names:
        cells = []
        for c in args.controllers:
            e = table[cn][c]
            if cn == STUCK:
                cells.append(f"progress check fired {e['failed']}/{e['runs']}")
            else:
                cells.append(f"{e['all_criteria']}/{e['runs']} ({e['within_1cm']})")
        print(f"| {cn} | " + " | ".join(cells) + " |")
    if "stabilizer" in args.controllers:
        print("\n## the stabilizer: runs meeting each criterion\n")
        print("| condition | " + " | ".join(REQUIRED) + " | push back in 5 s | progress"
              " check fired |")
        print("|---|" + "---|" * (len(REQUIRED) + 2))
        for cn in names:
            e = table[cn]["stabilizer"]
            if cn == STUCK:
                print(f"| {cn} |" + " |" * len(REQUIRED) + f" | {e['failed']}/{e['runs']} |")
                continue
            push = f"{e.get('push_recovered', '-')}/{e.get('push_runs', '-')}"
            print(f"| {cn} | " + " | ".join(str(e[n]) for n in REQUIRED)
                  + f" | {push} | {e['failed']} |")

    heads: list[list[Any]] = []
    if "stabilizer" in args.controllers and "turn-drive-turn" in args.controllers:
        judged = [cn for cn in names if cn != STUCK]
        tot = sum(table[cn]["stabilizer"]["runs"] for cn in judged)
        won = sum(table[cn]["stabilizer"]["all_criteria"] for cn in judged)
        heads.append(["stabilizer: runs meeting every criterion (all conditions)",
                      f"{won}/{tot}", f"{tot}/{tot} (target)"])
        for c in args.controllers:
            if c == "stabilizer":
                continue
            w = sum(table[cn][c]["all_criteria"] for cn in judged)
            heads.append([f"{c}: runs meeting every criterion", f"{w}/{tot}",
                          "stabilizer " + f"{won}/{tot}"])
        if STUCK in names:
            e = table[STUCK]["stabilizer"]
            heads.append(["progress check fires when the robot cannot move",
                          f"{e['failed']}/{e['runs']}", f"{e['runs']}/{e['runs']} (target)"])
        fp = sum(table[cn]["stabilizer"]["failed"] for cn in judged)
        heads.append(["progress check fires in the other conditions", f"{fp}/{tot}",
                      "0 (target)"])
    worst: list[str] = []
    if str(args.plot) not in ("", ".") and "stabilizer" in args.controllers \
            and "turn-drive-turn" in args.controllers:
        worst = plot_worst(rows, args.plot)
        print(f"\nworst runs plotted in {args.plot}: {', '.join(worst)}")
    for h in heads:
        print(f"- {h[0]}: {h[1]} ({h[2]})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "command": "bench/bench_robustness.py " + " ".join(
                argv if argv is not None else sys.argv[1:]),
            "headlines": heads, "goals": args.goals, "seeds": args.seeds, "seed": args.seed,
            "wall_s": wall, "duration_s": DURATION, "conditions": {n: conds[n] for n in names},
            "required": REQUIRED, "table": table, "worst_plotted": worst, "scenarios": scen,
            "runs": rows}, separators=(",", ":")) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
