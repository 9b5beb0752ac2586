"""The four-panel figure of the paper's Fig. 3/4, for one run or several overlaid.

In two steps, so that the command line can draw in another process while it runs
(:mod:`ssmr_study.plot_process`): :func:`prepare` reduces the runs to what is drawn, with
numpy alone (a plain dict of arrays, cheap to send); :func:`draw` draws that with
matplotlib's object API on its Agg canvas (no pyplot, no GUI backend), imported on first use.

Each time series is reduced to its envelope (:func:`envelope`: the samples holding the
minimum and the maximum of each of ``ENVELOPE_BINS`` time bins, in time order), so that the
figure costs the same for a run of 10 s or of 10 min and shows every excursion; the path keeps
every sample up to ``PATH_POINTS`` and every k-th beyond, and the last. The layout is fixed (no
``tight_layout``, legends at fixed corners): a second draw to measure text, or a search
for the emptiest corner over every point, cost more than the run.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .metrics import RunData

ENVELOPE_BINS = 1200  # per time series: about one bin per pixel column of a panel
PATH_POINTS = 20_000  # samples of the path drawn at most
DPI = 110  # 1320 x 990 pixels
FIGSIZE = (12.0, 9.0)  # inches
#: zlib level of plot.png: 1 encodes in about half the time of Pillow's default 6, for a
#: file 10 % larger; the pixels are the same (PNG is lossless).
PNG_COMPRESS_LEVEL = 1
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


def _outlines(X: np.ndarray, Y: np.ndarray, th: np.ndarray, s: PlotSetup) -> np.ndarray:
    """Body rectangles from the rear axle (-a) to the front axle (+b), with a nose mark, at
    the poses ``(X, Y, th)``: an array (poses, 7, 2)."""
    c = s.half_track
    pts = np.array([[-s.a, -c], [s.b, -c], [s.b, c], [-s.a, c], [-s.a, -c], [s.b, 0.0],
                    [s.b, c]])
    cos, sin = np.cos(th)[:, None], np.sin(th)[:, None]
    return np.stack([pts[:, 0] * cos - pts[:, 1] * sin + np.asarray(X)[:, None],
                     pts[:, 0] * sin + pts[:, 1] * cos + np.asarray(Y)[:, None]], axis=-1)


def prepare(runs: list[tuple[str, RunData]], setup: PlotSetup, title: str | None = None,
            outlines: int = 25) -> dict[str, Any]:
    """What :func:`draw` draws of ``runs``, reduced (:func:`envelope`, ``PATH_POINTS``):
    numpy arrays, strings and floats in a dict, pickled as they are."""
    from ssmr_control.params import position_bound

    from .metrics import ICR_OMEGA_MIN

    gx, gy, gth = setup.goal
    spec: dict[str, Any] = {
        "title": title, "goal": (float(gx), float(gy)), "a": setup.a, "b": setup.b,
        "gamma": setup.gamma, "eps1": float(setup.epsilon[0]),
        "position_bound": position_bound(setup.epsilon, setup.k2),
        "icr_omega_min": ICR_OMEGA_MIN, "runs": [],
        "t_range": (min((float(r.t[0]) for _, r in runs if len(r.t)), default=0.0),
                    max((float(r.t[-1]) for _, r in runs if len(r.t)), default=0.0))}
    for label, r in runs:
        n = len(r.X)
        step = max(1, -(-n // PATH_POINTS))
        keep = np.r_[0:n:step, n - 1] if n and (n - 1) % step else slice(None, None, step)
        k = np.linspace(0, len(r.t) - 1, outlines).astype(int)  # equally spaced in time
        eth = (r.theta - gth + np.pi) % (2 * np.pi) - np.pi
        turning = np.abs(r.omega) > ICR_OMEGA_MIN
        x_icr = np.full_like(r.omega, np.nan, dtype=float)
        x_icr[turning] = -r.v_y[turning] / r.omega[turning]
        spec["runs"].append({
            "label": label,
            "path": (np.asarray(r.X[keep], float), np.asarray(r.Y[keep], float)),  # + the end
            "outlines": _outlines(r.X[k], r.Y[k], r.theta[k], setup) if len(r.t) else
            np.empty((0, 7, 2)),
            "errors": [envelope(r.t, r.X - gx), envelope(r.t, r.Y - gy), envelope(r.t, eth)],
            "x_icr": envelope(r.t, x_icr),
            "velocities": [envelope(r.cmd_t, r.cmd_v_x), envelope(r.cmd_t, r.cmd_omega),
                           envelope(r.t, r.v_y),
                           envelope(r.cmd_t, np.abs(r.cmd_v_x * r.cmd_omega))]})
    return spec


def skip_artist_docstrings() -> bool:
    """Have matplotlib, imported from now on, skip writing its artists' docstrings: a third
    of its import time. Only for a process that draws and reads no docstring (the plot's
    process of :mod:`ssmr_study.plot_process`); what is drawn is the same.

    As each artist class is defined, matplotlib writes the docstring and signature of its
    ``set()`` from the docstrings of all its setters (``Artist._update_set_signature_and_
    docstring``), and its ``%(Line2D:kwdoc)s`` placeholders from the same (``kwdoc``): both
    only docstrings (``set()`` still takes every property). Replaced by what marks ``set()``
    as generated, and an empty text. False, and nothing changed, if this matplotlib has no
    such functions or was imported already."""
    import sys

    if "matplotlib.figure" in sys.modules:
        return False
    import matplotlib.artist as artist

    cls = artist.Artist
    if not (callable(getattr(artist, "kwdoc", None))
            and callable(getattr(cls, "_update_set_signature_and_docstring", None))
            and getattr(cls.set, "_autogenerated_signature", False)):
        return False

    def mark_set(c) -> None:  # what __init_subclass__ looks for in a parent's set()
        c.set._autogenerated_signature = True

    cls._update_set_signature_and_docstring = classmethod(mark_set)
    artist.kwdoc = lambda a: ""
    return True


def blank() -> Figure:
    """The figure before any data: its canvas, four axes with their grids (what
    :func:`draw` can be given, made while the run goes on)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    FigureCanvasAgg(fig)
    for ax in fig.subplots(2, 2).ravel():
        ax.grid(alpha=0.3)
    return fig


