"""The QoS of every topic of the two nodes, in one place, each with its reason.

Two regimes. **Real time** (a robot, or the simulator on the wall clock): a controller and
a driver want the newest sample and nothing older, so the command path keeps one sample,
and a command that waited too long is dropped rather than acted upon. **Lock-step** (the
simulator waits for the answer to each odometry message): a run is a deterministic
experiment and its recording must be complete, so the publishers keep every sample until
each reader has it; a slow reader slows the run down instead of losing messages.

Every profile is reliable and volatile: reliable so that a best-effort reader still
matches (a best-effort writer would not match a reliable reader), volatile so that a
reader joining late gets no backlog. rclpy's ``/clock`` reader is best effort, depth 1.
Also here: waiting for the readers' acknowledgements before a node leaves (:func:`wait_acked`).
"""

from __future__ import annotations

import time

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Deep enough that a recorder beside the nodes loses nothing at kHz rates while it stalls
#: for a few seconds (10 000 samples: 5 s at 2 kHz; memory is only taken when used).
DEEP = 10000
#: A command older than this many odometry periods is dropped by the simulator (real time).
CMD_MAX_PERIODS = 2.0
#: ...but never less than this (s): DDS and a busy machine add a few ms between writer and
#: reader, and at kHz rates two periods would drop good commands.
CMD_MIN_AGE = 0.01


def _reliable(depth: int, history: HistoryPolicy = HistoryPolicy.KEEP_LAST) -> QoSProfile:
    return QoSProfile(history=history, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def odom_pub(lockstep: bool) -> QoSProfile:
    """Simulator's ``odom``: lock-step keeps all (publish blocks while a reader is behind)."""
    if lockstep:
        return _reliable(1, HistoryPolicy.KEEP_ALL)
    return _reliable(1000)


def odom_sub() -> QoSProfile:
    """Controller's ``odom``: only the newest pose matters, no backlog of stale ones."""
    return _reliable(1)


def cmd_vel_pub(lockstep: bool) -> QoSProfile:
    """Controller's ``cmd_vel``.

    Real time: depth 1, so that the writer holds no backlog for a slow, lossy or
    reconnecting driver (a superseded command is never re-sent). Lock-step: deep, so that
    a recorder that stalls loses no command (the simulator itself waits for each).
    """
    return _reliable(DEEP if lockstep else 1)


def cmd_vel_sub(max_age: float | None) -> QoSProfile:
    """Simulator's ``cmd_vel``: the newest command; in real time none older than ``max_age``.

    The lifespan is enforced by the reader (Fast DDS drops a sample whose source time stamp
    is older than the reader's lifespan), so even a command that sat in a transport buffer
    while the simulator was stalled is never taken. Lock-step (``None``): no lifespan,
    every answer counts however long it took.
    """
    qos = _reliable(1)
    if max_age is not None:
        qos.lifespan = Duration(seconds=max_age)
    return qos


def cmd_max_age(odom_rate: float, real_time_factor: float = 1.0) -> float:
    """The lifespan of commands at the simulator in real time: two periods of wall time."""
    return max(CMD_MAX_PERIODS / (odom_rate * real_time_factor), CMD_MIN_AGE)


def state_pub() -> QoSProfile:
    """Controller's ``controller_state``: read by recorders and plots only, so deep always."""
    return _reliable(DEEP)


def tf_pub() -> QoSProfile:
    """``/tf``: tf2_ros' TransformBroadcaster profile (reliable, volatile, depth 100)."""
    return _reliable(100)


def marker_pub(lockstep: bool = False) -> QoSProfile:
    """``markers``: a few per second, the newest is what a viewer shows; deep in lock-step,
    where a recorder (or a test) that falls behind the run for a while still gets them all."""
    return _reliable(DEEP if lockstep else 10)


def clock_pub(lockstep: bool) -> QoSProfile:
    """``/clock``: rclpy's time source reads it best effort, depth 1 (reliable matches it);
    deep in lock-step, where a recorder on sim time records every tick."""
    return _reliable(DEEP if lockstep else 10)


def diagnostics_pub() -> QoSProfile:
    """``/diagnostics``: 1 Hz status for aggregators and ``ros2 topic echo``, a few kept."""
    return _reliable(10)


def goal_sub() -> QoSProfile:
    """Controller's ``goal_pose``: goals are rare and each counts, a few queued (as Nav2's
    and RViz's goal tools publish them: reliable, volatile)."""
    return _reliable(10)


def viewer_sub() -> QoSProfile:
    """The live view's readers (ssmr_ros/live.py): best effort, so they match reliable and
    best-effort writers alike, and never hold a writer back; the newest few."""
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def push_sub() -> QoSProfile:
    """Simulator's ``~/push``: a test's or a user's shove, rare, each one applied."""
    return _reliable(10)


def recorder_sub(offers: list, depth: int = DEEP) -> QoSProfile:
    """The recorder's reader of one topic, from its writers' offers (rosbag2's rule: reliable
    or transient local only if every writer offers it).

    ``depth``: how far the recorder may fall behind (samples) before the oldest are dropped.
    A busy machine starves it for a second or more while the nodes run on (lock-step at
    2 kHz: 1 000 samples in 0.5 s); memory is taken only while it is behind. As deep as the
    lock-step writers' own history (:data:`DEEP`).
    """
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def wait_acked(publishers: list, seconds: float) -> list:
    """Wait until every reader has acknowledged every sample of each publisher, ``seconds``
    in all (a dead reader costs the wait once, not once per topic); those still unacked.

    A sample the transport dropped on a busy machine is sent again only at the writer's next
    heartbeat (Fast DDS: every 3 s), so a node that leaves at once can take it with it.
    """
    deadline = time.monotonic() + seconds
    return [pub for pub in publishers
            if not pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))]
