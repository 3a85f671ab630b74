"""Seed 004 eqs 7-17 and the predicted signal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from model import acoustics as ac
from model.errors import ModelInputError
from model.spec import Structure

STRUCT = Structure(
    liner_density=2800.0,
    block_density=2753.0,
    liner_wave_speed=5042.0,
    liner_outer_diameter=0.1065,
    block_diameter=0.1385,
    liner_thickness=5.25e-3,
    block_thickness=16e-3,
    radiation_efficiency=0.9,
    air_density=1.2,
    air_sound_speed=343.0,
)


def test_transferred_energy_sign_and_average():
    f1, f2 = np.array([10.0, 10.0, 0.0]), np.array([30.0, 30.0, 5.0])
    h1, h2 = np.array([5e-6, 5e-6, 5e-6]), np.array([4e-6, 6e-6, 4e-6])
    w = ac.transferred_energy(f1, f2, h1, h2, squeezed_only=False)
    np.testing.assert_allclose(w, [20.0 * 1e-6, -20.0 * 1e-6, 2.5 * 1e-6])  # F_bar (h1 - h2), eq 7
    np.testing.assert_allclose(ac.transferred_energy(f1, f2, h1, h2), [2e-5, 0.0, 2.5e-6])  # "Null" when separating


def test_chain_of_eqs_8_to_14_reduces_to_closed_form():
    rng = np.random.default_rng(3)
    force = rng.uniform(1, 50, (6, 5))
    v = rng.uniform(1e-4, 0.2, (6, 5))
    area = 4e-6
    z = ac.impact_impedance(force, v)  # eq 14
    pv = ac.impact_power(force * v * 1e-6, 1e-6)  # W/dt with W = F v dt
    np.testing.assert_allclose(pv, z * v**2)  # eq 10
    eta = ac.attenuation(z, area, STRUCT)  # eq 13
    pa = eta * pv  # eq 8
    # eq 9 with eq 12: sigma rho_a c_a A_r v_r^2, v_r^2 = rho_v h_v A_v v_v^2 / (rho_r h_r A_r)
    a_r = 0.05
    vr2 = 2800 * 5.25e-3 * area * v**2 / (2753 * 16e-3 * a_r)
    np.testing.assert_allclose(pa, 0.9 * 1.2 * 343.0 * a_r * vr2, rtol=1e-12)
    np.testing.assert_allclose(ac.acoustic_power(v, area, STRUCT), pa, rtol=1e-12)
    # separating or unloaded elements radiate nothing, impedance undefined
    assert ac.acoustic_power(np.array([-0.1]), area, STRUCT)[0] == 0.0
    assert np.isnan(ac.impact_impedance(np.array([5.0]), np.array([-0.1]))[0])


def test_levels():
    assert ac.sound_power_level(1e-12) == pytest.approx(0.0)
    assert ac.sound_power_level(1.0) == pytest.approx(120.0)
    assert np.isnan(ac.sound_power_level(0.0))
    # hemisphere at 1 m: Lw + 10 log10(2 / 4 pi) = Lw - 7.98 dB
    assert ac.spl_at_distance(100.0, 1.0, 2.0) == pytest.approx(100.0 - 7.9818, abs=1e-4)
    assert ac.spl_at_distance(100.0, 2.0, 1.0) == pytest.approx(100.0 - 10 * np.log10(16 * np.pi))
    assert ac.combine_levels(np.array(90.0), np.array(90.0)) == pytest.approx(93.0103, abs=1e-4)
    assert ac.combine_levels(np.array(80.0), np.array(np.nan)) == pytest.approx(80.0)
    assert np.isnan(ac.combine_levels(np.array(np.nan), np.array(np.nan)))
    # eq 17 over elements equals the level of the summed power
    p = np.array([1e-6, 3e-5, 2e-4])
    assert ac.combine_levels(ac.sound_power_level(p), axis=0) == pytest.approx(ac.sound_power_level(p.sum()))
    assert ac.mean_square_pressure(94.0) == pytest.approx(1.0, rel=6e-3)  # 94 dB ~ 1 Pa rms
    with pytest.raises(ModelInputError):
        ac.spl_at_distance(90.0, 0.0)


def test_inverse_levels():
    # 1 Pa^2 is 20 log10(1 / 20e-6) = 93.98 dB; 1 W is 120 dB re 1 pW
    assert ac.spl_from_mean_square(1.0) == pytest.approx(93.9794, abs=1e-4)
    assert ac.sound_power(120.0) == pytest.approx(1.0)
    spl = np.array([40.0, 94.0, np.nan])
    np.testing.assert_allclose(ac.spl_from_mean_square(ac.mean_square_pressure(spl)), spl, rtol=1e-12)
    np.testing.assert_allclose(ac.sound_power_level(ac.sound_power(spl)), spl, rtol=1e-12)
    assert ac.sound_power(np.nan) == 0.0 and np.isnan(ac.spl_from_mean_square(0.0))


def test_predicted_signal_follows_the_envelope():
    fs = 50e3
    t = np.arange(int(2.5 * fs)) / fs
    ms = np.where((t > 0.1) & (t < 1.1), 4.0, 0.0) + np.where((t > 1.2) & (t < 2.2), 0.25, 0.0)
    y = ac.predicted_signal(ms, fs)
    assert y.shape == ms.shape
    # short-time mean square matches the predicted one (incoherent impulses add in energy;
    # ~1000 degrees of freedom per second of a ~1 kHz wide response: a few % scatter)
    seg = lambda a, b: np.mean(y[int(a * fs) : int(b * fs)] ** 2)  # noqa: E731
    assert seg(0.11, 1.1) == pytest.approx(4.0, rel=0.08)
    assert seg(1.21, 2.2) == pytest.approx(0.25, rel=0.08)
    assert seg(0.0, 0.1) < 1e-20  # nothing before the first impact (FFT round-off only)
    assert seg(2.3, 2.5) < 1e-4
    # most of its energy is inside the 450-3500 Hz analysis band
    sos = butter(4, [450, 3500], btype="band", fs=fs, output="sos")
    assert np.sum(sosfiltfilt(sos, y) ** 2) / np.sum(y**2) > 0.7
    np.testing.assert_array_equal(y, ac.predicted_signal(ms, fs))  # reproducible
    with pytest.raises(ModelInputError):
        ac.predicted_signal(-ms, fs)
    with pytest.raises(ModelInputError):
        ac.predicted_signal(ms, 5000.0)  # modes above Nyquist


def test_attenuation_is_capped_at_one_per_element():
    """Eq 13 exceeds 1 for nearly unloaded elements (Z = F/v tiny); with the
    element's impact power given, no element radiates more than it receives."""
    v = np.array([0.05, 0.05, 0.05, -0.05])
    force = np.array([100.0, 1e-5, 0.0, 10.0])
    area = 1.5e-5
    pv = force * np.maximum(v, 0.0)  # P_v = W/dt = F v (eqs 7, 10)
    free = ac.acoustic_power(v, area, STRUCT)
    eta = ac.attenuation(ac.impact_impedance(force, v), area, STRUCT)
    assert eta[0] < 1e-3 and eta[1] > 1.0  # eq 13 as printed
    capped = ac.acoustic_power(v, area, STRUCT, impact_power=pv)
    np.testing.assert_allclose(capped, [free[0], pv[1], 0.0, 0.0], rtol=1e-12)
    assert np.all(capped <= pv + 1e-300)


