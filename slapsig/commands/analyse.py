"""Band-pass, Morlet CWT and slap-event detection on a recording.

  slapsig analyse                                  # the bundled SYNTHETIC demo
  slapsig analyse run12.tdms --channels run12.toml --out run12-analysis
  slapsig analyse run12.tdms --channels run12.toml --engine my_engine.toml --band 500 3000

Detects events on every accelerometer and microphone (CWT band power over
--band, 450-3500 Hz by default as in seed 004 section 7), attributes each to
the thrust (TS) or anti-thrust (ATS) side, labels those at the engine's
valve timings ``valve-coincident``, clusters them by crank angle across
cycles, and computes sound (and vibration) level histories raw and
band-passed.  Writes into --out, atomically (nothing partial on failure):

  events.csv      one row per event (DESIGN.md events columns, then event,
                  valve, attribution, n_channels, channels, cluster)
  detections.csv  one row per detection on a channel
  clusters.csv    per-cycle repeatability (mean angle, spread, fraction of cycles)
  cycles.csv      per cycle: times, speed, pressure, IMEP, events per side
  levels.csv      level histories against crank angle, raw and band-passed
  summary.json    inputs with sha256, settings, counts, levels, versions
  traces.png, scalogram_ts.png, scalogram_ats.png, levels.png, events.png
  report.html     all of it on one self-contained page (figures embedded)
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["add_arguments", "run", "analyse", "level_table", "write_float_table", "write_report", "N_CYCLES_PLOTTED"]

#: Consecutive cycles drawn in the trace and scalogram figures (seed 004 Fig 15 shows three).
N_CYCLES_PLOTTED = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        nargs="?",
        default=None,
        help="recording (TDMS, CSV/TSV, WAV, MDF, UFF); default: the bundled SYNTHETIC demo",
    )
    parser.add_argument("--channels", default=None, metavar="MAP", help="channel map (TOML)")
    parser.add_argument(
        "--engine",
        default=None,
        metavar="NAME|TOML",
        help="bundled engine name or engine TOML (valve timing; default: the map's)",
    )
    parser.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=(450.0, 3500.0),
        metavar=("LO", "HI"),
        help="band in Hz (default 450 3500, seed 004)",
    )
    parser.add_argument("--out", default="analysis", metavar="DIR", help="output folder (default ./analysis)")


def _versions() -> dict[str, str]:
    import matplotlib
    import scipy

    from slapsig import __version__

    return {
        "slapsig": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pandas": pd.__version__,
        "matplotlib": matplotlib.__version__,
        "python": platform.python_version(),
    }


def level_table(
    rec: Any, ca: Any, band: tuple[float, float], *, window_deg: float = 10.0, hop_deg: float = 2.0, on_step: Any = None
) -> tuple[pd.DataFrame, dict[str, dict[str, Any]]]:
    """Level histories against crank angle of the microphones (dB re 20 uPa),
    or of the accelerometers when there are none (dB re 1 um/s^2), raw and
    band-passed, and their energy averages (seed 004 section 8's "average
    noise level" is that of the band-passed SPL).

    Returns
    -------
    table : DataFrame
        Columns crank_deg, time_s, then ``<channel>_raw_db`` and
        ``<channel>_filtered_db`` per channel (rows: window centres common to
        all channels).
    levels : dict
        Per channel: role, reference, window_deg, raw/filtered equivalent
        level of the whole record and energy average of the history (dB).

    ``on_step()`` is called after each channel (a caller's progress bar);
    without it a bar of its own ("levels") counts the channels.
    """
    from slapsig.progress import StepBar
    from slapsig.signal.filters import bandpass
    from slapsig.signal.levels import angle_windows, level_db, reference_for, spl_history_angle

    chans = _level_channels(rec)
    levels: dict[str, dict[str, Any]] = {}
    cols: dict[str, pd.Series] = {}
    bar = StepBar(len(chans), "levels") if on_step is None else None
    for c in chans:
        ref = reference_for(c.role)
        x = c.read()
        y = bandpass(x, c.fs, band[0], band[1])
        # one set of windows for both, from the crank angle evaluated block by block
        win = angle_windows(lambda a, b, c=c: ca.angle(c.times(a, b)), c.n, window_deg=window_deg, hop_deg=hop_deg)
        raw = spl_history_angle(x, win, ref=ref, fs=c.fs, t0=c.t0)
        fil = spl_history_angle(y, win, ref=ref, fs=c.fs, t0=c.t0)
        key = np.round(raw.crank_deg / hop_deg).astype(np.int64)
        cols[f"{c.name}_raw_db"] = pd.Series(raw.level_db, index=key)
        cols[f"{c.name}_filtered_db"] = pd.Series(fil.level_db, index=key)
        cols.setdefault("time_s", pd.Series(raw.times, index=key))
        levels[c.name] = {
            "role": c.role,
            "side": c.side,
            "reference": ref,
            "unit": "dB re 20 uPa" if c.role == "sound_pressure" else "dB re 1 um/s^2",
            "window_deg": window_deg,
            "raw_leq_db": level_db(x, ref),
            "filtered_leq_db": level_db(y, ref),
            "raw_energy_average_db": raw.energy_average_db(),
            "filtered_energy_average_db": fil.energy_average_db(),
            "filtered_max_db": float(np.max(fil.level_db)),
            "band_hz": [float(band[0]), float(band[1])],
        }
        (on_step or bar)()
    if bar is not None:
        bar.close()
    if not cols:
        return pd.DataFrame(columns=["crank_deg", "time_s"]), levels
    keys = [v.index for v in cols.values()]
    if all(k.equals(keys[0]) for k in keys[1:]):  # windows common to all channels: no alignment needed
        tab = pd.DataFrame({k: v.to_numpy() for k, v in cols.items()}, index=keys[0]).dropna()
    else:
        tab = pd.DataFrame(cols).dropna()
    tab.insert(0, "crank_deg", tab.index.to_numpy() * hop_deg)
    time = tab.pop("time_s")
    tab.insert(1, "time_s", time)
    return tab.reset_index(drop=True), levels


def _level_channels(rec: Any) -> list[Any]:
    """The channels :func:`level_table` makes histories of: the microphones, else the accelerometers."""
    return [c for c in rec if c.role == "sound_pressure"] or [c for c in rec if c.role == "acceleration"]


def write_float_table(df: pd.DataFrame, path: str | Path, fmt: str = "%.6g", chunk: int = 100_000) -> None:
    """Write an all-number table as CSV (as ``df.to_csv(path, index=False,
    float_format=fmt)`` writes it, NaN as empty), with one %-format per
    chunk of rows: over four times faster than pandas on the million-row level
    tables of long records."""
    a = df.to_numpy(dtype=np.float64)
    line = ",".join([fmt] * a.shape[1])
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(map(str, df.columns)) + "\n")
        for i in range(0, a.shape[0], chunk):
            part = a[i : i + chunk]
            if np.isnan(part).any():
                rows = [",".join("" if v != v else fmt % v for v in r) for r in part.tolist()]
                if rows:
                    f.write("\n".join(rows) + "\n")
            else:  # one %-format of the whole chunk: 40 % faster than one per row
                f.write(((line + "\n") * part.shape[0]) % tuple(part.ravel().tolist()))


def _cycles_table(ca: Any, result: Any) -> pd.DataFrame:
    cyc = ca.cycles.copy()
    counts = result.counts()
    if not counts.empty:
        cyc = cyc.merge(counts, on="cycle", how="left")
    for c in ("TS", "ATS", "none", "total"):
        if c not in cyc:
            cyc[c] = 0
        cyc[c] = cyc[c].fillna(0).astype(int)
    return cyc.rename(
        columns={"TS": "events_ts", "ATS": "events_ats", "none": "events_no_side", "total": "events_total"}
    )


def _plot_window(ca: Any) -> tuple[float, float]:
    """Times of the first N_CYCLES_PLOTTED complete cycles."""
    cyc = ca.cycles
    if len(cyc) == 0:
        return ca.span
    k = min(N_CYCLES_PLOTTED, len(cyc))
    return float(cyc["t_start_s"].iloc[0]), float(cyc["t_end_s"].iloc[k - 1])


def write_figures(
    folder: Path, rec: Any, ca: Any, result: Any, levels: pd.DataFrame, band: tuple[float, float], title: str
) -> list[str]:
    """The analysis figures (module notes); returns the file names."""
    from slapsig.report import figures as F
    from slapsig.signal.filters import bandpass, design_bandpass
    from slapsig.signal.levels import reference_for
    from slapsig.signal.wavelets import scalogram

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
    from slapsig.signal.levels import energy_average_db

    return (
        energy_average_db(levels[f"{name}_raw_db"].to_numpy()),
        energy_average_db(levels[f"{name}_filtered_db"].to_numpy()),
    )


def analyse(
    path: str,
    channels: str | None,
    out: str | Path,
    *,
    engine: str | None = None,
    band: tuple[float, float] = (450.0, 3500.0),
) -> dict[str, Any]:
    """Run the analysis and write everything into ``out`` (atomically).

    Returns the summary (also written as ``summary.json``).
    """
    import slapsig
    from model.spec import load_engine
    from slapsig.crank.angle import crank_angle
    from slapsig.errors import SignalError
    from slapsig.events import DetectSettings, detect
    from slapsig.progress import StepBar
    from slapsig.signal.filters import check_band

    band = (float(band[0]), float(band[1]))
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = slapsig.read(path, channels)
    notes += [str(w.message) for w in caught]
    event_chans = [c for c in rec if c.role in ("acceleration", "sound_pressure")]
    for c in event_chans:  # refuse a rate that cannot carry the band before any work
        check_band(c.fs, band[0], band[1], what=f"{path}: channel {c.name!r}")
    name = engine or rec.meta.engine
    spec = load_engine(name) if name else None
    if spec is None:
        notes.append("no engine given (--engine, or engine in the map's [recording]): no valve labels")
    # one progress bar: the crank angle, every step of the detection on each channel (so that it moves
    # within long channels), the levels of each channel, the tables, figures and report
    settings = DetectSettings(band=band)
    bar = StepBar(1 + len(event_chans) * settings.progress_steps + len(_level_channels(rec)) + 1, "analyse")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ca = crank_angle(rec, spec=spec)
        notes += [str(w.message) for w in caught] + [w for w in ca.warnings if w not in notes]
        if ca.n_cycles == 0:
            raise SignalError(f"{path}: no complete engine cycle (720 deg) in the recording; record at least one")
        bar()
        result = detect(rec, ca, spec=spec, band=band, settings=settings, on_step=bar)
        levels_tab, levels = level_table(rec, ca, band, on_step=bar)
        summary = _write(path, channels, out, rec, ca, spec, name, band, result, levels_tab, levels, notes)
        bar()
    finally:
        bar.close()
    return summary


def _write(
    path: str,
    channels: str | None,
    out: str | Path,
    rec: Any,
    ca: Any,
    spec: Any,
    name: str | None,
    band: tuple[float, float],
    result: Any,
    levels_tab: pd.DataFrame,
    levels: dict[str, Any],
    notes: list[str],
) -> dict[str, Any]:
    """The tables, figures, summary and report of :func:`analyse`, written atomically into ``out``."""
    from model.spec import engine_path
    from slapsig.io.raw import sha256_of
    from slapsig.output import atomic_dir, write_json

    cycles = _cycles_table(ca, result)
    ev = result.events
    side_counts = {s: int((ev["side"] == s).sum()) for s in ("TS", "ATS")} if len(ev) else {"TS": 0, "ATS": 0}
    side_counts["none"] = int(len(ev) - side_counts["TS"] - side_counts["ATS"])
    inputs: dict[str, Any] = {"file": str(Path(path).resolve()), "sha256": rec.meta.sha256 or sha256_of(Path(path))}
    if channels is not None:
        inputs.update(channel_map=str(Path(channels).resolve()), channel_map_sha256=sha256_of(Path(channels)))
    if spec is not None:
        ep = engine_path(name)
        inputs.update(engine=spec.name, engine_file=str(ep), engine_sha256=sha256_of(ep))
    title = f"{Path(path).name}" + (f", {spec.name}" if spec is not None else "") + f", {ca.mean_rpm:.0f} rpm"
    synthetic = "SYNTHETIC" in " ".join(str(v) for v in rec.meta.extra.values()).upper() or "demo" in Path(path).parts
    if synthetic:
        title += " (SYNTHETIC)"
    summary: dict[str, Any] = {
        "inputs": inputs,
        "recording": {
            "duration_s": rec.duration,
            "nominal_speed_rpm": rec.meta.speed_rpm,
            "torque_nm": rec.meta.torque_nm,
            "channels": [{"name": c.name, "role": c.role, "side": c.side, "unit": c.unit, "fs_hz": c.fs} for c in rec],
        },
        "crank_angle": {
            "method": ca.method,
            "n_cycles": ca.n_cycles,
            "mean_rpm": ca.mean_rpm,
            "tdc_offset_deg": ca.tdc_offset_deg,
            "tdc_uncertainty_deg": ca.tdc_uncertainty_deg,
            "tdc_source": ca.tdc_source,
        },
        "settings": {
            "band_hz": list(band),
            "detector": dataclasses.asdict(result.settings),
            "channels_used": list(result.channels),
            "valves_deg": result.valves,
            "acoustic_delays_s": result.acoustic_delays,
        },
        "events": {
            "total": int(len(ev)),
            "per_side": side_counts,
            "per_label": {str(k): int(v) for k, v in ev["label"].value_counts().items()} if len(ev) else {},
            "mean_per_cycle": float(cycles["events_total"].mean()) if len(cycles) else None,
            "per_cycle": cycles[["cycle", "events_ts", "events_ats", "events_no_side", "events_total"]].to_dict(
                orient="records"
            ),
            "detections": int(len(result.detections)),
            "microphone_only_detections": int((result.detections["event"] < 0).sum()) if len(result.detections) else 0,
        },
        "clusters": result.clusters.to_dict(orient="records"),
        "levels": levels,
        "versions": _versions(),
        "warnings": notes,
        "synthetic": bool(synthetic),
    }
    file_inputs = [path] + ([channels] if channels is not None else [])
    with atomic_dir(out, inputs=tuple(file_inputs)) as tmp:
        result.to_csv(tmp / "events.csv")
        result.detections.to_csv(tmp / "detections.csv", index=False)
        result.clusters.to_csv(tmp / "clusters.csv", index=False)
        cycles.to_csv(tmp / "cycles.csv", index=False)
        write_float_table(levels_tab, tmp / "levels.csv")
        summary["figures"] = write_figures(tmp, rec, ca, result, levels_tab, band, title)
        summary["tables"] = ["events.csv", "detections.csv", "clusters.csv", "cycles.csv", "levels.csv"]
        summary["report"] = "report.html"
        write_json(tmp / "summary.json", summary)
        write_report(tmp, summary, result, cycles, title)
    return summary


def write_report(folder: Path, summary: dict[str, Any], result: Any, cycles: pd.DataFrame, title: str) -> Path:
    """``report.html`` in ``folder``: the summary, tables and every figure
    written there, in one self-contained page (:class:`slapsig.report.Report`)."""
    from slapsig.report import Report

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
    if s["warnings"]:
        rep.add_heading("Warnings")
        for w in s["warnings"]:
            rep.add_text(w)
    rep.add_text(f"Tables: {', '.join(s['tables'])}, summary.json.", small=True)
    return rep.save(folder / "report.html")


def run(args: argparse.Namespace) -> int:
    from slapsig.datasets import recording_or_demo

    path, cmap = recording_or_demo(args.file, args.channels)
    s = analyse(path, cmap, args.out, engine=args.engine, band=tuple(args.band))
    if not args.quiet:
        for w in s["warnings"]:
            print(f"warning: {w}", file=sys.stderr)
    e = s["events"]
    print(
        f"{e['total']} events in {s['crank_angle']['n_cycles']} complete cycles at "
        f"{s['crank_angle']['mean_rpm']:.0f} rpm: TS {e['per_side']['TS']}, ATS {e['per_side']['ATS']}, "
        f"no side {e['per_side']['none']}; " + ", ".join(f"{k} {v}" for k, v in e["per_label"].items())
    )
    for name, lv in s["levels"].items():
        print(
            f"{name}: {lv['raw_leq_db']:.1f} {lv['unit']} raw, {lv['filtered_leq_db']:.1f} band-passed "
            f"{lv['band_hz'][0]:g}-{lv['band_hz'][1]:g} Hz"
        )
    print(
        f"written to {Path(args.out).resolve()}: "
        f"{', '.join(s['tables'] + s['figures'] + ['summary.json', s['report']])}"
    )
    return 0
