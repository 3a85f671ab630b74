"""Morlet CWT: slapsig against PyWavelets, ssqueezepy and fCWT.

fs = 51.2 kHz, 64 log-spaced frequencies 450-3500 Hz, omega0 = 8, white
noise plus a 1000 Hz Gaussian burst at 70 % of the record.  Each case runs
in a fresh subprocess: one warm-up call on 2^14 samples, then timed calls
on the full input (median of 3 where a call takes under ~3 s, else one), and
the peak resident-set rise of the first timed call (VmHWM reset through
/proc/self/clear_refs, output included).  Every case also reports where its
maximum |W| lies (time, frequency label) so that the libraries can be
checked against each other.

Run:  python benchmarks/bench_cwt.py            (all sizes, ~10 min)
      python benchmarks/bench_cwt.py --sizes 65536 262144 --cases slapsig-full fcwt --rounds 1
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

FS = 51200.0
OMEGA0 = 8.0
FMIN, FMAX, NF = 450.0, 3500.0, 64
BURST_F, BURST_AT, BURST_SIGMA = 1000.0, 0.7, 2e-3
SIZES = (1 << 16, 1 << 18, 1 << 20, 10_000_000)

# Peers that would exceed this machine's memory (24 GB) or a sensible time
# at a size, from BENCHMARKS.md's scaling (memory ~ linear in N).
SKIP = {
    ("pywt-conv", 10_000_000): "skipped: ~10 GB and ~210 s (scales from 21.6 s / 1.09 GB at 2^20)",
    ("pywt-fft", 10_000_000): "skipped: ~12 GB and ~120 s (scales from 12.6 s / 1.25 GB at 2^20)",
    ("ssqueezepy", 10_000_000): "skipped: needs ~20 GB (pads to 2^24, holds all scales)",
    ("fcwt-active", 10_000_000): "skipped: see fcwt",
}

CASES = (
    "slapsig-full",  # complex64, full resolution
    "slapsig-dec8",  # complex64, every 8th sample, block-wise
    "slapsig-dec8-power",  # float32 |W|^2, every 8th sample, block-wise
    "slapsig-bandpower",  # float32 scale-averaged power, full resolution
    "fcwt",  # OMP_WAIT_POLICY=passive (see run_case)
    "fcwt-active",  # OpenMP's default spin-waiting
    "ssqueezepy",
    "pywt-fft",
    "pywt-conv",
)


def make_signal(n: int, at: float = BURST_AT) -> np.ndarray:
    rng = np.random.default_rng(12345)
    t = np.arange(n) / FS
    tb = at * n / FS
    x = 0.1 * rng.standard_normal(n)
    x += np.exp(-0.5 * ((t - tb) / BURST_SIGMA) ** 2) * np.cos(2 * np.pi * BURST_F * (t - tb))
    return x


def _status(key: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _reset_peak() -> None:
    """Give freed heap memory back to the kernel (so that reusing it counts
    as a rise again), then reset the peak resident set size."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the rise may be understated
        pass
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")


