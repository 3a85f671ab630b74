"""Fitting lumped models to synthetic FRFs of known M, K, C: recovery,
uncertainty coverage, model choice, identifiability, bad input."""

import re
import warnings

import numpy as np
import pytest
from test_mobility_models import TRUTH

from slapsig.errors import FitError
from slapsig.mobility import FRF, MODELS, Frequency, MobilityFitWarning, fit_model, fit_modes, select_model

FREQ = Frequency.from_hz(np.geomspace(5, 2000, 400))
#: dense enough to resolve every resonance of TRUTH (>= 20 points in each half-power band)
DENSE = Frequency.from_hz(np.geomspace(2, 3000, 1500))


def noisy(name, rel=0.02, seed=0, freq=FREQ, params=None):
    """Model mobility with complex Gaussian noise of relative std ``rel`` (2 % noise)."""
    y = MODELS[name].mobility(freq, params or TRUTH[name])
    rng = np.random.default_rng(seed)
    n = (rng.standard_normal(y.size) + 1j * rng.standard_normal(y.size)) / np.sqrt(2)
    return FRF(freq, y * (1 + rel * n), "mobility", estimator="synthetic")


@pytest.mark.parametrize("name", list(MODELS))
def test_parameters_within_1_percent_at_2_percent_noise(name):
    worst = 0.0
    for seed in range(3):
        fit = fit_model(noisy(name, seed=seed, freq=DENSE), name, warn=False)
        for k, v in TRUTH[name].items():
            err = abs(fit.params[k] / v - 1)
            worst = max(worst, err)
            assert err < 0.01, (name, seed, k, fit.params[k], v)
        assert not fit.warnings
        assert 0.5 < fit.chi2_reduced / 0.0002 < 2  # relative weights: chi2/dof ~ (2 %)^2 / 2 per component
    print(f"{name}: worst parameter error {worst * 100:.2f} %")


@pytest.mark.parametrize(
    "name,freq",
    [
        ("series", Frequency.from_hz(np.geomspace(20, 2000, 200))),
        ("sdof", Frequency.from_hz(np.geomspace(20, 1000, 300))),
        ("2dof", Frequency.from_hz(np.geomspace(20, 1000, 500))),
        ("series-suspended", Frequency.from_hz(np.geomspace(5, 2000, 500))),
    ],
)
def test_uncertainty_covers_truth_at_stated_level(name, freq):
    """200 noise draws: the 95 % intervals from the Jacobian contain the truth 90-99 % of the time."""
    hits = {k: 0 for k in TRUTH[name]}
    n = 200
    for seed in range(n):
        fit = fit_model(noisy(name, seed=1000 + seed, freq=freq), name, warn=False)
        for e in fit.estimates:
            hits[e.name] += e.ci_low <= TRUTH[name][e.name] <= e.ci_high
    cover = {k: v / n for k, v in hits.items()}
    print(f"{name}: coverage of 95 % intervals:", cover)
    for k, c in cover.items():
        assert 0.90 <= c <= 0.99, (k, c)


def test_coherence_weighting_uses_random_error():
    """With a coherence that varies over frequency the fit uses sigma = |Y| eps
    (Bendat & Piersol) and reports chi2/dof ~ 1 when the noise matches it."""
    name = "series"
    y = MODELS[name].mobility(FREQ, TRUTH[name])
    coh = np.clip(0.999 - 0.5 * np.exp(-(((FREQ.hz - 300) / 60) ** 2)), 0, 1)
    n_avg = 10
    eps = np.sqrt((1 - coh) / (2 * n_avg * coh))
    rng = np.random.default_rng(5)
    yn = y * (1 + eps * (rng.standard_normal(y.size) + 1j * rng.standard_normal(y.size)))
    frf = FRF(FREQ, yn, "mobility", estimator="H1", coherence=coh, n_averages=n_avg)
    fit = fit_model(frf, name, warn=False)
    assert fit.weighting == "coherence"
    assert 0.8 < fit.chi2_reduced < 1.25
    for k, v in TRUTH[name].items():
        assert abs(fit.params[k] / v - 1) < 0.01
        assert abs(fit.params[k] / v - 1) < 4 * fit.estimate(k).rel_std


@pytest.mark.parametrize("name", ["sdof", "series", "2dof"])
def test_information_criterion_chooses_the_true_model(name):
    sel = select_model(noisy(name, seed=3))
    assert sel.best == name, sel.table()
    rows = {r["model"]: r for r in sel.table() if "bic" in r}
    assert rows[name]["chosen"]
    # the residuals of the chosen model are white-ish at the noise level
    best = sel.best_fit
    assert abs(np.mean(best.residuals.real)) < 0.2 * np.std(best.residuals.real)


def test_series_high_damping_warns_that_k_is_not_identifiable():
    p = dict(M=5.0, K=TRUTH["series"]["K"], C=2 * 0.8 * np.sqrt(5.0 * TRUTH["series"]["K"]))
    frf = noisy("series", params=p, seed=1)
    with pytest.warns(MobilityFitWarning, match="K is not identifiable"):
        fit = fit_model(frf, "series")
    assert any("zeta" in w for w in fit.warnings)
    # light damping: no such warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", MobilityFitWarning)
        fit_model(noisy("series", seed=1), "series")


