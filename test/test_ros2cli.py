"""What a ROS user touches, through the real ROS 2 Jazzy CLI: ros2 launch, run, param, topic.

The package is built with colcon into a temporary workspace, as on a robot; the CLI is the
bundle of ``SSMR_ROS2CLI`` (``.ci/run`` builds it) or the ``ros2`` of a Jazzy install on
PATH (``test/ros2cli.py``). Without either, every test here skips and says how to get one.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ssmr_common.angles import yaw_from_quaternion
from ssmr_control.stabilizer import Stabilizer
from ssmr_study.experiment import load_params

from conftest import ROOT, release_domain, unique_domain_id
from ros2cli import Session

pytestmark = [pytest.mark.ros, pytest.mark.cli]

SHARE = "$(ros2 pkg prefix ssmr_stabilizer)/share/ssmr_stabilizer"
LAUNCH_TIMEOUT = 300  # s: a lock-step launch on a busy 2-core machine



def read_bag(path: Path):
    """{topic: [(log time ns, message)]} of a bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, r.deserialize(raw, conn.msgtype)))
    return out


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def assert_clean_launch(r, processes: int) -> None:
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-4000:]
    assert "has died" not in out and "Traceback" not in out, out[-4000:]
    assert out.count("process has finished cleanly") == processes, out[-4000:]


def test_package_is_found_by_ros2(ros2):
    r = ros2.run("ros2 pkg executables ssmr_stabilizer")
    assert r.returncode == 0, r.stderr
    for exe in ("ssmr_sim", "ssmr_controller", "ssmr_record", "ssmr_bag", "ssmr_demo",
                "ssmr_experiment"):
        assert f"ssmr_stabilizer {exe}" in r.stdout
    r = ros2.run("ros2 launch ssmr_stabilizer stabilize.launch.py --show-args")
    assert r.returncode == 0, r.stderr
    for arg in ("config", "namespace", "lockstep", "duration", "record", "use_sim_time"):
        assert f"'{arg}'" in r.stdout, r.stdout


