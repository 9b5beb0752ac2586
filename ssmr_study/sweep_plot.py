"""Figures of sweeps and studies: a metric over swept parameters; a tuning study (matplotlib)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .results import read_table  # noqa: E402
from .runparams import parse_key  # noqa: E402

AGGREGATES = {"mean": np.mean, "median": np.median, "min": np.min, "max": np.max}


class PlotError(ValueError):
    """A plot that cannot be drawn from this table (unknown column, ...): exit code 2."""


def _label(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _hashable(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, (list, tuple)) else v


def _values(rows: Sequence[Mapping[str, Any]], name: str) -> list[Any]:
    """The distinct values of a column, sorted when they are numbers."""
    seen: dict[Any, Any] = {}
    for r in rows:
        seen.setdefault(_hashable(r.get(name)), r.get(name))
    vals = list(seen.values())
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        vals.sort()
    return vals


def _aggregate(values: list[Any], agg: str) -> float:
    """NaN when there is no run, or when the metric is undefined in one of them."""
    if not values or any(v is None or (isinstance(v, float) and math.isnan(v)) for v in values):
        return math.nan
    return float(AGGREGATES[agg](np.asarray(values, dtype=float)))


def _column(name: str, names: Sequence[str]) -> str:
    if name in names:
        return name
    try:
        key = str(parse_key(name))  # gamma -> ssmr_controller.gamma
    except ValueError:
        key = name
    if key not in names:
        raise PlotError(f"{name!r} is not a swept parameter of this table (swept: "
                        f"{', '.join(names) or 'none'})")
    return key


def plot_table(table: Path, metric: str, x: str, y: str | None = None, by: str | None = None,
               agg: str = "mean", output: Path | None = None) -> Path:
    """Lines of ``metric`` over ``x`` (one per value of ``by``), or a heat map over ``x``
    and ``y``; the runs that differ in the other swept parameters are combined by ``agg``
    (lines: with their min-max band). Returns the figure's path."""
    path = Path(table)
    if path.is_dir():
        path = next((path / f"results.{f}" for f in ("parquet", "csv")
                     if (path / f"results.{f}").exists()), path / "results.parquet")
    if not path.exists():
        raise PlotError(f"no results table at {path}")
    rows = [r for r in read_table(path) if r.get("error") is None]
    if not rows:
        raise PlotError(f"{path}: no successful runs")
    swept = [c for c in rows[0] if "." in c]
    if metric not in rows[0] or metric in swept:
        metrics = [c for c in rows[0] if c not in swept and c != "error"]
        raise PlotError(f"{metric!r} is not a metric of this table (metrics: {', '.join(metrics)})")
    x = _column(x, swept)
    y = _column(y, swept) if y else None
    by = _column(by, swept) if by else None
    if y and by:
        raise PlotError("--by is for lines, --y for a heat map: give one of them")
    xs = _values(rows, x)
    others = [c for c in swept if c not in (x, y, by)]
    what = f"{agg} over {', '.join(others)}" if others else ""
    fig, ax = plt.subplots(figsize=(8, 5.5))
    if y is None:
        groups = _values(rows, by) if by else [None]
        for g in groups:
            sel = [r for r in rows if by is None or _hashable(r[by]) == _hashable(g)]
            per_x = [[r[metric] for r in sel if _hashable(r[x]) == _hashable(v)] for v in xs]
            ys = [_aggregate(v, agg) for v in per_x]
            pos = np.arange(len(xs)) if not _numeric(xs) else np.asarray(xs, dtype=float)
            line, = ax.plot(pos, ys, "o-", label=f"{by} = {_label(g)}" if by else None)
            if others:
                lo = [_aggregate(v, "min") for v in per_x]
                hi = [_aggregate(v, "max") for v in per_x]
                ax.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
        if not _numeric(xs):
            ax.set_xticks(np.arange(len(xs)), [_label(v) for v in xs], rotation=30, ha="right")
        ax.set(xlabel=x, ylabel=f"{metric} ({agg})" if others else metric)
        if by:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        title = f"{metric} over {x}" + (f"; {what}, band: min-max" if what else "")
    else:
        ys_ = _values(rows, y)
        grid = np.full((len(ys_), len(xs)), np.nan)
        for j, vy in enumerate(ys_):
            for i, vx in enumerate(xs):
                grid[j, i] = _aggregate([r[metric] for r in rows if _hashable(r[x]) ==
                                         _hashable(vx) and _hashable(r[y]) == _hashable(vy)], agg)
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
        im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap)
        fig.colorbar(im, ax=ax, label=f"{metric} ({agg})" if others else metric)
        ax.set_xticks(np.arange(len(xs)), [_label(v) for v in xs], rotation=30, ha="right")
        ax.set_yticks(np.arange(len(ys_)), [_label(v) for v in ys_])
        if grid.size <= 144:
            for (j, i), v in np.ndenumerate(grid):
                dark = math.isnan(v) or im.norm(v) > 0.6  # viridis is bright at the top
                ax.text(i, j, "-" if math.isnan(v) else f"{v:.3g}", ha="center", va="center",
                        fontsize=7, color="k" if dark else "w")
        ax.set(xlabel=x, ylabel=y)
        title = f"{metric} over {x} and {y}" + (f"; {what}" if what else "")
    ax.set_title(title + "\n(no point: undefined in a run, e.g. never settled)", fontsize=9)
    fig.tight_layout()
    if output is None:
        stem = "_".join(s.replace(".", "-") for s in (metric, x, y) if s)
        output = path.parent / f"plot_{stem}.png"
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output


