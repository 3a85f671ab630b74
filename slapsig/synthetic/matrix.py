"""A seeded matrix of synthetic cases over issue 9's axes: :func:`case_matrix`.

Each axis is stratified over the cases (a Latin hypercube: the ``n`` cases
take ``n`` evenly spaced strata of every continuous axis in a random order,
and cycle through the values of every discrete one), so that even a few
cases span the whole range of each axis and the axes are not correlated.

Axes: speed 1500-6000 rpm; once-per-revolution fluctuation 0-3 %; modes per
event 1-4 (of 3-6 block modes); damping 1-6 % (each case a 2-point-wide
range inside it); events per cycle 4-12 (0, 2 or 4 of them valve events);
the closest gap 1-3 ms (at most 0.6 of the mean spacing, so that the events fit); median SNR
0-25 dB; 0-3 in-band tones; knock in every other case; rise time
0.1-0.2 ms; cross-side delay 0.1-0.3 ms and ratio 0.2-0.5; the encoder
alternating between 60 pulses with an index and a 60-2 wheel.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from slapsig.synthetic.spec import EngineSignalSpec

__all__ = ["case_matrix"]

_VALVE_SETS = {0: (), 2: ("EVC", "IVC"), 4: ("EVO", "IVO", "EVC", "IVC")}


def _strata(rng: np.random.Generator, n: int, lo: float, hi: float) -> np.ndarray:
    """``n`` values, one in each of ``n`` equal strata of [lo, hi], in random order."""
    u = (rng.permutation(n) + rng.uniform(0.0, 1.0, n)) / n
    return lo + (hi - lo) * u


def _cycle(rng: np.random.Generator, n: int, values) -> list:
    reps = -(-n // len(values))
    return list(rng.permutation(np.array(list(values) * reps, dtype=object))[:n])


def case_matrix(
    n: int, *, seed: int = 0, cycles: int = 10, base: EngineSignalSpec | None = None
) -> Iterator[tuple[str, EngineSignalSpec]]:
    """Yield ``n`` (name, spec) pairs over the axes of the module docstring.

    Parameters
    ----------
    n : int
        Number of cases.
    seed : int
        Seed of the matrix; case ``i`` gets the generator seed ``seed * 1000 + i``.
    cycles : int
        Length of each record in engine cycles at its mean speed (plus 5 %).
    base : EngineSignalSpec, optional
        Every knob the matrix does not set (rate, engine, sensitivities...).
    """
    base = EngineSignalSpec() if base is None else base
    rng = np.random.default_rng(np.random.SeedSequence([seed, 9]))
    rpm = _strata(rng, n, 1500.0, 6000.0)
    fluct = _strata(rng, n, 0.0, 0.03)
    zeta_mid = _strata(rng, n, 0.02, 0.05)
    snr = _strata(rng, n, 0.0, 25.0)
    gap = _strata(rng, n, 1e-3, 3e-3)
    rise = _strata(rng, n, 1e-4, 2e-4)
    delay = _strata(rng, n, 1e-4, 3e-4)
    ratio = _strata(rng, n, 0.2, 0.5)
    per_cycle = _cycle(rng, n, range(4, 13))
    modes_hi = _cycle(rng, n, (1, 2, 3, 4))
    n_tones = _cycle(rng, n, (0, 1, 2, 3))
    knock = _cycle(rng, n, (False, True))
    wheel = _cycle(rng, n, (0, 2))
    for i in range(n):
        total = int(per_cycle[i])
        n_valves = int(rng.choice([v for v in (0, 2, 4) if total - v >= 2]))
        r = float(rpm[i])
        mean_spacing_s = 720.0 / total / (r * 6.0)
        min_gap = float(min(gap[i], 0.6 * mean_spacing_s))
        hi = int(modes_hi[i])
        tones = tuple(
            (float(f), float(a))
            for f, a in zip(
                rng.uniform(600.0, 3300.0, int(n_tones[i])), rng.uniform(0.5, 4.0, int(n_tones[i])), strict=True
            )
        )
        spec = dataclasses.replace(
            base,
            seed=seed * 1000 + i,
            rpm=round(r, 1),
            duration_s=round(cycles * 120.0 / r * 1.05, 4),
            speed_fluctuation=float(fluct[i]),
            damping=(max(0.01, float(zeta_mid[i]) - 0.01), min(0.06, float(zeta_mid[i]) + 0.01)),
            n_block_modes=int(rng.integers(max(3, hi), 7)),
            modes_per_event=(int(rng.integers(1, hi + 1)), hi),
            n_slaps=total - n_valves,
            valves=_VALVE_SETS[n_valves],
            min_gap_s=min_gap,
            snr_db=round(float(snr[i]), 2),
            tones=tones,
            knock_fraction=0.33 if knock[i] else 0.0,
            rise_time_s=(float(rise[i]) * 0.9, float(rise[i]) * 1.1),
            cross_delay_s=float(delay[i]),
            cross_ratio=float(ratio[i]),
            missing_teeth=int(wheel[i]),
            tdc_offset_deg=round(float(rng.uniform(0.0, 360.0)), 2),
        )
        name = f"gen{seed:02d}-{i:03d}-{r:.0f}rpm-{total}ev-{spec.snr_db:.0f}dB"
        yield name, spec