#: Ticks made per axis ahead of the data (:func:`warm_up`): about what the locator chooses.
TICKS = 10


def warm_up(fig: Figure, axes: tuple[int, ...] | None = None) -> Iterator[None]:
    """The part of :func:`draw` that needs no data, done on ``fig`` (a :func:`blank` one) in
    steps, so that the drawing process can stop as soon as the run's data arrive: the
    renderer and the font, then each axis' tick artists (which :func:`draw` reuses), of
    the axes numbered ``axes`` (default: all)."""
    from matplotlib.font_manager import FontProperties

    fig.canvas.get_renderer().get_text_width_height_descent(
        "0.5", FontProperties(size=10), ismath=False)  # loads the font file
    yield
    for i, ax in enumerate(fig.axes):
        if axes is not None and i not in axes:
            continue
        for axis in (ax.xaxis, ax.yaxis):
            axis.get_major_ticks(TICKS)
            yield


def draw(spec: dict[str, Any], path: Path, fig: Figure | None = None) -> Path:
    """Path with robot outlines, errors with bounds, x_ICR with [-a, b], velocities with
    Gamma, of :func:`prepare`'s ``spec``, into ``path`` (``fig``: a :func:`blank` one)."""
    was = gc.isenabled()
    gc.disable()  # matplotlib makes thousands of small objects: no collection in between
    try:
        return _draw(spec, Path(path), fig if fig is not None else blank())
    finally:
        if was:
            gc.enable()


def _title(ax, text: str) -> None:
    # At the height matplotlib would choose (the axes' top: no tick labels or offset text
    # above it), given: else it measures every tick label of the axes to find it, before
    # drawing them, which is a fifth of the figure's cost.
    ax.set_title(text, y=1.0)


