"""How long a test waits for what it asserts before it calls it failed.

Every wait in the tests is for something that must happen (a message, a process ending); the
number at each call is what it takes on an idle 2-core machine, with room. A busy or slower
machine (CI runs the whole suite two tests at a time) takes longer, and a passing test never
waits out its timeout, so each timeout is scaled by ``SSMR_TEST_PATIENCE`` (default 4): a
generous timeout costs nothing until something is really wrong.
"""

from __future__ import annotations

import os

PATIENCE = float(os.environ.get("SSMR_TEST_PATIENCE", "4"))


def patience(seconds: float) -> float:
    """``seconds`` scaled by :data:`PATIENCE`."""
    return seconds * PATIENCE
