"""Sweeps: the grid notation, refusals, and real Dask clusters (LocalCluster, a scheduler and
workers as processes, a worker killed, a sweep interrupted and resumed)."""

import json
import os
import shlex
import signal
import subprocess
import sys

import pytest
from patience import patience

from ssmr_study.experiment import load_params, main, simulate
from ssmr_study.results import read_table
from ssmr_study.runparams import BaseParams, Key, node_sections, parse_key
from ssmr_study.sweep import Plan, SweepError, parse_axis, run_dir_name

from conftest import ROOT
from daskproc import DaskProcesses, live_members, module_cluster, wait_until

PAPER = str(ROOT / "config" / "paper_gamma8.yaml")
#: 4 runs of 1 s: small enough for every test, two parameters of two nodes, a list value.
SMALL = ["--params", PAPER, "--duration", "1", "--sweep", "ssmr_controller.gamma=4,8",
         "--sweep", "ssmr_sim.initial_pose=[0,1,0],[0.5,0.5,1]", "--no-progress"]
#: 40 runs of 6 s, one per task: long enough to kill something in the middle of it (the
#: sweeps of these tests run the plain-Python path, SSMR_NUMBA=0 in ``cli`` and the
#: clusters: the compiled one finishes 40 runs before a signal lands).
LONG = ["--params", PAPER, "--duration", "6", "--sweep",
        "ssmr_controller.gamma=2,3,4,5,6,7,8,9,10,12", "--sweep",
        "ssmr_sim.initial_pose=[0,1,0],[0.5,0.5,1],[1,0,0],[-0.5,0.5,-1]", "--batch", "1",
        "--no-progress", "--flush-interval", "0.1"]
LONG_RUNS = 40
#: The same 40 runs of 20 s, for the tests that interrupt a sweep at its first row: in plain
#: Python the other 39 take 8 s of two workers, far more than a busy machine takes to show
#: that first row and deliver a signal (with 6 s runs, one suite in five beside two busy
#: loops saw the sweep end first). The resumed sweep runs compiled (the same rows).
SLOW = [("20" if a == "6" else a) for a in LONG]


#: ``python -m ssmr_study.experiment`` as a terminal's foreground job starts it: with Ctrl-C
#: at its default (KeyboardInterrupt). A suite started in the background of a script (``cmd
#: &``) has SIGINT ignored, and its children inherit that (Python then installs no handler).
_FOREGROUND = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler);"
               " sys.argv[0] = 'ssmr_experiment';"
               " runpy.run_module('ssmr_study.experiment', run_name='__main__', alter_sys=True)")


