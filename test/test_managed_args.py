"""``managed`` read from the command line before the node exists (ssmr_ros/managed.py):
the same sources rcl reads (parameter files for the node, then ``-p``), no ROS."""

from __future__ import annotations

from ssmr_ros.managed import managed_requested

NODE = "ssmr_controller"


def argv(*ros: str) -> list[str]:
    return ["ssmr_controller", "--ros-args", *ros]


def test_minus_p(tmp_path):
    assert managed_requested(argv("-p", "managed:=true"), NODE)
    assert not managed_requested(argv("-p", "managed:=false"), NODE)
    assert not managed_requested(argv(), NODE)
    assert not managed_requested(["ssmr_controller"], NODE)
    assert managed_requested(argv("-p", "managed:=false", "-p", "managed:=true"), NODE)  # last
    assert managed_requested(argv("-p", "ssmr_controller:managed:=true"), NODE)
    assert not managed_requested(argv("-p", "other:managed:=true"), NODE)
    assert not managed_requested(argv("-p", "managed:=yes_please"), NODE)  # a string: refused


def test_params_files_and_remaps(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**/ssmr_controller:\n  ros__parameters:\n    managed: true\n"
                 "/**/ssmr_sim:\n  ros__parameters:\n    managed: false\n")
    assert managed_requested(argv("--params-file", str(f)), NODE)
    assert managed_requested(argv("--params-file", str(f), "-r", "__ns:=/robot1"), NODE)
    assert not managed_requested(argv("--params-file", str(f), "-p", "managed:=false"), NODE)
    g = tmp_path / "only_robot1.yaml"
    g.write_text("/robot1/ssmr_controller:\n  ros__parameters:\n    managed: true\n")
    assert managed_requested(argv("--params-file", str(g), "-r", "__ns:=/robot1"), NODE)
    assert not managed_requested(argv("--params-file", str(g)), NODE)
    h = tmp_path / "renamed.yaml"
    h.write_text("/**/ctrl:\n  ros__parameters:\n    managed: true\n")
    assert managed_requested(argv("--params-file", str(h), "-r", "__node:=ctrl"), NODE)


def test_agrees_with_rclpy(tmp_path, ros_env):
    """What rclpy itself gives the node as the override of ``managed``, for the same argv."""
    import rclpy

    f = tmp_path / "p.yaml"
    f.write_text("/**/ssmr_controller:\n  ros__parameters:\n    managed: true\n")
    cases = [argv("-p", "managed:=true"), argv("--params-file", str(f)),
             argv("--params-file", str(f), "-p", "managed:=false"),
             argv("--params-file", str(f), "-r", "__node:=other"),
             argv("-p", "ssmr_controller:managed:=true"), argv()]
    for args in cases:
        ctx = rclpy.Context()
        rclpy.init(args=args, context=ctx)
        try:
            node = rclpy.create_node(NODE, context=ctx)
            over = node._parameter_overrides.get("managed")
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        assert managed_requested(args, NODE) == (over is not None and over.value is True), args
