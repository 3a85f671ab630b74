"""Onsets: the Akaike-criterion picker and template alignment.

- :func:`aic`, :func:`aic_onset`, :func:`refine_onsets`: the two-segment
  variance AIC of Maeda (1985), as ObsPy's ``aic_simple``; applied to the
  AR prediction error it is the AR-AIC picker's criterion (Sleeman &
  van Eck 1999): the ringing before the onset is predicted, so the variance
  of the error changes where new energy arrives.
- :func:`segments`: windows of a record at fractional sample positions.
- :func:`align`: the lag of each window against a template, by
  cross-correlation over a range of lags with a parabola through the
  maximum (sub-sample), and the least-squares amplitude there
  (:class:`Alignment`).  Timing from the whole template rather than from
  its first samples is what keeps onsets within a fraction of a sample at
  12 dB (the per-cycle step of :mod:`slapsig.events.classes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

__all__ = ["aic", "aic_onset", "refine_onsets", "segments", "Alignment", "align"]


def aic(x: np.ndarray) -> np.ndarray:
    """Akaike information criterion of a two-segment split at every sample.

    ``AIC(k) = k log var(x[:k]) + (n - k - 1) log var(x[k:])`` (Maeda 1985),
    from cumulative sums in O(n); the onset is its minimum.  The ends, where
    a segment holds fewer than two samples, are ``inf``.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    out = np.full(n, np.inf)
    if n < 5:
        return out
    x = x - np.mean(x)
    c1 = np.cumsum(x)
    c2 = np.cumsum(x * x)
    k = np.arange(2, n - 1)
    s1a, s2a = c1[k - 1], c2[k - 1]
    s1b, s2b = c1[-1] - s1a, c2[-1] - s2a
    va = s2a / k - (s1a / k) ** 2
    vb = s2b / (n - k) - (s1b / (n - k)) ** 2
    tiny = np.finfo(np.float64).tiny * 1e6
    out[k] = k * np.log(np.maximum(va, tiny)) + (n - k - 1) * np.log(np.maximum(vb, tiny))
    return out


def aic_onset(x: np.ndarray, start: int = 0, stop: int | None = None) -> int:
    """Index (into ``x``) of the AIC onset inside ``x[start:stop]``."""
    stop = x.size if stop is None else stop
    seg = np.asarray(x[start:stop])
    if seg.size < 5:
        return int(start)
    return int(start + np.argmin(aic(seg)))


def refine_onsets(y: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, chunk: int = 1024) -> np.ndarray:
    """AIC onsets of many windows ``[lo, hi)`` of one record at once
    (:func:`aic_onset` of each, vectorised over rows padded to the longest;
    ``chunk`` windows at a time bound the memory)."""
    y = np.asarray(y, dtype=np.float64)
    lo = np.clip(np.asarray(lo, dtype=np.int64), 0, y.size)
    hi = np.clip(np.asarray(hi, dtype=np.int64), 0, y.size)
    out = lo.copy()
    n = hi - lo
    tiny = np.finfo(np.float64).tiny * 1e6
    for a in range(0, lo.size, chunk):
        sel = np.arange(a, min(lo.size, a + chunk))
        sel = sel[n[sel] >= 5]
        if sel.size == 0:
            continue
        nn = n[sel]
        j = np.arange(int(nn.max()))
        valid = j[None, :] < nn[:, None]
        x = np.where(valid, y[np.minimum(lo[sel][:, None] + j[None, :], y.size - 1)], 0.0)
        x = np.where(valid, x - (np.sum(x, axis=1) / nn)[:, None], 0.0)
        c1 = np.cumsum(x, axis=1)
        c2 = np.cumsum(x * x, axis=1)
        k = j[None, 1:].astype(np.float64)  # split after k samples, k = 1 .. L - 1
        s1a, s2a = c1[:, :-1], c2[:, :-1]
        t1, t2 = c1[np.arange(sel.size), nn - 1][:, None], c2[np.arange(sel.size), nn - 1][:, None]
        m = nn[:, None] - k
        with np.errstate(divide="ignore", invalid="ignore"):
            va = s2a / k - (s1a / k) ** 2
            vb = (t2 - s2a) / m - ((t1 - s1a) / m) ** 2
            val = k * np.log(np.maximum(va, tiny)) + (m - 1) * np.log(np.maximum(vb, tiny))
        ok = (k >= 2) & (k <= nn[:, None] - 2)
        val = np.where(ok, val, np.inf)
        out[sel] = lo[sel] + 1 + np.argmin(val, axis=1)
    return out


