"""The figures and the HTML page of ``slapsig analyse``.

Figures (PNG, written into the output folder):

``traces.png``
    band-passed traces of the event channels against crank angle over the
    first three complete cycles, with firing and gas-exchange TDC, the valve
    timing and each channel's detections;
``scalogram_ts.png``, ``scalogram_ats.png``
    Morlet CWT (omega0 = 8) of each side's microphone (else accelerometer)
    over the same cycles, events marked (as seed 004 Fig 15);
``levels.png``
    level histories, raw and band-passed, with the energy averages of the
    whole record;
``events.png``
    events by angle in the cycle and cycle (a repeating event is a column).

``report.html`` holds the summary, the tables and every figure
(:class:`slapsig.report.builder.Report`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from slapsig.report import figures as F
from slapsig.report.builder import Report
from slapsig.signal.filters import bandpass, design_bandpass
from slapsig.signal.levels import energy_average_db, reference_for
from slapsig.signal.wavelets import scalogram

if TYPE_CHECKING:
    from slapsig.crank.timing import CrankAngle
    from slapsig.events import EventsResult
    from slapsig.io.recording import Recording

__all__ = ["N_CYCLES_PLOTTED", "write_figures", "write_report"]

#: Consecutive cycles drawn in the trace and scalogram figures (seed 004 Fig 15 shows three).
N_CYCLES_PLOTTED = 3


def _plot_window(ca: CrankAngle) -> tuple[float, float]:
    """Times of the first N_CYCLES_PLOTTED complete cycles."""
    cyc = ca.cycles
    if len(cyc) == 0:
        return ca.span
    k = min(N_CYCLES_PLOTTED, len(cyc))
    return float(cyc["t_start_s"].iloc[0]), float(cyc["t_end_s"].iloc[k - 1])


def write_figures(
    folder: Path,
    rec: Recording,
    ca: CrankAngle,
    result: EventsResult,
    levels: pd.DataFrame,
    band: tuple[float, float],
    title: str,
) -> list[str]:
    """The analysis figures (module notes), written into ``folder``; returns their file names."""

    written: list[str] = []
    t0, t1 = _plot_window(ca)
    a_range = (float(ca.angle(t0)), float(ca.angle(t1)))
    ev = result.events
    in_win = ev[(ev["time_s"] >= t0) & (ev["time_s"] < t1)] if len(ev) else ev
    det = result.detections
    chans = [rec[n] for n in result.channels]

    # filtered traces against crank angle, TDC and valve marks, events
    fig, axes = F.figure(len(chans), 1, row_height=1.9)
    for ax, c in zip(axes[:, 0], chans, strict=True):
        seg = c.crop(t0, t1)
        # only the plotted cycles, with the filter's overlap of real data on both sides, are filtered:
        # that equals the whole record filtered (slapsig.signal.filters, module notes) at a fraction of the work
        margin = design_bandpass(c.fs, band[0], band[1]).overlap / c.fs
        wide = c.crop(t0 - margin, t1 + margin)
        y = bandpass(wide.data, c.fs, band[0], band[1])[seg.start - wide.start : seg.stop - wide.start]
        F.plot_trace(ax, ca.angle(seg.times()), y, color=F.SIDE_COLOURS.get(c.side or "", "k"))
        rows = F.cycle_marks(ax, a_range, valves=result.valves, label=ax is axes[0, 0])
        if rows:
            ax.set_title(" ", pad=F.title_pad(rows))
        d = det[(det["channel"] == c.name) & (det["time_s"] >= t0) & (det["time_s"] < t1)]
        F.mark_events(ax, d["crank_deg"].to_numpy(float), sides=[c.side or ""] * len(d), size=18)
        ax.set_ylabel(f"{c.name}\n({c.unit})", fontsize=8)
        ax.set_xlim(*a_range)
    axes[-1, 0].set_xlabel(F.CRANK_LABEL)
    fig.suptitle(f"{title}: band-passed {band[0]:g}-{band[1]:g} Hz, detections marked", fontsize=10)
    written.append(F.save(fig, folder / "traces.png").name)

    # scalograms of each side (microphones as seed 004 Fig 15, else accelerometers)
    for side in ("TS", "ATS"):
        pick = [c for c in chans if c.side == side and c.role == "sound_pressure"] or [
            c for c in chans if c.side == side
        ]
        if not pick:
            continue
        c = pick[0]
        seg = c.crop(t0, t1)
        sc = scalogram(seg.data, c.fs, fmin=band[0], fmax=band[1], n_freqs=64, width=1500, t0=seg.t0)
        fig, axes = F.figure(1, 1, row_height=3.6)
        ax = axes[0, 0]
        mesh = F.plot_scalogram(ax, sc, ca.angle, ref=reference_for(c.role), dynamic_range_db=30.0)
        ax.set_xlim(*a_range)
        fig.colorbar(
            mesh, ax=ax, label="wavelet power (dB re " + ("20 uPa)" if c.role == "sound_pressure" else "1 um/s^2)")
        )
        rows = F.cycle_marks(ax, a_range, valves=result.valves)
        # events of this side at their onset on this channel: the delay of a
        # microphone shown where the sound arrives
        delay = result.acoustic_delays.get(c.name, 0.0)
        mine = in_win[in_win["side"] == side]
        F.mark_events(
            ax,
            ca.angle(mine["time_s"].to_numpy(float) + delay),
            sides=[side] * len(mine),
            labels=[f"{a % 720:.0f}" for a in mine["crank_deg"]],
        )
        other = in_win[in_win["side"] != side]
        F.mark_events(
            ax, ca.angle(other["time_s"].to_numpy(float) + delay), sides=list(other["side"]), marker="x", size=16
        )
        ax.set_xlim(*a_range)
        ax.set_xlabel(F.CRANK_LABEL)
        ax.set_title(
            f"{title}: CWT of {c.name} ({side}), omega0 = 8\n"
            f"triangles: events of the {side}, labelled with their angle in the cycle; x: other events",
            fontsize=9,
            pad=F.title_pad(rows),
        )
        written.append(F.save(fig, folder / f"scalogram_{side.lower()}.png").name)

    # level histories, raw and band-passed, over the plotted cycles; the
    # energy averages are those of the whole record
    if len(levels):
        names = sorted({k.rsplit("_", 2)[0] for k in levels.columns if k.endswith("_db")})
        win = levels[(levels["crank_deg"] >= a_range[0]) & (levels["crank_deg"] <= a_range[1])]
        fig, axes = F.figure(len(names), 1, row_height=2.2)
        for ax, name in zip(axes[:, 0], names, strict=True):
            raw_avg, fil_avg = _averages(levels, name)
            F.plot_levels(
                ax,
                win["crank_deg"],
                win[f"{name}_raw_db"],
                label="raw",
                color="0.5",
                average_db=raw_avg,
                label_va="bottom" if raw_avg >= fil_avg else "top",
            )
            F.plot_levels(
                ax,
                win["crank_deg"],
                win[f"{name}_filtered_db"],
                label=f"{band[0]:g}-{band[1]:g} Hz",
                color="tab:purple",
                average_db=fil_avg,
                label_va="top" if raw_avg >= fil_avg else "bottom",
            )
            rows = F.cycle_marks(ax, a_range, valves=result.valves, label=ax is axes[0, 0])
            if rows:
                ax.set_title(" ", pad=F.title_pad(rows))
            ax.set_ylabel(f"{name}\n(dB)", fontsize=8)
            ax.set_xlim(*a_range)
            ax.legend(loc="lower right", fontsize=7)
        axes[-1, 0].set_xlabel(F.CRANK_LABEL)
        fig.suptitle(
            f"{title}: level histories, 10 deg windows; dashed: energy averages of the whole record", fontsize=10
        )
        written.append(F.save(fig, folder / "levels.png").name)

    # repeatability: events by angle in the cycle and cycle
    fig, axes = F.figure(1, 1, row_height=3.4)
    if len(ev):
        F.plot_event_raster(
            axes[0, 0],
            ev["crank_deg"].to_numpy(float),
            ev["cycle"].to_numpy(float),
            list(ev["side"]),
            valves=result.valves,
        )
    axes[0, 0].set_title(
        f"{title}: events per cycle ({len(ev)} events, {result.n_cycles} complete cycles)",
        fontsize=9,
        pad=F.title_pad(4),
    )
    written.append(F.save(fig, folder / "events.png").name)
    return written


def _averages(levels: pd.DataFrame, name: str) -> tuple[float, float]:
    """Energy averages of a channel's raw and filtered columns in a level table."""
    return (
        energy_average_db(levels[f"{name}_raw_db"].to_numpy()),
        energy_average_db(levels[f"{name}_filtered_db"].to_numpy()),
    )


