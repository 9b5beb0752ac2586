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
