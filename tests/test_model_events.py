"""Predicted events by seed 000's four methods on synthetic traces with
known answers, and the lumped impacts."""

import numpy as np
import pandas as pd
import pytest

from model.errors import ModelInputError
from model.slap_events import (
    EVENT_COLUMNS,
    MERGE_TOL_DEG,
    POWER_REF,
    REVERSAL_QS,
    REVERSAL_TRANSIENT,
    add_power,
    find_events,
    found_by,
    local_extrema,
    merge_events,
    predict_events,
    sign_changes,
)


def _traces(th):
    return pd.DataFrame({"time_s": th / (6 * 3000.0), "crank_deg": th})


def test_sign_changes_exact_on_piecewise_linear_and_hysteresis_stops_chatter():
    x = np.array([-2.0, -1.0, 1.0, 3.0, 1.0, -1.0, -3.0])
    pos, sgn = sign_changes(x)
    np.testing.assert_allclose(pos, [1.5, 4.5])
    np.testing.assert_array_equal(sgn, [1, -1])
    rng = np.random.default_rng(0)
    t = np.linspace(0, 4 * np.pi, 4001)
    y = np.sin(t) + 0.01 * rng.standard_normal(t.size)
    assert sign_changes(y)[0].size > 4  # noise chatters through zero
    pos, sgn = sign_changes(y, hysteresis=0.05)
    assert pos.size == 3
    np.testing.assert_allclose(np.interp(pos, np.arange(t.size), t), [np.pi, 2 * np.pi, 3 * np.pi], atol=0.03)
    np.testing.assert_array_equal(sgn, [-1, 1, -1])


def test_local_extrema_parabolic_refinement_is_exact_on_parabolas():
    i = np.arange(100, dtype=float)
    x = np.minimum((i - 30.3) ** 2, (i - 70.6) ** 2 + 5)
    pos = local_extrema(x, kind="min", prominence_frac=0.05)
    np.testing.assert_allclose(pos, [30.3, 70.6], atol=1e-9)
    assert local_extrema(-x, kind="max").size == 2
    assert local_extrema(np.ones(10)).size == 0


def test_predict_events_all_four_methods_on_known_traces():
    th = np.arange(0, 1440, 0.5)
    tr = _traces(th)
    # side force crossing zero at 100, 300, 460 and 620 deg of each cycle
    f = np.piecewise(
        np.mod(th, 720),
        [
            np.mod(th, 720) < 100,
            (np.mod(th, 720) >= 100) & (np.mod(th, 720) < 300),
            (np.mod(th, 720) >= 300) & (np.mod(th, 720) < 460),
            (np.mod(th, 720) >= 460) & (np.mod(th, 720) < 620),
        ],
        [
            lambda a: -(100 - a),
            lambda a: (a - 100) * (300 - a) / 100,
            lambda a: -(a - 300) * (460 - a) / 80,
            lambda a: (a - 460) * (620 - a) / 80,
            lambda a: -(a - 620),
        ],
    )
    tr["side_force_qs_n"] = f
    # TS film with minima at 200 and 560 deg; its squeeze velocity -dh/dt
    h_ts = 20e-6 - 10e-6 * np.cos(np.deg2rad(th - 200))
    tr["h_min_ts_m"] = h_ts
    tr["squeeze_velocity_ts_m_s"] = -np.gradient(h_ts, tr["time_s"].to_numpy())
    # ATS energy with maxima at 90 and 450 deg
    tr["energy_ats_j"] = np.exp(-(((np.mod(th - 90 + 180, 360) - 180) / 10) ** 2))
    ev = find_events(tr)
    assert list(ev.columns) == EVENT_COLUMNS
    rev = ev[ev["method"] == REVERSAL_QS]
    np.testing.assert_allclose(rev["crank_deg"], [100, 300, 460, 620] * 2, atol=1e-6)
    assert rev["side"].tolist() == ["TS", "ATS", "TS", "ATS"] * 2
    assert rev["cycle"].tolist() == [0] * 4 + [1] * 4
    assert rev["time_s"].iloc[4] == pytest.approx((720 + 100) / (6 * 3000.0))
    film = ev[ev["method"] == "minimum film thickness"]
    np.testing.assert_allclose(film["crank_deg"], [200, 560, 200, 560], atol=1e-3)
    assert set(film["side"]) == {"TS"} and set(film["channel"]) == {"h_min_ts_m"}
    sq = ev[ev["method"] == "squeeze-velocity sign change"]
    np.testing.assert_allclose(sq["crank_deg"], [200, 560, 200, 560], atol=0.05)
    en = ev[ev["method"] == "energy maximum"]
    np.testing.assert_allclose(en["crank_deg"], [90, 450, 90, 450], atol=1e-2)
    assert set(en["side"]) == {"ATS"}
    assert ev["time_s"].is_monotonic_increasing
    assert set(ev["label"]) == {"slap"} and ev["peak_freq_hz"].isna().all()
    assert set(ev["source"]) == {"predicted"} and (ev["methods"] == ev["method"]).all()
    # merged: the film minimum and the squeeze-velocity sign change are one event (the film minimum primary)
    merged = predict_events(tr)
    assert len(merged) == len(ev) - len(sq)
    film = merged[merged["channel"] == "h_min_ts_m"]
    assert film["method"].tolist() == ["minimum film thickness"] * 4
    assert set(film["methods"]) == {"minimum film thickness; squeeze-velocity sign change"}
    np.testing.assert_allclose(film["crank_deg"], [200, 560, 200, 560], atol=1e-3)


