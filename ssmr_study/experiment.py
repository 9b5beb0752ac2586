"""Offline closed loop of plant and controller, no DDS: reproduces Section IV and sweeps.

The controller runs on each odometry message of the simulated driver (``odom_rate``, or
``--control-rate`` to override it) and its command is held (zero-order hold) while the
plant integrates at ``step_rate``, through the driver's delays, limits and noise; both read
the same parameter YAML files as the nodes. Executable: ``ssmr_experiment``
(:mod:`ssmr_study.experiment_cli`, which draws plot.png in a process of its own).
"""

from __future__ import annotations

import sys

# python -m ssmr_study.experiment runs as the console script does: the plot's process is
# forked before the imports below.
if __name__ == "__main__":
    from ssmr_study.experiment_cli import main as _cli

    sys.exit(_cli())

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_common import jit
from ssmr_common.params import ParameterError
from ssmr_control.law_types import FAILED
from ssmr_control.params import ControllerParams, check_progress_timeout
from ssmr_sim.params import SimParams

from . import closed_loop
from .metrics import RunData, compute_table_metrics, metric_consts, table_metrics
from .plot_process import PlotError, PlotProcess, take
from .runparams import BaseParams, parse_assignment

COLUMNS = closed_loop.COLUMNS


@dataclass
class Result:
    """Trajectory (one row per control sample, :data:`COLUMNS`) and metrics of one run."""

    data: np.ndarray
    metrics: dict[str, Any]
    controller: ControllerParams
    sim: SimParams
    rate: float | None = None  # Hz, the controller's sample rate (of the rows)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]

    def run_data(self) -> RunData:
        c = self.column
        return RunData(c("t"), c("X"), c("Y"), c("theta"), c("v_x"), c("v_y"), c("omega"),
                       c("t"), c("cmd_v_x"), c("cmd_omega"), float(c("tau_s")[-1]))


#: Plant steps below which ``simulate(compiled=None)`` runs interpreted: about 10 us a step
#: interpreted against about 0.5 s to import numba and load the compiled loop from its cache
#: (bench/bench_startup.py measures both).
AUTO_COMPILE_STEPS = 50_000


def simulate(ctrl: ControllerParams, sim: SimParams, duration: float,
             control_rate: float | None = None, controller: Any = None,
             pushes: tuple[closed_loop.Push, ...] = (), compiled: bool | None = True,
             scratch: bool = False) -> Result:
    """Run the closed loop for ``duration`` s, the controller running on each odometry message.

    The plant is seen through :class:`ssmr_sim.driver.RobotDriver` with ``sim``'s driver
    conditions (delays, limits, encoder odometry, noise): the controller gets the
    *measured* odometry every ``1/rate`` s, ``rate = control_rate`` if given, else
    ``sim.odom_rate``, and its command goes to the driver. The rows record the ground
    truth at the odometry times (the metrics judge the real robot). With the conditions
    off this is the plain zero-order hold of the plant at the control rate.
    ``controller``: another controller with the stabilizer's interface (``compute``,
    ``advance``; :mod:`ssmr_study.peers`) in its place; ``ctrl`` still sets the metrics.
    ``pushes``: ``(t, dx, dy)`` shoves of the robot in its body frame (m) at time t (s).

    The stabilizer runs in the compiled loop (:func:`ssmr_study.closed_loop.run_law`) when
    numba is active (:mod:`ssmr_common.jit`), else, like any other controller, through the
    objects: the same rows to the bit. ``compiled=None``: whichever starts sooner, the
    compiled loop if numba is loaded already or the run has at least
    :data:`AUTO_COMPILE_STEPS` plant steps, else the objects (one run from the command
    line); ``False``: the objects. ``scratch``: the compiled loop writes its rows into this
    thread's reusable buffer (:func:`~ssmr_study.closed_loop.scratch_rows`): ``data`` is
    valid until the next such run (a sweep's runs, which keep the metrics).
    """
    rate, n, compiled = _loop_plan(ctrl, sim, duration, control_rate, compiled)
    if controller is None and compiled and jit.enabled():
        # The metrics taken in the loop as it writes the rows (the same numbers as measure()'s
        # pass over them, without reading 3 MB of rows again: 0.5 ms of a 3.6 ms paper run).
        mc = metric_consts(ctrl.goal, epsilon=ctrl.epsilon, k2=ctrl.k2, a=sim.a, b=sim.b,
                           failed=FAILED)
        data, values = closed_loop.run_law_measured(
            ctrl, sim, n, rate, pushes, closed_loop.scratch_rows(n + 1) if scratch else None,
            mc)
        return Result(data, table_metrics(values, data, COLUMNS, mc[4], ctrl.gamma, rate),
                      ctrl, sim, rate)
    return measure(run_loop(ctrl, sim, duration, control_rate, controller, pushes,
                            compiled, scratch))


