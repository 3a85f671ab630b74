"""Crank-angle results on traces shaped like real ones: a pressure peak near
the cycle boundary, one mean speed for every command."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from synth_engine import Motion, engine_recording

from slapsig.crank.angle import crank_angle


class _Peaked:
    """A pressure trace whose peak lies ``peak_deg`` after firing TDC (a motored engine's lies before it)."""

    def __init__(self, peak_deg: float, width_deg: float = 25.0) -> None:
        self.peak_deg, self.width = peak_deg, width_deg

    def at(self, crank_deg):
        u = np.mod(np.asarray(crank_deg) - self.peak_deg + 360.0, 720.0) - 360.0
        return 1.0e5 + 30e5 * np.exp(-0.5 * (u / self.width) ** 2)


@pytest.mark.parametrize("peak_deg", [-2.0, 0.5, 17.0])
def test_peak_pressure_angle_is_found_around_firing_tdc(peak_deg):
    # a peak just before TDC lies in the previous cycle's last degrees: searched over [TDC, TDC + 720)
    # the next cycle's rising compression (at 718 deg) was taken for it
    # the index (shaft 100 deg) lies 210 deg after firing TDC (shaft 250 deg)
    rec, _ = engine_recording(Motion(3000.0), tdc_offset_deg=210.0, pressure=_Peaked(peak_deg), duration_s=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ca = crank_angle(rec)
    assert ca.tdc_source == "given" and ca.n_cycles >= 5
    np.testing.assert_allclose(ca.cycles["peak_pressure_deg"], peak_deg, atol=0.2)
    np.testing.assert_allclose(ca.cycles["peak_pressure_pa"], 31e5, rtol=1e-3)


def test_one_mean_speed_over_the_complete_cycles():
    # cycle-to-cycle speed variation of +-4 %: the mean of the per-cycle means differs from the mean speed
    motion = Motion(3000.0, fluct=((0.04, 0.37, 0.3),))
    rec, crank = engine_recording(motion, tdc_offset_deg=210.0, pressure=_Peaked(15.0), duration_s=0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ca = crank_angle(rec)
    tab = ca.cycles
    # independently: 720 deg per cycle over the time the true motion takes for the same cycles
    shaft = motion.theta(0.0) - crank(0.0)  # shaft angle at crank angle 0
    ends = np.array([720.0 * tab["cycle"].iloc[0], 720.0 * (tab["cycle"].iloc[-1] + 1)])
    t0, t1 = motion.time_of(ends + shaft)
    truth = 120.0 * len(tab) / (t1 - t0)
    assert ca.mean_rpm == pytest.approx(truth, rel=1e-5)
    assert abs(tab["mean_rpm"].mean() - truth) > 20 * abs(ca.mean_rpm - truth)  # a different definition


def test_info_and_analyse_report_the_same_mean_speed(tmp_path, capsys):
    import json

    from slapsig.cli import main

    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert main(["analyse", "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert info["crank_angle"]["speed_rpm"] == summary["crank_angle"]["mean_rpm"]
