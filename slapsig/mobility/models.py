"""Lumped mobility models, their resonances/anti-resonances and asymptotes.

Each model gives the driving-point mobility Y = V/F as a function of the
Laplace variable s (s = j omega for a steady-state FRF, s = sigma_w + j omega
for an exponentially windowed estimate), in physical form for evaluation and
as numerator/denominator polynomials in s for poles, zeros and the linear
rational start of the fit.

Models (``MODELS``):

``sdof``
    grounded single degree of freedom m, k, c: Y = s / (m s^2 + c s + k).
``series``
    the seeds' model (seed 001 eq 4, seed 002): a mass M in series with a
    parallel spring-damper K, C, Y = 1/(s M) + s/(K + s C)
    (= -j w((K - M w^2) + j C w)/(M w^2 (K + j C w)) at s = j w, DESIGN.md
    errata); anti-resonance at sqrt(K/M), mass-like below, spring-like above.
``series-suspended``
    the same with a drive-point mass m_d and a suspension k_s, c_s from M to
    the ground (an engine block on its mounts):
    Y = 1 / (s m_d + 1 / (s/(K + s C) + 1/(s M + c_s + k_s/s))).
``2dof``
    two masses in a chain from the ground, driven at the first:
    m1 on k1, c1 to the ground, m2 on k2, c2 to m1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from slapsig.errors import FitError
from slapsig.mobility.frequency import Frequency, as_frequency

__all__ = [
    "Parameter",
    "Feature",
    "Asymptote",
    "LumpedModel",
    "GroundedSDOF",
    "SeriesMassSpringDamper",
    "SuspendedSeries",
    "TwoDOF",
    "ModalSDOF",
    "MODELS",
    "get_model",
    "poly_roots",
    "features_from_polynomials",
]


@dataclass(frozen=True)
class Parameter:
    """A model parameter: name, SI unit, meaning; ``positive`` ones are fitted
    on a log scale, the others linearly."""

    name: str
    unit: str
    description: str
    positive: bool = True


@dataclass(frozen=True)
class Feature:
    """A resonance (pole pair) or anti-resonance (zero pair) of a mobility.

    ``freq_hz`` is the undamped natural frequency |lambda| / 2 pi,
    ``damping_ratio`` = -Re(lambda) / |lambda|; a real root is reported as a
    ``real pole`` / ``real zero`` (a corner frequency) with ``damping_ratio``
    NaN.
    """

    kind: str
    freq_hz: float
    damping_ratio: float

    @property
    def damped_freq_hz(self) -> float:
        if not np.isfinite(self.damping_ratio) or self.damping_ratio >= 1:
            return float("nan")
        return self.freq_hz * float(np.sqrt(1.0 - self.damping_ratio**2))


@dataclass(frozen=True)
class Asymptote:
    """A mass, spring or damper line of a mobility plot: |Y| = 1/(w m), w/k or 1/c."""

    label: str
    kind: str
    value: float

    def magnitude(self, freq: Frequency) -> np.ndarray:
        w = as_frequency(freq).rad_s
        with np.errstate(divide="ignore"):
            if self.kind == "mass":
                return 1.0 / (w * self.value)
            if self.kind == "spring":
                return w / self.value
        return np.full_like(w, 1.0 / self.value)


def poly_roots(coeffs: np.ndarray) -> np.ndarray:
    """Nonzero roots of a polynomial (highest power first), computed on a
    scaled variable so that coefficients spanning many decades stay accurate."""
    c = np.trim_zeros(np.asarray(coeffs, dtype=np.complex128), "f")
    nz = np.flatnonzero(np.abs(c) > 0)
    if nz.size == 0:
        return np.empty(0, dtype=np.complex128)
    c = c[: nz[-1] + 1]  # drop roots at s = 0 (trailing zero coefficients)
    n = c.size - 1
    if n < 1:
        return np.empty(0, dtype=np.complex128)
    w0 = abs(c[-1] / c[0]) ** (1.0 / n)
    scaled = c * w0 ** np.arange(n, -1, -1)
    return np.roots(scaled / scaled[0]) * w0


def _pair_features(roots: np.ndarray, pair_kind: str, real_kind: str) -> list[Feature]:
    out: list[Feature] = []
    for r in roots:
        mag = abs(r)
        if mag == 0:
            continue
        if abs(r.imag) > 1e-9 * mag:
            if r.imag > 0:
                out.append(Feature(pair_kind, mag / (2 * np.pi), float(-r.real / mag)))
        else:
            out.append(Feature(real_kind, mag / (2 * np.pi), float("nan")))
    return out


def features_from_polynomials(num: np.ndarray, den: np.ndarray) -> list[Feature]:
    """Resonances (den roots) and anti-resonances (num roots), sorted by frequency."""
    feats = _pair_features(poly_roots(den), "resonance", "real pole")
    feats += _pair_features(poly_roots(num), "anti-resonance", "real zero")
    return sorted(feats, key=lambda f: f.freq_hz)


def _pad(p: np.ndarray, n: int) -> np.ndarray:
    return np.concatenate([np.zeros(n - len(p)), p])


def _chain_polynomials(*, P, N, q) -> tuple[np.ndarray, np.ndarray]:
    """Mobility s N / (P N - q^2) of a two-mass chain: P is the driven mass's
    own impedance polynomial (times s), N that of the rest with the drive
    point held, q the coupling spring-damper (c s + k)."""
    N = np.asarray(N, dtype=np.float64)
    den = np.polymul(P, N) - _pad(np.polymul(q, q), 5)
    return np.concatenate([N, [0.0]]), den


class LumpedModel:
    """Base of the lumped mobility models.

    Subclasses set ``name``, ``title``, ``parameters``, the rational structure
    (``num_degree``, ``den_degree`` and the powers forced to zero) and
    implement :meth:`evaluate`, :meth:`polynomials` and :meth:`from_rational`.
    ``driving_point`` models are passive driving-point mobilities (Re Y >= 0
    at every frequency); a modal fit of a transfer FRF is not.
    """

    name: str = ""
    title: str = ""
    parameters: tuple[Parameter, ...] = ()
    num_degree: int = 0
    den_degree: int = 0
    num_zero: tuple[int, ...] = ()
    den_zero: tuple[int, ...] = ()
    driving_point: bool = True

    # -- parameters -----------------------------------------------------
    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def units(self) -> dict[str, str]:
        return {p.name: p.unit for p in self.parameters}

    def pack(self, params: Mapping[str, float]) -> np.ndarray:
        missing = [n for n in self.param_names if n not in params]
        if missing:
            raise FitError(
                f"model {self.name!r} needs parameters {', '.join(self.param_names)}; missing {', '.join(missing)}"
            )
        p = np.array([float(params[n]) for n in self.param_names])
        bad = [n for n, v, par in zip(self.param_names, p, self.parameters, strict=True) if par.positive and not v > 0]
        if bad:
            raise FitError(f"model {self.name!r}: parameters {', '.join(bad)} must be positive")
        return p

    def unpack(self, p: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.param_names, p, strict=True)}

    # -- evaluation -----------------------------------------------------
    def mobility(
        self,
        freq: Frequency | None = None,
        params: Mapping[str, float] | None = None,
        *,
        freq_hz: Sequence[float] | np.ndarray | None = None,
        window_decay: float = 0.0,
    ) -> np.ndarray:
        """Mobility V/F in m/(N s) at ``freq`` (a Frequency, or ``freq_hz=``).

        ``window_decay`` (1/s) evaluates at s = sigma_w + j omega, which is
        what an exponentially windowed measurement estimates.
        """
        f = as_frequency(freq, freq_hz=freq_hz)
        if params is None:
            raise FitError(f"model {self.name!r}: give params={{{', '.join(self.param_names)}}}")
        return self.evaluate(window_decay + 1j * f.rad_s, self.pack(params))

    def evaluate(self, s: np.ndarray, p: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def polynomials(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        """Numerator and denominator of the mobility in s, highest power first."""
        raise NotImplementedError

    def from_rational(self, num: np.ndarray, den: np.ndarray) -> np.ndarray | None:  # pragma: no cover
        """Physical parameters from a rational fit's coefficients (SI, highest
        power first), or None where they do not map."""
        raise NotImplementedError

    def heuristic_start(self, freq_hz: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """A rough start from the mobility's shape, used when the rational start fails."""
        return None

    # -- interpretation -------------------------------------------------
    def features(self, params: Mapping[str, float] | np.ndarray) -> list[Feature]:
        p = params if isinstance(params, np.ndarray) else self.pack(params)
        num, den = self.polynomials(p)
        return features_from_polynomials(num, den)

    def asymptotes(self, p: np.ndarray) -> list[Asymptote]:
        return []

    def identifiability(self, p: np.ndarray, band_hz: tuple[float, float]) -> list[str]:
        """Warnings where the band or the damping leaves parameters unidentifiable."""
        out = []
        lo, hi = band_hz
        for feat in self.features(p):
            if feat.kind in ("resonance", "anti-resonance") and not (lo <= feat.freq_hz <= hi):
                out.append(
                    f"{self.name}: {feat.kind} at {feat.freq_hz:.4g} Hz lies outside the fitted band "
                    f"{lo:.4g}-{hi:.4g} Hz; the parameters that set it rest on extrapolation"
                )
        return out

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: {', '.join(self.param_names)}>"


