"""Slap-event detection on synthetic cases with ground truth: slapsig against
the detectors a user would otherwise pick (issue 9).

Detectors
---------
- ``slapsig``: ``slapsig.analysis.analyse`` (what ``slapsig analyse`` runs),
  whatever the detector is at the time; its own events table.
- ``classic-stalta`` / ``recursive-stalta``: ObsPy's ``classic_sta_lta`` /
  ``recursive_sta_lta`` on the band-passed (450-3500 Hz, slapsig's
  zero-phase band-pass) TS and ATS accelerometers, ``trigger_onset`` (off
  level 1.0, a trigger longer than 1 ms re-arms), each trigger's onset the
  minimum of ``aic_simple`` from ``aic_ms`` before to 0.1 ms after it.
- ``ar-envelope``: AR(20) prewhitening (Yule-Walker on each band-passed
  channel, ``scipy.linalg.solve_toeplitz``), the residual's energy over
  0.05 ms, robust z-score (median, 1.4826 MAD) peaks above a threshold
  (``scipy.signal.find_peaks``) at least a minimum separation apart.

The peers' detections on TS and ATS within 0.5 ms of each other are one
event, at the earlier onset, on the side that triggered first; their times
become crank angles through slapsig's own crank angle of the recording
(``slapsig.crank.angle.crank_angle``), as slapsig's events do.  Each peer
gets its best settings from a small grid, chosen on the same cases it is
scored on (the best mean F1 over each set of cases): that flatters it.

Scores
------
Detections are matched one-to-one to the truth within 3 deg CA by
``slapsig.validate.match.match_events`` (optimal assignment).  Per case and
SNR bin of the truth events (in-band SNR < 0, 0-6, 6-12, >= 12 dB): n,
matched (TP), recall of the bin; precision over all detections of the case;
F1 of the two; median |onset error| (deg) of the bin's matched events; side
agreement of matched slaps.  The headline, as BENCHMARKS.md states it: recall
over events of SNR >= 12 dB, precision over all detections, and their F1,
averaged over the cases.  Then wall time and peak memory (rise of the
resident set, VmHWM) of each detector on one recording, each in a fresh
process, from the file to its events.

Run:  python benchmarks/bench_detect.py [--cases DIR ...] [--generated N] [--quick]
Cases: folders with recording.tdms, channels.toml and truth.json, or folders
of such folders; default $SLAPSIG_CASES, else ../shared/cases beside the
checkout (or one level further up, for a worktree inside a folder of them).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
CHECKOUT = HERE.parent
for _p in (CHECKOUT, HERE):  # run as a script from anywhere, or imported by the tests
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from bench_cwt import _reset_peak, _status  # noqa: E402 - the same peak-memory method as the CWT benchmark

BAND = (450.0, 3500.0)
TOLERANCE_DEG = 3.0
COINCIDENCE_S = 0.5e-3
AIC_AFTER_S = 0.1e-3
TRIGGER_OFF, TRIGGER_MAX_S = 1.0, 1e-3
AR_ORDER, AR_WINDOW_S = 20, 0.05e-3
#: SNR bins of the truth events, dB: (label, low, high).
BINS = (("<0", -np.inf, 0.0), ("0-6", 0.0, 6.0), ("6-12", 6.0, 12.0), (">=12", 12.0, np.inf))
HEADLINE_SNR_DB = 12.0

GRID = {
    "classic-stalta": {"sta_ms": (0.2, 0.5), "lta_ms": (5.0, 20.0), "on": (2.0, 3.0, 4.0), "aic_ms": (0.3, 1.0)},
    "recursive-stalta": {"sta_ms": (0.2, 0.5), "lta_ms": (5.0, 20.0), "on": (2.0, 3.0, 4.0), "aic_ms": (0.3, 1.0)},
    "ar-envelope": {"z": (5.0, 10.0, 20.0, 40.0), "sep_ms": (0.5, 1.0)},
}
QUICK_GRID = {
    "classic-stalta": {"sta_ms": (0.2,), "lta_ms": (5.0,), "on": (2.0, 3.0), "aic_ms": (0.3,)},
    "recursive-stalta": {"sta_ms": (0.2,), "lta_ms": (5.0,), "on": (2.0, 3.0), "aic_ms": (0.3,)},
    "ar-envelope": {"z": (10.0, 20.0), "sep_ms": (0.5,)},
}
DETECTORS = ("slapsig", "classic-stalta", "recursive-stalta", "ar-envelope")


# -- cases -----------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """A recording with its channel map and ground truth."""

    name: str
    recording: Path
    channels: Path
    truth: Path
    group: str = "shared"


def default_cases_dir() -> Path | None:
    """$SLAPSIG_CASES, else ../shared/cases beside the checkout (or one level up)."""
    if os.environ.get("SLAPSIG_CASES"):
        return Path(os.environ["SLAPSIG_CASES"])
    for base in (CHECKOUT.parent, CHECKOUT.parent.parent):
        cand = base / "shared" / "cases"
        if cand.is_dir():
            return cand
    return None


def _case_in(folder: Path, group: str) -> Case | None:
    tdms = sorted(folder.glob("*.tdms"))
    if (folder / "truth.json").is_file() and (folder / "channels.toml").is_file() and tdms:
        return Case(folder.name, tdms[0], folder / "channels.toml", folder / "truth.json", group)
    return None


def find_cases(dirs: Iterable[Path], group: str = "shared") -> list[Case]:
    """The cases in ``dirs`` (each a case folder or a folder of case folders)."""
    out = []
    for d in dirs:
        d = Path(d)
        if not d.is_dir():
            raise SystemExit(f"error: cases folder {d} does not exist; give --cases DIR or set SLAPSIG_CASES")
        one = _case_in(d, group)
        found = [one] if one else [c for sub in sorted(d.iterdir()) if sub.is_dir() and (c := _case_in(sub, group))]
        if not found:
            raise SystemExit(f"error: no case (recording.tdms, channels.toml, truth.json) in {d}")
        out += found
    return out


def generated_cases(n: int, root: Path, *, seed: int = 0, cycles: int = 10) -> list[Case]:
    """``n`` cases of ``slapsig.synthetic.case_matrix`` written into ``root``."""
    from slapsig.synthetic import case_matrix, generate, write_case

    out = []
    for name, spec in case_matrix(n, seed=seed, cycles=cycles):
        paths = write_case(generate(spec), root / name)
        out.append(Case(name, paths["recording"], paths["channels"], paths["truth"], "generated"))
    return out


# -- the peers ---------------------------------------------------------------


@dataclass
class Prepared:
    """What the peers work on: the band-passed accelerometers and the crank angle."""

    case: Case
    fs: float
    acc: dict[str, np.ndarray]  # "TS"/"ATS" -> band-passed m/s^2
    crank: object  # slapsig CrankAngle
    truth: pd.DataFrame
    cache: dict = field(default_factory=dict)


def prepare(case: Case) -> Prepared:
    import slapsig
    from slapsig.crank.angle import crank_angle
    from slapsig.signal.filters import bandpass
    from slapsig.validate.reference import read_events

    rec = slapsig.read(case.recording, case.channels)
    ca = crank_angle(rec)
    acc = {}
    for ch in rec:
        if ch.role == "acceleration" and ch.side in ("TS", "ATS") and ch.side not in acc:
            acc[ch.side] = bandpass(ch.read(), ch.fs, *BAND)
            fs = ch.fs
    if set(acc) != {"TS", "ATS"}:
        raise SystemExit(f"error: {case.recording}: needs a TS and an ATS accelerometer in the channel map")
    return Prepared(case, fs, acc, ca, read_events(case.truth))


def _aic_onsets(x: np.ndarray, on_idx: np.ndarray, fs: float, before_s: float) -> np.ndarray:
    from obspy.signal.trigger import aic_simple

    before, after = int(round(before_s * fs)), int(round(AIC_AFTER_S * fs))
    out = np.empty(on_idx.size, dtype=np.int64)
    for j, i in enumerate(on_idx):
        a, b = max(0, int(i) - before), min(x.size, int(i) + after)
        out[j] = a + int(np.argmin(aic_simple(x[a:b]))) if b - a > 3 else int(i)
    return out


def _sta_lta_picks(
    p: Prepared, kind: str, sta_ms: float, lta_ms: float, on: float, aic_ms: float
) -> list[tuple[float, str]]:
    from obspy.signal.trigger import classic_sta_lta, recursive_sta_lta, trigger_onset

    fn = classic_sta_lta if kind == "classic-stalta" else recursive_sta_lta
    picks = []
    for side, x in p.acc.items():
        key = (kind, side, sta_ms, lta_ms)
        if key not in p.cache:
            p.cache[key] = fn(x, int(round(sta_ms * 1e-3 * p.fs)), int(round(lta_ms * 1e-3 * p.fs)))
        trig = np.asarray(trigger_onset(p.cache[key], on, TRIGGER_OFF, max_len=int(TRIGGER_MAX_S * p.fs)))
        if trig.size:
            onsets = _aic_onsets(x, trig[:, 0], p.fs, aic_ms * 1e-3)
            picks += [(i / p.fs, side) for i in onsets]
    return picks


def _ar_residual_z(x: np.ndarray, fs: float) -> np.ndarray:
    from scipy.linalg import solve_toeplitz
    from scipy.ndimage import uniform_filter1d
    from scipy.signal import lfilter

    n = int(2 ** np.ceil(np.log2(2 * x.size)))
    spec = np.fft.rfft(x - x.mean(), n)
    r = np.fft.irfft(np.abs(spec) ** 2, n)[: AR_ORDER + 1] / x.size  # autocorrelation (biased), Yule-Walker
    a = solve_toeplitz(r[:AR_ORDER], r[1 : AR_ORDER + 1])
    e = lfilter(np.r_[1.0, -a], [1.0], x)
    energy = uniform_filter1d(e * e, max(1, int(round(AR_WINDOW_S * fs))))
    med = np.median(energy)
    mad = 1.4826 * np.median(np.abs(energy - med))
    return (energy - med) / mad


def _ar_picks(p: Prepared, z: float, sep_ms: float) -> list[tuple[float, str]]:
    from scipy.signal import find_peaks

    picks = []
    for side, x in p.acc.items():
        key = ("ar", side)
        if key not in p.cache:
            p.cache[key] = _ar_residual_z(x, p.fs)
        idx, _ = find_peaks(p.cache[key], height=z, distance=max(1, int(round(sep_ms * 1e-3 * p.fs))))
        picks += [(i / p.fs, side) for i in idx]
    return picks


def fuse(picks: list[tuple[float, str]]) -> pd.DataFrame:
    """One event per group of picks within :data:`COINCIDENCE_S` of its first; the first's side."""
    if not picks:
        return pd.DataFrame({"time_s": np.zeros(0), "side": np.zeros(0, dtype=object)})
    picks = sorted(picks)
    times, sides = [picks[0][0]], [picks[0][1]]
    for t, s in picks[1:]:
        if t - times[-1] > COINCIDENCE_S:
            times.append(t)
            sides.append(s)
    return pd.DataFrame({"time_s": times, "side": sides})


