"""Measured against predicted sound: band-passed SPL at the microphones,
and the gap between the model's levels and seed 004's.

Predicted SPL: the transient model's microphone signal
(``predicted_signal_ts + predicted_signal_ats``: both sides' sources at one
microphone, seed 004 eq 17) over the reference cycle, band-passed as the
measurement (zero phase, the cycle repeated three times so that the filter
sees a periodic signal, the middle copy kept), its level in
:data:`WINDOW_DEG` windows every :data:`HOP_DEG` of crank angle and the
energy average over the cycle: seed 004's "average noise level".  It is
computed at the engine's ``microphone_distance`` (seed 004: 1 m) and moved
to the microphone's own distance by spherical spreading,
``+20 log10(R_model / R_mic)`` (eq 16), where the microphone's acoustic delay
behind the accelerometers (:func:`slapsig.events.acoustic_delays`) gives its
distance; otherwise the engine's distance is assumed and said.

Measured SPL: the recording's band-passed level history of each microphone
(``levels.csv`` of the analysis, 10 deg windows every 2 deg), its energy
average, and the ensemble average per angle of the cycle.

Calibration is never applied by default.  ``calibration="measured"`` adds
the difference of the energy averages (measured minus predicted, per
microphone) to the predicted levels, a number ``calibration=<dB>`` adds that
offset; either is labelled CALIBRATED wherever a calibrated level appears.

The gap (:func:`level_gap`): the chain of seed 004 eqs 7-17 as printed
caps the radiated power of a skirt pad at ``sigma rho_a c_a (rho_v h_v) /
(rho_r h_r) A_v v_v^2`` (``model/acoustics.py``, module notes); the numbers
are computed here from the engine spec, so the statement follows the spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.errors import SignalError

if TYPE_CHECKING:
    import pandas as pd

    from model.spec import EngineSpec

__all__ = [
    "SoundComparison",
    "predicted_spl_history",
    "measured_spl_history",
    "compare_sound",
    "level_gap",
    "PAPER_SPL_DB",
    "WINDOW_DEG",
    "HOP_DEG",
]

#: Seed 004 section 8.1: filtered average noise levels at 3500 rpm / 40 N m, dB re 20 uPa at 1 m.
PAPER_SPL_DB = {"measured": 106.04, "transient": 104.05, "quasi-static": 105.26}
#: The paper's largest approach velocity of a skirt element (seed 004 Fig 10), m/s.
PAPER_VELOCITY_M_S = 0.2
WINDOW_DEG = 10.0
HOP_DEG = 2.0
#: A microphone distance from its acoustic delay is believed within this range, m.
DISTANCE_RANGE_M = (0.05, 20.0)


@dataclass(frozen=True, eq=False)
class SoundComparison:
    """Band-passed SPL at one microphone, measured against predicted.

    Attributes
    ----------
    microphone, side : str
    distance_m : float
        Microphone distance used for the prediction.
    distance_from : str
        Where it came from.
    measured_db : float
        Energy average of the measured band-passed SPL history, dB re 20 uPa.
    predicted_db : float or None
        The same of the prediction at ``distance_m`` (None: the mode predicts no sound).
    model_db_at_reference : float or None
        The prediction at the engine's microphone distance.
    angle_deg, measured_history_db, predicted_history_db : ndarray
        Ensemble level per angle of the cycle (window centres).
    calibration_db : float or None
        Offset added to the predicted levels (None: uncalibrated, the default).
    calibration : str
        How it was chosen (``"none"``, ``"measured"``, ``"given"``).
    """

    microphone: str
    side: str
    distance_m: float
    distance_from: str
    measured_db: float
    predicted_db: float | None
    model_db_at_reference: float | None
    angle_deg: np.ndarray
    measured_history_db: np.ndarray
    predicted_history_db: np.ndarray
    calibration_db: float | None = None
    calibration: str = "none"

    @property
    def gap_db(self) -> float | None:
        """Predicted minus measured (uncalibrated), dB."""
        return None if self.predicted_db is None else self.predicted_db - self.measured_db

    def summary(self) -> dict[str, Any]:
        return {
            "microphone": self.microphone,
            "side": self.side,
            "distance_m": self.distance_m,
            "distance_from": self.distance_from,
            "measured_spl_db": self.measured_db,
            "predicted_spl_db": self.predicted_db,
            "predicted_spl_db_at_reference_distance": self.model_db_at_reference,
            "predicted_minus_measured_db": self.gap_db,
            "calibration": self.calibration,
            "calibration_db": self.calibration_db,
            "calibrated_predicted_spl_db": None
            if self.calibration_db is None or self.predicted_db is None
            else self.predicted_db + self.calibration_db,
        }


def predicted_spl_history(traces: pd.DataFrame, fs: float, band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Band-passed SPL (dB re 20 uPa) of the model's microphone signal over one
    cycle: window centres in the cycle (deg) and levels (module docstring)."""
    from slapsig.signal.filters import bandpass
    from slapsig.signal.levels import P_REF, spl_history_angle

    th = traces["crank_deg"].to_numpy(float)
    x = traces["predicted_signal_ts"].to_numpy(float) + traces["predicted_signal_ats"].to_numpy(float)
    if th[-1] - th[0] >= 720.0 - 1e-9:  # the closing sample repeats the first of the next cycle
        th, x = th[:-1], x[:-1]
    # the cycle three times over: the filter and the windows at the cycle's ends see a periodic signal
    y = bandpass(np.tile(x, 3), fs, band[0], band[1])
    angle = np.concatenate([th - th[0] + 720.0 * k for k in range(3)])
    full = spl_history_angle(y, angle, window_deg=WINDOW_DEG, hop_deg=HOP_DEG, ref=P_REF)
    centres = np.asarray(full.crank_deg, dtype=np.float64)  # windows in crank angle: their centres
    mid = (centres >= 720.0) & (centres < 1440.0)
    return centres[mid] - 720.0, full.level_db[mid]


