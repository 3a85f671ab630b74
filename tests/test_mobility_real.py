"""Mobility work on real measurements (../shared/real; skipped with a reason where absent):
pyFRF's five impact-hammer hits and pyuff's measured accelerances."""

import functools

import numpy as np
import pytest
from conftest import real_file

from slapsig.errors import FileFormatError
from slapsig.mobility import FRF, fit_model, fit_modes, measure_frf
from slapsig.mobility.io import is_frf_file, load_hit_array, read_frf_file

pytestmark = pytest.mark.real

PYFRF_MODES = (900.0, 2640.0, 3670.0)
UFF_PEAKS = (52, 142, 279, 460, 687, 959)


@pytest.fixture(scope="module")
def pyfrf():
    recs = [load_hit_array(real_file("pyfrf", f"measurements_{i}.npy")) for i in range(1, 6)]
    return measure_frf(recs, force="force", response="acceleration")


def _nearest(modes, f0):
    return min(modes, key=lambda md: abs(md.freq_hz - f0))


def test_pyfrf_five_hits_consistent_frf(pyfrf):
    m = pyfrf
    assert len(m.accepted) == 5 and not m.rejected
    assert [h.record for h in m.accepted] == [0, 1, 2, 3, 4]
    assert min(h.peak_force for h in m.accepted) > 60 and max(h.peak_force for h in m.accepted) < 95  # README: 69-89 N
    assert all(0.15e-3 < h.width_s < 0.4e-3 for h in m.accepted)  # README: pulse about 0.27 ms
    frf = m.frf
    f = frf.freq.hz
    H = frf.spectra.X / frf.spectra.F  # per-hit FRFs
    for f0 in PYFRF_MODES:
        sel = np.flatnonzero((f > 0.99 * f0) & (f < 1.01 * f0))
        i = sel[np.argmax(np.abs(frf.values[sel]))]
        assert abs(f[i] / f0 - 1) < 0.005, (f0, f[i])  # a peak of the averaged H1 there
        assert frf.coherence[i] > 0.999
        # every hit gives the same FRF at the mode: magnitude within 3 %, phase within 3 deg
        assert np.max(np.abs(np.abs(H[:, i]) / np.abs(frf.values[i]) - 1)) < 0.03
        assert np.max(np.abs(np.degrees(np.angle(H[:, i] / frf.values[i])))) < 3.0
    band = (f > 300) & (f < 5000)
    assert np.median(frf.coherence[band]) > 0.995


def test_pyfrf_modes_fitted_and_repeatable(pyfrf):
    modes = fit_modes(pyfrf.frf, band_hz=(300, 5000))
    for f0 in PYFRF_MODES:
        md = _nearest(modes, f0)
        assert md.fit is not None and abs(md.freq_hz / f0 - 1) < 0.005, (f0, md.freq_hz)
        assert 1e-5 < md.damping_ratio < 0.01
        # the same mode from each hit alone (same band and model): natural frequency within 0.05 %
        fn = []
        for i in range(5):
            fi = FRF(pyfrf.frf.freq, pyfrf.frf.spectra.X[i] / pyfrf.frf.spectra.F[i], "accelerance")
            one = fit_model(fi, md.fit.model, band_hz=md.band_hz, warn=False)
            (res,) = [ft for ft in one.features if ft.kind == "resonance"]
            fn.append(res.freq_hz)
        assert np.max(np.abs(np.array(fn) / md.freq_hz - 1)) < 5e-4, fn


@functools.cache
def _uff_modes(point):
    path = real_file("uff", f"meas_point_{point}.txt")
    assert is_frf_file(path)
    (frf,) = read_frf_file(path, df_hz=1.0, kind="accelerance")
    return frf, fit_modes(frf, band_hz=(10, 1000))


@pytest.mark.parametrize("point", [1, 2, 3])
def test_uff_measured_accelerances_fitted_mode_by_mode(point):
    frf, modes = _uff_modes(point)
    assert len(frf.freq) == 1001 and frf.freq.hz[-1] == 1000.0
    # every mode the README lists is found at every point, 460 Hz at point 2 too (36 dB above its floor, though
    # at 5 % of the largest peak on a linear scale: a relative threshold there missed it), and nothing else
    found = sorted(round(md.peak_hz) for md in modes)
    assert found == list(UFF_PEAKS), found
    for q in UFF_PEAKS:
        md = min(modes, key=lambda m: abs(m.peak_hz - q))
        assert abs(md.peak_hz - q) <= 1
        assert md.fit is not None
        assert abs(md.freq_hz - md.peak_hz) < 1.0  # within the 1 Hz line spacing
        assert 0 < md.damping_ratio < 0.01
        assert md.fit.nrmse < 0.3
    # every note of a mode fit names its mode (the 1 Hz lines leave the damping of some unresolved)
    notes = [w for md in modes if md.fit is not None for w in md.fit.warnings]
    for md in modes:
        for w in md.fit.warnings if md.fit is not None else ():
            assert w.startswith(f"mode at {md.freq_hz:.5g} Hz"), w
    if point == 3:
        assert any("c reached its bound" in w or "c is poorly identified" in w for w in notes), notes


def test_uff_points_agree_on_natural_frequencies():
    sets = [{round(md.peak_hz): md for md in _uff_modes(point)[1]} for point in (1, 2, 3)]
    for q in (142, 279, 687, 959):
        fn = [s[q].freq_hz for s in sets]
        assert np.ptp(fn) < 0.1, (q, fn)  # one structure: the same modes at every reference point
        zeta = [s[q].damping_ratio for s in sets]
        assert max(zeta) / min(zeta) < 3, (q, zeta)


def test_uff_time_record_is_not_an_frf_file():
    assert not is_frf_file(real_file("uff", "Sample_UFF58_ascii.uff"))
    with pytest.raises(FileFormatError, match="no FRF records"):
        read_frf_file(real_file("uff", "Sample_UFF58_ascii.uff"))


@pytest.mark.parametrize("point", [1, 2, 3])
def test_uff_damping_below_the_1_hz_step_is_flagged(point):
    """The measured modes' half-power bandwidths (0.01-0.3 Hz) are under 3 of the file's 1 Hz lines: each
    mode says its damping is not resolved, and its interval reaches the 3-line bound."""
    _, modes = _uff_modes(point)
    for md in modes:
        bw = 2 * md.damping_ratio * md.freq_hz
        assert bw < 3.0 and not md.damping_resolved, (md.freq_hz, bw)
        assert any("under 3 frequency lines" in w for w in md.fit.warnings)
        assert md.damping_ratio_ci[0] == 0.0 and md.damping_ratio_ci[1] >= 3.0 / (2 * md.freq_hz) * (1 - 1e-9)
        assert md.fit.estimate("c").rel_std > 1.0  # not the +-3-18 % the unresolved fit alone claims
