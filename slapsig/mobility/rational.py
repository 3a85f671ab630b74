"""Linear rational least squares: Levy's method with Sanathanan-Koerner iterations.

Fits H(s) ~ N(s)/D(s) (D monic) by solving the linearised problem
min sum |w_k (N(s_k) - H_k D(s_k)) / D_prev(s_k)|^2 repeatedly
(Levy 1959 for the first pass, Sanathanan & Koerner 1963 for the
re-weighting by the previous denominator).  The result starts the nonlinear
fit of a physical model; it is also a model-free smoother of an FRF.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slapsig.errors import FitError

__all__ = ["RationalFit", "rational_fit"]


@dataclass(frozen=True, eq=False)
class RationalFit:
    """N(s)/D(s) with coefficients in SI units, highest power first."""

    num: np.ndarray
    den: np.ndarray
    iterations: int
    converged: bool

    def evaluate(self, s: np.ndarray) -> np.ndarray:
        return np.polyval(self.num, s) / np.polyval(self.den, s)


def rational_fit(
    s: np.ndarray,
    h: np.ndarray,
    *,
    num_degree: int,
    den_degree: int,
    num_zero: Sequence[int] = (),
    den_zero: Sequence[int] = (),
    weights: np.ndarray | None = None,
    iterations: int = 30,
    tol: float = 1e-10,
) -> RationalFit:
    """Fit N(s)/D(s) to ``h`` at complex ``s`` (rad/s) by Sanathanan-Koerner iterations.

    Parameters
    ----------
    s, h : complex ndarray
        Laplace variable and FRF values.
    num_degree, den_degree : int
        Polynomial degrees; the denominator is monic.
    num_zero, den_zero : sequence of int
        Powers of s whose coefficient is held at zero (model structure, e.g.
        no constant term in a mobility's numerator).
    weights : ndarray, optional
        Weight of each point (e.g. 1/(|h| eps) for relative errors).
    """
    s = np.asarray(s, dtype=np.complex128)
    h = np.asarray(h, dtype=np.complex128)
    w = np.ones(s.shape) if weights is None else np.asarray(weights, dtype=np.float64)
    ok = np.isfinite(h) & np.isfinite(w) & (w > 0) & (np.abs(s) > 0)
    s, h, w = s[ok], h[ok], w[ok]
    num_pows = [i for i in range(num_degree + 1) if i not in set(num_zero)]
    den_pows = [i for i in range(den_degree) if i not in set(den_zero)]
    n_unknown = len(num_pows) + len(den_pows)
    if 2 * s.size < n_unknown + 1:
        raise FitError(f"rational fit needs more than {n_unknown // 2 + 1} frequencies; got {s.size}")
    w0 = float(np.exp(np.mean(np.log(np.abs(s)))))  # scale s so that powers stay near 1
    z = s / w0
    Zn = np.stack([z**i for i in num_pows], axis=1)
    Zd = np.stack([-h * z**i for i in den_pows], axis=1) if den_pows else np.zeros((z.size, 0))
    A0 = np.concatenate([Zn, Zd], axis=1)
    b0 = h * z**den_degree
    d_prev: np.ndarray = np.ones(z.shape, dtype=np.complex128)
    x_prev = None
    converged = False
    it = 0
    for it in range(1, iterations + 1):  # noqa: B007 - the count is reported after the loop
        wk = w / np.abs(d_prev)
        A = A0 * wk[:, None]
        b = b0 * wk
        Ar = np.concatenate([A.real, A.imag])
        br = np.concatenate([b.real, b.imag])
        norms = np.linalg.norm(Ar, axis=0)
        norms[norms == 0] = 1.0
        x, *_ = np.linalg.lstsq(Ar / norms, br, rcond=None)
        x = x / norms
        den_z = np.zeros(den_degree + 1)
        den_z[den_degree] = 1.0
        for j, i in enumerate(den_pows):
            den_z[i] = x[len(num_pows) + j]
        d_prev = np.polyval(den_z[::-1], z)
        if x_prev is not None and np.linalg.norm(x - x_prev) <= tol * max(float(np.linalg.norm(x)), 1e-300):
            converged = True
            break
        x_prev = x
    num_z = np.zeros(num_degree + 1)
    for j, i in enumerate(num_pows):
        num_z[i] = x[j]
    # coefficient of s^i = coefficient of z^i / w0^i; keep D monic in s
    num_s = num_z / w0 ** np.arange(num_degree + 1)
    den_s = den_z / w0 ** np.arange(den_degree + 1)
    lead = den_s[den_degree]
    return RationalFit(num=(num_s / lead)[::-1], den=(den_s / lead)[::-1], iterations=it, converged=converged)
