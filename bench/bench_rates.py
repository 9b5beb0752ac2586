"""Control rate x law x Gamma: does the stabilizer reach its bounds at real-robot rates?

    .venv/bin/python bench/bench_rates.py [--rates 50 100 200 1000 2000] [--json FILE]

Offline closed loop (ssmr_experiment's), the paper's scenario (start (0, 1, 0), goal at
the origin, 10 s), with the controller sampled at each rate under a zero-order hold, for
the paper's law (``discretization: continuous``) and the sampled-data law
(``discretization: sampled``), Gamma = 8 and 40. Prints settling times, final errors, the
largest |v_x omega| commanded and the fraction of time with the ICR outside [-a, b].
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from ssmr_study.experiment import load_params, simulate  # noqa: E402
from ssmr_study.metrics import converged, fmt  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[50, 100, 200, 1000, 2000])
    ap.add_argument("--gammas", type=float, nargs="+", default=[8, 40])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    cols = ("rate", "law", "gamma", "ok", "heading_settle", "position_settle", "final_pos",
            "final_head", "max|vw|", "icr_out", "wall_s")
    print("  ".join(f"{c:>15}" for c in cols))
    for gamma in args.gammas:
        cfg = ROOT / "config" / ("paper_gamma40.yaml" if gamma == 40 else "paper_gamma8.yaml")
        for rate in args.rates:
            for law in ("continuous", "sampled"):
                ctrl, sim = load_params([str(cfg)], {"ssmr_controller.gamma": gamma,
                                                     "ssmr_controller.discretization": law})
                t0 = time.perf_counter()
                m = simulate(ctrl, sim, args.duration, rate).metrics
                wall = time.perf_counter() - t0
                row = {"rate": rate, "law": law, "gamma": gamma,
                       "converged": converged(m, ctrl.epsilon[0]), **m, "wall_s": wall}
                rows.append(row)
                vals = (rate, law, gamma, "yes" if row["converged"] else "NO",
                        m["heading_settle_time"], m["position_settle_time"],
                        m["final_position_error"], m["final_heading_error"],
                        m["max_abs_vx_omega"], m["icr_outside_fraction"], wall)
                print("  ".join(f"{fmt(v):>15}" for v in vals), flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
