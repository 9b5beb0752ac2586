"""The outputs of one run of ``ssmr_experiment``: trajectory.parquet to the bit; plot.png, its
envelopes drawn in place of every sample, the figure drawn by the process the command forks
at start-up (ssmr_study/plot_process.py) as it is drawn in process, and its errors.

Every fork happens in a fresh ``python`` process, never in pytest's own (its threads)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from patience import patience

from ssmr_study import plotting
from ssmr_study.experiment import load_params, main, simulate
from ssmr_study.plot_process import wanted

from conftest import ROOT

CONFIG = ROOT / "config" / "paper_gamma8.yaml"
RUN = ["--params", str(CONFIG), "--duration", "1", "--control-rate", "500"]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))


#: A script's start: ssmr_experiment's entry point, counting the processes forked to draw.
_COUNTING = textwrap.dedent("""
    import os, sys
    from ssmr_study import experiment_cli, plot_process as pp
    started, orig = [], pp.PlotProcess.__init__
    def init(self):
        orig(self)
        started.append(self.pid)
    pp.PlotProcess.__init__ = init
    """)


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=patience(60))


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im)


@pytest.mark.parametrize("n", [4801, 20_001, 100_003])
def test_envelope_keeps_every_bins_min_and_max_in_time_order(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) / 2000.0
    y = np.cumsum(rng.normal(size=n))
    y[rng.integers(0, n, 5)] += rng.normal(scale=50.0, size=5)  # lone spikes
    te, ye = plotting.envelope(t, y)
    bins = plotting.ENVELOPE_BINS
    assert len(te) <= 2 * bins < n
    assert np.all(np.diff(te) > 0)
    idx = np.searchsorted(t, te)
    assert np.array_equal(t[idx], te) and np.array_equal(y[idx], ye)  # samples, not averages
    m = -(-n // bins)
    for k in range(0, n, m):  # every bin's extremes are drawn
        seg = y[k:k + m]
        kept = ye[(te >= t[k]) & (te <= t[min(k + m, n) - 1])]
        assert kept.min() == seg.min() and kept.max() == seg.max()


def test_envelope_short_series_unchanged_and_nan_gaps_kept():
    t = np.arange(100.0)
    y = np.sin(t)
    te, ye = plotting.envelope(t, y)
    assert np.array_equal(te, t) and np.array_equal(ye, y)
    n = 20_000
    t = np.arange(n, dtype=float)
    y = np.cos(t / 500.0)
    y[5000:9000] = np.nan  # x_ICR where the robot does not turn
    te, ye = plotting.envelope(t, y)
    assert np.isnan(ye).any()  # an all-nan bin stays a gap
    assert np.nanmin(ye) == np.nanmin(y) and np.nanmax(ye) == np.nanmax(y)
    assert not np.isnan(ye[(te < 5000) | (te >= 9000)]).any()


def test_prepare_reduces_a_long_run_to_a_bounded_message():
    ctrl, sim = load_params([str(CONFIG)])
    res = simulate(ctrl, sim, 20.0, 2000.0, compiled=False)
    spec = plotting.prepare_run(res)
    r = spec["runs"][0]
    X = res.column("X")
    assert len(X) == 40_001 and len(r["path"][0]) <= plotting.PATH_POINTS
    assert r["path"][0][0] == X[0] and r["path"][0][-1] == X[-1]
    assert r["outlines"].shape == (25, 7, 2)
    assert np.allclose(r["outlines"][0].mean(axis=0)[0], X[0], atol=0.1)
    for t, y in [*r["errors"], r["x_icr"], *r["velocities"]]:
        assert len(t) == len(y) <= 2 * plotting.ENVELOPE_BINS
    ex = res.column("X") - ctrl.goal[0]
    assert r["errors"][0][1].min() == ex.min() and r["errors"][0][1].max() == ex.max()
    assert spec["t_range"] == (0.0, 20.0)


def test_trajectory_parquet_holds_every_row_to_the_bit(tmp_path):
    import pyarrow.parquet as pq

    from ssmr_study.experiment import COLUMNS, write_trajectory

    ctrl, sim = load_params([str(CONFIG)])
    res = simulate(ctrl, sim, 2.0, 2000.0, compiled=False)
    table = pq.read_table(write_trajectory(res.data, tmp_path / "trajectory.parquet"))
    assert table.column_names == list(COLUMNS)
    back = np.column_stack([table.column(c).to_numpy() for c in COLUMNS])
    assert back.dtype == np.float64 and np.array_equal(back, res.data, equal_nan=True)


def test_matplotlib_without_artist_docstrings_draws_the_same(tmp_path):
    spec = plotting.prepare_run(simulate(*load_params([str(CONFIG)]), 1.0, 500.0,
                                         compiled=False))
    import pickle

    (tmp_path / "spec.pkl").write_bytes(pickle.dumps(spec))
    p = _python(textwrap.dedent(f"""
        import pickle, sys
        from pathlib import Path
        from ssmr_study import plotting
        print(plotting.skip_artist_docstrings())
        from matplotlib.lines import Line2D
        line = Line2D([0, 1], [0, 1])
        line.set(color="red", lw=3.0, alpha=0.5)  # set() takes every property still
        print(line.get_color(), line.get_linewidth(), line.get_alpha())
        spec = pickle.loads(Path({str(tmp_path / 'spec.pkl')!r}).read_bytes())
        plotting.draw(spec, Path({str(tmp_path / 'quick.png')!r}))
        print(plotting.skip_artist_docstrings())  # matplotlib is imported now: no change
        """))
    assert p.stdout.split() == ["True", "red", "3.0", "0.5", "False"], p.stdout + p.stderr
    plotting.draw(spec, tmp_path / "here.png")
    assert np.array_equal(_pixels(tmp_path / "quick.png"), _pixels(tmp_path / "here.png"))


@pytest.mark.parametrize("runs", [1, 3])
def test_the_figure_in_two_halves_is_the_figure_drawn_whole_to_the_byte(tmp_path, runs):
    ctrl, sim = load_params([str(CONFIG)])
    res = simulate(ctrl, sim, 2.0, 2000.0, compiled=False)
    if runs == 1:
        spec = plotting.prepare_run(res)
    else:  # overlaid runs: dashed styles, labels, the legend in two columns
        setup = plotting.PlotSetup(ctrl.goal, sim.a, sim.b, ctrl.gamma, ctrl.epsilon, ctrl.k2)
        spec = plotting.prepare([(f"run {i}", res.run_data()) for i in range(runs)], setup,
                                title="three")
    plotting.draw(spec, tmp_path / "whole.png")
    top_fig, bottom_fig = plotting.blank(), plotting.blank()
    top = plotting.render_half(spec, top_fig, "top")
    bottom = plotting.render_half(spec, bottom_fig, "bottom")
    white = np.uint32(0xFFFFFFFF)
    drawn_top = top.view(np.uint32)[..., 0] != white
    drawn_bottom = bottom.view(np.uint32)[..., 0] != white
    assert drawn_top.any() and drawn_bottom.any() and not (drawn_top & drawn_bottom).any()
    plotting.save_pixels(plotting.overlay(top, bottom, top_fig), tmp_path / "halves.png",
                         top_fig)
    assert (tmp_path / "halves.png").read_bytes() == (tmp_path / "whole.png").read_bytes()


def test_the_helper_draws_half_and_if_it_fails_the_first_process_draws_all(tmp_path):
    from ssmr_study.plot_process import _cores

    if _cores() < 2:
        pytest.skip("one core: the figure is drawn whole by one process (no helper)")
    spec = plotting.prepare_run(simulate(*load_params([str(CONFIG)]), 1.0, 500.0,
                                         compiled=False))
    plotting.draw(spec, tmp_path / "here.png")
    import pickle

    (tmp_path / "spec.pkl").write_bytes(pickle.dumps(spec))
    for how in ("draw", "raise", "exit"):  # "draw": the helper draws its half (it is there)
        p = _python(textwrap.dedent(f"""
            import os, pickle
            from pathlib import Path
            from ssmr_study import plot_process as pp, plotting
            drawn = []
            def render_half(spec, fig, half, orig=plotting.render_half):
                if half == "bottom":
                    Path({str(tmp_path)!r}, "helper-" + {how!r}).write_text(str(os.getpid()))
                    if {how!r} == "draw":
                        return orig(spec, fig, half)
                    if {how!r} == "exit":
                        os._exit(3)
                    raise RuntimeError("no")
                drawn.append(half)
                return orig(spec, fig, half)
            plotting.render_half = render_half
            p = pp.PlotProcess()
            p.submit(pickle.loads(Path({str(tmp_path / 'spec.pkl')!r}).read_bytes()),
                     Path({str(tmp_path / (how + '.png'))!r}))
            print(p.result().name)
            """))
        assert p.returncode == 0 and p.stdout.split() == [f"{how}.png"], p.stdout + p.stderr
        assert (tmp_path / f"{how}.png").read_bytes() == (tmp_path / "here.png").read_bytes()
        helper = int((tmp_path / f"helper-{how}").read_text())  # another process than ours
        assert helper != os.getpid()


def test_wanted_guesses_the_single_run_with_a_plot():
    assert wanted(RUN)
    assert wanted(["--params", "a.yaml", "--trajectory", "csv"])
    for extra in (["--no-plot"], ["-h"], ["--sweep", "gamma=4,8"], ["--sweep=gamma=4,8"],
                  ["--seeds", "3"], ["--starts", "s.yaml"]):
        assert not wanted(RUN + extra), extra
    assert not wanted([]) and not wanted(["plot", "runs/x", "--x", "gamma"])


def _cli(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ssmr_study.experiment", *RUN, "--out",
                           str(out), *extra], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=patience(60))


def test_the_forked_process_draws_the_same_figure_as_in_process(tmp_path):
    p = _cli(tmp_path / "cli")
    assert p.returncode == 0, p.stderr
    assert main([*RUN, "--out", str(tmp_path / "here")]) == 0  # no fork: drawn in process
    for name in ("metrics.json", "trajectory.parquet", "plot.png"):
        assert (tmp_path / "cli" / name).exists(), name
    a, b = _pixels(tmp_path / "cli" / "plot.png"), _pixels(tmp_path / "here" / "plot.png")
    assert a.shape == (990, 1320, 4) and np.array_equal(a, b)
    assert json.loads((tmp_path / "cli" / "metrics.json").read_text()) == \
        json.loads((tmp_path / "here" / "metrics.json").read_text())


def test_the_console_script_entry_point_forks_too(tmp_path):
    p = _python(_COUNTING + f"print(experiment_cli.main({[*RUN, '--out', str(tmp_path)]!r}),"
                            " len(started))\n")
    assert p.stdout.split()[-2:] == ["0", "1"], p.stdout + p.stderr
    assert _pixels(tmp_path / "plot.png").shape == (990, 1320, 4)
    p = _python(_COUNTING + f"print(experiment_cli.main({[*RUN, '--out', str(tmp_path)]!r}"
                            " + ['--no-plot']), len(started))\n")
    assert p.stdout.split()[-2:] == ["0", "0"], p.stdout + p.stderr


@pytest.mark.parametrize("where", ["forked", "in process"])
def test_a_figure_not_drawn_is_an_error_of_one_line_after_the_other_outputs(tmp_path, where,
                                                                          capsys):
    (tmp_path / "plot.png").mkdir()  # savefig cannot write there
    if where == "forked":
        p = _cli(tmp_path)
        rc, err = p.returncode, p.stderr
    else:
        rc, err = main([*RUN, "--out", str(tmp_path)]), capsys.readouterr().err
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ssmr_experiment: "), err
    assert "plot.png: not drawn: IsADirectoryError" in lines[0], err
    assert (tmp_path / "metrics.json").exists() and (tmp_path / "trajectory.parquet").exists()


def test_no_fork_from_a_process_with_threads_and_numpy_without_them():
    p = _python(textwrap.dedent(f"""
        import threading, time
        from ssmr_study import plot_process as pp
        stop = threading.Event()
        t = threading.Thread(target=stop.wait)
        t.start()
        pp.prestart({RUN!r})
        print(pp.take() is None)  # drawn in process instead
        stop.set()
        t.join()
        while pp._threads() > 1:  # the thread's task leaves /proc just after join()
            time.sleep(0.001)
        pp.prestart({RUN!r})
        p = pp.take()
        print(p is not None)
        p.close()
        """))
    assert p.stdout.split() == ["True", "True"], p.stdout + p.stderr
    # The entry point imports numpy before the fork (shared), without OpenBLAS's threads.
    for extra, seen in (["--no-plot"], "1 False"), ([], "1 True"):
        p = _python(textwrap.dedent(f"""
            import sys
            from ssmr_study import experiment_cli, plot_process as pp
            def prestart(argv):
                print(pp._threads(), 'numpy' in sys.modules)
                sys.exit(0)
            pp.prestart = prestart
            experiment_cli.main({[*RUN, *extra]!r})
            """))
        assert p.stdout.strip() == seen, p.stdout + p.stderr


def test_a_drawing_process_that_dies_is_reported(tmp_path):
    p = _python(textwrap.dedent(f"""
        import os, signal
        from ssmr_study.plot_process import PlotError, PlotProcess
        p = PlotProcess()
        os.kill(p.pid, signal.SIGKILL)
        p.submit({{}}, {str(tmp_path / 'plot.png')!r})
        try:
            p.result()
        except PlotError as e:
            print(e)
        """))
    assert p.returncode == 0, p.stderr
    assert "plot.png: not drawn: the drawing process was killed by signal 9" in p.stdout
    assert not (tmp_path / "plot.png").exists()


def test_a_refused_parameter_ends_the_drawing_process_too(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    gamma: -1.0\n")
    code = _COUNTING + textwrap.dedent(f"""
        rc = experiment_cli.main(['--params', {str(bad)!r}, '--out', {str(tmp_path)!r}])
        try:
            os.waitpid(started[0], os.WNOHANG)
            print(rc, len(started), 'not reaped')
        except ChildProcessError:
            print(rc, len(started), 'reaped')
        """)
    p = _python(code)
    assert p.stdout.split() == ["2", "1", "reaped"], p.stdout + p.stderr
    assert "'gamma'" in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (tmp_path / "plot.png").exists()