def test_only_primary_impacts_become_events():
    th = np.arange(0, 720, 1.0)
    imp = pd.DataFrame(
        {
            "cycle": [0, 0, 0],
            "time_s": [0.001, 0.0012, 0.01],
            "crank_deg": [18.0, 21.6, 180.0],
            "side": ["TS", "TS", "ATS"],
            "location": ["bottom", "top", "bottom"],
            "impact_velocity_m_s": [0.5, 0.2, 0.3],
            "duration_s": [1e-4, 2e-4, 1e-4],
            "peak_force_n": [1e3, 500, 800],
            "restitution": [0.5, 0.4, 0.5],
            "primary": [True, False, True],
        }
    )
    ev = predict_events(_traces(th), impacts=imp)
    assert ev["method"].tolist() == ["impact", "impact"]
    assert ev["side"].tolist() == ["TS", "ATS"]
    np.testing.assert_allclose(ev["duration_ms"], [0.1, 0.1])


def test_traces_without_time_are_refused():
    with pytest.raises(ModelInputError, match="time_s"):
        predict_events(pd.DataFrame({"crank_deg": [0.0, 1.0]}))
    ev = predict_events(_traces(np.arange(0, 10.0)))
    assert len(ev) == 0 and list(ev.columns) == EVENT_COLUMNS


def test_an_event_at_the_cycle_boundary_belongs_to_the_next_cycle():
    th = np.arange(0.0, 1000.0, 0.21)  # the grid misses 720
    tr = _traces(th)
    tr["side_force_qs_n"] = np.sin(np.deg2rad(th - 720.0) / 4) + 0.3 * np.sin(np.deg2rad(th - 720.0)) ** 3
    ev = predict_events(tr)
    first = ev[ev["time_s"] > 0.03].iloc[0]
    assert first["cycle"] == 1 and first["crank_deg"] == pytest.approx(0.0, abs=1e-3) and first["side"] == "TS"


def _sine_forces(lag_deg=0.5):
    """Side forces sin(2 pi theta / 240 deg): two reversals a period, six a cycle,
    at 0, 120, ..., 600 deg (to TS where the force turns positive); the transient
    one lags by ``lag_deg``."""
    th = np.arange(-30.0, 1440.0, 0.25)
    tr = _traces(th)
    tr["side_force_qs_n"] = 1e3 * np.sin(2 * np.pi * th / 240.0)
    tr["side_force_n"] = 1e3 * np.sin(2 * np.pi * (th - lag_deg) / 240.0)
    return tr


def test_a_sine_side_force_reverses_twice_a_period_and_each_reversal_counts_once():
    tr = _sine_forces(0.5)
    raw = find_events(tr)
    raw = raw[raw["cycle"] >= 0]
    for method, lag in ((REVERSAL_QS, 0.0), (REVERSAL_TRANSIENT, 0.5)):
        rev = raw[raw["method"] == method]
        assert len(rev) == 12  # 6 a cycle from each side force, two cycles
        np.testing.assert_allclose(rev["crank_deg"], np.tile(np.arange(0, 720, 120.0), 2) + lag, atol=1e-6)
        assert rev["side"].tolist() == ["TS", "ATS"] * 6
    ev = predict_events(tr)
    ev = ev[ev["cycle"] >= 0]
    assert ev.groupby("cycle").size().tolist() == [6, 6]  # not 12: the pair is one event
    assert set(ev["methods"]) == {f"{REVERSAL_TRANSIENT}; {REVERSAL_QS}"}
    assert set(ev["method"]) == {REVERSAL_TRANSIENT}  # the primary's angle: the transient one
    np.testing.assert_allclose(ev["crank_deg"], np.tile(np.arange(0, 720, 120.0), 2) + 0.5, atol=1e-6)
    assert found_by(ev, REVERSAL_QS).all() and found_by(ev, REVERSAL_TRANSIENT).all()
    # beyond the tolerance they stay two predictions
    far = predict_events(_sine_forces(MERGE_TOL_DEG + 0.5))
    assert (far[far["cycle"] >= 0].groupby("cycle").size() == 12).all()


