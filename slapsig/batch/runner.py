"""Many recordings at once: :func:`run_batch` (``slapsig batch``).

Each recording is one task on a dask.distributed cluster
(:mod:`slapsig.batch.cluster`: a local one sized to the machine, or the
one at ``scheduler``), which reads it, validates the model against it
(:func:`slapsig.validate`) and writes its report into its own folder under
``out`` (:mod:`slapsig.batch.task`).  The batch then writes, into ``out``:

  <name>/           each recording's report folder (``slapsig validate``'s
                    outputs, index.html) and its batch_record.json
  batch.csv         one row per recording, sorted by input path (columns below)
  batch_events.csv  the recurring events of every recording (columns below)
  spl_trend.png     measured SPL against speed and load
  event_angle_trend.png   recurring event angles against speed and load
  index.html        one self-contained page: the table with a link to each
                    report, and the figures
  batch.json        the batch's settings, inputs, counts, versions

A failed recording has ``status = error`` and its one-line error in its
row; the others carry on.  A rerun skips (``status = skipped``, its
previous row) every recording whose folder is complete and up to date (the
inputs' sha256 and the settings in its batch_record.json), unless
``force``; recordings that failed are tried again.  batch.csv holds no
times, so the same inputs give the same file.  Folders follow
:mod:`slapsig.output`'s protocol: the batch folder and each recording's
are slapsig's (a manifest) or new; a folder slapsig did not write is
refused (the whole batch for ``out``, that recording for its folder)
unless ``overwrite``, and no file slapsig did not write is replaced.

Folder names: each recording's path relative to the deepest folder holding
all of them, ``/`` written ``__``, without its suffix (kept where two
recordings would otherwise share a name), e.g. ``day1__run03``.

batch.csv columns (units in the names; NaN is an empty field):

  recording            the recording's path as the glob matched it
  folder               its report folder, relative to the batch folder
  status               ok | skipped (up to date, not recomputed) | error
  error                the one-line error of a failed recording, else empty
  sha256               SHA-256 of the recording file
  engine               engine spec used (empty: none, no valve labels)
  duration_s           s, length of the recording
  n_cycles             complete engine cycles (720 deg)
  speed_rpm            rpm, mean crank speed measured (encoder or pressure)
  nominal_speed_rpm    rpm, speed the channel map or file states
  torque_nm            N m, brake torque the channel map or file states (the load)
  imep_net_pa          Pa, net IMEP from the cylinder pressure, mean over cycles
  peak_pressure_pa     Pa, peak cylinder pressure, mean over cycles
  events_per_cycle_ts  detected events on the thrust side per complete cycle
  events_per_cycle_ats detected events on the anti-thrust side per complete cycle
  events_per_cycle     all detected events (TS, ATS, no side) per complete cycle
  verdict              the validation's verdict: agrees | partly | disagrees | ...
                       (slapsig.validate.verdict; its index.html says why)
  f1                   F1 of the detected against the predicted events, matched
                       one-to-one within the tolerance, side-aware
  explained            share of the detected slaps that a predicted event explains
  spl_ts_db            dB re 20 uPa, measured band-passed SPL at the TS
                       microphone(s) (the validation's; energy mean of several)
  spl_ats_db           dB re 20 uPa, the same at the ATS microphone(s)
  spl_predicted_ts_db  dB re 20 uPa, the model's band-passed SPL at the TS
                       microphone(s), uncalibrated (empty where the mode predicts
                       no sound: quasi-static, lumped)
  spl_predicted_ats_db dB re 20 uPa, the same at the ATS microphone(s)
  n_warnings           warnings of the validation (listed in its summary.json)

batch_events.csv columns: recording; cluster (number in the recording);
side (TS, ATS, empty); label (slap, valve-coincident); mean_deg (deg,
mean crank angle in the cycle, 0 = firing TDC); spread_deg (deg, standard
deviation); fraction_of_cycles (share of complete cycles in which it
appears).  The trend figure draws those present in at least half the cycles.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from slapsig.batch.task import CLUSTER_COLUMNS, COLUMNS, RecordingTask
from slapsig.errors import SlapsigError

__all__ = ["run_batch", "BatchResult", "expand_inputs", "folder_names", "resolve_engine", "BATCH_FILES"]

#: Files the batch writes into its folder besides the recordings' folders.
BATCH_FILES = ("batch.csv", "batch_events.csv", "spl_trend.png", "event_angle_trend.png", "index.html", "batch.json")
_MARK = "batch.json"  # the batch's summary
#: Float format of batch.csv: 10 significant digits keeps last-bit noise of
#: other BLAS thread counts out of the file.
FLOAT_FORMAT = "%.10g"


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`run_batch` did.

    Attributes
    ----------
    out : Path
        The batch folder.
    table : DataFrame
        ``batch.csv``: one row per recording (module docstring).
    events : DataFrame
        ``batch_events.csv``: recurring events per recording.
    files : tuple of str
        Files written into ``out`` (besides the recordings' folders).
    """

    out: Path
    table: pd.DataFrame
    events: pd.DataFrame
    files: tuple[str, ...]

    def count(self, status: str) -> int:
        """Recordings with ``status`` (ok, skipped, error)."""
        return int((self.table["status"] == status).sum())

    @property
    def errors(self) -> pd.DataFrame:
        """The rows of the recordings that failed."""
        return self.table[self.table["status"] == "error"]