def test_wrong_model_and_non_driving_point_warn():
    """A 3-parameter model on a two-mode FRF misses it by far more than the noise:
    lack of fit; a mobility of inverted sign is no passive driving point."""
    fit = fit_model(noisy("2dof", seed=2, freq=DENSE), "sdof", band_hz=(20, 2000), warn=False)
    assert fit.nrmse > 0.25
    assert any("lack of fit" in w for w in fit.warnings), fit.warnings
    frf = noisy("series", seed=2)
    flipped = FRF(frf.freq, -frf.values, "mobility")
    fit = fit_model(flipped, "series", warn=False)
    (note,) = [w for w in fit.warnings if "real part is negative" in w]
    assert int(re.match(r"series: (\d+) %", note).group(1)) > 80
    # the true model on the true sign: neither note
    fit = fit_model(frf, "series", warn=False)
    assert not [w for w in fit.warnings if "lack of fit" in w or "negative" in w]


def test_feature_outside_band_warns():
    frf = noisy("series", seed=2)
    fit = fit_model(frf, "series", band_hz=(500, 2000), warn=False)
    assert any("outside the fitted band" in w for w in fit.warnings)


def test_exponential_window_decay_is_removed_from_the_fitted_damping():
    """An FRF measured through an exponential window is H(sigma_w + j w); fitting with
    s = sigma_w + j w returns the physical damping, not the window's."""
    name = "sdof"
    sigma_w = 8.0  # 1/s: adds sigma_w / w_n = 0.8 % to zeta at 159 Hz
    y = MODELS[name].mobility(FREQ, TRUTH[name], window_decay=sigma_w)
    frf = FRF(FREQ, y, "mobility", window_decay=sigma_w)
    fit = fit_model(frf, name, warn=False)
    assert fit.params["c"] == pytest.approx(TRUTH[name]["c"], rel=1e-6)
    (res,) = [f for f in fit.features if f.kind == "resonance"]
    (app,) = [f for f in fit.apparent_features if f.kind == "resonance"]
    wn = 2 * np.pi * res.freq_hz
    assert app.damping_ratio * (2 * np.pi * app.freq_hz) == pytest.approx(res.damping_ratio * wn + sigma_w, rel=1e-6)
    # ignoring the window would have overestimated the damping by ~sigma_w / w_n
    naive = fit_model(FRF(FREQ, y, "mobility"), name, warn=False)
    assert naive.params["c"] > TRUTH[name]["c"] * 1.2


def test_fit_accepts_accelerance_and_converts():
    y = MODELS["sdof"].mobility(FREQ, TRUTH["sdof"])
    frf = FRF(FREQ, y * 1j * FREQ.rad_s, "accelerance")
    fit = fit_model(frf, "sdof", warn=False)
    assert fit.params["k"] == pytest.approx(TRUTH["sdof"]["k"], rel=1e-8)


def test_mode_by_mode_on_a_two_mode_frf():
    p = TRUTH["2dof"]
    freq = Frequency.from_hz(np.arange(20, 800, 0.5))
    frf = FRF(freq, MODELS["2dof"].mobility(freq, p), "mobility")
    modes = fit_modes(frf)
    expect = [f for f in MODELS["2dof"].features(p) if f.kind == "resonance"]
    assert len(modes) == 2
    for md, ft in zip(modes, expect, strict=True):
        assert md.freq_hz == pytest.approx(ft.freq_hz, rel=2e-3)
        assert md.damping_ratio == pytest.approx(ft.damping_ratio, rel=0.1)


@pytest.mark.parametrize(
    "band,match",
    [
        ((3000, 5000), "outside the data"),
        ((100, 9000), "beyond the data"),
        ((200, 100), "LO < HI"),
        (("a", 3), "two numbers"),
    ],
)
def test_bad_band(band, match):
    with pytest.raises(FitError, match=match):
        fit_model(noisy("sdof"), "sdof", band_hz=band)


def test_too_few_points_and_bad_weighting():
    with pytest.raises(FitError, match="usable frequencies"):
        fit_model(noisy("sdof"), "2dof", band_hz=(100, 103))
    with pytest.raises(FitError, match="coherence weighting needs"):
        fit_model(noisy("sdof"), "sdof", weighting="coherence")
    with pytest.raises(FitError, match="bootstrap over hits needs"):
        fit_model(noisy("sdof"), "sdof", bootstrap=10)


