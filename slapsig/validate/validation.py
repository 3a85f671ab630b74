"""Validation of the model against a recording: ``slapsig.validate(...)``.

:func:`validate` runs the whole comparison and returns a
:class:`ValidationResult`; with ``out`` it also writes the outputs
(:func:`write_validation`), atomically:

1. the analysis of the recording (:func:`slapsig.analysis.analyse`):
   crank angle, detected events, levels;
2. the model driven by the recording (:mod:`~slapsig.validate.model_input`:
   its measured pressure, pegged, and encoder speed;
   :mod:`~slapsig.validate.prediction`: the ensemble-average cycle through the
   chosen model, every cycle through the quasi-static one, predicted events
   on the recording's cycles);
3. the event match: detected slaps (label ``slap``, complete cycles)
   against predicted events, one-to-one within the tolerance and
   side-aware (:func:`~slapsig.validate.match.match_events`), with recall per
   predicted event class and the chance level;
4. signals: the model's impact forces through the structure's response to a
   predicted acceleration at each accelerometer
   (:mod:`~slapsig.validate.structure`), compared in level and band power
   against crank angle (:mod:`~slapsig.validate.signals`);
5. sound: measured against predicted band-passed SPL at each microphone
   and the gap of the paper's equations (:mod:`~slapsig.validate.sound`);
6. the verdict (:mod:`~slapsig.validate.verdict`).

Everything runs under one progress bar.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from slapsig.errors import SignalError
from slapsig.log import collect_warnings, logger, processing_note
from slapsig.validate.result import SIDES, TABLES, ValidateSettings, ValidationResult

if TYPE_CHECKING:
    from slapsig.analysis import Analysis
    from slapsig.validate.match import MatchResult
    from slapsig.validate.prediction import Prediction
    from slapsig.validate.signals import SideSignals
    from slapsig.validate.sound import SoundComparison
    from slapsig.validate.structure import StructureResponse

__all__ = ["validate", "write_validation", "explained", "ValidateSettings", "ValidationResult", "TABLES", "SIDES"]


# --------------------------------------------------------------------------- steps
def _structure_files(settings: ValidateSettings) -> dict[str, StructureResponse]:
    """The structural responses read from files, per side (before any work: a bad file fails at once)."""
    from slapsig.validate.structure import load_structure

    st = settings.structure
    if st is None:
        return {}
    if isinstance(st, Mapping):
        unknown = sorted(set(st) - set(SIDES))
        if unknown:
            raise SignalError(f"structure for side(s) {', '.join(unknown)}: expected TS and/or ATS")
        files = {s: load_structure(st[s], kind=settings.structure_kind) for s in SIDES if s in st}
    else:
        one = load_structure(st, kind=settings.structure_kind)
        files = {s: one for s in SIDES}
    _check_coverage(files, settings.band)
    return files


def _structures(files: dict[str, StructureResponse], spec: Any) -> dict[str, StructureResponse]:
    """Per side: the file's response, else the engine spec's block."""
    from slapsig.validate.structure import engine_structure

    if all(s in files for s in SIDES):
        return dict(files)
    default = engine_structure(spec)
    return {s: files.get(s, default) for s in SIDES}


def _check_coverage(structure: dict[str, StructureResponse], band: tuple[float, float]) -> None:
    for side, r in structure.items():
        lo, hi = r.range_hz
        if lo > band[0] or hi < band[1]:
            raise SignalError(
                f"structure {r.source} ({side}) covers {lo:g}-{hi:g} Hz, which does not span the analysis band "
                f"{band[0]:g}-{band[1]:g} Hz; give an FRF measured over the band, or a mobility fit"
            )


def _detected(a: Analysis, cycles: np.ndarray) -> pd.DataFrame:
    """Detected events of the complete cycles, every label (valve-coincident ones too: a slap can
    coincide with a valve event; unmatched, they are the valve train's, see :func:`explained`)."""
    from slapsig.events.schema import to_events_table

    det = to_events_table(a.events.events, "detected")
    return det[det["cycle"].isin(cycles)].reset_index(drop=True)


def explained(detected: pd.DataFrame, matched: np.ndarray) -> dict[str, Any]:
    """The share of detected slaps the model explains: matched events over the
    events that count, those labelled ``slap`` and the valve-coincident ones
    that a predicted event matched (a valve-coincident detection no
    prediction matched is the valve train's, not a miss of the model)."""
    slap = (detected["label"] == "slap").to_numpy()
    counted = slap | matched
    n = int(counted.sum())
    return {
        "counted": n,
        "matched": int(matched.sum()),
        "unmatched_slaps": int((slap & ~matched).sum()),
        "valve_coincident_matched": int((~slap & matched).sum()),
        "valve_coincident_left_to_valves": int((~slap & ~matched).sum()),
        "explained": float(matched.sum() / n) if n else None,
    }


def _match(
    detected: pd.DataFrame, predicted: pd.DataFrame, pred: Prediction, settings: ValidateSettings
) -> tuple[MatchResult, pd.DataFrame, dict[str, float]]:
    from slapsig.validate.match import chance_coverage, class_recall, match_events

    res = match_events(detected, predicted, tolerance_deg=settings.tolerance_deg, by_side=True)
    per = class_recall(res, predicted)
    classes = pred.classes.merge(
        per[["event_class", "n_cycles", "matched", "fraction_detected", "error_deg_median"]],
        on="event_class",
        how="left",
    )
    classes["n_cycles"] = classes["n_cycles"].fillna(0).astype(int)
    classes["matched"] = classes["matched"].fillna(0).astype(int)
    classes["fraction_detected"] = classes["fraction_detected"].fillna(0.0)
    chance = chance_coverage(predicted, settings.tolerance_deg, by_side=True)
    # the chance precision of the detected slaps: each side's coverage, weighted by the slaps of that side
    n = {s: int((detected["side"] == s).sum()) for s in SIDES}
    tot = sum(n.values())
    chance["pooled"] = sum(n[s] * chance[s] for s in SIDES) / tot if tot else chance["all"]
    return res, classes, chance


def _signals(
    a: Analysis, pred: Prediction, structure: dict[str, StructureResponse], band: tuple[float, float], bar: Any
) -> dict[str, SideSignals]:
    from slapsig.validate.signals import compare_side
    from slapsig.validate.structure import predicted_acceleration, side_force

    traces = pred.reference_traces()
    out: dict[str, SideSignals] = {}
    for ch in a.recording:
        if ch.role != "acceleration" or ch.side not in SIDES:
            continue
        force, col = side_force(traces, ch.side)
        acc = predicted_acceleration(traces["crank_deg"].to_numpy(float), force, ch, a.crank, structure[ch.side])
        out[ch.name] = compare_side(
            ch, acc, a.crank, pred.cycles, band, force_column=col, structure=structure[ch.side].provenance
        )
        bar()
    return out


def _sound(a: Analysis, pred: Prediction, settings: ValidateSettings) -> dict[str, SoundComparison]:
    from slapsig.validate.sound import compare_sound, predicted_spl_history

    spec = a.spec
    if spec is None:
        raise SignalError(f"{a.path}: no engine spec for the sound levels")
    traces = pred.reference_traces()
    hist = None
    if "predicted_signal_ts" in traces.columns:
        fs = float(pred.reference.summary["transient"]["output_sample_rate_hz"])
        hist = predicted_spl_history(traces, fs, settings.band)
    out = {}
    for name, lv in a.levels.items():
        if lv.get("role") != "sound_pressure":
            continue
        out[name] = compare_sound(
            name,
            lv.get("side") or "",
            a.levels_table,
            lv["filtered_energy_average_db"],
            pred.cycles,
            hist,
            reference_distance_m=spec.structure.microphone_distance,
            delay_s=a.events.acoustic_delays.get(name),
            sound_speed=spec.structure.air_sound_speed,
            calibration=settings.spl_calibration,
        )
    return out


def _sound_sentence(sound: dict[str, SoundComparison], mode: str) -> str | None:
    if not sound:
        return None
    parts = []
    for s in sound.values():
        if s.predicted_db is None:
            return (
                f"Sound: the {mode} model predicts no sound; the measured band-passed level is {s.measured_db:.1f} dB."
            )
        parts.append(f"{s.microphone} measured {s.measured_db:.1f} dB, predicted {s.predicted_db:.1f} dB")
    return (
        "Sound (band-passed SPL, uncalibrated): " + "; ".join(parts) + ". The model's levels lie far below "
        "seed 004's 104 dB because of the paper's own equations (see Sound levels)."
    )


def _warn_spread(pred: Prediction, settings: ValidateSettings) -> None:
    import warnings

    from slapsig.errors import ValidationWarning

    sp = pred.qs_spread
    if settings.mode != "quasi-static" and len(sp) and float(sp["max_shift_deg"].max()) > settings.tolerance_deg:
        worst = sp.loc[sp["max_shift_deg"].idxmax()]
        warnings.warn(
            f"the quasi-static {worst['side']} reversal at {worst['crank_deg']:.0f} deg moves by up to "
            f"{worst['max_shift_deg']:.1f} deg from cycle to cycle, more than the {settings.tolerance_deg:g} deg "
            f"tolerance: the {settings.mode} run on the average cycle stands less well for every cycle; "
            "--mode quasi-static follows each",
            ValidationWarning,
            stacklevel=3,
        )


def _lags(signals: dict[str, SideSignals]) -> dict[str, float]:
    return {s.side: s.lag_deg for s in signals.values()}


# --------------------------------------------------------------------------- entry point
def validate(
    path: str | os.PathLike[str] | None = None,
    channels: str | os.PathLike[str] | None = None,
    *,
    settings: ValidateSettings | None = None,
    out: str | os.PathLike[str] | None = None,
    overwrite: bool | None = None,
    **kw: Any,
) -> ValidationResult:
    """Validate the bundled model against a recording (module docstring).

    Parameters
    ----------
    path : path, optional
        The recording; default the bundled SYNTHETIC demo (with its map).
    channels : path, optional
        Channel map (TOML).
    settings : ValidateSettings, optional
        Or its fields as keywords (``engine=``, ``mode=``, ``tolerance_deg=``,
        ``structure=``, ``peg=``, ``spl_calibration=``, ...).
    out : path, optional
        Also write the outputs there (:func:`write_validation`), atomically.
    overwrite : bool, optional
        Write into an existing folder slapsig did not write (:mod:`slapsig.output`).

    Returns
    -------
    ValidationResult

    Raises
    ------
    SlapsigError
        Bad input (CLI exit 2); ModelError when the model fails (exit 3).
    """
    from slapsig.analysis import analyse
    from slapsig.datasets import recording_or_demo
    from slapsig.progress import StepBar

    if settings is None:
        settings = ValidateSettings(**kw)
    elif kw:
        settings = dataclasses.replace(settings, **kw)
    path, channels = recording_or_demo(
        None if path is None else os.fspath(path), None if channels is None else os.fspath(channels)
    )
    steps_after = 5 + 2 + (_WRITE_STEPS if out is not None else 0)  # input, model, match, sound, verdict; 2 sides
    holder: dict[str, Any] = {}

    def one_bar(total: int, desc: str) -> _SharedBar:
        holder["bar"] = _SharedBar(StepBar(total + steps_after, "validate"))
        return holder["bar"]

    if out is not None:  # a folder that may not be written is refused before any work
        from slapsig.output import check_output

        check_output(out, overwrite=bool(overwrite), inputs=[f for f in (path, channels) if f])
    files = _structure_files(settings)
    with collect_warnings() as caught:
        a = analyse(path, channels, engine=settings.engine, band=settings.band, step_bar=one_bar)
    bar = holder["bar"]
    try:
        result = _compare(a, settings, files, bar, caught)
        if out is not None:
            write_validation(result, out, on_step=bar, overwrite=overwrite)
    finally:
        bar.finish()
    return result


_WRITE_STEPS = 3  # figures, tables, page


class _SharedBar:
    """The one progress bar of a validation: handed to :func:`analyse`, which
    closes its part (a no-op here), then advanced by the comparison's steps."""

    def __init__(self, bar: Any) -> None:
        self._bar = bar

    def __call__(self) -> None:
        self._bar()

    def close(self) -> None:  # analyse's end: the bar goes on
        pass

    def finish(self) -> None:
        self._bar.close()


def _compare(
    a: Analysis,
    settings: ValidateSettings,
    files: dict[str, StructureResponse],
    bar: Any,
    caught: list,
) -> ValidationResult:
    from slapsig.validate.model_input import model_input
    from slapsig.validate.prediction import predict
    from slapsig.validate.sound import level_gap
    from slapsig.validate.verdict import make_verdict

    if a.spec is None:
        raise SignalError(
            f"{a.path}: no engine to run the model for; name one with --engine (a bundled name or an engine TOML) "
            "or as engine in the channel map's [recording]"
        )
    structure = _structures(files, a.spec)
    history = list(a.history)
    with collect_warnings() as more:
        inp = model_input(a.recording, a.crank, a.spec, a.engine or a.spec.name, peg=settings.peg)
        bar()
        logger.info("model: %s on the ensemble-average of %d cycles", settings.mode, inp.cycles.size)
        pred = predict(
            inp,
            a.crank,
            mode=settings.mode,
            torque_nm=a.recording.meta.torque_nm,
            transient=dict(settings.transient),
            merge_tol_deg=settings.merge_tol_deg,
        )
        history.append(processing_note("predict", mode=settings.mode, **pred.settings))
        _warn_spread(pred, settings)
        bar()
        detected = _detected(a, pred.cycles)
        res, classes, chance = _match(detected, pred.events, pred, settings)
        history.append(processing_note("match_events", tolerance_deg=settings.tolerance_deg, by_side=True))
        bar()
        signals = _signals(a, pred, structure, settings.band, bar)
        for _ in range(2 - len(signals)):
            bar()
        sound = _sound(a, pred, settings)
        bar()
        at_ref = [x.model_db_at_reference for x in sound.values() if x.model_db_at_reference is not None]
        gap = level_gap(a.spec, at_ref[0] if at_ref else None)
        expl = explained(detected, res.matched_a)
        verdict = make_verdict(
            res.metrics,
            expl,
            classes,
            chance["pooled"],
            _lags(signals),
            detected=detected,
            matched_detected=res.matched_a,
            n_cycles=int(pred.cycles.size),
            tolerance_deg=settings.tolerance_deg,
            sound=_sound_sentence(sound, settings.mode),
        )
        bar()
    warn = list(a.warnings) + [str(w) for w in caught] + [str(w) for w in more] + list(inp.notes)
    warn = list(dict.fromkeys(warn))
    return ValidationResult(
        analysis=a,
        model_input=inp,
        prediction=pred,
        detected=detected,
        predicted=pred.events,
        match=res,
        classes=classes,
        chance=chance,
        explained=expl,
        structure=structure,
        signals=signals,
        sound=sound,
        gap=gap,
        verdict=verdict,
        settings=settings,
        warnings=tuple(warn),
        history=tuple(history),
    )


def write_validation(
    result: ValidationResult, out: str | os.PathLike[str], *, on_step: Any = None, overwrite: bool | None = None
) -> dict[str, Any]:
    """Write ``index.html``, ``summary.json``, the CSV tables (:data:`TABLES`)
    and the figures of a validation into ``out``, atomically; returns the
    summary with the files written.  ``out`` follows :mod:`slapsig.output`'s
    protocol (an earlier run's files are replaced, nothing else; a folder
    slapsig did not write is refused unless ``overwrite``)."""
    from slapsig.output import atomic_dir, write_json
    from slapsig.report.validation import write_figures, write_page
    from slapsig.validate.result import write_tables

    step = on_step or (lambda: None)
    summary = result.summary()
    a = result.analysis
    inputs = [a.path] + ([a.channels] if a.channels is not None else [])
    inputs += sorted({r.source for r in result.structure.values() if r.sha256 is not None})
    with atomic_dir(out, inputs=tuple(inputs), overwrite=overwrite) as tmp:
        summary["tables"] = write_tables(result, Path(tmp))
        step()
        summary["figures"] = write_figures(result, Path(tmp))
        step()
        summary["report"] = "index.html"
        write_json(Path(tmp) / "summary.json", summary)
        write_page(result, summary, Path(tmp))
        step()
    return summary