def to_angles(p: Prepared, ev: pd.DataFrame, method: str) -> pd.DataFrame:
    """Detections at times -> the events schema, through the recording's crank angle."""
    from slapsig.events.schema import to_events_table

    tab = ev.assign(crank_deg=p.crank.angle(ev["time_s"].to_numpy(dtype=float)), label="")
    return to_events_table(tab, "detected", method=method)


def peer_detect(p: Prepared, detector: str, settings: dict) -> pd.DataFrame:
    """The peer's events (events schema) with these settings."""
    if detector in ("classic-stalta", "recursive-stalta"):
        picks = _sta_lta_picks(p, detector, settings["sta_ms"], settings["lta_ms"], settings["on"], settings["aic_ms"])
    elif detector == "ar-envelope":
        picks = _ar_picks(p, settings["z"], settings["sep_ms"])
    else:
        raise ValueError(f"unknown peer {detector!r}")
    return to_angles(p, fuse(picks), detector)


def slapsig_detect(case: Case) -> pd.DataFrame:
    from slapsig.analysis import analyse

    return analyse(case.recording, case.channels).events.events


# -- scores ------------------------------------------------------------------


def score(detected: pd.DataFrame, truth: pd.DataFrame) -> dict:
    """Recall per SNR bin, precision over all detections, F1, median |onset error| (module docstring)."""
    from slapsig.validate.match import match_events

    head = match_events(detected, truth, tolerance_deg=TOLERANCE_DEG, min_snr_db=HEADLINE_SNR_DB)
    allm = match_events(detected, truth, tolerance_deg=TOLERANCE_DEG)
    precision = head.metrics["precision"]
    snr = truth["snr_db"].to_numpy(dtype=float)
    pairs = allm.pairs
    err_of = pd.Series(np.abs(pairs["error_deg"].to_numpy()), index=pairs["index_b"].to_numpy())
    rows = {}
    for label, lo, hi in (*BINS, ("all", -np.inf, np.inf)):
        inb = (snr >= lo) & (snr < hi)
        n = int(inb.sum())
        tp = int((inb & allm.matched_b).sum())
        rec = tp / n if n else None
        errs = err_of[err_of.index.isin(np.flatnonzero(inb))]
        rows[label] = {
            "n": n,
            "tp": tp,
            "recall": rec,
            "precision": precision,
            "f1": _f1(precision, rec),
            "median_err_deg": float(errs.median()) if errs.size else None,
        }
    m = head.metrics
    kinds = truth["kind"].astype(str).to_numpy() if "kind" in truth.columns else np.full(len(truth), "")
    slaps = pairs[np.isin(pairs["index_b"], np.flatnonzero(kinds == "slap"))]
    sided = slaps[slaps["side_a"].isin(["TS", "ATS"])]
    side_ok = float((sided["side_a"] == sided["side_b"]).mean()) if len(sided) else None
    return {
        "bins": rows,
        "headline": {"recall": m["recall"], "precision": precision, "f1": m["f1"]},
        "n_detected": int(len(detected)),
        "n_truth": int(len(truth)),
        "side_agreement": side_ok,
        "label_agreement": allm.metrics["label_agreement"],
    }


