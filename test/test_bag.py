"""ssmr_bag on bags written here without DDS: ours (BagWriter), rosbags' MCAP and sqlite3 ones.

The run in the bags is a short offline simulation, so ``report`` is checked against
compute_metrics on the very arrays that went into the bag.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from patience import patience
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ssmr_bag import cli as bagcli
from ssmr_bag.mcapfile import BagWriter, salvage
from ssmr_common.yaml_params import load_node_params
from ssmr_control.params import ControllerParams
from ssmr_sim.params import SimParams
from ssmr_study.experiment import load_params, simulate
from ssmr_study.metrics import RunData, compute_metrics

ROOT = Path(__file__).resolve().parents[1]
PARAMS = str(ROOT / "config" / "paper_gamma8.yaml")
T0 = 1_700_000_000_000_000_000  # ns: an epoch start, like a real bag
TS = get_typestore(Stores.ROS2_JAZZY)
RATE = 500.0


@pytest.fixture(scope="module")
def sim():
    ctrl, s = load_params([PARAMS])
    return simulate(ctrl, s, 2.0, RATE)


def _ns(t: float) -> int:
    return T0 + int(round(t * 1e9))


def _msgs(res, *, stamped=False, goal=None, state=True, wall_scale=1.0):
    """(topic, type, log time ns, message) of a run, in time order. ``wall_scale``: receive
    time per stamp time (a lock-step run recorded on the wall clock)."""
    M = TS.types
    Time, Header = M["builtin_interfaces/msg/Time"], M["std_msgs/msg/Header"]
    V3, Q = M["geometry_msgs/msg/Vector3"], M["geometry_msgs/msg/Quaternion"]
    P, Pose = M["geometry_msgs/msg/Point"], M["geometry_msgs/msg/Pose"]
    Tw = M["geometry_msgs/msg/Twist"]

    def hdr(t):
        ns = int(round(t * 1e9))
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="odom")

    def quat(th):
        return Q(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))

    out = []
    if goal is not None:
        g = M["geometry_msgs/msg/PoseStamped"](
            header=hdr(0.0),
            pose=Pose(position=P(x=goal[0], y=goal[1], z=0.0), orientation=quat(goal[2])))
        out.append(("/goal_pose", "geometry_msgs/msg/PoseStamped", _ns(0.0) - 1000, g))
    c = res.column
    for k, t in enumerate(c("t")):
        odom = M["nav_msgs/msg/Odometry"](
            header=hdr(t), child_frame_id="base_link",
            pose=M["geometry_msgs/msg/PoseWithCovariance"](
                pose=Pose(position=P(x=c("X")[k], y=c("Y")[k], z=0.0), orientation=quat(c("theta")[k])),
                covariance=np.zeros(36)),
            twist=M["geometry_msgs/msg/TwistWithCovariance"](
                twist=Tw(linear=V3(x=c("v_x")[k], y=c("v_y")[k], z=0.0),
                         angular=V3(x=0.0, y=0.0, z=c("omega")[k])),
                covariance=np.zeros(36)))
        out.append(("/odom", "nav_msgs/msg/Odometry", _ns(wall_scale * t), odom))
        tw = Tw(linear=V3(x=c("cmd_v_x")[k], y=0.0, z=0.0),
                angular=V3(x=0.0, y=0.0, z=c("cmd_omega")[k]))
        if stamped:
            out.append(("/cmd_vel", "geometry_msgs/msg/TwistStamped", _ns(wall_scale * t) + 1000,
                        M["geometry_msgs/msg/TwistStamped"](header=hdr(t), twist=tw)))
        else:
            out.append(("/cmd_vel", "geometry_msgs/msg/Twist", _ns(wall_scale * t) + 1000, tw))
        if state:
            st = M["std_msgs/msg/Float64MultiArray"](
                layout=M["std_msgs/msg/MultiArrayLayout"](
                    dim=[M["std_msgs/msg/MultiArrayDimension"](label="s,kappa,tau_s", size=3, stride=3)],
                    data_offset=0),
                data=np.array([c("s")[k], c("kappa")[k], c("tau_s")[k]]))
            out.append(("/controller_state", "std_msgs/msg/Float64MultiArray",
                        _ns(wall_scale * t) + 2000, st))
    return out


def write_ours(path, msgs, chunk_size=64 * 1024):
    w = BagWriter(path, chunk_size=chunk_size)
    topics = {}
    for topic, typ, t, msg in msgs:
        if topic not in topics:
            topics[topic] = w.add_topic(topic, typ, type_hash=TS.hash_rihs01(typ))
        w.write(topics[topic], t, bytes(TS.serialize_cdr(msg, typ)))
    w.close()
    return Path(path)


def write_rosbags(path, msgs, storage):
    with Writer(path, version=9, storage_plugin=storage) as w:
        conns = {}
        for topic, typ, t, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=TS)
            w.write(conns[topic], t, bytes(TS.serialize_cdr(msg, typ)))
    return Path(path)


def expected_metrics(res, goal, control_rate=RATE):
    ctrl, s = load_params([PARAMS])
    return compute_metrics(res.run_data(), goal, epsilon=ctrl.epsilon, k2=ctrl.k2, gamma=ctrl.gamma,
                           a=s.a, b=s.b, control_rate=control_rate)


def run_cli(capsys, *argv):
    code = bagcli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_metrics_close(got, want):
    assert got.keys() == want.keys()
    for k, v in want.items():
        if v is None or isinstance(v, int):
            assert got[k] == v, k
        else:
            assert got[k] == pytest.approx(v, rel=1e-6, abs=1e-6), k


@pytest.mark.slow
def test_report_matches_compute_metrics(tmp_path, sim, capsys):
    bag = write_ours(tmp_path / "run", _msgs(sim))
    code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json")
    assert code == 0, err
    rep = json.loads(out)
    want = expected_metrics(sim, tuple(load_node_params([PARAMS], "ssmr_controller")["goal"]))
    # tau_s came from controller_state, the command rate estimates the control rate
    assert rep["metrics"]["final_scaled_time"] == pytest.approx(sim.column("tau_s")[-1])
    assert rep["metrics"]["control_rate"] == pytest.approx(RATE, rel=1e-6)
    assert_metrics_close(rep["metrics"], want)
    assert rep["topics"] == {"odom": "/odom", "cmd": "/cmd_vel", "goal_pose": None,
                             "controller_state": "/controller_state"}
    # the table shows the same numbers
    code, out, _ = run_cli(capsys, "report", bag, "--params", PARAMS)
    assert code == 0 and "final_position_error" in out and "converged" in out


def test_goal_precedence(tmp_path, sim, capsys):
    plain = write_ours(tmp_path / "plain", _msgs(sim, state=False))
    with_goal = write_ours(tmp_path / "goal", _msgs(sim, goal=(0.5, -0.25, 1.0), state=False))
    params = tmp_path / "p.yaml"
    params.write_text("ssmr_controller:\n  ros__parameters:\n    goal: [0.1, 0.2, 0.3]\n"
                      "ssmr_sim:\n  ros__parameters:\n    a: 0.05\n")

    def goal_of(*argv):
        code, out, err = run_cli(capsys, "report", *argv, "--json")
        assert code == 0, err
        return json.loads(out)

    assert goal_of(plain)["goal"] == [0.0, 0.0, 0.0]
    assert goal_of(plain, "--params", params)["goal"] == pytest.approx([0.1, 0.2, 0.3])
    r = goal_of(plain, "--params", params, "--goal", "1", "2", "3")
    assert r["goal"] == [1.0, 2.0, 3.0] and r["a"] == 0.05 and r["b"] == SimParams().b
    r = goal_of(with_goal, "--params", params, "--goal", "1", "2", "3")
    assert r["goal"] == pytest.approx([0.5, -0.25, 1.0])
    assert r["metrics"]["final_scaled_time"] is None  # no controller_state in this bag
    ctrl = ControllerParams()
    want = compute_metrics(sim.run_data(), (0.5, -0.25, 1.0), epsilon=ctrl.epsilon, k2=ctrl.k2,
                           gamma=ctrl.gamma, a=0.05, b=SimParams().b, control_rate=RATE)
    want["final_scaled_time"] = None
    r = goal_of(with_goal, "--params", params)
    assert_metrics_close(r["metrics"], want)


def test_twist_stamped_sqlite_and_rosbags_mcap(tmp_path, sim, capsys):
    goal = (0.0, 0.0, 0.0)
    want = expected_metrics(sim, goal)
    bags = [
        write_ours(tmp_path / "stamped", _msgs(sim, stamped=True)),
        write_rosbags(tmp_path / "sqlite", _msgs(sim, stamped=True), StoragePlugin.SQLITE3),
        write_rosbags(tmp_path / "rmcap", _msgs(sim), StoragePlugin.MCAP),
    ]
    for bag in bags:
        code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json")
        assert code == 0, (bag, err)
        assert_metrics_close(json.loads(out)["metrics"], want)
    code, out, err = run_cli(capsys, "info", bags[1])
    assert code == 0, err
    assert "/cmd_vel" in out and "TwistStamped" in out and "sqlite3" in out


def test_info(tmp_path, sim, capsys):
    bag = write_ours(tmp_path / "run", _msgs(sim))
    code, out, err = run_cli(capsys, "info", bag, "--json")
    assert code == 0, err
    info = json.loads(out)
    n = len(sim.column("t"))
    assert info["messages"] == 3 * n
    assert info["duration"] == pytest.approx(2.0, abs=1e-5)
    by = {t["topic"]: t for t in info["topics"]}
    assert by["/odom"]["type"] == "nav_msgs/msg/Odometry" and by["/odom"]["count"] == n
    assert by["/cmd_vel"]["rate"] == pytest.approx(RATE, rel=1e-6)
    code, out, _ = run_cli(capsys, "info", bag)
    assert code == 0 and "/controller_state" in out and "500.0" in out


@pytest.mark.slow
def test_plot_one_and_several(tmp_path, sim, capsys):
    a = write_ours(tmp_path / "a", _msgs(sim))
    b = write_ours(tmp_path / "b", _msgs(sim, stamped=True, goal=(0, 0, 0)))
    for argv, name in (([a], "one.png"), ([a, b], "two.svg")):
        code, out, err = run_cli(capsys, "plot", *argv, "-o", tmp_path / name, "--params", PARAMS)
        assert code == 0, err
        assert (tmp_path / name).stat().st_size > 10_000
    assert (tmp_path / "one.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "two.svg").read_bytes()[:1000]


def test_export(tmp_path, sim, capsys):
    bag = write_ours(tmp_path / "run", _msgs(sim, stamped=True))
    code, out, err = run_cli(capsys, "export", bag, "--topics", "odom", "/cmd_vel",
                             "/controller_state", "-o", tmp_path / "csv")
    assert code == 0, err
    import csv

    rows = list(csv.DictReader(open(tmp_path / "csv" / "odom.csv")))
    header = list(rows[0])
    assert header[0] == "receive_time"
    assert "pose.pose.position.x" in header and "pose.covariance[35]" in header
    assert len(rows) == len(sim.column("t"))
    assert float(rows[7]["pose.pose.position.x"]) == pytest.approx(sim.column("X")[7])
    ns = _ns(sim.column("t")[7])
    assert rows[7]["receive_time"] == f"{ns // 10**9}.{ns % 10**9:09d}"
    cmd = list(csv.DictReader(open(tmp_path / "csv" / "cmd_vel.csv")))
    assert float(cmd[3]["twist.angular.z"]) == pytest.approx(sim.column("cmd_omega")[3])
    st = list(csv.DictReader(open(tmp_path / "csv" / "controller_state.csv")))
    assert st[0]["layout.dim[0].label"] == "s,kappa,tau_s"
    assert float(st[-1]["data[2]"]) == pytest.approx(sim.column("tau_s")[-1])


def _truncate(bag: Path, dst: Path, fraction: float) -> Path:
    dst.mkdir()
    src = next(bag.glob("*.mcap"))
    data = src.read_bytes()
    (dst / src.name).write_bytes(data[: int(len(data) * fraction)])
    return dst


def test_recover_truncated(tmp_path, sim, capsys):
    bag = write_ours(tmp_path / "run", _msgs(sim), chunk_size=16 * 1024)
    cut = _truncate(bag, tmp_path / "cut", 0.6)
    code, _, err = run_cli(capsys, "info", cut)
    assert code == 1 and "not finalized" in err and "ssmr_bag recover" in err
    code, out, err = run_cli(capsys, "recover", cut, "-o", tmp_path / "fixed")
    assert code == 0, err
    assert "recovered" in out and "cut short" in out
    code, out, err = run_cli(capsys, "info", tmp_path / "fixed", "--json")
    assert code == 0, err
    by = {t["topic"]: t["count"] for t in json.loads(out)["topics"]}
    n = len(sim.column("t"))
    assert 0 < by["/odom"] < n
    # what was recovered is the start of the run, every message intact
    code, out, err = run_cli(capsys, "export", tmp_path / "fixed", "--topics", "odom", "-o",
                             tmp_path / "csv")
    assert code == 0, err
    import csv

    xs = [float(r["pose.pose.position.x"]) for r in csv.DictReader(open(tmp_path / "csv" / "odom.csv"))]
    np.testing.assert_allclose(xs, sim.column("X")[: len(xs)])
    # the file cut at 60 % lost at most the last chunk(s) before the cut
    assert len(xs) > 0.4 * n
    assert salvage(next((tmp_path / "fixed").glob("*.mcap"))).stopped == ""


def _one_line_error(code, err):
    assert code == 1
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("ssmr_bag: "), err
    return lines[0]


def test_bad_input(tmp_path, sim, capsys):
    good = write_ours(tmp_path / "good", _msgs(sim))
    no_odom = write_ours(tmp_path / "noodom", [m for m in _msgs(sim) if m[0] != "/odom"])
    (tmp_path / "text.txt").write_text("hello\n")
    (tmp_path / "fake.mcap").write_bytes(b"not an mcap at all")
    (tmp_path / "empty").mkdir()
    cut = _truncate(good, tmp_path / "cut", 0.5)
    (cut / "metadata.yaml").write_text((good / "metadata.yaml").read_text())
    bad_params = tmp_path / "bad.yaml"
    bad_params.write_text("ssmr_controller:\n  ros__parameters:\n    gamma: -1.0\n")
    cases = [
        (("info", tmp_path / "missing"), "no such file"),
        (("info", tmp_path / "text.txt"), "not a rosbag2 bag"),
        (("info", tmp_path / "empty"), "no metadata.yaml"),
        (("info", tmp_path / "fake.mcap"), "cannot read"),
        (("report", cut), "truncated"),
        (("report", no_odom), "no odometry"),
        (("report", good, "--odom", "/nope"), "no topic /nope"),
        (("export", good, "--topics", "/nope", "-o", tmp_path / "x"), "no topic /nope"),
        (("report", good, "--params", bad_params), "gamma"),
        (("report", good, "--params", tmp_path / "absent.yaml"), "cannot read parameter file"),
        (("plot", good, "-o", tmp_path / "fig.txt"), ".png, .svg or .pdf"),
        (("recover", tmp_path / "text.txt"), "no MCAP file"),
        (("recover", tmp_path / "fake.mcap"), "not an MCAP file"),
    ]
    for argv, text in cases:
        code, _, err = run_cli(capsys, *argv)
        line = _one_line_error(code, err)
        assert text in line, (argv, line)


def test_cli_process_exit_codes(tmp_path):
    """As an executable: exit code 1, one line on stderr, no traceback."""
    (tmp_path / "text.txt").write_text("hello\n")
    p = subprocess.run([sys.executable, "-m", "ssmr_bag.cli", "report", str(tmp_path / "text.txt")],
                       capture_output=True, text=True, cwd=ROOT, timeout=patience(60))
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.strip().count("\n") == 0 and "not a rosbag2 bag" in p.stderr


def test_run_data_from_bag_is_the_run(tmp_path, sim):
    """The arrays read back are those written (times from the first odometry)."""
    bag = write_ours(tmp_path / "run", _msgs(sim))
    with bagcli.open_bag(bag) as reader:
        br = bagcli.load_run(reader, stamps="receive")
        header = bagcli.load_run(reader).run  # the default: the odometry stamps
    r: RunData = br.run
    want = sim.run_data()
    np.testing.assert_allclose(r.t, want.t, atol=1e-9)
    np.testing.assert_allclose(r.cmd_t, want.cmd_t + 1e-6, atol=1e-9)  # logged 1 us later
    np.testing.assert_allclose(header.t, want.t, atol=1e-9)
    np.testing.assert_allclose(header.cmd_t, want.cmd_t, atol=1e-9)  # its odometry's stamp
    for name in ("X", "Y", "v_x", "v_y", "omega", "cmd_v_x", "cmd_omega"):
        np.testing.assert_allclose(getattr(r, name), getattr(want, name), err_msg=name)
    np.testing.assert_allclose(np.cos(r.theta), np.cos(want.theta), atol=1e-12)
    assert br.control_rate == pytest.approx(RATE)


@pytest.mark.slow
def test_header_stamps(tmp_path, sim, capsys):
    """A run recorded on the wall clock at 1/3 speed: header stamps (the default) give the
    run's own times, receive stamps the recorder's."""
    goal = (0.0, 0.0, 0.0)
    want = expected_metrics(sim, goal)
    for stamped in (False, True):
        bag = write_ours(tmp_path / f"slow{stamped}", _msgs(sim, stamped=stamped, wall_scale=3.0))
        code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json",
                                 "--stamps", "receive")
        assert code == 0, err
        assert json.loads(out)["metrics"]["control_rate"] == pytest.approx(RATE / 3, rel=1e-6)
        for extra in ([], ["--stamps", "header"]):
            code, out, err = run_cli(capsys, "report", bag, "--params", PARAMS, "--json", *extra)
            assert code == 0, err
            rep = json.loads(out)
            assert rep["stamps"] == "header"
            assert_metrics_close(rep["metrics"], want)
    code, out, err = run_cli(capsys, "plot", bag, "--stamps", "header", "-o", tmp_path / "h.png")
    assert code == 0, err
