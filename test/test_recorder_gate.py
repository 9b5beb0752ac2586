"""The simulator's start gate on the recorder node itself (``wait_recorder``).

Another reader of ``odom`` (a viewer, a bridge) is already subscribed when the simulator
starts; with ``wait_subscribers`` alone that reader would count as the recorder and the run
would start without it. With ``wait_recorder:=ssmr_record`` the simulator waits for that
node's subscriptions, and the bag has the run from t = 0.
"""

from __future__ import annotations

import re
import signal

from nav_msgs.msg import Odometry
from patience import patience
from rosbags.highlevel import AnyReader

from conftest import ROOT
from rosproc import Capture, start, stop

CONFIG = ROOT / "config" / "minitracker.yaml"


def _stamp(st) -> int:
    return st.sec * 1_000_000_000 + st.nanosec


def test_the_simulator_waits_for_the_recorder_not_for_any_reader(tmp_path, ros_env):
    cap = Capture({"odom": Odometry})  # the other reader, there before everything
    procs = []
    try:
        sim_log = tmp_path / "sim.log"
        sim = start("ssmr_sim.sim_node", "--ros-args", "--params-file", str(CONFIG),
                    "-p", "lockstep:=true", "-p", "duration:=2.0", "-p", "wait_subscribers:=1",
                    "-p", "wait_recorder:=ssmr_record", env=ros_env, log=sim_log)
        procs.append(sim)
        assert cap.wait_for(lambda: "the recorder ssmr_record (wait_recorder)"
                            in sim_log.read_text(errors="replace"), 60), sim_log.read_text()
        # Our reader is matched and counts for wait_subscribers, yet nothing was published.
        assert cap.wait_for(lambda: cap.node.count_publishers("/odom") == 1, 30)
        assert cap.msgs["odom"] == []

        bag = tmp_path / "bag"
        rec = start("ssmr_bag.recorder", "-o", str(bag), env=ros_env, log=tmp_path / "rec.log")
        procs.append(rec)
        ctrl = start("ssmr_control.controller_node", "--ros-args", "--params-file", str(CONFIG),
                     "-p", "lockstep:=true", "-p", "odom_timeout:=10.0", env=ros_env,
                     log=tmp_path / "ctrl.log")
        procs.append(ctrl)
        assert sim.wait(patience(180)) == 0, sim_log.read_text()
        published = int(re.search(r"(\d+) odometry", sim_log.read_text()).group(1))
        assert stop(rec, signal.SIGINT) == 0, (tmp_path / "rec.log").read_text()
        assert stop(ctrl, signal.SIGINT) == 0

        with AnyReader([bag]) as r:
            odom = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                    if c.topic == "/odom"]
        assert published == 101  # 2 s at 50 Hz, t = 0 and the end included
        assert len(odom) == published, (len(odom), published)
        assert _stamp(odom[0].header.stamp) == 0  # from t = 0
        assert [_stamp(m.header.stamp) for m in odom] == \
            [_stamp(m.header.stamp) for m in cap.msgs["odom"]]
    finally:
        for p in procs:
            stop(p)
        cap.close()