def cli(*args, compiled: bool = False, **kw) -> subprocess.Popen:
    env = dict(os.environ) if compiled else dict(os.environ, SSMR_NUMBA="0")
    return subprocess.Popen([sys.executable, "-c", _FOREGROUND, *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env, **kw)


def rows_of(out) -> list[dict]:
    return read_table(out / "results.parquet")


def n_rows(out) -> int:
    try:
        return len(rows_of(out))
    except OSError:
        return 0


@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    yield from module_cluster(tmp_path_factory)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The SMALL and LONG sweeps run in this process, without Dask: what every cluster
    must reproduce."""
    d = tmp_path_factory.mktemp("reference")
    assert main([*SMALL, "--out", str(d / "small"), "--workers", "0"]) == 0
    assert main([*LONG, "--out", str(d / "long"), "--workers", "0"]) == 0
    assert main([*SLOW, "--out", str(d / "slow"), "--workers", "0"]) == 0
    return {"small": rows_of(d / "small"), "long": rows_of(d / "long"),
            "slow": rows_of(d / "slow")}


# -- the notation ------------------------------------------------------------------------------

def test_sweep_values_are_a_yaml_flow_sequence():
    a = parse_axis("ssmr_sim.seed=0,1,2")
    assert (str(a.key), a.values) == ("ssmr_sim.seed", (0, 1, 2))
    a = parse_axis("ssmr_sim.initial_pose=[0,1,0], [1, 0, 0.5]")
    assert a.values == ((0.0, 1.0, 0.0), (1.0, 0.0, 0.5))
    a = parse_axis("gamma=4,8.5,1e-3")  # the old form; 1e-3 is a string to YAML 1.1
    assert (str(a.key), a.values) == ("ssmr_controller.gamma", (4.0, 8.5, 0.001))
    a = parse_axis("ssmr_controller.psi0[1]=1,3")
    assert a.key == Key("ssmr_controller", "psi0", 1) and a.values == (1.0, 3.0)
    assert parse_axis("ssmr_controller.scaling=paper,sqrt").values == ("paper", "sqrt")


def test_grid_is_the_product_and_element_overrides_edit_their_list():
    base = BaseParams.load([PAPER])
    plan = Plan(base, [parse_axis("gamma=4,8"), parse_axis("ssmr_controller.psi0[1]=1,3"),
                       parse_axis("ssmr_sim.seed=0,1,2")])
    pts = plan.points()
    assert len(pts) == plan.size() == 12
    assert pts[0] == {"ssmr_controller.gamma": 4.0, "ssmr_controller.psi0[1]": 1.0,
                      "ssmr_sim.seed": 0}
    assert pts[1]["ssmr_sim.seed"] == 1 and pts[-1]["ssmr_controller.gamma"] == 8.0
    assert len({plan.key(p) for p in pts}) == 12
    ctrl, sim = base.build(pts[-1])
    assert ctrl.psi0 == (load_params([PAPER])[0].psi0[0], 3.0) and sim.seed == 2
    assert run_dir_name(pts[-1]) == "gamma_8_psi01_3_seed_2"
    with pytest.raises(SweepError, match="swept twice"):
        Plan(base, [parse_axis("ssmr_controller.psi0=[1,2]"),
                    parse_axis("ssmr_controller.psi0[1]=1")])


def test_node_sections_follow_the_input_style(tmp_path):
    for style in ("", "/", "/**/", "/robot1/"):
        f = tmp_path / "p.yaml"
        f.write_text(f"{style}ssmr_controller:\n  ros__parameters:\n    gamma: 4.0\n")
        assert node_sections([f]) == {"ssmr_controller": f"{style}ssmr_controller",
                                      "ssmr_sim": f"{style}ssmr_sim"}


def test_bad_sweep_values_are_refused_before_anything_runs(tmp_path):
    """Exit code 2, one line naming the parameter, nothing written, Dask not even imported."""
    cases = {
        "ssmr_controller.gamma=4,-1": ["'gamma'", "-1", "> 0"],
        "ssmr_controller.psi0[0]=1,0.01": ["psi0", "0.01", "epsilon[0]"],  # psi0 > epsilon
        "ssmr_sim.initial_pose=[0,1,0],[0,1]": ["initial_pose", "3"],
        "ssmr_sim.nosuch=1": ["ssmr_sim.nosuch", "unknown parameter"],
        "ssmr_robot.gamma=1": ["ssmr_robot.gamma", "ssmr_controller.NAME"],
        "ssmr_controller.gamma=4,4": ["gamma", "twice"],
        "ssmr_controller.gamma": ["--sweep expects"],
    }
    code = (
        "import json, sys\n"
        "from ssmr_study.experiment import main\n"
        "out = []\n"
        f"for i, s in enumerate({list(cases)!r}):\n"
        f"    rc = main(['--params', {PAPER!r}, '--duration', '1', '--sweep', s,"
        f" '--seeds', '2', '--out', {str(tmp_path)!r} + f'/o{{i}}'])\n"
        "    out.append(rc)\n"
        "print(json.dumps([out, [m for m in ('distributed', 'dask', 'pyarrow', 'optuna')"
        " if m in sys.modules]]))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=patience(120))
    codes, imported = json.loads(r.stdout.strip().splitlines()[-1])
    assert codes == [2] * len(cases), r.stderr
    assert imported == []
    lines = r.stderr.strip().splitlines()
    assert len(lines) == len(cases) and "Traceback" not in r.stderr, r.stderr
    for line, words in zip(lines, cases.values()):
        assert line.startswith("ssmr_experiment: "), line
        for w in words:
            assert w in line, (w, line)
    assert list(tmp_path.iterdir()) == []


def test_a_single_run_imports_no_sweep_machinery():
    code = ("import sys\nimport ssmr_study.experiment, ssmr_control.controller_node,"
            " ssmr_sim.sim_node\n"
            "print([m for m in ('distributed', 'dask', 'pyarrow', 'optuna', 'tqdm')"
            " if m in sys.modules])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=patience(60))
    assert r.stdout.strip() == "[]", r.stderr


# -- in this process, and on real clusters -------------------------------------------------------

def test_rows_hold_the_swept_values_and_the_runs_metrics(reference):
    rows = reference["small"]
    assert len(rows) == 4
    base = BaseParams.load([PAPER])
    for r in rows:
        point = {"ssmr_controller.gamma": r["ssmr_controller.gamma"],
                 "ssmr_sim.initial_pose": r["ssmr_sim.initial_pose"]}
        ctrl, sim = base.build(point)
        m = simulate(ctrl, sim, 1.0).metrics
        assert r["error"] is None
        assert {k: r[k] for k in m} == m
    assert [(r["ssmr_controller.gamma"], r["ssmr_sim.initial_pose"]) for r in rows] == [
        (4.0, [0.0, 1.0, 0.0]), (4.0, [0.5, 0.5, 1.0]), (8.0, [0.0, 1.0, 0.0]),
        (8.0, [0.5, 0.5, 1.0])]


@pytest.mark.dask
def test_local_cluster_with_two_workers_equals_the_serial_run(tmp_path, reference):
    from ssmr_study.experiment import run_point
    from ssmr_study.sweep import Cluster, run_sweep

    plan = Plan(BaseParams.load([PAPER]), [parse_axis("ssmr_controller.gamma=4,8"),
                                           parse_axis("ssmr_sim.initial_pose=[0,1,0],[0.5,0.5,1]")],
                duration=1.0)
    with Cluster(workers=2) as cluster:
        assert cluster.n_workers == 2
        assert cluster.cluster is not None  # embedded
        res = run_sweep(plan, tmp_path, run_point, cluster=cluster, batch=1, progress=False)
        assert len(set(cluster.client.run(os.getpid).values())) == 2
        # The workers allocate as this process does (ssmr_study.dask_setup.SWEEP_CONFIG), and
        # keep Dask's other settings of their environment.
        env = cluster.client.run(lambda: {k: os.environ.get(k) for k in
                                          ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")})
        assert list(env.values()) == [{"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1"}] * 2
    assert (res.total, res.ran, res.failed, res.interrupted) == (4, 4, [], False)
    assert rows_of(tmp_path) == reference["small"]


def test_csv_table_reads_back_equal(tmp_path, reference):
    assert main([*SMALL, "--out", str(tmp_path), "--workers", "0", "--format", "csv"]) == 0
    assert read_table(tmp_path / "results.csv") == reference["small"]
    # And resumes from it: nothing left to run.
    assert main([*SMALL, "--out", str(tmp_path), "--workers", "0", "--format", "csv"]) == 0


@pytest.mark.dask
def test_scheduler_and_worker_processes_give_the_local_results(tmp_path, processes, reference):
    p = cli(*SMALL, "--out", str(tmp_path), "--scheduler", processes.address)
    out, err = p.communicate(timeout=patience(180))
    assert p.returncode == 0, err
    assert rows_of(tmp_path) == reference["small"]


@pytest.mark.dask
def test_a_worker_killed_mid_sweep_loses_no_result(tmp_path, reference):
    """Two workers without a nanny: the killed one stays dead, its tasks must run on the other."""
    cluster = DaskProcesses(tmp_path / "dask", workers=2, nanny=False)
    p = None
    try:
        pids = cluster.worker_pids()
        victim = next(iter(pids))
        p = cli(*LONG, "--out", str(tmp_path / "out"), "--scheduler", cluster.address)
        # The victim is running a task of the sweep.
        assert wait_until(lambda: cluster.client.processing().get(victim), 120), \
            p.stderr.read() if p.poll() is not None else "no task on the victim"
        os.kill(pids[victim], signal.SIGKILL)
        running, partial = p.poll() is None, n_rows(tmp_path / "out")
        out, err = p.communicate(timeout=patience(300))
        assert p.returncode == 0, err
        assert running and partial < LONG_RUNS  # killed in the middle of the sweep
        assert wait_until(lambda: cluster.n_workers() == 1, 60)
        assert rows_of(tmp_path / "out") == reference["long"]
    finally:
        if p is not None and p.poll() is None:
            p.kill()
            p.communicate()
        cluster.close()


@pytest.mark.dask
def test_an_interrupted_sweep_resumes_without_running_anything_twice(tmp_path, reference):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) on the embedded
    LocalCluster: the table is written, every process ends, no traceback; the same command
    then runs only what is missing."""
    out = tmp_path / "out"
    args = [*SLOW, "--out", str(out), "--workers", "2"]
    p = cli(*args)
    try:
        # At the first row: the sweep has most of its runs ahead of it (on a busy machine
        # the first rows can show in a burst, and 40 plain-Python runs take some 10 s).
        assert wait_until(lambda: n_rows(out) >= 1 or p.poll() is not None, 180)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=patience(120))
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err, err
    assert wait_until(lambda: not live_members(p.pid), 60), live_members(p.pid)
    first = rows_of(out)
    done = len(first)
    assert 1 <= done < LONG_RUNS
    p = cli(*args, compiled=True)
    _, err = p.communicate(timeout=patience(300))
    assert p.returncode == 0, err
    assert f"resuming: {done} of {LONG_RUNS} runs already in" in err
    assert f"{LONG_RUNS - done} to run" in err
    rows = rows_of(out)
    assert rows == reference["slow"]
    assert [r for r in rows if r in first] == first  # the first runs kept, as they were


