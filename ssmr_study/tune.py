"""Gain search: Optuna's TPE over the offline closed loop, each trial's runs as Dask tasks.

``ssmr_tune --params FILE --space SPACE.yaml --trials N --out DIR [--workers N | --scheduler
ADDR]`` searches the parameters named in the space file (``NODE.NAME`` or ``NODE.NAME[i]``,
a range, a log scale, a step, or choices) for the best objective over a set of runs (noise
seeds x starting poses, or drawn at random: ``runs: draw:``), by default the worst-case
settle time, subject to constraints that
every run must meet (by default: converged, the ICR between the axles, at rest at the end).
It writes ``DIR/best.yaml``, a parameter file of both nodes ready for ``--params-file`` and
``ssmr_experiment --params``; ``DIR/trials.parquet`` (one row per trial),
``DIR/runs.parquet`` (one row per run of every trial) and ``DIR/study.png``. With ``runs:
draw:`` each run is a goal, a start, a noise seed and a value of each ``vary`` parameter
drawn from a seed, and ``--holdout N`` scores the best trial on a separate draw of N runs:
``best.json`` and the trials table hold both scores (train and held-out).

Constraints go to Optuna as constraint values (``Trial.set_constraint``, Optuna 5's form of
``constraints_func``), not as a penalty on the objective: the TPE then models the feasible
region apart (c-TPE: infeasible trials are ranked by their violation), the objective stays
the settle time in seconds (the history plot reads as such), and the best trial is the best
feasible one; a penalty would need a scale that trades seconds against, say, m/s at rest.

Reproducible: the sampler is seeded (``--seed``), trials are asked ``--parallel`` at a
time, all of a batch's runs are done, and the batch is told in trial order before the next
one is asked, so the sequence of the sampler's inputs is the same whatever the cluster,
the number of workers or the order in which tasks finish.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ssmr_common.params import ParameterError

from .runparams import (
    BaseParams,
    Key,
    node_sections,
    params_yaml,
    parse_assignment,
    parse_key,
    plain,
)
from .sweep import (
    Axis,
    Cluster,
    InProcess,
    RunOne,
    SweepError,
    auto_batch,
    make_axis,
    read_starts,
    run_batch,
)

AGGREGATES = ("max", "mean", "median", "min")
DEFAULT_CONSTRAINTS = ("converged", "icr_outside_fraction <= 0.01", "rest_mean_abs_vx <= 0.02",
                       "rest_mean_abs_omega <= 0.1")
_CONSTRAINT = re.compile(r"^\s*(?P<metric>\w+)\s*(?:(?P<op><=|>=)\s*(?P<bound>\S+))?\s*$")


class TuneError(ValueError):
    """A user error (space file, option): one line, exit code 2."""


@dataclass(frozen=True)
class Dim:
    """One dimension of the search space."""

    key: Key
    low: Any = None
    high: Any = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] | None = None

    @property
    def name(self) -> str:
        return str(self.key)

    def distribution(self):
        from optuna.distributions import (
            CategoricalDistribution,
            FloatDistribution,
            IntDistribution,
        )

        if self.choices is not None:
            return CategoricalDistribution(self.choices)
        if self.key.index is None and self.key.param.kind == "int":
            return IntDistribution(int(self.low), int(self.high), log=self.log,
                                   step=int(self.step or 1))
        return FloatDistribution(float(self.low), float(self.high), log=self.log, step=self.step)


def parse_dim(name: str, spec: Any) -> Dim:
    try:
        key = parse_key(name)
    except ParameterError as exc:
        raise TuneError(f"space: {exc}") from None
    if not isinstance(spec, dict):
        raise TuneError(f"space: {key}: expected {{low: .., high: ..[, log: true][, step: ..]}}"
                        " or {choices: [..]}")
    unknown = set(spec) - {"low", "high", "log", "step", "choices"}
    if unknown:
        raise TuneError(f"space: {key}: unknown field(s) {', '.join(sorted(unknown))} (known: "
                        "low, high, log, step, choices)")

    def check(what: str, v: Any) -> Any:
        try:
            return key.check(v)
        except ParameterError as exc:
            raise TuneError(f"space: {key}: {what} {json.dumps(plain(v))}: {exc}") from None

    if "choices" in spec:
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices or set(spec) - {"choices"}:
            raise TuneError(f"space: {key}: choices is a non-empty list, alone")
        return Dim(key, choices=tuple(plain(check("choice", c)) for c in choices))
    kind = key.param.kind if key.index is None else "float"
    if kind not in ("float", "int"):
        raise TuneError(f"space: {key} is a {key.param.kind}: give choices: [..]")
    if "low" not in spec or "high" not in spec:
        raise TuneError(f"space: {key}: needs low and high")
    low, high = check("low", spec["low"]), check("high", spec["high"])
    if not low < high:
        raise TuneError(f"space: {key}: low ({low:g}) must be below high ({high:g})")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise TuneError(f"space: {key}: log is true or false")
    if log and low <= 0:
        raise TuneError(f"space: {key}: a log scale needs low > 0 (got {low:g})")
    step = spec.get("step")
    if step is not None:
        if isinstance(step, bool) or not isinstance(step, (int, float)) or step <= 0:
            raise TuneError(f"space: {key}: step must be a number > 0 (got {step!r})")
        if log:
            raise TuneError(f"space: {key}: step and log do not go together (Optuna)")
    return Dim(key, low, high, log, step)


@dataclass(frozen=True)
class Constraint:
    """``METRIC <= BOUND`` or ``METRIC >= BOUND`` in every run, or a bare ``METRIC``: true
    in every run (``converged``). Its value for Optuna is > 0 when violated."""

    text: str
    metric: str
    op: str | None = None
    bound: float | None = None

    def value(self, rows: Sequence[Mapping[str, Any]]) -> float:
        """The worst run's relative violation (``<= 0``: met); a missing value violates."""
        vals = [r.get(self.metric) for r in rows]
        if self.op is None:
            return sum(1 for v in vals if v is not True) / max(1, len(vals))
        if any(v is None or (isinstance(v, float) and math.isnan(v)) for v in vals):
            return 1.0
        worst = max(vals) if self.op == "<=" else min(vals)
        scale = abs(self.bound) or 1.0
        return (worst - self.bound) / scale if self.op == "<=" else (self.bound - worst) / scale


