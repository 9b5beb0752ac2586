"""ssmr_bag: inspect, evaluate, plot, export and recover rosbag2 bags of a run.

Any rosbag2 bag (MCAP or sqlite3; ours from ``ssmr_record`` or one from ``ros2 bag record``)
is read with rosbags' AnyReader. ``report`` computes the metrics of
:func:`ssmr_study.metrics.compute_metrics` from the odometry and the commands in the bag,
``plot`` draws the four-panel figure of :func:`ssmr_study.plotting.plot_runs`.
Times are the run's own (the odometry header stamps, sim time in a simulated run), in s
from the first odometry message; ``--stamps receive`` takes the bag's log (receive) times.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .mcapfile import BagError, recover, salvage

ODOM = "nav_msgs/msg/Odometry"
TWISTS = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STATE = "std_msgs/msg/Float64MultiArray"
MCAP_MAGIC = b"\x89MCAP0\r\n"
STORAGE_IDS = {".mcap": "mcap", ".db3": "sqlite3"}


class CliError(ValueError):
    """Bad input: printed as one line on stderr, exit code 1."""


# --- opening ----------------------------------------------------------------------------------

def _storage_files(path: Path) -> list[Path]:
    if path.is_dir():
        return sorted([*path.glob("*.mcap"), *path.glob("*.db3")])
    return [path]


def _truncated(files: list[Path]) -> Path | None:
    """The first MCAP file that does not end with the MCAP magic (cut short, never finished)."""
    for f in files:
        if f.suffix != ".mcap":
            continue
        try:
            with open(f, "rb") as fh:
                if fh.read(8) != MCAP_MAGIC:
                    continue
                fh.seek(0, 2)
                if fh.tell() < 16:
                    return f
                fh.seek(-8, 2)
                if fh.read(8) != MCAP_MAGIC:
                    return f
        except OSError:
            continue
    return None


def _hint(path: Path) -> str:
    return f"`ssmr_bag recover {path}` salvages its complete chunks"


@contextmanager
def open_bag(path: str | Path):
    """An opened rosbags AnyReader on ``path`` (a bag directory, an .mcap or a .db3 file)."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if not path.exists():
        raise CliError(f"{path}: no such file or directory")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        if list(path.glob("*.mcap")):
            raise CliError(f"{path}: no metadata.yaml, the bag was not finalized (recorder "
                           f"killed?); {_hint(path)}")
        raise CliError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    if path.is_file() and path.suffix not in (".mcap", ".db3"):
        raise CliError(f"{path}: not a rosbag2 bag (expected a directory, .mcap or .db3)")
    if bad := _truncated(_storage_files(path)):
        raise CliError(f"{bad}: truncated, the MCAP file has no footer (recorder killed or copy "
                       f"cut short?); {_hint(path)}")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except (AnyReaderError, ReaderError, FileNotFoundError, OSError, KeyError, ValueError,
            TypeError) as exc:
        text = " ".join(str(a) for a in exc.args) or type(exc).__name__
        raise CliError(f"{path}: cannot read the bag: {text}") from None
    except Exception as exc:  # noqa: BLE001 - e.g. a sqlite3 file that is no database
        raise CliError(f"{path}: cannot read the bag: {type(exc).__name__}: {exc}") from None
    try:
        yield reader
    finally:
        reader.close()


def _messages(reader, connections):
    """(connection, log time ns, message) for ``connections``, with read errors as CliError."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError

    try:
        for conn, t, raw in reader.messages(connections=connections):
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except (AnyReaderError, ReaderError, ValueError, KeyError, IndexError) as exc:
        raise CliError(f"{reader.paths[0]}: cannot read a message: {exc}") from None


def _timestamps(reader) -> dict[str, list[int]]:
    """Log times per topic (no deserialization)."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError

    out: dict[str, list[int]] = defaultdict(list)
    try:
        for conn, t, _ in reader.messages():
            out[conn.topic].append(t)
    except (AnyReaderError, ReaderError, ValueError) as exc:
        raise CliError(f"{reader.paths[0]}: cannot read the bag: {exc}") from None
    return out


