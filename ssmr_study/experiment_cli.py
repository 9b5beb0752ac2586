"""``ssmr_experiment``, the command line of :mod:`ssmr_study.experiment`: it first forks the
process that draws plot.png (:mod:`ssmr_study.plot_process`), before the imports of the run,
so that matplotlib loads on the other core while they load and the run goes.

numpy, which both processes use, is imported once, before the fork, and without OpenBLAS's
worker threads (``OPENBLAS_NUM_THREADS=1`` unless set: a single run has no matrix worth a
thread), so that the process forked has a single thread."""

from __future__ import annotations

import os
import sys


def main(argv: list[str] | None = None) -> int:
    """The command line (``argv``: ``sys.argv[1:]``, as the program)."""
    program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    from .plot_process import prestart, wanted

    if wanted(argv):
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        import numpy  # noqa: F401 -- shared with the plot's process

    prestart(argv)
    from .experiment import main as run

    rc = run(argv)
    if program:
        # The process ends now: its objects need no cycle collection on the way out (the
        # interpreter's exit then takes 15 ms instead of 50; files are closed, stdio flushed).
        import gc

        gc.freeze()
    return rc


if __name__ == "__main__":
    sys.exit(main())
