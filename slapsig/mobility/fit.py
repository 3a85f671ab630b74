"""Fitting lumped models to a mobility: rational start, complex nonlinear
least squares on log-parameters, uncertainty, model choice.

Procedure of :func:`fit_model`:

1. The FRF is converted to mobility (dividing by s in the frequency domain)
   and cut to the band.  Each point gets a standard deviation: from the
   coherence and the number of averages (Bendat & Piersol; "coherence"
   weighting, see :func:`_point_sigma`), or sigma_k = |Y_k| (relative
   errors; "uniform").
2. A linear rational least-squares fit with the model's polynomial structure
   (Levy / Sanathanan-Koerner, :mod:`~slapsig.mobility.rational`) gives the
   physical start values.
3. Complex nonlinear least squares (scipy.optimize.least_squares, trust
   region with bounds) on log-parameters minimises
   sum |(Y_model(s_k) - Y_k) / sigma_k|^2 over real and imaginary parts,
   with s_k = sigma_w + j omega_k so that an exponential window's added
   damping is removed from the fitted damping exactly.  With relative
   errors a second pass replaces |Y_k| in sigma_k by the fitted |Y| (so
   that the noise in the weights does not bias the fit).
4. Covariance s^2 (J^T J)^-1 of the log-parameters from the Jacobian at the
   solution (s^2 the reduced chi-square), confidence intervals exp(x +- z sd)
   on the log scale; optionally a bootstrap over hits.
5. Warnings where a parameter is not identifiable: model-specific physics
   (e.g. K of the series model when zeta > 0.5, features outside the band),
   large relative uncertainty, near-perfect correlation, or a bound reached.

:func:`select_model` fits several models on the same band and weights and
ranks them by AIC or BIC (Gaussian likelihood with unknown variance).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from slapsig.errors import FitError, MobilityFitWarning
from slapsig.mobility.conversions import convert
from slapsig.mobility.frequency import Frequency, as_frequency
from slapsig.mobility.frf import ESTIMATORS, FRF, estimate
from slapsig.mobility.models import Feature, LumpedModel, ModalSDOF, get_model
from slapsig.mobility.rational import rational_fit
from slapsig.progress import progress

__all__ = [
    "MobilityFitWarning",
    "ParameterEstimate",
    "BootstrapResult",
    "FitResult",
    "ModelSelection",
    "fit_model",
    "select_model",
    "check_band",
    "bootstrap_hits",
    "fit_modes",
    "mode_peaks",
    "ModeFit",
    "RESOLVED_LINES",
]

#: Floor on the normalised random error so that points of coherence ~1 do not dominate.
EPS_FLOOR = 1e-3
#: Relative standard deviation above which a parameter is reported as poorly identified.
REL_STD_WARN = 0.25
#: Lack of fit: chi2/dof above this (coherence weighting: the misfit is twice the
#: random error or more) together with an rms relative misfit above NRMSE_WARN.
CHI2_WARN = 4.0
NRMSE_WARN = 0.25
#: A resonance whose half-power bandwidth 2 zeta f_n spans fewer frequency
#: lines than this has its damping unresolved: the lines sample the peak too
#: coarsely for its width (the magnitude of a line then depends on where it
#: falls on the peak, not on the damping); three lines are the fewest that
#: put one on each flank and one near the top.
RESOLVED_LINES = 3.0
#: Share of the measured mobility's real part (weighted by |Re Y|, each line the
#: median of its neighbours) that may be negative before the FRF is called no
#: passive driving-point mobility (2 % noise on a lightly damped series model: ~0.12).
NEGATIVE_REAL_WARN = 0.25


def _one_blas_thread(func):
    """Run ``func`` with BLAS limited to one thread (threadpoolctl, when
    installed): the fits solve many small least-squares problems, for which
    a multi-threaded BLAS is slower, and on a loaded machine up to 100x."""
    import functools

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # optional: only speed depends on it
            return func(*args, **kwargs)
        with threadpool_limits(1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted parameter with its uncertainty (SI units).

    ``std`` is the delta-method standard deviation from the Jacobian;
    ``ci_low``/``ci_high`` the confidence interval (level of the fit) on the
    log scale; ``boot_*`` the bootstrap-over-hits counterparts (NaN without).
    """

    name: str
    unit: str
    value: float
    std: float
    ci_low: float
    ci_high: float
    boot_std: float = float("nan")
    boot_ci_low: float = float("nan")
    boot_ci_high: float = float("nan")

    @property
    def rel_std(self) -> float:
        return abs(self.std / self.value) if self.value else float("inf")


@dataclass(frozen=True, eq=False)
class BootstrapResult:
    """Parameters refitted to FRFs of resampled hits: samples (n_boot, n_params)."""

    samples: np.ndarray
    n_hits: int
    n_failed: int