def measured_spl_history(levels: pd.DataFrame, microphone: str, cycles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ensemble average per angle of the cycle (energy average over the complete
    ``cycles``) of a microphone's band-passed level history."""
    col = f"{microphone}_filtered_db"
    if col not in levels.columns:
        raise SignalError(f"no band-passed level history of {microphone!r} in the analysis")
    a = levels["crank_deg"].to_numpy(float)
    keep = np.isin(np.floor(a / 720.0).astype(np.int64), cycles)
    key = np.round(np.mod(a[keep], 720.0) / HOP_DEG).astype(np.int64) % int(round(720.0 / HOP_DEG))
    p = 10.0 ** (levels[col].to_numpy(float)[keep] / 10.0)
    n = int(round(720.0 / HOP_DEG))
    s = np.bincount(key, weights=p, minlength=n)
    c = np.bincount(key, minlength=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        db = np.where(c > 0, 10.0 * np.log10(s / np.maximum(c, 1)), np.nan)
    return np.arange(n) * HOP_DEG, db


def _energy_average(db: np.ndarray) -> float:
    from slapsig.signal.levels import energy_average_db

    return energy_average_db(db[np.isfinite(db)])


def compare_sound(
    microphone: str,
    side: str,
    levels: pd.DataFrame,
    measured_db: float,
    cycles: np.ndarray,
    predicted: tuple[np.ndarray, np.ndarray] | None,
    *,
    reference_distance_m: float,
    delay_s: float | None,
    sound_speed: float,
    calibration: str | float | None = None,
) -> SoundComparison:
    """Measured against predicted band-passed SPL at one microphone (module docstring).

    ``predicted`` is :func:`predicted_spl_history` of the model (at
    ``reference_distance_m``), None when the model predicts no sound.
    """
    ang, meas = measured_spl_history(levels, microphone, cycles)
    if delay_s is not None and math.isfinite(delay_s):
        d = delay_s * sound_speed
        if DISTANCE_RANGE_M[0] <= d <= DISTANCE_RANGE_M[1]:
            dist, src = d, f"acoustic delay {1e3 * delay_s:.2f} ms behind the accelerometers x {sound_speed:g} m/s"
        else:
            dist, src = reference_distance_m, f"assumed: the engine's microphone distance (delay gave {d:.3g} m)"
    else:
        dist, src = reference_distance_m, "assumed: the engine's microphone distance (no acoustic delay)"
    if predicted is None:
        hist = np.full(ang.shape, np.nan)
        return SoundComparison(microphone, side, dist, src, measured_db, None, None, ang, meas, hist)
    p_ang, p_db = predicted
    shift = 20.0 * math.log10(reference_distance_m / dist)
    hist = np.interp(ang, p_ang, p_db, period=720.0) + shift
    at_ref = _energy_average(p_db)
    pred = at_ref + shift
    cal_db: float | None
    if calibration is None or calibration == "none":
        cal_db, how = None, "none"
    elif calibration == "measured":
        cal_db, how = measured_db - pred, "measured"
    else:
        try:
            cal_db, how = float(calibration), "given"
        except (TypeError, ValueError):
            raise SignalError(
                f"SPL calibration {calibration!r}: expected none, 'measured' or an offset in dB"
            ) from None
        if not math.isfinite(cal_db):
            raise SignalError(f"SPL calibration {calibration!r}: expected a finite offset in dB")
    return SoundComparison(microphone, side, dist, src, measured_db, pred, at_ref, ang, meas, hist, cal_db, how)


@dataclass(frozen=True)
class LevelGap:
    """The bound of seed 004's own chain on the radiated sound (``model/acoustics.py``).

    Attributes: the factor ``sigma rho_a c_a (rho_v h_v)/(rho_r h_r)`` (Pa s/m),
    the pad area (m^2), the bound at the paper's largest approach velocity
    (sound power level and SPL at the microphone distance), the velocity the
    paper's transient level would need all the time, and the text.
    """

    factor_pa_s_m: float
    pad_area_m2: float
    velocity_m_s: float
    bound_lw_db: float
    bound_spl_db: float
    distance_m: float
    paper_spl_db: float
    velocity_for_paper_m_s: float
    text: str = field(default="")

    def summary(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def level_gap(spec: EngineSpec, model_db: float | None = None, field_factor: float = 2.0) -> LevelGap:
    """The radiated-power bound of seed 004 eqs 7-17 for this engine, and
    the approach velocity seed 004's 104.05 dB would need (module docstring);
    ``model_db`` is the model's band-passed SPL of this run at the engine's
    microphone distance, for the text."""
    from model.acoustics import acoustic_power, sound_power, sound_power_level, spl_at_distance

    st, g, pi = spec.structure, spec.geometry, spec.piston
    area = math.pi * g.bore * pi.skirt_arc_deg / 360.0 * pi.skirt_length
    factor = float(acoustic_power(1.0, 1.0, st))
    v = PAPER_VELOCITY_M_S
    lw = float(sound_power_level(acoustic_power(v, area, st)))
    r = st.microphone_distance
    spl = float(spl_at_distance(lw, r, field_factor))
    paper = PAPER_SPL_DB["transient"]
    lw_paper = paper - 10.0 * math.log10(field_factor / (4.0 * math.pi * r * r))
    v_paper = math.sqrt(float(sound_power(lw_paper)) / (factor * area))
    text = (
        f"Seed 004's chain (eqs 7-17) as printed reduces the radiated power of a skirt pad to "
        f"P_a = sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v v_v^2: the impedance cancels "
        f"(model/acoustics.py). With this engine's structure the factor is {factor:.1f} Pa s/m and one "
        f"{pi.skirt_arc_deg:g} deg x {1e3 * pi.skirt_length:g} mm pad is {area:.3g} m^2. Even with the whole pad "
        f"approaching at {v:g} m/s (the largest velocity of seed 004 Fig 10) all the time, P_a gives "
        f"Lw = {lw:.1f} dB and {spl:.1f} dB SPL at {r:g} m (hemispherical field, eq 16). The paper's "
        f"{paper:.2f} dB would need the whole pad approaching at {v_paper:.2f} m/s throughout, "
        f"{v_paper / v:.1f} times Fig 10's peak. The model keeps the equations as printed, so its levels "
        + (f"({model_db:.1f} dB band-passed in this run at {r:g} m) " if model_db is not None else "")
        + f"lie some {paper - (model_db if model_db is not None else spl):.0f} dB below the paper's; this is a gap "
        "in the paper's own numbers, not a fault of the recording, and levels are compared qualitatively "
        "(DESIGN.md), calibrated only on request."
    )
    return LevelGap(factor, area, v, lw, spl, r, paper, v_paper, text)
