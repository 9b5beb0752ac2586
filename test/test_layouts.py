"""The viewer layouts that ship: each parses, and every topic or channel it names is one the
package serves (the live view's channels) or publishes (the ROS graph of a running sim and
controller). A layout naming a missing topic fails here."""

from __future__ import annotations

import json

import pytest
import yaml

from conftest import ROOT
from rosproc import Capture, start, stop

FOXGLOVE = ROOT / "foxglove" / "stabilize.json"
RVIZ = ROOT / "rviz" / "stabilize.rviz"
#: RViz display class -> the message type its topic must have.
RVIZ_TYPES = {"rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray",
              "rviz_default_plugins/Odometry": "nav_msgs/msg/Odometry",
              "rviz_default_plugins/Pose": "geometry_msgs/msg/PoseStamped",
              "rviz_default_plugins/SetGoal": "geometry_msgs/msg/PoseStamped"}


def _panels(node):
    if isinstance(node, dict):
        if node.get("type") == "panel":
            yield node
        for v in node.values():
            yield from _panels(v)
    elif isinstance(node, list):
        for v in node:
            yield from _panels(v)


def foxglove_names(layout: dict) -> tuple[set[str], set[tuple[str, str]], set[str]]:
    """(channels, (channel, field) of the plots, frames) that the layout names."""
    channels, fields, frames = set(), set(), set()
    for p in _panels(layout["content"]):
        cfg = p.get("config", {})
        if p["panelType"] == "ThreeDee":
            channels |= set(cfg.get("topics", {}))
            frames |= {cfg[k] for k in ("fixedFrame", "followTf") if k in cfg}
        elif p["panelType"] == "Plot":
            for s in cfg["paths"]:
                ch, _, field = s["value"].partition(".")
                channels.add(ch)
                fields.add((ch, field))
        elif p["panelType"] == "Log":
            channels.add(cfg["topicToRender"])
        else:
            pytest.fail(f"a panel this test does not know: {p['panelType']}")
    return channels, fields, frames


def test_the_foxglove_layout_names_only_channels_the_live_view_serves():
    from ssmr_live.view import CHANNELS, FIELDS, Body, LiveView

    layout = json.loads(FOXGLOVE.read_text())
    channels, fields, frames = foxglove_names(layout)
    assert {"/ssmr/scene", "/ssmr/errors", "/ssmr/command", "/ssmr/gamma",
            "/ssmr/diagnostics"} <= channels
    assert frames == {"odom", "base_link"}
    for ch, f in fields:
        assert f in FIELDS[ch], (ch, f)
    pytest.importorskip("foxglove", reason="foxglove-sdk not installed")
    from ssmr_live.layout import build

    assert layout == json.loads(build().to_json()), \
        "foxglove/stabilize.json is not what python -m ssmr_live.layout writes"
    from foxglove_client import Client

    view = LiveView(0, Body(0.04, 0.04, 0.065, 0.025))
    client = Client(view.port, [])
    try:
        assert client.wait_for(lambda: set(client.channels) == set(CHANNELS), 30), \
            client.channels.keys()
    finally:
        client.close()
        view.close()
    assert channels <= set(client.channels)


def rviz_topics(cfg: dict) -> list[tuple[str, str]]:
    """(display class, topic) of every display and tool with a topic."""
    vm = cfg["Visualization Manager"]
    out = []
    for item in [*vm["Displays"], *vm.get("Tools", [])]:
        if "Topic" in item:
            out.append((item["Class"], item["Topic"]["Value"]))
    return out


def test_the_rviz_config_names_only_topics_the_nodes_have(tmp_path, ros_env):
    cfg = yaml.safe_load(RVIZ.read_text())
    assert cfg["Visualization Manager"]["Global Options"]["Fixed Frame"] == "odom"
    classes = {d["Class"] for d in cfg["Visualization Manager"]["Displays"]}
    assert {"rviz_default_plugins/TF", "rviz_default_plugins/MarkerArray",
            "rviz_default_plugins/Odometry", "rviz_default_plugins/Pose"} <= classes
    topics = rviz_topics(cfg)
    assert {t for _, t in topics} == {"/markers", "/odom", "/goal_pose"}
    cap = Capture({})
    procs = [start("ssmr_sim.sim_node", "--ros-args", "-p", "wait_subscribers:=0",
                   env=ros_env, log=tmp_path / "sim.log"),
             start("ssmr_control.controller_node", env=ros_env, log=tmp_path / "ctrl.log")]
    try:
        def graph():
            return dict(cap.node.get_topic_names_and_types())

        def all_there():
            g = graph()
            return all(RVIZ_TYPES[c] in g.get(t, []) for c, t in topics)
        assert cap.wait_for(all_there, 60), (topics, graph())
        # the markers are the nodes' own; the goal is taken by the controller
        assert cap.wait_for(lambda: cap.node.count_publishers("/markers") == 2, 30)
        assert cap.node.count_publishers("/odom") == 1
        assert cap.node.count_subscribers("/goal_pose") == 1
    finally:
        for p in procs:
            assert stop(p) == 0
        cap.close()
