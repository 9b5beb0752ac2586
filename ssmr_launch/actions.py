"""The actions of the launch files (``launch/*.launch.py``): one robot's nodes, and when to end.

One robot is ``ssmr_controller``, ``ssmr_sim`` and, with ``record``, ``ssmr_record``, in
one namespace, from one parameter file. The order is that of ``ssmr_demo``: with a
recorder, the simulator starts once the recorder has subscribed to the controller's
``cmd_vel`` and ``controller_state`` (it says so on its output), and then waits for two
readers of ``odom`` (``wait_subscribers``: controller and recorder) and for the recorder node
itself (``wait_recorder``: its subscriptions in the graph, matched), so the bag has the run
from the first message even with a viewer subscribed first; when the simulator ends
(``duration``) the launch shuts down, which stops the others with SIGINT (the recorder
finalizes its bag).

Imported by the launch files only: ``launch`` and ``launch_ros`` come with ROS (they are
not the PyPI projects of those names), so they are imported inside the functions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

PACKAGE = "ssmr_stabilizer"
RECORDER_READY = ("cmd_vel", "controller_state")  # topics the recorder must have first
RECORDER_WAIT = 30.0  # s: start the simulator anyway after this long (and say why)
LOCKSTEP_ODOM_TIMEOUT = 10.0  # s (wall): a recorder may hold a lock-step run back


def truthy(text: str, name: str = "argument") -> bool:
    t = text.strip().lower()
    if t in ("true", "1", "yes", "on"):
        return True
    if t in ("false", "0", "no", "off", ""):
        return False
    raise ValueError(f"{name}: expected true or false, got {text!r}")


def config_path(value: str) -> str:
    """A parameter file: a path, or the name of one in the package's ``share/.../config``."""
    if os.path.sep in value or Path(value).is_file():
        path = Path(value).expanduser()
    else:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory(PACKAGE)) / "config" / value
    if not path.is_file():
        raise FileNotFoundError(f"config: no parameter file {path}")
    return str(path)


def number_list(text: str, n: int, name: str) -> list[float] | None:
    """``'[1.0, 2.0, 0.5]'`` or ``'1 2 0.5'`` as n floats; empty: None (from the config)."""
    t = text.strip().strip("[]").replace(",", " ")
    if not t:
        return None
    values = [float(v) for v in t.split()]
    if len(values) != n:
        raise ValueError(f"{name}: expected {n} numbers, got {text!r}")
    return values


@dataclass
class Robot:
    """The launch arguments of one robot, as values."""

    namespace: str = ""
    config: str = "minitracker.yaml"
    lockstep: bool = False
    duration: float = 0.0
    record: str = ""
    use_sim_time: bool = False
    initial_pose: list[float] | None = None
    goal: list[float] | None = None
    base_frame: str = ""
    publish_clock: bool | None = None  # None: the simulator's own default
    managed: bool = False  # the controller as a lifecycle node
    autostart: bool = False  # managed: configure and activate it at once (Nav2's autostart)
    foxglove: int = 0  # the simulator's live view on this port (foxglove_port), 0 = off

    @property
    def ns(self) -> str:
        return self.namespace.strip("/")


class _StartWhenReady:
    """Start ``action`` when the recorder's output has named each of ``topics`` (once)."""

    def __init__(self, action, topics: list[str]) -> None:
        self.action = action
        self.waiting = set(topics)
        self.started = False

    def on_output(self, event):
        text = event.text.decode(errors="replace")
        for topic in list(self.waiting):
            if f"recording {topic} [" in text:
                self.waiting.discard(topic)
        return self.start() if not self.waiting else None

    def start(self, reason: str | None = None):
        if self.started:
            return None
        self.started = True
        from launch.actions import LogInfo

        out = [self.action]
        if reason:
            out.insert(0, LogInfo(msg=reason))
        return out