def parse_constraint(text: str) -> Constraint:
    m = _CONSTRAINT.match(str(text))
    if not m:
        raise TuneError(f"constraint {text!r}: expected METRIC <= BOUND, METRIC >= BOUND or"
                        " METRIC (true in every run)")
    if m["op"] is None:
        return Constraint(text.strip(), m["metric"])
    try:
        bound = float(m["bound"])
    except ValueError:
        raise TuneError(f"constraint {text!r}: {m['bound']!r} is not a number") from None
    return Constraint(text.strip(), m["metric"], m["op"], bound)


@dataclass(frozen=True)
class Objective:
    """``aggregate`` of ``metric`` over a trial's runs. A run where the metric is undefined
    (settle_time: never settled) counts as ``missing`` (default: the simulated duration, the
    least a settle time can be then) and makes the trial infeasible."""

    metric: str = "settle_time"
    aggregate: str = "max"
    direction: str = "minimize"
    missing: float | None = None

    @property
    def label(self) -> str:
        return f"{self.aggregate} {self.metric}"

    def value(self, rows: Sequence[Mapping[str, Any]], duration: float) -> tuple[float, int]:
        import numpy as np

        fill = duration if self.missing is None else self.missing
        vals = [r.get(self.metric) for r in rows]
        n_missing = sum(1 for v in vals if v is None)
        x = np.array([fill if v is None else float(v) for v in vals])
        return float(getattr(np, self.aggregate)(x)), n_missing


def parse_objective(spec: Any) -> Objective:
    if spec is None:
        return Objective()
    if isinstance(spec, str):  # METRIC[:AGGREGATE]
        metric, _, agg = spec.partition(":")
        spec = {"metric": metric, **({"aggregate": agg} if agg else {})}
    if not isinstance(spec, dict):
        raise TuneError("objective: expected {metric: .., aggregate: .., direction: ..}")
    unknown = set(spec) - {"metric", "aggregate", "direction", "missing"}
    if unknown:
        raise TuneError(f"objective: unknown field(s) {', '.join(sorted(unknown))}")
    o = Objective(**spec)
    if o.aggregate not in AGGREGATES:
        raise TuneError(f"objective: aggregate is one of {', '.join(AGGREGATES)} (got "
                        f"{o.aggregate!r})")
    if o.direction not in ("minimize", "maximize"):
        raise TuneError(f"objective: direction is minimize or maximize (got {o.direction!r})")
    if o.missing is not None and not isinstance(o.missing, (int, float)):
        raise TuneError(f"objective: missing is a number (got {o.missing!r})")
    return o


