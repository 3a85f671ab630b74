"""Band-pass, Morlet CWT and slap-event detection on a recording.

  slapsig analyse                                  # the bundled SYNTHETIC demo
  slapsig analyse run12.tdms --channels run12.toml --out run12-analysis
  slapsig analyse run12.tdms --channels run12.toml --engine my_engine.toml --band 500 3000

Detects events on every accelerometer and microphone (CWT band power over
--band, 450-3500 Hz by default as in seed 004 section 7), attributes each to
the thrust (TS) or anti-thrust (ATS) side, labels those at the engine's
valve timings ``valve-coincident``, clusters them by crank angle across
cycles, and computes sound (and vibration) level histories raw and
band-passed.  Writes into --out, atomically (nothing partial on failure):
events.csv, detections.csv, clusters.csv, cycles.csv, levels.csv,
summary.json, five figures and report.html (see slapsig.analysis).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from slapsig.analysis import analyse, write_analysis
from slapsig.commands import argtypes

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        nargs="?",
        default=None,
        help="recording (TDMS, CSV/TSV, WAV, MDF, UFF); default: the bundled SYNTHETIC demo",
    )
    parser.add_argument("--channels", default=None, metavar="MAP", help="channel map (TOML)")
    parser.add_argument(
        "--engine",
        default=None,
        metavar="NAME|TOML",
        help="bundled engine name or engine TOML (valve timing; default: the map's)",
    )
    parser.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=(450.0, 3500.0),
        metavar=("LO", "HI"),
        help="band in Hz (default 450 3500, seed 004)",
    )
    parser.add_argument(
        "--rpm",
        type=argtypes.rpm,
        default=None,
        help="nominal speed, rpm, where there is no encoder (default: the map's)",
    )
    parser.add_argument(
        "--allow-truncated",
        action="store_true",
        help="read what a truncated file (a crashed acquisition) holds instead of refusing it",
    )
    parser.add_argument("--out", default="analysis", metavar="DIR", help="output folder (default ./analysis)")


def run(args: argparse.Namespace) -> int:
    from slapsig.datasets import recording_or_demo
    from slapsig.output import check_output

    path, cmap = recording_or_demo(args.file, args.channels)
    check_output(args.out, overwrite=args.overwrite, inputs=[f for f in (path, cmap) if f])  # before any work
    s = write_analysis(
        analyse(
            path,
            cmap,
            engine=args.engine,
            band=tuple(args.band),
            speed_rpm=args.rpm,
            allow_truncated=args.allow_truncated,
        ),
        args.out,
        overwrite=args.overwrite,
    )
    if not args.quiet:
        for w in s["warnings"]:
            print(f"warning: {w}", file=sys.stderr)
    e = s["events"]
    print(
        f"{e['total']} events in {s['crank_angle']['n_cycles']} complete cycles at "
        f"{s['crank_angle']['mean_rpm']:.0f} rpm: TS {e['per_side']['TS']}, ATS {e['per_side']['ATS']}, "
        f"no side {e['per_side']['none']}; " + ", ".join(f"{k} {v}" for k, v in e["per_label"].items())
    )
    for name, lv in s["levels"].items():
        print(
            f"{name}: {lv['raw_leq_db']:.1f} {lv['unit']} raw, {lv['filtered_leq_db']:.1f} band-passed "
            f"{lv['band_hz'][0]:g}-{lv['band_hz'][1]:g} Hz"
        )
    print(
        f"written to {Path(args.out).resolve()}: "
        f"{', '.join(s['tables'] + s['figures'] + ['summary.json', s['report']])}"
    )
    return 0
