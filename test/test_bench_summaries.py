"""Each benchmark script writes its own summary: run_all only prints it (issue 18, item 8).

The scripts of the speed targets (bench_core, bench_startup, bench_sweep) turn the JSON of
their committed run (bench/results/issue20) into the same rows run_all printed from it, and
run_all's table of targets reads their "targets" in both forms.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
RESULTS = BENCH / "results" / "issue20"


def _load(name: str):
    sys.path.insert(0, str(BENCH))  # the scripts import each other, as when run from bench/
    try:
        spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(BENCH))


def test_run_all_lists_every_script_and_robustness():
    run_all = _load("run_all")
    assert run_all.SCRIPTS["robustness"] == ("bench_robustness.py", ["--quick"])
    for name, (script, _) in run_all.SCRIPTS.items():
        if name != "robustness":
            assert (BENCH / script).exists(), script
    assert "def headlines(" not in (BENCH / "run_all.py").read_text()


@pytest.mark.parametrize("name,script", [("core", "bench_core"), ("startup", "bench_startup"),
                                         ("sweep", "bench_sweep")])
def test_a_script_makes_the_rows_run_all_printed(name, script):
    data = json.loads((RESULTS / f"{name}.json").read_text())
    rows = _load(script).headlines(data)
    assert rows and all(len(r) == 3 and all(isinstance(x, str) for x in r) for r in rows)
    summary = json.loads((RESULTS / "summary.json").read_text())
    assert [list(r) for r in rows] == summary["runs"][name]["headlines"]


def test_targets_in_both_forms():
    run_all = _load("run_all")
    rows = run_all.target_rows({"x": {"value": 0.77, "target": 0.8, "op": ">=", "met": False}})
    assert rows == [["x", "0.77", "target >= 0.8", "NO"]]
    assert run_all.target_rows([["t", "1.2x", "serial 3 ms", True], ["u", "1", "b", None]]) == [
        ["t", "1.2x", "serial 3 ms", "yes"], ["u", "1", "b", "-"]]
