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
