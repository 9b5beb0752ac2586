"""ssmr_record on a real DDS stream: a synthetic publisher process (ssmr_bag.synthetic)
publishes known values and counts, the recorder process writes the bag, and the bag is read
back with rosbags' AnyReader and with mcap's reader."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from patience import patience
from rosbags.highlevel import AnyReader

from ssmr_bag import cli as bagcli
from ssmr_bag.synthetic import GOAL, STATE_FIELDS, cmd_values, odom_values

ROOT = Path(__file__).resolve().parents[1]
TOPICS = {
    "odom": "nav_msgs/msg/Odometry", "cmd_vel": "geometry_msgs/msg/Twist",
    "goal_pose": "geometry_msgs/msg/PoseStamped",
    "controller_state": "std_msgs/msg/Float64MultiArray", "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
KIND_TOPIC = {"odom": "odom", "cmd": "cmd_vel", "goal": "goal_pose", "state": "controller_state",
              "clock": "/clock", "diag": "/diagnostics"}


@pytest.fixture
def procs():
    """Processes of a test: any still running at the end is killed."""
    started: list[subprocess.Popen] = []
    yield started
    for p in started:
        if p.poll() is None:
            p.kill()
            p.communicate(timeout=patience(10))


def start(procs, env, module, *args):
    p = subprocess.Popen([sys.executable, "-m", module, *map(str, args)], env=env, cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    procs.append(p)
    return p


def finish(p, timeout=30.0):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate(timeout=patience(10))
        pytest.fail(f"process did not end in {timeout} s: {err[-2000:]}")
    return p.returncode, out, err


def publish(procs, env, *args, timeout=60.0):
    """Run the synthetic publisher to the end; its counts per kind."""
    code, out, err = finish(start(procs, env, "ssmr_bag.synthetic", *args), timeout)
    assert code == 0, err
    res = json.loads(out.strip().splitlines()[-1])
    assert res["matched"], "the recorder never subscribed"
    return res["counts"]


def record_run(procs, env, out, pub_args, stop=signal.SIGINT, rec_args=()):
    rec = start(procs, env, "ssmr_bag.recorder", "-o", out, *rec_args)
    counts = publish(procs, env, *pub_args)
    rec.send_signal(stop)
    code, so, se = finish(rec)
    return counts, code, so, se


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _mcap_file(bag: Path) -> Path:
    files = list(bag.glob("*.mcap"))
    assert len(files) == 1
    return files[0]


def read_anyreader(bag: Path):
    """topic -> list of (log time, message), and the connections."""
    out: dict[str, list] = {}
    with AnyReader([bag]) as r:
        conns = {c.topic: c for c in r.connections}
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
    return out, conns


def read_mcap(bag: Path):
    out: dict[str, list] = {}
    with open(_mcap_file(bag), "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((schema, channel, message, decoded))
    return out, header, summary


def check_values(msgs: dict, ns: str, counts: dict, rate: float, stamped: bool = False):
    """Every published message is there once, in order, with its values (rosbags objects)."""
    for kind, n in counts.items():
        topic = KIND_TOPIC[kind]
        topic = topic if topic.startswith("/") else ns + topic
        assert len(msgs.get(topic, [])) == n, topic
    for k, (_, m) in enumerate(msgs[ns + "odom"]):
        v = odom_values(k, rate)
        p = m.pose.pose
        assert (p.position.x, p.position.y, m.twist.twist.linear.x) == (v["x"], v["y"], v["v_x"])
        assert _yaw(p.orientation) == pytest.approx(v["theta"], abs=1e-12)
        assert m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 == pytest.approx(v["t"])
        assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")
    for k, (_, m) in enumerate(msgs[ns + "cmd_vel"]):
        tw = m.twist if stamped else m
        assert (tw.linear.x, tw.angular.z) == tuple(cmd_values(k).values())
    for k, (_, m) in enumerate(msgs.get(ns + "controller_state", [])):
        assert m.layout.dim[0].label == STATE_FIELDS
        assert list(m.data) == [k, 2 * k, pytest.approx(k / rate)]
    for k, (_, m) in enumerate(msgs.get("/clock", [])):
        assert m.clock.sec + m.clock.nanosec * 1e-9 == pytest.approx(k / rate)
    if ns + "goal_pose" in msgs:
        (_, g), = msgs[ns + "goal_pose"]
        assert (g.pose.position.x, g.pose.position.y) == GOAL[:2]
        assert _yaw(g.pose.orientation) == pytest.approx(GOAL[2])
    for i, (_, d) in enumerate(msgs.get("/diagnostics", [])):
        assert d.status[0].message == f"tick {100 * i}"


def test_record_sigint_all_topics(tmp_path, ros_env, procs):
    out = tmp_path / "run"
    rate, count = 500.0, 600
    counts, code, so, se = record_run(procs, ros_env, out,
                                      ["--rate", rate, "--count", count, "--linger", 0.5],
                                      rec_args=["--executor", "single"])
    assert code == 0, se
    assert "Traceback" not in se
    summary = [x for x in so.splitlines() if x.startswith("ssmr_record:")]
    assert len(summary) == 1 and f"/odom {count}" in summary[0] and "/goal_pose 1" in summary[0]
    assert counts == {"odom": count, "cmd": count, "goal": 1, "state": count, "clock": count,
                      "diag": 6}

    # metadata.yaml as Jazzy writes it
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run_0.mcap"] == [f["path"] for f in meta["files"]]
    assert meta["message_count"] == sum(counts.values())
    by = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {n: t["topic_metadata"]["type"] for n, t in by.items()} == {
        (k if k.startswith("/") else "/" + k): v for k, v in TOPICS.items()}
    odom_meta = by["/odom"]["topic_metadata"]
    assert by["/odom"]["message_count"] == count and odom_meta["serialization_format"] == "cdr"
    assert odom_meta["type_description_hash"].startswith("RIHS01_")
    qos = odom_meta["offered_qos_profiles"]
    assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    assert by["/goal_pose"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == \
        "transient_local"

    # rosbags: every message, its values
    msgs, conns = read_anyreader(out)
    check_values(msgs, "/", counts, rate)
    assert conns["/odom"].msgcount == count

    # mcap's own reader, decoding with mcap_ros2 from the schemas in the file
    mc, header, summary = read_mcap(out)
    assert header.profile == "ros2"
    assert summary.statistics.message_count == sum(counts.values())
    assert len(summary.chunk_indexes) >= 1
    for topic, items in mc.items():
        assert len(items) == len(msgs[topic])
        schema, channel, _, _ = items[0]
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert channel.metadata["topic_type_hash"] == by[topic]["topic_metadata"][
            "type_description_hash"]
        assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == \
            by[topic]["topic_metadata"]["offered_qos_profiles"]
    odom_schema = mc["/odom"][0][0].data.decode()
    assert "MSG: geometry_msgs/PoseWithCovariance" in odom_schema and "MSG: std_msgs/Header" in \
        odom_schema
    for k, (_, _, message, decoded) in enumerate(mc["/odom"]):
        assert decoded.pose.pose.position.x == odom_values(k, rate)["x"]
        # publish time: the publisher's source timestamp (wall clock), before the receive
        # time; within seconds of it (a starved recorder on a loaded machine took 1.008 s)
        assert 0 < message.log_time - message.publish_time < 30e9
    seq = [m.sequence for _, _, m, _ in mc["/odom"]]
    assert seq == sorted(seq) and len(set(seq)) == count
    rosbag2_meta = [m for m in make_reader(open(_mcap_file(out), "rb")).iter_metadata()]
    assert rosbag2_meta[0].name == "rosbag2"
    assert yaml.safe_load(rosbag2_meta[0].metadata["serialized_metadata"])["version"] == 9


def test_record_sigterm_namespace_sim_time_stamped(tmp_path, ros_env, procs, capsys):
    out = tmp_path / "ns"
    rate, count = 200.0, 300
    counts, code, so, se = record_run(
        procs, ros_env, out, ["--rate", rate, "--count", count, "--ns", "/robot1", "--stamped",
                              "--linger", 0.5],
        stop=signal.SIGTERM,
        rec_args=["--ros-args", "-r", "__ns:=/robot1", "-p", "use_sim_time:=true"])
    assert code == 0, se
    assert "Traceback" not in se
    msgs, conns = read_anyreader(out)
    assert set(conns) == {"/robot1/odom", "/robot1/cmd_vel", "/robot1/goal_pose",
                          "/robot1/controller_state", "/clock", "/diagnostics"}
    assert conns["/robot1/cmd_vel"].msgtype == "geometry_msgs/msg/TwistStamped"
    check_values(msgs, "/robot1/", counts, rate, stamped=True)
    # stamped by the node clock, which is sim time: at most the last /clock value
    odom_t = [t for t, _ in msgs["/robot1/odom"]]
    assert max(odom_t) <= (count - 1) / rate * 1e9 and max(odom_t) > 0
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["use_sim_time"] == "true"
    assert meta["custom_data"]["executor"] == "events"

    # the bag tools on it: TwistStamped commands, goal from goal_pose, tau_s from the state
    assert bagcli.main(["report", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["topics"]["cmd"] == "/robot1/cmd_vel"
    assert rep["goal"] == pytest.approx(list(GOAL))
    assert rep["metrics"]["final_scaled_time"] == pytest.approx((count - 1) / rate)
    assert rep["metrics"]["max_abs_vx"] == pytest.approx((count - 1) / 100)
    assert rep["metrics"]["samples"] == count


def test_sigkill_leaves_a_recoverable_bag(tmp_path, ros_env, procs, capsys):
    out = tmp_path / "killed"
    rec = start(procs, ros_env, "ssmr_bag.recorder", "-o", out, "--topics", "odom", "cmd_vel",
                "--chunk-size", 32768, "--flush-interval", 0.2)
    pub = start(procs, ros_env, "ssmr_bag.synthetic", "--rate", 1000, "--count", 20000,
                "--kinds", "odom,cmd")
    mcap = out / "killed_0.mcap"
    deadline = time.monotonic() + 40
    while time.monotonic() < deadline and (not mcap.exists() or mcap.stat().st_size < 300_000):
        time.sleep(0.05)
    assert mcap.exists() and mcap.stat().st_size >= 300_000, "the recorder wrote nothing"
    rec.send_signal(signal.SIGKILL)
    finish(rec)
    pub.kill()
    finish(pub)
    assert rec.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()

    # the tools say what happened, and recover salvages the complete chunks
    assert bagcli.main(["info", str(out)]) == 1
    err = capsys.readouterr().err
    assert "not finalized" in err and "ssmr_bag recover" in err
    fixed = tmp_path / "fixed"
    assert bagcli.main(["recover", str(out), "-o", str(fixed)]) == 0
    assert "recovered" in capsys.readouterr().out
    msgs, _ = read_anyreader(fixed)
    n = len(msgs["/odom"])
    assert n > 100  # a 32 KiB chunk holds about 40 odometry messages
    check_values({k: v for k, v in msgs.items()}, "/", {"odom": n, "cmd": len(msgs["/cmd_vel"])},
                 1000.0)
    mc, _, summary = read_mcap(fixed)
    assert len(mc["/odom"]) == n and summary.statistics.message_count == n + len(msgs["/cmd_vel"])


def test_max_duration_and_bad_output(tmp_path, ros_env, procs):
    out = tmp_path / "empty"
    t = time.monotonic()
    code, so, se = finish(start(procs, ros_env, "ssmr_bag.recorder", "-o", out,
                                "--max-duration", 1))
    assert code == 0, se
    assert time.monotonic() - t < 20
    assert "ssmr_record:" in so and "0 messages" in so
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 0 and meta["version"] == 9
    code, so, se = finish(start(procs, ros_env, "ssmr_bag.recorder", "-o", out))
    assert code == 2 and "exists already" in se and "Traceback" not in se


def test_a_recorder_far_behind_loses_nothing(tmp_path, ros_env, procs):
    """3 000 messages a topic arrive while the recorder takes none (as when a busy machine
    starves it): the readers' history holds them until it catches up. With the old default,
    keep-last 1000, all but the newest 1000 were dropped: /clock and cmd_vel of the demo
    lost up to 974 in a row beside two busy loops."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ssmr_bag.mcapfile import BagWriter
    from ssmr_bag.recorder import DEFAULT_QOS_DEPTH, Recorder, drain
    from ssmr_ros.qos import DEEP

    count = 3000
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = executor = None
    try:
        node = rclpy.create_node("ssmr_record", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        bag = BagWriter(tmp_path / "behind")
        rec = Recorder(node, bag, ["odom", "cmd_vel"], DEFAULT_QOS_DEPTH)
        assert DEFAULT_QOS_DEPTH >= DEEP  # a recorder no shallower than the writers
        go = tmp_path / "go"
        pub = start(procs, ros_env, "ssmr_bag.synthetic", "--kinds", "odom,cmd", "--rate",
                    3000, "--count", count, "--depth", 10000, "--wait", 60, "--linger", 1,
                    "--go-file", go)
        # Our readers exist once the topics show in the graph, and have matched the writers
        # (which a reader must, or it drops what came before) once they count them.
        deadline = time.monotonic() + 60
        while (len(rec.subscriptions) < 2
               or any(s.get_publisher_count() < 1 for s in rec.subscriptions.values())):
            assert time.monotonic() < deadline, "the recorder never matched the publisher"
            executor.spin_once(timeout_sec=0.05)
        assert set(rec.subscriptions) == {"/odom", "/cmd_vel"}
        go.touch()
        code, out, err = finish(pub, 120)  # all published, nothing taken yet
        assert code == 0, err
        res = json.loads(out.strip().splitlines()[-1])
        # acknowledged: every message is in our readers' history (the publisher has gone)
        assert res["acked"] and res["counts"] == {"odom": count, "cmd": count}
        counts = res["counts"]
        # All of it, however long a loaded machine takes: a stopped recorder drains for
        # DRAIN_LIMIT (2 s) at most, which took only 2 013 of the 6 000 at a load of 7.
        drain(executor, bag, idle=1.0, limit=120)
        got = {t.name: t.count for t in bag.topics.values()}
        bag.close()
    finally:
        # Our readers must leave with the test: the next test may get this domain, and a
        # reader left here would count as one of its simulator's readers.
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert got == {"/odom": count, "/cmd_vel": count}
    msgs, _ = read_anyreader(tmp_path / "behind")
    check_values(msgs, "/", counts, 3000.0)