# --- run data ---------------------------------------------------------------------------------

def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _rate(ts: list[int] | np.ndarray) -> float | None:
    if len(ts) < 2 or ts[-1] == ts[0]:
        return None
    return (len(ts) - 1) / ((ts[-1] - ts[0]) * 1e-9)


@dataclass
class BagRun:
    """The arrays of a run in a bag, and what else the bag says about it."""

    run: Any  # metrics.RunData
    goal: tuple[float, float, float] | None  # last goal_pose, if any
    control_rate: float | None
    topics: dict[str, str | None]  # role -> topic used


def _select(reader, types: tuple[str, ...], name: str, ns: str | None, explicit: str | None,
            any_name: bool = True):
    """Connections of the topic for one role: ``explicit``, else ``ns + name``, else the one
    topic of these types named ``.../name`` (or, if ``any_name``, the only topic of these
    types)."""
    if explicit:
        want = explicit if explicit.startswith("/") else "/" + explicit
        found = [c for c in reader.connections if c.topic == want]
        if not found:
            raise CliError(f"{reader.paths[0]}: no topic {want} (topics: "
                           f"{', '.join(sorted({c.topic for c in reader.connections}))})")
        if found[0].msgtype not in types:
            raise CliError(f"{want} is {found[0].msgtype}, expected {' or '.join(types)}")
        return found
    conns = [c for c in reader.connections if c.msgtype in types]
    if ns is not None:
        return [c for c in conns if c.topic == ns + name]
    named = [c for c in conns if c.topic.rsplit("/", 1)[-1] == name]
    pool = named or (conns if any_name else [])
    topics = sorted({c.topic for c in pool})
    if len(topics) > 1:
        raise CliError(f"{reader.paths[0]}: several topics for {name} ({', '.join(topics)}): "
                       f"choose one with --{'odom' if name == 'odom' else 'cmd'}")
    return pool


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def load_run(reader, odom_topic: str | None = None, cmd_topic: str | None = None,
             stamps: str = "header") -> BagRun:
    """Odometry, commands, last goal and tau_s of the run in ``reader``.

    The commands, goal and controller state are looked for beside the odometry topic
    (``/robot1/odom`` -> ``/robot1/cmd_vel``, ...). ``stamps``: ``header`` (the default)
    takes the odometry's header stamps, and for each command its TwistStamped stamp or, for
    a Twist, the stamp of the last odometry received before it: the run's own clock, right
    whatever the recorder's clock was; ``receive`` takes the log (receive) times.
    """
    from ssmr_study.metrics import RunData

    if stamps not in ("receive", "header"):
        raise CliError(f"stamps must be 'receive' or 'header' (got {stamps!r})")
    path = reader.paths[0]
    odom = _select(reader, (ODOM,), "odom", None, odom_topic)
    if not odom:
        raise CliError(f"{path}: no odometry ({ODOM}) in the bag")
    odom_name = odom[0].topic
    ns = odom_name[: -len("odom")] if odom_name.endswith("/odom") else None
    cmd = _select(reader, TWISTS, "cmd_vel", ns, cmd_topic)
    goal = _select(reader, (POSE_STAMPED,), "goal_pose", ns, None, any_name=False)
    state = _select(reader, (STATE,), "controller_state", ns, None, any_name=False)
    role = {}
    for conns, name in ((odom, "odom"), (cmd, "cmd"), (goal, "goal"), (state, "state")):
        for c in conns:
            role[c.id] = name
    od: list[tuple] = []
    cm: list[tuple] = []
    last_goal = None
    tau_s = None
    header = stamps == "header"
    last_odom_stamp = None
    for conn, t, msg in _messages(reader, [c for c in reader.connections if c.id in role]):
        r = role[conn.id]
        if r == "odom":
            p, tw = msg.pose.pose, msg.twist.twist
            if header:
                t = last_odom_stamp = _stamp_ns(msg.header.stamp)
            od.append((t, p.position.x, p.position.y, yaw(p.orientation), tw.linear.x,
                       tw.linear.y, tw.angular.z))
        elif r == "cmd":
            is_stamped = conn.msgtype.endswith("TwistStamped")
            tw = msg.twist if is_stamped else msg
            if header:
                if is_stamped:
                    t = _stamp_ns(msg.header.stamp)
                elif last_odom_stamp is None:
                    continue  # a command before any odometry: no time to give it
                else:
                    t = last_odom_stamp
            cm.append((t, tw.linear.x, tw.angular.z))
        elif r == "goal":
            p = msg.pose
            last_goal = (float(p.position.x), float(p.position.y), yaw(p.orientation))
        elif r == "state" and msg.layout.dim:
            names = [s.strip() for s in msg.layout.dim[0].label.split(",")]
            if "tau_s" in names and names.index("tau_s") < len(msg.data):
                tau_s = float(msg.data[names.index("tau_s")])
    if not od:
        raise CliError(f"{path}: no odometry messages on {odom_name}")
    if header:
        od.sort(key=lambda row: row[0])
        cm.sort(key=lambda row: row[0])
    # Times stay integer ns until the start is subtracted (float64 epoch ns are 256 ns coarse).
    t0 = od[0][0]
    o = np.array([(t - t0, *v) for t, *v in od], dtype=float)
    c = np.array([(t - t0, *v) for t, *v in cm], dtype=float).reshape(-1, 3)
    run = RunData(t=o[:, 0] * 1e-9, X=o[:, 1], Y=o[:, 2], theta=o[:, 3], v_x=o[:, 4],
                  v_y=o[:, 5], omega=o[:, 6], cmd_t=c[:, 0] * 1e-9, cmd_v_x=c[:, 1],
                  cmd_omega=c[:, 2], tau_s=tau_s)
    rate = _rate([t for t, *_ in cm]) if cm else None
    used = {"odom": odom_name, "cmd": cmd[0].topic if cmd else None,
            "goal_pose": goal[0].topic if goal else None,
            "controller_state": state[0].topic if state else None}
    return BagRun(run, last_goal, rate, used)


