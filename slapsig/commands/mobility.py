"""FRFs and dynamic mass, stiffness and damping from impact or shaker tests.

Time records (any format slapsig reads, or .npy arrays of shape (3, N):
time, force, response) give an FRF averaged over detected hits (or Welch
segments); FRF files (UFF 58 FRF records, text files of complex values) are
fitted directly.  A lumped model is fitted (linear rational start, complex
nonlinear least squares weighted by coherence), with uncertainties from the
Jacobian and a bootstrap over hits; --model auto chooses by BIC among the
models that describe the FRF and, when none does, exits 2 naming each one's
misfit (a model named with --model is fitted anyway, its misfit on the first
line).  --model modes fits peak by peak (peaks on the log magnitude, with a
bootstrap over hits per mode), and flags damping whose half-power bandwidth
is under 3 frequency lines.  The seeds' asymptote method is reported beside
it as a biased comparison.  An sdof or series fit ends with `slapsig
simulate` commands, ready to paste, that run --engine's lumped model with
the fitted parameters.

Writes mobility.json, frf.csv, hits.csv and figures into --out.

examples:
  slapsig mobility hammer.tdms --force hammer --response acc_ts --band 20 2000
  slapsig mobility measurements_*.npy --force force --response acceleration --model modes --band 300 5000
  slapsig mobility meas_point_1.txt --kind accelerance --df-hz 1 --model modes --band 10 1000
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from slapsig.errors import ChannelError, FitError, SignalError
from slapsig.output import atomic_dir, write_json

MODEL_CHOICES = ("auto", "sdof", "series", "series-suspended", "2dof", "modes")
#: The engine of the follow-up `slapsig simulate` command when --engine is not given (the bundled demo's).
DEFAULT_ENGINE = "honda-crf450r"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", metavar="FILE", help="recording(s) with force and response, or an FRF file")
    p.add_argument("--force", metavar="CH", help="force channel (role force)")
    p.add_argument("--response", metavar="CH", help="response channel (acceleration, velocity or displacement)")
    p.add_argument("--channels", metavar="MAP.toml", help="channel map for the recording(s)")
    p.add_argument(
        "--model",
        choices=MODEL_CHOICES,
        default="auto",
        help="model to fit; auto chooses by the information criterion; modes fits peak by peak",
    )
    p.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="fitting band in Hz")
    p.add_argument("--out", metavar="DIR", default="mobility-out", help="output folder (default %(default)s)")
    p.add_argument(
        "--method",
        choices=("hits", "segments"),
        default="hits",
        help="average over detected hits (impact hammer) or Welch segments (shaker)",
    )
    p.add_argument("--estimator", choices=("H1", "H2", "Hv"), default="H1")
    p.add_argument("--nperseg", type=int, default=4096, help="segment length for --method segments")
    p.add_argument("--record-s", type=float, help="record length per hit in s (default: from the hit spacing)")
    p.add_argument(
        "--exp-decay",
        default="auto",
        metavar="auto|none|RATE",
        help="exponential window decay rate in 1/s (default: auto, only where the response has not decayed)",
    )
    p.add_argument(
        "--response-offset",
        choices=("none", "channel", "pretrigger"),
        default="none",
        help="offset removed from the response: none (AC-coupled transducers; default), the channel's "
        "median, or each record's pre-trigger mean (a free structure still moving from earlier hits)",
    )
    p.add_argument(
        "--double-hit-s",
        type=float,
        default=0.05,
        help="pulses closer than this are one impact, i.e. a double hit (default %(default)s s)",
    )
    p.add_argument("--bootstrap", type=int, default=100, help="bootstrap resamples over hits (0: none)")
    p.add_argument("--criterion", choices=("aic", "bic"), default="bic")
    p.add_argument(
        "--kind",
        choices=("accelerance", "mobility", "receptance"),
        help="kind of a text FRF file (UFF records say it themselves)",
    )
    p.add_argument("--df-hz", type=float, help="frequency step of a text FRF holding only complex values")
    p.add_argument("--f0-hz", type=float, default=0.0, help="first frequency of such a file (default 0)")
    p.add_argument("--frf-index", type=int, default=0, help="which FRF record of a UFF file to fit")
    p.add_argument(
        "--engine",
        default=DEFAULT_ENGINE,
        metavar="NAME|TOML",
        help="engine whose lumped model the fitted sdof/series parameters are offered to, in a ready-to-paste "
        "`slapsig simulate` command (default %(default)s)",
    )
    p.add_argument(
        "--response-role",
        choices=("acceleration", "velocity"),
        default="acceleration",
        help="what row 3 of a .npy hit array holds",
    )


def _exp_decay(text: str):
    if text == "auto":
        return "auto"
    if text.lower() in ("none", "0", "off"):
        return None
    try:
        v = float(text)
    except ValueError:
        raise SignalError(f"--exp-decay {text!r}: expected auto, none or a decay rate in 1/s") from None
    if not (np.isfinite(v) and v >= 0):
        raise SignalError(f"--exp-decay {text!r}: the decay rate must be >= 0 (1/s)")
    return v


def _read_recording(path: Path, args):
    if path.suffix.lower() == ".npy":
        from slapsig.mobility.io import load_hit_array

        return load_hit_array(path, response_role=args.response_role)
    import slapsig

    return slapsig.read(path, channels=args.channels)


def run(args: argparse.Namespace) -> int:
    from slapsig.mobility.io import is_frf_file, read_frf_file
    from slapsig.output import check_output

    check_output(args.out, overwrite=getattr(args, "overwrite", False))  # before any work
    paths = [Path(f) for f in args.files]
    for p in paths:
        if not p.exists():
            raise SignalError(f"{p}: no such file")
    frf_flags = [is_frf_file(p) for p in paths]
    measured = None
    records = None
    if all(frf_flags):
        if len(paths) > 1:
            raise SignalError("give one FRF file at a time (several time records may be averaged, FRFs not)")
        frfs = read_frf_file(paths[0], df_hz=args.df_hz, f0_hz=args.f0_hz, kind=args.kind)
        if not 0 <= args.frf_index < len(frfs):
            raise SignalError(f"{paths[0]}: --frf-index {args.frf_index} outside 0..{len(frfs) - 1}")
        frf = frfs[args.frf_index]
    elif any(frf_flags):
        raise SignalError("mixing FRF files and time records is not supported; give one kind of input")
    else:
        if not args.force or not args.response:
            raise ChannelError("time records need --force CH and --response CH (the force and response channels)")
        recs = [_read_recording(p, args) for p in paths]
        from slapsig.mobility.hammer import measure_frf

        kw = {"estimator": args.estimator}
        if args.method == "hits":
            kw.update(
                exp_decay=_exp_decay(args.exp_decay),
                record_s=args.record_s,
                double_hit_s=args.double_hit_s,
                response_offset=args.response_offset,
            )
        else:
            kw.update(nperseg=args.nperseg)
        measured = measure_frf(recs, force=args.force, response=args.response, method=args.method, **kw)
        frf = measured.frf
        records = ([r[args.force].data for r in recs], [r[args.response].data for r in recs])
    band = tuple(args.band) if args.band else None
    summary, fit, selection, modes = _fit(frf, args, band)
    from slapsig._version import __version__

    summary = {
        "slapsig_version": __version__,
        "inputs": {
            "files": [os.fspath(p) for p in paths],
            "force": args.force,
            "response": args.response,
            "channels": args.channels,
        },
        "settings": {
            "model": args.model,
            "method": args.method,
            "estimator": args.estimator,
            "band_hz": args.band,
            "bootstrap": args.bootstrap,
            "criterion": args.criterion,
            "exp_decay": args.exp_decay,
            "record_s": args.record_s,
            "response_offset": args.response_offset,
            "engine": args.engine,
        },
        **summary,
        "hits": None if measured is None or measured.method != "hits" else measured.hits_summary(),
    }
    out = Path(args.out)
    with atomic_dir(out, inputs=tuple(paths)) as tmp:
        _write(tmp, frf, fit, selection, modes, measured, records, summary)
    _print(summary, out)
    return 0


def _fit(frf, args, band):
    from slapsig.errors import MobilityFitWarning
    from slapsig.mobility.asymptote import asymptote_bias, asymptote_method
    from slapsig.mobility.fit import check_band, fit_model, fit_modes, select_model

    band = check_band(frf, band)
    nboot = args.bootstrap if (frf.spectra is not None and frf.spectra.n >= 3) else 0
    selection = None
    modes = None
    fit = None
    summary: dict = {
        "frf": {
            "kind": frf.kind,
            "estimator": frf.estimator,
            "n_averages": frf.n_averages,
            "label": frf.label,
            "window_decay_1_s": frf.window_decay,
            "freq_range_hz": [float(frf.freq.hz[0]), float(frf.freq.hz[-1])],
            "df_hz": float(np.median(np.diff(frf.freq.hz))) if len(frf.freq) > 1 else None,
        },
        "band_hz": list(band),
    }
    if args.model == "modes":
        modes = fit_modes(frf, band_hz=band, bootstrap=nboot, warn=True)
        summary["model"] = "modes"
        summary["bootstrap_resamples"] = nboot
        summary["modes"] = [
            {
                "peak_hz": md.peak_hz,
                "freq_hz": md.freq_hz,
                "damping_ratio": md.damping_ratio,
                "damping_ratio_ci": list(md.damping_ratio_ci),
                "damping_resolved": md.damping_resolved,
                "damping_ratio_bootstrap_std": md.damping_ratio_boot_std,
                "band_hz": list(md.band_hz),
                "error": md.error,
                "fit": None if md.fit is None else md.fit.summary(),
            }
            for md in modes
        ]
        return summary, None, None, modes
    if args.model == "auto":
        selection = select_model(frf, criterion=args.criterion, band_hz=band)
        fit = selection.best_fit
        if nboot:
            from slapsig.mobility.fit import bootstrap_hits

            fit = bootstrap_hits(fit, frf, n_boot=nboot)
        for note in fit.warnings:
            warnings.warn(note, MobilityFitWarning, stacklevel=2)
        summary["model_selection"] = {
            "criterion": args.criterion,
            "chosen": selection.best,
            "models": selection.table(),
        }
    else:
        fit = fit_model(frf, args.model, band_hz=band, bootstrap=nboot)
    summary["model"] = fit.model.name
    summary["fit"] = fit.summary()
    summary["lack_of_fit"] = fit.lack_of_fit
    if fit.model.name in ("sdof", "series"):
        # for `slapsig simulate --mode lumped --set KEY=VALUE` (see FitResult.lumped_overrides)
        summary["lumped_overrides"] = {part: fit.lumped_overrides(part) for part in ("skirt", "block")}
        summary["simulate_commands"] = simulate_commands(summary["lumped_overrides"], args.engine)
    try:
        a = asymptote_method(frf, band_hz=band)
        ref = None
        if {"M", "K", "C"} <= set(fit.params):  # the seeds' parameters are in the fitted model
            zeta = fit.params["C"] / (2 * np.sqrt(fit.params["K"] * fit.params["M"]))
            ref = {
                "zeta_from_fit": zeta,
                "expected_bias_ratio": asymptote_bias(zeta),
                "ratio_to_fit": {"M": a.M / fit.params["M"], "K": a.K / fit.params["K"], "C": a.C / fit.params["C"]},
            }
        summary["asymptote_method"] = {**a.summary(), "comparison": ref}
    except FitError as exc:
        summary["asymptote_method"] = {"not_applicable": str(exc)}
    return summary, fit, selection, modes


def simulate_commands(overrides: dict[str, dict[str, float]], engine: str) -> dict[str, str]:
    """Per part ("block", "skirt"): a `slapsig simulate` command line, ready to
    paste, running the lumped model of ``engine`` at its own operating speed
    with the fitted mass, stiffness and damping.  The keys are checked against
    the engine spec (a SpecError names a wrong one)."""
    import shlex

    from model.spec import apply_overrides, load_engine

    spec = load_engine(engine)
    out = {}
    for part, ov in overrides.items():
        apply_overrides(spec, ov)  # the dotted keys exist and the values are valid for this engine
        sets = " ".join(f"--set {k}={v:.6g}" for k, v in ov.items())
        out[part] = (
            f"slapsig simulate --engine {shlex.quote(str(engine))} --rpm {spec.operating.speed_rpm:g} "
            f"--mode lumped {sets}"
        )
    return out


def _write(tmp: Path, frf, fit, selection, modes, measured, records, summary) -> None:
    from slapsig.mobility import plots

    write_json(tmp / "mobility.json", summary)
    y = frf.to("mobility")
    f = y.freq.hz
    coh = frf.coherence if frf.coherence is not None else np.full(f.shape, np.nan)
    err = frf.random_error if frf.random_error is not None else np.full(f.shape, np.nan)
    fitted = np.full(f.shape, np.nan, dtype=np.complex128)
    if fit is not None:
        idx = np.searchsorted(f, fit.freq.hz)
        fitted[idx] = fit.fitted
    with open(tmp / "frf.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "freq_hz",
                f"{frf.kind}_re",
                f"{frf.kind}_im",
                "mobility_re",
                "mobility_im",
                "mobility_abs",
                "mobility_phase_deg",
                "coherence",
                "random_error",
                "fit_mobility_re",
                "fit_mobility_im",
            ]
        )
        for row in zip(
            f,
            frf.values.real,
            frf.values.imag,
            y.values.real,
            y.values.imag,
            np.abs(y.values),
            np.degrees(np.angle(y.values)),
            coh,
            err,
            fitted.real,
            fitted.imag,
            strict=True,
        ):
            w.writerow([f"{v:.10g}" for v in row])
    if measured is not None and measured.method == "hits":
        with open(tmp / "hits.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            cols = list(measured.hits[0].as_dict())
            w.writerow(cols)
            for h in measured.hits:
                d = h.as_dict()
                w.writerow([f"{d[c]:.6g}" if isinstance(d[c], float) else d[c] for c in cols])
        plots.plot_time_records(measured, records[0], records[1], path=tmp / "time_records.png")
    band = tuple(summary["band_hz"])
    plots.plot_coherence(frf, path=tmp / "coherence.png", band_hz=band)
    if modes is not None:
        fits = [md.fit for md in modes if md.fit is not None]
        plots.plot_frf(
            frf, None, path=tmp / "frf.png", title="measured mobility (modes fitted one by one)", modes=modes
        )
        plots.plot_modes(frf, modes, path=tmp / "modes.png")
        if fits:
            plots.plot_residuals(fits, path=tmp / "residuals.png")
        with open(tmp / "modes.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["mode", "peak_hz", "freq_hz", "damping_ratio", "modal_mass_kg", "nrmse", "error"])
            for i, md in enumerate(modes, 1):
                mm = md.fit.params["m"] * md.fit.model.sign if md.fit is not None else float("nan")
                w.writerow(
                    [
                        i,
                        f"{md.peak_hz:.6g}",
                        f"{md.freq_hz:.6g}",
                        f"{md.damping_ratio:.6g}",
                        f"{mm:.6g}",
                        f"{md.fit.nrmse:.4g}" if md.fit is not None else "",
                        md.error,
                    ]
                )
    else:
        plots.plot_frf(frf, fit, path=tmp / "frf.png")
        fits = [fit] if selection is None else [selection.fits[n] for n in selection.fits]
        plots.plot_residuals(
            fits,
            path=tmp / "residuals.png",
            chosen=fit.model.name,
            failed=None if selection is None else selection.failed,
        )


def _print(summary: dict, out: Path) -> None:
    lines = []
    if summary.get("hits"):
        h = summary["hits"]
        lines.append(f"hits: {len(h['used'])} used, {len(h['rejected'])} rejected")
        for r in h["rejected"]:
            lines.append(f"  rejected hit {r['hit']} at {r['time_s']:.4f} s: {r['reason']}")
    if summary.get("model") == "modes":
        for md in summary["modes"]:
            if md["fit"] is None:
                lines.append(f"mode near {md['peak_hz']:.5g} Hz: {md['error']}")
                continue
            lo, hi = md["damping_ratio_ci"]
            boot = (
                f", bootstrap +- {md['damping_ratio_bootstrap_std']:.2g}"
                if np.isfinite(md["damping_ratio_bootstrap_std"])
                else ""
            )
            state = "" if md["damping_resolved"] else "; damping NOT resolved (bandwidth under 3 lines)"
            lines.append(
                f"mode {md['freq_hz']:.5g} Hz, zeta {md['damping_ratio']:.3g} (95 % {lo:.3g}..{hi:.3g}{boot}){state}"
            )
    elif "fit" in summary:
        fs = summary["fit"]
        q = fs["fit_quality"]
        verdict = (
            f": DOES NOT FIT, misses the FRF by {q['nrmse'] * 100:.0f} % rms"
            if summary.get("lack_of_fit")
            else f", misfit {q['nrmse'] * 100:.2g} % rms"
        )
        model_line = (
            f"model {fs['model']} in {fs['band_hz'][0]:.4g}-{fs['band_hz'][1]:.4g} Hz{verdict} "
            f"(chi2/dof {q['chi2_reduced']:.3g})"
        )
        # a fit that does not describe the data says so first
        if summary.get("lack_of_fit"):
            lines.insert(0, model_line)
        else:
            lines.append(model_line)
        for name, p in fs["parameters"].items():
            ci = next(v for k, v in p.items() if k.startswith("ci"))
            boot = f", bootstrap +- {p['bootstrap_std']:.2g}" if np.isfinite(p["bootstrap_std"]) else ""
            lines.append(
                f"  {name} = {p['value']:.5g} {p['unit']} +- {p['std']:.2g} (95 % {ci[0]:.5g}..{ci[1]:.5g}{boot})"
            )
    if summary.get("simulate_commands"):
        cmds = summary["simulate_commands"]
        lines.append(f"the lumped model with this structure as the engine's block:\n  {cmds['block']}")
        lines.append(f"or as its skirt:\n  {cmds['skirt']}")
    lines.append(f"wrote {out}")
    print("\n".join(lines), file=sys.stdout)
