"""Run the bundled tribodynamic model for an engine and operating point.

Writes summary.json, predicted_events.csv, traces.csv (impacts.csv in lumped
mode) and figures against crank angle into --out, atomically: side force
(seed 004 Fig 8), eccentricities (Fig 9), their velocities (Fig 10,
transient), minimum film thickness, sound power levels per side (Fig 12)
and SPL at the microphone (Figs 13-14) in transient mode, block
acceleration in lumped mode.  The transient summary holds the solver's
diagnostics and the sound levels, including the energy average of the
band-passed (450-3500 Hz) predicted microphone signal.

  slapsig simulate --engine honda-crf450r --rpm 3500 --torque 40
  slapsig simulate --engine my_engine.toml --rpm 2000 --pressure p.csv --mode lumped
  slapsig simulate --engine honda-crf450r --rpm 3500 --set piston.clearance=20um --set step_deg=0.5
  slapsig simulate --engine honda-crf450r --rpm 4250 --torque 42 --mode transient --set cavitation=jfo
  slapsig simulate --engine honda-crf450r --rpm 3500 --mode transient --set piston.clearance=45um \
      --set initial_state=simulation --out sweep45   (starts from the end of the run in ./simulation)

--set KEY=VALUE: a dotted key (piston.clearance=20um) overrides the engine
spec, a plain key (step_deg=0.5, peak_pressure=6e6) is a model setting.
Transient mode: --cycles N reports N cycles after a run-in until the motion
repeats (run_in, periodicity_tol, max_cycles, initial_state: see
model.transient.solve_transient); not periodic within max_cycles: exit 3.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = [
    "add_arguments",
    "run",
    "parse_sets",
    "filtered_levels",
    "periodicity_line",
    "previous_traces",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--engine", required=True, help="bundled engine name or engine TOML file")
    parser.add_argument("--rpm", type=float, required=True, help="crank speed, rpm")
    parser.add_argument("--torque", type=float, default=None, help="brake torque, N m (sets the synthetic IMEP)")
    parser.add_argument("--pressure", default=None, help="CSV of cylinder pressure (crank_deg, pressure_pa, ...)")
    parser.add_argument("--mode", default="quasi-static", choices=("quasi-static", "lumped", "transient"))
    parser.add_argument(
        "--cycles",
        type=int,
        default=3,
        help="engine cycles to report (default 3); transient mode: after a run-in until the motion "
        "repeats (--set run_in=N for a fixed run-in, periodicity_tol=..., max_cycles=...)",
    )
    parser.add_argument("--out", default="simulation", help="output folder (default ./simulation)")
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="spec override (dotted key, e.g. piston.clearance=20um) or setting (e.g. step_deg=0.5, "
        "grid=40,20 in transient mode)",
    )
    parser.add_argument(
        "--sweep",
        default=None,
        metavar="FILE.toml",
        help="run a parameter sweep defined in FILE.toml on a dask cluster, the options above its base "
        "(see slapsig.batch.sweepfile); writes sweep.csv, events.csv and a figure per swept parameter",
    )


def _value(text: str) -> Any:
    """A setting's value from text: true/false, a number, comma-separated
    numbers (a tuple, e.g. grid=40,20), else the text itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if "," in text:
        parts = [_value(t) for t in text.split(",")]
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in parts):
            return tuple(parts)
        return text.strip()
    try:
        f = float(text)
    except ValueError:
        return text.strip()
    return int(f) if f.is_integer() and "." not in text and "e" not in low else f