@dataclass
class Study:
    """Everything a tuning run needs but the cluster: the space, the runs of each trial,
    the objective and the constraints."""

    base: BaseParams
    dims: list[Dim]
    runs: list[Axis]  # each trial runs the product of these (seeds, starts, ...)
    objective: Objective = field(default_factory=Objective)
    constraints: list[Constraint] = field(default_factory=list)
    fixed: dict[str, Any] = field(default_factory=dict)
    duration: float = 10.0
    control_rate: float | None = None
    draw: Draw | None = None  # runs drawn at random instead of the product of ``runs``

    def points(self) -> list[dict[str, Any]]:
        import itertools

        if self.draw is not None:
            return self.draw.points()
        names = [a.name for a in self.runs]
        return [dict(zip(names, c)) for c in itertools.product(*(a.values for a in self.runs))]

    def overrides(self, params: Mapping[str, Any]) -> dict[str, Any]:
        return {**self.fixed, **{d.name: d.key.check(params[d.name]) for d in self.dims}}


def load_space(path: Path) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except OSError as exc:
        raise TuneError(f"cannot read space file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise TuneError(f"space file {path} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("space"), dict) or not doc["space"]:
        raise TuneError(f"space file {path}: expected a mapping with space: {{NODE.NAME: "
                        "{low: .., high: ..}, ...}")
    unknown = set(doc) - {"space", "runs", "objective", "constraints"}
    if unknown:
        raise TuneError(f"space file {path}: unknown section(s) {', '.join(sorted(unknown))}"
                        " (known: space, runs, objective, constraints)")
    return doc


def run_axes(runs: Mapping[str, Any]) -> list[Axis]:
    """``runs:`` of the space file: ``seeds`` (N, or a list), ``starts`` (a list of poses, or
    a file), ``vary`` ({NODE.NAME: [values]}); the runs of a trial are their product."""
    axes = []
    unknown = set(runs) - {"seeds", "starts", "vary", "duration", "control_rate", "draw"}
    if unknown:
        raise TuneError(f"runs: unknown field(s) {', '.join(sorted(unknown))} (known: seeds, "
                        "starts, vary, draw, duration, control_rate)")
    if runs.get("draw") is not None:
        return axes  # drawn, not a product (parse_draw)
    for name, values in (runs.get("vary") or {}).items():
        axes.append(make_axis(name, values if isinstance(values, list) else [values], "runs.vary"))
    starts = runs.get("starts")
    if starts is not None:
        if isinstance(starts, str):
            starts = read_starts(Path(starts))
        axes.append(make_axis("ssmr_sim.initial_pose", starts, "runs.starts"))
    seeds = runs.get("seeds")
    if seeds is not None:
        seeds = list(range(seeds)) if isinstance(seeds, int) and not isinstance(seeds, bool) \
            else seeds
        axes.append(make_axis("ssmr_sim.seed", seeds, "runs.seeds"))
    return axes


@dataclass(frozen=True)
class Draw:
    """``runs: draw:`` of the space file: ``n`` runs drawn from ``seed``, each a goal anywhere
    (X, Y uniform in +-``goal_range`` m, any heading), a start ``start_distance`` = [lo, hi] m
    from it at any heading, a noise seed, and one value of each ``vary`` parameter (uniform
    among its values). Every trial gets the same draw (common random numbers: trials differ
    by their parameters alone); ``--holdout N`` scores the best trial on another one."""

    n: int
    seed: int = 0
    goal_range: float = 5.0
    start_distance: tuple[float, float] = (0.03, 2.0)
    vary: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def points(self) -> list[dict[str, Any]]:
        import numpy as np

        rng = np.random.default_rng(self.seed)
        lo, hi = self.start_distance
        out = []
        for _ in range(self.n):
            gx, gy = (float(v) for v in rng.uniform(-self.goal_range, self.goal_range, 2))
            gth = float(rng.uniform(-math.pi, math.pi))
            r = float(rng.uniform(lo, hi))
            a = float(rng.uniform(-math.pi, math.pi))
            p: dict[str, Any] = {
                "ssmr_controller.goal": [gx, gy, gth],
                "ssmr_sim.initial_pose": [gx + r * math.cos(a), gy + r * math.sin(a),
                                          float(rng.uniform(-math.pi, math.pi))],
                "ssmr_sim.seed": int(rng.integers(0, 2**31 - 1))}
            for name, values in self.vary:
                p[name] = plain(values[int(rng.integers(0, len(values)))])
            out.append(p)
        return out

    def other(self, n: int) -> Draw:
        """A separate draw of ``n`` runs (the held-out set): another seed, the same laws."""
        return Draw(n, self.seed + 7919, self.goal_range, self.start_distance, self.vary)


