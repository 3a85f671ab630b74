"""One recording of a batch: the task a worker runs.

:func:`run_recording` reads the recording in the worker (lazily: only the
path travels), validates the model against it (:func:`slapsig.validate`:
the analysis of the recording, the model driven by its pressure and speed,
the event match, signals and sound), writes its report folder (the
validation's index.html, summary.json, tables and figures) and record, and
hands back only its row of ``batch.csv`` and its recurring events: a few
hundred bytes, never samples.  A failure becomes the row's status and
one-line error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from slapsig.validate import ValidateSettings

__all__ = ["RecordingTask", "run_recording", "error_result", "COLUMNS", "CLUSTER_COLUMNS", "TASK"]

#: What each recording gets (recorded in its settings: changing it recomputes).
TASK = "validate"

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
    "verdict",
    "f1",
    "explained",
    "spl_ts_db",
    "spl_ats_db",
    "spl_predicted_ts_db",
    "spl_predicted_ats_db",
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
    settings : ValidateSettings
        The validation's settings (engine, mode, tolerance, band, ...; files resolved).
    force : bool
        Recompute even when the folder is up to date.
    overwrite : bool
        Write into an existing folder slapsig did not write (slapsig.output).
    """

    recording: str
    label: str
    folder: str
    folder_name: str
    channels: str | None
    settings: ValidateSettings
    force: bool = False
    overwrite: bool = False

    def record_settings(self) -> dict[str, Any]:
        """Everything besides the input files' contents that the outputs depend on."""
        from slapsig._version import __version__
        from slapsig.output import to_jsonable

        return to_jsonable(
            {"task": TASK, "channels": self.channels, "validate": self.settings.summary(), "slapsig": __version__}
        )


#: Columns a row takes from its task and status, not from its results.
_OWN = ("recording", "folder", "status", "error")


def _row(task: RecordingTask, status: str, error: str = "", **values: Any) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMNS, math.nan)
    row.update(values, recording=task.label, folder=task.folder_name, status=status, error=error)
    for k in ("sha256", "engine", "verdict"):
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


def _values(res: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The row's values of a :class:`~slapsig.validate.ValidationResult` and its summary."""
    a = res.analysis
    cyc = a.cycles_table()
    meta = a.recording.meta
    sound = list((summary.get("sound") or {}).values())
    spl = {
        f"{k}_{side.lower()}": _energy_mean_db([s[f"{k}_spl_db"] for s in sound if s["side"] == side])
        for k in ("measured", "predicted")
        for side in ("TS", "ATS")
    }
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
        "verdict": summary["verdict"]["status"],
        "f1": _number(summary["match"].get("f1")),
        "explained": _number(res.explained.get("explained")),
        "spl_ts_db": spl["measured_ts"],
        "spl_ats_db": spl["measured_ats"],
        "spl_predicted_ts_db": spl["predicted_ts"],
        "spl_predicted_ats_db": spl["predicted_ats"],
        "n_warnings": len(summary.get("warnings") or ()),
    }


def _number(v: Any) -> float:
    return math.nan if v is None else float(v)


def _inputs(summary: dict[str, Any]) -> list[dict[str, str]]:
    """The input files of a summary with their sha256 (recording, channel map,
    engine spec, structure files)."""
    inp = summary["inputs"]
    pairs = [("file", "sha256"), ("channel_map", "channel_map_sha256"), ("engine_file", "engine_sha256")]
    pairs += [(k, f"{k}_sha256") for k in inp if k.startswith("structure_") and not k.endswith("_sha256")]
    return [{"file": str(inp[k]), "sha256": inp[h]} for k, h in pairs if k in inp and inp.get(h)]


def _process(task: RecordingTask) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, str]]]:
    """Validate the model against the recording and write its folder; its
    row's values, its recurring events and its input files."""
    from slapsig.output import check_output
    from slapsig.validate import validate, write_validation

    check_output(task.folder, overwrite=task.overwrite, inputs=[task.recording])  # before any work
    res = validate(task.recording, task.channels, settings=task.settings)
    summary = write_validation(res, task.folder, overwrite=task.overwrite)
    cl = res.analysis.events.clusters
    clusters = [{k: _plain(r[k]) for k in CLUSTER_COLUMNS} for r in cl.to_dict(orient="records")] if len(cl) else []
    return _values(res, summary), clusters, _inputs(summary)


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
    failure of the recording: its row says ``error`` and why (also a folder
    holding files slapsig did not write, refused by :mod:`slapsig.output`).
    """
    from slapsig.batch.cluster import quiet_in_worker
    from slapsig.batch.record import current_record, write_record

    quiet_in_worker()
    folder = Path(task.folder)
    settings = task.record_settings()
    if not task.force:
        rec = current_record(folder, task.recording, settings)
        if rec is not None:
            values = {k: v for k, v in rec["row"].items() if k in COLUMNS and k not in _OWN}
            return {"row": _row(task, "skipped", "", **values), "clusters": rec["clusters"]}
    try:
        values, clusters, inputs = _process(task)
    except Exception as exc:  # a recording's failure is its row; the batch goes on
        return error_result(task, exc)
    row = _row(task, "ok", "", **values)
    write_record(folder, task.recording, settings, inputs, row, clusters)
    return {"row": row, "clusters": clusters}