def _events(rows):
    th = np.array([r[0] for r in rows], dtype=float)
    return pd.DataFrame(
        {
            "cycle": np.floor(th / 720).astype(int),
            "time_s": th / 21000.0,
            "crank_deg": np.mod(th, 720),
            "channel": [r[3] for r in rows],
            "side": [r[1] for r in rows],
            "peak_freq_hz": np.nan,
            "power_db": np.nan,
            "snr_db": np.nan,
            "duration_ms": np.nan,
            "label": "slap",
            "source": "predicted",
            "method": [r[2] for r in rows],
            "power_ref": "",
            "crank_deg_unwrapped": th,
            "methods": [r[2] for r in rows],
        },
        columns=EVENT_COLUMNS,
    )


def test_near_duplicates_merge_per_side_within_the_tolerance():
    ev = _events(
        [
            (0.0, "TS", REVERSAL_QS, "side_force_qs_n"),
            (0.155, "TS", "minimum film thickness", "h_min_ts_m"),  # the pair: one event
            (0.1, "ATS", "minimum film thickness", "h_min_ats_m"),  # the other side: its own event
            (3.0, "TS", "energy maximum", "energy_ts_j"),  # 3 deg on: a separate event
            (719.5, "ATS", REVERSAL_QS, "side_force_qs_n"),  # across the cycle boundary ...
            (720.8, "ATS", "squeeze-velocity sign change", "squeeze_velocity_ats_m_s"),  # ... merged
        ]
    )
    m = merge_events(ev)
    assert len(m) == 4
    ts0 = m[(m["side"] == "TS") & (m["crank_deg_unwrapped"] < 1)].iloc[0]
    assert ts0["method"] == "minimum film thickness" and ts0["crank_deg"] == pytest.approx(0.155)
    assert ts0["methods"] == f"minimum film thickness; {REVERSAL_QS}" and ts0["channel"] == "h_min_ts_m"
    edge = m[m["crank_deg_unwrapped"] > 700].iloc[0]
    assert edge["method"] == "squeeze-velocity sign change" and edge["cycle"] == 1
    assert edge["crank_deg"] == pytest.approx(0.8)
    assert len(merge_events(ev, 0.1)) == 6 and len(merge_events(ev, 5.0)) == 3
    assert list(ev["methods"]) == list(ev["method"])  # input unchanged
    with pytest.raises(ModelInputError, match="merge tolerance"):
        merge_events(ev, -1.0)


def test_power_is_the_sides_peak_sound_power_level_near_the_event():
    th = np.arange(0.0, 720.0, 0.25)
    tr = _traces(th)
    tr["h_min_ts_m"] = 20e-6 - 10e-6 * np.exp(-(((th - 100.0) / 20.0) ** 2))  # film minimum at 100 deg
    # TS radiates 95 dB at 97 deg (the approach before the minimum), 60 dB elsewhere; ATS silent (NaN)
    tr["lw_ts_db"] = 60.0 + 35.0 * np.exp(-(((th - 97.0) / 0.5) ** 2))
    tr["lw_ats_db"] = np.nan
    tr["h_min_ats_m"] = 20e-6 - 10e-6 * np.exp(-(((th - 400.0) / 20.0) ** 2))
    ev = predict_events(tr)
    ts, ats = ev[ev["side"] == "TS"].iloc[0], ev[ev["side"] == "ATS"].iloc[0]
    assert ts["crank_deg"] == pytest.approx(100.0, abs=1e-6)
    assert ts["power_db"] == pytest.approx(95.0) and ts["power_ref"] == POWER_REF.format(w=5.0)
    assert "1 pW" in ts["power_ref"] and "eq 15" in ts["power_ref"]
    assert np.isnan(ats["power_db"]) and ats["power_ref"] == ""
    narrow = add_power(ev, tr, 1.0)
    assert narrow[narrow["side"] == "TS"].iloc[0]["power_db"] == pytest.approx(60.0 + 35.0 * np.exp(-36.0))
    # without a level trace (quasi-static, lumped): no power, no reference
    plain = predict_events(tr.drop(columns=["lw_ts_db", "lw_ats_db"]))
    assert plain["power_db"].isna().all() and (plain["power_ref"] == "").all()


def test_impacts_are_placed_in_their_cycle():
    imp = pd.DataFrame(
        {
            "cycle": [1, 1, 2],
            "time_s": [0.05, 0.06, 0.07],
            "crank_deg": [1000.0, 1439.9999, 1450.0],  # unwrapped; the second is the firing TDC of cycle 2
            "side": ["TS", "ATS", "TS"],
            "duration_s": [1e-4, 1e-4, 1e-4],
            "primary": [True, True, True],
        }
    )
    ev = predict_events(_traces(np.arange(0.0, 10.0)), impacts=imp)
    assert ev["cycle"].tolist() == [1, 2, 2]
    np.testing.assert_allclose(ev["crank_deg"], [280.0, 0.0, 10.0], atol=1e-9)
    assert ((ev["crank_deg"] >= 0) & (ev["crank_deg"] < 720)).all()