def _params(paths: list[str] | None):
    from ssmr_common.params import ParameterError
    from ssmr_control.params import ControllerParams
    from ssmr_sim.params import SimParams

    if not paths:
        return ControllerParams(), SimParams()
    from ssmr_study.experiment import load_params

    try:
        return load_params(paths)
    except (ParameterError, ValueError) as exc:
        raise CliError(str(exc)) from None


def _goal(br: BagRun, goal_arg, ctrl) -> tuple[tuple[float, float, float], str]:
    if br.goal is not None:
        return br.goal, f"last message on {br.topics['goal_pose']}"
    if goal_arg is not None:
        return tuple(goal_arg), "--goal"
    return tuple(ctrl.goal), "controller goal (--params, else the default)"


# --- commands ---------------------------------------------------------------------------------

def cmd_info(args) -> int:
    with open_bag(args.bag) as reader:
        stamps = _timestamps(reader)
        storage = sorted({STORAGE_IDS.get(f.suffix, f.suffix)
                          for f in _storage_files(Path(args.bag))})
        size = sum(f.stat().st_size for f in _storage_files(Path(args.bag)))
        start = min((v[0] for v in stamps.values() if v), default=None)
        end = max((v[-1] for v in stamps.values() if v), default=None)
        topics = []
        for topic in sorted({c.topic for c in reader.connections}):
            types = sorted({c.msgtype for c in reader.connections if c.topic == topic})
            ts = sorted(stamps.get(topic, []))
            topics.append({"topic": topic, "type": ", ".join(types), "count": len(ts),
                           "rate": _rate(ts)})
        info = {
            "bag": str(args.bag), "storage": ", ".join(storage), "size_bytes": size,
            "ros_distro": reader.readers[0].ros_distro if hasattr(reader.readers[0], "ros_distro")
            else None,
            "messages": sum(t["count"] for t in topics),
            "start_ns": start, "end_ns": end,
            "duration": (end - start) * 1e-9 if start is not None else 0.0,
            "topics": topics,
        }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"bag:       {info['bag']} ({info['storage']}, {size / 1048576:.2f} MiB)")
    print(f"messages:  {info['messages']}")
    print(f"duration:  {info['duration']:.3f} s" + (f" (from {start} ns)" if start else ""))
    w = max([5, *(len(t["topic"]) for t in topics)])
    wt = max([4, *(len(t["type"]) for t in topics)])
    print(f"{'topic':<{w}}  {'type':<{wt}}  {'count':>8}  {'rate (Hz)':>10}")
    for t in topics:
        rate = f"{t['rate']:.1f}" if t["rate"] else "-"
        print(f"{t['topic']:<{w}}  {t['type']:<{wt}}  {t['count']:>8}  {rate:>10}")
    return 0