def _loop_plan(ctrl: ControllerParams, sim: SimParams, duration: float,
               control_rate: float | None, compiled: bool | None) -> tuple[float, int, bool]:
    """``(rate, n, compiled)`` of a run: the control rate, its periods, and whether the
    compiled loop runs it (``compiled=None``: see :func:`simulate`)."""
    rate = float(control_rate) if control_rate is not None else sim.odom_rate
    check_progress_timeout(ctrl.progress_timeout, 1.0 / rate)
    n = int(round(duration * rate))
    if compiled is None:
        steps = n * max(1, round(sim.step_rate / rate))
        compiled = jit.active() or steps >= AUTO_COMPILE_STEPS
    return rate, n, bool(compiled)


def run_loop(ctrl: ControllerParams, sim: SimParams, duration: float,
             control_rate: float | None = None, controller: Any = None,
             pushes: tuple[closed_loop.Push, ...] = (), compiled: bool | None = True,
             scratch: bool = False) -> Result:
    """:func:`simulate` without the metrics (``metrics`` empty; :func:`measure` them): the
    command line sends the rows to the plot's process before it computes them."""
    rate, n, compiled = _loop_plan(ctrl, sim, duration, control_rate, compiled)
    if controller is None and compiled and jit.enabled():
        data = closed_loop.run_law(ctrl, sim, n, rate, pushes,
                                   closed_loop.scratch_rows(n + 1) if scratch else None)
    else:
        data = closed_loop.run_objects(ctrl, sim, n, rate, pushes, controller)
    return Result(data, {}, ctrl, sim, rate)


def measure(res: Result) -> Result:
    """``res`` with its metrics (:func:`ssmr_study.metrics.compute_metrics`, and whether the
    progress check fired, where): one compiled pass over the rows when numba is active."""
    ctrl, sim = res.controller, res.sim
    res.metrics = compute_table_metrics(
        res.data, COLUMNS, ctrl.goal, epsilon=ctrl.epsilon, k2=ctrl.k2, gamma=ctrl.gamma,
        a=sim.a, b=sim.b, control_rate=res.rate, failed=FAILED)
    return res


def load_params(paths: list[str], overrides: dict[str, Any] | None = None):
    """(ControllerParams, SimParams) from ROS parameter files, plus overrides keyed
    ``NODE.NAME`` or ``NODE.NAME[i]`` (one element of a list; see :mod:`.runparams`).

    The files are read as the nodes read them: ``/**/ssmr_controller``, ``ssmr_controller``
    and ``/**`` sections (a name in a ``/**`` section that is not ours belongs to the other
    node)."""
    return BaseParams.load(paths).build(overrides)


def run_point(ctrl: ControllerParams, sim: SimParams, duration: float,
              control_rate: float | None = None, out: str | Path | None = None,
              plot: bool = False) -> dict[str, Any]:
    """One run of a sweep: its metrics, and its outputs in ``out`` if given."""
    res = simulate(ctrl, sim, duration, control_rate, scratch=True)
    if out is not None:
        write_outputs(res, Path(out), plot=plot, fmt="csv")
    return res.metrics


