"""The batch's trend figures and its index page.

``spl_trend.png``: measured SPL per side against speed and load;
``event_angle_trend.png``: the recurring events' crank angles (clusters
present in at least half the cycles) against speed and load.  Load is the
brake torque where every recording states one, else the net IMEP measured.
``index.html``: one self-contained page (figures embedded) with the table
of the batch, each recording linked to its report (its validation's
index.html).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from slapsig.report.builder import Report

__all__ = ["write_trends", "write_index", "load_axis", "RECURRING"]

#: Share of cycles a cluster of events must appear in to be drawn as a trend.
RECURRING = 0.5


def _done(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["status"].isin(("ok", "skipped"))]


def load_axis(table: pd.DataFrame) -> tuple[np.ndarray, str]:
    """The load of each row and its axis label: brake torque (N m) when
    every row has one, else the net IMEP measured (bar)."""
    tq = table["torque_nm"].to_numpy(dtype=float)
    if tq.size and np.isfinite(tq).all():
        return tq, "brake torque (N m, as stated)"
    return table["imep_net_pa"].to_numpy(dtype=float) / 1e5, "net IMEP (bar, measured)"


def write_trends(folder: Path, table: pd.DataFrame, events: pd.DataFrame) -> list[str]:
    """Write the trend figures of the recordings that have results; their names."""
    from slapsig.report import figures as F

    done = _done(table)
    if done.empty:
        return []
    load, load_label = load_axis(done)
    axes_x = ((done["speed_rpm"].to_numpy(dtype=float), "mean speed (rpm, measured)"), (load, load_label))
    written = []

    fig, axes = F.figure(1, 2, width=11.0, row_height=4.0, sharex=False)
    for ax, (x, xlabel) in zip(axes[0], axes_x, strict=True):
        for side in ("TS", "ATS"):
            y = done[f"spl_{side.lower()}_db"].to_numpy(dtype=float)
            if np.isfinite(y).any():
                ax.plot(x, y, "o", color=F.SIDE_COLOURS[side], label=f"{side} microphone(s)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("SPL, band-passed energy average (dB re 20 uPa)")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Measured SPL of {len(done)} recordings")
    written.append(F.save(fig, folder / "spl_trend.png").name)

    ev = events[events["recording"].isin(done["recording"])]
    ev = ev[pd.to_numeric(ev["fraction_of_cycles"], errors="coerce") >= RECURRING]
    pos = {r: i for i, r in enumerate(done["recording"])}
    fig, axes = F.figure(1, 2, width=11.0, row_height=4.5, sharex=False)
    for ax, (x, xlabel) in zip(axes[0], axes_x, strict=True):
        for (side, label), grp in ev.groupby([ev["side"].fillna(""), "label"], sort=True):
            xi = x[[pos[r] for r in grp["recording"]]]
            ax.plot(
                xi,
                grp["mean_deg"].to_numpy(dtype=float),
                "o" if label == "slap" else "x",
                color=F.SIDE_COLOURS.get(side, "0.35"),
                label=f"{side or 'no side'} {label}",
                ms=5,
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("crank angle in the cycle (deg, 0 = firing TDC)")
        ax.set_ylim(0.0, 720.0)
        ax.set_yticks(np.arange(0.0, 721.0, 90.0))
        for y, style in ((360.0, ":"), (180.0, "--"), (540.0, "--")):
            ax.axhline(y, color="k", lw=0.6, ls=style, alpha=0.5)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"Recurring events (in at least {RECURRING:.0%} of the cycles) of {len(done)} recordings")
    written.append(F.save(fig, folder / "event_angle_trend.png").name)
    return written


def write_index(folder: Path, table: pd.DataFrame, figures: list[str]) -> Path:
    """``index.html`` in ``folder``: counts, the linked table, the figures."""
    counts = {s: int((table["status"] == s).sum()) for s in ("ok", "skipped", "error")}
    page = Report(f"slapsig batch: {len(table)} recordings")
    page.add_text(
        f"{counts['ok']} analysed, {counts['skipped']} up to date (not recomputed), {counts['error']} failed. "
        "Each recording links to its validation report; batch.csv holds every column, batch_events.csv the "
        "recurring events."
    )
    shown = pd.DataFrame(
        {
            "recording": table["recording"],
            "status": table["status"],
            "speed (rpm)": table["speed_rpm"],
            "torque (N m)": table["torque_nm"],
            "net IMEP (bar)": table["imep_net_pa"] / 1e5,
            "events/cycle TS": table["events_per_cycle_ts"],
            "events/cycle ATS": table["events_per_cycle_ats"],
            "verdict": table["verdict"],
            "F1": table["f1"],
            "explained": table["explained"],
            "SPL TS (dB)": table["spl_ts_db"],
            "SPL ATS (dB)": table["spl_ats_db"],
            "predicted SPL TS (dB)": table["spl_predicted_ts_db"],
            "predicted SPL ATS (dB)": table["spl_predicted_ats_db"],
            "error": table["error"],
        }
    )
    links = [f"{f}/index.html" if s != "error" else None for f, s in zip(table["folder"], table["status"], strict=True)]
    page.add_heading("Recordings")
    page.add_table(
        shown, caption="recordings, sorted by path", float_format="{:.4g}", max_rows=None, links={"recording": links}
    )
    captions: dict[str, Any] = {
        "spl_trend.png": "Measured SPL (band-passed energy average per side) against speed and load.",
        "event_angle_trend.png": "Crank angles of the recurring events (clusters in at least half the cycles) "
        "against speed and load; circles slap, crosses valve-coincident; dotted: gas-exchange TDC, dashed: BDCs.",
    }
    if figures:
        page.add_heading("Trends")
        for name in figures:
            page.add_figure(folder / name, caption=captions.get(name, name))
    return page.save(folder / "index.html")