def robot_actions(robot: Robot) -> tuple[list, object]:
    """The actions that start one robot, and its simulator's action (for OnProcessExit)."""
    from launch.actions import RegisterEventHandler, TimerAction
    from launch.event_handlers import OnProcessIO
    from launch_ros.actions import Node

    config = config_path(robot.config)
    ns = robot.ns
    sim_time = {"use_sim_time": robot.use_sim_time}
    ctrl_params: dict = {"lockstep": robot.lockstep, **sim_time}
    sim_params: dict = {"lockstep": robot.lockstep, "duration": robot.duration,
                        # readers of odom: the controller (unless it waits to be managed),
                        # and the recorder
                        "wait_subscribers": (0 if robot.managed and not robot.autostart else 1)
                        + (1 if robot.record else 0)}
    if robot.record:  # the recorder itself, not any reader (a viewer) of odom
        sim_params["wait_recorder"] = "ssmr_record"
    if robot.lockstep:
        ctrl_params["odom_timeout"] = LOCKSTEP_ODOM_TIMEOUT
    if robot.goal is not None:
        ctrl_params["goal"] = robot.goal
    if robot.initial_pose is not None:
        sim_params["initial_pose"] = robot.initial_pose
    if robot.base_frame:
        ctrl_params["base_frame"] = sim_params["base_frame"] = robot.base_frame
    if robot.publish_clock is not None:
        sim_params["publish_clock"] = robot.publish_clock
    if robot.foxglove:
        sim_params["foxglove_port"] = robot.foxglove
    env = {"PYTHONUNBUFFERED": "1"}  # the nodes' own lines appear as they are printed
    managing: list = []
    if robot.managed:
        ctrl_params["managed"] = True
        ctrl, managing = _managed_controller(ns, [config, ctrl_params], env, robot.autostart)
    else:
        ctrl = Node(package=PACKAGE, executable="ssmr_controller", namespace=ns,
                    parameters=[config, ctrl_params], output="screen", additional_env=env)
    sim = Node(package=PACKAGE, executable="ssmr_sim", namespace=ns,
               parameters=[config, sim_params], output="screen", additional_env=env)
    if not robot.record:
        return [*managing, ctrl, sim], sim
    # The bag on sim time when the run has its own clock (lock-step, or use_sim_time).
    clocked = (robot.lockstep or robot.use_sim_time) and robot.publish_clock is not False
    rec = Node(package=PACKAGE, executable="ssmr_record", namespace=ns,
               arguments=["-o", robot.record, *(["--use-sim-time"] if clocked else [])],
               output="screen", additional_env=env)
    prefix = f"/{ns}/" if ns else "/"
    gate = _StartWhenReady(sim, [prefix + t for t in RECORDER_READY])
    return [
        RegisterEventHandler(OnProcessIO(target_action=rec, on_stdout=gate.on_output,
                                         on_stderr=gate.on_output)),
        rec, *managing, ctrl,
        TimerAction(period=RECORDER_WAIT, actions=[_start_later(gate)]),
    ], sim


def _managed_controller(ns: str, parameters: list, env: dict, autostart: bool):
    """The controller as a launch_ros LifecycleNode and, with ``autostart``, the events that
    configure it once its process runs and activate it once it is inactive (as Nav2's
    lifecycle manager does with ``autostart``)."""
    import lifecycle_msgs.msg
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessStart
    from launch.events import matches_action
    from launch_ros.actions import LifecycleNode
    from launch_ros.event_handlers import OnStateTransition
    from launch_ros.events.lifecycle import ChangeState

    ctrl = LifecycleNode(package=PACKAGE, executable="ssmr_controller", name="ssmr_controller",
                         namespace=ns, parameters=parameters, output="screen",
                         additional_env=env)
    if not autostart:
        return ctrl, []
    T = lifecycle_msgs.msg.Transition

    def change(transition: int):
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(ctrl),
                                           transition_id=transition))

    return ctrl, [
        RegisterEventHandler(OnProcessStart(target_action=ctrl,
                                            on_start=[change(T.TRANSITION_CONFIGURE)])),
        RegisterEventHandler(OnStateTransition(target_lifecycle_node=ctrl, goal_state="inactive",
                                               start_state="configuring",
                                               entities=[change(T.TRANSITION_ACTIVATE)])),
    ]


def _start_later(gate: _StartWhenReady):
    """An action that starts the gated simulator if the recorder never said it was ready."""
    from launch.actions import OpaqueFunction

    return OpaqueFunction(function=lambda _context: gate.start(
        f"the recorder did not subscribe to {', '.join(sorted(gate.waiting))} within"
        f" {RECORDER_WAIT:g} s: starting the simulator anyway"))


def port(text: str, name: str = "foxglove") -> int:
    """A TCP port from a launch argument: 0 (off) to 65535."""
    value = int(text.strip() or "0")
    if not 0 <= value <= 65535:
        raise ValueError(f"{name}: a port is 0 (off) to 65535, got {text!r}")
    return value


def rviz_actions(config: str = "stabilize.rviz") -> list:
    """rviz2 with the package's ``rviz/<config>`` where rviz2 is installed; else one line."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    from launch.actions import LogInfo
    from launch_ros.actions import Node

    try:
        get_package_share_directory("rviz2")
    except PackageNotFoundError:
        return [LogInfo(msg="rviz:=true: rviz2 is not installed here (it comes with ROS"
                        " desktop: apt install ros-jazzy-rviz2); going on without it")]
    path = Path(get_package_share_directory(PACKAGE)) / "rviz" / config
    return [Node(package="rviz2", executable="rviz2", arguments=["-d", str(path)],
                 output="screen")]


def shutdown_when_all_exit(sims: list) -> list:
    """Event handlers: when every simulator of ``sims`` has ended, shut the launch down."""
    from launch.actions import RegisterEventHandler, Shutdown
    from launch.event_handlers import OnProcessExit

    left = set(range(len(sims)))

    def ended(index: int):
        def handler(_event, _context):
            left.discard(index)
            return [Shutdown(reason="the simulator finished")] if not left else None
        return handler

    return [RegisterEventHandler(OnProcessExit(target_action=s, on_exit=ended(i)))
            for i, s in enumerate(sims)]
