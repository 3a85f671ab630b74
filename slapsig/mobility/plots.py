"""Figures of a mobility identification (matplotlib, no GUI backend).

- :func:`plot_frf`: |Y| and phase, measured and fitted, with the model's
  mass, spring and damper asymptotes.
- :func:`plot_modes`: each mode of a mode-by-mode fit in its band.
- :func:`plot_coherence`: coherence and the normalised random error.
- :func:`plot_residuals`: normalised residuals of each fitted model.
- :func:`plot_time_records`: force and response with the hits (rejected
  ones marked with their reason) and the force/exponential windows.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from slapsig.mobility.fit import FitResult
from slapsig.mobility.frequency import Frequency
from slapsig.mobility.frf import FRF
from slapsig.mobility.hammer import MeasuredFRF
from slapsig.mobility.windows import exponential_window, force_window
from slapsig.report.figures import envelope, save

__all__ = ["plot_frf", "plot_modes", "plot_coherence", "plot_residuals", "plot_time_records"]

_KIND_UNITS = {"mass": "kg", "spring": "N/m", "damper": "N s/m"}
#: How the measured kind became the plotted mobility (in the frequency domain).
_CONVERTED = {"accelerance": ", accelerance / s", "mobility": "", "receptance": ", receptance x s"}


def _shade(ax, band_hz):
    if band_hz is not None:
        ax.axvspan(band_hz[0], band_hz[1], color="0.92", zorder=0, label="fitted band")


def plot_frf(
    frf: FRF,
    fit: FitResult | None = None,
    *,
    path: str | os.PathLike[str],
    title: str = "",
    modes: Sequence | None = None,
) -> None:
    """|Y| (log-log) and phase of the measured mobility with the fit and its
    asymptotes, or with the modes of a mode-by-mode fit in their bands."""
    y = frf.to("mobility")
    f = y.freq.hz
    ok = (f > 0) & np.isfinite(y.values)
    fig = Figure(figsize=(9, 7))
    ax, axp = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    _shade(ax, None if fit is None else fit.band_hz)
    ax.loglog(f[ok], np.abs(y.values[ok]), color="k", lw=1, label=f"measured ({frf.estimator}{_CONVERTED[frf.kind]})")
    axp.semilogx(f[ok], np.degrees(np.angle(y.values[ok])), color="k", lw=1)
    if fit is not None:
        fm = Frequency.from_hz(f[ok])
        yw = fit.model.evaluate(y.s[ok], fit.model.pack(fit.params))
        lab = f"{fit.model.name} fit" + (" (windowed, as measured)" if fit.window_decay else "")
        ax.loglog(f[ok], np.abs(yw), color="C3", lw=1.4, label=lab)
        axp.semilogx(f[ok], np.degrees(np.angle(yw)), color="C3", lw=1.2)
        if fit.window_decay:
            yp = fit.mobility(fm)
            ax.loglog(
                f[ok], np.abs(yp), color="C3", lw=1, ls="--", label=f"{fit.model.name}: physical (window removed)"
            )
        top = np.nanmax(np.abs(y.values[ok]))
        bottom = np.nanmin(np.abs(y.values[ok]))
        styles = {"mass": ":", "spring": "-.", "damper": "--"}
        for i, a in enumerate(fit.model.asymptotes(fit.model.pack(fit.params))):
            line = a.magnitude(fm)
            line = np.where((line > bottom / 10) & (line < top * 10), line, np.nan)
            ax.loglog(
                f[ok],
                line,
                color=f"C{i % 3}",
                lw=0.9,
                ls=styles.get(a.kind, ":"),
                label=f"{a.label} = {a.value:.4g} {_KIND_UNITS[a.kind]}",
            )
        for ft in fit.features:
            if ft.kind in ("resonance", "anti-resonance") and f[ok][0] <= ft.freq_hz <= f[ok][-1]:
                ax.axvline(ft.freq_hz, color="0.5", lw=0.6, ls=":")
                ax.annotate(
                    f"{ft.kind}\n{ft.freq_hz:.4g} Hz, zeta {ft.damping_ratio:.3g}",
                    (ft.freq_hz, top),
                    fontsize=7,
                    ha="center",
                    va="top",
                )
    fitted_modes = [md for md in modes or () if md.fit is not None]
    for i, md in enumerate(fitted_modes):
        fm = md.fit
        ax.loglog(
            fm.freq.hz, np.abs(fm.fitted), color="C3", lw=1.3, label="modes fitted one by one" if i == 0 else None
        )
        axp.semilogx(fm.freq.hz, np.degrees(np.angle(fm.fitted)), color="C3", lw=1.1)
        ax.axvline(md.freq_hz, color="0.5", lw=0.6, ls=":")
    ax.set_ylabel("|Y| [m/(N s)]")
    axp.set_ylabel("phase [deg]")
    axp.set_xlabel("frequency [Hz]")
    axp.set_ylim(-185, 185)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", alpha=0.3)
    axp.grid(True, which="both", alpha=0.3)
    ax.set_title(title or (frf.label or "mobility"))
    fig.tight_layout()
    save(fig, path)


def plot_modes(frf: FRF, modes, *, path: str | os.PathLike[str]) -> None:
    """|Y| of each fitted mode in its band, measured and fitted (one panel per mode)."""
    y = frf.to("mobility")
    f = y.freq.hz
    n = max(len(modes), 1)
    ncol = min(3, n)
    nrow = int(np.ceil(n / ncol))
    fig = Figure(figsize=(4 * ncol, 3 * nrow))
    axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
    for ax, md in zip(axes, modes, strict=False):
        sel = (f >= md.band_hz[0]) & (f <= md.band_hz[1]) & np.isfinite(y.values)
        ax.semilogy(f[sel], np.abs(y.values[sel]), color="k", lw=1, label="measured")
        if md.fit is not None:
            ax.semilogy(md.fit.freq.hz, np.abs(md.fit.fitted), color="C3", lw=1.2, label="fit")
            ax.set_title(f"{md.freq_hz:.5g} Hz, zeta {md.damping_ratio:.3g}, nrmse {md.fit.nrmse:.2g}", fontsize=8)
        else:
            ax.set_title(f"near {md.peak_hz:.5g} Hz: not fitted", fontsize=8, color="C3")
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(modes) :]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7)
    fig.suptitle("modes fitted one by one (single mode + residual terms), |Y| [m/(N s)] against Hz", fontsize=9)
    fig.tight_layout()
    save(fig, path)


def plot_coherence(frf: FRF, *, path: str | os.PathLike[str], band_hz: tuple[float, float] | None = None) -> None:
    """Coherence and normalised random error of |H| per frequency."""
    f = frf.freq.hz
    fig = Figure(figsize=(9, 5))
    ax, axe = fig.subplots(2, 1, sharex=True)
    _shade(ax, band_hz)
    if frf.coherence is not None:
        ax.semilogx(f[f > 0], frf.coherence[f > 0], color="k", lw=1)
    else:
        ax.text(
            0.5,
            0.5,
            f"no coherence: this FRF ({frf.estimator}) was not estimated from averages here",
            transform=ax.transAxes,
            ha="center",
        )
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("coherence")
    ax.set_title(f"coherence and random error ({frf.n_averages} averages)")
    err = frf.random_error
    if err is not None:
        axe.loglog(f[f > 0], err[f > 0], color="C0", lw=1)
    else:
        axe.text(0.5, 0.5, "random error needs two or more averages", transform=axe.transAxes, ha="center")
    axe.set_ylabel("normalised random error of |H|")
    axe.set_xlabel("frequency [Hz]")
    for a in (ax, axe):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save(fig, path)


def plot_residuals(
    fits: Sequence[FitResult],
    *,
    path: str | os.PathLike[str],
    chosen: str | None = None,
    failed: dict[str, str] | None = None,
) -> None:
    """Normalised residuals (fitted - measured) / sigma of each model, one
    panel a model (fits on one band share the frequency axis; the modes of a
    mode-by-mode fit get a panel each in a grid); ``failed`` models are named
    with the reason below the panels."""
    n = max(len(fits), 1)
    same_band = len({fr.band_hz for fr in fits}) <= 1
    ncol = 1 if same_band else min(3, n)
    nrow = int(np.ceil(n / ncol))
    fig = Figure(figsize=(9 if ncol == 1 else 4 * ncol, 2.2 * nrow + 0.8 + 0.25 * len(failed or {})))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, sharex=same_band)).ravel()
    for ax, fr in zip(axes, fits, strict=False):
        f = fr.freq.hz
        plot = ax.semilogx if same_band else ax.plot
        plot(f, fr.residuals.real, lw=0.8, label="real")
        plot(f, fr.residuals.imag, lw=0.8, label="imag")
        res = [ft for ft in fr.features if ft.kind == "resonance"]
        name = fr.model.name if same_band or not res else f"mode at {res[0].freq_hz:.5g} Hz"
        mark = " (chosen)" if fr.model.name == chosen else ""
        ax.set_title(
            f"{name}{mark}: chi2/dof {fr.chi2_reduced:.3g}, AIC {fr.aic:.1f}, BIC {fr.bic:.1f}",
            fontsize=9 if ncol == 1 else 7,
        )
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("residual / sigma", fontsize=9 if ncol == 1 else 7)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        if not same_band:
            ax.set_xlabel("frequency [Hz]", fontsize=7)
    for ax in axes[len(fits) :]:
        ax.set_visible(False)
    if same_band:
        axes[-1].set_xlabel("frequency [Hz]")
    lines = [f"{name}: not fitted ({why})" for name, why in (failed or {}).items()]
    if lines:
        fig.text(0.01, 0.005, "\n".join(lines), fontsize=7, color="C3", va="bottom")
    fig.tight_layout(rect=(0, 0.04 * len(lines) / nrow, 1, 1))
    save(fig, path)


_RESPONSE_UNITS = {"accelerance": "m/s^2", "mobility": "m/s", "receptance": "m"}


def _short_reason(reason: str) -> str:
    """ "double hit: 2 pulses, ..." -> "double hit"."""
    return reason.split(":", 1)[0]


def plot_time_records(
    measured: MeasuredFRF, force: Sequence[np.ndarray], response: Sequence[np.ndarray], *, path: str | os.PathLike[str]
) -> None:
    """Force and response records with accepted and rejected hits, and the
    windows of the first accepted hit."""
    fs = measured.fs
    unit = _RESPONSE_UNITS.get(measured.frf.kind, "SI")
    fig = Figure(figsize=(10, 8))
    ax_f, ax_x, ax_zf, ax_zx = fig.subplots(4, 1)
    offset = 0.0
    for r, (fr, xr) in enumerate(zip(force, response, strict=True)):
        t = offset + np.arange(fr.size) / fs
        ax_f.plot(*envelope(t, fr), color="k", lw=0.6)
        ax_x.plot(*envelope(t, xr), color="C0", lw=0.6)
        for det in measured.detections:
            for hit in det.hits:
                if hit.record != r:
                    continue
                th = offset + hit.start / fs
                if hit.accepted:
                    ax_f.axvline(th, color="C2", lw=0.8, zorder=0)
                else:
                    ax_f.plot([th], [hit.peak_force], "x", color="C3", ms=8)
                    ax_f.annotate(
                        f"{hit.number}: {_short_reason(hit.reason)}",
                        (th, hit.peak_force),
                        xytext=(4, -10),
                        textcoords="offset points",
                        fontsize=7,
                        color="C3",
                    )
        offset += fr.size / fs
    ax_f.set_ylabel("force [N]")
    ax_f.margins(y=0.15)
    ax_f.set_title(
        f"{len(measured.accepted)} hits used (green lines), {len(measured.rejected)} rejected "
        "(red x; reasons in hits.csv)",
        fontsize=10,
    )
    ax_x.set_ylabel(f"{measured.response_name} [{unit}]")
    ax_x.set_xlabel("time over all records [s]")
    if measured.accepted:
        hit = measured.accepted[0]
        L = measured.record_samples
        fr = force[hit.record][hit.record_start : hit.record_stop]
        xr = response[hit.record][hit.record_start : hit.record_stop]
        t = np.arange(L) / fs * 1e3
        zoom = min(L, measured.force_window_stop * 4)
        fw = force_window(L, measured.force_window_stop)
        ax_zf.plot(t[:zoom], fr[:zoom], color="k", lw=0.8, label=f"hit {hit.number} force")
        ax_zf.plot(t[:zoom], fw[:zoom] * np.max(np.abs(fr)), color="C1", lw=1, label="force window (scaled)")
        ax_zf.set_xlabel("time in record [ms]")
        ax_zf.set_ylabel("force [N]")
        ax_zf.legend(fontsize=7)
        ew = exponential_window(L, fs, decay_rate=measured.decay_rate, origin=measured.pretrigger_samples)
        ax_zx.plot(*envelope(t, xr), color="C0", lw=0.6, label=f"hit {hit.number} response")
        label = (
            f"exponential window, decay {measured.decay_rate:.3g} 1/s (scaled)"
            if measured.decay_rate
            else "no exponential window (response decays within the record)"
        )
        ax_zx.plot(t, ew * np.max(np.abs(xr)), color="C1", lw=1, label=label)
        ax_zx.set_xlabel("time in record [ms]")
        ax_zx.set_ylabel(f"{measured.response_name} [{unit}]")
        ax_zx.legend(fontsize=7)
    for a in (ax_f, ax_x, ax_zf, ax_zx):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    save(fig, path)
