"""The comparison of detected against predicted events on recordings with
known detected and predicted sets: placement on the recording's cycles,
side-aware one-to-one matching, per-class recall, chance level, what the
model explains, and the verdict, for a right and a deliberately wrong
(shifted) model."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from slapsig.crank.timing import from_knots
from slapsig.events.schema import to_events_table
from slapsig.validate.match import chance_coverage, class_recall, match_events
from slapsig.validate.prediction import place_events
from slapsig.validate.signals import correlation_and_lag
from slapsig.validate.validation import explained
from slapsig.validate.verdict import make_verdict

N_CYCLES = 20
TOL = 3.0
#: the model's reference cycle: (side, angle) of its events, and which of them a detector hears
CLASSES = pd.DataFrame(
    {
        "event_class": ["P1", "P2", "P3", "P4", "P5", "P6"],
        "side": ["TS", "ATS", "ATS", "TS", "ATS", "ATS"],
        "crank_deg": [14.0, 18.0, 236.0, 286.0, 392.0, 699.0],
        "method": ["energy maximum"] * 6,
        "methods": ["energy maximum"] * 6,
        "channel": ["energy_ts_j", "energy_ats_j", "energy_ats_j", "side_force_n", "energy_ats_j", "energy_ats_j"],
        "power_db": [90.0, 60.0, 74.0, 55.0, 72.0, 70.0],
        "power_ref": ["1 pW"] * 6,
    }
)
HEARD = ("P1", "P3", "P5", "P6")  # the loud ones


def _crank(rpm: float = 3500.0, wobble: float = 0.012) -> object:
    """A crank angle with a once-per-cycle speed fluctuation (0 = firing TDC at t = 0.01 s)."""
    t = np.linspace(0.0, 0.8, 4001)
    w = rpm * 6.0  # deg/s
    deg = w * (t - 0.01) + wobble * w / (2 * np.pi * rpm / 120.0) * np.sin(2 * np.pi * rpm / 120.0 * t)
    return from_knots("encoder", t, deg, (0.0, 0.8))


def _detected(ca, cycles, rng, shift: float = 0.0, extra: bool = True) -> pd.DataFrame:
    """What a detector reports: the heard classes (jitter 0.4 deg, one in ten missed), a valve event at
    385 deg with no side, and a stray slap now and then."""
    rows = []
    for k in cycles:
        for c in CLASSES.itertuples():
            if c.event_class in HEARD and rng.uniform() > 0.1:
                rows.append((k, c.crank_deg + shift + rng.normal(0, 0.4), c.side, "slap"))
        rows.append((k, 385.0 + rng.normal(0, 0.3), "", "valve-coincident"))
        if extra and rng.uniform() < 0.2:
            rows.append((k, rng.uniform(0, 720), rng.choice(["TS", "ATS"]), "slap"))
    ev = pd.DataFrame(rows, columns=["cycle", "crank_deg", "side", "label"])
    ev["time_s"] = ca.time(720.0 * ev["cycle"] + ev["crank_deg"])
    return to_events_table(ev.sort_values(["cycle", "crank_deg"]).reset_index(drop=True), "detected")


def _compare(shift_model: float = 0.0, seed: int = 0):
    ca = _crank()
    cycles = np.arange(1, N_CYCLES + 1)
    rng = np.random.default_rng(seed)
    det = _detected(ca, cycles, rng)
    classes = CLASSES.assign(crank_deg=CLASSES["crank_deg"] + shift_model)
    pred = place_events(classes, ca, cycles)
    res = match_events(det, pred, tolerance_deg=TOL, by_side=True)
    per = class_recall(res, pred)
    chance = chance_coverage(pred, TOL, by_side=True)
    n = {s: int((det["side"] == s).sum()) for s in ("TS", "ATS")}
    pooled = (n["TS"] * chance["TS"] + n["ATS"] * chance["ATS"]) / (n["TS"] + n["ATS"])
    expl = explained(det, res.matched_a)
    return ca, det, pred, res, per, pooled, expl


def test_predicted_events_on_the_recordings_cycles_and_time():
    ca = _crank()
    cycles = np.arange(2, 7)
    pred = place_events(CLASSES, ca, cycles)
    assert len(pred) == 6 * cycles.size
    assert set(pred["source"]) == {"predicted"} and list(pred["cycle"].unique()) == list(cycles)
    # the angle within the cycle is the model's, the time the recording's at 720 k + angle
    np.testing.assert_allclose(pred["crank_deg"], np.tile(CLASSES["crank_deg"], cycles.size))
    np.testing.assert_allclose(ca.angle(pred["time_s"].to_numpy()), pred["crank_deg_unwrapped"], atol=1e-7)
    np.testing.assert_allclose(pred["crank_deg_unwrapped"], 720.0 * pred["cycle"] + pred["crank_deg"])
    # speed fluctuation: the same angle step takes different times in different parts of the cycle
    dt = np.diff(pred["time_s"].to_numpy()[:6])
    da = np.diff(CLASSES["crank_deg"].to_numpy())
    rate = da / dt / 6.0  # rpm between events
    assert rate.max() - rate.min() > 10.0
    assert list(pred["event_class"][:6]) == list(CLASSES["event_class"])


def test_right_model_metrics_from_known_sets():
    ca, det, pred, res, per, pooled, expl = _compare()
    heard = per.set_index("event_class")["fraction_detected"]
    # the heard classes were detected in about 90 % of the cycles, the others never
    for c in HEARD:
        assert 0.7 <= heard[c] <= 1.0
    for c in set(CLASSES["event_class"]) - set(HEARD):
        assert heard[c] == 0.0
    # every match is within the tolerance, on its side, in its own cycle
    p = res.pairs
    assert (p["error_deg"].abs() <= TOL).all() and (p["side_a"] == p["side_b"]).all()
    assert (det["cycle"].to_numpy()[p["index_a"]] == pred["cycle"].to_numpy()[p["index_b"]]).all()
    # the valve events (no side) are never matched and are left to the valve train
    valve = (det["label"] == "valve-coincident").to_numpy()
    assert not res.matched_a[valve].any()
    assert expl["valve_coincident_left_to_valves"] == valve.sum()
    assert expl["counted"] == (~valve).sum()
    # the stray slaps are the only unmatched slaps, unless one falls on a prediction by chance
    assert expl["explained"] > 0.85
    assert res.metrics["error_deg_median"] < 0.6
    assert res.metrics["recall"] == pytest.approx(res.metrics["tp"] / len(pred))
    # ms error follows from the angle error at the speed of the moment: 1 deg at 3500 rpm is 0.0476 ms
    np.testing.assert_allclose(p["error_ms"], p["error_deg"] / (3500 * 6.0) * 1e3, rtol=0.03, atol=2e-4)


def test_chance_coverage_is_the_covered_fraction_of_the_cycle():
    ev = lambda a, s: pd.DataFrame({"cycle": 0, "crank_deg": a, "side": s})  # noqa: E731
    assert chance_coverage(ev([100.0, 400.0], ["TS", "TS"]), 3.0)["all"] == pytest.approx(12 / 720)
    # overlapping windows count once: [97, 107]
    assert chance_coverage(ev([100.0, 104.0], ["TS", "TS"]), 3.0)["all"] == pytest.approx(10 / 720)
    # across the cycle boundary: [716, 720) and [0, 2)
    assert chance_coverage(ev([719.0], ["ATS"]), 3.0)["all"] == pytest.approx(6 / 720)
    c = chance_coverage(ev([100.0, 200.0, 300.0], ["TS", "ATS", "ATS"]), 2.0, by_side=True)
    assert c["TS"] == pytest.approx(4 / 720) and c["ATS"] == pytest.approx(8 / 720)
    # the same angles repeated over cycles cover no more
    many = pd.DataFrame({"cycle": np.repeat(np.arange(5), 2), "crank_deg": np.tile([100.0, 400.0], 5), "side": "TS"})
    assert chance_coverage(many, 3.0)["all"] == pytest.approx(12 / 720)


def test_chance_level_is_what_random_detections_reach():
    ca = _crank()
    cycles = np.arange(1, 41)
    pred = place_events(CLASSES, ca, cycles)
    rng = np.random.default_rng(3)
    n = 4000
    cyc = rng.integers(1, 41, n)
    rand = pd.DataFrame(
        {"cycle": cyc, "crank_deg": rng.uniform(0, 720, n), "side": rng.choice(["TS", "ATS"], n), "label": "slap"}
    )
    res = match_events(rand, pred, tolerance_deg=TOL, by_side=True)
    chance = chance_coverage(pred, TOL, by_side=True)
    expected = 0.5 * (chance["TS"] + chance["ATS"])
    # one-to-one: a prediction takes one detection, so random detections match at most the chance level
    assert res.metrics["precision"] == pytest.approx(expected, abs=0.012)


def test_class_recall_counts_cycles():
    ca = _crank()
    pred = place_events(CLASSES.iloc[:2], ca, np.arange(1, 11))
    det = pred[(pred["event_class"] == "P1") & (pred["cycle"] <= 7)].copy()  # P1 in 7 of 10 cycles
    det["crank_deg"] = det["crank_deg"] + 1.0
    det["crank_deg_unwrapped"] = det["crank_deg_unwrapped"] + 1.0
    res = match_events(det, pred, tolerance_deg=TOL, by_side=True)
    per = class_recall(res, pred).set_index("event_class")
    assert per.loc["P1", "n_cycles"] == 10 and per.loc["P1", "matched"] == 7
    assert per.loc["P1", "fraction_detected"] == pytest.approx(0.7)
    assert per.loc["P1", "error_deg_median"] == pytest.approx(1.0)
    assert per.loc["P2", "fraction_detected"] == 0.0 and np.isnan(per.loc["P2", "error_deg_median"])


def _verdict(shift_model: float, lag: float | None):
    ca, det, pred, res, per, pooled, expl = _compare(shift_model)
    classes = CLASSES.merge(per[["event_class", "fraction_detected"]], on="event_class")
    return make_verdict(
        res.metrics,
        expl,
        classes,
        pooled,
        {"TS": lag, "ATS": lag},
        detected=det,
        matched_detected=res.matched_a,
        n_cycles=N_CYCLES,
        tolerance_deg=TOL,
    )


def test_verdict_right_model_agrees():
    v = _verdict(0.0, 0.0)
    assert v.status == "agrees"
    assert v.headline.startswith("The model's slap events agree with the recording:")
    assert "4 of the model's 6 predicted events" in v.headline
    assert any("P2 ATS 18 deg (0 %, Lw 60 dB)" in line and "P4 TS 286 deg (0 %, Lw 55 dB)" in line for line in v.lines)
    labels = [k for k, _ in v.numbers]
    assert labels == ["detected slaps explained", "predicted events detected", "median onset error", "band-power lag"]


@pytest.mark.parametrize("shift", [12.0, -20.0])
def test_verdict_shifted_model_disagrees_and_says_so(shift):
    # the model places every event `shift` deg late (or early); its band power is late by as much
    v = _verdict(shift, shift)
    assert v.status == "disagrees"
    assert v.headline.startswith("The model's slap events do not agree with the recording:")
    assert v.values["explained"] <= v.values["chance"] + 0.15
    when = "late" if shift > 0 else "early"
    assert any(f"come {abs(shift):.0f} deg {when}" in line for line in v.lines)
    # the detected classes repeat at angles the model does not predict
    assert any(line.startswith("Detected repeatedly without a predicted event: TS 14 deg") for line in v.lines)


def test_verdict_small_shift_is_partly():
    # 2.5 deg late: most slaps still match within 3 deg, but the onset error is over half the tolerance
    v = _verdict(2.5, 2.0)
    assert v.status == "partly"
    assert v.values["median_error_deg"] > TOL / 2


def test_band_power_lag_recovers_a_shift():
    ang = np.arange(360) * 2.0 + 1.0
    meas = 120.0 + 20.0 * np.exp(-0.5 * ((ang - 100.0) / 6.0) ** 2) + 15.0 * np.exp(-0.5 * ((ang - 400.0) / 8.0) ** 2)
    for shift in (0.0, 10.0, -16.0):
        pred = np.interp(ang - shift, ang, meas, period=720.0)  # the same events, `shift` deg later
        r0, rl, lag = correlation_and_lag(meas, pred)
        assert lag == pytest.approx(shift) and rl == pytest.approx(1.0, abs=1e-9)
        if shift:
            assert r0 < rl - 0.3  # unshifted, the curves correlate much worse
    # a shift past the search range is not found as such
    _, _, lag = correlation_and_lag(meas, np.interp(ang - 200.0, ang, meas, period=720.0))
    assert abs(lag) <= 90.0
