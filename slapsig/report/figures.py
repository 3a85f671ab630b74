"""Plotting helpers for results against crank angle: traces, scalograms,
level histories, event marks, TDC and valve marks.

Figures are :class:`matplotlib.figure.Figure` objects drawn without pyplot
(no global state, no display: the Agg canvas), so commands and tests can
make them anywhere.  The helpers draw into axes they are given and return
what they drew; :func:`figure` and :func:`save` make and write a figure.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SIDE_COLOURS",
    "CRANK_LABEL",
    "figure",
    "save",
    "cycle_marks",
    "title_pad",
    "MAX_POINTS",
    "envelope",
    "plot_trace",
    "plot_scalogram",
    "mark_events",
    "plot_levels",
    "plot_event_raster",
]

#: Colours of the two sides (and of events without a side).
SIDE_COLOURS: Mapping[str, str] = {"TS": "tab:red", "ATS": "tab:blue", "": "0.35"}

#: Axis label of crank angle (DESIGN.md convention).
CRANK_LABEL = "crank angle (deg, 0 = firing TDC)"

#: Most points a long trace is drawn with (:func:`envelope`).
MAX_POINTS = 20000


def figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    width: float = 11.0,
    row_height: float = 2.6,
    sharex: bool | str = True,
    **kw: Any,
) -> tuple[Any, np.ndarray]:
    """A new Agg figure and its axes (always a 2-D array)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, max(2.0, row_height * nrows)), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False, **kw)
    return fig, axes


