"""The C reference loop of the benchmarks (bench/c_reference) computes what simulate() does.

bench/bench_core.py reports the compiled loop as a share of this C loop's speed; the share
means something only if both compute the same thing, so every column of every row is
compared to the bit, for both paper configs, against the compiled loop and the objects.
Skipped when there is no C compiler.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from ssmr_study import closed_loop
from ssmr_study.experiment import load_params, simulate

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location(
        "c_reference", ROOT / "bench" / "c_reference" / "__init__.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


cref = _module()
pytestmark = pytest.mark.skipif(cref.compiler() is None, reason="no C compiler (cc)")


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def cloop():
    return cref.build()


@pytest.mark.parametrize("config", ["paper_gamma8.yaml", "paper_gamma40.yaml"])
def test_c_loop_equals_simulate_bit_for_bit(cloop, config):
    ctrl, sim = load_params([str(ROOT / "config" / config)])
    rows = cloop.run(ctrl, sim, 10.0, 2000.0)
    data = simulate(ctrl, sim, 10.0, 2000.0).data
    assert rows.shape == data.shape == (20001, len(closed_loop.COLUMNS))
    same = (_bits(rows) == _bits(data)).all(axis=0)
    assert same.all(), f"columns differing: {[c for c, s in zip(closed_loop.COLUMNS, same) if not s]}"


def test_c_loop_equals_the_objects(cloop):
    """Against the plain-Python objects too (what runs when numba is off), over 1 s."""
    ctrl, sim = load_params([str(ROOT / "config" / "paper_gamma8.yaml")])
    rows = cloop.run(ctrl, sim, 1.0, 2000.0)
    data = closed_loop.run_objects(ctrl, sim, 2000, 2000.0)
    assert (_bits(rows) == _bits(data)).all()


def test_c_reference_refuses_other_cases(cloop):
    ctrl, sim = load_params([str(ROOT / "config" / "minitracker.yaml")])
    with pytest.raises(ValueError, match="paper's case only"):
        cloop.run(ctrl, sim, 1.0, 50.0)