@dataclass(frozen=True, eq=False)
class FitResult:
    """A model fitted to a mobility.

    Attributes
    ----------
    model : LumpedModel
    params : dict
        Fitted parameters in SI units.
    estimates : tuple of ParameterEstimate
    covariance_log : ndarray
        Covariance of the fitted (log) parameters.
    correlation : ndarray
    freq : Frequency
        The fitted frequencies.
    measured, fitted : complex ndarray
        Measured and model mobility at s = sigma_w + j omega.
    sigma : ndarray
        Standard deviation assumed for each point (final pass).
    residuals : complex ndarray
        (fitted - measured) / sigma.
    rss, chi2_reduced : float
        Weighted residual sum of squares and its value per degree of freedom.
    nrmse : float
        RMS of |fitted - measured| / |measured|.
    aic, bic : float
        Information criteria on the data-weighted residuals (comparable
        between models fitted to the same FRF, band and weighting).
    band_hz : (float, float)
    weighting : str
    window_decay : float
    confidence : float
    start : dict
        The rational-fit start values.
    features : tuple of Feature
        Resonances and anti-resonances of the fitted model (physical damping,
        window corrected).
    apparent_features : tuple of Feature
        The same as they appear in the windowed measurement (poles and zeros
        shifted by -sigma_w).
    warnings : tuple of str
    bootstrap : BootstrapResult or None
    """

    model: LumpedModel
    params: dict[str, float]
    estimates: tuple[ParameterEstimate, ...]
    covariance_log: np.ndarray
    correlation: np.ndarray
    freq: Frequency
    measured: np.ndarray
    fitted: np.ndarray
    sigma: np.ndarray
    residuals: np.ndarray
    rss: float
    chi2_reduced: float
    nrmse: float
    aic: float
    bic: float
    band_hz: tuple[float, float]
    weighting: str
    window_decay: float
    confidence: float
    start: dict[str, float]
    features: tuple[Feature, ...]
    apparent_features: tuple[Feature, ...]
    warnings: tuple[str, ...] = ()
    bootstrap: BootstrapResult | None = field(default=None, repr=False)

    @property
    def lack_of_fit(self) -> bool:
        """The model misses the FRF beyond its noise (the lack-of-fit note)."""
        return _lacks_fit(self.nrmse, self.chi2_reduced, self.weighting)

    @property
    def n_points(self) -> int:
        return len(self.freq)

    @property
    def n_params(self) -> int:
        return len(self.params)

    def estimate(self, name: str) -> ParameterEstimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise FitError(f"model {self.model.name!r} has no parameter {name!r}; parameters: {', '.join(self.params)}")

    def mobility(self, freq: Frequency | None = None, *, freq_hz=None) -> np.ndarray:
        """The fitted model's physical mobility (no window) at ``freq``."""
        return self.model.mobility(as_frequency(freq, freq_hz=freq_hz), self.params)

    def lumped_overrides(self, part: str) -> dict[str, float]:
        """Engine-spec overrides ``lumped.<part>_mass``, ``_stiffness``,
        ``_damping`` for :func:`model.simulation.simulate` (``mode="lumped"``);
        ``part`` is "skirt" or "block".

        From the ``sdof`` model (m, k, c), the lumped model's own structure:
        its block is a mass on a spring-damper to the ground, and its piston
        with the block held is a mass on the skirt coupling.  From the seeds'
        ``series`` model (M, K, C), the seeds' reading (seed 001 eq 7 fed with
        the mobility's M, K, C): K, C then stand for a spring-damper between
        the struck point and M, not to the ground.
        """
        names = {"sdof": ("m", "k", "c"), "series": ("M", "K", "C")}
        if self.model.name not in names:
            raise FitError(f"lumped overrides come from the 'sdof' or 'series' model; this fit is {self.model.name!r}")
        if part not in ("skirt", "block"):
            raise FitError(f"part {part!r}: expected 'skirt' or 'block'")
        m, k, c = (self.params[n] for n in names[self.model.name])
        return {f"lumped.{part}_mass": m, f"lumped.{part}_stiffness": k, f"lumped.{part}_damping": c}

    def summary(self) -> dict:
        """Plain-data summary for JSON."""
        return {
            "model": self.model.name,
            "title": self.model.title,
            "parameters": {
                e.name: {
                    "value": e.value,
                    "unit": e.unit,
                    "std": e.std,
                    "rel_std": e.rel_std,
                    f"ci{int(round(self.confidence * 100))}": [e.ci_low, e.ci_high],
                    "bootstrap_std": e.boot_std,
                    "bootstrap_ci": [e.boot_ci_low, e.boot_ci_high],
                }
                for e in self.estimates
            },
            "correlation": self.correlation.tolist(),
            "fit_quality": {
                "n_points": self.n_points,
                "n_params": self.n_params,
                "rss": self.rss,
                "chi2_reduced": self.chi2_reduced,
                "nrmse": self.nrmse,
                "aic": self.aic,
                "bic": self.bic,
            },
            "band_hz": list(self.band_hz),
            "weighting": self.weighting,
            "window_decay_1_s": self.window_decay,
            "start": self.start,
            "features": [
                {"kind": f.kind, "freq_hz": f.freq_hz, "damping_ratio": f.damping_ratio} for f in self.features
            ],
            "apparent_features": [
                {"kind": f.kind, "freq_hz": f.freq_hz, "damping_ratio": f.damping_ratio} for f in self.apparent_features
            ],
            "bootstrap": None
            if self.bootstrap is None
            else {
                "n_resamples": int(self.bootstrap.samples.shape[0]),
                "n_hits": self.bootstrap.n_hits,
                "n_failed": self.bootstrap.n_failed,
            },
            "warnings": list(self.warnings),
        }


# -- helpers -------------------------------------------------------------


def check_band(frf: FRF, band_hz: tuple[float, float] | None) -> tuple[float, float]:
    """Validate a fitting band against the FRF's frequencies; default: all of
    them above 0 Hz."""
    f = frf.freq.hz
    fpos = f[f > 0]
    if fpos.size == 0:
        raise FitError("the FRF has no frequencies above 0 Hz")
    if band_hz is None:
        return float(fpos[0]), float(fpos[-1])
    try:
        lo, hi = (float(band_hz[0]), float(band_hz[1]))
    except (TypeError, ValueError, IndexError):
        raise FitError(f"band {band_hz!r}: expected two numbers LO HI in Hz") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise FitError(f"band {lo:g}-{hi:g} Hz: expected 0 <= LO < HI")
    if lo >= fpos[-1] or hi <= fpos[0]:
        raise FitError(
            f"band {lo:g}-{hi:g} Hz lies outside the data ({fpos[0]:g}-{fpos[-1]:g} Hz); choose a band inside it"
        )
    if hi > f[-1] * (1 + 1e-9):
        raise FitError(
            f"band {lo:g}-{hi:g} Hz reaches beyond the data ({fpos[0]:g}-{f[-1]:g} Hz); choose a band inside it"
        )
    return lo, hi


