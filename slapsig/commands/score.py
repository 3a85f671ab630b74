"""Score detected events against reference events (ground truth).

  slapsig score analysis/events.csv truth.json
  slapsig score events.csv demo_events.csv --tolerance 2 --by-side --min-snr 12 --out score1

Matches the events one-to-one by crank angle within --tolerance (deg CA,
default 3), with an optimal assignment over the unwrapped angle (see
slapsig.validate.match), and prints TP/FP/FN, precision, recall, F1, the
onset error (mean, median, max in deg and ms), side agreement and recall
per stroke.  --min-snr counts only reference events at least that strong
for the recall.  Writes into --out, atomically: score.json (the metrics and
settings) and matches.csv (one row per pair: index_a, index_b, cycle,
crank_deg_a, crank_deg_b, error_deg, error_ms, side_a, side_b, stroke).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from slapsig.validate.match import DEFAULT_TOLERANCE_DEG, match_events
from slapsig.validate.reference import read_events

__all__ = ["add_arguments", "run"]


def _positive_deg(text: str) -> float:
    v = float(text)
    if not 0.0 < v < 360.0:
        raise argparse.ArgumentTypeError(f"{text!r}: a tolerance in deg CA must lie in (0, 360)")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("events", help="detected events (events.csv of slapsig analyse, or any events table)")
    parser.add_argument("reference", help="reference events: CSV, or ground-truth JSON ({'events': [...]})")
    parser.add_argument(
        "--tolerance",
        type=_positive_deg,
        default=DEFAULT_TOLERANCE_DEG,
        metavar="DEG",
        help=f"largest onset difference of a pair, deg CA (default {DEFAULT_TOLERANCE_DEG:g})",
    )
    parser.add_argument("--by-side", action="store_true", help="pairs must agree in side (TS/ATS)")
    parser.add_argument(
        "--min-snr",
        type=float,
        default=None,
        metavar="DB",
        help="recall counts only reference events with snr_db at least this",
    )
    parser.add_argument("--out", default="score", metavar="DIR", help="output folder (default ./score)")


def _fmt(v: object, spec: str = ".3f") -> str:
    return "-" if v is None else format(v, spec)


def run(args: argparse.Namespace) -> int:
    from slapsig.output import atomic_dir, write_json

    det = read_events(args.events, source="detected")
    ref = read_events(args.reference, source="reference")
    res = match_events(det, ref, tolerance_deg=args.tolerance, by_side=args.by_side, min_snr_db=args.min_snr)
    m = res.metrics
    summary = {
        "inputs": {"events": str(Path(args.events).resolve()), "reference": str(Path(args.reference).resolve())},
        "metrics": m,
    }
    with atomic_dir(args.out, inputs=(args.events, args.reference)) as tmp:
        write_json(tmp / "score.json", summary)
        res.pairs.to_csv(tmp / "matches.csv", index=False)
    snr = f", reference events >= {m['min_snr_db']:g} dB for recall" if m["min_snr_db"] is not None else ""
    print(
        f"{m['tp']} matched, {m['fp']} false, {m['fn']} missed within {m['tolerance_deg']:g} deg CA"
        f"{' (side-aware)' if m['by_side'] else ''}{snr}: precision {_fmt(m['precision'])}, "
        f"recall {_fmt(m['recall'])}, F1 {_fmt(m['f1'])}"
    )
    print(
        f"onset error |a - b|: mean {_fmt(m['error_deg_mean'])}, median {_fmt(m['error_deg_median'])}, "
        f"max {_fmt(m['error_deg_max'])} deg; mean {_fmt(m['error_ms_mean'])}, median "
        f"{_fmt(m['error_ms_median'])}, max {_fmt(m['error_ms_max'])} ms"
    )
    print(f"side agreement {_fmt(m['side_agreement'])}, valve-label agreement {_fmt(m['label_agreement'])}")
    print(
        "recall per stroke: "
        + ", ".join(f"{k} {_fmt(v['recall'], '.2f')} ({v['matched']}/{v['n']})" for k, v in m["per_stroke"].items())
    )
    print(f"written to {Path(args.out).resolve()}: score.json, matches.csv")
    return 0