def expand_inputs(patterns: Sequence[str | os.PathLike[str]] | str | os.PathLike[str]) -> list[tuple[str, Path]]:
    """Recordings named by ``patterns``: (path as matched, resolved path),
    sorted by resolved path, each once.

    A pattern with ``*``, ``?`` or ``[`` is a glob (``**`` spans folders)
    expanded here, so quoted globs work on every shell; its matches are the
    files with an extension slapsig reads.  Any other pattern is a file name.

    Raises
    ------
    SlapsigError
        A pattern matches nothing (one line naming it).
    """
    from slapsig.io import READERS

    if isinstance(patterns, (str, os.PathLike)):
        patterns = [patterns]
    found: dict[Path, str] = {}
    for pat in patterns:
        text = os.fspath(pat)
        if glob.has_magic(text):
            hits = [
                h for h in glob.glob(text, recursive=True) if Path(h).is_file() and Path(h).suffix.lower() in READERS
            ]
            if not hits:
                raise SlapsigError(
                    f"{text!r} matches no recording (files ending {', '.join(sorted(READERS))}); check the pattern"
                )
        elif Path(text).is_dir():
            raise SlapsigError(f"{text!r} is a folder; give the recordings in it with a glob such as '{text}/*.tdms'")
        elif not Path(text).is_file():
            raise SlapsigError(f"{text!r}: no such file; give recordings or a glob such as 'runs/*.tdms'")
        else:
            hits = [text]
        for h in hits:
            found.setdefault(Path(h).resolve(), h)
    if not found:
        raise SlapsigError("no recordings given; give files or globs such as 'runs/*.tdms'")
    return [(found[p], p) for p in sorted(found, key=lambda p: p.as_posix())]


def folder_names(paths: Sequence[Path]) -> list[str]:
    """Report folder names of resolved recording paths (module docstring)."""
    if len(paths) == 1:
        return [paths[0].stem]
    root = Path(os.path.commonpath([p.parent for p in paths]))
    rel = [p.relative_to(root) for p in paths]
    names = ["__".join(r.with_suffix("").parts) for r in rel]
    clash = {n for n in names if names.count(n) > 1}
    # a suffix kept where two recordings share a stem: run.tdms, run.csv -> run_tdms, run_csv
    return [
        "__".join(r.parent.parts + (r.name.replace(".", "_"),)) if n in clash else n
        for n, r in zip(names, rel, strict=True)
    ]


def _check_out(out: Path, recordings: Sequence[Path], overwrite: bool) -> None:
    from slapsig.output import check_output

    for p in recordings:
        if out == p or out in p.parents:
            raise SlapsigError(f"the recording {p} lies inside --out {out}; choose an --out outside the inputs")
    check_output(out, overwrite=overwrite)


def resolve_engine(engine: str) -> str:
    """An engine as a worker needs it: a bundled name stays a name, a file
    becomes its full path (so that a worker elsewhere finds it).

    Raises
    ------
    SpecError
        Neither a bundled engine nor an existing file.
    """
    from model.spec import engine_path

    p = engine_path(engine)
    return str(p.resolve()) if Path(engine).suffix.lower() == ".toml" or Path(engine).exists() else engine


def _resolved(settings: Any, engine: str | None) -> Any:
    """The validation's settings with the engine and structure files as a
    worker elsewhere finds them."""
    import dataclasses
    from collections.abc import Mapping

    from slapsig.validate import ValidateSettings

    settings = settings if settings is not None else ValidateSettings()
    if engine is not None:
        settings = dataclasses.replace(settings, engine=engine)
    if settings.engine is not None:
        settings = dataclasses.replace(settings, engine=resolve_engine(settings.engine))
    st = settings.structure
    if isinstance(st, Mapping):
        st = {k: str(Path(v).resolve()) for k, v in st.items()}
    elif st is not None:
        st = str(Path(st).resolve())
    return dataclasses.replace(settings, structure=st)


