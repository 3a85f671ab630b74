"""Model sweeps: the bundled model over a grid or a list of overrides, one
task per case on the same kind of cluster as a batch
(:mod:`slapsig.batch.cluster`); ``slapsig simulate --sweep FILE.toml``.

The sweep TOML is defined in :mod:`slapsig.batch.sweepfile`.  Each case
runs :func:`model.simulation.simulate` in a worker and hands back one row
and its predicted events (never traces).  :func:`write_sweep` writes, into
one folder, atomically:

  sweep.csv       one row per case (columns below)
  events.csv      every predicted event of every case: ``case`` then the
                  model's events columns (model.slap_events.EVENT_COLUMNS;
                  crank_deg within the cycle, deg, 0 = firing TDC)
  sweep_<key>.png one figure per swept key: peak side force, slaps per
                  cycle, slap angles and levels against its values (one line
                  per combination of the other swept keys)
  summary.json    the definition, every case's inputs, counts, versions

sweep.csv columns (units in the names; NaN is an empty field):

  case                  number of the case (0, 1, ...; sweepfile docstring)
  name                  the case's name and grid point
  status                ok | error
  error                 the one-line error of a failed case, else empty
  <key>                 each swept spec key or setting (not rpm/torque), SI as
                        the spec holds it (m, K, kg, ...), e.g. piston.clearance
  mode                  quasi-static | lumped | transient
  cycles                engine cycles run
  speed_rpm             rpm, crank speed
  torque_nm             N m, brake torque that set the pressure (empty: the
                        spec's or the settings' pressure)
  imep_net_pa           Pa, net IMEP of the pressure used (mean over its cycles)
  peak_pressure_pa      Pa, peak cylinder pressure (mean over its cycles)
  side_force_max_ts_n   N, largest quasi-static side force towards the TS
  side_force_max_ats_n  N, largest quasi-static side force towards the ATS
  slap_method           the method of the next two columns: impact (lumped),
                        lateral-force reversal (quasi-static) or (transient)
  slaps_ts_per_cycle    predicted events onto the TS per cycle that slap_method
                        found (alone or merged with other methods' within 2 deg)
  slaps_ats_per_cycle   the same onto the ATS
  events_per_cycle      predicted events per cycle, every method (near-duplicates
                        merged: model.slap_events)
  impact_velocity_max_m_s   m/s, largest impact speed (lumped)
  block_accel_max_m_s2  m/s^2, largest block acceleration magnitude (lumped)
  block_accel_db        dB re 1e-6 m/s^2, level of the block acceleration over
                        the run (lumped: one block, seen with opposite signs on TS and ATS)
  spl_ts_db             dB re 20 uPa, energy-average SPL at the microphone
                        of the TS source (transient, seed 004 eq 16)
  spl_ats_db            dB re 20 uPa, the same of the ATS source (transient)
  spl_db                dB re 20 uPa, both sources at one microphone (transient, eq 17)
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from slapsig.batch.sweepfile import SweepCase, SweepSpec, load_sweep

__all__ = ["sweep", "write_sweep", "SweepResult", "run_case", "RESULT_COLUMNS", "figure_name"]

#: Columns of sweep.csv after the swept keys (module docstring).
RESULT_COLUMNS = (
    "mode",
    "cycles",
    "speed_rpm",
    "torque_nm",
    "imep_net_pa",
    "peak_pressure_pa",
    "side_force_max_ts_n",
    "side_force_max_ats_n",
    "slap_method",
    "slaps_ts_per_cycle",
    "slaps_ats_per_cycle",
    "events_per_cycle",
    "impact_velocity_max_m_s",
    "block_accel_max_m_s2",
    "block_accel_db",
    "spl_ts_db",
    "spl_ats_db",
    "spl_db",
)
_HEAD = ("case", "name", "status", "error")
_ACC_REF = 1e-6  # m/s^2, ISO 1683 reference of acceleration levels


@dataclass(frozen=True)
class CaseTask:
    """One case and what is common to all (a worker's whole input)."""

    case: SweepCase
    engine: str
    mode: str
    cycles: int
    pressure: str | None


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep's results.

    Attributes
    ----------
    spec : SweepSpec
        The definition run.
    table : DataFrame
        ``sweep.csv``: one row per case.
    events : DataFrame
        ``events.csv``: the predicted events with a ``case`` column.
    out : Path or None
        Where :func:`write_sweep` wrote them.
    files : tuple of str
    """

    spec: SweepSpec
    table: pd.DataFrame
    events: pd.DataFrame
    out: Path | None = None
    files: tuple[str, ...] = ()

    def count(self, status: str) -> int:
        return int((self.table["status"] == status).sum())


def _slap_method(mode: str) -> str:
    """The method whose events count as slaps in ``mode`` (module docstring)."""
    from model.slap_events import REVERSAL_QS, REVERSAL_TRANSIENT

    return {"lumped": "impact", "transient": REVERSAL_TRANSIENT}.get(mode, REVERSAL_QS)


def _slaps(events: pd.DataFrame, method: str) -> pd.DataFrame:
    """The events ``method`` found, alone or merged with others (model.slap_events)."""
    from model.slap_events import found_by

    return events[found_by(events, method)] if len(events) else events


def _result_values(result: Any, cycles: int) -> dict[str, Any]:
    """The row values of a SimulationResult (module docstring)."""
    from slapsig.signal.levels import level_db

    s, tr, ev = result.summary, result.traces, result.events
    p = s["pressure"]
    per = s["per_cycle"]
    method = _slap_method(result.mode)
    slaps = _slaps(ev, method)
    v: dict[str, Any] = {
        "mode": result.mode,
        "cycles": cycles,
        "speed_rpm": float(s["speed_rpm"]),
        "torque_nm": math.nan if s["torque_nm"] is None else float(s["torque_nm"]),
        "imep_net_pa": float(np.mean(p["imep_net_pa"])),
        "peak_pressure_pa": float(np.mean(p["peak_pa"])),
        "side_force_max_ts_n": max(c["side_force_qs_max_ts_n"] for c in per),
        "side_force_max_ats_n": max(c["side_force_qs_max_ats_n"] for c in per),
        "slap_method": method,
        "slaps_ts_per_cycle": int((slaps["side"] == "TS").sum()) / cycles,
        "slaps_ats_per_cycle": int((slaps["side"] == "ATS").sum()) / cycles,
        "events_per_cycle": len(ev) / cycles,
    }
    if result.impacts is not None and len(result.impacts):
        v["impact_velocity_max_m_s"] = float(np.abs(result.impacts["impact_velocity_m_s"]).max())
    if "block_accel_ts_m_s2" in tr:
        acc = tr["block_accel_ts_m_s2"].to_numpy(float)  # the ATS column is its mirror (model.lumped)
        v["block_accel_max_m_s2"] = float(np.abs(acc).max())
        v["block_accel_db"] = level_db(acc, _ACC_REF)
    ac = s.get("acoustics") or {}
    for side in ("ts", "ats"):
        if (ac.get(side) or {}).get("spl_energy_average_db") is not None:
            v[f"spl_{side}_db"] = float(ac[side]["spl_energy_average_db"])
    if ac.get("combined_spl_energy_average_db") is not None:
        v["spl_db"] = float(ac["combined_spl_energy_average_db"])
    return v


def _row(task: CaseTask, status: str, error: str = "", **values: Any) -> dict[str, Any]:
    c = task.case
    row: dict[str, Any] = {"case": c.case, "name": c.name, "status": status, "error": error}
    row.update({k: v for k, v in c.values.items() if k not in ("rpm", "torque")})
    row.update(dict.fromkeys(RESULT_COLUMNS, math.nan))
    row.update(
        mode=task.mode, cycles=task.cycles, speed_rpm=c.rpm, torque_nm=math.nan if c.torque is None else c.torque
    )
    row["slap_method"] = ""
    row.update(values)
    return row


def run_case(task: CaseTask) -> dict[str, Any]:
    """Run one case in a worker: ``{"row": ..., "events": DataFrame}``; a
    failure (bad input, a solver that did not converge) is the row's status."""
    from model.simulation import simulate
    from slapsig.batch.cluster import quiet_in_worker

    quiet_in_worker()
    c = task.case
    try:
        result = simulate(
            task.engine,
            c.rpm,
            torque_nm=c.torque,
            pressure=task.pressure,
            mode=task.mode,
            cycles=task.cycles,
            overrides=c.overrides or None,
            settings=c.settings or None,
        )
        values = _result_values(result, task.cycles)
    except Exception as exc:  # a case's failure is its row; the sweep goes on
        return error_case(task, exc)
    events = result.events.copy()
    events.insert(0, "case", c.case)
    return {"row": _row(task, "ok", **values), "events": events}


def error_case(task: CaseTask, exc: BaseException) -> dict[str, Any]:
    """The result of a case whose run failed with ``exc``."""
    from slapsig.errors import SlapsigError

    text = " ".join(str(exc).split())
    if not isinstance(exc, SlapsigError):
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return {"row": _row(task, "error", text or "failed"), "events": None}


def sweep(
    definition: SweepSpec | str | os.PathLike[str],
    *,
    out: str | os.PathLike[str] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    memory_limit: str | int | None = None,
    overwrite: bool = False,
    **base: Any,
) -> SweepResult:
    """Run a sweep (module docstring).

    Parameters
    ----------
    definition : SweepSpec or path
        A checked definition, or the sweep TOML (:func:`load_sweep`).
    out : path, optional
        Folder to write into (:func:`write_sweep`); None: write nothing.
    scheduler, workers, memory_limit
        Where the cases run (:class:`~slapsig.batch.cluster.ClusterSettings`);
        default the definition's ``[sweep]`` scheduler/workers, else a
        local cluster sized to the machine.
    overwrite : bool
        Write into an ``out`` that slapsig did not write (:mod:`slapsig.output`).
    **base
        With a path: the base under the file (:func:`load_sweep`).

    Returns
    -------
    SweepResult
    """
    from model.slap_events import EVENT_COLUMNS
    from slapsig.batch.cluster import ClusterSettings, client, run_tasks
    from slapsig.output import check_output

    spec = definition if isinstance(definition, SweepSpec) else load_sweep(definition, **base)
    if out is not None:
        check_output(out, overwrite=overwrite)  # before any work
    if scheduler is None and workers is None:
        scheduler, workers = spec.scheduler, spec.workers
    cluster = ClusterSettings(scheduler=scheduler, workers=workers, memory_limit=memory_limit)
    tasks = [CaseTask(c, spec.engine, spec.mode, spec.cycles, spec.pressure) for c in spec.cases]
    with client(cluster) as cl:
        results = run_tasks(cl, run_case, tasks, desc="sweep", on_error=error_case)
    keys = [k for k in spec.swept if k not in ("rpm", "torque")]
    table = pd.DataFrame([r["row"] for r in results], columns=[*_HEAD, *keys, *RESULT_COLUMNS])
    parts = [r["events"] for r in results if r["events"] is not None and len(r["events"])]
    events = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["case", *EVENT_COLUMNS])
    res = SweepResult(spec=spec, table=table, events=events)
    return write_sweep(res, out, overwrite=overwrite) if out is not None else res