def _positive(values: Sequence[complex]) -> np.ndarray | None:
    """Start values from a rational fit: real parts, made positive (a slightly
    negative damping from noise is still a usable start); None when any is
    zero or not finite."""
    arr = np.abs(np.array([np.real(v) for v in values], dtype=np.float64))
    if not np.all(np.isfinite(arr)) or np.any(arr == 0):
        return None
    return arr


def _peak_start(freq_hz: np.ndarray, y: np.ndarray) -> np.ndarray:
    """m, k, c of a single mode from the peak of |Y| and its half-power width."""
    a = np.abs(y)
    i = int(np.argmax(a))
    wn = 2 * np.pi * freq_hz[i]
    half = a >= a[i] / np.sqrt(2)
    lo, hi = i, i
    while lo > 0 and half[lo - 1]:
        lo -= 1
    while hi < a.size - 1 and half[hi + 1]:
        hi += 1
    bw = max(freq_hz[hi] - freq_hz[lo], freq_hz[min(i + 1, a.size - 1)] - freq_hz[max(i - 1, 0)], 1e-12)
    zeta = min(max(bw / (2 * freq_hz[i]), 1e-4), 0.5)
    c = 1.0 / a[i]  # |Y| = 1/c at resonance
    m = c / (2 * zeta * wn)
    return np.array([m, m * wn * wn, c])