@pytest.mark.dask
def test_a_killed_client_leaves_a_readable_table_and_resumes(tmp_path, processes, reference):
    out = tmp_path / "out"
    args = [*SLOW, "--out", str(out), "--scheduler", processes.address]
    p = cli(*args)
    try:
        # At the first row: the sweep has most of its runs ahead of it (on a busy machine
        # the first rows can show in a burst, and 40 plain-Python runs take some 10 s).
        assert wait_until(lambda: n_rows(out) >= 1 or p.poll() is not None, 180)
        os.kill(p.pid, signal.SIGKILL)
        p.communicate(timeout=patience(60))
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    done = len(rows_of(out))  # readable after a kill -9
    assert 1 <= done < LONG_RUNS
    p = cli(*args)
    _, err = p.communicate(timeout=patience(300))
    assert p.returncode == 0, err
    assert f"resuming: {done} of {LONG_RUNS}" in err
    assert rows_of(out) == reference["slow"]


def test_another_sweep_in_the_same_directory_is_refused(tmp_path):
    assert main([*SMALL, "--out", str(tmp_path), "--workers", "0"]) == 0
    p = cli(*SMALL, "--out", str(tmp_path), "--workers", "0", "--set", "ssmr_controller.k1=4")
    _, err = p.communicate(timeout=patience(120))
    assert p.returncode == 2 and "holds another sweep" in err and "ssmr_controller.k1" in err
    assert main([*SMALL, "--out", str(tmp_path), "--workers", "0", "--overwrite", "--set",
                 "ssmr_controller.k1=4"]) == 0


