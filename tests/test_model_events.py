"""Predicted events by seed 000's four methods on synthetic traces with
known answers, and the lumped impacts."""

import numpy as np
import pandas as pd
import pytest

from model.errors import ModelInputError
from model.slap_events import EVENT_COLUMNS, local_extrema, predict_events, sign_changes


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
    ev = predict_events(tr)
    assert list(ev.columns) == EVENT_COLUMNS
    rev = ev[ev["method"] == "lateral-force reversal"]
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
