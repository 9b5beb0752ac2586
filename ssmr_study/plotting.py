"""The four-panel figure of the paper's Fig. 3/4, for one run or several overlaid.

Drawn with matplotlib's object API on its Agg canvas (no pyplot, no GUI backend). Each
time series is reduced to its envelope before drawing (:func:`envelope`: the minimum and
the maximum of each of ``ENVELOPE_BINS`` time bins, in time order), so that the figure
costs the same for a run of 10 s or of 10 min and shows every excursion; the path keeps
every sample up to ``PATH_POINTS`` and every k-th beyond. The layout is fixed (no
``tight_layout``, legends at fixed corners): a second draw to measure text, or a search
for the emptiest corner over every point, cost more than the run.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ssmr_control.params import position_bound

from .metrics import ICR_OMEGA_MIN, RunData

ENVELOPE_BINS = 1200  # per time series: about one bin per pixel column of a panel
PATH_POINTS = 20_000  # samples of the path drawn at most
_CYCLE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
          "#7f7f7f", "#bcbd22", "#17becf"]  # matplotlib's default colour cycle


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to the samples holding each bin's minimum and maximum (nan is
    skipped; an all-nan bin keeps a nan, a gap in the line). Unchanged when short."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n <= 4 * bins:
        return t, y
    m = -(-n // bins)
    yy = np.full(m * bins, np.nan)
    yy[:n] = y
    yy = yy.reshape(bins, m)
    nan = np.isnan(yy)
    lo = np.where(nan, np.inf, yy).argmin(axis=1)
    hi = np.where(nan, -np.inf, yy).argmax(axis=1)
    base = np.arange(bins) * m
    idx = np.unique(np.concatenate([base + lo, base + hi]))
    idx = idx[idx < n]
    return t[idx], y[idx]


@dataclass
class PlotSetup:
    """What the bounds in the figure come from."""

    goal: tuple[float, float, float]
    a: float
    b: float
    gamma: float
    epsilon: tuple[float, float, float]
    k2: float
    half_track: float = 0.035  # m, only for drawing the robot outline


def _outline(ax, X, Y, th, s: PlotSetup, color) -> None:
    # Body rectangle from the rear axle (-a) to the front axle (+b), with a nose mark.
    c = s.half_track
    pts = np.array([[-s.a, -c], [s.b, -c], [s.b, c], [-s.a, c], [-s.a, -c], [s.b, 0.0],
                    [s.b, c]])
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    w = pts @ R.T + [X, Y]
    ax.plot(w[:, 0], w[:, 1], color=color, lw=0.6, alpha=0.8)


def plot_runs(runs: list[tuple[str, RunData]], setup: PlotSetup, path: Path,
              title: str | None = None, outlines: int = 25) -> Path:
    """Path with robot outlines, errors with bounds, x_ICR with [-a, b], velocities with Gamma."""
    was = gc.isenabled()
    gc.disable()  # matplotlib makes thousands of small objects: no collection in between
    try:
        return _plot_runs(runs, setup, path, title, outlines)
    finally:
        if was:
            gc.enable()


def _plot_runs(runs: list[tuple[str, RunData]], setup: PlotSetup, path: Path,
               title: str | None, outlines: int) -> Path:
    fig = Figure(figsize=(12, 9))
    FigureCanvasAgg(fig)
    axs = fig.subplots(2, 2)
    ax_path, ax_err, ax_icr, ax_vel = axs.ravel()
    gx, gy, gth = setup.goal
    pb = position_bound(setup.epsilon, setup.k2)
    colors = _CYCLE
    for i, (label, r) in enumerate(runs):
        col = colors[i % len(colors)]
        pre = f"{label}: " if len(runs) > 1 else ""
        step = max(1, -(-len(r.X) // PATH_POINTS))
        ax_path.plot(r.X[::step], r.Y[::step], color=col, lw=1.2, label=label or None)
        # Stroboscopic view: outlines equally spaced in time.
        for k in np.linspace(0, len(r.t) - 1, outlines).astype(int):
            _outline(ax_path, r.X[k], r.Y[k], r.theta[k], setup, col)
        ex, ey = r.X - gx, r.Y - gy
        eth = (r.theta - gth + np.pi) % (2 * np.pi) - np.pi
        ls = "-" if len(runs) == 1 else ["-", "--", ":", "-."][i % 4]
        ax_err.plot(*envelope(r.t, ex), ls, color=colors[0], lw=1, label=f"{pre}X~ (m)")
        ax_err.plot(*envelope(r.t, ey), ls, color=colors[1], lw=1, label=f"{pre}Y~ (m)")
        ax_err.plot(*envelope(r.t, eth), ls, color=colors[2], lw=1,
                    label=f"{pre}theta~ (rad)")
        turning = np.abs(r.omega) > ICR_OMEGA_MIN
        x_icr = np.full_like(r.omega, np.nan)
        x_icr[turning] = -r.v_y[turning] / r.omega[turning]
        ax_icr.plot(*envelope(r.t, x_icr), color=col, lw=0.8, label=label or None)
        ax_vel.plot(*envelope(r.cmd_t, r.cmd_v_x), ls, color=colors[0], lw=0.8,
                    label=f"{pre}v_x (m/s)")
        ax_vel.plot(*envelope(r.cmd_t, r.cmd_omega), ls, color=colors[1], lw=0.8,
                    label=f"{pre}omega (rad/s)")
        ax_vel.plot(*envelope(r.t, r.v_y), ls, color=colors[2], lw=0.8,
                    label=f"{pre}v_y (m/s)")
        ax_vel.plot(*envelope(r.cmd_t, np.abs(r.cmd_v_x * r.cmd_omega)), ls, color=colors[3],
                    lw=0.8, label=f"{pre}|v_x omega| (m/s^2)")
    ax_path.plot([gx], [gy], "k+", ms=12, label="goal")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set(xlabel="X (m)", ylabel="Y (m)", title="(a) path, robot every 1/25 of the run")
    ax_path.legend(fontsize=7, loc="upper right")
    for bound, name in ((setup.epsilon[0], "eps1"), (pb, "position bound (46)")):
        ax_err.axhline(bound, color="gray", ls="--", lw=0.7)
        ax_err.axhline(-bound, color="gray", ls="--", lw=0.7)
        ax_err.annotate(name, (0.99, bound), xycoords=("axes fraction", "data"), ha="right",
                        va="bottom", fontsize=7, color="gray")
    ax_err.set(xlabel="t (s)", title="(b) errors, with the bounds eps1 and (46)")
    ax_err.legend(fontsize=7, ncol=2 if len(runs) > 1 else 1, loc="upper right")
    ax_icr.axhspan(-setup.a, setup.b, color="tab:green", alpha=0.15, label="[-a, b]")
    ax_icr.set_ylim(-6 * setup.a, 6 * setup.b)
    t_lo = min(float(r.t[0]) for _, r in runs if len(r.t))
    t_hi = max(float(r.t[-1]) for _, r in runs if len(r.t))
    if t_hi > t_lo:
        ax_icr.set_xlim(t_lo, t_hi)  # the same span as the other panels, even if x_ICR is nan
    ax_icr.set(xlabel="t (s)", ylabel="x_ICR (m)",
               title=f"(c) x_ICR = -v_y/omega (|omega| > {ICR_OMEGA_MIN} rad/s)")
    ax_icr.legend(fontsize=7, loc="upper right")
    ax_vel.axhline(setup.gamma, color="tab:red", ls="--", lw=0.8, label="Gamma")
    ax_vel.set(xlabel="t (s)", title="(d) velocities and |v_x omega| against Gamma")
    lim = max(2.0 * setup.gamma, 1.0)
    ax_vel.set_ylim(-lim, 1.3 * lim)
    ax_vel.legend(fontsize=7, ncol=2, loc="upper right")
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.06, top=0.93 if title else 0.965,
                        wspace=0.16, hspace=0.24)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def plot_run(res, path: Path) -> Path:
    """Figure of an offline :class:`ssmr_study.experiment.Result`."""
    c, s = res.controller, res.sim
    setup = PlotSetup(c.goal, s.a, s.b, c.gamma, c.epsilon, c.k2)
    title = (f"Gamma = {c.gamma:g}, control {res.metrics['control_rate']:g} Hz,"
             f" {c.discretization} law, {s.friction} friction")
    return plot_runs([("", res.run_data())], setup, path, title=title)
