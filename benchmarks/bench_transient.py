"""Transient EHL model: speed, the numpy reference, and the CRF450R checks.

1. Speed: three cycles (reported, after the run-in until the motion repeats:
   model.transient) of the Honda CRF450R at 3500 rpm / 40 N m, 5 us
   steps, 40 axial x 20 circumferential nodes per pad (TS and ATS): wall and
   CPU time, Reynolds solves per second (numba projected SOR, warm started).
2. Reference: the same model with ``backend="reference"`` (numpy/scipy
   sparse LU inside an active-set loop; finite-difference Jacobian) run for
   a subset of steps at three points of the cycle (started from the numba
   run's state there); its time per step is extrapolated to the whole run
   (stated as such) and set against the numba run.
3. Validation (seed 004 section 8): 3500 rpm / 40 N m and 4250 rpm / 42 N m
   with the synthetic pressure of those torques: eccentricities, film
   thickness, side-force reversals, energy per cycle, sound power levels
   and the energy-averaged SPL of the band-passed (450-3500 Hz) predicted
   microphone signal (TS + ATS sources, 1 m, hemispherical field), beside
   the paper's 104.05 dB and 106.59 dB; the nominal case also with the
   mass-conserving (JFO) cavitation.  A figure like seed 004 Figs 8-12.

Run:  python benchmarks/bench_transient.py [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from model.cylinder_pressure import imep_from_torque, synthetic_pressure
from model.spec import load_engine
from model.transient import solve_transient

PAPER_SPL = {3500: 104.05, 4250: 106.59}  # seed 004 section 8, transient, filtered
CASES = ((3500.0, 40.0), (4250.0, 42.0))  # seed 004 section 8.1 / 8.2


def pressure_for(spec, rpm, torque):
    return synthetic_pressure(spec, rpm, imep=imep_from_torque(spec, torque, rpm), step_deg=0.25)


def timed_run(spec, rpm, pressure, **kw):
    w0, c0 = time.perf_counter(), time.process_time()
    sol = solve_transient(spec, rpm, pressure, **kw)
    return sol, time.perf_counter() - w0, time.process_time() - c0


def reference_rate(spec, rpm, pressure, numba_sol, grid, n_steps=24, n_warm=4, at_deg=(15.0, 200.0, 480.0)):
    """Seconds per step and per Reynolds solve of the reference backend,
    from runs started at the numba run's state at ``at_deg``; the first
    ``n_warm`` steps (cold pressures) are discounted by differencing."""
    tr = numba_sol.traces
    per_step, per_solve = [], []
    for deg in at_deg:
        i = int(np.argmin(np.abs(tr["crank_deg"] - deg)))
        state = (tr["e_t_m"][i], tr["e_b_m"][i], tr["e_t_dot_m_s"][i], tr["e_b_dot_m_s"][i])
        kw = dict(
            dt=5e-6,
            cycles=1,
            grid=grid,
            backend="reference",
            start_deg=float(tr["crank_deg"][i]),
            initial_state=state,
            out_deg=1.0,
        )
        short, t_short, _ = timed_run(spec, rpm, pressure, max_steps=n_warm, **kw)
        long, t_long, _ = timed_run(spec, rpm, pressure, max_steps=n_warm + n_steps, **kw)
        per_step.append((t_long - t_short) / n_steps)
        per_solve.append(
            (t_long - t_short) / (long.diagnostics["reynolds_solves"] - short.diagnostics["reynolds_solves"])
        )
    return float(np.mean(per_step)), float(np.mean(per_solve))


def summarise(spec, rpm, sol, skip_deg=20.0):
    """Validation figures of one run (the first ``skip_deg`` discounted, as
    seed 004 section 8.1 does); the sound levels by the functions the
    simulate command uses."""
    import pandas as pd

    from model.acoustics import sound_power_level
    from model.simulation import acoustic_summary
    from slapsig.commands.simulate import filtered_levels

    tr = sol.traces
    th = tr["crank_deg"]
    keep = th >= th[0] + skip_deg
    fs = sol.diagnostics["output_sample_rate_hz"]
    frame = pd.DataFrame(tr)
    ac = acoustic_summary(frame, skip_deg)
    ac.update(filtered_levels(frame, fs, skip_deg))
    c_last = int(round(th[-1] / 720.0)) - 1  # the last complete cycle
    last = tr["cycle"] == c_last
    # reversals counted from 10 deg before its firing TDC, where one of them lies
    win = (th >= 720.0 * c_last - 10.0) & (th < 720.0 * (c_last + 1) - 10.0)
    f = tr["side_force_n"][win]
    big = np.abs(f) > 1.0
    cycle_energy = {k: float(tr[f"energy_{k}_j"][last].sum()) for k in ("ts", "ats")}
    p_v = {k: tr[f"impact_power_{k}_w"][keep] for k in ("ts", "ats")}
    return {
        "speed_rpm": rpm,
        "e_t_um": [float(tr["e_t_m"][keep].min() * 1e6), float(tr["e_t_m"][keep].max() * 1e6)],
        "e_b_um": [float(tr["e_b_m"][keep].min() * 1e6), float(tr["e_b_m"][keep].max() * 1e6)],
        "e_dot_max_m_s": float(max(np.abs(tr["e_t_dot_m_s"][keep]).max(), np.abs(tr["e_b_dot_m_s"][keep]).max())),
        "h_min_um": {
            "ts": float(tr["h_min_ts_m"][keep].min() * 1e6),
            "ats": float(tr["h_min_ats_m"][keep].min() * 1e6),
        },
        "side_force_kn": [float(tr["side_force_n"].min() / 1e3), float(tr["side_force_n"].max() / 1e3)],
        "reversals_per_cycle": int(np.count_nonzero(np.diff(np.sign(f[big])) != 0)),
        "energy_per_cycle_j": cycle_energy,
        "lw_max_db": {k: ac[k]["lw_max_db"] for k in ("ts", "ats")},
        # the impact power's own level: what seed 004 Fig 12 (up to ~140 dB) resembles (model.acoustics)
        "impact_power_max_w": {k: float(v.max()) for k, v in p_v.items()},
        "impact_power_level_max_db": {k: float(sound_power_level(v.max())) for k, v in p_v.items()},
        "attenuation_mean": {k: ac[k]["attenuation_mean"] for k in ("ts", "ats")},
        "spl_energy_average_db": ac["combined_spl_energy_average_db"],
        "filtered_spl_energy_average_db": ac["filtered_spl_energy_average_db"],
        "paper_filtered_spl_db": PAPER_SPL.get(int(rpm)),
        "periodicity_of_clearance": sol.diagnostics["periodicity"]["last"],
        "cycles_run": sol.diagnostics["periodicity"]["cycles_run"],
    }


def figure(spec, results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from model.simulation import quasi_static_traces

    fig, axes = plt.subplots(5, len(results), figsize=(7 * len(results), 14), sharex="col", squeeze=False)
    for col, (rpm, torque, pressure, sol) in enumerate(results):
        tr = sol.traces
        th = tr["crank_deg"]
        qs = quasi_static_traces(spec, pressure, rpm, th)
        ax = axes[:, col]
        ax[0].plot(th, tr["side_force_n"] / 1e3, label="transient (film forces)")
        ax[0].plot(th, qs["side_force_qs_n"] / 1e3, "k--", lw=0.8, label="quasi-static")
        ax[0].set_ylabel("side force on liner, kN (+ TS)")
        ax[0].set_title(f"CRF450R {rpm:g} rpm / {torque:g} N m (synthetic pressure)")
        ax[1].plot(th, tr["e_t_m"] * 1e6, label="e_t")
        ax[1].plot(th, tr["e_b_m"] * 1e6, label="e_b")
        ax[1].set_ylabel("eccentricity, um (+ TS)")
        ax[2].plot(th, tr["h_min_ts_m"] * 1e6, label="TS")
        ax[2].plot(th, tr["h_min_ats_m"] * 1e6, label="ATS")
        ax[2].set_ylabel("minimum film, um")
        ax[3].plot(th, tr["lw_ts_db"], lw=0.8, label="TS")
        ax[3].plot(th, tr["lw_ats_db"], lw=0.8, label="ATS")
        ax[3].set_ylabel("sound power level, dB re 1 pW")
        ax[4].plot(th, tr["predicted_signal_ts"] + tr["predicted_signal_ats"], lw=0.5)
        ax[4].set_ylabel("predicted mic signal, Pa")
        ax[4].set_xlabel("crank angle, deg (0 = firing TDC)")
        for a in ax:
            a.grid(True, alpha=0.3)
            if a.get_legend_handles_labels()[0]:
                a.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="reports/bench_transient", help="folder for the figure and JSON")
    ap.add_argument("--quick", action="store_true", help="one cycle, coarse grid (a smoke run)")
    ap.add_argument("--ref-steps", type=int, default=24, help="reference steps timed per sample point")
    args = ap.parse_args(argv)
    spec = load_engine("honda-crf450r")
    grid = (16, 8) if args.quick else (40, 20)
    cycles = 1 if args.quick else 3
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; python {sys.version.split()[0]}")

    # warm-up (numba compile / cache load), then the timed benchmark run
    p3500 = pressure_for(spec, 3500.0, 40.0)
    solve_transient(spec, 3500.0, p3500, grid=grid, cycles=1, max_steps=50)
    sol, wall, cpu = timed_run(spec, 3500.0, p3500, dt=5e-6, cycles=cycles, grid=grid)
    d = sol.diagnostics
    ref_step, ref_solve = reference_rate(spec, 3500.0, p3500, sol, grid, n_steps=args.ref_steps)
    ref_total = ref_step * d["steps"]
    speed = {
        "case": f"CRF450R 3500 rpm 40 N m, {cycles} cycles reported, dt 5 us, grid {grid[0]}x{grid[1]} per pad "
        "(TS+ATS)",
        "cycles_run": d["periodicity"]["cycles_run"],
        "run_in_cycles": d["periodicity"]["run_in_cycles"],
        "mismatch_per_cycle": [c["mismatch"] for c in d["periodicity"]["per_cycle"]],
        "wall_s_per_cycle_run": wall / d["periodicity"]["cycles_run"],
        "steps": d["steps"],
        "wall_s": wall,
        "cpu_s": cpu,
        "reynolds_solves": d["reynolds_solves"],
        "reynolds_solves_per_s": d["reynolds_solves"] / wall,
        "sor_sweeps_per_solve": d["sor_sweeps"] / d["reynolds_solves"],
        "newton_iterations_per_step": d["newton_iterations"] / d["steps"],
        "euler_fallbacks": d["euler_fallbacks"],
        "periodicity_of_clearance": d["periodicity"]["last"],
        "reference_s_per_step": ref_step,
        "reference_s_per_solve": ref_solve,
        "reference_total_s_extrapolated": ref_total,
        "ratio_reference_over_numba_run": ref_total / wall,
        "ratio_reference_over_numba_per_solve": ref_solve / (wall / d["reynolds_solves"]),
    }
    print("\n## Speed")
    print(
        f"{speed['case']}: {d['steps']} steps, {speed['cycles_run']:.3g} cycles run ({speed['run_in_cycles']:.3g} "
        f"run-in), mismatch per cycle "
        f"{', '.join('-' if m is None else f'{m:.2g}' for m in speed['mismatch_per_cycle'])}"
    )
    print(
        f"  numba:     {wall:7.2f} s wall, {cpu:7.2f} s CPU, {speed['reynolds_solves_per_s']:8.0f} Reynolds solves/s "
        f"({speed['sor_sweeps_per_solve']:.1f} sweeps/solve, {speed['newton_iterations_per_step']:.2f} Newton it/step)"
    )
    print(
        f"  reference: {ref_step * 1e3:7.2f} ms/step ({ref_solve * 1e3:.2f} ms/solve) measured on "
        f"{3 * args.ref_steps} steps at 3 crank angles -> {ref_total:8.0f} s extrapolated to the run"
    )
    print(
        f"  ratio reference/numba: {speed['ratio_reference_over_numba_run']:.0f}x per run, "
        f"{speed['ratio_reference_over_numba_per_solve']:.0f}x per solve; target <= 60 s: "
        f"{'met' if wall <= 60 else 'MISSED'}"
    )

    results = [(3500.0, 40.0, p3500, sol)]
    if not args.quick:
        p4250 = pressure_for(spec, 4250.0, 42.0)
        sol42, _, _ = timed_run(spec, 4250.0, p4250, dt=5e-6, cycles=cycles, grid=grid)
        results.append((4250.0, 42.0, p4250, sol42))
    # the mass-conserving cavitation variant of the nominal case
    sol_jfo, wall_jfo, _ = timed_run(spec, 3500.0, p3500, dt=5e-6, cycles=cycles, grid=grid, cavitation="jfo")
    speed["jfo_wall_s"] = wall_jfo
    print(
        f"  JFO (mass-conserving) variant: {wall_jfo:7.2f} s wall, "
        f"{sol_jfo.diagnostics['reynolds_solves'] / wall_jfo:8.0f} solves/s"
    )
    print("\n## Validation against seed 004 section 8 (synthetic pressure, assumed spec values)")
    val = []
    for rpm, torque, pressure, s in results + [(3500.0, 40.0, p3500, sol_jfo)]:
        v = summarise(spec, rpm, s)
        v["cavitation"] = "jfo" if s is sol_jfo else "reynolds"
        v["torque_nm"] = torque
        v["peak_pressure_bar"] = float(pressure.pressure.max() / 1e5)
        val.append(v)
        print(
            f"{rpm:g} rpm / {torque:g} N m, {v['cavitation']} cavitation (peak {v['peak_pressure_bar']:.1f} bar): "
            f"e_t {v['e_t_um'][0]:.1f}..{v['e_t_um'][1]:.1f} um, "
            f"e_b {v['e_b_um'][0]:.1f}..{v['e_b_um'][1]:.1f} um, h_min TS {v['h_min_um']['ts']:.2f} / ATS "
            f"{v['h_min_um']['ats']:.2f} um, side force {v['side_force_kn'][0]:.2f}..{v['side_force_kn'][1]:.2f} kN, "
            f"{v['reversals_per_cycle']} side-force reversals per cycle"
        )
        print(
            f"    energy/cycle TS {v['energy_per_cycle_j']['ts']:.3g} J, ATS {v['energy_per_cycle_j']['ats']:.3g} J; "
            f"|de/dt| max {v['e_dot_max_m_s']:.3f} m/s; impact power max TS {v['impact_power_max_w']['ts']:.3g} W "
            f"({v['impact_power_level_max_db']['ts']:.1f} dB re 1 pW), mean attenuation TS "
            f"{v['attenuation_mean']['ts']:.2g}"
        )
        print(
            f"    Lw max TS {v['lw_max_db']['ts']:.1f}, ATS {v['lw_max_db']['ats']:.1f} dB; SPL energy average "
            f"{v['spl_energy_average_db']:.1f} dB, filtered {v['filtered_spl_energy_average_db']:.1f} dB "
            f"(paper {v['paper_filtered_spl_db']} dB; model.acoustics explains the gap)"
        )
    figure(spec, results, out / "transient_crf450r.png")
    (out / "bench_transient.json").write_text(json.dumps({"speed": speed, "validation": val}, indent=2))
    print(f"\nwrote {out / 'transient_crf450r.png'} and {out / 'bench_transient.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
