"""``ssmr_experiment``, the command line of :mod:`ssmr_study.experiment`: it first forks the
process that draws plot.png (:mod:`ssmr_study.plot_process`), before the imports of the run,
so that matplotlib loads on the other core while they load and the run goes."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    from .plot_process import prestart

    prestart(argv)
    from .experiment import main as run

    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
