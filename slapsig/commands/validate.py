"""Validate the bundled tribodynamic model against a recording.

  slapsig validate                                 # the bundled SYNTHETIC demo -> reports/demo/index.html
  slapsig validate run12.tdms --channels run12.toml --out reports/run12
  slapsig validate run12.tdms --channels run12.toml --structure mobility-out/mobility.json --tolerance 2

Detects the slap events of the recording (as slapsig analyse), drives the
model with the recording's own pressure (per cycle and the ensemble
average; unpegged pressure is refused unless --peg) and encoder speed,
places the predicted events on the recording's cycles and matches them
one-to-one within --tolerance, side-aware; passes the model's impact forces
through the structure's response (--structure: mobility.json or frf.csv of
slapsig mobility, an FRF file; default the engine's block) to a predicted
acceleration at each accelerometer; compares band power against crank
angle and band-passed levels, and the SPL at the microphones (uncalibrated
unless --spl-calibration).  Writes into --out, atomically: index.html (the
verdict first), summary.json, events.csv, matches.csv, classes.csv,
cycles.csv, band_power.csv, spl.csv, model_traces.csv and the figures.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from slapsig.validate.match import DEFAULT_TOLERANCE_DEG

__all__ = ["add_arguments", "run"]


def _tolerance(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a tolerance in deg CA, e.g. 3") from None
    if not 0.0 < v < 360.0:
        raise argparse.ArgumentTypeError(f"{text!r}: a tolerance in deg CA must lie in (0, 360)")
    return v


def _structure(text: str) -> tuple[str | None, str]:
    side, sep, path = text.partition("=")
    if sep and side.upper() in ("TS", "ATS"):
        return side.upper(), path
    return None, text


def _calibration(text: str) -> str | float:
    if text in ("none", "measured"):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected none, measured or an offset in dB") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from model.result import MODES
    from slapsig.validate.model_input import PEG_METHODS

    parser.add_argument(
        "file", nargs="?", default=None, help="recording (TDMS, CSV/TSV, WAV, MDF, UFF); default: the SYNTHETIC demo"
    )
    parser.add_argument("--channels", default=None, metavar="MAP", help="channel map (TOML)")
    parser.add_argument(
        "--engine", default=None, metavar="NAME|TOML", help="bundled engine name or engine TOML (default: the map's)"
    )
    parser.add_argument(
        "--mode", choices=sorted(MODES), default="transient", help="model of the reference cycle (default transient)"
    )
    parser.add_argument(
        "--structure",
        action="append",
        type=_structure,
        default=None,
        metavar="[SIDE=]FILE",
        help="structural response: mobility.json or frf.csv of slapsig mobility, or an FRF file; "
        "TS=FILE / ATS=FILE per side (default: the engine spec's block)",
    )
    parser.add_argument(
        "--structure-kind",
        choices=("accelerance", "mobility", "receptance"),
        default=None,
        help="what a text FRF given as --structure holds",
    )
    parser.add_argument(
        "--tolerance",
        type=_tolerance,
        default=DEFAULT_TOLERANCE_DEG,
        metavar="DEG",
        help=f"largest onset difference of a matched pair, deg CA (default {DEFAULT_TOLERANCE_DEG:g})",
    )
    parser.add_argument(
        "--peg", choices=PEG_METHODS, default=None, help="peg unpegged cylinder pressure (default: refuse it)"
    )
    parser.add_argument(
        "--spl-calibration",
        type=_calibration,
        default="none",
        metavar="none|measured|DB",
        help="offset added to the predicted SPL, labelled CALIBRATED (default none)",
    )
    parser.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=(450.0, 3500.0),
        metavar=("LO", "HI"),
        help="band in Hz (default 450 3500)",
    )
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default reports/demo, or reports/<file name>)"
    )


def run(args: argparse.Namespace) -> int:
    from slapsig.validate.result import ValidateSettings
    from slapsig.validate.validation import validate

    structure: str | dict[str, str] | None = None
    if args.structure:
        sided = {s: p for s, p in args.structure if s is not None}
        plain = [p for s, p in args.structure if s is None]
        if plain and (sided or len(plain) > 1):
            from slapsig.errors import SignalError

            raise SignalError("--structure: give one FILE for both sides, or TS=FILE and/or ATS=FILE")
        structure = plain[0] if plain else sided
    settings = ValidateSettings(
        engine=args.engine,
        mode=args.mode,
        tolerance_deg=args.tolerance,
        band=tuple(args.band),
        structure=structure,
        structure_kind=args.structure_kind,
        peg=args.peg,
        spl_calibration=None if args.spl_calibration == "none" else args.spl_calibration,
    )
    from slapsig.datasets import recording_or_demo
    from slapsig.output import check_output

    out = args.out or str(Path("reports") / ("demo" if args.file is None else Path(args.file).stem))
    path, cmap = recording_or_demo(args.file, args.channels)
    check_output(out, overwrite=args.overwrite, inputs=[f for f in (path, cmap) if f])  # before any work
    res = validate(path, cmap, settings=settings, out=out, overwrite=args.overwrite)
    if not args.quiet:
        for w in res.warnings:
            print(f"warning: {w}", file=sys.stderr)
    v = res.verdict
    print(f"{v.status.upper()}: {v.headline}")
    print("; ".join(f"{k} {val}" for k, val in v.numbers))
    print(f"written to {Path(out).resolve()}: index.html, summary.json and the tables and figures beside it")
    return 0
