"""The live view (``foxglove_port``) watched by a real client of the Foxglove WebSocket
protocol (``test/foxglove_client.py``: websockets, with protobuf to decode the schemas the
server advertises), and checked against the bag of the same run."""

from __future__ import annotations

import math
import re
import socket

import pytest
from foxglove_client import Client
from patience import patience
from rosbags.highlevel import AnyReader

from ssmr_live.view import CHANNELS, FIELDS

from conftest import ROOT
from rosproc import start, stop

CONFIG = ROOT / "config" / "minitracker.yaml"
pytest.importorskip("foxglove", reason="foxglove-sdk not installed (pip install -r"
                    " requirements.txt)")
pytest.importorskip("websockets", reason="websockets not installed")
pytest.importorskip("google.protobuf", reason="protobuf not installed")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ns(st) -> int:
    return st.sec * 1_000_000_000 + st.nanosec


def _yaw_z_w(z: float, w: float) -> float:
    return 2.0 * math.atan2(z, w)


def test_pose_and_scene_arrive_decode_and_agree_with_the_bag(tmp_path, ros_env):
    port = _free_port()
    sim_log = tmp_path / "sim.log"
    procs = []
    client = None
    try:
        sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", str(CONFIG),
                    "-p", "lockstep:=true", "-p", "duration:=3.0",
                    "-p", "wait_recorder:=ssmr_record", "-p", f"foxglove_port:={port}",
                    env=ros_env, log=sim_log)
        procs.append(sim)
        client = Client(port, list(CHANNELS))
        assert client.wait_for(lambda: client.subscribed == set(CHANNELS), 60), \
            (client.channels.keys(), sim_log.read_text())
        for topic, schema in CHANNELS.items():
            assert client.channels[topic]["schemaName"] == schema
        bag = tmp_path / "bag"
        procs.append(start("ssmr_bag.recorder", "-o", str(bag), env=ros_env,
                           log=tmp_path / "rec.log"))
        procs.append(start("ssmr_control.controller_node", "--ros-args", "--params-file",
                           str(CONFIG), "-p", "lockstep:=true", "-p", "odom_timeout:=10.0",
                           env=ros_env, log=tmp_path / "ctrl.log"))
        assert sim.wait(patience(180)) == 0, sim_log.read_text()
        assert f"live view (Foxglove WebSocket) on port {port}" in sim_log.read_text()
        published = int(re.search(r"(\d+) odometry", sim_log.read_text()).group(1))
        # The server sends in order: once the last pose is here, so is everything before.
        assert client.wait_for(lambda: len(client.msgs["/ssmr/tf"]) == published, 30), \
            (len(client.msgs["/ssmr/tf"]), published)
        for p in procs[1:]:
            assert stop(p) == 0
    finally:
        if client is not None:
            client.close()
        for p in procs:
            stop(p)

    with AnyReader([bag]) as r:
        odom = {}
        for c, _, raw in r.messages():
            if c.topic == "/odom":
                m = r.deserialize(raw, c.msgtype)
                odom[_ns(m.header.stamp)] = m.pose.pose
    assert len(odom) == published

    # Every pose: odom -> base_link at the odometry's stamp and pose.
    tfs = client.msgs["/ssmr/tf"]
    for log_time, tf in tfs:
        t = tf.timestamp.seconds * 1_000_000_000 + tf.timestamp.nanos
        assert log_time == t
        assert (tf.parent_frame_id, tf.child_frame_id) == ("odom", "base_link")
        pose = odom[t]
        assert tf.translation.x == pytest.approx(pose.position.x, abs=1e-12)
        assert tf.translation.y == pytest.approx(pose.position.y, abs=1e-12)
        assert _yaw_z_w(tf.rotation.z, tf.rotation.w) == pytest.approx(
            _yaw_z_w(pose.orientation.z, pose.orientation.w), abs=1e-9)
    assert sorted(t for t, _ in tfs) == sorted(odom)

    # The scene: the robot in base_link, the trail ending at the pose of its time, the goal.
    scenes = client.msgs["/ssmr/scene"]
    assert len(scenes) >= 20  # 10 Hz over 3 s
    moved = False
    for log_time, upd in scenes:
        ents = {e.id: e for e in upd.entities}
        assert ents["robot"].frame_id == "base_link"
        assert len(ents["robot"].lines[0].points) == 5  # the closed footprint
        end = ents["trail"].lines[0].points[-1]
        pose = odom[log_time]
        assert (end.x, end.y) == pytest.approx((pose.position.x, pose.position.y), abs=1e-12)
        moved = moved or math.hypot(end.x - 0.0, end.y - 1.0) > 0.05
        if "goal" in ents:
            g = ents["goal"]
            assert g.frame_id == "odom"
            assert (g.arrows[0].pose.position.x, g.arrows[0].pose.position.y) == (0.0, 0.0)
            assert g.cylinders[0].size.x > 0.0
    assert moved
    assert "goal" in {e.id for e in scenes[-1][1].entities}  # the controller's goal markers

    # The plottable channels carry their fields; Gamma from the controller's parameters.
    for topic, fields in FIELDS.items():
        assert client.msgs[topic], topic
        assert set(client.msgs[topic][-1][1]) == set(fields), topic
    assert client.msgs["/ssmr/gamma"][-1][1]["gamma"] == 8.0  # minitracker.yaml
    assert client.msgs["/ssmr/icr"][-1][1]["minus_a"] < 0 < client.msgs["/ssmr/icr"][-1][1]["b"]
    assert client.msgs["/ssmr/diagnostics"], "no diagnostics as Log"
    err = client.msgs["/ssmr/errors"][-1]
    last = odom[err[0]]
    assert err[1]["x_err"] == pytest.approx(last.position.x, abs=1e-12)  # goal at 0