#: Figures of the report that come from the commands, the controller's state, the
#: parameters; every other one comes from the pose topic (odometry, or the ground truth).
CMD_FIGURES = ("rest_mean_abs_vx", "rest_mean_abs_omega", "max_abs_vx_omega", "max_abs_vx",
               "max_abs_omega", "control_rate")
STATE_FIGURES = ("final_scaled_time",)
PARAM_FIGURES = ("gamma", "position_bound")
TRUTH = "ground_truth"  # the simulator's true state, beside odom


def _figure_topics(metrics: dict, pose: str, topics: dict) -> dict[str, str | None]:
    """Metric -> the topic (or 'parameters') it was computed from."""
    def source(k: str):
        if k in CMD_FIGURES:
            return topics["cmd"]
        if k in STATE_FIGURES:
            return topics["controller_state"]
        if k in PARAM_FIGURES:
            return "parameters"
        return pose
    return {k: source(k) for k in metrics}


def report(bag: str | Path, goal=None, params: list[str] | None = None,
           odom: str | None = None, cmd: str | None = None,
           stamps: str = "header") -> dict[str, Any]:
    """The report of one bag (what ``ssmr_bag report --json`` prints). Raises CliError.

    Where the bag has ``ground_truth`` beside the odometry (the simulator's true state),
    ``metrics`` judge the run on it (the path, the errors, the settle times of the robot
    itself, not of its noisy estimate) and ``odometry_metrics`` keep the same figures from
    the odometry; ``figure_topics`` says which topic each figure of ``metrics`` comes from.
    """
    from ssmr_study.metrics import compute_metrics

    ctrl, sim = _params(params)
    with open_bag(bag) as reader:
        br = load_run(reader, odom, cmd, stamps)
        odom_topic = br.topics["odom"]
        truth_topic = odom_topic[: -len("odom")] + TRUTH if odom_topic.endswith("/odom") else None
        has_truth = truth_topic is not None and any(
            c.topic == truth_topic and c.msgtype == ODOM for c in reader.connections)
        tr = load_run(reader, truth_topic, cmd, stamps) if has_truth else None
    g, source = _goal(br, goal, ctrl)

    def metrics(run):
        return compute_metrics(run, g, epsilon=ctrl.epsilon, k2=ctrl.k2, gamma=ctrl.gamma,
                               a=sim.a, b=sim.b, control_rate=br.control_rate)
    m_odom = metrics(br.run)
    m = metrics(tr.run) if tr is not None else m_odom
    pose = truth_topic if tr is not None else odom_topic
    out = {"bag": str(bag), "stamps": stamps, "topics": br.topics, "goal": list(g),
           "goal_source": source,
           "epsilon": list(ctrl.epsilon), "k2": ctrl.k2, "a": sim.a, "b": sim.b,
           "commands": int(len(br.run.cmd_t)), "metrics": m,
           "ground_truth": truth_topic if tr is not None else None,
           "metrics_from": pose, "figure_topics": _figure_topics(m, pose, br.topics)}
    if tr is not None:
        out["odometry_metrics"] = m_odom
    return out