@pytest.mark.slow
def test_plot_of_a_metric_over_one_or_two_parameters(tmp_path, reference):
    assert main([*SMALL, "--out", str(tmp_path), "--workers", "0"]) == 0
    assert main(["plot", str(tmp_path), "--metric", "final_position_error", "--x", "gamma"]) == 0
    assert (tmp_path / "plot_final_position_error_ssmr_controller-gamma.png").stat().st_size > 5000
    f = tmp_path / "heat.png"
    assert main(["plot", str(tmp_path), "--metric", "path_length", "--x", "gamma", "--y",
                 "ssmr_sim.initial_pose", "-o", str(f)]) == 0
    assert f.stat().st_size > 5000
    assert main(["plot", str(tmp_path), "--metric", "nosuch", "--x", "gamma"]) == 2
    assert main(["plot", str(tmp_path), "--x", "ssmr_controller.k1"]) == 2


def test_parse_key_names_the_bad_part():
    with pytest.raises(ValueError, match="index out of range"):
        parse_key("ssmr_controller.psi0[2]")
    with pytest.raises(ValueError, match="not a list"):
        parse_key("ssmr_controller.gamma[0]")


@pytest.mark.parametrize("n, workers", [(10000, 2), (1000, 2), (1000, 1), (64, 2), (7, 3), (1, 1)])
def test_guided_batches_cover_every_run_once_and_shrink_to_the_end(n, workers):
    from ssmr_study.sweep import MAX_BATCH, MIN_BATCH, batch_sizes

    sizes = batch_sizes(n, workers)
    assert sum(sizes) == n and all(1 <= b <= MAX_BATCH for b in sizes)
    assert sizes == sorted(sizes, reverse=True)  # the large tasks first, the small at the end
    assert all(b >= min(MIN_BATCH, n // (16 * workers)) for b in sizes[:-1])
    if n >= 1000:  # a large sweep: few tasks, yet the last ones small
        assert len(sizes) < n / 30 and sizes[-2] <= MIN_BATCH
    assert batch_sizes(10, workers, batch=3) == [3, 3, 3, 1]


def test_the_sweep_settings_reach_dask_through_the_environment():
    """What ``python -m ssmr_study.dask_setup`` exports, a ``dask worker`` reads as the
    embedded cluster's settings."""
    from ssmr_study.dask_setup import SWEEP_CONFIG, environment

    out = subprocess.run(
        [sys.executable, "-m", "ssmr_study.dask_setup"], capture_output=True, text=True,
        check=True, cwd=ROOT).stdout
    env = dict(shlex.split(line.removeprefix("export "))[0].split("=", 1)
               for line in out.splitlines())
    assert env == environment()
    code = ("import json, dask, distributed; print(json.dumps({k: dask.config.get(k) for k in "
            f"{sorted(SWEEP_CONFIG)!r}}}))")
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, **env}).stdout
    assert json.loads(got) == SWEEP_CONFIG
    assert json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                     text=True, check=True).stdout) != SWEEP_CONFIG
    # The nannies' environment of workers is merged into, not replaced: only the malloc
    # setting is unset.
    spawn = ("import json, dask, distributed; "
             "print(json.dumps(dask.config.get('distributed.nanny.pre-spawn-environ')))")
    got = json.loads(subprocess.run([sys.executable, "-c", spawn], capture_output=True,
                                    text=True, check=True, env={**os.environ, **env}).stdout)
    assert got["MALLOC_TRIM_THRESHOLD_"] is None and got["OMP_NUM_THREADS"] == 1
