"""The analysis of one recording: read, crank angle, events, levels, outputs.

:func:`analyse` runs the pipeline of DESIGN.md's data flow up to the detected
events (``slapsig analyse`` on the command line) and returns an
:class:`Analysis`; :func:`write_analysis` writes its tables, figures,
``summary.json`` and ``report.html`` into a folder, atomically:

  events.csv      one row per event (DESIGN.md events columns, then event,
                  valve, attribution, n_channels, channels, cluster)
  detections.csv  one row per detection on a channel
  clusters.csv    per-cycle repeatability (mean angle, spread, fraction of cycles)
  cycles.csv      per cycle: times, speed, pressure, IMEP, events per side
  levels.csv      level histories against crank angle, raw and band-passed
  summary.json    inputs with sha256, settings, counts, levels, history, versions
  traces.png, scalogram_ts.png, scalogram_ats.png, levels.png, events.png
  report.html     all of it on one self-contained page (figures embedded)
"""

from __future__ import annotations

import dataclasses
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from slapsig.errors import SignalError
from slapsig.log import collect_warnings, logger, processing_note

if TYPE_CHECKING:
    from model.spec import EngineSpec
    from slapsig.crank.timing import CrankAngle
    from slapsig.events import EventsResult
    from slapsig.io.recording import Recording

__all__ = ["Analysis", "analyse", "write_analysis", "TABLES"]

#: The tables :func:`write_analysis` writes, in this order.
TABLES = ("events.csv", "detections.csv", "clusters.csv", "cycles.csv", "levels.csv")