def cmd_report(args) -> int:
    from ssmr_study.metrics import converged, fmt

    rep = report(args.bag, args.goal, args.params, args.odom, args.cmd, args.stamps)
    if rep["topics"]["cmd"] is None:
        print(f"ssmr_bag: warning: {args.bag}: no commands (Twist/TwistStamped cmd_vel): "
              "command metrics undefined", file=sys.stderr)
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    m = rep["metrics"]
    odo = rep.get("odometry_metrics")
    print(f"bag:   {rep['bag']} (times: {rep['stamps']} stamps)")
    print("topics: " + ", ".join(f"{k} {v}" for k, v in rep["topics"].items() if v)
          + (f", ground truth {rep['ground_truth']}" if rep["ground_truth"] else ""))
    print(f"goal:  ({', '.join(f'{x:g}' for x in rep['goal'])}) from {rep['goal_source']}")
    if odo is not None:
        print(f"judged on the ground truth ({rep['ground_truth']}); the odometry's figures"
              f" beside them ({rep['topics']['odom']})")
    w = max(len(k) for k in m)
    head = f"  {'':<{w}}  {'value':>10}"
    if odo is not None:
        head += f"  {'odometry':>10}"
    print(head + "  from")
    for k, v in m.items():
        line = f"  {k:<{w}}  {fmt(v):>10}"
        if odo is not None:
            line += f"  {fmt(odo[k]):>10}"
        print(line + f"  {rep['figure_topics'][k] or '-'}")
    print(f"  {'converged':<{w}}  {str(converged(m, rep['epsilon'][0])):>10}"
          + (f"  {str(converged(odo, rep['epsilon'][0])):>10}" if odo is not None else "")
          + f"  {rep['metrics_from']}")
    return 0


def cmd_plot(args) -> int:
    from ssmr_study.plotting import PlotSetup, plot_runs

    out = Path(args.output)
    if out.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise CliError(f"{out}: the figure must be .png, .svg or .pdf")
    ctrl, sim = _params(args.params)
    runs = []
    goal = None
    for bag in args.bags:
        with open_bag(bag) as reader:
            br = load_run(reader, args.odom, args.cmd, args.stamps)
        g, _ = _goal(br, args.goal, ctrl)
        goal = goal or g
        runs.append((Path(bag).name, br.run))
    if len({n for n, _ in runs}) < len(runs):  # same names in different folders
        runs = [(str(bag), r) for bag, (_, r) in zip(args.bags, runs)]
    setup = PlotSetup(goal, sim.a, sim.b, ctrl.gamma, ctrl.epsilon, ctrl.k2)
    title = args.title or (f"{Path(args.bags[0]).name}" if len(runs) == 1
                           else f"{len(runs)} runs: " + ", ".join(n for n, _ in runs))
    try:
        plot_runs(runs, setup, out, title=title)
    except OSError as exc:
        raise CliError(f"{out}: cannot write the figure: {exc.strerror}") from None
    print(f"ssmr_bag: wrote {out}")
    return 0


def flatten(msg: Any, prefix: str = "") -> dict[str, Any]:
    """One column per field, dotted (``pose.pose.position.x``), arrays with ``[i]``."""
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(msg):
        for f in dataclasses.fields(msg):
            if f.name == "__msgtype__":
                continue
            out.update(flatten(getattr(msg, f.name), f"{prefix}.{f.name}" if prefix else f.name))
    elif isinstance(msg, (list, tuple, np.ndarray)):
        for i, v in enumerate(msg):
            out.update(flatten(v, f"{prefix}[{i}]"))
    elif isinstance(msg, (np.generic,)):
        out[prefix] = msg.item()
    else:
        out[prefix] = msg
    return out


