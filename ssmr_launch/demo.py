"""ssmr_demo: a recorded stabilization run through the ROS nodes, then its report and plot.

Starts ``ssmr_record``, ``ssmr_controller`` and ``ssmr_sim`` as separate processes with one
parameter file, lets the simulator run for ``duration`` and end, stops the others with
SIGINT (so the bag is finalized), and then computes the metrics and the four-panel figure
from the bag, as ``ssmr_bag`` would. Lock-step (the default) runs the paper's Gamma = 8
case at 2 kHz, recorded on sim time; ``--realtime`` runs ``config/minitracker.yaml``, the
real-time config (50 Hz odometry, the sampled law), for 20 s, recorded on the wall clock:

    runs/<name>/bag/          rosbag2 bag (metadata.yaml + .mcap)
    runs/<name>/metrics.json  the metrics, from the bag
    runs/<name>/plot.png      the figure, from the bag
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from ssmr_common.params import ParameterError
from ssmr_common.procs import start_module, stop_group
from ssmr_live.view import DEFAULT_PORT, PortInUse, app_url, check_port

PACKAGE = "ssmr_stabilizer"


LOCKSTEP_CONFIG, REALTIME_CONFIG = "paper_gamma8.yaml", "minitracker.yaml"
DEFAULT_DURATION = {True: 10.0, False: 20.0}  # s: lock-step (the paper's 10 s), real time


def default_params(lockstep: bool = True) -> Path:
    """The config of the mode, from the source tree, else from the installed package share."""
    name = LOCKSTEP_CONFIG if lockstep else REALTIME_CONFIG
    here = Path(__file__).resolve().parents[1] / "config" / name
    if here.exists():
        return here
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE)) / "config" / name


def _start(module: str, args: list[str], log: Path, env: dict) -> subprocess.Popen:
    return start_module(module, args, env, log)


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    return stop_group(proc, timeout=timeout)


def _wait_graph(cond, timeout: float) -> bool:
    """Wait until ``cond(node)`` holds for a throw-away graph observer node."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    node = rclpy.create_node("ssmr_demo_graph", context=ctx)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond(node):
                return True
            time.sleep(0.05)
        return False
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def run_demo(params: Path, out: Path, lockstep: bool = True, duration: float = 10.0,
             real_time_factor: float = 1.0, record: bool = True, extra: list[str] = (),
             record_args: list[str] = (), foxglove: int = 0) -> dict:
    """Run the nodes, record, and return the report of the bag (see module docstring)."""
    from ssmr_study.experiment import load_params

    # Refuse a bad file before starting anything (the nodes would refuse it too).
    _, sim_params = load_params([str(params)])
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        raise FileExistsError(f"{bag} exists: choose another --out or --name")
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    ros = ["--ros-args", "--params-file", str(params), *extra]
    procs: list[subprocess.Popen] = []
    try:
        if record:
            # Lock-step: log times on sim time, so that the bag spans the run's own 10 s.
            rec_args = ["-o", str(bag), *(["--use-sim-time"] if lockstep else []), *record_args]
            procs.append(_start("ssmr_bag.recorder", rec_args, out / "record.log", env))
        # odom_timeout is wall clock; in lock-step a slow recorder may hold the simulator
        # back for a while (it waits rather than lose a message), which is no fault; and
        # the recorder must get every command (lockstep: cmd_vel keeps them all).
        ctrl_args = ([*ros, "-p", "odom_timeout:=10.0", "-p", "lockstep:=true"] if lockstep
                     else ros)
        procs.append(_start("ssmr_control.controller_node", ctrl_args, out / "controller.log",
                            env))
        # The recorder subscribes to a topic once its publisher shows up: let it catch the
        # controller's topics before the run starts (the simulator waits for odom itself).
        if record and not _wait_graph(
                lambda n: n.count_subscribers("cmd_vel") >= 1
                and n.count_subscribers("controller_state") >= 1, 60.0):
            raise RuntimeError("the recorder did not subscribe to cmd_vel within 60 s:"
                               f" see {out / 'record.log'}")
        sim_args = [*ros, "-p", f"duration:={duration}", "-p",
                    f"lockstep:={'true' if lockstep else 'false'}", "-p",
                    f"real_time_factor:={real_time_factor}", "-p",
                    f"wait_subscribers:={2 if record else 1}",
                    *(["-p", f"foxglove_port:={foxglove}"] if foxglove else []),
                    *(["-p", "wait_recorder:=ssmr_record"] if record else [])]
        t0 = time.monotonic()
        sim = _start("ssmr_sim.sim_node", sim_args, out / "sim.log", env)
        procs.append(sim)
        limit = 120.0 + (3.0 if lockstep else 1.5 / real_time_factor) * duration
        try:
            rc = sim.wait(limit)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the simulator did not finish within {limit:.0f} s:"
                               f" see {out / 'sim.log'}") from None
        wall = time.monotonic() - t0
        if rc != 0:
            raise RuntimeError(f"the simulator exited with {rc}: see {out / 'sim.log'}")
        time.sleep(0.5)  # let the last messages reach the recorder
    finally:
        codes = [_stop(p) for p in reversed(procs)]
    if any(codes):
        raise RuntimeError(f"a node exited with code {codes}: see the logs in {out}")
    if not record:
        return {"wall_time": wall}
    from ssmr_bag.cli import main as bag_main
    from ssmr_bag.cli import report

    # Sim time: the odometry stamps (the run's own clock), not when the messages arrived.
    rep = report(bag, params=[str(params)], stamps="header")
    rep["wall_time"] = wall
    (out / "metrics.json").write_text(json.dumps(rep["metrics"], indent=2) + "\n")
    mode = "lock-step" if lockstep else f"real time x{real_time_factor:g}"
    bag_main(["plot", str(bag), "-o", str(out / "plot.png"), "--params", str(params),
              "--stamps", "header", "--title", f"{params.name}, {mode}, recorded in {bag}"])
    return rep


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ssmr_demo", description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=None,
                    help=f"parameter file for both nodes (default: config/{LOCKSTEP_CONFIG},"
                         f" with --realtime config/{REALTIME_CONFIG})")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_true", default=True,
                      help="deterministic lock-step run, as fast as the machine allows (default)")
    mode.add_argument("--realtime", dest="lockstep", action="store_false",
                      help="real-time run (see --real-time-factor)")
    ap.add_argument("--real-time-factor", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated seconds (default: 10 lock-step, 20 real time)")
    ap.add_argument("--name", default=None, help="run name: output in runs/NAME")
    ap.add_argument("--out", type=Path, default=None, help="output directory (overrides --name)")
    ap.add_argument("--no-record", action="store_true", help="run without recording")
    ap.add_argument("--foxglove", type=int, default=0, metavar="PORT",
                    help="watch the run live: the simulator serves the Foxglove WebSocket"
                         f" protocol on PORT (e.g. {DEFAULT_PORT}; open the URL it prints in"
                         " the Foxglove app)")
    args, extra = ap.parse_known_args(argv)
    if extra and extra[0] == "--ros-args":
        extra = extra[1:]
    elif extra:
        ap.error(f"unknown arguments {extra} (ROS arguments go after --ros-args)")
    params = args.params or default_params(args.lockstep)
    if args.duration is None:
        args.duration = DEFAULT_DURATION[args.lockstep]
    name = args.name or time.strftime(f"{params.stem}_%Y%m%d-%H%M%S")
    out = args.out or Path("runs") / name
    if args.duration <= 0 or args.real_time_factor <= 0:
        ap.error("--duration and --real-time-factor must be > 0")
    if not 0 <= args.foxglove <= 65535:
        ap.error("--foxglove: a port is 1 to 65535 (0: off)")
    if args.foxglove:
        try:
            check_port(args.foxglove)
        except PortInUse as exc:
            print(f"ssmr_demo: --foxglove: {exc}", file=sys.stderr)
            return 2
        print(f"ssmr_demo: live view: {app_url(args.foxglove)}", flush=True)
    try:
        rep = run_demo(params, out, args.lockstep, args.duration, args.real_time_factor,
                       not args.no_record, extra, foxglove=args.foxglove)
    except (ParameterError, ValueError, FileExistsError, RuntimeError) as exc:
        print(f"ssmr_demo: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ssmr_demo: interrupted; the nodes were stopped", file=sys.stderr)
        return 130
    if "metrics" in rep:
        from ssmr_study.metrics import converged, fmt

        m = rep["metrics"]
        print(f"ssmr_demo: {out}: {'lock-step' if args.lockstep else 'real time'},"
              f" {rep['wall_time']:.1f} s wall")
        w = max(len(k) for k in m)
        for k, v in m.items():
            print(f"  {k:<{w}}  {fmt(v)}")
        print(f"  {'converged':<{w}}  {converged(m, rep['epsilon'][0])}")
        print(f"bag: {out / 'bag'}  plot: {out / 'plot.png'}  metrics: {out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