def parse_draw(runs: Mapping[str, Any]) -> Draw | None:
    spec = runs.get("draw")
    if spec is None:
        return None
    if not isinstance(spec, dict):
        raise TuneError("runs.draw: expected {n: N, seed: S, goal_range: M, start_distance:"
                        " [LO, HI]}")
    unknown = set(spec) - {"n", "seed", "goal_range", "start_distance"}
    if unknown:
        raise TuneError(f"runs.draw: unknown field(s) {', '.join(sorted(unknown))} (known: n,"
                        " seed, goal_range, start_distance)")
    n, seed = spec.get("n"), spec.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise TuneError(f"runs.draw.n: expected an integer >= 1 (got {n!r})")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise TuneError(f"runs.draw.seed: expected an integer >= 0 (got {seed!r})")
    gr = spec.get("goal_range", 5.0)
    sd = spec.get("start_distance", [0.03, 2.0])
    if isinstance(gr, bool) or not isinstance(gr, (int, float)) or not 0 <= gr <= 1e3:
        raise TuneError(f"runs.draw.goal_range: expected a number in [0, 1000] m (got {gr!r})")
    if (not isinstance(sd, list) or len(sd) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in sd)
            or not 0 <= sd[0] <= sd[1] <= 1e3):
        raise TuneError(f"runs.draw.start_distance: expected [LO, HI], 0 <= LO <= HI (m) (got"
                        f" {sd!r})")
    if runs.get("starts") is not None or runs.get("seeds") is not None:
        raise TuneError("runs.draw draws the starts and noise seeds: no starts or seeds with it")
    vary = []
    for name, values in (runs.get("vary") or {}).items():
        values = values if isinstance(values, list) else [values]
        axis = make_axis(name, values, "runs.vary")  # checks the name and each value
        vary.append((axis.name, tuple(axis.values)))
    return Draw(n, seed, float(gr), (float(sd[0]), float(sd[1])), tuple(vary))


@dataclass
class TrialResult:
    """One told trial: a row of the trials table."""

    number: int
    params: dict[str, Any]
    state: str
    value: float | None = None
    constraints: dict[str, float] = field(default_factory=dict)
    rows: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None
    holdout: TrialResult | None = None  # the same parameters on the held-out draw

    @property
    def feasible(self) -> bool:
        return self.state == "COMPLETE" and all(v <= 0 for v in self.constraints.values())

    def table_row(self) -> dict[str, Any]:
        ok = [r for r in self.rows if r.get("error") is None]

        def worst(metric: str) -> float | None:
            v = [r[metric] for r in ok if r.get(metric) is not None]
            return max(v) if v else None

        return {"trial": self.number, "state": self.state, "value": self.value,
                "feasible": self.feasible, **{k: plain(v) for k, v in self.params.items()},
                **{f"constraint: {k}": v for k, v in self.constraints.items()},
                "runs": len(self.rows), "converged_runs": sum(1 for r in ok if r.get("converged")),
                "max_settle_time": worst("settle_time"),
                "max_icr_outside_fraction": worst("icr_outside_fraction"),
                "max_rest_mean_abs_vx": worst("rest_mean_abs_vx"),
                "max_rest_mean_abs_omega": worst("rest_mean_abs_omega"),
                "holdout_value": None if self.holdout is None else self.holdout.value,
                "holdout_feasible": None if self.holdout is None else self.holdout.feasible,
                "holdout_converged_runs": None if self.holdout is None else sum(
                    1 for r in self.holdout.rows if r.get("converged")),
                "error": self.error}


def evaluate(study: Study, number: int, params: Mapping[str, Any],
             rows: list[dict[str, Any]] | None, error: str | None) -> TrialResult:
    """The objective and constraint values of a trial from its runs' rows (grid order)."""
    res = TrialResult(number, dict(params), "FAIL", rows=rows or [], error=error)
    if error is not None or rows is None:
        return res
    bad = [r["error"] for r in rows if r.get("error") is not None]
    if bad:
        res.error = f"{len(bad)} runs raised, e.g. {bad[0]}"
        return res
    value, missing = study.objective.value(rows, study.duration)
    res.value = value
    res.state = "COMPLETE"
    res.constraints[f"{study.objective.metric} defined"] = missing / len(rows)
    for c in study.constraints:
        res.constraints[c.text] = c.value(rows)
    return res


@dataclass
class Outcome:
    trials: list[TrialResult]
    best: TrialResult | None
    interrupted: bool = False
    wall_s: float = 0.0
    optuna_study: Any = None  # for the importances


def best_trial(trials: Sequence[TrialResult], direction: str) -> TrialResult | None:
    """The best feasible trial (lowest number on ties); else the least infeasible one."""
    sign = 1.0 if direction == "minimize" else -1.0
    done = [t for t in trials if t.state == "COMPLETE"]
    feas = [t for t in done if t.feasible]
    if feas:
        return min(feas, key=lambda t: (sign * t.value, t.number))
    if done:
        return min(done, key=lambda t: (sum(max(0.0, v) for v in t.constraints.values()),
                                        sign * t.value, t.number))
    return None