def test_lumped_overrides_for_the_model():
    """The seeds' reading: a series fit's M, K, C as the skirt's lumped mass and coupling."""
    fit = fit_model(noisy("series", seed=4), "series", warn=False)
    ov = fit.lumped_overrides("skirt")
    assert ov == {
        "lumped.skirt_mass": fit.params["M"],
        "lumped.skirt_stiffness": fit.params["K"],
        "lumped.skirt_damping": fit.params["C"],
    }
    from model.spec import load_engine

    spec = load_engine("honda-crf450r", overrides=ov)
    assert spec.lumped.skirt_mass == fit.params["M"] and spec.lumped.skirt_damping == fit.params["C"]
    with pytest.raises(FitError, match="'skirt' or 'block'"):
        fit.lumped_overrides("liner")
    with pytest.raises(FitError, match="come from the 'sdof' or 'series' model"):
        fit_model(noisy("2dof"), "2dof", warn=False).lumped_overrides("block")


def test_block_fit_drives_the_lumped_simulation():
    """A block impact test (mass on a spring-damper to the ground, as the lumped
    model's block) fitted with sdof and passed to model.simulation as overrides:
    the simulated block then rings at the fitted block's natural frequency."""
    from model.simulation import simulate

    block = dict(m=16.0, k=1.0e9, c=2 * 0.05 * np.sqrt(16.0 * 1.0e9))  # 1258 Hz, zeta 5 %
    fit = fit_model(
        noisy("sdof", params=block, seed=6, freq=Frequency.from_hz(np.geomspace(50, 5000, 800))), "sdof", warn=False
    )
    ov = fit.lumped_overrides("block")
    for key, name in (("mass", "m"), ("stiffness", "k"), ("damping", "c")):
        assert ov[f"lumped.block_{key}"] == pytest.approx(block[name], rel=0.01)
    res = simulate("honda-crf450r", mode="lumped", cycles=2, overrides=ov)
    used = res.summary["lumped"]["parameters"]
    assert (used["m_b"], used["k_b"], used["c_b"]) == (fit.params["m"], fit.params["k"], fit.params["c"])
    t = res.traces["time_s"].to_numpy()
    a = res.traces["block_accel_ts_m_s2"].to_numpy()
    spec = np.abs(np.fft.rfft(a * np.hanning(a.size)))
    f = np.fft.rfftfreq(a.size, float(np.median(np.diff(t))))
    sel = (f > 200) & (f < 4000)
    f_peak = f[sel][np.argmax(spec[sel])]
    fn = np.sqrt(fit.params["k"] / fit.params["m"]) / (2 * np.pi)
    assert f_peak == pytest.approx(fn, rel=0.03)  # the spec's own block rings at ~1.0 kHz


def _one_mode(zeta, df_hz=1.0, fn=460.4, seed=0):
    """A mode at ``fn`` (modal mass 2 kg) on lines ``df_hz`` apart, 0.5 % noise."""
    from slapsig.mobility.models import ModalSDOF

    freq = Frequency.from_hz(np.arange(300.0, 620.0, df_hz))
    m, k = 2.0, 2.0 * (2 * np.pi * fn) ** 2
    c = 2 * zeta * np.sqrt(k * m)
    y = ModalSDOF().evaluate(1j * freq.rad_s, np.array([m, k, c, 0.0, 0.0]))
    rng = np.random.default_rng(seed)
    return FRF(freq, y * (1 + 0.005 * rng.standard_normal(y.size)), "mobility", estimator="synthetic"), c


def test_damping_below_the_frequency_step_is_flagged_and_its_interval_widened():
    # half-power bandwidth 2 zeta fn = 0.2 Hz on 1 Hz lines (the UFF files): not resolved
    frf, c_true = _one_mode(zeta=0.2 / (2 * 460.4))
    (md,) = fit_modes(frf)
    assert md.fit is not None and not md.damping_resolved
    note = [w for w in md.fit.warnings if "half-power bandwidth" in w]
    assert len(note) == 1 and note[0].startswith("mode at 460.4 Hz") and "under 3 frequency lines" in note[0]
    c = md.fit.estimate("c")
    c_res = c.value * 3 * 1.0 / (2 * md.damping_ratio * md.freq_hz)  # the damping of a 3-line bandwidth
    assert c.ci_low == 0.0 and c.ci_high >= c_res * (1 - 1e-9) and c.std >= c_res / np.sqrt(12) * (1 - 1e-9)
    assert c.ci_low <= c_true <= c.ci_high
    assert md.damping_ratio_ci[0] == 0.0 and md.damping_ratio_ci[1] >= 3 * 1.0 / (2 * md.freq_hz) * (1 - 1e-9)
    # the same mode on lines 0.02 Hz apart (10 lines in the bandwidth): resolved, no note, a narrow interval
    fine, _ = _one_mode(zeta=0.2 / (2 * 460.4), df_hz=0.02)
    (ok,) = fit_modes(fine, band_hz=(455, 466))
    assert ok.damping_resolved and not any("half-power bandwidth" in w for w in ok.fit.warnings)
    assert ok.damping_ratio == pytest.approx(0.2 / (2 * 460.4), rel=0.02)
    assert ok.fit.estimate("c").rel_std < 0.05 and ok.damping_ratio_ci[0] > 0
    # fit_model alone warns too
    with pytest.warns(MobilityFitWarning, match="half-power bandwidth of 0.2"):
        fit_model(frf, "sdof", band_hz=(440, 480))