def test_ceiling_of_eqs_9_to_16_for_the_crf450r_is_far_below_the_papers_levels():
    """The numbers of model.acoustics' docstring: with seed 004 Table 1 and
    sigma = 1, a whole 60 deg x 32 mm skirt pad approaching at 0.2 m/s (the
    largest velocity of the paper's Fig 10) all the time radiates 8.9 mW,
    Lw 99.5 dB, 91.5 dB at 1 m over a hemisphere, whereas the paper's
    filtered 104.05 dB would need 0.85 m/s and its Fig 12's 140 dB 21 m/s."""
    from model.spec import load_engine

    spec = load_engine("honda-crf450r")
    st = spec.structure
    pad = spec.piston.skirt_length * np.radians(spec.piston.skirt_arc_deg) * spec.geometry.bore / 2
    assert pad == pytest.approx(1.608e-3, rel=1e-3)
    # written out from eqs 9 and 12 with Table 1 (rho 2800 / 2753 kg/m^3, thicknesses (106.5 - 96)/2
    # and (138.5 - 106.5)/2 mm) and air at 20 C
    ratio = 1.204 * 343.2 * (2800 * 0.00525) / (2753 * 0.016)
    pa = ac.acoustic_power(0.2, pad, st)
    assert pa == pytest.approx(ratio * pad * 0.04, rel=1e-12) and pa == pytest.approx(8.87e-3, rel=1e-3)
    lw = ac.sound_power_level(pa)
    assert lw == pytest.approx(99.48, abs=0.01)
    assert ac.spl_at_distance(lw, st.microphone_distance, 2.0) == pytest.approx(91.50, abs=0.01)
    for spl, v_needed in ((104.05, 0.848), (106.59, 1.137)):  # seed 004 section 8 filtered averages
        p_needed = ac.P_REF_W * 10 ** ((spl - 10 * np.log10(2 / (4 * np.pi))) / 10)
        assert np.sqrt(p_needed / (ratio * pad)) == pytest.approx(v_needed, rel=1e-3)
    assert np.sqrt(100.0 / (ratio * pad)) == pytest.approx(21.2, rel=1e-2)  # Lw 140 dB = 100 W