def parse_sets(items: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split ``--set`` items into spec overrides (dotted keys, values kept as
    text so units parse) and settings (plain keys, numbers parsed)."""
    from model.spec import parse_override

    overrides: dict[str, Any] = {}
    settings: dict[str, Any] = {}
    for item in items:
        key, val = parse_override(item)
        if "." in key:
            overrides[key] = val
        else:
            settings[key] = _value(val)
    return overrides, settings


def filtered_levels(traces, fs: float, skip_deg: float, band: tuple[float, float] = (450.0, 3500.0)) -> dict[str, Any]:
    """Energy-average SPL of the band-passed predicted microphone signal
    (TS and ATS sources at one microphone) after the first ``skip_deg`` of
    the run: the model's counterpart of the measured "average noise level"
    of seed 004 section 8 (band 450-3500 Hz, section 7).

    Parameters
    ----------
    traces : DataFrame or mapping of arrays
        Transient traces with ``crank_deg`` and ``predicted_signal_ts/_ats`` (Pa).
    fs : float
        Their sample rate, Hz.
    skip_deg : float
        Start-up left out, crank degrees.
    band : (float, float)
        Pass band, Hz.
    """
    import numpy as np

    from slapsig.signal.filters import bandpass
    from slapsig.signal.levels import level_db

    th = np.asarray(traces["crank_deg"], float)
    keep = th >= th[0] + skip_deg
    mic = np.asarray(traces["predicted_signal_ts"], float) + np.asarray(traces["predicted_signal_ats"], float)
    db = -np.inf
    if keep.any():  # else a run shorter than skip_deg: no level
        with np.errstate(divide="ignore"):
            db = level_db(bandpass(mic, fs, band[0], band[1])[keep])
    return {
        "band_hz": [float(band[0]), float(band[1])],
        "filtered_spl_energy_average_db": db if np.isfinite(db) else None,
    }


def periodicity_line(per: dict[str, Any]) -> str:
    """One line on the transient run-in from ``summary["transient"]["periodicity"]``."""
    ms = ", ".join("-" if c["mismatch"] is None else f"{c['mismatch']:.2g}" for c in per["per_cycle"])
    state = {True: "periodic", False: "NOT periodic", None: "periodicity not assessed"}[per["reached"]]
    return (
        f"transient: {state} (tolerance {per['tolerance']:g} of the clearance) after {per['cycles_run']:.3g} "
        f"cycles run, {per['run_in_cycles']:.3g} of them run-in; mismatch per cycle: {ms}"
    )


def previous_traces(text: str) -> Path:
    """The traces.csv of a previous ``slapsig simulate --mode transient`` run
    (its output folder or the file), for ``--set initial_state=...``."""
    from model.errors import ModelInputError

    path = Path(text)
    if path.is_dir():
        path = path / "traces.csv"
    if not path.is_file():
        raise ModelInputError(
            f"initial_state = {text!r}: not found; expected 4 numbers (e_t, e_b, e_t', e_b'), 'rest', or a previous "
            "transient run's output folder or traces.csv"
        )
    return path


def _read_traces(path: Path):
    import pandas as pd

    from model.errors import ModelInputError

    try:
        return pd.read_csv(path)
    except (ValueError, OSError) as exc:
        raise ModelInputError(f"initial_state {path}: not a readable traces CSV ({exc})") from None


def run(args: argparse.Namespace) -> int:
    from model.simulation import simulate
    from model.spec import engine_path
    from slapsig.output import atomic_dir, check_output, write_json
    from slapsig.progress import enabled as progress_enabled
    from slapsig.report.simulation_figures import write_figures

    check_output(args.out, overwrite=getattr(args, "overwrite", False))  # before any work
    overrides, settings = parse_sets(args.sets)
    if args.sweep:  # many cases on a dask cluster, these options their base (slapsig.batch.sweep)
        from slapsig.commands.batch import run_sweep

        return run_sweep(args, overrides, settings)
    inputs: list[str] = []
    if args.pressure:
        inputs.append(args.pressure)
    previous = None
    if isinstance(settings.get("initial_state"), str) and settings["initial_state"] != "rest":
        previous = previous_traces(settings["initial_state"])
        settings["initial_state"] = _read_traces(previous)
        inputs.append(str(previous))
    inputs.append(str(engine_path(args.engine)))  # a SpecError here names the engine at fault
    result = simulate(
        args.engine,
        args.rpm,
        torque_nm=args.torque,
        pressure=args.pressure,
        mode=args.mode,
        cycles=args.cycles,
        overrides=overrides or None,
        settings=settings or None,
        progress=progress_enabled(),
    )
    if previous is not None:
        result.summary["settings"]["initial_state"] = f"previous run: {previous}"
    if "predicted_signal_ts" in result.traces and result.summary.get("acoustics", {}).get("samples"):
        s = result.summary
        s["acoustics"].update(
            filtered_levels(result.traces, s["transient"]["output_sample_rate_hz"], s["acoustics"]["skip_deg"])
        )
    out = Path(args.out)
    with atomic_dir(out, inputs=tuple(inputs)) as tmp:
        write_json(tmp / "summary.json", result.summary)
        result.events.to_csv(tmp / "predicted_events.csv", index=False)
        result.traces.to_csv(tmp / "traces.csv", index=False, float_format="%.9g")
        if result.impacts is not None:
            result.impacts.to_csv(tmp / "impacts.csv", index=False)
        figs = write_figures(result, tmp)
    s = result.summary
    print(
        f"{s['engine']} at {s['speed_rpm']:g} rpm, {s['mode']}, {s['cycles']} cycles; "
        f"pressure: {s['pressure']['source']}"
    )
    for c in s["per_cycle"]:
        extra = (
            f", slaps {c['slaps_ts']} TS / {c['slaps_ats']} ATS ({c['impacts_ts'] + c['impacts_ats']} contacts)"
            if "impacts_ts" in c
            else ""
        )
        print(
            f"  cycle {c['cycle']}: side force {c['side_force_qs_max_ts_n'] / 1e3:.2f} kN TS, "
            f"{c['side_force_qs_max_ats_n'] / 1e3:.2f} kN ATS, {c['force_reversals_qs']} reversals{extra}"
        )
    per = s.get("transient", {}).get("periodicity")
    if per:
        print("  " + periodicity_line(per))
    ac = s.get("acoustics")
    if ac and ac.get("filtered_spl_energy_average_db") is not None:
        print(
            f"  SPL at {result.spec.structure.microphone_distance:g} m (both sources, after the first "
            f"{ac['skip_deg']:g} deg): {ac['combined_spl_energy_average_db']:.1f} dB, band-passed "
            f"{ac['band_hz'][0]:g}-{ac['band_hz'][1]:g} Hz {ac['filtered_spl_energy_average_db']:.1f} dB"
        )
    print(f"wrote {out}/ (summary.json, predicted_events.csv, traces.csv, {', '.join(figs)})")
    return 0
