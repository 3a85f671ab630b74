"""The result of a validation and its plain-data forms: :class:`ValidateSettings`,
:class:`ValidationResult`, ``summary.json`` (:meth:`ValidationResult.summary`)
and the CSV tables (:func:`write_tables`), deterministic byte for byte for
the same inputs (no wall times, no dates; numbers formatted with a fixed
format; rows in a fixed order).

Tables (the README's column dictionary; :data:`COLUMNS` lists each one's
columns with unit and meaning):

``events.csv``      detected (every label) and predicted events of the
                    complete cycles, one events schema
``matches.csv``     one row per matched pair (detected, predicted)
``classes.csv``     per predicted event class: its angle and the fraction of
                    cycles in which it was detected
``cycles.csv``      per complete cycle: speed, pressure, IMEP, events, matches
``band_power.csv``  ensemble band power against the angle in the cycle,
                    measured and predicted, per accelerometer
``spl.csv``         ensemble band-passed SPL against the angle in the cycle,
                    measured and predicted, per microphone
``model_traces.csv`` the model's reference cycle: forces, eccentricities,
                    film thickness, impact power, pressure, speed
"""

from __future__ import annotations

import dataclasses
import math
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from model.slap_events import MERGE_TOL_DEG
from slapsig.errors import SignalError
from slapsig.validate.match import DEFAULT_TOLERANCE_DEG

if TYPE_CHECKING:
    from slapsig.analysis import Analysis
    from slapsig.validate.match import MatchResult
    from slapsig.validate.model_input import ModelInput
    from slapsig.validate.prediction import Prediction
    from slapsig.validate.signals import SideSignals
    from slapsig.validate.sound import LevelGap, SoundComparison
    from slapsig.validate.structure import StructureResponse
    from slapsig.validate.verdict import Verdict

__all__ = [
    "ValidateSettings",
    "ValidationResult",
    "write_tables",
    "COLUMNS",
    "FLOAT_FORMAT",
    "TRACE_COLUMNS",
    "TABLES",
    "SIDES",
]

SIDES = ("TS", "ATS")

#: The tables :func:`write_validation` writes (README: column dictionary).
TABLES = ("events.csv", "matches.csv", "classes.csv", "cycles.csv", "band_power.csv", "spl.csv", "model_traces.csv")


