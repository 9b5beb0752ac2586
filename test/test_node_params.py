"""Node parameters: declared with descriptors and ranges, validated as a whole at run time."""

import math

import pytest
import rclpy
from patience import patience
from rclpy.parameter import Parameter

from ssmr_control.controller_node import ControllerNode
from ssmr_control.params import CONTROLLER_SPEC
from ssmr_sim.params import SIM_SPEC
from ssmr_sim.sim_node import SimNode


@pytest.fixture
def ctx(ros_env):
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


def _node(cls, ctx, overrides=()):
    return cls(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides])


def test_descriptors_carry_description_and_range(ctx):
    node = _node(ControllerNode, ctx)
    try:
        d = node.describe_parameter("gamma")
        assert "Gamma" in d.description
        assert d.floating_point_range and d.floating_point_range[0].from_value == 0.0
        assert "> 0" in d.additional_constraints
        assert node.describe_parameter("stamped").read_only
        assert set(CONTROLLER_SPEC.params) <= set(node.list_parameters([], 0).names)
    finally:
        node.destroy_node()


def test_runtime_change_validated_and_applied(ctx):
    node = _node(ControllerNode, ctx)
    try:
        r = node.set_parameters([Parameter("gamma", value=20.0)])[0]
        assert r.successful
        assert node.stab.params.gamma == 20.0
        r = node.set_parameters([Parameter("gamma", value=-1.0)])[0]
        assert not r.successful and "gamma" in r.reason and "Min: 0.0" in r.reason  # by rclpy
        for name, value, needle in (("gamma", 0.0, "> 0"), ("xi0", [1.0, 1.0], "unit"),
                                    ("psi0", [0.01, 2.0], "psi0[0]"),
                                    ("epsilon", [0.1, 0.1], "list of 3"),
                                    ("scaling", "cubic", "one of")):
            r = node.set_parameters([Parameter(name, value=value)])[0]
            assert not r.successful and needle in r.reason and f"'{name}'" in r.reason
        assert node.stab.params.gamma == 20.0  # unchanged by the refused values
        assert node.get_parameter("gamma").value == 20.0
        r = node.set_parameters([Parameter("stamped", value=True)])[0]
        assert not r.successful  # read-only: the publisher type is fixed at start
        # an int where a float is declared is accepted (YAML writes 8 for 8.0)
        assert node.set_parameters([Parameter("gamma", value=8)])[0].successful
        assert node.stab.params.gamma == 8.0
    finally:
        node.destroy_node()


def test_new_goal_parameter_restarts_the_oscillator(ctx):
    node = _node(ControllerNode, ctx)
    try:
        node.stab.tau_s = 3.0
        node.stab.xi1, node.stab.xi2 = 1.0, 0.0
        assert node.set_parameters([Parameter("goal", value=[1.0, 2.0, 0.5])])[0].successful
        assert node.stab.params.goal == (1.0, 2.0, 0.5)
        assert node.stab.tau_s == 0.0 and (node.stab.xi1, node.stab.xi2) == (0.0, -1.0)
    finally:
        node.destroy_node()


def test_sim_parameters(ctx):
    node = _node(SimNode, ctx, [("initial_pose", [1.0, 2.0, 0.5]), ("mu", [1, 1, 1, 1])])
    try:
        st = node.plant.state
        assert (st.X, st.Y, st.theta) == (1.0, 2.0, 0.5)
        assert node.params.obj.mu == (1.0, 1.0, 1.0, 1.0)
        r = node.set_parameters([Parameter("mass", value=-2.0)])[0]
        assert not r.successful and "mass" in r.reason
        assert node.set_parameters([Parameter("friction", value="tanh")])[0].successful
        assert node.plant.friction == "tanh"
        assert (node.plant.state.X, node.plant.state.Y) == (1.0, 2.0)  # state kept
        assert set(SIM_SPEC.params) <= set(node.list_parameters([], 0).names)
        assert not node.set_parameters([Parameter("lockstep", value=True)])[0].successful
    finally:
        node.destroy_node()


def test_startup_refusal_names_the_parameter(ctx):
    from ssmr_common.params import ParameterError

    with pytest.raises(ParameterError, match="'k1'"):
        _node(ControllerNode, ctx, [("k1", 0.0)])
    with pytest.raises(ParameterError, match="'goal'"):
        _node(ControllerNode, ctx, [("goal", [0.0, math.nan, 0.0])])


