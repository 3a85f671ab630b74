"""One entry point to the model: an engine, an operating point and an
optional pressure trace in, a :class:`~model.result.SimulationResult` out.

Pressure used, in order: the ``pressure`` argument (a
:class:`~model.cylinder_pressure.PressureTrace` or a CSV path for
:func:`~model.cylinder_pressure.load_pressure`); else a synthetic trace scaled to
``settings["peak_pressure"]`` or ``settings["imep"]``; else to the net IMEP
that ``torque_nm`` implies (:func:`~model.cylinder_pressure.imep_from_torque`); else
to the spec's ``operating.peak_pressure``; else to the spec's torque.
A trace with several cycles is used cycle by cycle (cycle k of the run uses
trace cycle k modulo its count), so cycle-to-cycle variation carries into
the prediction; a trace with a speed per angle sets the crank speed and
its angular acceleration (seed 003) instead of the constant ``speed_rpm``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from model.cylinder_pressure import PressureTrace, imep, imep_from_torque, load_pressure, synthetic_pressure
from model.errors import ModelInputError
from model.kinematics import angular_acceleration, crank_time, slider_crank
from model.quasistatic import quasi_static
from model.result import MODES, SimulationResult
from model.settings import accepted, check_fields, is_number, is_whole, setting
from model.slap_events import (
    MERGE_TOL_DEG,
    METHODS,
    POWER_WINDOW_DEG,
    REVERSAL_QS,
    add_power,
    find_events,
    found_by,
    merge_events,
)
from model.spec import EngineSpec, Lumped, apply_overrides, load_engine

__all__ = ["simulate", "quasi_static_traces", "acoustic_summary", "SimulationSettings", "SETTINGS"]


def _step_ok(v) -> bool:
    return is_number(v) and v > 0 and abs(720.0 / v - round(720.0 / v)) < 1e-9


def _at_least_zero(v) -> bool:
    return is_number(v) and v >= 0


def _lumped_ok(v) -> bool:
    return v is None or isinstance(v, (Lumped, Mapping))


@dataclass(frozen=True)
class SimulationSettings:
    """Settings of the quasi-static and lumped modes and of the result (the
    transient mode passes the other keys to
    :class:`model.transient.TransientSettings`), checked when made: a bad
    value raises :class:`ModelInputError` naming it and what is accepted."""

    step_deg: float = setting(
        0.25, "an output crank-angle step > 0 deg of the quasi-static and lumped modes that divides 720", _step_ok
    )
    peak_pressure: float | None = setting(
        None, "synthetic pressure: an absolute peak > 0 Pa, or None", lambda v: v is None or (is_number(v) and v > 0)
    )
    imep: float | None = setting(
        None, "synthetic pressure: a net IMEP in Pa, or None", lambda v: v is None or is_number(v)
    )
    cov_imep: float = setting(0.0, "synthetic pressure: a cycle-to-cycle COV of the heat release >= 0", _at_least_zero)
    seed: int | None = setting(
        None,
        "synthetic pressure: a whole number >= 0 seeding the cycle-to-cycle variation, or None",
        lambda v: v is None or is_whole(v, 0),
    )
    lumped: Any = setting(None, "lumped mode: a model.spec.Lumped or a mapping of its fields, or None", _lumped_ok)
    rtol: float = setting(1e-6, "lumped mode: a relative tolerance > 0 of solve_ivp", lambda v: is_number(v) and v > 0)
    max_step: float = setting(2e-5, "lumped mode: a largest solver step > 0 s", lambda v: is_number(v) and v > 0)
    hysteresis_frac: float = setting(
        0.005, "events: a sign-change hysteresis >= 0 (fraction of the peak)", _at_least_zero
    )
    prominence_frac: float = setting(0.1, "events: an extremum prominence >= 0 (fraction of the range)", _at_least_zero)
    merge_tol_deg: float = setting(
        MERGE_TOL_DEG,
        "events: an angle >= 0 deg within which near-duplicates on one side are one event",
        _at_least_zero,
    )
    power_window_deg: float = setting(
        POWER_WINDOW_DEG, "events: a half width >= 0 deg of the window of an event's sound power level", _at_least_zero
    )
    skip_deg: float | None = setting(
        None,
        "transient mode: a start-up >= 0 deg left out of the model's events and acoustic averages, or None "
        "(0 after a run-in, else 20 as seed 004 section 8.1 discounts the first 20 deg)",
        lambda v: v is None or _at_least_zero(v),
    )

    def __post_init__(self) -> None:
        check_fields(self, "simulation")


#: Setting name -> what it accepts (:class:`SimulationSettings`).
SETTINGS = accepted(SimulationSettings)
_SKIP_DEG = 20.0
_PRE_ROLL_DEG = 30.0


def _spec(engine: str | Path | EngineSpec, overrides: Mapping[str, Any] | None) -> EngineSpec:
    if isinstance(engine, EngineSpec):
        return apply_overrides(engine, overrides) if overrides else engine
    return load_engine(engine, overrides)


def _pressure(
    spec: EngineSpec, pressure, speed_rpm: float, torque_nm, settings: SimulationSettings, cycles: int
) -> tuple[PressureTrace, str]:
    if pressure is not None:
        if isinstance(pressure, PressureTrace):
            return pressure, pressure.source or "given PressureTrace"
        if isinstance(pressure, (str, Path)):
            tr = load_pressure(pressure)
            return tr, f"measured: {pressure}"
        raise ModelInputError(f"pressure {type(pressure).__name__}: expected a PressureTrace or a CSV path")
    kw: dict[str, Any] = {"step_deg": 0.25}
    cov = float(settings.cov_imep)
    if cov:
        kw.update(cycles=cycles, cov_imep=cov, seed=settings.seed)
    if settings.peak_pressure is not None:
        tr = synthetic_pressure(spec, speed_rpm, peak_pressure=float(settings.peak_pressure), **kw)
        why = "settings peak_pressure"
    elif settings.imep is not None:
        tr = synthetic_pressure(spec, speed_rpm, imep=float(settings.imep), **kw)
        why = "settings imep"
    elif torque_nm is not None:
        tr = synthetic_pressure(spec, speed_rpm, imep=imep_from_torque(spec, torque_nm, speed_rpm), **kw)
        why = f"net IMEP from {torque_nm:g} N m brake torque + friction MEP"
    elif spec.operating.peak_pressure is not None:
        tr = synthetic_pressure(spec, speed_rpm, peak_pressure=spec.operating.peak_pressure, **kw)
        why = "spec operating.peak_pressure"
    else:
        tq = spec.operating.torque_nm
        tr = synthetic_pressure(spec, speed_rpm, imep=imep_from_torque(spec, tq, speed_rpm), **kw)
        why = f"net IMEP from the spec's {tq:g} N m + friction MEP"
    return tr, f"{tr.source} ({why})"


def quasi_static_traces(
    spec: EngineSpec,
    pressure: PressureTrace,
    speed_rpm: float,
    crank_deg: np.ndarray,
) -> pd.DataFrame:
    """Quasi-static traces on an unwrapped crank-angle grid: time, pressure,
    gas force, side force and tilting moment (``tilt_moment_nm``, used by the
    lumped mode)."""
    th = np.asarray(crank_deg, dtype=float)
    sp = pressure.speed_at(th)
    speed = np.full_like(th, float(speed_rpm)) if sp is None else sp
    alpha = angular_acceleration(th, speed) if sp is not None else 0.0
    t = crank_time(th, speed)
    p = pressure.at(th)
    kin = slider_crank(spec.geometry, th, speed, alpha)
    qs = quasi_static(spec, kin, p)
    return pd.DataFrame(
        {
            "time_s": t,
            "crank_deg": th,
            "cycle": np.floor(th / 720.0).astype(int),
            "pressure_pa": p,
            "gas_force_n": qs.gas_force,
            "side_force_qs_n": qs.side_force,
            "tilt_moment_nm": qs.tilt_moment,
            "speed_rpm": speed,
        }
    )


def _pre_rolled(
    spec: EngineSpec, pressure: PressureTrace, speed_rpm: float, crank_deg: np.ndarray, step: float, t_first: float
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Quasi-static traces on ``crank_deg`` (the first at time ``t_first``)
    and on a pre-roll of ``_PRE_ROLL_DEG`` before them, in steps of ``step``:
    the pre-roll from the end of the previous cycle lets the event methods
    see the reversal at firing TDC of the first cycle."""
    th = np.asarray(crank_deg, dtype=float)
    n_pre = int(math.ceil(_PRE_ROLL_DEG / step))
    th_all = np.concatenate([th[0] + (np.arange(n_pre) - n_pre) * step, th])
    qs_all = quasi_static_traces(spec, pressure, speed_rpm, th_all)
    qs_all["time_s"] = qs_all["time_s"] - qs_all["time_s"].iloc[n_pre] + t_first
    pre = qs_all.iloc[:n_pre].drop(columns=["tilt_moment_nm", "speed_rpm"])
    return qs_all.iloc[n_pre:].reset_index(drop=True), pre