def _draw(spec: dict[str, Any], path: Path, fig: Figure) -> Path:
    for panel in PANELS:
        panel(fig, spec)
    _layout(fig, spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, **({"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}}
                                  if path.suffix.lower() == ".png" else {}))
    return path


def _panel_path(fig: Figure, spec: dict[str, Any]) -> None:
    from matplotlib.collections import LineCollection

    ax_path = fig.axes[0]
    gx, gy = spec["goal"]
    runs = spec["runs"]
    for i, r in enumerate(runs):
        col = _CYCLE[i % len(_CYCLE)]
        ax_path.plot(*r["path"], color=col, lw=1.2, label=r["label"] or None)
        # Stroboscopic view, one artist for all outlines (each one line, as separate lines).
        ax_path.add_collection(LineCollection(r["outlines"], colors=col, linewidths=0.6,
                                              alpha=0.8, zorder=2), autolim=True)
    ax_path.plot([gx], [gy], "k+", ms=12, label="goal")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set(xlabel="X (m)", ylabel="Y (m)")
    _title(ax_path, "(a) path, robot every 1/25 of the run")
    ax_path.legend(fontsize=7, loc="upper right")


def _style(runs: list, i: int) -> tuple[str, str]:
    """The line style and the label prefix of run ``i`` in the panels of time series."""
    if len(runs) == 1:
        return "-", ""
    return ["-", "--", ":", "-."][i % 4], f"{runs[i]['label']}: "


def _panel_errors(fig: Figure, spec: dict[str, Any]) -> None:
    ax_err = fig.axes[1]
    runs = spec["runs"]
    for i, r in enumerate(runs):
        ls, pre = _style(runs, i)
        for (t, y), c, name in zip(r["errors"], _CYCLE, ("X~ (m)", "Y~ (m)", "theta~ (rad)")):
            ax_err.plot(t, y, ls, color=c, lw=1, label=f"{pre}{name}")
    for bound, name in ((spec["eps1"], "eps1"), (spec["position_bound"], "position bound (46)")):
        ax_err.axhline(bound, color="gray", ls="--", lw=0.7)
        ax_err.axhline(-bound, color="gray", ls="--", lw=0.7)
        ax_err.annotate(name, (0.99, bound), xycoords=("axes fraction", "data"), ha="right",
                        va="bottom", fontsize=7, color="gray")
    ax_err.set(xlabel="t (s)")
    _title(ax_err, "(b) errors, with the bounds eps1 and (46)")
    ax_err.legend(fontsize=7, ncol=2 if len(runs) > 1 else 1, loc="upper right")


def _panel_icr(fig: Figure, spec: dict[str, Any]) -> None:
    ax_icr = fig.axes[2]
    for i, r in enumerate(spec["runs"]):
        ax_icr.plot(*r["x_icr"], color=_CYCLE[i % len(_CYCLE)], lw=0.8, label=r["label"] or None)
    a, b = spec["a"], spec["b"]
    ax_icr.axhspan(-a, b, color="tab:green", alpha=0.15, label="[-a, b]")
    ax_icr.set_ylim(-6 * a, 6 * b)
    t_lo, t_hi = spec["t_range"]
    if t_hi > t_lo:
        ax_icr.set_xlim(t_lo, t_hi)  # the same span as the other panels, even if x_ICR is nan
    ax_icr.set(xlabel="t (s)", ylabel="x_ICR (m)")
    _title(ax_icr, f"(c) x_ICR = -v_y/omega (|omega| > {spec['icr_omega_min']} rad/s)")
    ax_icr.legend(fontsize=7, loc="upper right")


def _panel_velocities(fig: Figure, spec: dict[str, Any]) -> None:
    ax_vel = fig.axes[3]
    runs = spec["runs"]
    for i, r in enumerate(runs):
        ls, pre = _style(runs, i)
        for (t, y), c, name in zip(r["velocities"], _CYCLE,
                                   ("v_x (m/s)", "omega (rad/s)", "v_y (m/s)",
                                    "|v_x omega| (m/s^2)")):
            ax_vel.plot(t, y, ls, color=c, lw=0.8, label=f"{pre}{name}")
    gamma = spec["gamma"]
    ax_vel.axhline(gamma, color="tab:red", ls="--", lw=0.8, label="Gamma")
    ax_vel.set(xlabel="t (s)")
    _title(ax_vel, "(d) velocities and |v_x omega| against Gamma")
    lim = max(2.0 * gamma, 1.0)
    ax_vel.set_ylim(-lim, 1.3 * lim)
    ax_vel.legend(fontsize=7, ncol=2, loc="upper right")


#: The panels (a)-(d), in the order of ``fig.axes``: each adds its artists to its axes.
PANELS = (_panel_path, _panel_errors, _panel_icr, _panel_velocities)


def _layout(fig: Figure, spec: dict[str, Any]) -> None:
    title = spec["title"]
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.06, top=0.93 if title else 0.965,
                        wspace=0.16, hspace=0.24)