class GroundedSDOF(LumpedModel):
    name = "sdof"
    title = "grounded single degree of freedom"
    parameters = (
        Parameter("m", "kg", "mass"),
        Parameter("k", "N/m", "stiffness to ground"),
        Parameter("c", "N s/m", "viscous damping to ground"),
    )
    num_degree, den_degree, num_zero = 1, 2, (0,)

    def evaluate(self, s, p):
        m, k, c = p
        return s / (m * s * s + c * s + k)

    def polynomials(self, p):
        m, k, c = p
        return np.array([1.0, 0.0]), np.array([m, c, k])

    def from_rational(self, num, den):
        b1 = num[-2]
        return _positive([den[0] / b1, den[2] / b1, den[1] / b1])

    def heuristic_start(self, freq_hz, y):
        return _peak_start(freq_hz, y)

    def asymptotes(self, p):
        m, k, c = p
        return [Asymptote("spring k", "spring", k), Asymptote("mass m", "mass", m), Asymptote("damper c", "damper", c)]


class SeriesMassSpringDamper(LumpedModel):
    name = "series"
    title = "mass in series with a parallel spring-damper (seeds 001/002)"
    parameters = (
        Parameter("M", "kg", "dynamic mass"),
        Parameter("K", "N/m", "dynamic stiffness"),
        Parameter("C", "N s/m", "dynamic damping"),
    )
    num_degree, den_degree, den_zero = 2, 2, (0,)

    def evaluate(self, s, p):
        M, K, C = p
        return 1.0 / (s * M) + s / (K + s * C)  # seed 001 eq 4 (DESIGN.md errata form)

    def polynomials(self, p):
        M, K, C = p
        return np.array([M, C, K]), np.array([M * C, M * K, 0.0])

    def from_rational(self, num, den):
        b2, b1, b0 = num[-3:]
        d2, d1 = den[-3], den[-2]
        M1, M2 = np.real(d2 / b1), np.real(d1 / b0)
        if not (M1 > 0 and M2 > 0):
            return _positive([M1 if M1 > 0 else M2, d1 / b2, d2 / b2])
        return _positive([np.sqrt(M1 * M2), d1 / b2, d2 / b2])

    def heuristic_start(self, freq_hz, y):
        M = 1.0 / (2 * np.pi * freq_hz[0] * abs(y[0]))
        wa = 2 * np.pi * freq_hz[int(np.argmin(np.abs(y)))]
        K = M * wa * wa
        return np.array([M, K, 0.1 * np.sqrt(K * M)])

    def damping_ratio(self, p: np.ndarray) -> float:
        """zeta = C / (2 sqrt(K M)) of the anti-resonance."""
        M, K, C = p
        return float(C / (2.0 * np.sqrt(K * M)))

    def asymptotes(self, p):
        M, K, C = p
        return [Asymptote("mass M", "mass", M), Asymptote("spring K", "spring", K), Asymptote("damper C", "damper", C)]

    def identifiability(self, p, band_hz):
        out = super().identifiability(p, band_hz)
        zeta = self.damping_ratio(p)
        if zeta > 0.5:
            out.append(
                f"series: zeta = C/(2 sqrt(KM)) = {zeta:.2f} > 0.5: the spring line is hidden under the "
                "mass and damper lines (no anti-resonance dip), so K is not identifiable from this FRF"
            )
        return out