def _numeric(vals: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def plot_study(trials: Sequence[Mapping[str, Any]], params: Sequence[str], objective: str,
               importances: Mapping[str, float] | None, path: Path, title: str = "") -> Path:
    """A tuning study: the objective of each trial with the best so far (feasible trials
    only), the parameter importances, and a slice plot (objective over each parameter)."""
    n = len(params)
    cols = min(3, max(1, n))
    rows_ = 1 + math.ceil(n / cols)
    fig = plt.figure(figsize=(4.2 * max(cols, 2), 3.4 * rows_))
    gs = fig.add_gridspec(rows_, max(cols, 2))
    done = [t for t in trials if t.get("value") is not None]
    feas = [t for t in done if t.get("feasible")]
    bad = [t for t in done if not t.get("feasible")]
    ax = fig.add_subplot(gs[0, : max(cols, 2) - (1 if importances else 0)])
    ax.plot([t["trial"] for t in feas], [t["value"] for t in feas], "o", color="tab:blue",
            label="feasible")
    ax.plot([t["trial"] for t in bad], [t["value"] for t in bad], "x", color="0.6",
            label="infeasible")
    best, xs, ys = math.inf, [], []
    for t in sorted(feas, key=lambda t: t["trial"]):
        best = min(best, t["value"])
        xs.append(t["trial"])
        ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", color="tab:red", label="best so far")
    ax.set(xlabel="trial", ylabel=objective, title="optimization history")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if importances:
        ax = fig.add_subplot(gs[0, max(cols, 2) - 1])
        names = list(importances)[::-1]
        ax.barh(range(len(names)), [importances[k] for k in names], color="tab:blue")
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set(xlabel="importance (PED-ANOVA)", title="parameter importances")
    for i, p in enumerate(params):
        ax = fig.add_subplot(gs[1 + i // cols, i % cols])
        for group, style, label in ((feas, "o", "feasible"), (bad, "x", "infeasible")):
            pts = [(t["params"][p], t["value"]) for t in group if p in t["params"]]
            if pts:
                vals = [a for a, _ in pts]
                pos = vals if _numeric(vals) else [str(a) for a in vals]
                ax.plot(pos, [b for _, b in pts], style, ms=4,
                        color="tab:blue" if group is feas else "0.6", label=label)
        ax.set(xlabel=p, ylabel=objective)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