#: Lines on each side whose median noise level weights a line (the line itself excluded).
NEIGHBOURS = 4


def _neighbour_median(v: np.ndarray, half: int = NEIGHBOURS) -> np.ndarray:
    """Median of the ``half`` values on each side of every entry, the entry itself excluded."""
    from numpy.lib.stride_tricks import sliding_window_view

    pad = np.concatenate([np.full(half, np.nan), v, np.full(half, np.nan)])
    win = sliding_window_view(pad, 2 * half + 1)
    win = np.delete(win, half, axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows stay NaN
        return np.nanmedian(win, axis=1)


def _point_sigma(frf: FRF, y: np.ndarray, keep: np.ndarray, weighting: str) -> tuple[np.ndarray | None, str]:
    """Standard deviation of each component (real, imaginary) of each point, or
    None for relative (uniform) weighting; and the weighting used.

    From the coherence: the noise-to-force ratio q = |Y|^2 (1 - g^2)/g^2
    (= S_nn/S_ff, Bendat & Piersol 2010, sec. 9.3) of the neighbouring lines
    (median, the line itself excluded: the coherence estimated from the same
    averages correlates with the error of that line, which would bias a fit
    weighted by it), per component sqrt(q / (2 n_d)).
    """
    if weighting not in ("auto", "coherence", "uniform"):
        raise FitError(f"weighting {weighting!r}: expected 'auto', 'coherence' or 'uniform'")
    if weighting != "uniform" and frf.coherence is not None and frf.n_averages >= 2:
        g2 = np.clip(frf.coherence, 1e-6, 1.0 - 1e-12)
        a2 = np.abs(y) ** 2
        q = _neighbour_median(np.where(np.isfinite(a2), a2 * (1.0 - g2) / g2, np.nan))
        floor = (EPS_FLOOR**2) * 2.0 * _neighbour_median(np.where(np.isfinite(a2), a2, np.nan))
        q = np.fmax(q, floor)
        sigma = np.sqrt(q / (2.0 * frf.n_averages))[keep]
        if np.all(np.isfinite(sigma)) and np.all(sigma > 0):
            return sigma, "coherence"
        if weighting == "coherence":
            raise FitError("the coherence gives no usable noise level in this band; use weighting='uniform'")
    if weighting == "coherence":
        raise FitError(
            "coherence weighting needs an FRF estimated from two or more averages with coherence; "
            "use weighting='uniform'"
        )
    return None, "uniform"


class _Problem:
    """Transforms between parameters and the optimiser's variables."""

    def __init__(self, model: LumpedModel, s: np.ndarray, y: np.ndarray, scale_lin: np.ndarray):
        self.model = model
        self.s = s
        self.y = y
        self.pos = np.array([p.positive for p in model.parameters])
        self.scale_lin = scale_lin

    def to_x(self, p: np.ndarray) -> np.ndarray:
        return np.where(self.pos, np.log(np.where(self.pos, p, 1.0)), p / self.scale_lin)

    def to_p(self, x: np.ndarray) -> np.ndarray:
        return np.where(self.pos, np.exp(np.where(self.pos, x, 0.0)), x * self.scale_lin)

    def residual(self, x: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        e = (self.model.evaluate(self.s, self.to_p(x)) - self.y) / sigma
        return np.concatenate([e.real, e.imag])

    def jacobian(self, x: np.ndarray, sigma: np.ndarray, h: float = 1e-6) -> np.ndarray:
        cols = []
        for i in range(x.size):
            dx = np.zeros_like(x)
            dx[i] = h
            cols.append((self.residual(x + dx, sigma) - self.residual(x - dx, sigma)) / (2 * h))
        return np.stack(cols, axis=1)


def _solve(prob: _Problem, x0: np.ndarray, sigma: np.ndarray, lb: np.ndarray, ub: np.ndarray, max_nfev: int = 200):
    x0 = np.clip(x0, lb + 1e-9, ub - 1e-9)
    return optimize.least_squares(
        prob.residual,
        x0,
        args=(sigma,),
        bounds=(lb, ub),
        method="trf",
        x_scale=1.0,
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=max_nfev,
    )


def _starts(model: LumpedModel, s, y, w, fhz) -> list[np.ndarray]:
    out = []
    try:
        rf = rational_fit(
            s,
            y,
            num_degree=model.num_degree,
            den_degree=model.den_degree,
            num_zero=model.num_zero,
            den_zero=model.den_zero,
            weights=w,
        )
        p0 = model.from_rational(rf.num, rf.den)
        if p0 is not None and np.all(np.isfinite(p0)):
            out.append(p0)
    except (FitError, np.linalg.LinAlgError, ValueError, ZeroDivisionError, FloatingPointError):
        pass
    try:
        ph = model.heuristic_start(fhz, y)
    except (ValueError, ZeroDivisionError, FloatingPointError, IndexError):
        ph = None
    if ph is not None and np.all(np.isfinite(ph)) and np.all(ph[[p.positive for p in model.parameters]] > 0):
        out.append(ph)
    return out


def _info_criteria(rss: float, n: int, k: int) -> tuple[float, float]:
    if rss <= 0 or n <= 0:
        return float("-inf"), float("-inf")
    ll = n * np.log(rss / n)
    return float(ll + 2 * k), float(ll + k * np.log(n))


# -- the fit ---------------------------------------------------------------


@_one_blas_thread
def fit_model(
    frf: FRF,
    model: str | LumpedModel = "series",
    *,
    band_hz: tuple[float, float] | None = None,
    weighting: str = "auto",
    start: Mapping[str, float] | None = None,
    bounds_factor: float = 1e3,
    confidence: float = 0.95,
    bootstrap: int = 0,
    seed: int | None = 0,
    warn: bool = True,
) -> FitResult:
    """Fit a lumped model to an FRF (any kind; fitted as mobility).

    Parameters
    ----------
    frf : FRF
    model : str or LumpedModel
        ``"sdof"``, ``"series"``, ``"series-suspended"``, ``"2dof"`` (see
        :mod:`~slapsig.mobility.models`).
    band_hz : (lo, hi), optional
        Fitting band in Hz (default: all frequencies above 0).
    weighting : {"auto", "coherence", "uniform"}
        ``auto`` uses the coherence when the FRF has two or more averages.
    start : dict, optional
        Start values (SI) instead of the rational fit.
    bounds_factor : float
        Positive parameters are bounded to [start / f, start * f].
    confidence : float
        Level of the confidence intervals.
    bootstrap : int
        Number of bootstrap resamples over hits (needs per-hit spectra).
    warn : bool
        Also issue the identifiability notes as :class:`MobilityFitWarning`.

    Raises
    ------
    FitError
        Band outside the data, too few points, no start found, or no converged fit.
    """
    m = get_model(model)
    d = _fit_data(frf, m, band_hz, weighting)
    lo, hi = d.band
    prob = d.problem
    starts = [m.pack(start)] if start is not None else _starts(m, d.s, d.y, 1.0 / d.sigma_data, d.fhz)
    if not starts:
        raise FitError(
            f"no start values found for model {m.name!r} in {lo:g}-{hi:g} Hz; give start=... "
            "or choose a band that shows the model's features"
        )
    sol, lb, ub, p0, sigma = _best_solution(m, d, starts, bounds_factor)
    x = sol.x
    p = prob.to_p(x)
    r = prob.residual(x, sigma)
    rss = float(r @ r)
    chi2 = rss / max(2 * d.n - d.k, 1)
    cov, sd, corr, notes = _covariance(m, prob, x, sigma, chi2)
    estimates = _estimates(m, p, sd, d.scale_lin, confidence)
    notes += m.identifiability(p, (lo, hi))
    notes += _identifiability_notes(m, estimates, x, lb, ub, sd, corr)
    feats = tuple(m.features(p))
    unresolved, estimates = _unresolved_damping(m, feats, estimates, d.fhz)
    notes += unresolved
    fitted = m.evaluate(d.s, p)
    y = d.y
    nrmse = float(np.sqrt(np.mean(np.abs((fitted - y) / y) ** 2)))
    notes += _fit_quality_notes(m, y, chi2, nrmse, d.weighting)
    rd = (fitted - y) / d.sigma_data
    aic, bic = _info_criteria(float(np.sum(rd.real**2 + rd.imag**2)), 2 * d.n, d.k)
    sw = frf.window_decay
    result = FitResult(
        model=m,
        params=m.unpack(p),
        estimates=tuple(estimates),
        covariance_log=cov,
        correlation=corr,
        freq=Frequency.from_hz(d.fhz),
        measured=y,
        fitted=fitted,
        sigma=sigma,
        residuals=(fitted - y) / sigma,
        rss=rss,
        chi2_reduced=chi2,
        nrmse=nrmse,
        aic=aic,
        bic=bic,
        band_hz=(lo, hi),
        weighting=d.weighting,
        window_decay=sw,
        confidence=confidence,
        start=m.unpack(p0),
        features=feats,
        apparent_features=tuple(_shift_features(feats, sw)),
        warnings=tuple(dict.fromkeys(notes)),
    )
    if bootstrap:
        result = bootstrap_hits(result, frf, n_boot=bootstrap, seed=seed)
    if warn:
        for note in result.warnings:
            warnings.warn(note, MobilityFitWarning, stacklevel=2)
    return result


@dataclass(frozen=True)
class _FitData:
    """The points a fit uses: the band's mobility, its noise and the scaled problem."""

    band: tuple[float, float]
    fhz: np.ndarray
    s: np.ndarray
    y: np.ndarray
    n: int
    k: int
    sigma_abs: np.ndarray | None
    sigma_data: np.ndarray
    weighting: str
    scale_lin: np.ndarray
    problem: _Problem


def _fit_data(frf: FRF, m: LumpedModel, band_hz, weighting: str) -> _FitData:
    """Mobility in the band (finite, non-zero lines above 0 Hz), the noise of
    each point (:func:`_point_sigma`) and the problem's parameter scales."""
    lo, hi = check_band(frf, band_hz)
    y_all = frf.to("mobility")
    f = y_all.freq.hz
    keep = (f >= lo) & (f <= hi) & (f > 0) & np.isfinite(y_all.values) & (np.abs(y_all.values) > 0)
    n = int(np.count_nonzero(keep))
    k = len(m.parameters)
    if 2 * n <= k + 1:
        raise FitError(
            f"band {lo:g}-{hi:g} Hz holds {n} usable frequencies; model {m.name!r} with {k} "
            "parameters needs more: widen the band"
        )
    s = y_all.s[keep]
    y = y_all.values[keep]
    sigma_abs, used_weighting = _point_sigma(frf, y_all.values, keep, weighting)
    scale_lin = np.full(k, float(np.median(np.abs(y))))
    for i, par in enumerate(m.parameters):
        if not par.positive:  # residual terms: scale by the typical |Y| times the band's s
            scale_lin[i] *= float(np.median(np.abs(s))) ** (1 if par.unit == "1/kg" else -1)
    return _FitData(
        band=(lo, hi),
        fhz=f[keep],
        s=s,
        y=y,
        n=n,
        k=k,
        sigma_abs=sigma_abs,
        sigma_data=np.abs(y) if sigma_abs is None else sigma_abs,
        weighting=used_weighting,
        scale_lin=scale_lin,
        problem=_Problem(m, s, y, scale_lin),
    )


def _best_solution(m: LumpedModel, d: _FitData, starts: list[np.ndarray], bounds_factor: float):
    """The least-squares solution of the best start (lowest cost) with its
    bounds and start, and the point sigmas of the final pass."""
    prob = d.problem
    best = None
    for p0 in starts:
        x0 = prob.to_x(p0)
        width = np.where(prob.pos, np.log(bounds_factor), np.inf)
        lb, ub = x0 - width, x0 + width
        try:
            sol = _solve(prob, x0, d.sigma_data, lb, ub)
        except (ValueError, FloatingPointError):
            continue
        if np.all(np.isfinite(sol.fun)) and (best is None or sol.cost < best[0].cost):
            best = (sol, lb, ub, p0)
    if best is None:
        raise FitError(f"the fit of model {m.name!r} in {d.band[0]:g}-{d.band[1]:g} Hz did not converge")
    sol, lb, ub, p0 = best
    sigma = d.sigma_data
    if d.sigma_abs is None:
        # relative errors: a second pass with sigma from the fitted |Y| instead
        # of the noisy |Y_k| (which would favour points that noise made small)
        sigma = np.abs(m.evaluate(d.s, prob.to_p(sol.x)))
        sol2 = _solve(prob, sol.x, sigma, lb, ub)
        if np.all(np.isfinite(sol2.fun)):
            sol = sol2
    return sol, lb, ub, p0, sigma


def _covariance(m: LumpedModel, prob: _Problem, x: np.ndarray, sigma: np.ndarray, chi2: float):
    """Covariance of the optimiser's variables from the Jacobian, their
    standard deviations and correlations, and a note where it is singular."""
    J = prob.jacobian(x, sigma)
    jtj = J.T @ J
    notes: list[str] = []
    try:
        cov = np.linalg.inv(jtj) * chi2
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0):
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(jtj) * chi2
        notes.append(f"{m.name}: the Jacobian is singular: some parameters are not identifiable from this FRF")
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    return cov, sd, corr, notes


def _estimates(m: LumpedModel, p: np.ndarray, sd: np.ndarray, scale_lin: np.ndarray, confidence: float):
    """Values, standard deviations and confidence intervals (log-normal for
    positive parameters, whose variables are logarithms)."""
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    estimates = []
    for i, par in enumerate(m.parameters):
        if par.positive:
            std = p[i] * sd[i]
            half = min(z * sd[i], 300.0)  # keep the interval finite for unidentified parameters
            ci = (p[i] * np.exp(-half), p[i] * np.exp(half))
        else:
            std = sd[i] * scale_lin[i]
            ci = (p[i] - z * std, p[i] + z * std)
        estimates.append(ParameterEstimate(par.name, par.unit, float(p[i]), float(std), float(ci[0]), float(ci[1])))
    return estimates


def line_spacing(fhz: np.ndarray, at_hz: float) -> float:
    """Spacing of the frequency lines ``fhz`` near ``at_hz``, Hz (NaN for fewer than two lines)."""
    if fhz.size < 2:
        return float("nan")
    mid = 0.5 * (fhz[1:] + fhz[:-1])
    return float(np.interp(at_hz, mid, np.diff(fhz)))


def _unresolved_damping(m: LumpedModel, feats, estimates: list, fhz: np.ndarray) -> tuple[list[str], list]:
    """Notes on resonances whose half-power bandwidth spans fewer than
    :data:`RESOLVED_LINES` frequency lines, and the estimates with the
    damping's uncertainty widened where the model has one resonance and one
    damping parameter (``c`` or ``C``, proportional to the bandwidth at a
    given mass): the data then bound the damping only from above, by the
    damping of a bandwidth of that many lines, ``c_res``, so its interval
    becomes [0, max(c_res, upper limit)] and its standard deviation at least
    that of a uniform distribution on [0, c_res], ``c_res / sqrt(12)``."""
    res = [ft for ft in feats if ft.kind == "resonance" and np.isfinite(ft.damping_ratio)]
    notes = []
    narrow = []
    for ft in res:
        bw = 2.0 * ft.damping_ratio * ft.freq_hz  # half-power bandwidth, Hz
        df = line_spacing(fhz, ft.freq_hz)
        if np.isfinite(df) and bw < RESOLVED_LINES * df:
            narrow.append((ft, bw))
            notes.append(
                f"{m.name}: the resonance at {ft.freq_hz:.5g} Hz has a half-power bandwidth of {bw:.3g} Hz, under "
                f"{RESOLVED_LINES:g} frequency lines ({df:.3g} Hz apart): its damping is not resolved, only bounded "
                f"(zeta <= {RESOLVED_LINES * df / (2.0 * ft.freq_hz):.3g}); its uncertainty is widened to that bound; "
                "measure with a finer frequency step (longer records) to resolve it"
            )
    damping = [i for i, e in enumerate(estimates) if e.name in ("c", "C")]
    if len(res) != 1 or len(narrow) != 1 or len(damping) != 1:
        return notes, estimates
    ft, bw = narrow[0]
    i = damping[0]
    e = estimates[i]
    c_res = e.value * RESOLVED_LINES * line_spacing(fhz, ft.freq_hz) / bw
    out = list(estimates)
    out[i] = dataclasses.replace(e, std=max(e.std, c_res / np.sqrt(12.0)), ci_low=0.0, ci_high=max(e.ci_high, c_res))
    return notes, out


def _identifiability_notes(m: LumpedModel, estimates, x, lb, ub, sd, corr) -> list[str]:
    """Parameters at their bounds, poorly identified or fully correlated."""
    notes = []
    k = len(m.parameters)
    for i, e in enumerate(estimates):
        if m.parameters[i].positive and (x[i] - lb[i] < 1e-3 or ub[i] - x[i] < 1e-3):
            notes.append(
                f"{m.name}: {e.name} reached its bound ({e.value:.4g} {e.unit}); it is not "
                "determined by the data in this band"
            )
        elif m.parameters[i].positive and sd[i] > REL_STD_WARN:
            notes.append(f"{m.name}: {e.name} is poorly identified (relative std {sd[i] * 100:.0f} %)")
    for i in range(k):
        for j in range(i + 1, k):
            # a strong correlation matters only when it leaves the pair poorly determined
            if (
                abs(corr[i, j]) > 0.995
                and m.parameters[i].positive
                and m.parameters[j].positive
                and max(sd[i], sd[j]) > 0.05
            ):
                notes.append(
                    f"{m.name}: {m.param_names[i]} and {m.param_names[j]} are almost fully correlated "
                    f"({corr[i, j]:+.3f}); only a combination of them is identified"
                )
    return notes


def _lacks_fit(nrmse: float, chi2: float, weighting: str) -> bool:
    """An rms relative misfit above NRMSE_WARN that the noise does not explain
    (chi2/dof above CHI2_WARN; with uniform weights there is no noise level)."""
    return bool(nrmse > NRMSE_WARN and (weighting == "uniform" or chi2 > CHI2_WARN))


def _fit_quality_notes(m: LumpedModel, y: np.ndarray, chi2: float, nrmse: float, weighting: str) -> list[str]:
    """Warnings where the model does not describe the FRF: lack of fit, and a
    measured mobility that no passive driving point has."""
    notes = []
    if _lacks_fit(nrmse, chi2, weighting):
        noise = (
            ""
            if weighting == "uniform"
            else f" and chi2/dof = {chi2:.3g} (misfit {np.sqrt(chi2):.2g} times the random error)"
        )
        advice = (
            "try another model, a narrower band or the modes one by one"
            if m.driving_point
            else "the band may hold a second mode: narrow it"
        )
        notes.append(
            f"{m.name}: lack of fit: the model misses the measured FRF by {nrmse * 100:.0f} % rms{noise}; "
            f"it does not describe this FRF (see the residuals): {advice}"
        )
    # the neighbours' median keeps noise (which flips the sign of a small
    # real part next to a large imaginary one) from counting
    re = _neighbour_median(np.real(y))
    weight = float(np.sum(np.abs(re)))
    if m.driving_point and weight > 0:
        neg = float(np.sum(np.abs(re[re < 0]))) / weight
        if neg > NEGATIVE_REAL_WARN:
            notes.append(
                f"{m.name}: {neg * 100:.0f} % of the measured mobility's real part is negative, which no "
                "passive driving-point mobility has (Re Y >= 0): a transfer FRF, or a response of inverted "
                "sign (transducer orientation); the lumped models describe driving points only"
            )
    return notes


def _shift_features(feats: Sequence[Feature], sigma_w: float) -> list[Feature]:
    """Features as seen at s = sigma_w + j omega: roots move by -sigma_w."""
    if sigma_w == 0:
        return list(feats)
    out = []
    for ft in feats:
        if not np.isfinite(ft.damping_ratio):
            out.append(ft)
            continue
        wn = 2 * np.pi * ft.freq_hz
        lam = complex(-ft.damping_ratio * wn, wn * np.sqrt(max(1 - ft.damping_ratio**2, 0)))
        lam -= sigma_w
        out.append(Feature(ft.kind, abs(lam) / (2 * np.pi), -lam.real / abs(lam)))
    return out


# -- bootstrap over hits ---------------------------------------------------------


@_one_blas_thread
def bootstrap_hits(result: FitResult, frf: FRF, *, n_boot: int = 200, seed: int | None = 0) -> FitResult:
    """Add a bootstrap over hits to a fit: hits are resampled with
    replacement, the FRF re-estimated and the model refitted (from the fit,
    with its point weights).  Needs the per-hit spectra of a hit-averaged FRF."""
    if frf.spectra is None or frf.spectra.n < 3:
        raise FitError(
            "a bootstrap over hits needs an FRF estimated from three or more hits (per-hit spectra); this FRF has none"
        )
    m = result.model
    lo, hi = result.band_hz
    f = frf.freq.hz
    y_full = frf.to("mobility")
    keep = (f >= lo) & (f <= hi) & (f > 0) & np.isfinite(y_full.values) & (np.abs(y_full.values) > 0)
    s = frf.s[keep]
    if keep.sum() != len(result.freq):
        raise FitError("the FRF given to the bootstrap is not the one that was fitted")
    rng = np.random.default_rng(seed)
    x_hat = None
    samples = []
    failed = 0
    p_hat = m.pack(result.params)
    scale_lin = np.full(len(p_hat), 1.0)
    for i, par in enumerate(m.parameters):
        if not par.positive:
            scale_lin[i] = max(abs(result.estimates[i].std), abs(p_hat[i]), 1e-300)
    Fk, Xk = frf.spectra.F[:, keep], frf.spectra.X[:, keep]
    nh = frf.spectra.n
    est = frf.estimator if frf.estimator in ESTIMATORS else "H1"
    for _ in progress(range(n_boot), total=n_boot, desc="bootstrap over hits"):
        idx = rng.integers(0, nh, nh)
        h, _coh = estimate(Fk[idx], Xk[idx], estimator=est)
        yb = convert(h, s=s, from_kind=frf.kind, to_kind="mobility")
        prob = _Problem(m, s, yb, scale_lin)
        x_hat = prob.to_x(p_hat)
        width = np.where(prob.pos, np.log(1e3), np.inf)
        try:
            sol = _solve(prob, x_hat, result.sigma, x_hat - width, x_hat + width)
        except (ValueError, FloatingPointError):
            failed += 1
            continue
        if not (sol.success and np.all(np.isfinite(sol.x))):
            failed += 1
            continue
        samples.append(prob.to_p(sol.x))
    if not samples:
        raise FitError("every bootstrap refit failed")
    S = np.array(samples)
    a = (1 - result.confidence) / 2
    new = []
    for i, e in enumerate(result.estimates):
        lo_b, hi_b = np.quantile(S[:, i], [a, 1 - a])
        new.append(
            dataclasses.replace(
                e, boot_std=float(np.std(S[:, i], ddof=1)), boot_ci_low=float(lo_b), boot_ci_high=float(hi_b)
            )
        )
    return dataclasses.replace(
        result, estimates=tuple(new), bootstrap=BootstrapResult(samples=S, n_hits=nh, n_failed=failed)
    )


# -- model choice ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ModelSelection:
    """Fits of several models to one FRF, ranked by an information criterion."""

    fits: dict[str, FitResult]
    failed: dict[str, str]
    criterion: str
    best: str

    @property
    def best_fit(self) -> FitResult:
        return self.fits[self.best]

    def table(self) -> list[dict]:
        rows = []
        for name, fr in self.fits.items():
            rows.append(
                {
                    "model": name,
                    "n_params": fr.n_params,
                    "rss": fr.rss,
                    "chi2_reduced": fr.chi2_reduced,
                    "nrmse": fr.nrmse,
                    "aic": fr.aic,
                    "bic": fr.bic,
                    "chosen": name == self.best,
                    "warnings": len(fr.warnings),
                }
            )
        for name, why in self.failed.items():
            rows.append({"model": name, "failed": why})
        return rows


@_one_blas_thread
def select_model(
    frf: FRF,
    models: Sequence[str | LumpedModel] = ("sdof", "series", "series-suspended", "2dof"),
    *,
    criterion: str = "bic",
    band_hz: tuple[float, float] | None = None,
    weighting: str = "auto",
    **kw,
) -> ModelSelection:
    """Fit each model on the same band and weights and choose, among those
    that describe the FRF (no lack of fit: :attr:`FitResult.lack_of_fit`),
    the one with the lowest AIC or BIC.

    Raises
    ------
    FitError
        No model could be fitted, or none describes the FRF (the message
        gives each one's misfit): a model that misses the data by hundreds of
        per cent is no identification, whatever its information criterion.
    """
    if criterion not in ("aic", "bic"):
        raise FitError(f"criterion {criterion!r}: expected 'aic' or 'bic'")
    fits: dict[str, FitResult] = {}
    failed: dict[str, str] = {}
    for mod in models:
        mm = get_model(mod)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", MobilityFitWarning)
                fits[mm.name] = fit_model(frf, mm, band_hz=band_hz, weighting=weighting, warn=False, **kw)
        except FitError as exc:
            failed[mm.name] = str(exc)
    if not fits:
        raise FitError("no model could be fitted: " + "; ".join(f"{k}: {v}" for k, v in failed.items()))
    describing = [nm for nm in fits if not fits[nm].lack_of_fit]
    if not describing:
        ranked = sorted(fits, key=lambda nm: getattr(fits[nm], criterion))
        lo, hi = fits[ranked[0]].band_hz
        misfits = ", ".join(
            f"{nm} {fits[nm].nrmse * 100:.0f} % rms (chi2/dof {fits[nm].chi2_reduced:.3g})" for nm in ranked
        )
        unfitted = f"; not fitted: {', '.join(failed)}" if failed else ""
        raise FitError(
            f"no model describes this FRF in {lo:.4g}-{hi:.4g} Hz: every fit misses it beyond its noise "
            f"({misfits}{unfitted}); fit the modes one by one (--model modes), narrow the band, or name a model "
            "(--model NAME) to see its fit"
        )
    best = min(describing, key=lambda nm: getattr(fits[nm], criterion))
    return ModelSelection(fits=fits, failed=failed, criterion=criterion, best=best)


# -- mode by mode ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ModeFit:
    """One mode of a multi-mode FRF fitted with :class:`~slapsig.mobility.models.ModalSDOF`;
    ``fit`` is None and ``error`` says why when the mode could not be fitted."""

    peak_hz: float
    freq_hz: float
    damping_ratio: float
    fit: FitResult | None
    band_hz: tuple[float, float]
    error: str = ""
    #: the damping ratio's confidence interval (from the fit's ``c``; widened where not resolved)
    damping_ratio_ci: tuple[float, float] = (float("nan"), float("nan"))
    #: False where the half-power bandwidth spans fewer than RESOLVED_LINES frequency lines
    damping_resolved: bool = True
    #: standard deviation of the damping ratio over the bootstrap resamples (NaN without)
    damping_ratio_boot_std: float = float("nan")


@_one_blas_thread
def fit_modes(
    frf: FRF,
    *,
    peaks_hz: Sequence[float] | None = None,
    band_hz: tuple[float, float] | None = None,
    half_width: float = 0.3,
    prominence_db: float = 20.0,
    floor_db: float = 10.0,
    weighting: str = "auto",
    bootstrap: int = 0,
    seed: int | None = 0,
    warn: bool = False,
) -> list[ModeFit]:
    """Fit a multi-mode FRF mode by mode.

    Peaks of |Y| are found (:func:`mode_peaks`, or given as ``peaks_hz``);
    each is fitted in the band reaching ``half_width`` of the way to its
    neighbours (at most ``half_width`` times its frequency) with one mode
    plus mass- and spring-like residuals, trying both signs of the modal
    constant (transfer FRFs have negative ones).  A mode whose half-power
    bandwidth spans fewer than :data:`RESOLVED_LINES` lines has
    ``damping_resolved`` False, a note, and its damping interval widened.
    ``bootstrap`` resamples over hits (:func:`bootstrap_hits`) are drawn for
    every mode fitted (an FRF of three or more hits with per-hit spectra).
    """
    lo, hi = check_band(frf, band_hz)
    if peaks_hz is None:
        peaks = mode_peaks(frf, band_hz=(lo, hi), prominence_db=prominence_db, floor_db=floor_db)
    else:
        peaks = np.asarray(sorted(peaks_hz), dtype=np.float64)
    if peaks.size == 0:
        raise FitError(f"no peaks found in {lo:g}-{hi:g} Hz; give peaks_hz=...")
    out = []
    for i, fp in enumerate(peaks):
        left = peaks[i - 1] if i > 0 else max(lo, fp * (1 - 2 * half_width))
        right = peaks[i + 1] if i + 1 < peaks.size else min(hi, fp * (1 + 2 * half_width))
        b_lo = max(fp - half_width * (fp - left), fp * (1 - half_width), lo)
        b_hi = min(fp + half_width * (right - fp), fp * (1 + half_width), hi)
        best = None
        for sign in (1.0, -1.0):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", MobilityFitWarning)
                    fr = fit_model(frf, ModalSDOF(sign), band_hz=(b_lo, b_hi), weighting=weighting, warn=False)
            except FitError:
                continue
            if best is None or fr.rss < best.rss:
                best = fr
        if best is None:
            msg = f"the mode near {fp:.4g} Hz could not be fitted in {b_lo:.4g}-{b_hi:.4g} Hz"
            if warn:
                warnings.warn(msg, MobilityFitWarning, stacklevel=2)
            out.append(ModeFit(float(fp), float("nan"), float("nan"), None, (b_lo, b_hi), msg))
            continue
        res = [ft for ft in best.features if ft.kind == "resonance"]
        ft = res[0] if res else Feature("resonance", float("nan"), float("nan"))
        # name the mode in its notes: "mode: ..." -> "mode at 812.3 Hz: ..."
        where = f"mode at {ft.freq_hz:.5g} Hz" + (" (negative modal constant)" if best.model.sign < 0 else "")
        best = dataclasses.replace(
            best,
            warnings=tuple(
                where + note[len(best.model.name) :] if note.startswith(best.model.name + ":") else note
                for note in best.warnings
            ),
        )
        if bootstrap:
            best = bootstrap_hits(best, frf, n_boot=bootstrap, seed=seed)
        if warn:
            for note in best.warnings:
                warnings.warn(note, MobilityFitWarning, stacklevel=2)
        c = best.estimate("c")
        per_c = ft.damping_ratio / c.value if c.value > 0 else float("nan")
        df = line_spacing(best.freq.hz, ft.freq_hz)
        out.append(
            ModeFit(
                peak_hz=float(fp),
                freq_hz=ft.freq_hz,
                damping_ratio=ft.damping_ratio,
                fit=best,
                band_hz=(b_lo, b_hi),
                damping_ratio_ci=(c.ci_low * per_c, c.ci_high * per_c),
                damping_resolved=not (2.0 * ft.damping_ratio * ft.freq_hz < RESOLVED_LINES * df),
                damping_ratio_boot_std=_boot_damping_std(best),
            )
        )
    return out


def _boot_damping_std(fit: FitResult) -> float:
    """Standard deviation of zeta = c / (2 sqrt(k m)) over a mode fit's bootstrap samples."""
    if fit.bootstrap is None or fit.bootstrap.samples.shape[0] < 2:
        return float("nan")
    m, k, c = fit.bootstrap.samples[:, 0], fit.bootstrap.samples[:, 1], fit.bootstrap.samples[:, 2]
    return float(np.std(c / (2.0 * np.sqrt(k * m)), ddof=1))


def mode_peaks(
    frf: FRF, *, band_hz: tuple[float, float] | None = None, prominence_db: float = 20.0, floor_db: float = 10.0
) -> np.ndarray:
    """Frequencies (Hz) of the peaks of |Y| that look like modes.

    On the log magnitude: a local maximum whose prominence is at least
    ``prominence_db`` and which stands at least ``floor_db`` above the local
    floor, the median level within +-20 % of its frequency.  The log scale
    judges each peak against its own surroundings: a threshold relative to
    the largest peak on a linear scale misses a clear mode far below the
    strongest one (meas_point_2 of pyuff: 460 Hz stands 36 dB above its
    floor at 5 % of the 142 Hz peak), and the floor keeps a bump inside a
    deep anti-resonance, prominent only against the notch, out.
    """
    from scipy.signal import find_peaks

    lo, hi = check_band(frf, band_hz)
    y = frf.to("mobility")
    f = y.freq.hz
    ok = (f >= lo) & (f <= hi) & np.isfinite(y.values) & (f > 0) & (np.abs(y.values) > 0)
    if not ok.any():
        return np.empty(0)
    db = np.full(f.shape, np.nan)
    db[ok] = 20.0 * np.log10(np.abs(y.values[ok]))
    # outside the band: the band's lowest level, so that a band edge is no peak of its own
    idx, props = find_peaks(np.where(ok, db, np.nanmin(db)), prominence=prominence_db)
    keep = []
    for i in idx:
        near = ok & (f >= 0.8 * f[i]) & (f <= 1.2 * f[i])
        if db[i] - np.median(db[near]) >= floor_db:
            keep.append(i)
    return f[np.asarray(keep, dtype=np.int64)]