def _f1(p: float | None, r: float | None) -> float | None:
    if p is None or r is None:
        return None
    return 2 * p * r / (p + r) if p + r > 0 else 0.0


def _mean(xs) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def settings_grid(detector: str, quick: bool) -> list[dict]:
    g = (QUICK_GRID if quick else GRID)[detector]
    return [dict(zip(g, v, strict=True)) for v in itertools.product(*g.values())]


def best_peer(detector: str, prepared: list[Prepared], quick: bool) -> tuple[dict, dict[str, dict]]:
    """The grid point with the best mean headline F1 over ``prepared``, and its scores per case."""
    best = None
    for st in settings_grid(detector, quick):
        scores = {p.case.name: score(peer_detect(p, detector, st), p.truth) for p in prepared}
        f1 = _mean(s["headline"]["f1"] for s in scores.values()) or 0.0
        if best is None or f1 > best[0]:
            best = (f1, st, scores)
    return best[1], best[2]


# -- printing ------------------------------------------------------------------


def _fmt(x, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def case_table(results: dict[str, dict[str, dict]], cases: list[Case]) -> str:
    """Per case, detector and SNR bin: n, TP, recall, precision, F1, median |error|, side."""
    head = f"{'case':<34} {'detector':<17} {'SNR bin':>7} {'n':>5} {'TP':>5} {'recall':>6} {'prec':>6} {'F1':>6}"
    head += f" {'med|err|':>8} {'side':>5}"
    lines = [head, "-" * len(head)]
    for c in cases:
        for det, per_case in results.items():
            s = per_case.get(c.name)
            if s is None:
                continue
            for label, _, _ in (*BINS, ("all", 0, 0)):
                b = s["bins"][label]
                if b["n"] == 0:
                    continue
                lines.append(
                    f"{c.name:<34} {det:<17} {label:>7} {b['n']:>5} {b['tp']:>5} {_fmt(b['recall']):>6} "
                    f"{_fmt(b['precision']):>6} {_fmt(b['f1']):>6} {_fmt(b['median_err_deg'], '.2f'):>8} "
                    f"{_fmt(s['side_agreement']) if label == 'all' else '':>5}".rstrip()
                )
        lines.append("")
    return "\n".join(lines)


def summary_table(results: dict[str, dict[str, dict]], cases: list[Case], settings: dict[str, dict]) -> str:
    """Per detector: headline recall / precision per case, mean F1, pooled recall per bin."""
    names = [c.name for c in cases]
    short = [n if len(n) <= 22 else n[:22] for n in names]
    head = f"{'detector':<17} " + " ".join(f"{s:>22}" for s in short) + f" {'mean F1':>8}"
    head += "".join(f" {'R ' + lab:>8}" for lab, _, _ in BINS) + f" {'med|err|':>8}  settings"
    lines = [head, "-" * len(head)]
    for det, per_case in results.items():
        cells = []
        for n in names:
            h = per_case[n]["headline"]
            cells.append(f"{_fmt(h['recall'])} / {_fmt(h['precision'])}")
        mean_f1 = _mean(per_case[n]["headline"]["f1"] for n in names)
        pooled = []
        for lab, _, _ in BINS:
            n_tot = sum(per_case[n]["bins"][lab]["n"] for n in names)
            tp = sum(per_case[n]["bins"][lab]["tp"] for n in names)
            pooled.append(f" {_fmt(tp / n_tot if n_tot else None):>8}")
        med = _mean(per_case[n]["bins"][">=12"]["median_err_deg"] for n in names)
        st = settings.get(det, {})
        st_s = ", ".join(f"{k} {v:g}" for k, v in st.items()) if st else "as shipped"
        lines.append(
            f"{det:<17} "
            + " ".join(f"{c:>22}" for c in cells)
            + f" {_fmt(mean_f1):>8}"
            + "".join(pooled)
            + f" {_fmt(med):>8}  {st_s}"
        )
    return "\n".join(lines)


def pooled_table(results: dict[str, dict[str, dict]], cases: list[Case]) -> str:
    """Per detector, the generated set pooled: headline and per-bin recall, mean F1."""
    names = [c.name for c in cases]
    head = f"{'detector':<17} {'cases':>5} {'mean R>=12':>10} {'mean P':>7} {'mean F1':>8}"
    head += "".join(f" {'R ' + lab:>8}" for lab, _, _ in BINS) + f" {'med|err|':>8} {'side':>5}"
    lines = [head, "-" * len(head)]
    for det, per_case in results.items():
        hs = [per_case[n]["headline"] for n in names]
        pooled = []
        for lab, _, _ in BINS:
            n_tot = sum(per_case[n]["bins"][lab]["n"] for n in names)
            tp = sum(per_case[n]["bins"][lab]["tp"] for n in names)
            pooled.append(f" {_fmt(tp / n_tot if n_tot else None):>8}")
        med = _mean(per_case[n]["bins"][">=12"]["median_err_deg"] for n in names)
        side = _mean(per_case[n]["side_agreement"] for n in names)
        lines.append(
            f"{det:<17} {len(names):>5} {_fmt(_mean(h['recall'] for h in hs)):>10} "
            f"{_fmt(_mean(h['precision'] for h in hs)):>7} {_fmt(_mean(h['f1'] for h in hs)):>8}"
            + "".join(pooled)
            + f" {_fmt(med):>8} {_fmt(side):>5}"
        )
    return "\n".join(lines)


# -- wall time and memory -----------------------------------------------------------


def _run_detector(detector: str, case: Case, settings: dict) -> int:
    """File to events; returns the number of events."""
    if detector == "slapsig":
        return len(slapsig_detect(case))
    return len(peer_detect(prepare(case), detector, settings))


def child(detector: str, case_json: str, warm_json: str, settings_json: str) -> dict:
    """In a fresh process: warm up on a short case, then time one run and its peak memory rise."""
    case, warm = Case(**json.loads(case_json)), Case(**json.loads(warm_json))
    case = dataclasses.replace(case, recording=Path(case.recording), channels=Path(case.channels))
    warm = dataclasses.replace(warm, recording=Path(warm.recording), channels=Path(warm.channels))
    settings = json.loads(settings_json)
    _run_detector(detector, warm, settings)
    _reset_peak()
    rss0 = _status("VmRSS")
    t = time.perf_counter()
    n = _run_detector(detector, case, settings)
    wall = time.perf_counter() - t
    return {"detector": detector, "time_s": wall, "peak_mb": _status("VmHWM") - rss0, "events": n}


def measure(detector: str, case: Case, warm: Case, settings: dict, timeout: float = 900.0) -> dict:
    def js(c: Case) -> str:
        return json.dumps({**dataclasses.asdict(c), "recording": str(c.recording), "channels": str(c.channels),
                           "truth": str(c.truth)})  # fmt: skip

    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", detector, js(case), js(warm), json.dumps(settings)]
    env = {**os.environ, "SLAPSIG_PROGRESS": "0"}
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, check=False)
    except subprocess.TimeoutExpired:
        return {"detector": detector, "skip": f"timed out after {timeout:g} s"}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        return {"detector": detector, "skip": f"failed: {(p.stderr.strip().splitlines() or ['?'])[-1][:120]}"}
    return json.loads(lines[-1])