def figure_name(key: str) -> str:
    """File name of a swept key's figure: ``sweep_piston_clearance.png``."""
    return "sweep_" + re.sub(r"[^A-Za-z0-9]+", "_", key).strip("_") + ".png"


def write_sweep(result: SweepResult, out: str | os.PathLike[str], *, overwrite: bool = False) -> SweepResult:
    """Write a sweep's tables, figures and summary.json into ``out``
    (atomically: all or nothing, :mod:`slapsig.output`'s protocol); the
    result with ``out`` and ``files``."""
    import dataclasses

    from model.spec import engine_path
    from slapsig.analysis import _versions
    from slapsig.io.raw import sha256_of
    from slapsig.output import atomic_dir, write_json

    spec = result.spec
    inputs = [Path(p) for p in (spec.source, spec.pressure) if p and Path(p).is_file()]
    inputs.append(engine_path(spec.engine).resolve())
    with atomic_dir(out, inputs=tuple(inputs), overwrite=overwrite) as tmp:
        result.table.to_csv(tmp / "sweep.csv", index=False, float_format="%.10g")
        result.events.to_csv(tmp / "events.csv", index=False, float_format="%.10g")
        figures = write_sweep_figures(tmp, result)
        files = ["sweep.csv", "events.csv", *figures, "summary.json"]
        write_json(
            tmp / "summary.json",
            {
                "kind": "slapsig sweep",
                "inputs": [{"file": str(p.resolve()), "sha256": sha256_of(p)} for p in inputs],
                "definition": spec.as_dict(),
                "counts": {s: result.count(s) for s in ("ok", "error")},
                "columns": list(result.table.columns),
                "files": files,
                "versions": _versions(),
            },
        )
    return dataclasses.replace(result, out=Path(out).resolve(), files=tuple(files))


