"""Hypothesis set-up of the property tests: settings profiles, strategies drawn from the specs.

Profiles (``HYPOTHESIS_PROFILE``):

* ``ci`` (default): few examples per test (the counts written at each test), derandomized,
  so a run is the same every time and a failure replays with the same command;
* ``long``: 50 times the examples, random, with Hypothesis' example database in
  ``.hypothesis/`` (a failure found once is tried first the next time)::

      HYPOTHESIS_PROFILE=long .venv/bin/python -m pytest -q test/test_properties_*.py

Parameters are drawn from the specs themselves (:data:`CONTROLLER_SPEC`, :data:`SIM_SPEC`):
each one is its default or any value of its declared range, so a new parameter is covered
as soon as it is declared.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from ssmr_common.params import Param, ParameterError, Spec

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", derandomize=False, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(PROFILE)
SCALE = 50 if PROFILE == "long" else 1


def examples(n: int) -> settings:
    """``@settings`` with ``n`` examples (``n`` times the profile's factor)."""
    return settings(max_examples=n * SCALE)


def values_in_range(p: Param) -> st.SearchStrategy:
    """Any value the spec accepts for ``p``: in its range, of its type, of its length."""
    if p.choices:
        return st.sampled_from(p.choices)
    kind = p.kind
    if kind == "bool":
        return st.booleans()
    if kind == "str":
        return st.text(max_size=20)
    if kind == "int":
        lo = None if p.lo is None else int(p.lo) + (1 if p.lo_open else 0)
        hi = None if p.hi is None else int(p.hi)
        return st.integers(min_value=lo, max_value=hi)
    number = st.floats(min_value=p.lo, max_value=p.hi,
                       exclude_min=p.lo_open and p.lo is not None,
                       allow_nan=False, allow_infinity=False)
    if kind == "float_list":
        return st.lists(number, min_size=p.length, max_size=p.length).map(tuple)
    return number


def spec_values(spec: Spec, names) -> st.SearchStrategy:
    """A dict of ``names``, each its default or any value of its range."""
    return st.fixed_dictionaries({
        name: st.one_of(st.just(spec[name].check(spec[name].default)),
                        values_in_range(spec[name]))
        for name in names})


def typed_params(cls, spec: Spec) -> st.SearchStrategy:
    """Instances of the typed parameter class ``cls`` (fields drawn from ``spec``); the
    combinations its consistency checks refuse are skipped."""
    from dataclasses import fields

    @st.composite
    def build(draw):
        values = draw(spec_values(spec, [f.name for f in fields(cls)]))
        try:
            return cls(**values)
        except ParameterError:
            assume(False)

    return build()


def coordinate(spec: Spec, name: str = "goal") -> st.SearchStrategy:
    """A position or angle within the declared range of poses (the goal's, in the spec)."""
    p = spec[name]
    return st.floats(min_value=p.lo, max_value=p.hi, allow_nan=False, allow_infinity=False)