# -- the figure in two halves, drawn by two processes (ssmr_study.plot_process) -------------
#: The figure's halves: the axes each draws (the top one also the figure's title). They
#: share no pixel (the layout leaves a band of about 20 blank pixel rows between the rows of
#: panels), so the two drawings, laid over each other, are the figure drawn whole.
HALVES = {"top": (0, 1), "bottom": (2, 3)}


def render_half(spec: dict[str, Any], fig: Figure, half: str) -> np.ndarray:
    """Draw the panels of ``half`` (:data:`HALVES`) of ``spec`` on ``fig`` (a :func:`blank`
    one), the others left blank: the canvas' pixels, rows by columns by RGBA (a view)."""
    was = gc.isenabled()
    gc.disable()
    try:
        mine = HALVES[half]
        for i, (panel, ax) in enumerate(zip(PANELS, fig.axes)):
            if i in mine:
                panel(fig, spec)
            else:
                ax.set_visible(False)
        _layout(fig, spec)
        if half != "top" and fig._suptitle is not None:
            fig._suptitle.set_visible(False)
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())
    finally:
        if was:
            gc.enable()


def overlay(under: np.ndarray, over: np.ndarray, fig: Figure) -> np.ndarray:
    """``over``'s pixels that are not the figure's background, laid on ``under`` (in place):
    two halves of :func:`render_half` made into the whole figure."""
    from matplotlib.colors import to_rgba_array

    bg = (to_rgba_array(fig.get_facecolor()) * 255).round().astype(np.uint8).view(np.uint32)
    u32 = under.view(np.uint32)
    o32 = over.view(np.uint32)
    np.copyto(u32, o32, where=o32 != bg[0, 0])
    return under


def save_pixels(pixels: np.ndarray, path: Path, fig: Figure) -> Path:
    """``pixels`` (rows by columns by RGBA) into ``path`` as ``fig.savefig`` writes the
    figure drawn there (the same PNG, to the byte)."""
    import matplotlib.image as mimage

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lower()[1:] or "png"
    mimage.imsave(path, pixels, format=fmt, origin="upper", dpi=fig.dpi,
                  pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL} if fmt == "png" else None)
    return path


def plot_runs(runs: list[tuple[str, RunData]], setup: PlotSetup, path: Path,
              title: str | None = None, outlines: int = 25) -> Path:
    """Path with robot outlines, errors with bounds, x_ICR with [-a, b], velocities with
    Gamma, drawn here (:func:`prepare`, then :func:`draw`)."""
    return draw(prepare(runs, setup, title, outlines), path)


def run_title(res) -> str:
    c, s = res.controller, res.sim
    rate = res.rate if getattr(res, "rate", None) is not None else res.metrics["control_rate"]
    return (f"Gamma = {c.gamma:g}, control {rate:g} Hz,"
            f" {c.discretization} law, {s.friction} friction")


def prepare_run(res) -> dict[str, Any]:
    """:func:`prepare` of an offline :class:`ssmr_study.experiment.Result`."""
    c, s = res.controller, res.sim
    setup = PlotSetup(c.goal, s.a, s.b, c.gamma, c.epsilon, c.k2)
    return prepare([("", res.run_data())], setup, title=run_title(res))


def plot_run(res, path: Path) -> Path:
    """Figure of an offline :class:`ssmr_study.experiment.Result`, drawn here."""
    return draw(prepare_run(res), path)
