"""Validate the model against many recordings at once, each one a task on a dask cluster.

  slapsig batch 'runs/*.tdms' --channels runs/map.toml --out runs-batch
  slapsig batch 'day1/**/*.tdms' day2/run07.tdms --channels map.toml --workers 4 --mode lumped
  slapsig batch 'runs/*.tdms' --channels map.toml --scheduler tcp://10.0.0.5:8786 --out /shared/batch

Globs are expanded by slapsig (quote them); without --scheduler a local
cluster of --workers processes (default: one per CPU) runs on this machine,
loopback only; --workers 0 runs the recordings here, one after another.
Each recording is validated as slapsig validate does (--mode, --tolerance,
--peg as there) and its report goes into its own folder under --out; the
batch writes batch.csv (one row per recording: operating point, events per
cycle per side, the verdict, F1 against the model, measured and predicted
SPL, status and the one-line error of a failure), batch_events.csv, trend
figures, index.html and batch.json (see slapsig.batch.runner).  A failed
recording does not stop the others.  A rerun skips recordings whose folder
is complete and up to date (their inputs' sha256 and the settings), unless
--force.
Exit 0 when every recording succeeded or was up to date, 1 when some failed
(see batch.csv), 2 on bad input before any recording ran.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["add_arguments", "run", "run_sweep"]


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number of worker processes >= 0")
    return n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from model.result import MODES
    from slapsig.commands.argtypes import positive_float
    from slapsig.validate.match import DEFAULT_TOLERANCE_DEG
    from slapsig.validate.model_input import PEG_METHODS

    parser.add_argument("globs", nargs="+", metavar="GLOB", help="recordings or quoted globs ('runs/**/*.tdms')")
    parser.add_argument("--channels", default=None, metavar="MAP", help="channel map (TOML) of every recording")
    parser.add_argument(
        "--engine", default=None, metavar="NAME|TOML", help="bundled engine name or engine TOML (default: the map's)"
    )
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="a running dask scheduler (default: a local cluster)"
    )
    parser.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help="worker processes of the local cluster (default: one per CPU; 0: in this process)",
    )
    parser.add_argument(
        "--mode", choices=sorted(MODES), default="transient", help="model of the reference cycle (default transient)"
    )
    parser.add_argument(
        "--tolerance",
        type=positive_float,
        default=DEFAULT_TOLERANCE_DEG,
        metavar="DEG",
        help=f"largest onset difference of a matched pair, deg CA (default {DEFAULT_TOLERANCE_DEG:g})",
    )
    parser.add_argument(
        "--peg", choices=PEG_METHODS, default=None, help="peg unpegged cylinder pressure (default: refuse it)"
    )
    parser.add_argument("--out", default="batch", metavar="DIR", help="batch folder (default ./batch)")
    parser.add_argument("--force", action="store_true", help="recompute recordings that are up to date")


def run(args: argparse.Namespace) -> int:
    from slapsig.batch import run_batch
    from slapsig.validate import ValidateSettings

    res = run_batch(
        args.globs,
        channels=args.channels,
        engine=args.engine,
        scheduler=args.scheduler,
        workers=args.workers,
        out=args.out,
        force=args.force,
        settings=ValidateSettings(mode=args.mode, tolerance_deg=args.tolerance, peg=args.peg),
        overwrite=args.overwrite,
    )
    for _, row in res.errors.iterrows():
        named = row["recording"] in row["error"] or str(res.out) in row["error"]
        print(f"error: {row['error'] if named else row['recording'] + ': ' + row['error']}", file=sys.stderr)
    print(
        f"{len(res.table)} recordings: {res.count('ok')} validated, {res.count('skipped')} up to date, "
        f"{res.count('error')} failed; written to {res.out}: {', '.join(res.files)} and one folder per recording"
    )
    return 1 if res.count("error") else 0


def run_sweep(args: argparse.Namespace, overrides: dict[str, Any], settings: dict[str, Any]) -> int:
    """``slapsig simulate --sweep FILE.toml``: the sweep with the simulate
    options (``--set`` split into ``overrides`` and ``settings``) as its base
    (slapsig.batch.sweepfile); exit 1 when a case failed."""
    from slapsig.batch.sweep import sweep
    from slapsig.batch.sweepfile import load_sweep

    spec = load_sweep(
        args.sweep,
        engine=args.engine,
        mode=args.mode,
        cycles=args.cycles,
        rpm=args.rpm,
        torque=args.torque,
        pressure=args.pressure,
        overrides=overrides,
        settings=settings,
    )
    res = sweep(spec, out=args.out, overwrite=args.overwrite)
    for _, row in res.table[res.table["status"] == "error"].iterrows():
        print(f"error: case {row['case']} ({row['name']}): {row['error']}", file=sys.stderr)
    print(
        f"{len(res.table)} cases of {spec.engine}, {spec.mode}, {spec.cycles} cycle(s) each, sweeping "
        f"{', '.join(spec.swept) or 'nothing (one value each)'}: {res.count('ok')} ok, {res.count('error')} failed; "
        f"written to {res.out}: {', '.join(res.files)}"
    )
    return 1 if res.count("error") else 0