def timing_table(rows: list[dict], what: str) -> str:
    ok = [r for r in rows if "skip" not in r]
    ref = next((r for r in ok if r["detector"] == "slapsig"), ok[0] if ok else None)
    head = f"{'detector':<17} {'time s':>8} {'peak MB':>8} {'time / slapsig':>15} {'events':>7}"
    lines = [f"wall time and peak memory, {what} (file to events, each in a fresh process)", head, "-" * len(head)]
    for r in rows:
        if "skip" in r:
            lines.append(f"{r['detector']:<17} {r['skip']}")
            continue
        ratio = r["time_s"] / ref["time_s"] if ref else float("nan")
        lines.append(f"{r['detector']:<17} {r['time_s']:>8.2f} {r['peak_mb']:>8.0f} {ratio:>15.2f} {r['events']:>7}")
    return "\n".join(lines)


# -- main ------------------------------------------------------------------------


def evaluate(cases: list[Case], quick: bool, detectors: Iterable[str] = DETECTORS, progress: Callable = print):
    """Scores of every detector on ``cases`` (peers at their best grid point over these cases)."""
    results: dict[str, dict[str, dict]] = {}
    settings: dict[str, dict] = {}
    prepared = None
    for det in detectors:
        t = time.perf_counter()
        if det == "slapsig":
            results[det] = {}
            for c in cases:
                from slapsig.validate.reference import read_events

                results[det][c.name] = score(slapsig_detect(c), read_events(c.truth))
        else:
            prepared = prepared or [prepare(c) for c in cases]
            settings[det], results[det] = best_peer(det, prepared, quick)
        progress(f"  {det}: {time.perf_counter() - t:.1f} s")
    return results, settings


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        print(json.dumps(child(*argv[1:5])))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="*", type=Path, help="case folders, or folders of them (default: shared cases)")
    ap.add_argument("--generated", type=int, default=None, help="generated cases (default 24, --quick 2)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the generated case matrix")
    ap.add_argument("--quick", action="store_true", help="smoke test: small grid, 2 generated cases, short timing")
    ap.add_argument("--timing-s", type=float, default=None, help="length of the timing recording (default 60, quick 2)")
    ap.add_argument("--detectors", nargs="*", default=list(DETECTORS), choices=DETECTORS)
    ap.add_argument("--json", type=Path, help="also write all results to this JSON file")
    args = ap.parse_args(argv)
    os.environ.setdefault("SLAPSIG_PROGRESS", "0")
    t_all = time.perf_counter()
    n_gen = args.generated if args.generated is not None else (2 if args.quick else 24)
    if args.cases:
        shared = find_cases(args.cases)
    else:
        d = default_cases_dir()
        if d is None:
            print("no shared cases found (give --cases DIR or set SLAPSIG_CASES); generated cases only")
        shared = find_cases([d]) if d is not None else []
    out: dict = {"quick": args.quick, "tolerance_deg": TOLERANCE_DEG}
    with tempfile.TemporaryDirectory(prefix="bench_detect_") as tmp:
        tmp = Path(tmp)
        print(f"generating {n_gen} cases (case_matrix seed {args.seed}) ...")
        gen = generated_cases(n_gen, tmp / "generated", seed=args.seed)
        for label, cases in (("shared cases", shared), ("generated cases", gen)):
            if not cases:
                continue
            print(f"\n== {label}: {', '.join(c.name for c in cases)}")
            results, settings = evaluate(cases, args.quick, args.detectors)
            print()
            print(case_table(results, cases))
            print(f"headline per case (recall SNR >= {HEADLINE_SNR_DB:g} dB / precision all), pooled recall per bin:")
            print(summary_table(results, cases, settings) if len(cases) <= 6 else pooled_table(results, cases))
            out[label] = {"results": results, "settings": settings}
        print()
        t_len = args.timing_s if args.timing_s is not None else (2.0 if args.quick else 60.0)
        from slapsig.synthetic import EngineSignalSpec, generate, write_case

        spec = EngineSignalSpec(duration_s=t_len, rpm=3000.0, seed=99, knock_fraction=0.33)
        big = write_case(generate(spec), tmp / "timing")
        warm = write_case(generate(EngineSignalSpec(duration_s=0.5, rpm=3000.0, seed=98)), tmp / "warm")
        big_c = Case("timing", big["recording"], big["channels"], big["truth"], "timing")
        warm_c = Case("warm", warm["recording"], warm["channels"], warm["truth"], "timing")
        best = out.get("generated cases", out.get("shared cases", {})).get("settings", {})
        rows = []
        for det in args.detectors:
            st = best.get(det) or (settings_grid(det, True)[0] if det != "slapsig" else {})
            rows.append(measure(det, big_c, warm_c, st))
        what = f"{t_len:g} s at 3000 rpm, 7 channels at 51.2 kHz"
        print(timing_table(rows, what))
        out["timing"] = {"recording": what, "rows": rows}
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
