"""Parameters are validated into typed objects; a bad value names the parameter and range."""

import math

import pytest

from ssmr_common.params import ParameterError
from ssmr_common.yaml_params import load_node_params
from ssmr_control.params import CONTROLLER_SPEC, ControllerParams, position_bound
from ssmr_sim.params import SIM_SPEC, SimParams

from conftest import ROOT


def test_paper_configs_load():
    for name, gamma in (("paper_gamma8.yaml", 8.0), ("paper_gamma40.yaml", 40.0)):
        path = ROOT / "config" / name
        c = ControllerParams.from_dict(load_node_params([path], "ssmr_controller"))
        s = SimParams.from_dict(load_node_params([path], "ssmr_sim"))
        assert c.gamma == gamma
        assert (c.k1, c.k2, c.rho) == (5.0, 5.0, 10.0)
        assert c.psi0 == pytest.approx((math.pi / 2, 2.0))
        assert c.xi0 == (0.0, -1.0)
        assert s.initial_pose == (0.0, 1.0, 0.0)
        assert s.mu == (1.0, 1.0, 0.8, 0.8)


@pytest.mark.parametrize(
    "name,value,needle",
    [
        ("gamma", 0.0, "> 0"),
        ("gamma", -1.0, "> 0"),
        ("gamma", "big", "number"),
        ("rho", math.nan, "finite"),
        ("epsilon", [0.05, 0.05], "list of 3"),
        ("epsilon", [0.05, 0.0, 0.05], ">= 1e-06"),
        ("k1", 2e4, "<= 10000"),  # beyond, the arithmetic of (32)-(33) can overflow
        ("xi0", [1.0, 1.0], "unit vector"),
        ("psi0", [0.01, 2.0], "psi0[0] must be > epsilon[0]"),
        ("scaling", "cubic", "one of 'paper', 'sqrt', 'none'"),
        ("v_max", -1.0, ">= 0"),
        ("nonsense", 1.0, "unknown parameter"),
    ],
)
def test_controller_params_refused(name, value, needle):
    with pytest.raises(ParameterError) as info:
        ControllerParams.from_dict({name: value})
    assert info.value.name == name
    assert needle in str(info.value)
    assert f"'{name}'" in str(info.value)


@pytest.mark.parametrize(
    "name,value", [("a", 0.0), ("mass", -1.0), ("mu", [1, 1, 1]), ("friction", "viscous"),
                   ("step_rate", 0.0), ("initial_pose", [0, 0, math.inf])],
)
def test_sim_params_refused(name, value):
    with pytest.raises(ParameterError, match=name):
        SimParams.from_dict({name: value})


def test_every_spec_default_is_valid():
    CONTROLLER_SPEC.validate({})
    SIM_SPEC.validate({})
    ControllerParams()
    SimParams()


def test_position_bound_values():
    # (46) as printed, with |x3| <= sqrt(eps3/(2 k2)), and with the corrected sqrt(eps3/k2).
    assert position_bound((0.05, 0.05, 0.05), 5.0, corrected=False) == pytest.approx(0.0620, abs=1e-4)
    assert position_bound((0.05, 0.05, 0.05), 5.0) == pytest.approx(0.0716, abs=1e-4)


# -- parameter files: the offline loader reads what the nodes read ---------------------------

_FILES = {
    "a.yaml": """
/**/ssmr_sim:
  ros__parameters: {a: 2.0, b: 2.0, nested: {x: 1.0}}
/**:
  ros__parameters: {a: 1.0, c: 1.0}
ssmr_sim:
  ros__parameters: {d: 3.0}
/robot1/ssmr_sim:
  ros__parameters: {e: 4.0}
/*/ssmr_sim:
  ros__parameters: {f: 5.0}
robot2:
  ssmr_sim:
    ros__parameters: {g: 6.0}
""",
    "b.yaml": """
/ssmr_sim:
  ros__parameters: {d: 30.0}
"**":
  ros__parameters: {a: 10.0, c: 10.0}
/**/ssmr_sim:
  ros__parameters: {b: 20.0}
""",
}


def _rclpy_overrides(files, node, namespace):
    """What rclpy itself gives the node from ``--params-file`` of ``files`` (no DDS)."""
    import rclpy
    from rclpy.node import Node

    ctx = rclpy.Context()
    args = ["--ros-args"] + [a for f in files for a in ("--params-file", str(f))]
    rclpy.init(args=args, context=ctx)
    try:
        n = Node(node, namespace=namespace, context=ctx, start_parameter_services=False)
        try:
            return {k: v.value for k, v in n._parameter_overrides.items()}
        finally:
            n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("order", [("a.yaml",), ("b.yaml",), ("a.yaml", "b.yaml"),
                                   ("b.yaml", "a.yaml")])
@pytest.mark.parametrize("namespace", ["/", "/robot1", "/robot2", "/fleet/robot1"])
def test_yaml_sections_are_picked_as_rclpy_picks_them(tmp_path, ros_env, order, namespace):
    for name, text in _FILES.items():
        (tmp_path / name).write_text(text)
    files = [tmp_path / f for f in order]
    want = _rclpy_overrides(files, "ssmr_sim", namespace)
    assert want  # every case matches some section
    assert load_node_params(files, "ssmr_sim", namespace) == want


def test_shipped_configs_apply_in_any_namespace(tmp_path, ros_env):
    path = ROOT / "config" / "minitracker.yaml"
    for ns in ("/", "/robot1", "/a/b"):
        got = _rclpy_overrides([path], "ssmr_sim", ns)
        assert got["odom_rate"] == 50.0 and got["model"] == "dynamic"
        assert load_node_params([path], "ssmr_sim", ns) == got
        assert _rclpy_overrides([path], "ssmr_controller", ns)["v_max"] == 0.3


def test_old_style_and_wildcard_files_still_load(tmp_path):
    from ssmr_study.experiment import load_params

    (tmp_path / "old.yaml").write_text(
        "ssmr_controller:\n  ros__parameters: {gamma: 20.0}\n"
        "ssmr_sim:\n  ros__parameters: {odom_rate: 100.0}\n")
    # one /** section for both nodes, and rclpy's own use_sim_time: each node takes its own
    (tmp_path / "all.yaml").write_text(
        "/**:\n  ros__parameters: {use_sim_time: true, gamma: 30.0, odom_rate: 200.0,"
        " qos_overrides: {/odom: {publisher: {depth: 5}}}}\n")
    ctrl, sim = load_params([str(tmp_path / "old.yaml")])
    assert (ctrl.gamma, sim.odom_rate) == (20.0, 100.0)
    ctrl, sim = load_params([str(tmp_path / "all.yaml")])
    assert (ctrl.gamma, sim.odom_rate) == (30.0, 200.0)
    # a misspelt name in a section of the node is refused, with the name it resembles
    (tmp_path / "typo.yaml").write_text("/**/ssmr_controller:\n  ros__parameters: {gama: 4.0}\n")
    with pytest.raises(ParameterError, match="'gama'.*'gamma'"):
        load_params([str(tmp_path / "typo.yaml")])
