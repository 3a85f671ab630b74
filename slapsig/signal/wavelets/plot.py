"""Scalogram figures (matplotlib; the caller chooses the backend, Agg in
slapsig's commands)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.errors import SignalError

if TYPE_CHECKING:
    from slapsig.signal.wavelets.transform import Scalogram

__all__ = ["plot_scalogram"]


def plot_scalogram(
    sc: Scalogram,
    ax: Any = None,
    *,
    x_edges: np.ndarray | Sequence[float] | None = None,
    xlabel: str = "time (s)",
    db: bool = True,
    dynamic_range_db: float = 40.0,
    coi: bool = True,
    cmap: str = "viridis",
    unit: str = "",
) -> Any:
    """Draw a :class:`~slapsig.signal.wavelets.Scalogram` as a time-frequency image.

    Parameters
    ----------
    sc : Scalogram
        Pooled power (:func:`slapsig.signal.wavelets.scalogram` or ``CWTResult.pooled``).
    ax : matplotlib Axes, optional
        Where to draw (default: a new figure's axes).
    x_edges : array_like, optional
        Pixel edges on another axis (e.g. crank angle in degrees at
        ``sc.t_edges``), same length as ``sc.t_edges``.
    xlabel : str
        Label of the x axis.
    db : bool
        Colour by ``10 log10(power / max)`` over ``dynamic_range_db`` dB;
        else by power.
    coi : bool
        Hatch the cone of influence.
    unit : str
        Unit of the power for the colour bar (e.g. ``"Pa^2"``).

    Returns
    -------
    matplotlib QuadMesh
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(10, 4))
    xe = np.asarray(sc.t_edges if x_edges is None else x_edges, dtype=np.float64)
    if xe.shape != sc.t_edges.shape:
        raise SignalError(f"x_edges has {xe.size} values; the scalogram has {sc.t_edges.size} pixel edges")
    f = np.asarray(sc.freqs, dtype=np.float64)
    order = np.argsort(f)
    f, pw = f[order], np.asarray(sc.power, dtype=np.float64)[order]
    # Frequency edges halfway (in log) between the labels.
    lf = np.log(f)
    mid = 0.5 * (lf[1:] + lf[:-1])
    step = (lf[-1] - lf[0]) / max(len(f) - 1, 1) if len(f) > 1 else 0.05
    fe = np.exp(
        np.concatenate(
            [
                [lf[0] - (mid[0] - lf[0] if len(f) > 1 else step)],
                mid,
                [lf[-1] + (lf[-1] - mid[-1] if len(f) > 1 else step)],
            ]
        )
    )
    if db:
        top = np.max(pw[np.isfinite(pw)]) if np.any(np.isfinite(pw) & (pw > 0)) else 1.0
        vals = 10 * np.log10(np.maximum(pw, top * 10 ** (-dynamic_range_db / 10)) / top)
        label = "power (dB re max)"
        mesh = ax.pcolormesh(xe, fe, vals, cmap=cmap, vmin=-dynamic_range_db, vmax=0.0, shading="flat")
    else:
        label = f"power ({unit})" if unit else "power"
        mesh = ax.pcolormesh(xe, fe, pw, cmap=cmap, shading="flat")
    ax.set_yscale("log")
    ax.set_ylim(fe[0], fe[-1])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"frequency (Hz, {'Fourier' if sc.norm == 'torrence-compo' else 'peak'} labels)")
    if coi:
        xc = 0.5 * (xe[1:] + xe[:-1])
        cf = np.minimum(sc.coi_frequency, fe[-1])
        ax.fill_between(
            xc,
            fe[0],
            np.maximum(cf, fe[0]),
            where=cf > fe[0],
            facecolor="none",
            edgecolor="w",
            hatch="//",
            linewidth=0.0,
            alpha=0.6,
        )
    ax.figure.colorbar(mesh, ax=ax, label=label, pad=0.01)
    return mesh