def tune(study: Study, n_trials: int, run_one: RunOne, cluster: Cluster | InProcess, *,
         seed: int = 0, parallel: int = 4, startup_trials: int = 10, batch: int | None = None,
         progress: bool = True, on_batch=None, first: Mapping[str, Any] | None = None) -> Outcome:
    """Run ``n_trials`` trials, ``parallel`` at a time (see the module doc on determinism).

    ``first``: the values of trial 0 (``{dim name: value}``, e.g. :func:`current_values`),
    so that the search starts from them and its best is never worse on the training runs.
    ``on_batch(outcome)`` is called after each told batch (to write the tables)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup_trials)
    ostudy = optuna.create_study(direction=study.objective.direction, sampler=sampler)
    dists = {d.name: d.distribution() for d in study.dims}
    if first is not None:
        ostudy.enqueue_trial(dict(first))
    points = study.points()
    from tqdm import tqdm

    out = Outcome([], None)
    t0 = time.monotonic()
    bar = tqdm(total=n_trials, unit="trial", desc="tune", disable=not progress)
    try:
        while len(out.trials) < n_trials:
            asked = [ostudy.ask(dists) for _ in range(min(parallel, n_trials - len(out.trials)))]
            args, owner, errors = [], [], {}
            for j, trial in enumerate(asked):
                try:
                    ov = study.overrides(trial.params)
                    study.base.build(ov)
                except ParameterError as exc:
                    errors[j] = f"invalid parameters: {exc}"
                    continue
                n = batch or auto_batch(len(points) * len(asked), cluster.n_workers or 1)
                for s in range(0, len(points), n):
                    args.append((run_one, study.base, ov, points[s:s + n], study.duration,
                                 study.control_rate))
                    owner.append((j, s))
            got: dict[int, dict[int, list]] = {j: {} for j in range(len(asked))}
            for i, rows, exc in cluster.map_unordered(run_batch, args):
                j, s = owner[i]
                if exc is not None:
                    errors.setdefault(j, f"a task failed: {type(exc).__name__}: {exc}")
                else:
                    got[j][s] = rows
            for j, trial in enumerate(asked):  # told in trial order: reproducible
                rows = None if j in errors else [r for s in sorted(got[j]) for r in got[j][s]]
                res = evaluate(study, trial.number, trial.params, rows, errors.get(j))
                if res.state == "COMPLETE":
                    for name, v in res.constraints.items():
                        trial.set_constraint(name, v)
                    ostudy.tell(trial, res.value)
                else:
                    trial.set_user_attr("error", res.error)
                    ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
                out.trials.append(res)
            out.best = best_trial(out.trials, study.objective.direction)
            bar.update(len(asked))
            if out.best is not None and out.best.value is not None:
                bar.set_postfix_str(f"best {out.best.value:.4g}"
                                    + ("" if out.best.feasible else " (infeasible)"))
            out.wall_s = time.monotonic() - t0
            if on_batch is not None:
                on_batch(out)
    except KeyboardInterrupt:
        out.interrupted = True
    finally:
        bar.close()
    out.wall_s = time.monotonic() - t0
    out.optuna_study = ostudy
    return out


def current_values(study: Study) -> dict[str, Any]:
    """The value each searched dimension has in the ``--params`` files (or the spec's
    default); TuneError if one lies outside its range in the space."""
    full = study.base.full(study.fixed)
    out: dict[str, Any] = {}
    for d in study.dims:
        v = full[d.key.node][d.key.name]
        if d.key.index is not None:
            v = v[d.key.index]
        if d.choices is not None:
            if v not in d.choices:
                raise TuneError(f"--from-params: {d.name} = {v!r} is not one of the space's"
                                f" choices {list(d.choices)}")
        elif not d.low <= v <= d.high:
            raise TuneError(f"--from-params: {d.name} = {v!r} is outside the space's range"
                            f" [{d.low}, {d.high}]")
        out[d.name] = v
    return out


def score_holdout(study: Study, best: TrialResult, n: int, run_one: RunOne,
                  cluster: Cluster | InProcess, batch: int | None = None) -> TrialResult:
    """The best trial's parameters on a separate draw of ``n`` runs (not searched on)."""
    if study.draw is None:
        raise TuneError("--holdout needs runs drawn at random (runs: draw: in the space file)")
    points = study.draw.other(n).points()
    ov = study.overrides(best.params)
    size = batch or auto_batch(len(points), cluster.n_workers or 1)
    args = [(run_one, study.base, ov, points[s:s + size], study.duration, study.control_rate)
            for s in range(0, len(points), size)]
    starts = list(range(0, len(points), size))
    got, error = {}, None
    for i, rows, exc in cluster.map_unordered(run_batch, args):
        if exc is not None:
            error = f"a task failed: {type(exc).__name__}: {exc}"
        else:
            got[starts[i]] = rows
    rows = None if error else [r for s in sorted(got) for r in got[s]]
    return evaluate(study, best.number, best.params, rows, error)


