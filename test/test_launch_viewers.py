"""The viewers through the real ``ros2 launch`` (``test/ros2cli.py``): ``foxglove:=PORT``
serves the live view from the launched simulator, ``rviz:=true`` says in one line where
rviz2 is not installed, and the layouts are installed to ``share/ssmr_stabilizer``."""

from __future__ import annotations

import re
import socket

import pytest
from foxglove_client import Client
from patience import patience

SHARE = "$(ros2 pkg prefix ssmr_stabilizer)/share/ssmr_stabilizer"



def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_layouts_are_installed(ros2):
    r = ros2.run(f"cat {SHARE}/foxglove/stabilize.json {SHARE}/rviz/stabilize.rviz")
    assert r.returncode == 0, r.stderr
    assert '"panelType": "ThreeDee"' in r.stdout and "Fixed Frame: odom" in r.stdout


def test_launch_foxglove_serves_the_live_view(ros2):
    pytest.importorskip("websockets")
    pytest.importorskip("google.protobuf")
    port = _free_port()
    launch = ros2.start(f"ros2 launch ssmr_stabilizer stabilize.launch.py lockstep:=true"
                        f" duration:=3.0 foxglove:={port}", "launch")
    client = Client(port, ["/ssmr/tf", "/ssmr/scene"])
    try:
        assert client.wait_for(lambda: client.msgs["/ssmr/tf"], 120), ros2.log(launch)
        assert launch.wait(patience(180)) == 0, ros2.log(launch)
    finally:
        client.close()
    out = ros2.log(launch)
    assert f"live view (Foxglove WebSocket) on port {port}" in out, out
    assert "Traceback" not in out and "has died" not in out, out
    tf = client.msgs["/ssmr/tf"][-1][1]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("odom", "base_link")


def test_launch_rviz_where_rviz2_is_missing_says_so_in_one_line(ros2):
    if ros2.run("ros2 pkg prefix rviz2").returncode == 0:
        pytest.skip("rviz2 is installed here: it would open a window")
    r = ros2.run("ros2 launch ssmr_stabilizer stabilize.launch.py rviz:=true lockstep:=true"
                 " duration:=1.0", timeout=180)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    said = [ln for ln in out.splitlines() if re.search(r"rviz2 is not installed here", ln)]
    assert len(said) == 1, out[-3000:]
    assert "[rviz2" not in out and "Traceback" not in out, out[-3000:]