def test_types_stay_those_declared(ctx):
    """`ros2 param set ... gamma 4` sends an integer: gamma stays a double."""
    node = _node(ControllerNode, ctx, [("gamma", 9), ("goal", [1, 2, 0])])
    try:
        double = Parameter.Type.DOUBLE
        assert node.get_parameter("gamma").type_ == double  # 9 from a file or -p
        assert node.get_parameter("goal").type_ == Parameter.Type.DOUBLE_ARRAY
        assert node.set_parameters([Parameter("gamma", value=4)])[0].successful
        assert node.get_parameter("gamma").type_ == double
        assert node.get_parameter("gamma").value == 4.0
        assert node.describe_parameter("gamma").type == double.value
        # a value of another type is refused, and leaves the declared type
        r = node.set_parameters([Parameter("gamma", value="four")])[0]
        assert not r.successful and "'gamma'" in r.reason and "number" in r.reason
        assert node.describe_parameter("gamma").type == double.value
        assert node.set_parameters([Parameter("goal", value=[3, 4, 1])])[0].successful
        assert node.get_parameter("goal").type_ == Parameter.Type.DOUBLE_ARRAY
        assert list(node.get_parameter("goal").value) == [3.0, 4.0, 1.0]
    finally:
        node.destroy_node()
    sim = _node(SimNode, ctx, [("seed", 3.0)])
    try:
        assert sim.get_parameter("seed").type_ == Parameter.Type.INTEGER
        r = sim.set_parameters([Parameter("seed", value=2.5)])[0]
        assert not r.successful and "integer" in r.reason
        assert sim.describe_parameter("seed").type == Parameter.Type.INTEGER.value
    finally:
        sim.destroy_node()


def test_misspelt_parameter_is_reported_with_the_closest_name(ctx, capfd):
    node = _node(ControllerNode, ctx, [("gama", 4.0), ("use_sim_time", False)])
    node.destroy_node()
    err = capfd.readouterr().err
    assert "'gama'" in err and "did you mean 'gamma'" in err
    assert "use_sim_time" not in err  # rclpy's own


def _run_node(module, *args, env):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", module, *args], env=env, capture_output=True,
                          text=True, timeout=patience(60))


@pytest.mark.parametrize("module", ["ssmr_control.controller_node", "ssmr_sim.sim_node"])
def test_command_line_help_and_errors(ros_env, tmp_path, module):
    r = _run_node(module, "--help", env=ros_env)
    assert r.returncode == 0 and r.stdout.startswith("usage: ros2 run ssmr_stabilizer")
    assert "--params-file" in r.stdout and "odom_frame" in r.stdout
    for args, needle in (
            (["--ros-args", "--params-file", str(tmp_path / "nope.yaml")], "no such file"),
            (["--ros-args", "--params-file", str(tmp_path)], "is a directory"),
            (["--ros-args", "-p", "gamma:=[1"], "parameter override rule"),
            (["--ros-args", "--bogus"], "unknown ROS arguments: --bogus"),
            (["--frobnicate"], "unknown argument --frobnicate")):
        r = _run_node(module, *args, env=ros_env)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "error:" in lines[0], (args, lines)


def test_clock_only_from_the_root_namespace_unless_asked(ctx):
    """Two simulators in two namespaces must not both drive the global /clock."""
    cases = [("/", (), True), ("/robot1", (), False), ("/robot1", [("publish_clock", True)], True),
             ("/", [("publish_clock", False)], False)]
    for ns, overrides, publishes in cases:
        node = SimNode(context=ctx, namespace=ns,
                       parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
        try:
            assert (node.clock_pub is not None) == publishes, (ns, overrides)
        finally:
            node.destroy_node()


def test_diagnostics_status_names_the_namespace(ctx):
    import types

    node = ControllerNode(context=ctx, namespace="/robot1")
    sent = []
    node.diag_pub = types.SimpleNamespace(publish=sent.append)  # what it would publish
    try:
        node._publish_diagnostics()
        assert sent[0].status[0].name == "robot1/ssmr_controller: stabilizer"
    finally:
        node.destroy_node()
