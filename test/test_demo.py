"""ssmr_demo end to end: three processes, a bag, and a report from it equal to the live run."""

import json

import pytest

from ssmr_launch.demo import main as demo_main
from ssmr_launch.demo import run_demo
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT

CONFIG = ROOT / "config" / "paper_gamma8.yaml"


def test_recorded_lockstep_run_reports_what_the_run_did(ros_env, tmp_path):
    rep = run_demo(CONFIG, tmp_path / "run", lockstep=True, duration=2.0)
    bag_metrics = rep["metrics"]
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == bag_metrics
    assert (tmp_path / "run" / "plot.png").stat().st_size > 10000
    # The same core and the same sampling offline: the bag holds the very same run.
    live = simulate(*load_params([str(CONFIG)]), 2.0, 2000.0).metrics
    for key in ("final_heading_error", "final_position_error", "max_abs_vx_omega",
                "max_abs_vx", "max_abs_omega", "max_abs_vy", "position_bound"):
        assert bag_metrics[key] == pytest.approx(live[key], rel=1e-9, abs=1e-12), key
    assert bag_metrics["samples"] == live["samples"] == 4001  # every odometry recorded
    assert bag_metrics["control_rate"] == pytest.approx(2000.0, rel=1e-3)
    # tau_s comes from the last controller_state; the answer to the very last odometry may
    # come after the run is over: one sample (kappa T <= 0.5 ms) of slack.
    assert bag_metrics["final_scaled_time"] == pytest.approx(live["final_scaled_time"], abs=6e-4)
    log = (tmp_path / "run" / "record.log").read_text()
    assert "Traceback" not in log
    # Recorded on sim time (--use-sim-time): the bag spans the run's own 2 s, and every
    # command is there (the controller keeps them all in lock-step).
    counts, span = _bag_counts(tmp_path / "run" / "bag")
    assert span <= 2.0 + 1e-3, span
    assert counts["/odom"] == counts["/controller_state"] == 4001
    assert counts["/cmd_vel"] >= 4001
    # ...and every tick of /clock, once. The recorder's readers keep all (reliable topics):
    # one that falls behind on a busy machine holds the writers back instead of dropping
    # samples (with keep-last 1000 it lost a few hundred, beside two busy loops).
    assert sorted(_clock_ticks(tmp_path / "run" / "bag")) == list(range(4001))


def _clock_ticks(bag) -> list[int]:
    """The /clock messages of a bag, in steps of 0.5 ms."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = [c for c in r.connections if c.topic == "/clock"]
        for conn, _, raw in r.messages(connections=conns):
            c = r.deserialize(raw, conn.msgtype).clock
            out.append(round((c.sec * 1_000_000_000 + c.nanosec) / 500_000))
    return out


def _bag_counts(bag):
    """(messages per topic, last log time in s) of a bag."""
    from collections import Counter

    from rosbags.highlevel import AnyReader

    counts, last = Counter(), 0
    with AnyReader([bag]) as r:
        for conn, t, _ in r.messages():
            counts[conn.topic] += 1
            last = max(last, t)
    return counts, last * 1e-9


def test_realtime_demo_settles_and_records_from_the_first_message(ros_env, tmp_path):
    """`ssmr_demo --realtime`: minitracker.yaml (50 Hz) for 20 s on the wall clock. It settles
    at 4.6 s from S1 on an idle machine; beside two busy loops and a parallel test, 8 s were
    once not enough (the nodes get a fraction of a core)."""
    out = tmp_path / "rt"
    assert demo_main(["--realtime", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["duration"] == pytest.approx(20.0) and m["samples"] == 1001
    counts, _ = _bag_counts(out / "bag")
    assert counts["/odom"] == 1001  # from the first message, t = 0, to the last
    from ssmr_study.metrics import converged

    assert converged(m, 0.05), m


def test_demo_refuses_bad_parameters(ros_env, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG.read_text().replace("gamma: 8.0", "gamma: -8.0"))
    assert demo_main(["--params", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "'gamma'" in capsys.readouterr().err