def test_lockstep_launch_ends_by_itself_with_a_complete_bag_on_sim_time(ros2, tmp_path):
    bag = tmp_path / "bag"
    r = ros2.run(f"ros2 launch ssmr_stabilizer stabilize.launch.py lockstep:=true"
                 f" duration:=2.0 config:=paper_gamma8.yaml record:={bag}",
                 timeout=LAUNCH_TIMEOUT)
    assert_clean_launch(r, 3)
    msgs = read_bag(bag)
    odom = msgs["/odom"]
    assert len(odom) == 4001  # 2 s at 2 kHz, from t = 0: every one
    assert stamp_ns(odom[0][1].header.stamp) == 0
    assert len(msgs["/controller_state"]) == 4001
    assert len(msgs["/cmd_vel"]) >= 4001  # each answer (and the last stop)
    # log times are sim time (--use-sim-time): the bag spans the run's 2 s, not wall time
    logs = [t for v in msgs.values() for t, _ in v]
    assert max(logs) <= 2_000_000_000 + 1_000_000, max(logs)
    # /clock goes out before each odometry message: logged at its own stamp, or (rclpy's
    # clock reader keeps only the newest tick, so when the recorder is busy) a little later
    late = sorted(t - stamp_ns(m.header.stamp) for t, m in odom)
    assert late[0] >= 0 and late[len(late) // 2] == 0 and late[-1] <= 100_000_000, late[-5:]
    # /tf at tf_rate (100 Hz), odom -> base_link at the odometry's pose
    tf = msgs["/tf"]
    assert len(tf) == 201
    first = tf[0][1].transforms[0]
    assert (first.header.frame_id, first.child_frame_id) == ("odom", "base_link")
    assert (first.transform.translation.x, first.transform.translation.y) == (0.0, 1.0)
    names = {mk.ns for _, m in msgs["/markers"] for mk in m.markers}
    assert {"footprint", "heading", "trail", "goal", "goal_bound"} <= names
    # ssmr_bag (from the workspace, like a user) reports the run on its own clock
    r = ros2.run(f"ros2 run ssmr_stabilizer ssmr_bag report {bag} --params"
                 f" {SHARE}/config/paper_gamma8.yaml --json")
    assert r.returncode == 0, r.stderr
    import json

    m = json.loads(r.stdout)["metrics"]
    assert m["control_rate"] == pytest.approx(2000.0, rel=1e-3)
    assert m["duration"] == pytest.approx(2.0)


def test_realtime_launch_in_a_namespace_records_from_the_first_message(ros2, tmp_path):
    bag = tmp_path / "bag"
    r = ros2.run(f"ros2 launch ssmr_stabilizer stabilize.launch.py namespace:=robot1"
                 f" duration:=3.0 record:={bag}", timeout=LAUNCH_TIMEOUT)
    assert_clean_launch(r, 3)
    msgs = read_bag(bag)
    odom = msgs["/robot1/odom"]
    assert len(odom) == 151  # 3 s at 50 Hz (minitracker.yaml) from t = 0: nothing lost
    assert stamp_ns(odom[0][1].header.stamp) == 0
    assert odom[0][1].pose.pose.position.y == pytest.approx(1.0, abs=0.01)  # config start (noisy)
    assert "/robot1/cmd_vel" in msgs and "/robot1/markers" in msgs
    assert "/clock" not in msgs  # a namespaced simulator leaves the global /clock alone
    # The controller was there from the start: its first sample is its answer to one of the
    # first second's odometry messages (the core, given each of them, says which). Its
    # reader keeps the newest pose only, so a busy machine may hand it the second or third;
    # how many commands reach the simulator in real time depends on the load: not asserted.
    ctrl, _ = load_params([str(ROOT / "config" / "minitracker.yaml")])
    labels = msgs["/robot1/controller_state"][0][1].layout.dim[0].label.split(",")
    got = msgs["/robot1/controller_state"][0][1].data
    got = [got[labels.index(k)] for k in ("x1", "x2", "x3")]

    def answer(m):
        p, q = m.pose.pose.position, m.pose.pose.orientation
        out = Stabilizer(ctrl).compute(p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), 0.02)
        return [out.x1, out.x2, out.x3]

    first = [k for k, (_, m) in enumerate(odom[:50]) if answer(m) == pytest.approx(got, abs=1e-9)]
    assert first, (got, [answer(m) for _, m in odom[:3]])


def test_two_robots_launch(ros2, tmp_path):
    r = ros2.run(f"ros2 launch ssmr_stabilizer two_robots.launch.py duration:=2.0"
                 f" record:={tmp_path / 'two'}", timeout=LAUNCH_TIMEOUT)
    assert_clean_launch(r, 6)
    for k, name in enumerate(("robot1", "robot2")):
        msgs = read_bag(tmp_path / "two" / name)
        odom = msgs[f"/{name}/odom"]
        assert len(odom) == 101
        p0 = odom[0][1].pose.pose.position  # the start, with 1 mm of odometry noise
        assert (p0.x, p0.y) == (pytest.approx(k, abs=0.01), pytest.approx(1.0, abs=0.01))
        # One odom frame, two bodies, on the global /tf. Each bag has its own robot's; the
        # other's only if this recorder matched that simulator before its (2 s, lock-step)
        # run was over, which a busy machine does not promise.
        children = {tf.child_frame_id for _, m in msgs["/tf"] for tf in m.transforms}
        assert f"{name}/base_link" in children, children
        assert children <= {"robot1/base_link", "robot2/base_link"}, children
        ns = {mk.ns for _, m in msgs[f"/{name}/markers"] for mk in m.markers}
        assert f"{name}/footprint" in ns and f"{name}/goal" in ns