def write_outputs(res: Result, out: Path, plot: bool = True, fmt: str = "parquet",
                  plotter: PlotProcess | None = None) -> None:
    """``metrics.json``, the trajectory (:data:`COLUMNS`, one row per control sample) as
    ``trajectory.parquet`` (``fmt``) or ``trajectory.csv``, and ``plot.png``: drawn by
    ``plotter`` (:mod:`ssmr_study.plot_process`) while the others are written, if given,
    else here. A figure not drawn raises :class:`PlotError` once the others are written."""
    out.mkdir(parents=True, exist_ok=True)
    png = out / "plot.png"
    if plot and not (plotter is not None and plotter.submitted):  # else sent already
        from .plotting import prepare_run

        spec = prepare_run(res)
        if plotter is not None:
            plotter.submit(spec, png)
    (out / "metrics.json").write_text(json.dumps(res.metrics, indent=2) + "\n")
    write_trajectory(res.data, out / f"trajectory.{fmt}")
    if not plot:
        return
    if plotter is not None:
        plotter.result()
        return
    from .plotting import draw

    try:
        draw(spec, png)
    except Exception as exc:  # as the plot process says it
        raise PlotError(f"{png}: not drawn: {type(exc).__name__}: {exc}") from exc


def write_trajectory(data: np.ndarray, path: Path) -> Path:
    """The rows as a table of :data:`COLUMNS`: Parquet (pyarrow, float64 as computed) or, for
    a ``.csv`` path, text with 9 significant digits (numpy)."""
    path = Path(path)
    if path.suffix == ".csv":
        np.savetxt(path, data, delimiter=",", header=",".join(COLUMNS), comments="",
                   fmt="%.9g")
        return path
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({c: np.ascontiguousarray(data[:, i]) for i, c in enumerate(COLUMNS)})
    # No dictionary encoding: nearly every value of a float column differs, so the attempt
    # is half of the write's time and leaves a larger file.
    pq.write_table(table, path, compression="snappy", use_dictionary=False)
    return path