@dataclass(frozen=True)
class ValidateSettings:
    """Settings of :func:`validate`.

    Attributes
    ----------
    engine : str or None
        Bundled engine name or engine TOML; default the channel map's.
    mode : str
        Model of the reference cycle: ``transient`` (default), ``lumped`` or
        ``quasi-static`` (:data:`slapsig.validate.prediction.MODES`).
    tolerance_deg : float
        Matching tolerance, deg CA (:data:`slapsig.validate.match.DEFAULT_TOLERANCE_DEG`).
    band : (float, float)
        Band in Hz (seed 004 section 7).
    structure : str, mapping or None
        Structural response file for both sides, or ``{"TS": file, "ATS": file}``;
        None: the engine spec's block (:mod:`slapsig.validate.structure`).
    structure_kind : str or None
        Kind of a text FRF (``accelerance``, ``mobility``, ``receptance``).
    peg : str or None
        Peg unpegged pressure (``intake`` or ``polytropic``); None refuses it.
    spl_calibration : str, float or None
        None (default, uncalibrated), ``"measured"`` or an offset in dB
        added to the predicted SPL, labelled CALIBRATED.
    transient : mapping
        Transient settings replacing :data:`slapsig.validate.prediction.TRANSIENT_SETTINGS`.
    merge_tol_deg : float
        Predicted events of one side closer than this are one event, deg.
    """

    engine: str | None = None
    mode: str = "transient"
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG
    band: tuple[float, float] = (450.0, 3500.0)
    structure: str | Mapping[str, str] | None = None
    structure_kind: str | None = None
    peg: str | None = None
    spl_calibration: str | float | None = None
    transient: Mapping[str, Any] = field(default_factory=dict)
    merge_tol_deg: float = MERGE_TOL_DEG

    def __post_init__(self) -> None:
        from slapsig.validate.match import MatchSettings
        from slapsig.validate.model_input import PEG_METHODS
        from slapsig.validate.prediction import MODES

        if self.mode not in MODES:
            raise SignalError(f"mode {self.mode!r}: expected one of {', '.join(MODES)}")
        MatchSettings(self.tolerance_deg)  # checks it
        if self.peg is not None and self.peg not in PEG_METHODS:
            raise SignalError(f"peg {self.peg!r}: expected one of {', '.join(PEG_METHODS)} (or none)")
        lo, hi = self.band
        if not (0 < lo < hi):
            raise SignalError(f"band {lo!r}-{hi!r} Hz: expected 0 < low < high")
        if not (math.isfinite(self.merge_tol_deg) and 0 <= self.merge_tol_deg < self.tolerance_deg * 10):
            raise SignalError(f"merge_tol_deg {self.merge_tol_deg!r}: expected a small angle >= 0 deg")

    def summary(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["band"] = list(self.band)
        d["transient"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dict(self.transient).items()}
        if isinstance(self.structure, Mapping):
            d["structure"] = dict(self.structure)
        return d


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """Everything :func:`validate` compared (module docstring).

    Attributes
    ----------
    analysis : Analysis
    model_input : ModelInput
    prediction : Prediction
    detected : DataFrame
        Detected events of the complete cycles in the events schema, every
        label (the match's first table).
    predicted : DataFrame
        Predicted events (the match's second table).
    match : MatchResult
        Side-aware, one-to-one within the tolerance.
    classes : DataFrame
        Per predicted event class: the reference cycle's event and the fraction of cycles it was detected in.
    chance : dict
        Chance coverage of the predicted events (all, TS, ATS) and ``pooled``.
    explained : dict
        The share of detected slaps the model explains (:func:`explained`).
    structure : dict of str to StructureResponse
        Per side.
    signals : dict of str to SideSignals
        Per accelerometer channel.
    sound : dict of str to SoundComparison
        Per microphone.
    gap : LevelGap
    verdict : Verdict
    settings : ValidateSettings
    warnings, history : tuple of str
    """

    analysis: Analysis
    model_input: ModelInput
    prediction: Prediction
    detected: pd.DataFrame
    predicted: pd.DataFrame
    match: MatchResult
    classes: pd.DataFrame
    chance: dict[str, float]
    explained: dict[str, Any]
    structure: dict[str, StructureResponse]
    signals: dict[str, SideSignals]
    sound: dict[str, SoundComparison]
    gap: LevelGap
    verdict: Verdict
    settings: ValidateSettings
    warnings: tuple[str, ...] = ()
    history: tuple[str, ...] = ()

    @property
    def cycles(self) -> np.ndarray:
        """The complete cycles compared."""
        return self.prediction.cycles

    @property
    def title(self) -> str:
        return self.analysis.title

    def events_table(self) -> pd.DataFrame:
        """Detected (every label) and predicted events of the complete cycles in
        one table, sorted by crank angle: the events schema plus ``methods``,
        ``event_class`` and ``matched`` (whether the event is in a pair).  The
        detected rows keep the order of :attr:`detected` and the predicted
        those of :attr:`predicted` (the pairs' ``index_a`` / ``index_b``)."""
        from slapsig.events.schema import SCHEMA_COLUMNS

        det = self.detected.copy()
        det["matched"] = self.match.matched_a
        pred = self.predicted.copy()
        pred["matched"] = self.match.matched_b
        cols = [*SCHEMA_COLUMNS, "methods", "event_class", "matched"]
        for t in (det, pred):
            for c in ("methods", "event_class"):
                if c not in t.columns:
                    t[c] = ""
        det["_order"], pred["_order"] = np.arange(len(det)), np.arange(len(pred))
        both = pd.concat([det[[*cols, "_order"]], pred[[*cols, "_order"]]], ignore_index=True)
        both = both.sort_values(["source", "_order"], kind="stable")
        both = both.sort_values("crank_deg_unwrapped", kind="stable")
        return both.drop(columns="_order").reset_index(drop=True)

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` (without the list of files written)."""
        return _summary(self)


#: Number format of every CSV (10 significant digits: byte-stable, far below any physical precision).
FLOAT_FORMAT = "%.10g"

#: The model traces written to ``model_traces.csv`` where the mode computes them.
TRACE_COLUMNS = (
    "crank_deg",
    "time_s",
    "pressure_pa",
    "speed_rpm",
    "gas_force_n",
    "side_force_qs_n",
    "side_force_n",
    "e_t_m",
    "e_b_m",
    "tilt_rad",
    "h_min_ts_m",
    "h_min_ats_m",
    "f_hyd_ts_n",
    "f_hyd_ats_n",
    "contact_force_ts_n",
    "contact_force_ats_n",
    "impact_power_ts_w",
    "impact_power_ats_w",
    "lw_ts_db",
    "lw_ats_db",
    "spl_ts_db",
    "spl_ats_db",
)

#: Column dictionary: table -> [(column, unit, meaning)]; ``<ch>``/``<mic>`` stand for channel names.
COLUMNS: dict[str, list[tuple[str, str, str]]] = {
    "events.csv": [
        ("cycle", "-", "engine cycle, floor(unwrapped crank angle / 720); only complete cycles"),
        ("time_s", "s", "onset in the recording's time (predicted: placed on the cycle by its crank angle)"),
        ("crank_deg", "deg", "onset angle within the cycle, [0, 720), 0 = firing TDC"),
        ("channel", "-", "detected: channel; predicted: the model trace of the primary method"),
        ("side", "-", "TS or ATS (empty: not attributed)"),
        ("peak_freq_hz", "Hz", "detected: frequency of the CWT power maximum; predicted: empty"),
        ("power_db", "dB", "peak power; reference in power_ref"),
        ("snr_db", "dB", "detected: peak over the channel's noise; predicted: empty"),
        (
            "duration_ms",
            "ms",
            "detected: as analyse's events.csv (onset until the band-passed envelope is 20 dB below its maximum); "
            "predicted: contact duration (lumped) or empty",
        ),
        ("label", "-", "slap, valve-coincident, ..."),
        ("source", "-", "detected or predicted"),
        ("method", "-", "detected: `class` or `free` (as analyse's events.csv); predicted: the model's primary method"),
        ("power_ref", "-", "what power_db is relative to"),
        ("crank_deg_unwrapped", "deg", "720 cycle + crank_deg"),
        ("methods", "-", "predicted: every method that found the event ('; '-joined)"),
        ("event_class", "-", "predicted: the event of the model's reference cycle it repeats (P1, P2, ...)"),
        ("matched", "-", "True when the event is in a matched pair (detected against predicted events)"),
    ],
    "matches.csv": [
        ("index_a", "-", "position of the detected event among the detected rows of events.csv, in their order"),
        ("index_b", "-", "position of the predicted event among the predicted rows of events.csv"),
        ("cycle", "-", "cycle of the predicted event"),
        ("crank_deg_a", "deg", "detected onset, angle in the cycle"),
        ("crank_deg_b", "deg", "predicted onset, angle in the cycle"),
        ("error_deg", "deg", "detected minus predicted angle"),
        ("error_ms", "ms", "detected minus predicted time"),
        ("side_a", "-", "side of the detected slap"),
        ("side_b", "-", "side of the predicted event"),
        ("stroke", "-", "stroke of the predicted event (power, exhaust, intake, compression)"),
        ("event_class", "-", "class of the predicted event"),
        ("methods", "-", "methods of the predicted event"),
    ],
    "classes.csv": [
        ("event_class", "-", "P1, P2, ... by angle in the model's reference cycle"),
        ("side", "-", "TS or ATS"),
        ("crank_deg", "deg", "angle in the reference cycle"),
        ("method", "-", "primary method"),
        ("methods", "-", "every method that found it"),
        ("channel", "-", "model trace of the primary method"),
        ("power_db", "dB", "predicted peak sound power level near the event; reference in power_ref"),
        ("power_ref", "-", "what power_db is relative to"),
        ("n_cycles", "-", "complete cycles it was placed on"),
        ("matched", "-", "cycles in which a detected slap matched it"),
        ("fraction_detected", "-", "matched / n_cycles"),
        ("error_deg_median", "deg", "median detected minus predicted angle of its pairs"),
    ],
    "cycles.csv": [
        ("cycle", "-", "complete engine cycle"),
        ("t_start_s", "s", "time of its firing TDC"),
        ("t_end_s", "s", "time of the next firing TDC"),
        ("mean_rpm", "rpm", "mean crank speed over the cycle"),
        ("min_rpm", "rpm", "lowest crank speed in the cycle (encoder)"),
        ("max_rpm", "rpm", "highest crank speed in the cycle (encoder)"),
        ("peak_pressure_pa", "Pa", "peak cylinder pressure given to the model (absolute)"),
        ("imep_net_pa", "Pa", "net IMEP of that pressure"),
        ("detected_ts", "-", "detected slaps on TS"),
        ("detected_ats", "-", "detected slaps on ATS"),
        ("predicted", "-", "predicted events placed on the cycle"),
        ("matched", "-", "matched pairs in the cycle"),
        ("recall", "-", "matched / predicted"),
        ("precision", "-", "matched / detected slaps"),
    ],
    "band_power.csv": [
        ("crank_deg", "deg", "bin centre in the cycle (2 deg bins)"),
        ("<ch>_measured_db", "dB re (1 um/s^2)^2", "ensemble Morlet band power of accelerometer <ch>"),
        ("<ch>_predicted_db", "dB re (1 um/s^2)^2", "the same of the predicted acceleration at <ch>"),
    ],
    "spl.csv": [
        ("crank_deg", "deg", "window centre in the cycle (10 deg windows every 2 deg)"),
        ("<mic>_measured_db", "dB re 20 uPa", "ensemble band-passed SPL of microphone <mic>"),
        ("<mic>_predicted_db", "dB re 20 uPa", "predicted band-passed SPL at <mic>'s distance, uncalibrated"),
    ],
    "model_traces.csv": [
        ("crank_deg", "deg", "angle in the model's reference cycle"),
        ("time_s", "s", "model time"),
        ("pressure_pa", "Pa", "cylinder pressure given to the model"),
        ("speed_rpm", "rpm", "crank speed given to the model"),
        ("gas_force_n", "N", "gas force on the piston"),
        ("side_force_qs_n", "N", "quasi-static side force, + towards TS"),
        ("side_force_n", "N", "transient: film forces on the liner, TS minus ATS"),
        ("e_t_m", "m", "eccentricity of the skirt top, + towards TS"),
        ("e_b_m", "m", "eccentricity of the skirt bottom, + towards TS"),
        ("tilt_rad", "rad", "piston tilt"),
        ("h_min_ts_m", "m", "minimum film thickness, TS"),
        ("h_min_ats_m", "m", "minimum film thickness, ATS"),
        ("f_hyd_ts_n", "N", "film force on the TS wall (the force on the block there)"),
        ("f_hyd_ats_n", "N", "film force on the ATS wall"),
        ("contact_force_ts_n", "N", "lumped: contact force on the TS wall"),
        ("contact_force_ats_n", "N", "lumped: contact force on the ATS wall"),
        ("impact_power_ts_w", "W", "impact power P_v, TS (seed 004 eq 10)"),
        ("impact_power_ats_w", "W", "impact power P_v, ATS"),
        ("lw_ts_db", "dB re 1 pW", "sound power level, TS source (seed 004 eq 15)"),
        ("lw_ats_db", "dB re 1 pW", "sound power level, ATS source"),
        ("spl_ts_db", "dB re 20 uPa", "SPL of the TS source at the engine's microphone distance (eq 16)"),
        ("spl_ats_db", "dB re 20 uPa", "SPL of the ATS source at that distance"),
    ],
}


def _plain(value: Any) -> Any:
    """JSON-ready copy without wall times (so that the summary is byte-stable)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if "wall" not in str(k)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    return value


def _versions() -> dict[str, str]:
    import jinja2
    import matplotlib
    import numba
    import scipy

    from slapsig._version import __version__

    return {
        "slapsig": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pandas": pd.__version__,
        "matplotlib": matplotlib.__version__,
        "numba": numba.__version__,
        "jinja2": jinja2.__version__,
        "python": platform.python_version(),
    }


def _quality(r: ValidationResult) -> dict[str, Any]:
    from slapsig.io import quality

    a = r.analysis
    chans = []
    for c in a.recording:
        q = quality(c)
        chans.append(
            {
                "channel": c.name,
                "role": c.role,
                "side": c.side,
                "unit": c.unit,
                "fs_hz": c.fs,
                "calibration": c.info.calibration.description,
                "role_from": c.info.guessed or "channel map",
                "min": q.min,
                "max": q.max,
                "clipped_samples": q.n_clipped,
                "clipped_fraction": q.clipped_fraction,
                "nonfinite_samples": q.n_nan,
                "daq_range": None if q.daq_range is None else list(q.daq_range),
            }
        )
    ca = a.crank
    return {
        "channels": chans,
        "crank_angle": {
            "method": ca.method,
            "tdc_source": ca.tdc_source,
            "tdc_offset_deg": ca.tdc_offset_deg,
            "tdc_uncertainty_deg": ca.tdc_uncertainty_deg,
            "complete_cycles": ca.n_cycles,
            "notes": list(ca.warnings),
        },
        "pressure_pegging": r.model_input.pegging,
    }


def _summary(r: ValidationResult) -> dict[str, Any]:
    """The content of ``summary.json`` (without the files written)."""
    from slapsig.io.raw import sha256_of

    a, pred = r.analysis, r.prediction
    ref = dict(pred.reference.summary)
    ref.pop("columns", None)
    structure = {s: x.summary() for s, x in r.structure.items()}
    inputs = dict(a.summary()["inputs"])
    for s, x in r.structure.items():
        if x.sha256 is not None:
            inputs[f"structure_{s.lower()}"] = str(Path(x.source).resolve())
            inputs[f"structure_{s.lower()}_sha256"] = x.sha256 or sha256_of(Path(x.source))
    ev = r.detected
    out = {
        "title": r.title,
        "synthetic": bool(a.synthetic),
        "verdict": r.verdict.summary(),
        "inputs": inputs,
        "settings": {
            **r.settings.summary(),
            "model_settings": pred.settings,
            "merged_prediction_tolerance_deg": r.settings.merge_tol_deg,
            "matching": {"tolerance_deg": r.settings.tolerance_deg, "by_side": True, "one_to_one": True},
        },
        "model_input": r.model_input.summary(),
        "model": {
            "mode": pred.mode,
            "reference": "ensemble-average cycle of the measured pressure and speed, periodic"
            if r.model_input.trace is not None
            else "synthetic pressure (no pressure channel)",
            "reference_cycle": pred.reference_cycle,
            "summary": ref,
            "quasi_static_per_cycle_spread": pred.qs_spread.to_dict(orient="records"),
        },
        "events": {
            "detected": int(len(ev)),
            "detected_per_side": {s or "none": int((ev["side"] == s).sum()) for s in ("TS", "ATS", "")},
            "detected_per_label": {str(k): int(v) for k, v in ev["label"].value_counts().sort_index().items()},
            "predicted": int(len(r.predicted)),
            "predicted_per_cycle": int(len(pred.classes)),
            "cycles": int(pred.cycles.size),
        },
        "match": {**r.match.metrics, "chance": r.chance, "explained": r.explained},
        "classes": r.classes.to_dict(orient="records"),
        "signals": {k: v.summary() for k, v in r.signals.items()},
        "structure": structure,
        "sound": {k: v.summary() for k, v in r.sound.items()},
        "level_gap": r.gap.summary(),
        "data_quality": _quality(r),
        "analysis": {k: v for k, v in a.summary().items() if k not in ("versions", "warnings", "history")},
        "versions": _versions(),
        "warnings": list(r.warnings),
        "history": list(r.history),
    }
    return _plain(out)


def _csv(df: pd.DataFrame, path: Path) -> None:
    df.to_csv(path, index=False, float_format=FLOAT_FORMAT, lineterminator="\n")


def _cycles_table(r: ValidationResult) -> pd.DataFrame:
    a, inp = r.analysis, r.model_input
    cyc = a.crank.cycles[["cycle", "t_start_s", "t_end_s", "mean_rpm"]].copy()
    cyc = cyc[cyc["cycle"].isin(r.cycles)].reset_index(drop=True)
    if inp.per_cycle:
        pc = pd.DataFrame(inp.per_cycle).drop(columns=["mean_rpm"])
        cyc = cyc.merge(pc, on="cycle", how="left")
    for c in ("min_rpm", "max_rpm", "peak_pressure_pa", "imep_net_pa"):
        if c not in cyc:
            cyc[c] = np.nan
    det = r.detected
    pred = r.predicted
    pairs = r.match.pairs
    cyc["detected_ts"] = cyc["cycle"].map(det[det["side"] == "TS"].groupby("cycle").size()).fillna(0).astype(int)
    cyc["detected_ats"] = cyc["cycle"].map(det[det["side"] == "ATS"].groupby("cycle").size()).fillna(0).astype(int)
    cyc["predicted"] = cyc["cycle"].map(pred.groupby("cycle").size()).fillna(0).astype(int)
    cyc["matched"] = cyc["cycle"].map(pairs.groupby("cycle").size()).fillna(0).astype(int)
    n_det = cyc["cycle"].map(det.groupby("cycle").size()).fillna(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cyc["recall"] = np.where(cyc["predicted"] > 0, cyc["matched"] / cyc["predicted"].clip(lower=1), np.nan)
        cyc["precision"] = np.where(n_det > 0, cyc["matched"] / n_det.clip(lower=1), np.nan)
    return cyc[[c for c, _, _ in COLUMNS["cycles.csv"]]]


def _matches_table(r: ValidationResult) -> pd.DataFrame:
    pairs = r.match.pairs.copy()
    ib = pairs["index_b"].to_numpy(np.int64)
    pairs["event_class"] = r.predicted["event_class"].to_numpy(object)[ib] if len(pairs) else []
    pairs["methods"] = r.predicted["methods"].to_numpy(object)[ib] if len(pairs) else []
    return pairs


def _curves(r: ValidationResult) -> tuple[pd.DataFrame, pd.DataFrame]:
    bp: dict[str, Any] = {}
    for name, s in r.signals.items():
        bp.setdefault("crank_deg", s.angle_deg)
        bp[f"{name}_measured_db"] = s.measured_db
        bp[f"{name}_predicted_db"] = s.predicted_db
    spl: dict[str, Any] = {}
    for name, snd in r.sound.items():
        spl.setdefault("crank_deg", snd.angle_deg)
        spl[f"{name}_measured_db"] = snd.measured_history_db
        spl[f"{name}_predicted_db"] = snd.predicted_history_db
    return pd.DataFrame(bp or {"crank_deg": []}), pd.DataFrame(spl or {"crank_deg": []})


def write_tables(r: ValidationResult, folder: Path) -> list[str]:
    """The CSV tables (module docstring) into ``folder``; returns their names."""
    _csv(r.events_table(), folder / "events.csv")
    _csv(_matches_table(r), folder / "matches.csv")
    _csv(r.classes[[c for c, _, _ in COLUMNS["classes.csv"]]], folder / "classes.csv")
    _csv(_cycles_table(r), folder / "cycles.csv")
    bp, spl = _curves(r)
    _csv(bp, folder / "band_power.csv")
    _csv(spl, folder / "spl.csv")
    tr = r.prediction.reference_traces()
    _csv(tr[[c for c in TRACE_COLUMNS if c in tr.columns]], folder / "model_traces.csv")
    return ["events.csv", "matches.csv", "classes.csv", "cycles.csv", "band_power.csv", "spl.csv", "model_traces.csv"]