@pytest.fixture(scope="module")
def robot1(cli, ws, tmp_path_factory):
    """``ros2 run`` of both nodes in /robot1 with minitracker.yaml, in real time."""
    import os

    domain = unique_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    s = Session(cli, ws, env, tmp_path_factory.mktemp("robot1"))
    args = f"--ros-args -r __ns:=/robot1 --params-file {SHARE}/config/minitracker.yaml"
    s.start(f"ros2 run ssmr_stabilizer ssmr_sim {args}", "sim")
    s.start(f"ros2 run ssmr_stabilizer ssmr_controller {args} -p gama:=4.0", "ctrl")
    try:
        # Discovery on a busy machine takes a while: the daemon keeps what it found.
        for node in ("/robot1/ssmr_controller", "/robot1/ssmr_sim"):
            ready = s.wait_for(lambda n=node: "Boolean value is" in s.run(
                f"ros2 param get {n} use_sim_time").stdout, 120, poll=1.0)
            assert ready, [s.log(p) for p, _ in s.procs]
        yield s
    finally:
        s.close()
        release_domain(domain)


def param(s: Session, verb: str, node: str, *args: str):
    """``ros2 param VERB NODE ARGS``: (exit code, output), asked again while the CLI has not
    discovered the node yet (a busy machine), for up to a minute."""
    def ask():
        r = s.run(f"ros2 param {verb} {node} " + " ".join(args))
        out = r.stdout + r.stderr
        return None if "Node not found" in out else (r.returncode, out)
    return s.wait_for(ask, 60, poll=1.0) or (1, "Node not found for a minute")


def dump(s: Session, node: str) -> dict:
    """The parameters of ``node`` as ``ros2 param dump`` writes them (YAML), read back."""
    import yaml

    code, out = param(s, "dump", node)
    assert code == 0, out
    return yaml.safe_load(out)[node]["ros__parameters"]


def test_namespaced_nodes_read_the_parameter_file(robot1):
    # values of minitracker.yaml that differ from the defaults
    sim = dump(robot1, "/robot1/ssmr_sim")
    assert (sim["odom_rate"], sim["model"]) == (50.0, "dynamic"), sim
    ctrl = dump(robot1, "/robot1/ssmr_controller")
    assert (ctrl["v_max"], ctrl["discretization"]) == (0.3, "sampled"), ctrl
    log = robot1.log(robot1.procs[1][0])
    assert "'gama'" in log and "did you mean 'gamma'" in log


def test_param_set_get_describe_keep_types_and_refuse_bad_values(robot1, tmp_path):
    node = "/robot1/ssmr_controller"
    code, out = param(robot1, "set", node, "gamma", "4")  # an integer on the command line
    assert code == 0 and "Set parameter successful" in out, out
    described = param(robot1, "describe", node, "gamma")[1]
    assert "Type: double" in described and "Gamma (18)" in described, described
    assert "Min value: 0.0" in described and "Additional constraints: > 0" in described
    # ``ros2 param load`` sets a file's values one by one: each bad one refused with its reason
    load = tmp_path / "values.yaml"
    load.write_text(f"{node}:\n  ros__parameters:\n    gamma: -1.0\n    xi0: [1.0, 1.0]\n"
                    "    scaling: cubic\n    stamped: true\n    epsilon: [0.1, 0.1]\n"
                    "    goal: [1, 2, 0]\n")
    code, out = param(robot1, "load", node, str(load))
    refused = {"gamma": "out of range", "xi0": "unit vector", "scaling": "one of",
               "stamped": "read-only", "epsilon": "list of 3"}
    for name, needle in refused.items():
        said = [ln for ln in out.splitlines() if ln.startswith(f"Set parameter {name} ")]
        assert said and "failed" in said[0] and needle in said[0], (name, out)
    assert "Set parameter goal successful" in out, out
    code, out = param(robot1, "set", node, "gamma", "abc")  # a type change
    assert "Setting parameter failed" in out and "'gamma'" in out, out
    code, out = param(robot1, "dump", node)
    assert code == 0 and "gamma: 4.0" in out, out  # a double, and untouched by the refusals
    import yaml

    values = yaml.safe_load(out)[node]["ros__parameters"]
    assert values["goal"] == [1.0, 2.0, 0.0], values
    code, out = param(robot1, "set", "/robot1/ssmr_sim", "odom_rate", "0.0")
    assert "Setting parameter failed" in out and "odom_rate" in out, out


