"""One recording of a batch: the task a worker runs.

:func:`run_recording` reads the recording in the worker (lazily: only the
path travels), analyses it (:func:`slapsig.analysis.analyse`; ``validate``
once it exists: :func:`_process` is the one place to switch), writes its
report folder and record, and hands back only its row of ``batch.csv`` and
its recurring events: a few hundred bytes, never samples.  A failure
becomes the row's status and one-line error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RecordingTask", "run_recording", "error_result", "COLUMNS", "CLUSTER_COLUMNS", "TASK"]

#: What each recording gets (recorded in its settings: changing it recomputes).
TASK = "analyse"

#: Columns of ``batch.csv``, in order (column dictionary: slapsig.batch.runner).
COLUMNS = (
    "recording",
    "folder",
    "status",
    "error",
    "sha256",
    "engine",
    "duration_s",
    "n_cycles",
    "speed_rpm",
    "nominal_speed_rpm",
    "torque_nm",
    "imep_net_pa",
    "peak_pressure_pa",
    "events_per_cycle_ts",
    "events_per_cycle_ats",
    "events_per_cycle",
    "f1",
    "spl_ts_db",
    "spl_ats_db",
    "spl_predicted_db",
    "n_warnings",
)

#: Columns of each recording's recurring events (``batch_events.csv`` adds ``recording``).
CLUSTER_COLUMNS = ("cluster", "side", "label", "mean_deg", "spread_deg", "fraction_of_cycles")


@dataclass(frozen=True)
class RecordingTask:
    """What a worker needs to process one recording (paths resolved, so that
    any worker sharing the file system finds them).

    Attributes
    ----------
    recording : str
        Resolved path of the recording.
    label : str
        The path as the glob matched it (``batch.csv``'s ``recording``).
    folder : str
        Resolved report folder; ``folder_name`` is it relative to --out.
    channels : str or None
        Resolved channel map.
    engine : str or None
        Bundled engine name or resolved engine TOML (None: the map's).
    band : (float, float)
        Band in Hz.
    force : bool
        Recompute even when the folder is up to date.
    """

    recording: str
    label: str
    folder: str
    folder_name: str
    channels: str | None
    engine: str | None
    band: tuple[float, float]
    force: bool = False

    def settings(self) -> dict[str, Any]:
        """Everything besides the input files' contents that the outputs depend on."""
        from slapsig._version import __version__

        return {
            "task": TASK,
            "channels": self.channels,
            "engine": self.engine,
            "band_hz": [float(self.band[0]), float(self.band[1])],
            "slapsig": __version__,
        }


#: Columns a row takes from its task and status, not from its results.
_OWN = ("recording", "folder", "status", "error")


def _row(task: RecordingTask, status: str, error: str = "", **values: Any) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMNS, math.nan)
    row.update(values, recording=task.label, folder=task.folder_name, status=status, error=error)
    for k in ("sha256", "engine"):
        if row[k] is None or (isinstance(row[k], float) and math.isnan(row[k])):
            row[k] = ""
    return row


def error_result(task: RecordingTask, exc: BaseException) -> dict[str, Any]:
    """The result of a recording whose task failed with ``exc``."""
    from slapsig.errors import SlapsigError

    text = " ".join(str(exc).split())
    if not isinstance(exc, SlapsigError):  # not a refusal of bad input: say what broke
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return {"row": _row(task, "error", text or "failed"), "clusters": []}


def _energy_mean_db(levels: list[float]) -> float:
    """Energy average of levels in dB (several microphones on one side)."""
    levels = [v for v in levels if v is not None and math.isfinite(v)]
    if not levels:
        return math.nan
    return float(10.0 * np.log10(np.mean(10.0 ** (np.asarray(levels) / 10.0))))


def _mean(df: Any, col: str) -> float:
    if col not in df or not len(df):
        return math.nan
    v = df[col].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def _analysis_values(a: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The row's values of an :class:`~slapsig.analysis.Analysis`."""
    cyc = a.cycles_table()
    spl = {
        side: _energy_mean_db(
            [
                v["filtered_energy_average_db"]
                for v in a.levels.values()
                if v["role"] == "sound_pressure" and v["side"] == side
            ]
        )
        for side in ("TS", "ATS")
    }
    meta = a.recording.meta
    return {
        "sha256": summary["inputs"]["sha256"],
        "engine": a.spec.name if a.spec is not None else "",
        "duration_s": float(a.recording.duration),
        "n_cycles": int(a.crank.n_cycles),
        "speed_rpm": float(a.crank.mean_rpm),
        "nominal_speed_rpm": math.nan if meta.speed_rpm is None else float(meta.speed_rpm),
        "torque_nm": math.nan if meta.torque_nm is None else float(meta.torque_nm),
        "imep_net_pa": _mean(cyc, "imep_net_pa"),
        "peak_pressure_pa": _mean(cyc, "peak_pressure_pa"),
        "events_per_cycle_ts": _mean(cyc, "events_ts"),
        "events_per_cycle_ats": _mean(cyc, "events_ats"),
        "events_per_cycle": _mean(cyc, "events_total"),
        "spl_ts_db": spl["TS"],
        "spl_ats_db": spl["ATS"],
        "n_warnings": len(a.warnings),
    }


def _inputs(summary: dict[str, Any]) -> list[dict[str, str]]:
    """The input files of a summary with their sha256."""
    inp = summary["inputs"]
    out = [{"file": inp["file"], "sha256": inp["sha256"]}]
    for key in ("channel_map", "engine_file"):
        if key in inp:
            out.append({"file": str(inp[key]), "sha256": inp[key.replace("_file", "") + "_sha256"]})
    return out


def _process(task: RecordingTask) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, str]]]:
    """Analyse the recording and write its folder; its row's values, its
    recurring events and its input files.  (The switch to ``validate``.)"""
    from slapsig.analysis import analyse, write_analysis

    a = analyse(task.recording, task.channels, engine=task.engine, band=task.band)
    summary = write_analysis(a, task.folder)
    cl = a.events.clusters
    clusters = [{k: _plain(r[k]) for k in CLUSTER_COLUMNS} for r in cl.to_dict(orient="records")] if len(cl) else []
    return _analysis_values(a, summary), clusters, _inputs(summary)


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return v


def run_recording(task: RecordingTask) -> dict[str, Any]:
    """Process one recording (module docstring): ``{"row": ..., "clusters": [...]}``.

    Skips it (status ``skipped``, the recorded row) when its folder is
    complete and up to date, unless ``task.force``.  Never raises for a
    failure of the recording: its row says ``error`` and why.
    """
    from slapsig.batch.cluster import quiet_in_worker
    from slapsig.batch.record import current_record, foreign_files, write_record

    quiet_in_worker()
    folder = Path(task.folder)
    settings = task.settings()
    if not task.force:
        rec = current_record(folder, task.recording, settings)
        if rec is not None:
            values = {k: v for k, v in rec["row"].items() if k in COLUMNS and k not in _OWN}
            return {"row": _row(task, "skipped", "", **values), "clusters": rec["clusters"]}
    foreign = foreign_files(folder, task.recording)
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        return {
            "row": _row(
                task,
                "error",
                f"{folder} exists and holds files slapsig did not write for this recording ({shown}); "
                "move them or choose another --out",
            ),
            "clusters": [],
        }
    try:
        values, clusters, inputs = _process(task)
    except Exception as exc:  # a recording's failure is its row; the batch goes on
        return error_result(task, exc)
    row = _row(task, "ok", "", **values)
    write_record(folder, task.recording, settings, inputs, row, clusters)
    return {"row": row, "clusters": clusters}