def write_report(folder: Path, summary: dict[str, Any], result: EventsResult, cycles: pd.DataFrame, title: str) -> Path:
    """``report.html`` in ``folder``: the summary, tables and every figure
    written there, in one self-contained page (:class:`slapsig.report.Report`)."""
    s = summary
    rep = Report(f"slapsig analyse: {title}")
    if s.get("synthetic"):
        rep.add_note(
            "SYNTHETIC data: this recording was generated (datasets/demo/make_demo.py), not measured. "
            "Its events are known exactly and listed in demo_events.csv."
        )
    rep.add_heading("Input")
    inp = s["inputs"]
    rows = {"file": inp["file"], "sha256": inp["sha256"]}
    for key in ("channel_map", "channel_map_sha256", "engine", "engine_file", "engine_sha256"):
        if key in inp:
            rows[key.replace("_", " ")] = inp[key]
    r = s["recording"]
    rows.update(
        {"duration (s)": r["duration_s"], "nominal speed (rpm)": r["nominal_speed_rpm"], "torque (Nm)": r["torque_nm"]}
    )
    rep.add_table(rows)
    rep.add_table(r["channels"], caption="channels", float_format="{:.6g}")
    c = s["crank_angle"]
    rep.add_heading("Speed and cycles")
    rep.add_table(
        {
            "crank angle from": c["method"],
            "complete cycles": c["n_cycles"],
            "mean speed (rpm)": c["mean_rpm"],
            "TDC offset (deg)": c["tdc_offset_deg"],
            "TDC uncertainty (deg)": c["tdc_uncertainty_deg"],
            "TDC from": c["tdc_source"],
        },
        float_format="{:.5g}",
    )
    e = s["events"]
    rep.add_heading("Events")
    rep.add_text(
        f"{e['total']} events ({e['detections']} detections on single channels, of which "
        f"{e['microphone_only_detections']} heard only by microphones are not events) in "
        f"{c['n_cycles']} complete cycles, {e['mean_per_cycle'] or 0:.2f} per complete cycle."
    )
    rep.add_table(
        {**{f"side {k}": v for k, v in e["per_side"].items()}, **{f"label {k}": v for k, v in e["per_label"].items()}},
        caption="events per side and label",
    )
    if len(result.clusters):
        rep.add_table(
            result.clusters,
            caption="per-cycle repeatability: events clustered by crank angle in the "
            "cycle (mean angle and spread in deg, fraction of complete cycles in which the cluster "
            "appears)",
            float_format="{:.3g}",
        )
    rep.add_table(cycles, caption="cycles (first 60; all in cycles.csv)", max_rows=60, float_format="{:.5g}")
    rep.add_table(
        result.events[
            [
                "cycle",
                "time_s",
                "crank_deg",
                "channel",
                "side",
                "peak_freq_hz",
                "power_db",
                "snr_db",
                "duration_ms",
                "label",
                "valve",
                "attribution",
            ]
        ],
        caption="events (first 40; all in events.csv)",
        max_rows=40,
        float_format="{:.5g}",
    )
    if s["levels"]:
        rep.add_heading("Levels")
        lv = [
            {
                "channel": k,
                "unit": v["unit"],
                "raw Leq": v["raw_leq_db"],
                "band-passed Leq": v["filtered_leq_db"],
                "band-passed energy average": v["filtered_energy_average_db"],
                "band-passed max": v["filtered_max_db"],
                "band (Hz)": f"{v['band_hz'][0]:g}-{v['band_hz'][1]:g}",
            }
            for k, v in s["levels"].items()
        ]
        rep.add_table(
            lv,
            caption="levels of the whole record (dB); the band-passed energy average is seed 004's "
            "'average noise level' (106.04 dB measured at 3500 rpm, 40 Nm)",
            float_format="{:.2f}",
        )
    rep.add_heading("Figures")
    captions = {
        "traces.png": "Band-passed traces against crank angle, firing TDC (solid), gas-exchange TDC (dotted), "
        "valve timing (dashed) and each channel's detections.",
        "scalogram_ts.png": "Thrust side: Morlet CWT (omega0 = 8) against crank angle with the events marked "
        "(as seed 004 Fig 15).",
        "scalogram_ats.png": "Anti-thrust side: Morlet CWT (omega0 = 8) against crank angle with the events "
        "marked (as seed 004 Fig 15).",
        "levels.png": "Level histories, raw and band-passed, with the energy averages of the whole record.",
        "events.png": "Events by angle in the cycle and cycle: a repeating event is a column.",
    }
    for name in s["figures"]:
        rep.add_figure(folder / name, caption=captions.get(name, name))
    rep.add_heading("Settings")
    st = s["settings"]
    rep.add_table(
        {
            "band (Hz)": st["band_hz"],
            "channels used": st["channels_used"],
            **{f"valve {k} (deg)": v for k, v in st["valves_deg"].items()},
            **{f"acoustic delay {k} (s)": v for k, v in st["acoustic_delays_s"].items()},
        },
        float_format="{:.5g}",
    )
    rep.add_table(st["detector"], caption="detector settings (slapsig.events.DetectSettings)", float_format="{:.5g}")
    rep.add_heading("Versions")
    rep.add_table(s["versions"])
    if s.get("history"):
        rep.add_heading("Processing history")
        for step in s["history"]:
            rep.add_text(step, small=True)
    if s["warnings"]:
        rep.add_heading("Warnings")
        for w in s["warnings"]:
            rep.add_text(w)
    rep.add_text(f"Tables: {', '.join(s['tables'])}, summary.json.", small=True)
    return rep.save(folder / "report.html")