def echo_once(s: Session, topic: str, needles: tuple[str, ...], filt: str = "") -> str:
    """``ros2 topic echo --once`` until its output has all of ``needles`` (a minute at most)."""
    f = f" --filter {filt!r}" if filt else ""

    def ask():
        r = s.run(f"ros2 topic echo --once --timeout 20{f} {topic}", timeout=60)
        out = r.stdout + r.stderr
        return out if all(n in out for n in needles) else None
    return s.wait_for(ask, 90, poll=1.0) or "(not seen)"


def topic_info(s: Session, topic: str, needles: tuple[str, ...]) -> str:
    """``ros2 topic info --verbose`` until its output has all of ``needles`` (discovery)."""
    def ask():
        out = s.run(f"ros2 topic info --verbose {topic}").stdout
        return out if all(n in out for n in needles) else None
    return s.wait_for(ask, 90, poll=1.0) or s.run(f"ros2 topic info --verbose {topic}").stdout


def test_tf_shows_odom_to_base_link(robot1):
    want = ("frame_id: odom", "child_frame_id: base_link", "translation:", "rotation:")
    out = echo_once(robot1, "/tf", want)
    assert all(n in out for n in want), out


def test_markers_of_robot_and_goal(robot1):
    want = ("visualization_msgs/msg/MarkerArray", "Publisher count: 2")
    out = topic_info(robot1, "/robot1/markers", want)
    assert all(n in out for n in want), out
    want = ("ns: robot1/footprint", "ns: robot1/heading", "ns: robot1/trail", "frame_id: odom")
    out = echo_once(robot1, "/robot1/markers", want, "m.markers[0].ns == 'robot1/footprint'")
    assert all(n in out for n in want), out
    want = ("ns: robot1/goal", "ns: robot1/goal_bound")
    out = echo_once(robot1, "/robot1/markers", want, "m.markers[0].ns == 'robot1/goal'")
    assert all(n in out for n in want), out


def test_diagnostics_name_the_namespace(robot1):
    want = ("robot1/ssmr_controller: stabilizer",)
    out = echo_once(robot1, "/diagnostics", want)
    assert want[0] in out, out


def test_cmd_vel_qos_of_the_realtime_path(robot1):
    """The simulator takes no command older than two periods (50 Hz: 40 ms). (DDS discovery
    does not carry the history depth, so depth 1 is checked in test_cmd_qos.py.)"""
    out = topic_info(robot1, "/robot1/cmd_vel", ("Publisher count: 1", "Subscription count: 1"))
    pub, _, sub = out.partition("Subscription count")
    assert "Node name: ssmr_controller" in pub and "Reliability: RELIABLE" in pub, out
    assert "Node name: ssmr_sim" in sub and "Lifespan: 40000000 nanoseconds" in sub, out


def test_ros2_run_help_and_startup_errors(ros2, tmp_path):
    for exe in ("ssmr_sim", "ssmr_controller"):
        r = ros2.run(f"ros2 run ssmr_stabilizer {exe} --help")
        assert r.returncode == 0 and r.stdout.startswith("usage: ros2 run ssmr_stabilizer")
        r = ros2.run(f"ros2 run ssmr_stabilizer {exe} --ros-args --params-file"
                     f" {tmp_path / 'missing.yaml'}")
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().count("\n") == 0 and "no such file" in r.stderr, r.stderr


def test_the_lag_overlay_stacks_on_minitracker_through_ros2_run(cli, ws, tmp_path):
    # config/lag_70ms.yaml given after minitracker.yaml, as a user on a lagging drive would.
    import os

    domain = unique_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    s = Session(cli, ws, env, tmp_path)
    try:
        s.start("ros2 run ssmr_stabilizer ssmr_controller --ros-args -r __ns:=/lag"
                f" --params-file {SHARE}/config/minitracker.yaml"
                f" --params-file {SHARE}/config/lag_70ms.yaml", "ctrl")
        p = dump(s, "/lag/ssmr_controller")
        # the overlay's two, and minitracker.yaml's own values beside them
        assert (p["k1"], p["latency"]) == (12.0, 0.04), p
        assert (p["v_max"], p["discretization"], p["accel_max"]) == (0.3, "sampled",
                                                                      [8.0, 45.0]), p
    finally:
        s.close()
        release_domain(domain)