def segments(x: np.ndarray, start: np.ndarray, length: int) -> np.ndarray:
    """Rows ``x[start_i : start_i + length]`` for integer starts (rows that
    reach past either end are padded with zeros)."""
    x = np.asarray(x)
    start = np.asarray(start, dtype=np.int64)
    idx = start[:, None] + np.arange(int(length))[None, :]
    ok = (idx >= 0) & (idx < x.size)
    return np.where(ok, x[np.clip(idx, 0, max(x.size - 1, 0))], 0.0)


@dataclass(frozen=True)
class Alignment:
    """Per-row alignment of windows to templates (:func:`align`).

    Attributes
    ----------
    lag : ndarray
        Sub-sample lag of each row's best match (samples; positive: later
        than the template).
    amplitude : ndarray
        Least-squares amplitude of the template at that lag.
    residual_rms : ndarray
        RMS of the window minus the fitted template.
    template_norm : ndarray
        ``||template||`` of each row.
    """

    lag: np.ndarray
    amplitude: np.ndarray
    residual_rms: np.ndarray
    template_norm: np.ndarray


def _parabola(c: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Sub-sample offset of the maximum of rows ``c`` at integer ``j``."""
    rows = np.arange(c.shape[0])
    last = c.shape[1] - 1
    jm, jp = np.clip(j - 1, 0, last), np.clip(j + 1, 0, last)
    y0, y1, y2 = c[rows, jm], c[rows, j], c[rows, jp]
    den = y0 - 2.0 * y1 + y2
    inner = (j > 0) & (j < last) & (den < 0)
    return np.where(inner, 0.5 * (y0 - y2) / np.where(inner, den, -1.0), 0.0)


def correlations(windows: np.ndarray, templates: np.ndarray) -> np.ndarray:
    """``c[i, l] = sum_j windows[i, l + j] templates[i, j]`` for every lag
    ``l`` (windows longer than the templates by the lag range)."""
    L = templates.shape[1]
    view = sliding_window_view(windows, L, axis=1)  # (rows, lags, L), no copy
    return np.einsum("ilj,ij->il", view, templates, optimize=True)


def align(windows: dict[str, np.ndarray], templates: dict[str, np.ndarray], max_lag: int) -> dict[str, Alignment]:
    """Align rows of windows to templates jointly over several channels.

    ``windows[ch]`` has ``L + 2 max_lag`` columns, ``templates[ch]`` ``L``;
    lag 0 is ``windows[ch][:, max_lag : max_lag + L]``.  The lag maximises
    the sum of the channels' correlations (one event reaches all sensors
    with the same jitter); each channel's amplitude is then its own
    least-squares fit at the common lag (linear interpolation between the
    samples around it).
    """
    chans = list(templates)
    total = None
    for ch in chans:
        c = correlations(windows[ch], templates[ch])
        total = c if total is None else total + c
    assert total is not None
    j = np.argmax(total, axis=1)
    frac = _parabola(total, j)
    lag = j - max_lag + frac
    out = {}
    for ch in chans:
        T = templates[ch]
        L = T.shape[1]
        W = windows[ch]
        base = np.floor(lag).astype(np.int64) + max_lag
        fr = (lag + max_lag - base)[:, None]
        cols = base[:, None] + np.arange(L)[None, :]
        rows = np.arange(W.shape[0])[:, None]
        nxt = np.minimum(cols + 1, W.shape[1] - 1)
        seg = W[rows, np.minimum(cols, W.shape[1] - 1)] * (1.0 - fr) + W[rows, nxt] * fr
        tt = np.sum(T * T, axis=1)
        a = np.sum(seg * T, axis=1) / np.maximum(tt, np.finfo(np.float64).tiny)
        r = seg - a[:, None] * T
        out[ch] = Alignment(lag, a, np.sqrt(np.mean(r * r, axis=1)), np.sqrt(tt))
    return out
