"""Section IV, both cases, with the controller sampled at 2 kHz: the paper's claims."""

import json

import pytest

from ssmr_study.experiment import load_params, main, simulate
from ssmr_study.metrics import converged

from conftest import ROOT

CONFIG = ROOT / "config"


@pytest.fixture(scope="module")
def runs():
    out = {}
    for gamma in (8, 40):
        ctrl, sim = load_params([str(CONFIG / f"paper_gamma{gamma}.yaml")])
        out[gamma] = simulate(ctrl, sim, 10.0, 2000.0)
    return out


@pytest.mark.parametrize("gamma", [8, 40])
def test_both_cases_converge_into_the_bounds(runs, gamma):
    m = runs[gamma].metrics
    assert converged(m, 0.05), m
    assert m["heading_settle_time"] is not None and m["heading_settle_time"] < 10
    assert m["position_settle_time"] is not None and m["position_settle_time"] < 10


def test_gamma8_respects_gamma_and_keeps_the_icr_between_the_axles(runs):
    m = runs[8].metrics
    assert m["max_abs_vx_omega"] <= 8.0
    assert m["icr_outside_fraction"] < 0.01


def test_gamma40_skids_in_the_first_seconds(runs):
    r = runs[40]
    m = r.metrics
    assert m["max_abs_vx_omega"] > 8.83  # beyond (16)
    assert m["max_abs_vx_omega"] <= 40.0
    from ssmr_study.metrics import icr_outside_mask

    t = r.column("t")
    out = icr_outside_mask(r.column("v_y"), r.column("omega"), 0.039, 0.039)
    first = t < 2.0
    assert out[first].mean() > 0.25  # outside [-a, b] for a sizeable part of the first 2 s
    assert m["max_abs_vy"] > 5 * runs[8].metrics["max_abs_vy"]


def test_gamma8_converges_slower_than_gamma40(runs):
    assert runs[8].metrics["position_settle_time"] > runs[40].metrics["position_settle_time"]


def test_experiment_cli_writes_outputs(tmp_path):
    rc = main(["--params", str(CONFIG / "paper_gamma8.yaml"), "--duration", "1",
               "--control-rate", "500", "--out", str(tmp_path / "r")])
    assert rc == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for key in ("final_heading_error", "final_position_error", "heading_settle_time",
                "position_settle_time", "position_bound", "max_abs_vx_omega", "max_abs_vx",
                "max_abs_omega", "max_abs_vy", "icr_outside_fraction", "final_scaled_time",
                "gamma", "control_rate"):
        assert key in m
    assert m["control_rate"] == 500.0
    assert (tmp_path / "r" / "plot.png").stat().st_size > 10000
    import pyarrow.parquet as pq

    from ssmr_study.experiment import COLUMNS

    table = pq.read_table(tmp_path / "r" / "trajectory.parquet")
    assert table.column_names == list(COLUMNS) and table.num_rows == 501
    # The CSV on request: the same columns and rows, 9 significant digits.
    rc = main(["--params", str(CONFIG / "paper_gamma8.yaml"), "--duration", "1",
               "--control-rate", "500", "--out", str(tmp_path / "c"), "--no-plot",
               "--trajectory", "csv"])
    assert rc == 0
    lines = (tmp_path / "c" / "trajectory.csv").read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS) and len(lines) == 502
    first = [float(x) for x in lines[1].split(",")]
    assert first == [float(f"{x:.9g}") for x in table.slice(0, 1).to_pylist()[0].values()]


@pytest.mark.slow
def test_experiment_cli_sweep(tmp_path):
    # The old form: NAME alone is the controller's; per-run outputs when asked (--per-run).
    rc = main(["--params", str(CONFIG / "paper_gamma8.yaml"), "--duration", "0.5",
               "--control-rate", "200", "--out", str(tmp_path), "--sweep", "gamma=8,40",
               "--no-plot", "--per-run", "--workers", "1", "--no-progress"])
    assert rc == 0
    g = [json.loads((tmp_path / f"gamma_{v}" / "metrics.json").read_text())["gamma"]
         for v in (8, 40)]
    assert g == [8.0, 40.0]
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [r["ssmr_controller.gamma"] for r in table] == [8.0, 40.0]
    assert [r["gamma"] for r in table] == g


def test_experiment_cli_refuses_bad_parameter(tmp_path, capsys):
    rc = main(["--params", str(CONFIG / "paper_gamma8.yaml"), "--set",
               "ssmr_controller.gamma=-3", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "'gamma'" in err and "> 0" in err
    rc = main(["--params", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)])
    assert rc == 2
    assert "cannot read parameter file" in capsys.readouterr().err
