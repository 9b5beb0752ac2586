"""Regenerate the figures in docs/img and the Section IV table of docs/control_law.md (offline, no DDS).

    .venv/bin/python docs/make_figures.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ssmr_study.experiment import load_params, simulate  # noqa: E402
from ssmr_study.metrics import fmt  # noqa: E402
from ssmr_study.plotting import PlotSetup, plot_run, plot_runs  # noqa: E402

IMG = ROOT / "docs" / "img"
KEYS = ("final_heading_error", "final_position_error", "heading_settle_time",
        "position_settle_time", "position_bound", "max_abs_vx_omega", "max_abs_vx",
        "max_abs_omega", "max_abs_vy", "icr_outside_fraction", "final_scaled_time")


def main() -> int:
    IMG.mkdir(parents=True, exist_ok=True)
    table = {}
    for gamma in (8, 40):
        ctrl, sim = load_params([str(ROOT / "config" / f"paper_gamma{gamma}.yaml")])
        res = simulate(ctrl, sim, 10.0, 2000.0)
        plot_run(res, IMG / f"paper_gamma{gamma}.png")
        table[gamma] = res.metrics
    print("| metric | Gamma = 8 | Gamma = 40 |\n|---|---|---|")
    for k in KEYS:
        print(f"| `{k}` | {fmt(table[8][k])} | {fmt(table[40][k])} |")
    (IMG / "paper_metrics.json").write_text(json.dumps(table, indent=2) + "\n")
    runs = []
    for law in ("continuous", "sampled"):
        ctrl, sim = load_params([str(ROOT / "config" / "paper_gamma8.yaml")],
                                {"ssmr_controller.discretization": law})
        runs.append((f"{law} law", simulate(ctrl, sim, 10.0, 50.0).run_data()))
    setup = PlotSetup(ctrl.goal, sim.a, sim.b, ctrl.gamma, ctrl.epsilon, ctrl.k2)
    plot_runs(runs, setup, IMG / "laws_50hz.png",
              title="Gamma = 8, controller at 50 Hz: the paper's law vs the sampled-data law")
    print(f"wrote {IMG}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