def _runner(case: str, n: int):
    """Return (call(x) -> (power-like array (n_freqs, n_times), freqs, dt_out), input)."""
    x64 = make_signal(n)
    if case.startswith("slapsig"):
        from slapsig.signal import wavelets as C

        x = x64.astype(np.float32)
        freqs = C.frequencies(FMIN, FMAX, n=NF)
        if case == "slapsig-full":

            def call(x):
                r = C.cwt(x, FS, freqs, omega0=OMEGA0)
                return r.coefs, r.freqs, 1 / FS
        elif case == "slapsig-dec8":

            def call(x):
                r = C.cwt(x, FS, freqs, omega0=OMEGA0, decimate=8)
                return r.coefs, r.freqs, 8 / FS
        elif case == "slapsig-dec8-power":

            def call(x):
                r = C.cwt(x, FS, freqs, omega0=OMEGA0, decimate=8, output="power")
                return r.power_values, r.freqs, 8 / FS
        else:

            def call(x):
                bp = C.band_power(x, FS, FMIN, FMAX, omega0=OMEGA0)
                return bp[None, :], np.array([np.nan]), 1 / FS

        return call, x
    if case.startswith("fcwt"):
        import fcwt

        x = x64.astype(np.float32)
        morl = fcwt.Morlet(OMEGA0 / (2 * np.pi))  # fCWT's Gaussian is centred at 2 pi fb: fb = omega0 / 2 pi
        scales = fcwt.Scales(morl, fcwt.FCWT_LOGSCALES, int(FS), FMIN, FMAX, NF)
        tool = fcwt.FCWT(morl, os.cpu_count() or 1, False, True)
        freqs = np.zeros(NF, dtype=np.float32)
        scales.getFrequencies(freqs)

        def call(x, keep=(morl, scales, tool)):  # SWIG objects hold raw pointers to each other: keep all alive
            out = np.zeros((NF, x.size), dtype=np.complex64)
            tool.cwt(x, scales, out)
            return out, freqs.astype(float), 1 / FS

        return call, x
    if case == "ssqueezepy":
        os.environ.setdefault("SSQ_PARALLEL", "1")
        import ssqueezepy

        x = x64.astype(np.float32)
        f = np.geomspace(FMAX, FMIN, NF)
        sc = (OMEGA0 * FS / (2 * np.pi * f)).astype(np.float32)  # psi_hat(s w) peaks at s w = mu, w in rad/sample

        def call(x):
            wx, _ = ssqueezepy.cwt(x, ("morlet", {"mu": OMEGA0}), scales=sc, fs=FS, l1_norm=True)
            return wx, f, 1 / FS

        return call, x
    if case.startswith("pywt"):
        import pywt

        wav = f"cmor2.0-{OMEGA0 / (2 * np.pi):.6f}"  # exp(-t^2/B) exp(2 pi i C t): B = 2, C = omega0 / 2 pi
        f = np.geomspace(FMAX, FMIN, NF)
        sc = (OMEGA0 / (2 * np.pi)) * FS / f
        method = case.split("-")[1]

        def call(x):
            coefs, freqs = pywt.cwt(x, sc, wav, sampling_period=1 / FS, method=method)
            return coefs, np.asarray(freqs), 1 / FS  # pywt's own labels (quantised centre frequency)

        return call, x64
    raise SystemExit(f"unknown case {case}")


def _locate(out: np.ndarray, freqs: np.ndarray, dt_out: float) -> tuple[float, float, float]:
    """(time, frequency label) of max |W|, and max |W| in the first 5 ms over it."""
    mag = np.abs(out) if np.iscomplexobj(out) else np.sqrt(out)
    j, q = np.unravel_index(int(np.argmax(mag)), mag.shape)
    head = mag[j, : max(1, int(0.005 / dt_out))]
    return q * dt_out, float(freqs[j]), float(np.max(head) / mag[j, q])


def child(case: str, n: int) -> dict:
    call, x = _runner(case, n)
    call(x[: 1 << 14])  # warm-up: imports, plans, numba caches
    # First full-size call: peak memory (nothing of this size was allocated
    # before, so the rise is the call's own) and the burst check.
    _reset_peak()
    rss0 = _status("VmRSS")
    t = time.perf_counter()
    out, freqs, dt_out = call(x)
    first = time.perf_counter() - t
    peak = _status("VmHWM") - rss0
    t_max, f_max, wrap = _locate(out, freqs, dt_out)
    out_bytes = out.nbytes
    del out
    # Then, after that warm-up (the first touch of fresh memory is slow on
    # this virtual machine, for every library), 3 more calls where a call
    # is short, 1 where it takes 5-20 s; their median is the time.
    times = []
    for _ in range(3 if first < 5.0 else 1 if first < 20.0 else 0):
        t = time.perf_counter()
        r = call(x)
        times.append(time.perf_counter() - t)
        del r
    times = times or [first]
    res = {
        "case": case,
        "n": n,
        "time_s": statistics.median(times),
        "times": times,
        "first_s": first,
        "peak_mb": peak,
        "out_mb": out_bytes / 2**20,
        "t_max": t_max,
        "f_max": f_max,
        "wrap": wrap,
    }
    if n == 1 << 16:
        # a burst 2 ms before the end: does anything appear at t = 0?
        xl = make_signal(n, at=1 - 0.002 * FS / n).astype(x.dtype)
        out, freqs, dt_out = call(xl)
        res["late_t_max"], _, res["late_wrap"] = _locate(out, freqs, dt_out)
    return res


