"""The figures and the page of ``slapsig validate`` (``index.html``).

Figures (PNG, written into the output folder):

``events.png``
    measured against predicted event angles per side: angle in the cycle
    against cycle (a row per cycle), predicted events as bars, detected
    slaps as dots (filled: matched), valve-coincident detections as crosses;
``scalograms.png``
    Morlet CWT (omega0 = 8) of each side's accelerometer, measured beside
    predicted, over three cycles (seed 004 Figs 15-17);
``levels.png``
    band-passed SPL at each microphone and band power of each
    accelerometer against crank angle, measured against predicted
    (ensemble over the cycles; seed 004 Fig 14);
``model.png``
    the model's reference cycle: side force, eccentricities, minimum film
    thickness and impact power, predicted events marked;
``cycles.png``
    pressure, IMEP and speed of every cycle, in bar and rpm;
``structure.png``
    the structural response used (only when one was given).

The page (:class:`slapsig.report.builder.Report`, Jinja templates) has the
verdict first, then the figures, the match table, data quality, the
mobility (when given) and the provenance last.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.report import figures as F
from slapsig.report.builder import Report

if TYPE_CHECKING:
    from slapsig.validate.result import ValidationResult

__all__ = ["write_figures", "write_page", "N_CYCLES_PLOTTED"]

#: Consecutive cycles drawn in the scalograms (seed 004 Figs 15-17 show three).
N_CYCLES_PLOTTED = 3
_SIDES = ("TS", "ATS")


def _valves(r: ValidationResult) -> dict[str, float]:
    return dict(r.analysis.events.valves)


def _events_figure(r: ValidationResult, folder: Path) -> str:
    det_all = r.events_table()
    fig, axes = F.figure(2, 1, row_height=3.2)
    n = int(r.cycles.size)
    for ax, side in zip(axes[:, 0], _SIDES, strict=True):
        pred = r.predicted[r.predicted["side"] == side]
        ax.scatter(pred["crank_deg"], pred["cycle"], marker="|", s=90, c="0.55", lw=1.2, label="predicted", zorder=2)
        mine = det_all[(det_all["source"] == "detected") & (det_all["side"] == side)]
        slap = mine[mine["label"] == "slap"]
        hit, miss = slap[slap["matched"].astype(bool)], slap[~slap["matched"].astype(bool)]
        colour = F.SIDE_COLOURS[side]
        ax.scatter(hit["crank_deg"], hit["cycle"], s=18, c=colour, label="detected, matched", zorder=3)
        ax.scatter(
            miss["crank_deg"],
            miss["cycle"],
            s=18,
            facecolors="none",
            edgecolors=colour,
            label="detected, unmatched",
            zorder=3,
        )
        other = mine[mine["label"] != "slap"]
        if len(other):
            ax.scatter(other["crank_deg"], other["cycle"], s=14, marker="x", c="tab:green", label="valve-coincident")
        ax.set_xlim(0.0, 720.0)
        rows = F.cycle_marks(ax, (0.0, 720.0), valves=_valves(r), label=ax is axes[0, 0])
        ax.set_xticks(np.arange(0, 721, 90))
        ax.set_ylabel(f"{side}\ncycle")
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, borderaxespad=0.0)
        if rows:
            ax.set_title(" ", pad=F.title_pad(rows))
    axes[-1, 0].set_xlabel("crank angle in the cycle (deg, 0 = firing TDC)")
    fig.suptitle(
        f"{r.title}\ndetected slaps against the {r.prediction.mode} model's events, {n} cycles "
        f"(tolerance {r.settings.tolerance_deg:g} deg)",
        fontsize=10,
    )
    return F.save(fig, folder / "events.png").name


def _window(r: ValidationResult) -> tuple[float, float]:
    cyc = r.analysis.crank.cycles
    cyc = cyc[cyc["cycle"].isin(r.cycles)]
    k = min(N_CYCLES_PLOTTED, len(cyc))
    return float(cyc["t_start_s"].iloc[0]), float(cyc["t_end_s"].iloc[k - 1])


def _scalogram_figure(r: ValidationResult, folder: Path) -> str | None:
    from slapsig.signal.wavelets import scalogram

    sig = {s.side: (name, s) for name, s in r.signals.items()}
    if not sig:
        return None
    a = r.analysis
    t0, t1 = _window(r)
    rng = (float(a.crank.angle(t0)), float(a.crank.angle(t1)))
    lo, hi = r.settings.band
    fig, axes = F.figure(len(sig), 2, row_height=3.0, sharex=True)
    for row, side in enumerate(s for s in _SIDES if s in sig):
        name, s = sig[side]
        ch = a.recording[name]
        i0, i1 = int(np.ceil((t0 - ch.t0) * ch.fs)), int(np.floor((t1 - ch.t0) * ch.fs))
        for col, (what, x) in enumerate((("measured", ch.read(i0, i1)), ("predicted", s.predicted[i0:i1]))):
            ax = axes[row, col]
            sc = scalogram(x, ch.fs, fmin=lo, fmax=hi, n_freqs=48, width=900, t0=ch.t0 + i0 / ch.fs)
            mesh = F.plot_scalogram(ax, sc, a.crank.angle, ref=1e-6, dynamic_range_db=30.0)
            F.cycle_marks(ax, rng, valves=_valves(r), label=False)
            ax.set_xlim(*rng)
            fig.colorbar(mesh, ax=ax, label="dB re 1 um/s^2", pad=0.01)
            ax.set_title(f"{side} {name}: {what}", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel(F.CRANK_LABEL)
    fig.suptitle(
        f"{r.title}\nMorlet CWT (omega0 = 8) of the block acceleration, measured (left) and predicted "
        f"(right), {N_CYCLES_PLOTTED} cycles; each panel spans 30 dB",
        fontsize=10,
    )
    return F.save(fig, folder / "scalograms.png").name


def _levels_figure(r: ValidationResult, folder: Path) -> str | None:
    rows = [("spl", k) for k in r.sound] + [("bp", k) for k in r.signals]
    if not rows:
        return None
    fig, axes = F.figure(len(rows), 1, row_height=2.3)
    for ax, (kind, name) in zip(axes[:, 0], rows, strict=True):
        if kind == "spl":
            s = r.sound[name]
            ax.plot(s.angle_deg, s.measured_history_db, color="k", lw=0.9, label=f"measured {s.measured_db:.1f} dB")
            if s.predicted_db is not None:
                ax.plot(
                    s.angle_deg,
                    s.predicted_history_db,
                    color="tab:purple",
                    lw=0.9,
                    label=f"predicted {s.predicted_db:.1f} dB (uncalibrated)",
                )
                if s.calibration_db is not None:
                    ax.plot(
                        s.angle_deg,
                        s.predicted_history_db + s.calibration_db,
                        color="tab:purple",
                        lw=0.9,
                        ls="--",
                        label=f"CALIBRATED predicted ({s.calibration_db:+.1f} dB, {s.calibration})",
                    )
            ax.set_ylabel(f"{name}\nSPL (dB re 20 uPa)", fontsize=8)
        else:
            sig = r.signals[name]
            colour = F.SIDE_COLOURS.get(sig.side, "tab:purple")
            ax.plot(sig.angle_deg, sig.measured_db, color="k", lw=0.9, label="measured")
            ax.plot(sig.angle_deg, sig.predicted_db, color=colour, lw=0.6, ls=":", label="predicted alone")
            ax.plot(
                sig.angle_deg,
                sig.predicted_seen_db,
                color=colour,
                lw=0.9,
                label=f"predicted in the measured background: r = {sig.correlation:.2f}, best lag "
                f"{sig.lag_deg:+.0f} deg (r = {sig.correlation_at_lag:.2f})",
            )
            top = np.nanmax(np.concatenate([sig.measured_db, sig.predicted_db]))
            ax.set_ylim(top - 45.0, top + 3.0)
            ax.set_ylabel(f"{name}\nband power\n(dB re (1 um/s^2)^2)", fontsize=8)
        ax.set_xlim(0.0, 720.0)
        ax.set_xticks(np.arange(0, 721, 90))
        F.cycle_marks(ax, (0.0, 720.0), valves=_valves(r), label=ax is axes[0, 0])
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("crank angle in the cycle (deg, 0 = firing TDC)")
    lo, hi = r.settings.band
    fig.suptitle(
        f"{r.title}\nband-passed {lo:g}-{hi:g} Hz SPL and band power against crank angle, "
        f"ensemble over {r.cycles.size} cycles (as seed 004 Fig 14)",
        fontsize=10,
    )
    return F.save(fig, folder / "levels.png").name


def _model_figure(r: ValidationResult, folder: Path) -> str:
    tr = r.prediction.reference_traces()
    th = tr["crank_deg"].to_numpy(float)
    spec = r.analysis.spec
    clearance = spec.piston.clearance if spec is not None else float("nan")
    panels = []
    panels.append(
        (
            "side force (kN)",
            [
                (c, f"{lab}", 1e-3)
                for c, lab in (("side_force_qs_n", "quasi-static"), ("side_force_n", "transient (film)"))
                if c in tr
            ],
        )
    )
    panels.append(
        ("eccentricity (um)", [(c, lab, 1e6) for c, lab in (("e_t_m", "e_t top"), ("e_b_m", "e_b bottom")) if c in tr])
    )
    panels.append(
        ("min. film (um)", [(c, lab, 1e6) for c, lab in (("h_min_ts_m", "TS"), ("h_min_ats_m", "ATS")) if c in tr])
    )
    panels.append(
        (
            "impact power (W)",
            [
                (c, lab, 1.0)
                for c, lab in (
                    ("impact_power_ts_w", "TS"),
                    ("impact_power_ats_w", "ATS"),
                    ("contact_force_ts_n", "TS contact (N)"),
                    ("contact_force_ats_n", "ATS contact (N)"),
                )
                if c in tr
            ],
        )
    )
    panels = [p for p in panels if p[1]]
    fig, axes = F.figure(len(panels), 1, row_height=1.9)
    colours = ("tab:red", "tab:blue", "tab:orange", "tab:cyan")
    for ax, (label, cols) in zip(axes[:, 0], panels, strict=True):
        for (c, lab, scale), colour in zip(cols, colours, strict=False):
            ax.plot(th, tr[c].to_numpy(float) * scale, lw=0.8, color=colour, label=lab)
        if label.startswith("eccentricity"):
            for sgn in (1, -1):
                ax.axhline(sgn * clearance * 1e6, color="0.5", lw=0.6, ls=":")
        ax.set_ylabel(label, fontsize=8)
        ax.legend(loc="upper right", fontsize=7, ncols=2)
        ax.set_xlim(0.0, 720.0)
        F.cycle_marks(ax, (0.0, 720.0), valves=_valves(r), label=False)
    cl = r.prediction.classes
    F.mark_events(axes[0, 0], cl["crank_deg"].to_numpy(float), sides=list(cl["side"]), labels=list(cl["event_class"]))
    axes[-1, 0].set_xticks(np.arange(0, 721, 90))
    axes[-1, 0].set_xlabel("crank angle in the reference cycle (deg, 0 = firing TDC)")
    fig.suptitle(
        f"{r.title}\nthe {r.prediction.mode} model's reference cycle (ensemble-average pressure and speed); "
        "+ towards TS; dotted: clearance",
        fontsize=10,
    )
    return F.save(fig, folder / "model.png").name


def _cycles_figure(r: ValidationResult, folder: Path) -> str | None:
    inp = r.model_input
    if inp.trace is None:
        return None
    tr = inp.trace
    fig, axes = F.figure(2, 2, row_height=2.6, sharex=False)
    th = tr.crank_deg
    ax = axes[0, 0]
    for row in tr.pressure:
        ax.plot(th, row / 1e5, lw=0.4, color="0.6")
    ax.plot(th, tr.pressure.mean(axis=0) / 1e5, lw=1.2, color="k", label="ensemble average (model input)")
    ax.set_xlim(0.0, 720.0)
    ax.set_xticks(np.arange(0, 721, 90))
    ax.set_ylabel("pressure (bar)")
    ax.legend(loc="upper right", fontsize=7)
    ax = axes[1, 0]
    if tr.speed_rpm is not None:
        for row in tr.speed_rpm:
            ax.plot(th, row, lw=0.4, color="0.6")
        ax.plot(th, tr.speed_rpm.mean(axis=0), lw=1.2, color="k", label="ensemble average (model input)")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_xlim(0.0, 720.0)
    ax.set_xticks(np.arange(0, 721, 90))
    ax.set_ylabel("speed (rpm)")
    ax.set_xlabel("crank angle in the cycle (deg)")
    pc = inp.per_cycle
    axes[0, 1].bar(pc["cycle"], np.asarray(pc["imep_net_pa"]) / 1e5, color="tab:purple")
    axes[0, 1].set_ylabel("net IMEP (bar)")
    axes[1, 1].plot(pc["cycle"], pc["mean_rpm"], "o-", ms=3, color="k", label="mean")
    axes[1, 1].fill_between(pc["cycle"], pc["min_rpm"], pc["max_rpm"], color="0.8", label="min-max in the cycle")
    axes[1, 1].set_ylabel("speed (rpm)")
    axes[1, 1].set_xlabel("cycle")
    axes[1, 1].legend(loc="lower right", fontsize=7)
    fig.suptitle(f"{r.title}\nmeasured pressure, IMEP and crank speed of every cycle (the model's input)", fontsize=10)
    return F.save(fig, folder / "cycles.png").name


def _structure_figure(r: ValidationResult, folder: Path) -> str | None:
    given = {s: x for s, x in r.structure.items() if x.kind != "engine spec"}
    if not given:
        return None
    f = np.geomspace(20.0, 10000.0, 800)
    fig, axes = F.figure(2, 1, row_height=2.4)
    for side, x in given.items():
        acc = x.accelerance(f)
        ok = np.abs(acc) > 0
        colour = F.SIDE_COLOURS[side]
        axes[0, 0].semilogx(f[ok], 20 * np.log10(np.abs(acc[ok])), color=colour, label=f"{side}: {Path(x.source).name}")
        axes[1, 0].semilogx(f[ok], np.degrees(np.angle(acc[ok])), color=colour)
    for ax in axes[:, 0]:
        ax.axvspan(*r.settings.band, color="0.92", zorder=0)
    axes[0, 0].set_ylabel("|a/F| (dB re 1 (m/s^2)/N)")
    axes[0, 0].legend(loc="lower left", fontsize=7)
    axes[1, 0].set_ylabel("phase (deg)")
    axes[1, 0].set_xlabel("frequency (Hz); grey: the analysis band")
    fig.suptitle(f"{r.title}\nstructural response (accelerance) used for the predicted acceleration", fontsize=10)
    return F.save(fig, folder / "structure.png").name


def write_figures(r: ValidationResult, folder: Path) -> list[str]:
    """The figures (module docstring) into ``folder``; returns their file names."""
    out = [_events_figure(r, folder)]
    for make in (_scalogram_figure, _levels_figure):
        name = make(r, folder)
        if name:
            out.append(name)
    out.append(_model_figure(r, folder))
    for make in (_cycles_figure, _structure_figure):
        name = make(r, folder)
        if name:
            out.append(name)
    return out


_CAPTIONS = {
    "events.png": "Measured against predicted event angles per side, one row per cycle: grey bars the model's "
    "events, dots the detected slaps (filled: matched within the tolerance on the same side), crosses "
    "valve-coincident detections; solid/dotted: firing/gas-exchange TDC, dashed: valve timing.",
    "scalograms.png": "Measured (left) and predicted (right) scalograms of the block acceleration over three "
    "cycles (seed 004 Figs 15-17).",
    "levels.png": "Measured against predicted band-passed SPL and band power against crank angle, ensemble "
    "average over the cycles (seed 004 Fig 14).",
    "model.png": "The model's reference cycle: side force, eccentricities, minimum film thickness and impact "
    "power; the predicted events (P1, P2, ...) marked at the top.",
    "cycles.png": "Measured pressure (bar), net IMEP (bar) and crank speed (rpm) of every cycle: the model's input.",
    "structure.png": "The structural response (accelerance) that turns the model's forces into block acceleration.",
}


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return format(v, spec)


def _match_section(rep: Report, r: ValidationResult, s: dict[str, Any]) -> None:
    m = s["match"]
    rep.add_heading("Match")
    e = r.explained
    rep.add_text(
        f"Detected events of the {s['events']['cycles']} complete cycles against the model's events placed on "
        f"the same cycles, matched one-to-one within {m['tolerance_deg']:g} deg CA and side-aware (a TS "
        "prediction needs a TS detection), by optimal assignment (slapsig.validate.match). Detections labelled "
        "valve-coincident take part; the "
        f"{e['valve_coincident_left_to_valves']} of them no prediction matched are left to the valve train "
        f"(the model predicts no valve events), and {e['valve_coincident_matched']} matched a prediction. "
        f"Explained: {e['matched']} of {e['counted']} detected slaps."
    )
    rep.add_table(
        r.classes[
            [
                "event_class",
                "side",
                "crank_deg",
                "methods",
                "power_db",
                "n_cycles",
                "matched",
                "fraction_detected",
                "error_deg_median",
            ]
        ],
        caption="per predicted event: in how many cycles a detected slap matched it",
        float_format="{:.3g}",
    )
    rows = {
        "detected events (a)": m["n_a"],
        "detected slaps counted": e["counted"],
        "predicted events (b)": m["n_b"],
        "matched pairs TP": m["tp"],
        "detected, not predicted FP (valve-coincident included)": m["fp"],
        "predicted, not detected FN": m["fn"],
        "detected slaps explained": _fmt(e["explained"]),
        "precision (all detections)": _fmt(m["precision"]),
        "recall (predicted events detected)": _fmt(m["recall"]),
        "F1": _fmt(m["f1"]),
        "chance precision (random angles)": _fmt(m["chance"]["pooled"]),
        "onset error mean / median / max (deg)": " / ".join(
            _fmt(m[k]) for k in ("error_deg_mean", "error_deg_median", "error_deg_max")
        ),
        "onset error mean / median / max (ms)": " / ".join(
            _fmt(m[k]) for k in ("error_ms_mean", "error_ms_median", "error_ms_max")
        ),
        "bias detected - predicted (deg)": _fmt(m["bias_deg"]),
    }
    rep.add_table(rows, caption="match metrics")
    rep.add_table(
        [{"stroke": k, **v} for k, v in m["per_stroke"].items()],
        caption="per stroke: predicted events and how many were detected",
        float_format="{:.3g}",
    )
    rep.add_table(r.match.pairs, caption="all matched pairs (matches.csv)", float_format="{:.5g}", collapsed=True)


def _signals_section(rep: Report, r: ValidationResult, s: dict[str, Any]) -> None:
    rep.add_heading("Signals and sound")
    if r.signals:
        rep.add_table(
            [
                {
                    "channel": k,
                    "side": v["side"],
                    "force": v["force_column"],
                    "measured Leq (dB re 1 um/s^2)": v["measured_leq_db"],
                    "predicted Leq": v["predicted_leq_db"],
                    "difference (dB)": v["level_difference_db"],
                    "band-power r": v["band_power_correlation"],
                    "best lag (deg)": v["band_power_lag_deg"],
                    "r at lag": v["band_power_correlation_at_lag"],
                }
                for k, v in s["signals"].items()
            ],
            caption="block acceleration, band-passed: measured against predicted (positive lag: prediction late)",
            float_format="{:.3g}",
        )
        for side, x in r.structure.items():
            rep.add_text(f"Structure {side}: {x.provenance}.", small=True)
    if r.sound:
        rep.add_table(
            [
                {
                    "microphone": k,
                    "distance (m)": v["distance_m"],
                    "distance from": v["distance_from"],
                    "measured (dB re 20 uPa)": v["measured_spl_db"],
                    "predicted, uncalibrated": v["predicted_spl_db"],
                    "predicted - measured": v["predicted_minus_measured_db"],
                    "calibration": v["calibration"],
                    "CALIBRATED predicted": v["calibrated_predicted_spl_db"],
                }
                for k, v in s["sound"].items()
            ],
            caption="band-passed SPL, energy average over the cycles (seed 004's average noise level)",
            float_format="{:.3g}",
        )
    rep.add_heading("Sound levels: the model against seed 004", level=3)
    rep.add_text(r.gap.text)
    rep.add_text(
        "Seed 004 section 8.1 reports 106.04 dB measured, 104.05 dB transient and 105.26 dB quasi-static "
        "(band-passed, 3500 rpm, 40 Nm, 1 m). No calibration is applied unless asked for "
        "(--spl-calibration measured or an offset in dB), and a calibrated level is labelled CALIBRATED."
    )


def _quality_section(rep: Report, s: dict[str, Any]) -> None:
    q = s["data_quality"]
    rep.add_heading("Data quality")
    rep.add_table(
        [
            {
                "channel": c["channel"],
                "role": c["role"],
                "side": c["side"],
                "unit": c["unit"],
                "rate (Hz)": c["fs_hz"],
                "calibration": c["calibration"],
                "role from": c["role_from"],
                "clipped samples": c["clipped_samples"],
                "non-finite samples": c["nonfinite_samples"],
            }
            for c in q["channels"]
        ],
        caption="channels: calibration, clipping, gaps (non-finite samples)",
        float_format="{:.6g}",
    )
    ca = q["crank_angle"]
    peg = q["pressure_pegging"]
    rep.add_table(
        {
            "crank angle from": ca["method"],
            "complete cycles": ca["complete_cycles"],
            "firing TDC from": ca["tdc_source"],
            "TDC offset (deg)": ca["tdc_offset_deg"],
            "TDC uncertainty (deg)": ca["tdc_uncertainty_deg"],
            "pressure pegging": peg.get("method", "no pressure channel"),
            "pressure at intake BDC (bar)": None if "intake_bdc_pa" not in peg else peg["intake_bdc_pa"] / 1e5,
        },
        caption="crank angle, TDC source and pressure",
        float_format="{:.4g}",
    )
    for note in ca["notes"]:
        rep.add_text(note, small=True)


def _provenance_section(rep: Report, r: ValidationResult, s: dict[str, Any]) -> None:
    rep.add_heading("Provenance")
    rep.add_table({k: v for k, v in s["inputs"].items()}, caption="inputs (sha256 of every file)")
    rep.add_table(s["versions"], caption="versions")
    flat = {
        k: (", ".join(f"{a}={b}" for a, b in v.items()) if isinstance(v, dict) else v) for k, v in s["settings"].items()
    }
    rep.add_table(flat, caption="validation settings")
    mi = s["model_input"]
    rep.add_table(
        {
            "engine": mi["engine"],
            "pressure": mi["pressure"],
            "pressure step (deg)": mi["pressure_step_deg"],
            "speed (rpm)": mi["speed_rpm"],
            "speed from": mi["speed_from"],
            "speed fluctuation in the cycle": mi["speed_fluctuation_in_cycle"],
            "model runs": "reference: " + s["model"]["reference"] + "; every cycle: quasi-static",
        },
        caption="model input",
        float_format="{:.4g}",
    )
    spread = r.prediction.qs_spread
    if len(spread):
        rep.add_table(
            spread,
            caption="quasi-static reversals of every cycle around those of the average cycle: what cycle-to-cycle "
            "variation does to a predicted angle (why one transient cycle stands for all)",
            float_format="{:.3g}",
        )
    with rep.details("detector settings"):
        rep.add_table(s["analysis"]["settings"]["detector"], float_format="{:.5g}")
    with rep.details("model summary (reference run)"):
        rep.add_code(_json(s["model"]["summary"]))
    with rep.details("processing history"):
        for step in s["history"]:
            rep.add_text(step, small=True)
    if s["warnings"]:
        with rep.details(f"warnings ({len(s['warnings'])})", open=True):
            for w in s["warnings"]:
                rep.add_text(w, small=True)
    rep.add_text(f"Tables: {', '.join(s['tables'])}; summary.json.", small=True)


def _json(obj: Any) -> str:
    import json

    return json.dumps(obj, indent=1, sort_keys=False, allow_nan=True, default=str)


def _is_demo(r: ValidationResult) -> bool:
    from slapsig.datasets import path as dataset_path

    demo = dataset_path("demo").resolve()
    return demo in Path(r.analysis.path).resolve().parents


def write_page(r: ValidationResult, s: dict[str, Any], folder: Path) -> Path:
    """``index.html`` in ``folder`` (module docstring)."""
    rep = Report(f"slapsig validate: {r.title}", toc=True)
    if s["synthetic"]:
        text = "SYNTHETIC data: this recording was generated, not measured."
        if _is_demo(r):
            text += (
                " It is the bundled demo (datasets/demo), whose slap events were placed by the transient model: "
                "agreement shows that the pipeline works, not that the model is right."
            )
        rep.add_note(text)
    v = r.verdict
    rep.add_heading("Verdict")
    rep.add_verdict(v.status, v.headline, v.numbers, v.lines)
    rep.add_heading("Figures")
    for name in s["figures"]:
        rep.add_figure(folder / name, caption=_CAPTIONS.get(name, name))
    _match_section(rep, r, s)
    _signals_section(rep, r, s)
    _quality_section(rep, s)
    if any(x.kind != "engine spec" for x in r.structure.values()):
        rep.add_heading("Mobility")
        for side, x in r.structure.items():
            rep.add_text(f"{side}: {x.provenance} ({x.source}, sha256 {x.sha256 or '-'}).")
    _provenance_section(rep, r, s)
    return rep.save(folder / "index.html")