def run_batch(
    paths: Sequence[str | os.PathLike[str]] | str | os.PathLike[str],
    *,
    channels: str | os.PathLike[str] | None = None,
    engine: str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    out: str | os.PathLike[str] = "batch",
    force: bool = False,
    memory_limit: str | int | None = None,
    settings: Any = None,
    overwrite: bool = False,
) -> BatchResult:
    """Validate the model against many recordings on a cluster, one task each
    (module docstring).

    Parameters
    ----------
    paths : sequence of str or path
        Recordings and globs (expanded by :func:`expand_inputs`).
    channels : path, optional
        Channel map (TOML) of every recording; without one, roles are guessed.
    engine : str, optional
        Bundled engine name or engine TOML; default the map's.
    scheduler : str, optional
        Address of a running dask scheduler; default a local cluster.
    workers : int, optional
        Worker processes of the local cluster (default: the CPUs usable);
        0 runs the recordings in this process, one after another.
    out : path
        Batch folder: new, empty or written by slapsig.
    force : bool
        Recompute recordings that are up to date.
    memory_limit : str or int, optional
        Memory of each local worker (e.g. ``"2GiB"``); default the machine's
        memory divided between the workers.
    settings : slapsig.validate.ValidateSettings, optional
        The validation of every recording (mode, tolerance, band, structure,
        ...); ``engine`` replaces its engine.
    overwrite : bool
        Write into folders slapsig did not write (:mod:`slapsig.output`).

    Returns
    -------
    BatchResult

    Raises
    ------
    SlapsigError
        No recordings match, a bad channel map, engine or setting, an --out
        that may not be written, an unreachable scheduler: before any
        recording runs.
    """
    from slapsig.batch.cluster import ClusterSettings, client, run_tasks
    from slapsig.batch.task import error_result, run_recording
    from slapsig.io.channelmap import load_channel_map

    inputs = expand_inputs(paths)
    cmap = None
    if channels is not None:
        load_channel_map(channels)  # a bad map is the whole batch's error, before any task
        cmap = str(Path(channels).resolve())
    vs = _resolved(settings, engine)
    cluster = ClusterSettings(scheduler=scheduler, workers=workers, memory_limit=memory_limit)
    out = Path(out).resolve()
    resolved = [p for _, p in inputs]
    _check_out(out, resolved, overwrite)
    tasks = [
        RecordingTask(
            recording=str(p),
            label=Path(label).as_posix(),
            folder=str(out / name),
            folder_name=name,
            channels=cmap,
            settings=vs,
            force=force,
            overwrite=overwrite,
        )
        for (label, p), name in zip(inputs, folder_names(resolved), strict=True)
    ]
    record = {"channels": cmap, "validate": vs.summary(), "force": force, "overwrite": overwrite}
    _start(out, [t.label for t in tasks], record, overwrite)
    with client(cluster) as c:
        results = run_tasks(c, run_recording, tasks, desc="batch", on_error=error_result)
    table = pd.DataFrame([r["row"] for r in results], columns=list(COLUMNS))
    events = pd.DataFrame(
        [{"recording": r["row"]["recording"], **cl} for r in results for cl in r["clusters"]],
        columns=["recording", *CLUSTER_COLUMNS],
    )
    files = _write_outputs(out, table, events, record, cluster, overwrite)
    return BatchResult(out=out, table=table, events=events, files=files)


def _start(out: Path, recordings: list[str], settings: dict[str, Any], overwrite: bool) -> None:
    """Make ``out`` a slapsig folder before the recordings' folders appear in
    it: batch.json, saying the batch is running (a batch folder that a run
    left half done is still slapsig's, and the next run may write it)."""
    from slapsig.output import atomic_dir, write_json

    with atomic_dir(out, overwrite=overwrite) as tmp:
        write_json(tmp / _MARK, {"kind": "slapsig batch", "state": "running", "recordings": recordings, **settings})


def _write_outputs(
    out: Path, table: pd.DataFrame, events: pd.DataFrame, settings: dict[str, Any], cluster: Any, overwrite: bool
) -> tuple[str, ...]:
    """The batch's own files, moved into ``out`` together when all are
    written (:func:`slapsig.output.atomic_dir`: a figure this batch has no
    data for does not stay behind from an earlier run)."""
    from slapsig._version import __version__
    from slapsig.analysis import _versions
    from slapsig.batch.index import write_index, write_trends
    from slapsig.output import atomic_dir, write_json

    with atomic_dir(out, overwrite=overwrite) as tmp:
        table.to_csv(tmp / "batch.csv", index=False, float_format=FLOAT_FORMAT)
        events.to_csv(tmp / "batch_events.csv", index=False, float_format=FLOAT_FORMAT)
        figures = write_trends(tmp, table, events)
        write_index(tmp, table, figures)
        counts = {s: int((table["status"] == s).sum()) for s in ("ok", "skipped", "error")}
        written = ["batch.csv", "batch_events.csv", *figures, "index.html", _MARK]
        write_json(
            tmp / _MARK,
            {
                "kind": "slapsig batch",
                "state": "done",
                "slapsig": __version__,
                "recordings": table["recording"].tolist(),
                **settings,
                "cluster": {"scheduler": cluster.scheduler, "workers": cluster.workers},
                "counts": counts,
                "columns": list(table.columns),
                "files": written,
                "versions": _versions(),
            },
        )
    return tuple(written)