def run_case(case: str, n: int, timeout: float) -> dict:
    if (case, n) in SKIP:
        return {"case": case, "n": n, "skip": SKIP[(case, n)]}
    try:
        __import__({"fcwt": "fcwt", "fcwt-active": "fcwt", "ssqueezepy": "ssqueezepy"}.get(case, "numpy"))
    except Exception as exc:  # noqa: BLE001 - report whatever stops the peer from loading
        return {"case": case, "n": n, "skip": f"not importable: {type(exc).__name__}: {exc}"[:120]}
    if case.startswith("pywt"):
        try:
            __import__("pywt")
        except ImportError as exc:
            return {"case": case, "n": n, "skip": f"not importable: {exc}"}
    cmd = [sys.executable, os.path.abspath(__file__), "--child", case, str(n)]
    env = dict(os.environ)
    if case == "fcwt":
        # OpenMP threads that spin while waiting lose many times over when
        # other processes share the cores; passive waiting gives fCWT its best.
        env["OMP_WAIT_POLICY"] = "passive"
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, check=False)
    except subprocess.TimeoutExpired:
        return {"case": case, "n": n, "skip": f"timed out after {timeout:g} s"}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        return {"case": case, "n": n, "skip": f"failed: {(p.stderr.strip().splitlines() or ['?'])[-1][:100]}"}
    return json.loads(lines[-1])


def _size_name(n: int) -> str:
    k = int(round(math.log2(n)))
    return f"2^{k}" if (1 << k) == n else f"{n:.0e}".replace("+0", "")


def _fcwt_ref(results: list[dict]) -> dict[int, dict]:
    """The faster fCWT variant (passive or spinning OpenMP waits) per size."""
    ref: dict[int, dict] = {}
    for r in results:
        usable = r["case"].startswith("fcwt") and "skip" not in r
        if usable and (r["n"] not in ref or r["time_s"] < ref[r["n"]]["time_s"]):
            ref[r["n"]] = r
    return ref