def _groups(table: pd.DataFrame, key: str, others: list[str]) -> list[tuple[str, pd.DataFrame]]:
    """The rows of each combination of the other swept keys, sorted by ``key``."""
    if not others:
        return [("", table.sort_values(key, kind="stable"))]
    out = []
    for vals, grp in table.groupby(others, sort=True, dropna=False):
        vals = vals if isinstance(vals, tuple) else (vals,)
        label = ", ".join(
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in zip(others, vals, strict=True)
        )
        out.append((label, grp.sort_values(key, kind="stable")))
    return out


def write_sweep_figures(folder: Path, result: SweepResult) -> list[str]:
    """One figure per swept key (module docstring); their names."""
    from slapsig.report import figures as F

    t = result.table.rename(columns={"speed_rpm": "rpm", "torque_nm": "torque"})
    t = t[t["status"] == "ok"]
    ev = result.events
    written = []
    for key in result.spec.swept:
        x_all = pd.to_numeric(t[key], errors="coerce") if key in t else pd.Series(dtype=float)
        if t.empty or not np.isfinite(x_all.to_numpy(dtype=float)).any():
            continue  # nothing to draw against a key without numbers
        others = [k for k in result.spec.swept if k != key and k in t]
        groups = _groups(t, key, others)
        many = len(groups) > 6
        fig, axes = F.figure(2, 2, width=11.0, row_height=3.6, sharex=True)
        (a_force, a_slaps), (a_angle, a_level) = axes
        for i, (label, g) in enumerate(groups):
            x = pd.to_numeric(g[key], errors="coerce").to_numpy(dtype=float)
            style = {"color": "0.6", "lw": 0.8} if many else {"color": f"C{i % 10}"}
            tag = "" if many or not label else f" ({label})"
            a_force.plot(x, g["side_force_max_ts_n"] / 1e3, "o-", label=f"TS{tag}", ms=4, **style)
            a_force.plot(x, g["side_force_max_ats_n"] / 1e3, "s--", label=f"ATS{tag}", ms=4, **style)
            a_slaps.plot(x, g["slaps_ts_per_cycle"], "o-", ms=4, **style)
            a_slaps.plot(x, g["slaps_ats_per_cycle"], "s--", ms=4, **style)
            lv = next((c for c in ("spl_db", "block_accel_db") if g[c].notna().any()), "events_per_cycle")
            a_level.plot(x, g[lv], "o-", ms=4, **style)
        method = str(t["slap_method"].iloc[0]) if len(t) else ""
        ok = ev[ev["case"].isin(t["case"])] if len(ev) else ev
        if len(ok):
            sl = _slaps(ok, method)
            xv = dict(zip(t["case"], pd.to_numeric(t[key], errors="coerce"), strict=True))
            for side in ("TS", "ATS"):
                s = sl[sl["side"] == side]
                a_angle.plot(
                    s["case"].map(xv),
                    s["crank_deg"],
                    "o" if side == "TS" else "s",
                    color=F.SIDE_COLOURS[side],
                    ms=4,
                    alpha=0.7,
                    label=f"onto {side}",
                )
        a_force.set_ylabel("peak side force (kN)")
        a_slaps.set_ylabel(f"slaps per cycle ({method}; o TS, s ATS)")
        a_angle.set_ylabel("slap angle in the cycle (deg)")
        a_angle.set_ylim(0.0, 720.0)
        a_angle.set_yticks(np.arange(0.0, 721.0, 180.0))
        has_spl = t["spl_db"].notna().any()
        has_acc = t["block_accel_db"].notna().any()
        a_level.set_ylabel(
            "SPL, both sources (dB re 20 uPa)"
            if has_spl
            else "block acceleration level (dB re 1e-6 m/s^2)"
            if has_acc
            else "predicted events per cycle"
        )
        for ax in (a_angle, a_level):
            ax.set_xlabel(
                f"{key} (SI units)"
                if "." in key
                else {"rpm": "speed (rpm)", "torque": "brake torque (N m)"}.get(key, key)
            )
        for ax in axes.ravel():
            ax.grid(alpha=0.3)
        if not many:
            a_force.legend(fontsize=7)
        if a_angle.get_legend_handles_labels()[0]:
            a_angle.legend(fontsize=7)
        fig.suptitle(f"{result.spec.engine}, {result.spec.mode}: sweep of {key} ({len(t)} cases)")
        written.append(F.save(fig, folder / figure_name(key)).name)
    return written