def _time_text(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def cmd_export(args) -> int:
    out_dir = Path(args.output)
    with open_bag(args.bag) as reader:
        available = {c.topic for c in reader.connections}
        wanted = []
        for t in args.topics:
            name = t if t.startswith("/") else "/" + t
            if name not in available:
                raise CliError(f"{args.bag}: no topic {name} (topics: "
                               f"{', '.join(sorted(available))})")
            wanted.append(name)
        rows: dict[str, list[dict[str, Any]]] = {t: [] for t in wanted}
        conns = [c for c in reader.connections if c.topic in rows]
        for conn, t, msg in _messages(reader, conns):
            row = {"receive_time": _time_text(t)}
            row.update(flatten(msg))
            rows[conn.topic].append(row)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for topic, items in rows.items():
            columns: dict[str, None] = {"receive_time": None}
            for r in items:
                columns.update(dict.fromkeys(r))
            path = out_dir / (topic.strip("/").replace("/", "_") + ".csv")
            with open(path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(columns), restval="")
                w.writeheader()
                w.writerows(items)
            print(f"ssmr_bag: {path}: {len(items)} rows, {len(columns)} columns")
    except OSError as exc:
        raise CliError(f"{out_dir}: cannot write: {exc.strerror}") from None
    return 0


def cmd_recover(args) -> int:
    src = Path(args.bag)
    if not src.exists():
        raise CliError(f"{src}: no such file or directory")
    files = sorted(src.glob("*.mcap")) if src.is_dir() else [src]
    if not files or any(f.suffix != ".mcap" for f in files):
        raise CliError(f"{src}: no MCAP file to recover (recover handles MCAP bags)")
    with open(files[0], "rb") as fh:
        if fh.read(8) != MCAP_MAGIC:
            raise CliError(f"{files[0]}: not an MCAP file")
    if len(files) > 1:
        raise CliError(f"{src}: {len(files)} MCAP files; recover one at a time: "
                       + " ".join(str(f) for f in files))
    out = Path(args.output) if args.output else src.with_name(src.stem + "_recovered")
    if out.exists():
        raise CliError(f"{out} exists already, not overwriting (choose another with -o)")
    found = salvage(files[0])
    if not found.messages:
        raise CliError(f"{files[0]}: no complete chunk, nothing to recover"
                       + (f" ({found.stopped})" if found.stopped else ""))
    writer, found = recover(files[0], out)
    counts = ", ".join(f"{t.name} {t.count}" for t in writer.topics.values())
    end = f"file cut short ({found.stopped})" if found.stopped else "file was complete"
    if found.damaged:
        end += f"; {found.damaged} damaged chunk(s) left out"
    if found.untyped:
        end += f"; {found.untyped} topic(s) left out, their type was in a lost chunk"
    print(f"ssmr_bag: {out}: recovered {writer.message_count} messages ({counts}); {end}")
    return 0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ssmr_bag", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def topics_opts(p):
        p.add_argument("--odom", metavar="TOPIC", help="odometry topic (default: the one "
                       "named .../odom)")
        p.add_argument("--cmd", metavar="TOPIC", help="command topic (default: cmd_vel beside "
                       "the odometry)")
        p.add_argument("--stamps", choices=("receive", "header"), default="header",
                       help="time axis: the odometry header stamps, the run's own clock (default;"
                       " a Twist command takes the stamp of the odometry before it), or the"
                       " receive (log) times")

    def params_opts(p):
        p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "THETA"),
                       help="goal when the bag has no goal_pose")
        p.add_argument("--params", nargs="+", metavar="FILE",
                       help="ROS parameter YAML files (ssmr_controller, ssmr_sim sections)")

    p = sub.add_parser("info", help="topics, types, counts, duration, rates")
    p.add_argument("bag")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("report", help="metrics of the run (compute_metrics)")
    p.add_argument("bag")
    params_opts(p)
    topics_opts(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("plot", help="four-panel figure; several bags overlaid")
    p.add_argument("bags", nargs="+", metavar="BAG")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help=".png, .svg or .pdf")
    p.add_argument("--title")
    params_opts(p)
    topics_opts(p)
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("export", help="topics to CSV, one column per field")
    p.add_argument("bag")
    p.add_argument("--topics", nargs="+", required=True, metavar="TOPIC")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("recover", help="salvage the complete chunks of a bag whose recorder "
                       "was killed into a new, finalized bag")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-o", "--output", metavar="DIR", help="new bag (default: BAG_recovered)")
    p.set_defaults(func=cmd_recover)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (CliError, BagError) as exc:
        print(f"ssmr_bag: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # stdout closed early (| head)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 1
    except Exception as exc:  # noqa: BLE001 - one line, never a traceback
        print(f"ssmr_bag: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