def _parse_set(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, value = parse_assignment(item)
        out[str(key)] = value
    return out


#: Columns of the summary printed after a run or a small sweep.
SUMMARY = ("final_position_error", "final_heading_error", "settle_time", "max_abs_vx_omega",
           "icr_outside_fraction", "converged")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["plot"]:
        return plot_main(argv[1:])
    ap = argparse.ArgumentParser(
        prog="ssmr_experiment", description=__doc__.splitlines()[0],
        epilog="ssmr_experiment plot DIR --metric M --x NODE.NAME [--y NODE.NAME]: a metric of"
               " a sweep over one or two swept parameters (ssmr_experiment plot -h)")
    ap.add_argument("--params", nargs="+", required=True, metavar="FILE",
                    help="ROS 2 parameter YAML files (later ones override)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--control-rate", type=float, default=None, metavar="HZ",
                    help="controller sample rate, zero-order hold in between"
                         " (default: the simulator's odom_rate)")
    ap.add_argument("--out", type=Path, default=Path("runs/experiment"), metavar="DIR")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.NAME=VALUE",
                    help="override a parameter, e.g. ssmr_controller.gamma=40 or"
                         " ssmr_controller.psi0[1]=3")
    sw = ap.add_argument_group(
        "sweeps", "A sweep runs the product of its --sweep, --starts and --seeds values as"
        " tasks on Dask and writes one table, DIR/results.parquet (one row per run: the swept"
        " values and every metric); run the same command again to resume it.")
    sw.add_argument("--sweep", action="append", default=[], metavar="NODE.NAME=V1,V2,...",
                    help="sweep a parameter (repeatable: the grid is the product). The values"
                         " are a YAML flow sequence: gamma=4,8 (NAME alone: the controller),"
                         " ssmr_sim.seed=0,1,2, ssmr_sim.initial_pose=[0,1,0],[1,0,0],"
                         " ssmr_controller.psi0[1]=1,2,3")
    sw.add_argument("--seeds", type=int, metavar="N",
                    help="also sweep ssmr_sim.seed over 0..N-1 (noise seeds)")
    sw.add_argument("--starts", type=Path, metavar="FILE",
                    help="also sweep ssmr_sim.initial_pose over the poses in FILE (YAML: a list"
                         " of [X, Y, theta])")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the embedded Dask LocalCluster (default: one"
                            " per core); 0: run in this process, without Dask")
    where.add_argument("--scheduler", metavar="ADDR",
                       help="run on an existing Dask cluster, e.g. tcp://10.0.0.1:8786")
    sw.add_argument("--batch", type=int, metavar="N",
                    help="runs per task (default: up to 128, fewer as the sweep nears its end)")
    sw.add_argument("--format", choices=("parquet", "csv"), default="parquet",
                    help="results table format (parquet)")
    sw.add_argument("--per-run", action="store_true",
                    help="also write each run's metrics.json, trajectory.csv and plot.png in"
                         " DIR/NAME_VALUE... (off in sweeps: they cost more than the run)")
    sw.add_argument("--overwrite", action="store_true",
                    help="replace the table in DIR instead of resuming it")
    sw.add_argument("--flush-interval", type=float, default=2.0, metavar="S",
                    help="rewrite the table at most every S seconds while runs finish (2)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--no-plot", action="store_true", help="no plot.png")
    ap.add_argument("--trajectory", choices=("parquet", "csv"), default="parquet",
                    help="trajectory.parquet (default: float64, written in milliseconds) or"
                         " trajectory.csv (9 significant digits, about 0.7 s per 100 000 rows)")
    ap.add_argument("--foxglove", type=int, default=0, metavar="PORT", help="then play the run"
                    " on a live view (Foxglove WebSocket protocol) on PORT, e.g. 8766")
    ap.add_argument("--playback-speed", type=float, default=1.0, metavar="X",
                    help="with --foxglove: times real time (1)")
    plotter = take()  # the process ssmr_experiment forked to draw the plot, if any
    try:
        args = ap.parse_args(argv)
    except SystemExit:  # -h or a usage error
        if plotter is not None:
            plotter.close()
        raise
    single = not (args.sweep or args.seeds or args.starts)
    if plotter is not None and (args.no_plot or not single):
        plotter.close()
        plotter = None
    if args.duration <= 0 or (args.control_rate is not None and args.control_rate <= 0) or \
            args.playback_speed <= 0 or not 0 <= args.foxglove <= 65535:
        print("ssmr_experiment: --duration, --control-rate and --playback-speed must be > 0,"
              " --foxglove a port", file=sys.stderr)
        if plotter is not None:
            plotter.close()
        return 2
    try:
        overrides = _parse_set(args.set)
        base = BaseParams.load(args.params)
        if single:
            ctrl, sim = base.build(overrides)
            if args.foxglove:  # a port in use: said before the run, not after it
                from ssmr_live.view import check_port
                check_port(args.foxglove)
            res = run_loop(ctrl, sim, args.duration, args.control_rate, compiled=None)
            if plotter is not None:  # drawn while the metrics are computed
                from .plotting import prepare_run

                args.out.mkdir(parents=True, exist_ok=True)
                plotter.submit(prepare_run(res), args.out / "plot.png")
            measure(res)
            try:
                write_outputs(res, args.out, plot=not args.no_plot, fmt=args.trajectory,
                              plotter=plotter)
            except PlotError as exc:  # the other outputs are written
                print(f"ssmr_experiment: {exc}", file=sys.stderr)
                return 1
            _print_run(args.out, res.metrics)
            if args.foxglove:
                from ssmr_live.playback import play
                play(res, args.foxglove, args.playback_speed)
            return 0
        from . import sweep

        axes = [sweep.parse_axis(s) for s in args.sweep]
        if args.starts:
            axes.append(sweep.starts_axis(args.starts))
        if args.seeds is not None:
            axes.append(sweep.seeds_axis(args.seeds))
        plan = sweep.Plan(base, axes, overrides, args.duration, args.control_rate)
        plan.check()
        if args.batch is not None and args.batch < 1:
            raise sweep.SweepError(f"--batch: expected >= 1 (got {args.batch})")
        return _run_sweep(plan, args)
    except (ParameterError, ValueError) as exc:
        print(f"ssmr_experiment: {exc}", file=sys.stderr)
        return 2
    finally:
        if plotter is not None:
            plotter.close()