def test_a_port_in_use_is_one_line_and_exit_2(tmp_path, ros_env):
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        p = start("ssmr_sim.sim_node", "--ros-args", "-p", f"foxglove_port:={port}",
                  "-p", "publish_tf:=false",
                  env=ros_env, log=tmp_path / "sim.log")
        try:
            code = p.wait(patience(60))
        finally:
            stop(p)
    out = (tmp_path / "sim.log").read_text()
    assert code == 2, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(port) in lines[0] and "in use" in lines[0], out


def test_ssmr_experiment_plays_the_run_on_the_live_view(tmp_path):
    import numpy as np

    port = _free_port()
    out = tmp_path / "run"
    p = start("ssmr_study.experiment", "--params", str(CONFIG), "--duration", "2.0",
              "--out", str(out), "--no-plot", "--trajectory", "csv", "--foxglove", str(port),
              "--playback-speed",
              "20", env=None, log=tmp_path / "exp.log")
    client = None
    try:
        client = Client(port, list(CHANNELS))
        # trajectory.csv is written before the playback starts (and says it waits)
        assert client.wait_for(lambda: "waiting for a viewer" in
                               (tmp_path / "exp.log").read_text(), 300), \
            (tmp_path / "exp.log").read_text()
        rows = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
        assert client.wait_for(lambda: len(client.msgs["/ssmr/tf"]) >= len(rows), 120), \
            (tmp_path / "exp.log").read_text()
        client.close()  # the viewer leaves: the playback ends
        assert p.wait(patience(60)) == 0, (tmp_path / "exp.log").read_text()
    finally:
        if client is not None:
            client.close()
        stop(p)
    log = (tmp_path / "exp.log").read_text()
    assert f"ds.url=ws%3A%2F%2F127.0.0.1%3A{port}" in log, log
    assert "Callback failed" not in log and "Traceback" not in log, log
    tfs = client.msgs["/ssmr/tf"]
    assert len(tfs) == len(rows), log  # the whole run, from t = 0
    for (t, tf), row in zip(tfs, rows):  # trajectory.csv has 9 significant digits
        assert t == pytest.approx(row["t"] * 1e9, abs=10)
        assert (tf.translation.x, tf.translation.y) == pytest.approx((row["X"], row["Y"]),
                                                                     rel=1e-8, abs=1e-12)
    assert client.msgs["/ssmr/gamma"][0][1]["gamma"] == 8.0
    assert "goal" in {e.id for e in client.msgs["/ssmr/scene"][-1][1].entities}


@pytest.mark.parametrize("module,args", [
    ("ssmr_launch.demo", ["--realtime", "--duration", "1"]),
    ("ssmr_study.experiment", ["--params", str(CONFIG), "--duration", "0.5", "--no-plot"]),
])
def test_demo_and_experiment_refuse_a_port_in_use_before_running(tmp_path, module, args):
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        p = start(module, *args, "--out", str(tmp_path / "out"), "--foxglove", str(port),
                  env=None, log=tmp_path / "log")
        try:
            code = p.wait(patience(120))
        finally:
            stop(p)
    out = (tmp_path / "log").read_text()
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert code == 2, out
    assert len(lines) == 1 and f"port {port} is in use" in lines[0], out
    assert not (tmp_path / "out" / "metrics.json").exists()  # refused before the run