class SuspendedSeries(LumpedModel):
    name = "series-suspended"
    title = "series mass + spring-damper with a drive-point mass and a suspension"
    parameters = (
        Parameter("M", "kg", "dynamic mass behind the spring-damper"),
        Parameter("K", "N/m", "dynamic stiffness"),
        Parameter("C", "N s/m", "dynamic damping"),
        Parameter("m_d", "kg", "drive-point mass"),
        Parameter("k_s", "N/m", "suspension stiffness of M to ground"),
        Parameter("c_s", "N s/m", "suspension damping of M to ground"),
    )
    num_degree, den_degree, num_zero = 3, 4, (0,)

    def evaluate(self, s, p):
        M, K, C, md, ks, cs = p
        return 1.0 / (s * md + 1.0 / (s / (K + s * C) + 1.0 / (s * M + cs + ks / s)))

    def polynomials(self, p):
        M, K, C, md, ks, cs = p
        return _chain_polynomials(P=[md, C, K], N=[M, C + cs, K + ks], q=[C, K])

    def from_rational(self, num, den):
        # Y = s D / (P D - q^2), P = m_d s^2 + C s + K, q = C s + K,
        # D = M s^2 + (C + c_s) s + K + k_s; the fit gives N = lam D and
        # d = lam (P D - q^2) for an unknown scale lam.  Matching powers:
        #   s^4: d4 = m_d N2;  s^3: d3 = m_d N1 + C N2;
        #   s^2: d2 = m_d N0 + C N1 + K N2 - lam C^2;  s^0: d0 = K N0 - lam K^2
        # (s^1 is a small difference, C k_s + K c_s, and is not used).  K and
        # lam follow by a fixed point that contracts by ~4 zeta^2 per step.
        N = np.real(np.asarray(num[-4:-1], dtype=np.complex128))
        d = np.real(np.asarray(den[-5:], dtype=np.complex128))
        if N[0] == 0:
            return None
        md = d[0] / N[0]
        C = (d[1] - md * N[1]) / N[0]
        d2 = d[2] - md * N[2] - C * N[1]
        lam = 0.0
        K = d2 / N[0]
        for _ in range(100):
            if K == 0:
                return None
            lam_new = (K * N[2] - d[4]) / K**2
            K_new = (d2 + lam_new * C**2) / N[0]
            done = abs(K_new - K) <= 1e-13 * abs(K) and abs(lam_new - lam) <= 1e-13 * abs(lam_new)
            K, lam = K_new, lam_new
            if done:
                break
        if not lam > 0:
            return None
        M, cs, ks = N[0] / lam, N[1] / lam - C, N[2] / lam - K
        return _positive([M, K, C, md, ks, cs])

    def asymptotes(self, p):
        M, K, C, md, ks, cs = p
        return [
            Asymptote("suspension k_s", "spring", ks),
            Asymptote("total mass M+m_d", "mass", M + md),
            Asymptote("spring K", "spring", K),
            Asymptote("drive-point mass m_d", "mass", md),
        ]