def _split_settings(mode: str, settings: Mapping[str, Any] | None) -> tuple[SimulationSettings, dict[str, Any]]:
    """The simulation's own settings and the rest (the transient mode's,
    checked by model.transient; refused in the other modes)."""
    given = dict(settings or {})
    own = {k: v for k, v in given.items() if k in SETTINGS}
    rest = {k: v for k, v in given.items() if k not in SETTINGS}
    if rest and mode != "transient":
        raise ModelInputError(
            f"unknown setting(s) {', '.join(sorted(rest))} for mode {mode!r}; accepted: {', '.join(SETTINGS)}"
        )
    return SimulationSettings(**own), rest


def simulate(
    engine: str | Path | EngineSpec,
    speed_rpm: float | None = None,
    *,
    torque_nm: float | None = None,
    pressure: PressureTrace | str | Path | None = None,
    mode: str = "quasi-static",
    cycles: int = 3,
    overrides: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> SimulationResult:
    """Run the model at one operating point.

    Parameters
    ----------
    engine : str, Path or EngineSpec
        Bundled name, TOML path or a loaded spec.
    speed_rpm : float, optional
        Crank speed; default the spec's ``operating.speed_rpm``.
    torque_nm : float, optional
        Brake torque; sets the synthetic pressure's IMEP when no pressure is given.
    pressure : PressureTrace or path, optional
        Measured cylinder pressure (see the module docstring).
    mode : "quasi-static" | "lumped" | "transient"
    cycles : int
        Engine cycles to report (3 as in seed 004); the transient mode runs
        in until its motion repeats before them (settings ``run_in``,
        ``periodicity_tol``, ``max_cycles``, ``initial_state``; a previous
        transient SimulationResult as ``initial_state`` continues its run).
    overrides : mapping, optional
        Dotted spec keys, e.g. ``{"piston.clearance": 20e-6}`` (parameter sweeps).
    settings : mapping, optional
        See :data:`SETTINGS`; in transient mode the others go to
        ``model.transient.solve_transient`` (e.g. ``dt``, ``grid``,
        ``cavitation``, ``tol``), whose diagnostics then appear in
        ``summary["transient"]`` and :func:`acoustic_summary` in
        ``summary["acoustics"]``.
    progress : bool
        Progress bar (transient mode).

    Returns
    -------
    SimulationResult

    Raises
    ------
    SpecError, ModelInputError
        Bad spec, overrides, pressure or settings.
    ModelError
        A solver failed (CLI exit 3).
    """
    if mode not in MODES:
        raise ModelInputError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    if isinstance(cycles, bool) or int(cycles) != cycles or cycles < 1:
        raise ModelInputError(f"cycles = {cycles!r}: expected a whole number >= 1")
    cycles = int(cycles)
    given = dict(settings or {})
    ss, tr_kw = _split_settings(mode, given)
    spec = _spec(engine, overrides)
    speed = float(spec.operating.speed_rpm if speed_rpm is None else speed_rpm)
    if not (math.isfinite(speed) and speed > 0):
        raise ModelInputError(f"speed_rpm = {speed_rpm!r}: expected a positive number")
    if torque_nm is not None and not math.isfinite(float(torque_nm)):
        raise ModelInputError(f"torque_nm = {torque_nm!r}: expected a number")
    trace, p_source = _pressure(spec, pressure, speed, torque_nm, ss, cycles)
    if mode == "transient":
        run = _transient_run(spec, speed, trace, cycles, ss, tr_kw, progress)
    else:
        run = _crank_run(spec, speed, trace, cycles, ss, mode)
    events = _events(run, ss)
    summary = _summary(
        spec,
        mode,
        speed,
        torque_nm,
        cycles,
        trace,
        p_source,
        run.traces,
        events,
        run.impacts,
        given,
        overrides,
        run.lumped_info,
    )
    if run.transient_info is not None:
        summary["transient"] = _plain(run.transient_info)
        if {"lw_ts_db", "lw_ats_db"} <= set(run.traces.columns):
            summary["acoustics"] = acoustic_summary(run.traces, run.skip_deg)
    return SimulationResult(
        traces=run.traces, events=events, summary=summary, spec=spec, mode=mode, impacts=run.impacts, pressure=trace
    )


@dataclass
class _Run:
    """A mode's traces before the events: the reported traces, the
    quasi-static pre-roll before them, and what the mode adds."""

    traces: pd.DataFrame
    pre: pd.DataFrame
    skip_deg: float = _SKIP_DEG
    impacts: pd.DataFrame | None = None
    lumped_info: dict[str, Any] = field(default_factory=dict)
    transient_info: dict[str, Any] | None = None


def _transient_run(
    spec: EngineSpec,
    speed: float,
    trace: PressureTrace,
    cycles: int,
    ss: SimulationSettings,
    tr_kw: dict[str, Any],
    progress: bool,
) -> _Run:
    """The transient mode (model.transient), with the quasi-static columns
    beside its own and the start-up to discount."""
    try:
        transient = importlib.import_module("model.transient")
    except ModuleNotFoundError as exc:
        if exc.name != "model.transient":
            raise
        raise ModelInputError(
            "transient mode not available: model.transient is not built in this installation; "
            "use --mode quasi-static or lumped"
        ) from None
    sol = transient.solve_transient(spec, speed, trace, cycles=cycles, progress=progress, **tr_kw)
    info = sol.diagnostics
    per = info.get("periodicity") or {}
    skip_deg = float(_SKIP_DEG if ss.skip_deg is None else ss.skip_deg)
    if ss.skip_deg is None and (per.get("run_in_cycles") or per.get("compared_with_previous_run")):
        skip_deg = 0.0  # the reported cycles follow a run-in: no start-up in them to discount
    traces = pd.DataFrame({k: np.asarray(v) for k, v in sol.traces.items()})
    if "crank_deg" not in traces or "time_s" not in traces:
        raise ModelInputError("model.transient.solve_transient returned no crank_deg/time_s columns")
    th = traces["crank_deg"].to_numpy(float)
    step = float(np.median(np.diff(th))) if th.size > 1 else 0.25
    qs, pre = _pre_rolled(spec, trace, speed, th, step, float(traces["time_s"].iloc[0]))
    traces["cycle"] = qs["cycle"].to_numpy()
    for col in ("pressure_pa", "gas_force_n", "side_force_qs_n"):
        if col not in traces.columns:
            traces[col] = qs[col].to_numpy()
    return _Run(traces=traces, pre=pre, skip_deg=skip_deg, transient_info=info)


def _crank_run(
    spec: EngineSpec, speed: float, trace: PressureTrace, cycles: int, ss: SimulationSettings, mode: str
) -> _Run:
    """The quasi-static mode on the ``step_deg`` grid, and the lumped model on it."""
    step = float(ss.step_deg)
    n_per = 720.0 / step
    qs, pre = _pre_rolled(spec, trace, speed, np.arange(int(round(n_per)) * cycles) * step, step, 0.0)
    run = _Run(traces=qs.drop(columns=["tilt_moment_nm", "speed_rpm"]), pre=pre)
    if mode == "lumped":
        from model.lumped import run_lumped

        lres = run_lumped(
            spec,
            qs["time_s"].to_numpy(),
            qs["crank_deg"].to_numpy(),
            qs["side_force_qs_n"].to_numpy(),
            qs["tilt_moment_nm"].to_numpy(),
            lumped=ss.lumped,
            rtol=float(ss.rtol),
            max_step=float(ss.max_step),
        )
        for k, v in lres.traces.items():
            run.traces[k] = v
        run.impacts = lres.impacts
        run.lumped_info = lres.info
    return run


def _events(run: _Run, ss: SimulationSettings) -> pd.DataFrame:
    """Predicted events of a run (model.slap_events): every method on the
    pre-roll and the traces, those before the traces dropped, and in
    transient mode those of its own traces in the start-up; then merged
    and given their power."""
    traces = run.traces
    t_first = float(traces["time_s"].iloc[0])
    all_traces = pd.concat([run.pre, traces], ignore_index=True)
    events = find_events(
        all_traces,
        impacts=run.impacts,
        hysteresis_frac=float(ss.hysteresis_frac),
        prominence_frac=float(ss.prominence_frac),
    )
    events = events[events["time_s"] >= t_first - 1e-12].reset_index(drop=True)
    if run.transient_info is not None and len(events):
        # a transient run reported from its initial state (no run-in): its own traces' events during the
        # start-up are artefacts of that start (the quasi-static ones are not)
        th0 = float(traces["crank_deg"].iloc[0])
        start_up = (events["crank_deg_unwrapped"] < th0 + run.skip_deg) & (events["channel"] != "side_force_qs_n")
        events = events[~start_up].reset_index(drop=True)
    events = merge_events(events, float(ss.merge_tol_deg))
    return add_power(events, all_traces, float(ss.power_window_deg))


def _setting_text(value: Any) -> Any:
    """A setting as plain data for the summary: numbers, text and lists of
    numbers as they are; a previous run (initial_state) by what it is."""
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    if hasattr(value, "traces") or isinstance(value, pd.DataFrame):
        tr = value.traces if hasattr(value, "traces") else value
        n = len(tr["crank_deg"]) if "crank_deg" in tr else 0
        return f"previous run ({type(value).__name__}, {n} samples)"
    if isinstance(value, (tuple, list)) and all(isinstance(v, (int, float)) for v in value):
        return list(value)
    return repr(value)


def _plain(value: Any) -> Any:
    """JSON-ready copy of diagnostics (numpy scalars, tuples)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    return value


def acoustic_summary(traces: pd.DataFrame, skip_deg: float = _SKIP_DEG) -> dict[str, Any]:
    """Sound levels of a transient run (seed 004 eqs 8-17), after the first
    ``skip_deg`` of crank angle.

    Per side: the largest sound power level, the mean impact power ``P_v``
    (eq 10) and radiated power ``P_a`` (eq 8) over the time samples, their
    ratio (the run's attenuation), and the energy-average SPL at the
    microphone (eq 16); ``combined``: the energy average of both sides'
    sources at one microphone (eq 17).  Unfiltered; the band-passed level
    of the predicted signal is added by ``slapsig simulate``.
    """
    from model.acoustics import mean_square_pressure, sound_power, spl_from_mean_square

    def level(mean_square: float) -> float | None:
        db = float(spl_from_mean_square(mean_square))
        return db if math.isfinite(db) else None

    th = traces["crank_deg"].to_numpy(float)
    keep = th >= th[0] + skip_deg
    out: dict[str, Any] = {"skip_deg": float(skip_deg), "samples": int(keep.sum())}
    if not keep.any():  # a run shorter than its start-up
        return out
    ms_total = np.zeros(int(keep.sum()))
    for key in ("ts", "ats"):
        lw = traces[f"lw_{key}_db"].to_numpy(float)[keep]
        p_a = sound_power(lw)
        p_v = traces[f"impact_power_{key}_w"].to_numpy(float)[keep]
        ms = mean_square_pressure(traces[f"spl_{key}_db"].to_numpy(float)[keep])
        ms_total += ms
        out[key] = {
            "lw_max_db": float(np.nanmax(lw)) if np.isfinite(lw).any() else None,
            "impact_power_mean_w": float(p_v.mean()),
            "acoustic_power_mean_w": float(p_a.mean()),
            "attenuation_mean": float(p_a.mean() / p_v.mean()) if p_v.mean() > 0 else None,
            "spl_energy_average_db": level(ms.mean()),
        }
    out["combined_spl_energy_average_db"] = level(ms_total.mean())
    return out


def _mean_speed(traces: pd.DataFrame, speed: float) -> float:
    if len(traces) < 2:
        return speed
    th, t = traces["crank_deg"].to_numpy(float), traces["time_s"].to_numpy(float)
    return float((th[-1] - th[0]) / (t[-1] - t[0]) / 6.0)


def _summary(
    spec, mode, speed, torque_nm, cycles, trace, p_source, traces, events, impacts, settings, overrides, lumped_info
) -> dict[str, Any]:
    g = spec.geometry
    imeps = np.atleast_1d(imep(trace.crank_deg, trace.pressure, g, "net"))
    per_cycle = []
    for k in range(cycles):
        rows = traces[traces["cycle"] == k]
        ev = events[events["cycle"] == k]
        d: dict[str, Any] = {
            "cycle": k,
            "side_force_qs_max_ts_n": max(0.0, float(rows["side_force_qs_n"].max())) if len(rows) else None,
            "side_force_qs_max_ats_n": max(0.0, float(-rows["side_force_qs_n"].min())) if len(rows) else None,
            "events": {m: int((ev["method"] == m).sum()) for m in sorted(set(events["method"]))},
            "force_reversals_qs": int(found_by(ev, REVERSAL_QS).sum()),
        }
        if impacts is not None:
            imp = impacts[impacts["cycle"] == k]
            d["impacts_ts"] = int((imp["side"] == "TS").sum())
            d["impacts_ats"] = int((imp["side"] == "ATS").sum())
            prim = imp[imp["primary"].astype(bool)] if "primary" in imp else imp
            d["slaps_ts"] = int((prim["side"] == "TS").sum())
            d["slaps_ats"] = int((prim["side"] == "ATS").sum())
        per_cycle.append(d)
    plain_settings = {k: _setting_text(v) for k, v in settings.items()}
    out: dict[str, Any] = {
        "engine": spec.name,
        "engine_source": spec.source,
        "mode": mode,
        "speed_rpm": speed,
        "mean_speed_rpm": _mean_speed(traces, speed),
        "torque_nm": torque_nm,
        "cycles": cycles,
        "pressure": {
            "source": p_source,
            "cycles_in_trace": trace.n_cycles,
            "peak_pa": [float(v) for v in trace.pressure.max(axis=1)],
            "peak_deg": [float(trace.crank_deg[i]) for i in trace.pressure.argmax(axis=1)],
            "imep_net_pa": [float(v) for v in imeps],
            "has_speed_trace": trace.speed_rpm is not None,
        },
        "overrides": {
            str(k): (v if isinstance(v, (int, float, str)) else repr(v)) for k, v in (overrides or {}).items()
        },
        "settings": plain_settings,
        "sign_convention": "lateral quantities positive towards the thrust side (TS); see model.spec",
        "events_by_method": {m: int((events["method"] == m).sum()) for m in sorted(set(events["method"]))},
        "events_found_by_method": {m: int(found_by(events, m).sum()) for m in METHODS if found_by(events, m).any()},
        "per_cycle": per_cycle,
        "columns": list(traces.columns),
    }
    if lumped_info:
        out["lumped"] = lumped_info
    return out
