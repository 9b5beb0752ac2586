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
    argv = sys.argv[1:] if argv is None else list(argv)
    from .plot_process import prestart, wanted

    if wanted(argv):
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        import numpy  # noqa: F401 -- shared with the plot's process

    prestart(argv)
    from .experiment import main as run

    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
