"""The figures of ``slapsig simulate``: the model's traces against crank angle.

One PNG per quantity the mode computed (written into the output folder):

``side_force.png``
    quasi-static and transient side force (seed 004 Fig 8), the lumped
    model's contact force, the quasi-static reversals marked;
``eccentricity.png``
    skirt top and bottom eccentricities with the clearance (Fig 9);
``eccentricity_velocity.png``
    their velocities, transient mode (Fig 10);
``film_thickness.png``
    each side's minimum film thickness with its minima (events);
``sound_power.png``
    sound power level per side, dB re 1 pW (Fig 12);
``spl.png``
    SPL at the microphone per source and combined (seed 004 eq 17, Figs 13-14),
    with the band-passed energy average where the summary has it;
``block_acceleration.png``
    lumped mode: block acceleration at the TS accelerometer, slaps marked.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from model.slap_events import REVERSAL_QS, found_by
from slapsig.report import figures as F

__all__ = ["write_figures"]


def write_figures(result, folder: Path) -> list[str]:
    """Figures against crank angle of what the mode of ``result`` (a
    :class:`model.result.SimulationResult`) computed; returns the file names."""
    tr = result.traces
    th = tr["crank_deg"].to_numpy()
    title = f"{result.spec.name}, {result.summary['speed_rpm']:g} rpm, {result.mode}"
    written: list[str] = []
    for applies, draw in _FIGURES:
        if applies(result):
            fig, ax = _new()
            name, ylabel = draw(result, th, ax)
            written.append(_finish(fig, ax, folder / name, ylabel, title, th))
    return written


def _new() -> tuple:
    fig, axes = F.figure(1, 1, width=10.0, row_height=4.0)
    return fig, axes[0, 0]


def _finish(fig, ax, path: Path, ylabel: str, title: str, th: np.ndarray) -> str:
    ax.set_xlabel(F.CRANK_LABEL)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    F.cycle_marks(ax, (th[0], th[-1]), label=False)  # firing (solid) and gas-exchange (dotted) TDCs
    ax.set_xlim(th[0], th[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return F.save(fig, path, dpi=120).name


def _unwrapped(ev) -> np.ndarray:
    return ev["crank_deg"].to_numpy(float) + 720.0 * ev["cycle"].to_numpy(float)


def _side_force(result, th, ax):
    tr = result.traces
    ax.plot(th, tr["side_force_qs_n"] / 1e3, label="quasi-static (+ towards TS)")
    if "side_force_n" in tr:
        ax.plot(th, tr["side_force_n"] / 1e3, label="transient", lw=0.9)
    if "contact_force_ts_n" in tr:
        ax.plot(
            th,
            (tr["contact_force_ts_n"] - tr["contact_force_ats_n"]) / 1e3,
            lw=0.8,
            label="lumped contact force (TS - ATS)",
        )
    ev = result.events
    rev = ev[found_by(ev, REVERSAL_QS)]
    if len(rev):
        ax.plot(_unwrapped(rev), np.zeros(len(rev)), "ko", ms=4, label="reversals")
    return "side_force.png", "side force (kN)"


def _eccentricity(result, th, ax):
    tr = result.traces
    ax.plot(th, tr["e_t_m"] * 1e6, label="e_t (skirt top)")
    ax.plot(th, tr["e_b_m"] * 1e6, label="e_b (skirt bottom)")
    c = result.spec.piston.clearance * 1e6
    ax.axhline(c, color="k", ls="--", lw=0.8, label="clearance (TS +, ATS -)")
    ax.axhline(-c, color="k", ls="--", lw=0.8)
    return "eccentricity.png", "eccentricity (um, + towards TS)"


def _eccentricity_velocity(result, th, ax):  # seed 004 Fig 10
    tr = result.traces
    ax.plot(th, tr["e_t_dot_m_s"], label="de_t/dt (skirt top)")
    ax.plot(th, tr["e_b_dot_m_s"], label="de_b/dt (skirt bottom)", alpha=0.8)
    ax.axhline(0.0, color="k", lw=0.6)
    return "eccentricity_velocity.png", "eccentricity velocity (m/s, + towards TS)"


def _film_thickness(result, th, ax):
    tr = result.traces
    ax.plot(th, tr["h_min_ts_m"] * 1e6, label="TS")
    ax.plot(th, tr["h_min_ats_m"] * 1e6, label="ATS")
    mins = result.events[found_by(result.events, "minimum film thickness")]
    for side, colour in (("TS", "C0"), ("ATS", "C1")):
        m = mins[mins["side"] == side]
        if len(m):
            at = _unwrapped(m)
            ax.plot(
                at,
                np.interp(at, th, tr[f"h_min_{side.lower()}_m"]) * 1e6,
                "v",
                color=colour,
                ms=4,
                label=f"{side} film minima (events)",
            )
    return "film_thickness.png", "minimum film thickness (um)"


def _sound_power(result, th, ax):
    tr = result.traces
    ax.plot(th, tr["lw_ts_db"], label="TS")
    ax.plot(th, tr["lw_ats_db"], label="ATS", alpha=0.8)
    return "sound_power.png", "sound power level (dB re 1e-12 W)"


def _spl(result, th, ax):  # seed 004 Figs 13-14: SPL at the microphone, both sources combined (eq 17)
    from model.acoustics import combine_levels

    tr = result.traces
    ax.plot(th, tr["spl_ts_db"], lw=0.8, label="TS source")
    ax.plot(th, tr["spl_ats_db"], lw=0.8, label="ATS source", alpha=0.8)
    ax.plot(th, combine_levels(tr["spl_ts_db"].to_numpy(), tr["spl_ats_db"].to_numpy()), "k", lw=0.6, label="combined")
    ac = result.summary.get("acoustics", {})
    if ac.get("filtered_spl_energy_average_db") is not None:
        ax.axhline(
            ac["filtered_spl_energy_average_db"],
            color="r",
            ls="--",
            lw=0.8,
            label=f"filtered energy average {ac['filtered_spl_energy_average_db']:.1f} dB",
        )
    return "spl.png", f"SPL at {result.spec.structure.microphone_distance:g} m (dB re 20 uPa)"


def _block_acceleration(result, th, ax):
    tr = result.traces
    ax.plot(th, tr["block_accel_ts_m_s2"], lw=0.7, label="TS accelerometer")
    imp = result.events[found_by(result.events, "impact")]
    if len(imp):
        ax.plot(_unwrapped(imp), np.zeros(len(imp)), "rv", ms=5, label="slaps")
    return "block_acceleration.png", "block acceleration (m/s^2)"


def _has(column: str) -> Callable:
    return lambda result: column in result.traces


#: (whether the figure applies to a result, the function drawing it), in the order they are written.
_FIGURES: tuple[tuple[Callable, Callable], ...] = (
    (lambda result: True, _side_force),
    (_has("e_t_m"), _eccentricity),
    (lambda result: "e_t_dot_m_s" in result.traces and result.mode == "transient", _eccentricity_velocity),
    (_has("h_min_ts_m"), _film_thickness),
    (_has("lw_ts_db"), _sound_power),
    (_has("spl_ts_db"), _spl),
    (_has("block_accel_ts_m_s2"), _block_acceleration),
)