def table(results: list[dict], sizes: list[int]) -> str:
    ref = _fcwt_ref(results)
    head = "| case | " + " | ".join(f"{_size_name(n)} s / MB (time / fCWT's)" for n in sizes) + " |"
    rows = [head, "|" + "---|" * (len(sizes) + 1)]
    for case in CASES:
        cells = []
        for n in sizes:
            r = next((r for r in results if r["case"] == case and r["n"] == n), None)
            if r is None:
                cells.append("-")
            elif "skip" in r:
                cells.append(r["skip"])
            else:
                rel = f" ({r['time_s'] / ref[n]['time_s']:.3g}x)" if n in ref else ""
                cells.append(f"{r['time_s']:.3g} / {r['peak_mb']:.0f}{rel}")
        rows.append(f"| {case} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def agreement(results: list[dict]) -> tuple[str, bool]:
    lines, ok = [], True
    for n in sorted({r["n"] for r in results}):
        tb = BURST_AT * n / FS
        rs = [r for r in results if r["n"] == n and "skip" not in r]
        for r in rs:
            dt_err = r["t_max"] - tb
            good = abs(dt_err) < 0.5e-3 and (math.isnan(r["f_max"]) or abs(r["f_max"] / BURST_F - 1) < 0.05)
            ok &= good
            f_txt = "-" if math.isnan(r["f_max"]) else f"{r['f_max']:.1f} Hz"
            lines.append(
                f"  {_size_name(n):>6} {r['case']:<20} max at t = {r['t_max']:.5f} s (burst {tb:.5f} s, "
                f"{dt_err * 1e3:+.3f} ms), f = {f_txt}, |W| near t=0 / peak = {r['wrap']:.3g}"
                f"{'' if good else '  <-- disagrees'}"
            )
    return "\n".join(lines), ok


def targets(results: list[dict]) -> str:
    get = {(r["case"], r["n"]): r for r in results if "skip" not in r}
    ref = _fcwt_ref(results)
    out = []
    n20 = 1 << 20
    if ("slapsig-full", n20) in get and n20 in ref:
        a, b = get[("slapsig-full", n20)], ref[n20]
        out.append(
            f"full-resolution complex64 at 2^20: {a['time_s']:.3f} s vs {b['case']} {b['time_s']:.3f} s "
            f"({b['time_s'] / a['time_s']:.2f}x faster; target >= 1), peak {a['peak_mb']:.0f} MB = "
            f"{a['peak_mb'] / a['out_mb']:.3f} x output (target <= 1.2)"
        )
    if ("slapsig-dec8", n20) in get and n20 in ref:
        a, b = get[("slapsig-dec8", n20)], ref[n20]
        out.append(
            f"decimated (D=8) block-wise at 2^20: {a['time_s']:.3f} s, {b['time_s'] / a['time_s']:.1f}x "
            f"faster than {b['case']} (target >= 10)"
        )
    for case in ("slapsig-dec8-power", "slapsig-bandpower", "slapsig-dec8"):
        if (case, 10_000_000) in get:
            a = get[(case, 10_000_000)]
            out.append(
                f"{case} at N = 1e7: {a['time_s']:.3f} s, peak {a['peak_mb']:.0f} MB "
                f"(target < 1.5 s and < 512 MB; output {a['out_mb']:.0f} MB)"
            )
    return "\n".join(out)


def report(results: list[dict], sizes: list[int], header: str) -> bool:
    print(
        f"Morlet CWT, fs = {FS:g} Hz, {NF} frequencies {FMIN:g}-{FMAX:g} Hz, omega0 = {OMEGA0:g}, "
        f"{os.cpu_count()} CPUs; time = median wall time of one call, MB = peak RSS rise of one call "
        f"(output included); ratios against the faster fCWT variant\n{header}\n"
    )
    print(table(results, sizes))
    text, ok = agreement(results)
    print("\nBurst maximum (1000 Hz burst at 70 % of the record):")
    print(text)
    print(f"all agree on the burst maximum (|dt| < 0.5 ms, |df/f| < 5 %): {'yes' if ok else 'NO'}")
    late = [r for r in results if "late_wrap" in r]
    if late:
        print("\nWrap-around (2^16 samples, burst 2 ms before the end): max |W| in the first 5 ms / peak")
        for r in late:
            print(f"  {r['case']:<20} {r['late_wrap']:.3g}")
    print("\nTargets:\n" + targets(results))
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=2, metavar=("CASE", "N"), help=argparse.SUPPRESS)
    ap.add_argument("--sizes", nargs="+", type=float, default=list(SIZES))
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument(
        "--rounds",
        type=int,
        default=2,
        help="fresh processes per case (cases under 10 s only); the lowest median is kept",
    )
    ap.add_argument("--json", help="also write the raw results here")
    ap.add_argument(
        "--report", nargs="+", metavar="JSON", help="print the tables of saved runs (merged: lowest time per case)"
    )
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]))), flush=True)
        return 0
    if args.report:
        runs = []
        for path in args.report:
            with open(path) as fh:
                run = json.load(fh)
            if isinstance(run, list):  # older files: results only
                run = {"header": "", "sizes": sorted({r["n"] for r in run}), "results": run}
            runs.append(run)
        merged: dict[tuple[str, int], dict] = {}
        for run in runs:
            for r in run["results"]:
                k = (r["case"], r["n"])
                if (
                    k not in merged
                    or ("skip" in merged[k] and "skip" not in r)
                    or ("skip" not in r and r["time_s"] < merged[k]["time_s"])
                ):
                    merged[k] = r
        sizes = sorted({n for run in runs for n in run["sizes"]})
        return 0 if report(list(merged.values()), sizes, " / ".join(run["header"] for run in runs)) else 1
    sizes = [int(s) for s in args.sizes]
    load0 = os.getloadavg()[0]
    best: dict[tuple[str, int], dict] = {}
    for rnd in range(max(1, args.rounds)):
        for n in sizes:
            for case in args.cases:
                prev = best.get((case, n))
                if prev is not None and ("skip" in prev or prev["time_s"] * len(prev["times"]) > 10.0):
                    continue  # one round is enough for slow or skipped cases
                r = run_case(case, n, args.timeout)
                r["rounds"] = (prev or {}).get("rounds", 0) + 1
                if prev is None or ("skip" not in r and r["time_s"] < prev["time_s"]):
                    best[(case, n)] = r
                else:
                    prev["rounds"] = r["rounds"]
                msg = r.get("skip") or f"{r['time_s']:.3f} s, {r['peak_mb']:.0f} MB"
                print(f"round {rnd + 1} {_size_name(n):>6} {case:<20} {msg}", file=sys.stderr, flush=True)
    results = list(best.values())
    load1 = os.getloadavg()[0]
    header = (
        f"(1-minute load average {load0:.2f} before, {load1:.2f} after; each time is the lowest, over up "
        f"to {args.rounds} fresh processes, of the median of its timed calls)"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"header": header, "sizes": sizes, "results": results}, fh, indent=1)
    return 0 if report(results, sizes, header) else 1


if __name__ == "__main__":
    sys.exit(main())
