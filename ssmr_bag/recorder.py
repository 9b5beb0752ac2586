"""ssmr_record: record the topics of a run into a rosbag2 bag (MCAP storage), like ros2 bag record.

The node ``ssmr_record`` subscribes to each topic as soon as it appears in the graph (it keeps
polling), with the type the graph gives and a QoS adapted to the publishers' offers, and writes
the serialized messages untouched (``raw=True``). Log time is the receive time on the node
clock: the wall clock, or with ``--use-sim-time`` (as ``ros2 bag record --use-sim-time``) the
``/clock`` time, so that a simulated run spans its own duration in Foxglove; publish time is
the publisher's DDS source timestamp with ``--executor single`` (Jazzy's EventsExecutor, the
default, gives no message info).
Chunks are written as they fill, and every ``--flush-interval`` s; SIGINT and SIGTERM finalize
the bag, and a hard kill leaves a file that ``ssmr_bag recover`` repairs.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time
from collections import Counter
from datetime import datetime
from pathlib import Path

from ssmr_ros import qos as ros_qos
from ssmr_ros.shutdown import StopRequest

from .mcapfile import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagError, BagWriter, qos_dict

#: The topics of a run (relative names resolve in the node's namespace).
DEFAULT_TOPICS = ("odom", "ground_truth", "cmd_vel", "goal_pose", "controller_state", "markers", "/tf",
                  "/clock", "/diagnostics")
POLL_PERIOD = 0.1  # s between graph polls for topics not yet subscribed
DRAIN_IDLE, DRAIN_LIMIT = 0.1, 2.0  # s: after a stop, take queued messages until this quiet
#: History of each subscription (samples a topic): :func:`ssmr_ros.qos.recorder_sub`.
DEFAULT_QOS_DEPTH = ros_qos.DEEP


def _parse(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        prog="ssmr_record", description=__doc__.splitlines()[0],
        epilog="ROS arguments go after --ros-args, e.g. --ros-args -r __ns:=/robot1 "
               "-p use_sim_time:=true")
    ap.add_argument("-o", "--output", type=Path, metavar="DIR",
                    help="bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS)")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", default=list(DEFAULT_TOPICS),
                    help="topics to record; relative names are in the node namespace "
                         f"(default: {' '.join(DEFAULT_TOPICS)})")
    ap.add_argument("--use-sim-time", action="store_true",
                    help="log times on the /clock (sim) time, as ros2 bag record --use-sim-time"
                         " (= --ros-args -p use_sim_time:=true); messages before the first"
                         " /clock are logged at 0")
    ap.add_argument("--max-duration", type=float, default=0.0, metavar="S",
                    help="stop after this many wall-clock seconds (0: until SIGINT/SIGTERM)")
    ap.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, metavar="BYTES",
                    help=f"MCAP chunk size, uncompressed (default {DEFAULT_CHUNK_SIZE}, as rosbag2)")
    ap.add_argument("--flush-interval", type=float, default=1.0, metavar="S",
                    help="also close the chunk in progress this often, so that a hard kill loses"
                         " at most this much (default 1; 0: only when a chunk is full)")
    ap.add_argument("--compression", choices=sorted(COMPRESSIONS), default="none",
                    help="chunk compression (default none, as rosbag2; zstd needs zstandard)")
    ap.add_argument("--qos-depth", type=int, default=DEFAULT_QOS_DEPTH, metavar="N",
                    help="history depth of each subscription: how many samples a topic may"
                         f" be behind before the oldest are dropped (default {DEFAULT_QOS_DEPTH})")
    ap.add_argument("--executor", choices=("events", "single"), default="events",
                    help="rclpy executor: 'events', the C++ EventsExecutor of"
                         " rclpy.experimental (default; about 3x less CPU per message, but it"
                         " passes no message info, so publish time = receive time), or 'single',"
                         " the SingleThreadedExecutor (publish times and sequence numbers kept;"
                         " lossless to about 1.5 kHz per topic for two topics here)")
    args = ap.parse_args(argv)
    if args.max_duration < 0 or args.flush_interval < 0 or args.qos_depth < 1:
        ap.error("--max-duration and --flush-interval must be >= 0, --qos-depth >= 1")
    return args


class Recorder:
    """The ``ssmr_record`` node and the bag it writes."""

    def __init__(self, node, bag: BagWriter, topics: list[str], qos_depth: int,
                 with_info: bool = True) -> None:
        self.node = node
        self.with_info = with_info
        self.bag = bag
        self.qos_depth = qos_depth
        self.wanted = {node.resolve_topic_name(t): t for t in topics}
        self.subscriptions = {}
        self._warned: set[str] = set()
        self._clock = node.get_clock()
        self._sim_time = bool(node.get_parameter("use_sim_time").value)
        self._poll_timer = None
        self.poll()
        # Wall-clock timers: under use_sim_time the node clock stands still until /clock comes.
        self._poll_timer = node.create_timer(POLL_PERIOD, self.poll, clock=steady_clock())

    def now_ns(self) -> int:
        if self._sim_time:
            return self._clock.now().nanoseconds
        return time.time_ns()  # the ROS clock without sim time is the system clock

    def _request_qos(self, offers: list):
        return ros_qos.recorder_sub(offers, self.qos_depth)

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.node.get_logger().warning(text)

    def poll(self) -> None:
        """Subscribe to every wanted topic that has appeared, with its type from the graph."""
        missing = [t for t in self.wanted if t not in self.subscriptions]
        if not missing:
            if self._poll_timer is not None:
                self._poll_timer.cancel()
            return
        types = dict(self.node.get_topic_names_and_types())
        for name in missing:
            if name not in types:
                continue
            kinds = types[name]
            if len(kinds) > 1:
                self._warn_once(name, f"{name} has several types {kinds}: recording {kinds[0]}")
            infos = self.node.get_publishers_info_by_topic(name)
            if not infos:
                continue  # only subscribers so far: no type offer to adapt to
            self._subscribe(name, kinds[0], infos)

    def _subscribe(self, name: str, msgtype: str, infos: list) -> None:
        try:
            cls = message_class(msgtype)
        except (AttributeError, ImportError, ValueError) as exc:
            self._warn_once(name, f"cannot record {name}: type {msgtype} not installed ({exc})")
            return
        offers = [i.qos_profile for i in infos]
        type_hash = next((str(i.topic_type_hash) for i in infos
                          if i.topic_type_hash.version > 0), "")
        topic = self.bag.add_topic(name, msgtype, offered_qos=[qos_dict(o) for o in offers],
                                   type_hash=type_hash)
        write, now_ns = self.bag.write, self.now_ns
        if self.with_info:
            def callback(data: bytes, info: dict) -> None:
                write(topic, now_ns(), data, info["source_timestamp"] or 0,
                      info["publication_sequence_number"] or 0)
        else:  # the EventsExecutor of Jazzy cannot pass message info: publish time = log time
            def callback(data: bytes) -> None:
                write(topic, now_ns(), data)

        self.subscriptions[name] = self.node.create_subscription(
            cls, name, callback, self._request_qos(offers), raw=True)
        self.node.get_logger().info(f"recording {name} [{msgtype}]")

    def summary(self, elapsed: float) -> str:
        counts = Counter({t.name: t.count for t in self.bag.topics.values()})
        parts = [f"{name} {counts.get(name, 0)}" for name in self.wanted]
        return (f"ssmr_record: {self.bag.path}: {self.bag.message_count} messages in "
                f"{elapsed:.1f} s: " + ", ".join(parts))


def steady_clock():
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def message_class(msgtype: str):
    """The Python class of ``pkg/msg/Type`` (what rosidl_runtime_py's get_message does)."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def drain(executor, bag: BagWriter, idle: float = DRAIN_IDLE, limit: float = DRAIN_LIMIT) -> None:
    """Take what the readers already hold before the bag is closed.

    The nodes of a run are often stopped by the same signal (the end of a launch, Ctrl-C
    in a terminal): their last messages are in our readers' queues, not yet written. Spin
    until nothing new came for ``idle`` s, for at most ``limit`` s (a second signal stops
    it at once).
    """
    end = time.monotonic() + limit
    count, quiet = bag.message_count, time.monotonic()
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        now = time.monotonic()
        if bag.message_count != count:
            count, quiet = bag.message_count, now
        elif now - quiet >= idle:
            return


def default_output() -> Path:
    return Path(datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ["ssmr_record", *argv])
    # Our own handlers, first thing: the bag is finalized on the way out, whatever stopped us.
    stop = StopRequest().install()
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    args = _parse(remove_ros_args(argv)[1:])
    try:
        bag = BagWriter(args.output or default_output(), chunk_size=args.chunk_size,
                        compression=args.compression, library="ssmr_record",
                        custom_data={"recorder": "ssmr_record"})
    except (BagError, OSError) as exc:
        print(f"ssmr_record: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - bad --ros-args and the like
        print(f"ssmr_record: cannot start ROS: {exc}", file=sys.stderr)
        bag.close()
        return 2
    t0 = time.monotonic()
    rec = None
    executor = None
    try:
        from rclpy.parameter import Parameter

        overrides = [Parameter("use_sim_time", value=True)] if args.use_sim_time else []
        node = rclpy.create_node("ssmr_record", parameter_overrides=overrides)
        sim_time = bool(node.get_parameter("use_sim_time").value)
        bag.custom_data.update({
            "node": node.get_fully_qualified_name(),
            "use_sim_time": str(sim_time).lower(),
            "log_time": ("receive time on the node clock: /clock (sim) time" if sim_time
                         else "receive time on the node clock: system time"),
            "publish_time": ("DDS source timestamp" if args.executor == "single"
                             else "receive time (EventsExecutor: no message info)"),
            "executor": args.executor,
        })
        rec = Recorder(node, bag, args.topics, args.qos_depth,
                       with_info=args.executor != "events")
        if args.flush_interval > 0:
            node.create_timer(args.flush_interval, bag.flush, clock=steady_clock())
        if args.executor == "events":
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while not stop:
            if args.max_duration and time.monotonic() - t0 >= args.max_duration:
                break
            executor.spin_once(timeout_sec=0.05)
        drain(executor, bag)
    except KeyboardInterrupt:
        pass
    finally:
        # Ignore further signals while the bag is finalized.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        elapsed = time.monotonic() - t0
        try:
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001 - we are leaving anyway
            pass
        bag.close()
        if rec is not None:
            print(rec.summary(elapsed), flush=True)
        if rclpy.ok():
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
