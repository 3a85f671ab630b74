"""Measured against predicted SPL (slapsig.validate.sound): the predicted
band-passed history of the model's microphone signal, the measured ensemble,
the microphone distance, calibration only on request, and the gap of seed
004's own equations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from model.spec import load_engine
from slapsig.errors import SignalError
from slapsig.validate.sound import compare_sound, level_gap, measured_spl_history, predicted_spl_history

P_REF = 20e-6


def test_gap_of_the_papers_equations():
    # the numbers model/acoustics.py derives for the CRF450R (seed 004 Table 1): factor 137.9 Pa s/m, a
    # 60 deg x 32 mm pad of 1.61e-3 m^2, 99.5 dB Lw and 91.5 dB SPL at 1 m with the whole pad at 0.2 m/s;
    # 104.05 dB would need 0.85 m/s throughout
    g = level_gap(load_engine("honda-crf450r"), model_db=65.0)
    assert g.factor_pa_s_m == pytest.approx(137.9, abs=0.05)
    assert g.pad_area_m2 == pytest.approx(1.61e-3, rel=0.005)
    assert g.bound_lw_db == pytest.approx(99.5, abs=0.05) and g.bound_spl_db == pytest.approx(91.5, abs=0.05)
    assert g.velocity_for_paper_m_s == pytest.approx(0.85, abs=0.01)
    assert "65.0 dB band-passed in this run" in g.text and "lie some 39 dB below" in g.text
    assert "impedance cancels" in g.text and "calibrated only on request" in g.text


def _traces(x_ts, fs, x_ats=None):
    n = x_ts.size
    th = np.arange(n + 1) * 720.0 / n  # one cycle and its closing sample
    x = np.append(x_ts, x_ts[0])
    y = np.zeros_like(x) if x_ats is None else np.append(x_ats, x_ats[0])
    return pd.DataFrame({"crank_deg": th, "predicted_signal_ts": x, "predicted_signal_ats": y})


def test_predicted_history_is_the_band_passed_level():
    fs, rpm = 105000.0, 3500.0
    n = int(round(fs * 120.0 / rpm))
    t = np.arange(n) / fs
    # whole periods in the cycle (periodic) and in each 10 deg window: 2.1 kHz in the band, 29 Hz below it
    f_in, f_out = 72 * fs / n, 1 * fs / n
    a = 0.2
    x = a * np.sin(2 * np.pi * f_in * t) + 5.0 * np.sin(2 * np.pi * f_out * t)
    ang, db = predicted_spl_history(_traces(x, fs), fs, (450.0, 3500.0))
    assert ang[0] == 0.0 and ang[-1] == 718.0 and ang.size == 360
    # the out-of-band 29 Hz tone (25 times stronger) is gone; the in-band one has its level everywhere
    np.testing.assert_allclose(db, 20 * np.log10(a / np.sqrt(2) / P_REF), atol=0.05)
    # both sides' sources at one microphone add in power (seed 004 eq 17): equal incoherent ones, +3 dB
    rng = np.random.default_rng(0)
    u, v = rng.normal(0, 0.1, n), rng.normal(0, 0.1, n)
    _, one = predicted_spl_history(_traces(u, fs), fs, (450.0, 3500.0))
    _, two = predicted_spl_history(_traces(u, fs, v), fs, (450.0, 3500.0))
    assert np.mean(two - one) == pytest.approx(3.0, abs=0.3)


def test_measured_history_is_the_energy_average_over_cycles():
    hop = np.arange(0, 3 * 720, 2.0)
    lev = np.where(np.floor(hop / 720) == 1, 80.0, 70.0)  # cycle 1 is 10 dB louder than cycles 0 and 2
    levels = pd.DataFrame({"crank_deg": hop, "time_s": hop / 21000.0, "mic_ts_filtered_db": lev})
    ang, db = measured_spl_history(levels, "mic_ts", np.array([0, 1, 2]))
    np.testing.assert_allclose(db, 10 * np.log10((10**7 + 10**8 + 10**7) / 3))
    _, db1 = measured_spl_history(levels, "mic_ts", np.array([1]))
    np.testing.assert_allclose(db1, 80.0)
    with pytest.raises(SignalError, match="no band-passed level history of 'mic_x'"):
        measured_spl_history(levels, "mic_x", np.array([0]))


def test_distance_and_calibration_only_on_request():
    hop = np.arange(0, 720, 2.0)
    levels = pd.DataFrame({"crank_deg": hop, "time_s": hop, "mic_ts_filtered_db": 75.0})
    pred = (hop, np.full(hop.size, 60.0))
    kw = dict(reference_distance_m=1.0, sound_speed=343.0)
    # 0.5 m from the acoustic delay: +6.02 dB on the 1 m prediction
    s = compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), pred, delay_s=0.5 / 343.0, **kw)
    assert s.distance_m == pytest.approx(0.5) and "acoustic delay" in s.distance_from
    assert s.predicted_db == pytest.approx(60.0 + 20 * np.log10(2.0)) and s.model_db_at_reference == pytest.approx(60.0)
    assert s.gap_db == pytest.approx(s.predicted_db - 75.0)
    assert s.calibration == "none" and s.calibration_db is None  # the default
    # an implausible delay: the engine's distance, said so
    s = compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), pred, delay_s=0.2, **kw)
    assert s.distance_m == 1.0 and s.distance_from.startswith("assumed")
    # calibration, explicit and labelled
    s = compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), pred, delay_s=None, calibration="measured", **kw)
    assert s.calibration == "measured" and s.calibration_db == pytest.approx(15.0)
    assert s.summary()["calibrated_predicted_spl_db"] == pytest.approx(75.0)
    s = compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), pred, delay_s=None, calibration=12.5, **kw)
    assert s.calibration == "given" and s.calibration_db == 12.5
    with pytest.raises(SignalError, match="SPL calibration 'loud'"):
        compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), pred, delay_s=None, calibration="loud", **kw)
    # a model that predicts no sound (quasi-static, lumped)
    s = compare_sound("mic_ts", "TS", levels, 75.0, np.array([0]), None, delay_s=None, **kw)
    assert s.predicted_db is None and s.gap_db is None and np.isnan(s.predicted_history_db).all()
