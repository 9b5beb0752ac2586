"""ROS 2 security, as far as it can be tested honestly without sros2 (not in the venv).

With ``ROS_SECURITY_ENABLE=true`` and ``ROS_SECURITY_STRATEGY=Enforce``, rcl refuses to
start a participant whose enclave has no keys in ``ROS_SECURITY_KEYSTORE``: the nodes then
end with exit code 2 and one line naming the enclave directory, no traceback. An encrypted,
access-controlled run needs a keystore made by ``ros2 security`` (docs/running.md, "Goals:
how far, and who may send them"); it is not faked here.
"""

import subprocess
import sys

import pytest
from patience import patience

from conftest import ROOT


@pytest.mark.parametrize("module,prog", [("ssmr_control.controller_node", "ssmr_controller"),
                                         ("ssmr_sim.sim_node", "ssmr_sim")])
def test_enforced_security_without_keys_refuses_to_start(ros_env, tmp_path, module, prog):
    env = dict(ros_env, ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce",
               ROS_SECURITY_KEYSTORE=str(tmp_path / "keystore"))
    p = subprocess.run([sys.executable, "-m", module, "--ros-args", "--enclave", "/ssmr/x"],
                       env=env, cwd=ROOT, capture_output=True, text=True, timeout=patience(60))
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: cannot start ROS:"), p.stderr
    assert "SECURITY ERROR" in lines[0]
    assert str(tmp_path / "keystore" / "enclaves" / "ssmr" / "x") in lines[0]
