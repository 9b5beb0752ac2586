"""Every parameter of both nodes: bad values are refused at start-up and at run time."""

import pytest
import rclpy
from rclpy.parameter import Parameter

from ssmr_common.params import ParameterError
from ssmr_control.controller_node import ControllerNode
from ssmr_control.params import CONTROLLER_SPEC
from ssmr_sim.params import SIM_SPEC
from ssmr_sim.sim_node import SimNode

pytestmark = pytest.mark.ros


def bad_values(p):
    """Values the spec must refuse: out of range, wrong type, wrong length."""
    kind = p.kind
    if kind == "bool":
        return ["yes", 1.5]
    if kind == "str":
        return [3.0] + (["bogus"] if p.choices else [])
    if kind == "float_list":
        out = [[1.0] * ((p.length or 1) + 1), ["a"] * (p.length or 1)]
        if p.lo is not None:
            out.append([p.lo - 1.0] * (p.length or 1))
        return out
    out = ["text"]
    if p.lo is not None:
        out.append(p.lo if p.lo_open else p.lo - 1)
    if p.hi is not None:
        out.append(p.hi * 2 + 1)
    return out


CASES = [(cls, spec, p.name, v) for cls, spec in ((ControllerNode, CONTROLLER_SPEC),
                                                  (SimNode, SIM_SPEC))
         for p in spec for v in bad_values(p)]
CASES += [(ControllerNode, CONTROLLER_SPEC, "xi0", [0.6, 0.6]),
          (ControllerNode, CONTROLLER_SPEC, "psi0", [0.04, 2.0])]


@pytest.fixture(scope="module")
def ctx():
    import os

    from conftest import unique_domain_id

    os.environ["ROS_DOMAIN_ID"] = str(unique_domain_id())
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


@pytest.mark.parametrize("cls,spec,name,value", CASES,
                         ids=[f"{c.__name__}-{n}-{v!r}" for c, _, n, v in CASES])
def test_refused_at_startup(ctx, cls, spec, name, value):
    with pytest.raises(ParameterError) as info:
        cls(context=ctx, parameter_overrides=[Parameter(name, value=value)])
    assert info.value.name == name
    assert f"parameter '{name}'" in str(info.value)


@pytest.fixture(scope="module")
def nodes(ctx):
    made = {ControllerNode: ControllerNode(context=ctx), SimNode: SimNode(context=ctx)}
    yield made
    for n in made.values():
        n.destroy_node()


@pytest.mark.parametrize("cls,spec,name,value", CASES,
                         ids=[f"{c.__name__}-{n}-{v!r}" for c, _, n, v in CASES])
def test_refused_at_runtime_without_change(nodes, cls, spec, name, value):
    node = nodes[cls]
    before = node.get_parameter(name).value
    typed_before = node.params.obj
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert name in result.reason or "read-only" in result.reason.lower()
    after = node.get_parameter(name).value
    assert (list(after) if isinstance(after, (list, tuple)) or hasattr(after, "tolist")
            else after) == (list(before) if hasattr(before, "__len__")
                            and not isinstance(before, str) else before)
    assert node.params.obj == typed_before