def importances(outcome: Outcome) -> dict[str, float] | None:
    """PED-ANOVA importances (Optuna's default evaluator; no scikit-learn), if computable."""
    import warnings

    import optuna

    ostudy = outcome.optuna_study
    if ostudy is None or sum(t.state == "COMPLETE" for t in outcome.trials) < 4:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return dict(optuna.importance.get_param_importances(ostudy))
    except (ValueError, RuntimeError, ZeroDivisionError):
        return None


def _score(t: TrialResult) -> dict[str, Any]:
    return {"value": t.value, "feasible": t.feasible, "runs": len(t.rows),
            "converged_runs": sum(1 for r in t.rows if r.get("converged")),
            "constraints": t.constraints, "error": t.error}


def write_outputs(study: Study, outcome: Outcome, out: Path, params: list[str], fmt: str,
                  command: str, final: bool) -> None:
    """trials table, runs table; at the end also best.yaml and study.png."""
    from .results import write_table

    out.mkdir(parents=True, exist_ok=True)
    write_table(out / f"trials.{fmt}", [t.table_row() for t in outcome.trials], tail=("error",))
    runs = []
    for t in outcome.trials:
        runs += [{"trial": t.number, **r} for r in t.rows]
    write_table(out / f"runs.{fmt}", runs, tail=("converged", "error"))
    if not final:
        return
    best = outcome.best
    if best is not None:
        full = study.base.full(study.overrides(best.params))
        status = "feasible" if best.feasible else "INFEASIBLE: no trial met every constraint"
        header = (f"ssmr_tune: the best of {len(outcome.trials)} trials: trial {best.number},"
                  f" {study.objective.label} = {best.value:.6g} ({status})\n"
                  + "".join(f"  constraint {k}: {v:.4g} ({'met' if v <= 0 else 'VIOLATED'})\n"
                            for k, v in best.constraints.items())
                  + "tuned: " + ", ".join(f"{k} = {json.dumps(plain(v))}"
                                          for k, v in best.params.items()) + "\n"
                  + f"command: {command}\n"
                  "Every parameter of both nodes; use with --ros-args --params-file, or"
                  " ssmr_experiment --params.")
        text = params_yaml(full, node_sections(params), header)
        (out / "best.yaml").write_text(text)
        BaseParams.load([out / "best.yaml"]).build()  # it loads, as the nodes will
        doc = {"trial": best.number, "value": best.value, "feasible": best.feasible,
               "params": {k: plain(v) for k, v in best.params.items()},
               "constraints": best.constraints, "objective": study.objective.label,
               "train": {"value": best.value, "feasible": best.feasible,
                         "runs": len(best.rows),
                         "converged_runs": sum(1 for r in best.rows if r.get("converged"))}}
        h = best.holdout
        if h is not None:
            doc["holdout"] = {"value": h.value, "feasible": h.feasible, "runs": len(h.rows),
                              "converged_runs": sum(1 for r in h.rows if r.get("converged")),
                              "constraints": h.constraints, "seed": study.draw.other(1).seed
                              if study.draw is not None else None, "error": h.error}
        start = outcome.trials[0] if outcome.trials and outcome.trials[0].holdout else None
        if start is not None and start is not best:
            doc["from_params"] = {  # trial 0 (--from-params): the config's own values
                "params": {k: plain(v) for k, v in start.params.items()},
                "train": _score(start), "holdout": _score(start.holdout)}
        (out / "best.json").write_text(json.dumps(doc, indent=2) + "\n")
        if h is not None:
            write_table(out / f"holdout_runs.{fmt}", h.rows, tail=("converged", "error"))
    from .sweep_plot import plot_study

    rows = [{"trial": t.number, "value": t.value, "feasible": t.feasible, "params": t.params}
            for t in outcome.trials]
    plot_study(rows, [d.name for d in study.dims], study.objective.label, importances(outcome),
               out / "study.png", title=f"ssmr_tune: {len(outcome.trials)} trials, "
               f"{len(study.points())} runs each, {study.duration:g} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ssmr_tune", description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="The space file: config/tune_space.yaml (commented).")
    ap.add_argument("--params", nargs="+", required=True, metavar="FILE",
                    help="ROS 2 parameter YAML files: the parameters not searched")
    ap.add_argument("--space", type=Path, required=True, metavar="SPACE.yaml",
                    help="the search space, runs, objective and constraints")
    ap.add_argument("--trials", type=int, required=True, metavar="N")
    ap.add_argument("--out", type=Path, default=Path("runs/tune"), metavar="DIR")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="processes of the embedded Dask LocalCluster (default: one per"
                            " core); 0: in this process, without Dask")
    where.add_argument("--scheduler", metavar="ADDR", help="an existing Dask cluster")
    ap.add_argument("--seed", type=int, default=0, help="the TPE sampler's seed (0)")
    ap.add_argument("--parallel", type=int, default=4, metavar="B",
                    help="trials evaluated at once (4); part of the result: keep it to"
                         " reproduce a study")
    ap.add_argument("--startup-trials", type=int, default=10, metavar="N",
                    help="random trials before the TPE takes over (10)")
    ap.add_argument("--objective", metavar="METRIC[:AGG]",
                    help="instead of the space file's (default settle_time:max); AGG: "
                         + ", ".join(AGGREGATES))
    ap.add_argument("--maximize", action="store_true", help="maximize the objective")
    ap.add_argument("--constraint", action="append", metavar="'METRIC <= B'",
                    help="replaces the space file's constraints (repeatable): METRIC <= B,"
                         " METRIC >= B or METRIC (true in every run)")
    ap.add_argument("--no-constraints", action="store_true")
    ap.add_argument("--seeds", type=int, metavar="N", help="noise seeds 0..N-1 per trial")
    ap.add_argument("--starts", type=Path, metavar="FILE", help="start poses per trial (YAML)")
    ap.add_argument("--duration", type=float, help="simulated seconds per run (space file, 10)")
    ap.add_argument("--control-rate", type=float, metavar="HZ")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.NAME=VALUE")
    ap.add_argument("--holdout", type=int, default=0, metavar="N",
                    help="score the best trial on a separate draw of N runs (runs: draw: in the"
                         " space file); both scores go to best.json and the trials table")
    ap.add_argument("--from-params", action="store_true",
                    help="trial 0 takes the searched parameters' values from --params, so"
                         " that the search starts from the config and its best is no worse"
                         " on the training runs")
    ap.add_argument("--batch", type=int, metavar="N", help="runs per task (auto)")
    ap.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        study = _study(args)
    except (ParameterError, ValueError) as exc:
        print(f"ssmr_tune: {exc}", file=sys.stderr)
        return 2
    from .experiment import run_point

    try:
        check_metrics(study, run_point)
        first = current_values(study) if args.from_params else None
    except TuneError as exc:
        print(f"ssmr_tune: {exc}", file=sys.stderr)
        return 2
    command = "ssmr_tune " + " ".join(sys.argv[1:] if argv is None else argv)
    print(f"ssmr_tune: {args.trials} trials of {len(study.points())} runs, {args.parallel} at a"
          f" time, over {', '.join(d.name for d in study.dims)} -> {args.out}", file=sys.stderr)
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, stop)
    try:
        with (InProcess() if args.workers == 0 and not args.scheduler
              else Cluster(args.workers, args.scheduler)) as cluster:
            outcome = tune(study, args.trials, run_point, cluster, seed=args.seed,
                           parallel=args.parallel, startup_trials=args.startup_trials,
                           batch=args.batch, progress=not args.no_progress, first=first,
                           on_batch=lambda o: write_outputs(study, o, args.out, args.params,
                                                            args.format, command, False))
            if args.holdout > 0 and outcome.best is not None and not outcome.interrupted:
                outcome.best.holdout = score_holdout(study, outcome.best, args.holdout,
                                                     run_point, cluster, args.batch)
                start = outcome.trials[0] if first is not None else None
                if start is not None and start is not outcome.best and start.state == "COMPLETE":
                    # Did the search beat the config on runs it did not see?
                    start.holdout = score_holdout(study, start, args.holdout, run_point,
                                                  cluster, args.batch)
        write_outputs(study, outcome, args.out, args.params, args.format, command, True)
    except SweepError as exc:
        print(f"ssmr_tune: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ssmr_tune: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)
    best = outcome.best
    n = len(outcome.trials)
    rate = n / outcome.wall_s if outcome.wall_s > 0 else float("nan")
    if best is None:
        print(f"ssmr_tune: none of {n} trials completed (see {args.out}/trials.{args.format})",
              file=sys.stderr)
        return 1
    print(f"{n} trials in {outcome.wall_s:.1f} s ({rate:.2f} trials/s); best: trial"
          f" {best.number}, {study.objective.label} = {best.value:.4g}"
          + ("" if best.feasible else " (INFEASIBLE: no trial met every constraint)"))
    for k, v in best.params.items():
        print(f"  {k} = {json.dumps(plain(v))}")
    start = outcome.trials[0]
    if start.holdout is not None and start is not best and start.value is not None:
        h = start.holdout
        print(f"trial 0 (--from-params): train {start.value:.4g}"
              + ("" if start.feasible else " (INFEASIBLE)") + ", held out "
              + ("-" if h.value is None else f"{h.value:.4g}")
              + ("" if h.feasible else " (INFEASIBLE there)"))
    if best.holdout is not None:
        h = best.holdout
        print(f"held out ({len(h.rows)} other runs): {study.objective.label} ="
              f" {'-' if h.value is None else f'{h.value:.4g}'}"
              + ("" if h.feasible else " (INFEASIBLE there)") + f"; train: {best.value:.4g}")
    print(f"best parameters: {args.out / 'best.yaml'}")
    if outcome.interrupted:
        print("ssmr_tune: interrupted: the outputs hold the trials done", file=sys.stderr)
        return 130
    return 0


def check_metrics(study: Study, run_one: RunOne) -> None:
    """The objective's and the constraints' metrics exist: a run of a few samples, here."""
    ctrl, sim = study.base.build(study.fixed)
    rate = study.control_rate or sim.odom_rate
    names = {*run_one(ctrl, sim, 5.0 / rate, study.control_rate), "converged"}
    for metric, what in ((study.objective.metric, "objective"),
                         *((c.metric, f"constraint {c.text!r}") for c in study.constraints)):
        if metric not in names:
            raise TuneError(f"{what}: unknown metric {metric!r} (metrics: "
                            f"{', '.join(sorted(names))})")


def _study(args) -> Study:
    if args.trials < 1:
        raise TuneError(f"--trials: expected >= 1 (got {args.trials})")
    if args.parallel < 1:
        raise TuneError(f"--parallel: expected >= 1 (got {args.parallel})")
    if args.batch is not None and args.batch < 1:
        raise TuneError(f"--batch: expected >= 1 (got {args.batch})")
    doc = load_space(args.space)
    dims = [parse_dim(str(k), v) for k, v in doc["space"].items()]
    runs = doc.get("runs") or {}
    if not isinstance(runs, dict):
        raise TuneError("runs: expected a mapping (seeds, starts, vary, duration, control_rate)")
    runs = dict(runs)
    if args.seeds is not None:
        runs["seeds"] = args.seeds
    if args.starts is not None:
        runs["starts"] = read_starts(args.starts)
    axes = run_axes(runs)
    draw = parse_draw(runs)
    if args.holdout < 0 or (args.holdout and draw is None):
        raise TuneError("--holdout N (>= 0) needs runs drawn at random: runs: draw: in the"
                        " space file")
    tuned = {d.key for d in dims}
    for name, _ in (draw.vary if draw else ()):
        if parse_key(name) in tuned:
            raise TuneError(f"{name} is both searched and varied over the runs")
    for a in axes:
        if a.key in tuned:
            raise TuneError(f"{a.key} is both searched and varied over the runs")
    duration = args.duration if args.duration is not None else float(runs.get("duration", 10.0))
    rate = args.control_rate if args.control_rate is not None else runs.get("control_rate")
    if duration <= 0 or (rate is not None and rate <= 0):
        raise TuneError("duration and control_rate must be > 0")
    objective = parse_objective(args.objective or doc.get("objective"))
    if args.maximize:
        objective = Objective(objective.metric, objective.aggregate, "maximize", objective.missing)
    if args.no_constraints:
        texts: Sequence[str] = ()
    elif args.constraint:
        texts = args.constraint
    else:
        texts = doc.get("constraints", DEFAULT_CONSTRAINTS) or ()
    constraints = [parse_constraint(t) for t in texts]
    fixed = {}
    for item in args.set:
        k, v = parse_assignment(item)
        fixed[str(k)] = v
    base = BaseParams.load(args.params)
    study = Study(base, dims, axes, objective, constraints, fixed, duration,
                  None if rate is None else float(rate), draw)
    # The space's corners and the runs must be valid before any trial runs.
    study.base.build(fixed)
    for p in study.points():
        study.base.build_node("ssmr_sim", {**fixed, **p})
    return study


if __name__ == "__main__":
    sys.exit(main())