class TwoDOF(LumpedModel):
    name = "2dof"
    title = "two masses in a chain from the ground, driven at the first"
    parameters = (
        Parameter("m1", "kg", "driven mass"),
        Parameter("k1", "N/m", "stiffness of m1 to ground"),
        Parameter("c1", "N s/m", "damping of m1 to ground"),
        Parameter("m2", "kg", "second mass"),
        Parameter("k2", "N/m", "stiffness between m1 and m2"),
        Parameter("c2", "N s/m", "damping between m1 and m2"),
    )
    num_degree, den_degree, num_zero = 3, 4, (0,)

    def evaluate(self, s, p):
        m1, k1, c1, m2, k2, c2 = p
        return 1.0 / (s * m1 + c1 + k1 / s + 1.0 / (s / (k2 + s * c2) + 1.0 / (s * m2)))

    def polynomials(self, p):
        m1, k1, c1, m2, k2, c2 = p
        return _chain_polynomials(P=[m1, c1 + c2, k1 + k2], N=[m2, c2, k2], q=[c2, k2])

    def from_rational(self, num, den):
        N = np.real(np.asarray(num[-4:-1], dtype=np.complex128))
        d = np.real(np.asarray(den[-5:], dtype=np.complex128))
        q = N[1:]
        # d = P * N - alpha * q^2 is linear in P's three coefficients and alpha.
        A = np.column_stack(
            [np.polymul([1.0, 0.0, 0.0], N), _pad(np.polymul([1.0, 0.0], N), 5), _pad(N, 5), -_pad(np.polymul(q, q), 5)]
        )
        scale = np.abs(d) + 1e-300
        sol, *_ = np.linalg.lstsq(A / scale[:, None], d / scale, rcond=None)
        P0, P1, P2, alpha = sol
        if not alpha > 0:
            return None
        m2, c2, k2 = alpha * N
        return _positive([P0, P2 - k2, P1 - c2, m2, k2, c2])

    def asymptotes(self, p):
        m1, k1, c1, m2, k2, c2 = p
        return [
            Asymptote("spring k1", "spring", k1),
            Asymptote("total mass m1+m2", "mass", m1 + m2),
            Asymptote("mass m1", "mass", m1),
        ]


class ModalSDOF(LumpedModel):
    """One mode of a measured (point or transfer) mobility with residual terms
    for the modes outside the band:
    Y = sign s/(m s^2 + c s + k) + r_m / s + r_k s.

    ``sign`` is -1 for a mode whose modal constant is negative at this
    transfer point; ``r_m`` (1/kg) and ``r_k`` (m/N) collect the mass-like
    contribution of lower and the spring-like contribution of higher modes.
    """

    num_degree, den_degree, num_zero = 1, 2, (0,)
    driving_point = False

    def __init__(self, sign: float = 1.0) -> None:
        self.sign = 1.0 if sign >= 0 else -1.0
        self.name = "mode" if self.sign > 0 else "mode (negative modal constant)"
        self.title = "single mode with residual terms"
        self.parameters = (
            Parameter("m", "kg", "modal mass at this point"),
            Parameter("k", "N/m", "modal stiffness"),
            Parameter("c", "N s/m", "modal damping"),
            Parameter("r_m", "1/kg", "lower residual (mass-like, modes below)", positive=False),
            Parameter("r_k", "m/N", "upper residual (spring-like, modes above)", positive=False),
        )

    def evaluate(self, s, p):
        m, k, c, rm, rk = p
        return self.sign * s / (m * s * s + c * s + k) + rm / s + rk * s

    def polynomials(self, p):
        m, k, c, rm, rk = p
        den = np.array([m, c, k, 0.0])  # s (m s^2 + c s + k)
        num = rk * np.array([m, c, k, 0.0, 0.0]) + rm * np.array([0.0, 0.0, m, c, k])
        num[2] += self.sign
        return num, den

    def features(self, params):
        p = params if isinstance(params, np.ndarray) else self.pack(params)
        m, k, c = p[:3]
        return features_from_polynomials(np.array([1.0, 0.0]), np.array([m, c, k]))

    def from_rational(self, num, den):
        b1 = np.real(num[-2]) * self.sign
        if not b1 > 0:
            return None
        mkc = _positive([den[0] / b1, den[2] / b1, den[1] / b1])
        return None if mkc is None else np.concatenate([mkc, [0.0, 0.0]])

    def heuristic_start(self, freq_hz, y):
        return np.concatenate([_peak_start(freq_hz, y), [0.0, 0.0]])


MODELS: dict[str, LumpedModel] = {
    m.name: m for m in (GroundedSDOF(), SeriesMassSpringDamper(), SuspendedSeries(), TwoDOF())
}


def get_model(model: str | LumpedModel) -> LumpedModel:
    """The model of that name (``MODELS``), or the model itself."""
    if isinstance(model, LumpedModel):
        return model
    try:
        return MODELS[model]
    except KeyError:
        raise FitError(f"unknown mobility model {model!r}; expected one of {', '.join(MODELS)}") from None
