"""Offline closed loop of plant and controller, no DDS: reproduces Section IV and sweeps.

The controller runs on each odometry message of the simulated driver (``odom_rate``, or
``--control-rate`` to override it) and its command is held (zero-order hold) while the
plant integrates at ``step_rate``, through the driver's delays, limits and noise; both read
the same parameter YAML files as the nodes. Executable: ``ssmr_experiment``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ssmr_common.params import ParameterError
from ssmr_common.yaml_params import load_node_params
from ssmr_control.params import CONTROLLER_SPEC, ControllerParams
from ssmr_control.stabilizer import Stabilizer
from ssmr_sim.driver import RobotDriver
from ssmr_sim.params import SIM_SPEC, SimParams
from ssmr_sim.plant import make_plant

from . import closed_loop
from .metrics import RunData, compute_metrics

COLUMNS = (
    "t", "X", "Y", "theta", "v_x", "v_y", "omega", "cmd_v_x", "cmd_omega", "kappa", "s",
    "z1", "z2", "z3", "psi1", "psi2", "xi1", "xi2", "u_omega", "tau_s",
)


@dataclass
class Result:
    """Trajectory (one row per control sample, :data:`COLUMNS`) and metrics of one run."""

    data: np.ndarray
    metrics: dict[str, Any]
    controller: ControllerParams
    sim: SimParams

    def column(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]

    def run_data(self) -> RunData:
        c = self.column
        return RunData(c("t"), c("X"), c("Y"), c("theta"), c("v_x"), c("v_y"), c("omega"),
                       c("t"), c("cmd_v_x"), c("cmd_omega"), float(c("tau_s")[-1]))


def simulate(ctrl: ControllerParams, sim: SimParams, duration: float,
             control_rate: float | None = None) -> Result:
    """Run the closed loop for ``duration`` s, the controller running on each odometry message.

    The plant is seen through :class:`ssmr_sim.driver.RobotDriver` with ``sim``'s driver
    conditions (delays, limits, encoder odometry, noise): the controller gets the
    *measured* odometry every ``1/rate`` s, ``rate = control_rate`` if given, else
    ``sim.odom_rate``, and its command goes to the driver. The rows record the ground
    truth at the odometry times (the metrics judge the real robot). With the conditions
    off this is the plain zero-order hold of the plant at the control rate.
    """
    rate = float(control_rate) if control_rate is not None else sim.odom_rate
    drv = RobotDriver(make_plant(sim), sim, odom_rate=rate)
    rows = closed_loop.run(Stabilizer(ctrl), drv, int(round(duration * rate)))
    res = Result(np.array(rows), {}, ctrl, sim)
    res.metrics = compute_metrics(
        res.run_data(), ctrl.goal, epsilon=ctrl.epsilon, k2=ctrl.k2, gamma=ctrl.gamma,
        a=sim.a, b=sim.b, control_rate=rate,
    )
    return res


def load_params(paths: list[str], overrides: dict[str, Any] | None = None):
    """(ControllerParams, SimParams) from ROS parameter files, plus ``node.param`` overrides."""
    # What the nodes would read: ``/**/ssmr_controller``, ``ssmr_controller`` and ``/**``
    # sections; a name in a ``/**`` section that is not ours belongs to the other node.
    ctrl = load_node_params(paths, "ssmr_controller", known=CONTROLLER_SPEC.params)
    sim = load_node_params(paths, "ssmr_sim", known=SIM_SPEC.params)
    for key, value in (overrides or {}).items():
        node, _, name = key.rpartition(".")
        if node in ("", "ssmr_controller"):
            ctrl[name] = value
        elif node == "ssmr_sim":
            sim[name] = value
        else:
            raise ParameterError(key, "expected ssmr_controller.NAME or ssmr_sim.NAME")
    return ControllerParams.from_dict(ctrl), SimParams.from_dict(sim)


def write_outputs(res: Result, out: Path, plot: bool = True) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(res.metrics, indent=2) + "\n")
    np.savetxt(out / "trajectory.csv", res.data, delimiter=",", header=",".join(COLUMNS),
               comments="", fmt="%.9g")
    if plot:
        from .plotting import plot_run

        plot_run(res, out / "plot.png")


def _parse_set(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set expects NAME=VALUE (got {item!r})")
        out[key] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ssmr_experiment", description=__doc__.splitlines()[0])
    ap.add_argument("--params", nargs="+", required=True, metavar="FILE",
                    help="ROS 2 parameter YAML files (later ones override)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--control-rate", type=float, default=None, metavar="HZ",
                    help="controller sample rate, zero-order hold in between"
                         " (default: the simulator's odom_rate)")
    ap.add_argument("--out", type=Path, default=Path("runs/experiment"), metavar="DIR")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.NAME=VALUE",
                    help="override a parameter, e.g. ssmr_controller.gamma=40")
    ap.add_argument("--sweep", metavar="NAME=V1,V2,...",
                    help="run once per value, e.g. gamma=8,20,40 (outputs in DIR/NAME_V)")
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    if args.duration <= 0 or (args.control_rate is not None and args.control_rate <= 0):
        print("ssmr_experiment: --duration and --control-rate must be > 0", file=sys.stderr)
        return 2
    try:
        overrides = _parse_set(args.set)
        runs: list[tuple[Path, dict[str, Any]]] = [(args.out, overrides)]
        if args.sweep:
            name, _, values = args.sweep.partition("=")
            runs = [
                (args.out / f"{name.rpartition('.')[2]}_{v}", {**overrides, name: yaml.safe_load(v)})
                for v in values.split(",")
            ]
        loaded = [(out, *load_params(args.params, ov)) for out, ov in runs]
    except (ParameterError, ValueError) as exc:
        print(f"ssmr_experiment: {exc}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    table = []
    for out, ctrl, sim in tqdm(loaded, desc="runs", disable=len(loaded) < 2, unit="run"):
        res = simulate(ctrl, sim, args.duration, args.control_rate)
        write_outputs(res, out, plot=not args.no_plot)
        table.append((out, res.metrics))
    from .metrics import fmt

    keys = ("gamma", "final_position_error", "final_heading_error", "position_settle_time",
            "heading_settle_time", "max_abs_vx_omega", "icr_outside_fraction")
    print("run  " + "  ".join(keys))
    for out, m in table:
        print(f"{out}  " + "  ".join(fmt(m[k]) for k in keys))
    return 0


if __name__ == "__main__":
    sys.exit(main())
