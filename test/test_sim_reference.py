"""The simulator gives today the runs it gave before its cores became jitable functions.

``test/data/sim_reference.npz`` was recorded by ``sim_reference.py`` on the plain-Python
implementation of commit b89eae1; every case is recomputed here through the public classes
and compared bit for bit (the SHA-256 of the rows, after a row-by-row comparison of the rows
kept in the fixture, which says where a difference starts).
"""

import numpy as np
import pytest
import sim_reference as ref

CMDS, DIGESTS, SAMPLED = ref.load()


def _same(name: str, rows: np.ndarray) -> None:
    ref.assert_same(name, rows, SAMPLED, DIGESTS)


def test_the_fixture_covers_every_case():
    assert set(DIGESTS) == set(ref.DRIVER_CASES) | set(ref.DIRECT_CASES)


@pytest.mark.parametrize("name", list(ref.DRIVER_CASES))
def test_driver_runs_are_bit_for_bit_the_recorded_ones(name):
    fields, key = ref.DRIVER_CASES[name]
    _same(name, ref._driver_rows(fields, CMDS[key]))


@pytest.mark.parametrize("name", ref.DIRECT_CASES)
def test_direct_plant_runs_are_bit_for_bit_the_recorded_ones(name):
    _same(name, ref._direct_rows(name, CMDS))
