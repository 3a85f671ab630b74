"""slapsig batch: 20 demo-sized recordings on a 2-worker LocalCluster
against the same recordings one after another.

The recordings are the bundled SYNTHETIC demo's generator
(datasets/demo/make_demo.py: slapsig.synthetic with the demo's knobs and
model events) run with 20 seeds: 1.0 s, 7 channels at 51.2 kHz (1.6 MB
TDMS each), each with its own noise, jitter and cycle-to-cycle variation.
Every recording is validated (slapsig.validate, --mode, default transient
as ``slapsig validate``).  Cases, each in a fresh process, all timed in one
run so that the ratios compare like with like on this shared machine:

  sequential   run_batch(..., workers=0): one after another in one process
               (no dask; the reference the tests compare the cluster against)
  cli-loop     `python -m slapsig validate REC --channels MAP --out DIR` for
               each recording: what a shell loop would do (a process each)
  cluster-2    run_batch(..., workers=2): a LocalCluster of 2 processes,
               its start and shut-down included
  rerun        run_batch(..., workers=2) again on cluster-2's folder: every
               recording up to date (sha256 of the inputs, settings), skipped

Per case: wall time, CPU time (user + system, the case's process and its
children: the workers, or each ``slapsig validate``; less sensitive to other
work on a shared machine than the wall time), and the peak resident set of
the case's process and of its largest child.  The batch.csv of
``sequential`` and ``cluster-2`` must be identical.

Run:  python benchmarks/bench_batch.py [--n 20] [--workers 2] [--mode transient] [--cases sequential cluster-2]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = ("sequential", "cli-loop", "cluster-2", "rerun")


def _generator():
    spec = importlib.util.spec_from_file_location("make_demo", ROOT / "datasets" / "demo" / "make_demo.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_demo"] = mod  # dataclasses look their module up while it executes
    spec.loader.exec_module(mod)
    return mod


def make_recordings(folder: Path, n: int) -> Path:
    """``n`` demo-sized recordings rec_00.tdms ... (the demo's generator and
    model events, seeds SEED + i) and the demo's channel map."""
    import dataclasses

    from slapsig.synthetic import generate

    gen = _generator()
    model = gen.read_model_events()
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        rec = generate(
            dataclasses.replace(gen.spec(), seed=gen.SEED + i), events=model[["crank_deg", "side", "amplitude"]]
        )
        paths = gen.write(folder / f"tmp{i:02d}", rec=rec, model=model)
        os.replace(paths["tdms"], folder / f"rec_{i:02d}.tdms")
        if i == 0:
            os.replace(paths["map"], folder / "map.toml")
        shutil.rmtree(folder / f"tmp{i:02d}")
    return folder


def run_case(case: str, data: Path, work: Path, workers: int, mode: str) -> dict:
    """One case, in this (fresh) process."""
    from slapsig.batch import run_batch
    from slapsig.validate import ValidateSettings

    vs = ValidateSettings(mode=mode)

    recs = sorted(data.glob("rec_*.tdms"))
    t = time.perf_counter()
    if case == "sequential":
        res = run_batch(
            [str(data / "rec_*.tdms")], channels=data / "map.toml", workers=0, out=work / "sequential", settings=vs
        )
        statuses = res.table["status"].value_counts().to_dict()
    elif case == "cli-loop":
        for r in recs:
            subprocess.run(
                [sys.executable, "-m", "slapsig", "validate", str(r), "--channels", str(data / "map.toml")]
                + ["--mode", mode, "--out", str(work / "cli" / r.stem), "--no-progress"],
                check=True,
                stdout=subprocess.DEVNULL,
            )
        statuses = {"ok": len(recs)}
    else:
        out = work / "cluster"
        res = run_batch([str(data / "rec_*.tdms")], channels=data / "map.toml", workers=workers, out=out, settings=vs)
        statuses = res.table["status"].value_counts().to_dict()
    wall = time.perf_counter() - t
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return {
        "case": case,
        "wall_s": wall,
        "cpu_s": me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime,
        "statuses": statuses,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_child_rss_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20, help="recordings (default 20)")
    ap.add_argument("--workers", type=int, default=2, help="workers of the cluster cases (default 2)")
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--mode", default="transient", help="validation mode (default transient, as slapsig validate)")
    ap.add_argument("--case", help=argparse.SUPPRESS)  # internal: run one case in this process
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--work", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.case:
        print(json.dumps(run_case(args.case, Path(args.data), Path(args.work), args.workers, args.mode)))
        return 0

    env = {**os.environ, "SLAPSIG_PROGRESS": "0", "PYTHONPATH": str(ROOT)}
    with tempfile.TemporaryDirectory(prefix="bench_batch.") as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        data = make_recordings(tmp / "data", args.n)
        print(
            f"{args.n} recordings of {os.path.getsize(data / 'rec_00.tdms') / 1e6:.2f} MB made in "
            f"{time.perf_counter() - t:.1f} s; load average {os.getloadavg()[0]:.2f}",
            flush=True,
        )
        results = []
        for case in args.cases:
            cmd = [sys.executable, __file__, "--case", case, "--data", str(data), "--work", str(tmp / "work")]
            cmd += ["--workers", str(args.workers), "--mode", args.mode]
            done = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
            r = json.loads(done.stdout.strip().splitlines()[-1])
            r["load"] = os.getloadavg()[0]
            results.append(r)
            print(
                f"{case:11s} {r['wall_s']:7.1f} s  {r['wall_s'] / args.n:5.2f} s/recording  "
                f"CPU {r['cpu_s']:6.1f} s  "
                f"peak RSS {r['peak_rss_mb']:6.0f} MB (largest child {r['peak_child_rss_mb']:4.0f} MB)  "
                f"{r['statuses']}  load {r['load']:.2f}",
                flush=True,
            )
        by = {r["case"]: r for r in results}
        if "sequential" in by and "cluster-2" in by:
            same = (tmp / "work" / "sequential" / "batch.csv").read_text() == (
                tmp / "work" / "cluster" / "batch.csv"
            ).read_text().replace(",skipped,", ",ok,")
            print(
                f"cluster-2 / sequential: {by['cluster-2']['wall_s'] / by['sequential']['wall_s']:.2f} "
                f"(speed-up {by['sequential']['wall_s'] / by['cluster-2']['wall_s']:.2f}x); batch.csv identical: {same}"
            )
        if "cli-loop" in by and "cluster-2" in by:
            print(f"cluster-2 / cli-loop: {by['cluster-2']['wall_s'] / by['cli-loop']['wall_s']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
