"""Detection against known onsets on synthetic recordings (tests/test_events_synthetic.py):
recall, precision, onset error and side attribution per SNR, with stationary
in-band tones, knock above the band, combustion (a low-frequency pulse and a
louder power/exhaust stroke that repeats every cycle) and speed fluctuation.

Run with ``-s`` to see the table.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_events_synthetic import make_synthetic, match_events

from slapsig.events import detect


def score(snr_db: float, seeds=(0,), **detect_kw) -> dict:
    rec, prec, side, errs, snr_rep, f_err = [], [], [], [], [], []
    for seed in seeds:
        s = make_synthetic(snr_db, seed=seed)
        ev = detect(s.rec, s.ca, **detect_kw).events
        which, err = match_events(ev["time_s"].to_numpy(), s.truth["time_s"].to_numpy(), tol=1e-3)
        m = which >= 0
        rec.append(m.mean())
        prec.append(m.sum() / max(1, len(ev)))
        if m.any():
            side.append(np.mean(ev["side"].to_numpy()[which[m]] == s.truth["side"].to_numpy()[m]))
            snr_rep.append(ev["snr_db"].to_numpy()[which[m]])
            f_err.append(ev["peak_freq_hz"].to_numpy()[which[m]] / s.truth["freq_hz"].to_numpy()[m] - 1.0)
        errs.append(err)
    err = np.concatenate(errs) if errs else np.empty(0)
    return {
        "snr_db": snr_db,
        "recall": float(np.mean(rec)),
        "precision": float(np.mean(prec)),
        "side": float(np.mean(side)) if side else np.nan,
        "onset_median_ms": float(np.median(np.abs(err)) * 1e3) if err.size else np.nan,
        "onset_p90_ms": float(np.quantile(np.abs(err), 0.9) * 1e3) if err.size else np.nan,
        "onset_bias_ms": float(np.mean(err) * 1e3) if err.size else np.nan,
        "errors": err,
        "snr_reported_median": float(np.median(np.concatenate(snr_rep))) if snr_rep else np.nan,
        "freq_err_median": float(np.median(np.abs(np.concatenate(f_err)))) if f_err else np.nan,
    }


def _print(rows):
    print("\nSNR dB | recall | precision | side ok | onset |err| median / p90 / bias ms | reported SNR | f err")
    for r in rows:
        print(
            f"{r['snr_db']:6.0f} | {r['recall']:6.3f} | {r['precision']:9.3f} | {r['side']:7.3f} | "
            f"{r['onset_median_ms']:.3f} / {r['onset_p90_ms']:.3f} / {r['onset_bias_ms']:+.3f} | "
            f"{r['snr_reported_median']:12.1f} | {r['freq_err_median']:.3f}"
        )


def test_detection_at_10_to_20_db():
    rows = [score(snr) for snr in (10.0, 15.0, 20.0)]
    _print(rows)
    for r in rows:
        assert r["recall"] >= 0.9 and r["precision"] >= 0.9, r
        assert r["side"] >= 0.95, r
        # peak frequency of the event from the CWT at its maximum (damped
        # sines of 0.3-1.5 ms are 0.2-1 kHz wide)
        assert r["freq_err_median"] < (0.08 if r["snr_db"] < 15 else 0.05), r
    pooled = np.concatenate([r["errors"] for r in rows])
    assert np.median(np.abs(pooled)) < 0.1e-3
    assert rows[0]["onset_median_ms"] < 0.1
    assert rows[1]["onset_median_ms"] < 0.05 and rows[2]["onset_median_ms"] < 0.05
    # the reported SNR follows the injected one (it is measured against the
    # noise around the event, which the events' tails raise a little)
    for r in rows[1:]:
        assert r["snr_reported_median"] == pytest.approx(r["snr_db"], abs=2.5)


@pytest.mark.slow
def test_detection_table_0_to_20_db():
    rows = [score(snr, seeds=(0, 1, 2)) for snr in (0.0, 3.0, 6.0, 10.0, 15.0, 20.0)]
    _print(rows)
    rec = [r["recall"] for r in rows]
    assert rec[0] < 0.3  # at 0 dB an event is as strong as the noise: mostly missed
    assert all(b >= a - 0.02 for a, b in itertools.pairwise(rec))  # recall grows with SNR
    for r in rows[3:]:
        assert r["recall"] >= 0.9 and r["precision"] >= 0.9 and r["side"] >= 0.95, r
    for r in rows:
        assert r["precision"] >= 0.6, r  # false events stay few even where events are missed


def test_cycle_repeating_floor_does_not_trigger():
    # no events: only noise, tones, knock and combustion with a louder power
    # and exhaust stroke (+6 dB) in every cycle
    counts = {}
    for label, kw in (("floor", {}), ("no floor", {"min_cycles": 10**6})):
        n = 0
        s = make_synthetic(-300.0, seed=0, duration=0.7, hump_db=6.0)
        n += len(detect(s.rec, s.ca, **kw).events)
        counts[label] = n / 0.7
    print(f"\nfalse events per second: {counts}")
    assert counts["floor"] <= 8.0  # of 29 cycles a second
    assert counts["floor"] < counts["no floor"] / 3