@dataclass(frozen=True, eq=False)
class Analysis:
    """Everything :func:`analyse` found in one recording.

    Attributes
    ----------
    path, channels : str
        The recording and its channel map (None when roles were guessed).
    recording : Recording
    crank : CrankAngle
    spec : EngineSpec or None
        The engine (valve timing, geometry), when one was named.
    engine : str or None
        The name or path it was named by.
    band : tuple of float
        Band in Hz.
    events : EventsResult
        Detected events, per-channel detections and clusters.
    levels_table : DataFrame
        Level histories against crank angle (``levels.csv``).
    levels : dict
        Per-channel levels of the whole record.
    warnings : tuple of str
        Everything assumed, repaired or left out, in order.
    history : tuple of str
        The processing steps (:func:`slapsig.log.processing_note`).
    """

    path: str
    channels: str | None
    recording: Recording
    crank: CrankAngle
    spec: EngineSpec | None
    engine: str | None
    band: tuple[float, float]
    events: EventsResult
    levels_table: pd.DataFrame
    levels: dict[str, dict[str, Any]]
    warnings: tuple[str, ...]
    history: tuple[str, ...]

    @property
    def synthetic(self) -> bool:
        """Whether the recording says it is synthetic (or is the bundled demo)."""
        meta = " ".join(str(v) for v in self.recording.meta.extra.values()).upper()
        return "SYNTHETIC" in meta or "demo" in Path(self.path).parts

    @property
    def title(self) -> str:
        """File, engine and speed, for figure titles and the report."""
        t = Path(self.path).name + (f", {self.spec.name}" if self.spec is not None else "")
        t += f", {self.crank.mean_rpm:.0f} rpm"
        return t + (" (SYNTHETIC)" if self.synthetic else "")

    def cycles_table(self) -> pd.DataFrame:
        """The crank angle's per-cycle table with the events per side (``cycles.csv``)."""
        cyc = self.crank.cycles.copy()
        counts = self.events.counts()
        if not counts.empty:
            cyc = cyc.merge(counts, on="cycle", how="left")
        for c in ("TS", "ATS", "none", "total"):
            if c not in cyc:
                cyc[c] = 0
            cyc[c] = cyc[c].fillna(0).astype(int)
        return cyc.rename(
            columns={"TS": "events_ts", "ATS": "events_ats", "none": "events_no_side", "total": "events_total"}
        )

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` (without the list of files written)."""
        return _summary(self)


def analyse(
    path: str | os.PathLike[str],
    channels: str | os.PathLike[str] | None = None,
    *,
    engine: str | None = None,
    band: tuple[float, float] = (450.0, 3500.0),
    speed_rpm: float | None = None,
    allow_truncated: bool = False,
    step_bar: Callable[[int, str], Any] | None = None,
) -> Analysis:
    """Detect slap events in a recording and compute its levels (module docstring).

    Parameters
    ----------
    path : path
        The recording (TDMS, CSV/TSV, WAV, MDF, UFF).
    channels : path, optional
        Channel map (TOML); without one, roles and sides are guessed.
    engine : str, optional
        Bundled engine name or engine TOML; default the map's.
    band : (float, float)
        Band in Hz (seed 004 section 7: 450-3500 Hz).
    speed_rpm : float, optional
        Nominal speed, where there is no encoder; default the map's.
    allow_truncated : bool
        Read what a truncated file holds instead of refusing it.
    step_bar : callable, optional
        ``step_bar(total, desc)`` makes the progress bar of the analysis's
        steps (default :class:`slapsig.progress.StepBar`): a caller with more
        steps to follow (``slapsig validate``) shows them on one bar.

    Returns
    -------
    Analysis
    """
    import slapsig
    from model.spec import load_engine
    from slapsig.crank.angle import crank_angle
    from slapsig.events import DetectSettings, detect
    from slapsig.progress import StepBar
    from slapsig.signal.filters import check_band
    from slapsig.signal.levels import level_channels, level_table

    path, channels = os.fspath(path), (os.fspath(channels) if channels is not None else None)
    band = (float(band[0]), float(band[1]))
    notes: list[str] = []
    with collect_warnings() as caught:
        rec = slapsig.read(path, channels, allow_truncated=allow_truncated)
    notes += [str(w) for w in caught]
    event_chans = [c for c in rec if c.role in ("acceleration", "sound_pressure")]
    for c in event_chans:  # refuse a rate that cannot carry the band before any work
        check_band(c.fs, band[0], band[1], what=f"{path}: channel {c.name!r}")
    name = engine or rec.meta.engine
    spec = load_engine(name) if name else None
    if spec is None:
        notes.append("no engine given (--engine, or engine in the map's [recording]): no valve labels")
    # one progress bar: the crank angle, every step of the detection on each channel (so that it moves
    # within long channels) and the levels of each channel
    settings = DetectSettings(band=band)
    bar = (step_bar or StepBar)(1 + len(event_chans) * settings.progress_steps + len(level_channels(rec)), "analyse")
    history = list(rec.history)
    try:
        with collect_warnings() as caught:
            ca = crank_angle(rec, spec=spec, speed_rpm=speed_rpm)
        notes += [str(w) for w in caught]
        notes += [w for w in ca.warnings if w not in notes]
        history.append(processing_note("crank_angle", method=ca.method, tdc_source=ca.tdc_source))
        if ca.n_cycles == 0:
            raise SignalError(f"{path}: no complete engine cycle (720 deg) in the recording; record at least one")
        bar()
        logger.info("crank angle from %s: %d complete cycles at %.0f rpm", ca.method, ca.n_cycles, ca.mean_rpm)
        if not event_chans:
            notes.append(
                f"{Path(path).name}: no vibration channel (role acceleration or sound_pressure), so no events to "
                "detect: only cycles, pressure and IMEP are written"
            )
            result = no_events(settings, ca)
        else:
            result = detect(
                rec, ca, spec=_valves_only_with_tdc(spec, ca, notes), band=band, settings=settings, on_step=bar
            )
            history.append(processing_note("detect", **dataclasses.asdict(result.settings)))
        logger.info("%d events on %s", len(result.events), ", ".join(result.channels) or "no channel")
        levels_tab, levels = level_table(rec, ca, band, on_step=bar)
        history.append(processing_note("level_table", band_hz=list(band), window_deg=10.0, hop_deg=2.0))
    finally:
        bar.close()
    return Analysis(path, channels, rec, ca, spec, name, band, result, levels_tab, levels, tuple(notes), tuple(history))


def _valves_only_with_tdc(spec: EngineSpec | None, ca: CrankAngle, notes: list[str]) -> EngineSpec | None:
    """The engine for the detector, without its valve timing when firing TDC is
    unknown: valve angles are relative to firing TDC, so labels against an
    arbitrary angle 0 would be wrong (said once, here)."""
    if spec is None or ca.tdc_source != "unknown":
        return spec
    notes.append("firing TDC unknown: events carry no valve labels (the valve timing is relative to firing TDC)")
    return dataclasses.replace(spec, valves=None)  # type: ignore[arg-type]


def no_events(settings: Any, ca: CrankAngle) -> EventsResult:
    """An :class:`~slapsig.events.detector.EventsResult` without events, its
    tables empty with their columns (a recording without vibration channels)."""
    from slapsig.events.detector import CLUSTER_COLUMNS, DETECTION_COLUMNS, EVENT_COLUMNS, EventsResult

    return EventsResult(
        pd.DataFrame(columns=list(EVENT_COLUMNS)),
        pd.DataFrame(columns=list(DETECTION_COLUMNS)),
        pd.DataFrame(columns=list(CLUSTER_COLUMNS)),
        {},
        settings,
        ca.n_cycles,
    )


def _versions() -> dict[str, str]:
    import matplotlib
    import scipy

    from slapsig._version import __version__

    return {
        "slapsig": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pandas": pd.__version__,
        "matplotlib": matplotlib.__version__,
        "python": platform.python_version(),
    }


def _summary(a: Analysis) -> dict[str, Any]:
    from model.spec import engine_path
    from slapsig.io.raw import sha256_of

    rec, ca, result = a.recording, a.crank, a.events
    cycles = a.cycles_table()
    ev = result.events
    side_counts = {s: int((ev["side"] == s).sum()) for s in ("TS", "ATS")} if len(ev) else {"TS": 0, "ATS": 0}
    side_counts["none"] = int(len(ev) - side_counts["TS"] - side_counts["ATS"])
    inputs: dict[str, Any] = {"file": str(Path(a.path).resolve()), "sha256": rec.meta.sha256 or sha256_of(Path(a.path))}
    if a.channels is not None:
        inputs.update(channel_map=str(Path(a.channels).resolve()), channel_map_sha256=sha256_of(Path(a.channels)))
    if a.spec is not None and a.engine is not None:
        ep = engine_path(a.engine)
        inputs.update(engine=a.spec.name, engine_file=str(ep), engine_sha256=sha256_of(ep))
    return {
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
            "band_hz": list(a.band),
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
        "levels": a.levels,
        "versions": _versions(),
        "warnings": list(a.warnings),
        "synthetic": bool(a.synthetic),
        "history": list(a.history),
    }


def write_analysis(a: Analysis, out: str | os.PathLike[str], *, overwrite: bool | None = None) -> dict[str, Any]:
    """Write the tables, figures, ``summary.json`` and ``report.html`` of an
    :class:`Analysis` into ``out`` (atomically: all or nothing); returns the
    summary with the files written.

    ``out`` follows :mod:`slapsig.output`'s protocol: files of an earlier run
    there are replaced, nothing else; an existing folder slapsig did not
    write is refused unless ``overwrite`` (then slapsig's files are added to
    it)."""
    from slapsig.output import atomic_dir, write_float_table, write_json
    from slapsig.report.analysis import write_figures, write_report

    summary = a.summary()
    cycles = a.cycles_table()
    result = a.events
    file_inputs = [a.path] + ([a.channels] if a.channels is not None else [])
    with atomic_dir(out, inputs=tuple(file_inputs), overwrite=overwrite) as tmp:
        result.to_csv(tmp / "events.csv")
        result.detections.to_csv(tmp / "detections.csv", index=False)
        result.clusters.to_csv(tmp / "clusters.csv", index=False)
        cycles.to_csv(tmp / "cycles.csv", index=False)
        write_float_table(a.levels_table, tmp / "levels.csv")
        # the figures show the event channels (traces, scalograms, levels, events): none without one
        summary["figures"] = (
            write_figures(tmp, a.recording, a.crank, result, a.levels_table, a.band, a.title) if result.channels else []
        )
        summary["tables"] = list(TABLES)
        summary["report"] = "report.html"
        write_json(tmp / "summary.json", summary)
        write_report(tmp, summary, result, cycles, a.title)
    return summary