def _run_sweep(plan, args) -> int:
    """The sweep of ``main``: runs on Dask (or in this process), Ctrl-C/SIGTERM resumable."""
    import signal

    from . import sweep

    def stop(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, stop)
    try:
        print(f"ssmr_experiment: {plan.size()} runs ({' x '.join(str(len(a.values)) for a in plan.axes)}"
              f" of {', '.join(plan.names)}) -> {args.out}/results.{args.format}",
              file=sys.stderr)
        res = sweep.run_sweep(
            plan, args.out, run_point, workers=args.workers, scheduler=args.scheduler,
            batch=args.batch, fmt=args.format, per_run=args.per_run, plot=not args.no_plot,
            progress=not args.no_progress, overwrite=args.overwrite,
            interval=args.flush_interval, log=lambda s: print(f"ssmr_experiment: {s}",
                                                              file=sys.stderr))
    except KeyboardInterrupt:  # before the first run (the cluster starting): nothing lost
        print("ssmr_experiment: interrupted before the runs started", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)
    done = len([r for r in res.rows if r.get("error") is None])
    if res.interrupted:
        print(f"ssmr_experiment: interrupted: {done} of {res.total} runs in {res.path}; run the"
              " same command again to resume", file=sys.stderr)
        return 130
    _print_table(res.rows, plan.names, res.path)
    errors = [r for r in res.rows if r.get("error") is not None]
    for msg in res.failed:
        print(f"ssmr_experiment: {msg}", file=sys.stderr)
    if errors:
        print(f"ssmr_experiment: {len(errors)} runs raised an error (column 'error' of "
              f"{res.path}), e.g. {errors[0]['error']}", file=sys.stderr)
    if res.failed or errors:
        print(f"ssmr_experiment: {done} of {res.total} runs done; run the same command again to"
              " retry the others", file=sys.stderr)
        return 1
    return 0


def _print_run(out: Path, m: dict[str, Any]) -> None:
    from .metrics import fmt

    keys = ("gamma", "final_position_error", "final_heading_error", "position_settle_time",
            "heading_settle_time", "max_abs_vx_omega", "icr_outside_fraction")
    print("run  " + "  ".join(keys))
    print(f"{out}  " + "  ".join(fmt(m[k]) for k in keys))


def _print_table(rows: list[dict[str, Any]], names: list[str], where: Path) -> None:
    from .metrics import fmt

    if len(rows) > 20:
        ok = [r for r in rows if r.get("error") is None]
        conv = sum(1 for r in ok if r.get("converged"))
        st = [r["settle_time"] for r in ok if r.get("settle_time") is not None]
        worst = f", settle_time {min(st):.4g} to {max(st):.4g} s" if st else ""
        print(f"{len(rows)} runs: {conv} converged, {len(ok) - len(st)} never settled{worst};"
              f" table: {where}")
        return
    cols = [*names, *SUMMARY]
    print("  ".join(cols))
    for r in rows:
        print("  ".join(fmt(r.get(c)) if not isinstance(r.get(c), list) else
                        json.dumps(r.get(c)) for c in cols))
    print(f"table: {where}")


def plot_main(argv: list[str]) -> int:
    """``ssmr_experiment plot``: a metric of a sweep table over one or two swept parameters."""
    ap = argparse.ArgumentParser(
        prog="ssmr_experiment plot",
        description="Plot a metric of a sweep over one swept parameter (lines, one per value of"
                    " --by, the others aggregated, with their min-max band) or two (a heat map"
                    " of --x against --y).")
    ap.add_argument("table", type=Path, help="the sweep's DIR, or its results.parquet/.csv")
    ap.add_argument("--metric", default="settle_time", help="a column of the table (settle_time)")
    ap.add_argument("--x", required=True, metavar="NODE.NAME", help="swept parameter on x")
    ap.add_argument("--y", metavar="NODE.NAME", help="second swept parameter: a heat map")
    ap.add_argument("--by", metavar="NODE.NAME", help="one line per value of this parameter")
    ap.add_argument("--agg", choices=("mean", "median", "min", "max"), default="mean",
                    help="how the runs at one x (and y) are combined (mean); a run where the"
                         " metric is undefined (never settled) leaves the point out")
    ap.add_argument("-o", "--output", type=Path, metavar="FILE",
                    help="figure file (default: DIR/plot_METRIC_X[_Y].png)")
    args = ap.parse_args(argv)
    from .sweep_plot import PlotError, plot_table

    try:
        path = plot_table(args.table, args.metric, args.x, args.y, args.by, args.agg,
                          args.output)
    except (PlotError, ParameterError, ValueError) as exc:
        print(f"ssmr_experiment plot: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0