def save(fig: Any, path: str | os.PathLike[str], *, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG (or the format of the suffix) and return the path."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def _stagger(x: np.ndarray, min_gap: float) -> np.ndarray:
    """Row of each label (0, 1, 2, ...) so that labels of one row lie at
    least ``min_gap`` apart (``x`` in drawing order)."""
    rows = np.zeros(x.size, dtype=np.int64)
    last: list[float] = []
    for i in np.argsort(x, kind="stable"):
        for r, xr in enumerate(last):
            if x[i] - xr >= min_gap:
                rows[i] = r
                last[r] = x[i]
                break
        else:
            rows[i] = len(last)
            last.append(x[i])
    return rows


def cycle_marks(
    ax: Any,
    crank_range: tuple[float, float],
    *,
    valves: Mapping[str, float] | None = None,
    label: bool = True,
) -> int:
    """Vertical marks at firing TDC (solid), gas-exchange TDC (dotted) and the
    valve events (dashed, named at the top) of every cycle in ``crank_range``
    (unwrapped deg).  Names closer than 4 % of the range are stacked
    (gas-exchange TDC, IVO and EVC lie within 40 deg).

    Returns
    -------
    int
        Rows of names drawn above the axes (0 without labels): a title
        needs ``title_pad(rows)`` points of padding to clear them.
    """
    a0, a1 = crank_range
    trans = ax.get_xaxis_transform()
    marks: list[tuple[float, str, str]] = []
    for k in range(int(np.floor(a0 / 720.0)), int(np.floor(a1 / 720.0)) + 1):
        for off, style, name in ((0.0, "-", "TDC"), (360.0, ":", "TDC")):
            x = 720.0 * k + off
            if a0 <= x <= a1:
                ax.axvline(x, color="k", lw=0.8, ls=style, alpha=0.6)
                marks.append((x, name, "k"))
        for name, deg in (valves or {}).items():
            x = 720.0 * k + float(deg)
            if a0 <= x <= a1:
                ax.axvline(x, color="tab:green", lw=0.8, ls="--", alpha=0.7)
                marks.append((x, name, "tab:green"))
    if label and marks:
        xs = np.array([m[0] for m in marks])
        rows = _stagger(xs, 0.04 * max(a1 - a0, 1e-9))
        for (x, name, colour), r in zip(marks, rows, strict=True):
            ax.annotate(
                name,
                (x, 1.0),
                xycoords=trans,
                xytext=(0, 1 + 8 * int(r)),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                color=colour,
            )
        return int(rows.max()) + 1
    return 0


def title_pad(rows: int) -> float:
    """Title padding (points) that clears ``rows`` rows of mark names."""
    return 4.0 + 8.5 * rows


def envelope(x: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most about ``max_points`` points of ``y`` against ``x`` that keep
    every peak: the minimum and the maximum of each block of samples, in
    their order and at their own ``x`` (plain decimation would drop the
    peaks of short pulses and ringing); the last, incomplete block sample
    by sample."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    block = y.size // (max_points // 2)
    if block < 2:
        return x, y
    n = (y.size // block) * block
    yb = y[:n].reshape(-1, block)
    xb = x[:n].reshape(-1, block)
    lo, hi = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    idx = np.column_stack([np.minimum(lo, hi), np.maximum(lo, hi)])
    rows = np.arange(yb.shape[0])[:, None]
    return np.concatenate([xb[rows, idx].ravel(), x[n:]]), np.concatenate([yb[rows, idx].ravel(), y[n:]])


def plot_trace(ax: Any, crank_deg: np.ndarray, y: np.ndarray, *, max_points: int = MAX_POINTS, **kw: Any) -> Any:
    """Plot ``y`` against crank angle; long traces are drawn as their
    :func:`envelope` so that every peak stays visible."""
    kw.setdefault("lw", 0.5)
    (line,) = ax.plot(*envelope(crank_deg, y, max_points), **kw)
    return line


def plot_scalogram(
    ax: Any,
    sc: Any,
    angle: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    dynamic_range_db: float = 30.0,
    ref: float = 1.0,
    cmap: str = "viridis",
) -> Any:
    """Draw a pooled scalogram (:class:`slapsig.signal.wavelets.Scalogram`) in dB.

    Parameters
    ----------
    sc : Scalogram
        Power pooled to pixels (``power`` (n_freqs, width), ``freqs``,
        ``t_edges``, ``coi_frequency``).
    angle : callable, optional
        Crank angle of times; the x axis is crank angle with it, time without.
    dynamic_range_db : float
        Colours span this many dB below the maximum (seed 004 Fig 15 used a
        21 dB "gradient" in AutoSignal).
    ref : float
        Reference of the dB values (e.g. 20e-6 Pa).
    """
    p = np.asarray(sc.power, dtype=np.float64)
    with np.errstate(divide="ignore"):
        db = 10.0 * np.log10(np.maximum(p, 1e-300) / ref**2)
    top = float(np.nanmax(db))
    te = np.asarray(sc.t_edges, dtype=np.float64)
    xe = angle(te) if angle is not None else te
    f = np.asarray(sc.freqs, dtype=np.float64)
    lf = np.log(f)
    mid = np.exp(0.5 * (lf[1:] + lf[:-1])) if f.size > 1 else f
    fe = np.concatenate(
        [[f[0] ** 2 / mid[0] if f.size > 1 else f[0] * 0.9], mid, [f[-1] ** 2 / mid[-1] if f.size > 1 else f[0] * 1.1]]
    )
    order = np.argsort(f)
    if not np.all(order == np.arange(f.size)):  # pcolormesh needs increasing edges
        db = db[order]
        fe = np.sort(fe)
    mesh = ax.pcolormesh(xe, fe, db, cmap=cmap, vmin=top - dynamic_range_db, vmax=top, shading="flat", rasterized=True)
    coi = np.asarray(getattr(sc, "coi_frequency", np.full(p.shape[1], np.nan)), dtype=np.float64)
    xc = 0.5 * (xe[1:] + xe[:-1])
    inside = np.isfinite(coi)
    if np.any(inside):
        ax.fill_between(
            xc,
            fe[0],
            np.clip(np.where(inside, coi, fe[-1]), fe[0], fe[-1]),
            color="w",
            alpha=0.35,
            lw=0,
            label="cone of influence",
        )
    ax.set_yscale("log")
    ax.set_ylim(fe[0], fe[-1])
    ax.set_ylabel("frequency (Hz)")
    return mesh


def mark_events(
    ax: Any,
    x: np.ndarray,
    *,
    sides: Sequence[str] | None = None,
    y: float | np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    marker: str = "v",
    size: float = 30.0,
) -> None:
    """Mark events at ``x`` (crank angle or time): a marker at ``y`` (default
    the top of the axes) coloured by side, optional text labels."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return
    sides = list(sides) if sides is not None else [""] * x.size
    colours = [SIDE_COLOURS.get(str(s) if s is not None else "", SIDE_COLOURS[""]) for s in sides]
    from matplotlib.markers import MarkerStyle

    edge = {"edgecolors": "k", "linewidths": 0.4} if MarkerStyle(marker).is_filled() else {}
    if y is None:
        yy = np.full(x.size, 0.97)
        trans = ax.get_xaxis_transform()
    else:
        yy = np.broadcast_to(np.asarray(y, dtype=np.float64), x.shape)
        trans = ax.transData
    ax.scatter(x, yy, transform=trans, c=colours, marker=marker, s=size, zorder=5, **edge)
    if labels is not None:
        # labels closer than 2.5 % of the axis are stacked downwards
        lo, hi = ax.get_xlim()
        rows = _stagger(x, 0.025 * abs(hi - lo)) if x.size else np.zeros(0, dtype=np.int64)
        for xi, yi, lab, r in zip(x, yy, labels, rows, strict=True):
            ax.annotate(
                str(lab),
                (xi, yi),
                xycoords=trans,
                xytext=(0, -9 - 7 * int(r)),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=6,
                color="w",
                bbox={"boxstyle": "round,pad=0.1", "fc": "0.15", "ec": "none", "alpha": 0.6},
            )


def plot_levels(
    ax: Any,
    x: np.ndarray,
    level_db: np.ndarray,
    *,
    average_db: float | None = None,
    label_va: str = "center",
    **kw: Any,
) -> Any:
    """A level history (dB) with its energy average as a horizontal line,
    its value written at the right (``label_va`` "bottom"/"top" puts it
    above/below the line, for two averages a few tenths of a dB apart)."""
    (line,) = ax.plot(x, level_db, lw=kw.pop("lw", 0.8), **kw)
    if average_db is not None and np.isfinite(average_db):
        ax.axhline(average_db, color=line.get_color(), ls="--", lw=0.8)
        ax.text(
            1.0,
            average_db,
            f" {average_db:.1f} dB",
            transform=ax.get_yaxis_transform(),
            va=label_va,
            ha="left",
            fontsize=7,
            color=line.get_color(),
        )
    return line


def plot_event_raster(
    ax: Any,
    crank_deg: np.ndarray,
    cycle: np.ndarray,
    sides: Sequence[str],
    *,
    valves: Mapping[str, float] | None = None,
) -> None:
    """Events as points of (angle in the cycle, cycle): a repeating event is
    a vertical column; valve timings as dashed lines."""
    a = np.mod(np.asarray(crank_deg, dtype=np.float64), 720.0)
    c = np.asarray(cycle, dtype=np.float64)
    sides = [str(s) if s is not None else "" for s in sides]
    for side in ("TS", "ATS", ""):
        sel = np.array([s == side for s in sides], dtype=bool)
        if np.any(sel):
            ax.scatter(
                a[sel], c[sel], s=14, c=SIDE_COLOURS[side], label=side or "no side", marker="o", edgecolors="none"
            )
    ax.set_xlim(0.0, 720.0)
    rows = cycle_marks(ax, (0.0, 720.0), valves=valves)
    ax.set_title(" ", pad=title_pad(rows))
    ax.set_xticks(np.arange(0, 721, 90))
    ax.set_xlabel("crank angle in the cycle (deg, 0 = firing TDC)")
    ax.set_ylabel("cycle")
    if len(a):
        # outside the axes: events at 700-720 deg sit where a legend would
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, borderaxespad=0.0)
