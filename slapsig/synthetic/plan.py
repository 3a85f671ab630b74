"""Which events happen when: event classes, their modes, and each cycle's events.

A *class* is an event that comes back every cycle at about the same crank
angle: a slap on one side, or a valve event (at the engine spec's valve
timing, the same on both accelerometers).  Each class excites a subset of
the block's modes (slaps) or of the valve train's modes (valve events) with
its own signed shares (the product of the mode shapes at the impact point
and at each sensor; for a slap the other side has its own signs) and its own
impact duration.  Each cycle draws the class's angle (jitter), amplitude
(uniform +-``amplitude_variation``) and modal shares
(``shape_variation``).  Given events (a table) replace the drawn slaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from slapsig.errors import SignalError
from slapsig.synthetic.bursts import ModalExcitation
from slapsig.synthetic.motion import ShaftMotion
from slapsig.synthetic.spec import EngineSignalSpec

__all__ = ["Modes", "EventClass", "EventPlan", "draw_modes", "draw_slap_angles", "plan_events"]

#: Smallest relative spacing of two modes of one set (a beat period stays within the
#: burst window of :mod:`slapsig.synthetic.bursts`).
MIN_MODE_SPACING = 0.06
#: Valve openings are this much weaker than closures (assumed: an opening unloads the
#: seat; the closure's seating impact is what the block hears most).
OPENING_RATIO = 0.6
#: Given events of one side whose angles lie within this many degrees form one class.
CLASS_WINDOW_DEG = 10.0
_OTHER = {"TS": "ATS", "ATS": "TS"}


@dataclass(frozen=True)
class Modes:
    """A set of modes: natural frequencies (Hz) and damping ratios; ``first`` is the id of the first."""

    f_hz: np.ndarray
    zeta: np.ndarray
    first: int = 0

    @property
    def ids(self) -> np.ndarray:
        return self.first + np.arange(self.f_hz.size)


@dataclass(frozen=True)
class EventClass:
    """An event that recurs every cycle (see the module docstring)."""

    kind: str  # "slap" or "valve"
    name: str  # valve name, "" for slaps
    side: str  # "TS", "ATS" or "both"
    angle_deg: float  # nominal angle in the cycle
    amplitude: float  # nominal peak of the burst on its own side, m/s^2
    modes: np.ndarray  # mode ids
    shares: np.ndarray  # positive share of each mode
    signs_ts: np.ndarray  # sign of each mode on the TS sensor
    signs_ats: np.ndarray  # and on the ATS sensor
    rise_s: float


@dataclass(frozen=True, eq=False)
class EventPlan:
    """Every event of a record (its pre-roll included) and the impacts on each sensor.

    Attributes
    ----------
    table : DataFrame
        One row per event: ``cycle``, ``crank_deg_unwrapped``, ``time_s``
        (onset on the source side), ``side``, ``kind``, ``name``, ``klass``,
        ``amplitude`` (m/s^2), ``rise_s``.
    sensors : dict
        ``"TS"`` and ``"ATS"``: :class:`ModalExcitation` with unit-free
        shares (the generator scales them to the amplitudes).
    source : ModalExcitation
        The impacts on each event's own side (valve events: TS).
    classes : list of EventClass
    block, valve : Modes
    """

    table: pd.DataFrame
    sensors: dict[str, ModalExcitation]
    source: ModalExcitation
    classes: list[EventClass]
    block: Modes
    valve: Modes


def draw_modes(rng: np.random.Generator, n: int, band: tuple[float, float], damping: tuple[float, float]) -> Modes:
    """``n`` natural frequencies log-uniform in ``band``, at least :data:`MIN_MODE_SPACING` apart
    (evenly spread in log frequency with jitter when the band is too narrow), and damping
    ratios uniform in ``damping``."""
    lo, hi = np.log(band[0]), np.log(band[1])
    spacing = np.log1p(MIN_MODE_SPACING)
    f = None
    if n == 1 or hi - lo > spacing * (n - 1) * 1.5:
        for _ in range(200):
            cand = np.sort(rng.uniform(lo, hi, n))
            if n == 1 or np.diff(cand).min() >= spacing:
                f = cand
                break
    if f is None:
        f = np.linspace(lo, hi, n) + rng.uniform(-0.2, 0.2, n) * (hi - lo) / max(n, 2) * 0.5
        f = np.clip(f, lo, hi)
    return Modes(np.exp(f), rng.uniform(damping[0], damping[1], n))


def _circ(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    d = np.abs(np.mod(np.asarray(a) - np.asarray(b), 720.0))
    return np.minimum(d, 720.0 - d)


def draw_slap_angles(
    rng: np.random.Generator, n: int, gap_deg: float, occupied: list[float], *, tries: int = 20000
) -> list[float]:
    """``n`` slap angles in [0, 720): no two events (slaps and ``occupied``) closer than
    ``gap_deg``, and the first slap exactly ``gap_deg`` after another event.

    Half the angles are drawn near a dead centre (+-40 deg, where the side
    force reverses), half anywhere.

    Raises
    ------
    SignalError
        When the events cannot be placed that far apart.
    """
    taken = list(occupied)
    out: list[float] = []
    for i in range(n):
        for _ in range(tries):
            if i == 0 and taken:
                cand = float(np.mod(taken[int(rng.integers(len(taken)))] + gap_deg, 720.0))
            elif rng.random() < 0.5:
                cand = float(np.mod(180.0 * rng.integers(4) + rng.uniform(-40.0, 40.0), 720.0))
            else:
                cand = float(rng.uniform(0.0, 720.0))
            if not taken or _circ(cand, np.asarray(taken)).min() >= gap_deg * (1.0 - 1e-9):
                taken.append(cand)
                out.append(cand)
                break
        else:
            raise SignalError(
                f"cannot place {n} slaps and {len(occupied)} valve events per cycle at least {gap_deg:.3g} deg apart "
                "(min_gap_s at this speed); ask for fewer events or a smaller min_gap_s"
            )
    return out


def _modal_class(
    rng: np.random.Generator, modes: Modes, k_range: tuple[int, int], both_equal: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    k = int(rng.integers(k_range[0], min(k_range[1], modes.f_hz.size) + 1))
    ids = np.sort(rng.choice(modes.ids, size=k, replace=False))
    shares = rng.uniform(0.3, 1.0, k)
    s_ts = rng.choice([-1.0, 1.0], size=k)
    s_ats = s_ts.copy() if both_equal else rng.choice([-1.0, 1.0], size=k)
    return ids, shares, s_ts, s_ats


def _level(rng: np.random.Generator, spread_db: float) -> float:
    return float(10.0 ** (rng.uniform(-0.5, 0.5) * spread_db / 20.0))


def _slap_classes(
    spec: EngineSignalSpec, rng: np.random.Generator, block: Modes, angles: list[float], sides: list[str], amps
) -> list[EventClass]:
    out = []
    for ang, side, amp in zip(angles, sides, amps, strict=True):
        ids, shares, s_ts, s_ats = _modal_class(rng, block, spec.modes_per_event, both_equal=False)
        a = spec.slap_amplitude * _level(rng, spec.class_spread_db) if amp is None else float(amp)
        rise = float(rng.uniform(*spec.rise_time_s))
        out.append(EventClass("slap", "", side, float(ang), a, ids, shares, s_ts, s_ats, rise))
    return out


def _valve_classes(spec: EngineSignalSpec, rng: np.random.Generator, valve: Modes, timing: dict) -> list[EventClass]:
    out = []
    for name in spec.valves:
        k_hi = min(3, valve.f_hz.size)
        ids, shares, s_ts, s_ats = _modal_class(rng, valve, (1, k_hi), both_equal=True)
        a = spec.valve_amplitude * _level(rng, spec.class_spread_db / 2.0)
        if name.endswith("O"):
            a *= OPENING_RATIO
        rise = float(rng.uniform(*spec.rise_time_s))
        out.append(EventClass("valve", name, "both", float(timing[name]), a, ids, shares, s_ts, s_ats, rise))
    return out


def _given_classes(given: pd.DataFrame) -> tuple[list[float], list[str], list, np.ndarray]:
    """Class angles, sides, amplitudes of a given table, and each row's class."""
    for col in ("crank_deg", "side"):
        if col not in given.columns:
            raise SignalError(f"given events need a {col!r} column (columns: {', '.join(map(str, given.columns))})")
    sides = given["side"].astype(str).to_numpy()
    bad = sorted(set(sides) - {"TS", "ATS"})
    if bad:
        raise SignalError(f"given events: side {bad[0]!r}; expected TS or ATS (valve events come from the spec)")
    ang = given["crank_deg"].to_numpy(dtype=np.float64)
    if not np.all(np.isfinite(ang)) or np.any(ang < 0.0) or np.any(ang >= 720.0):
        raise SignalError("given events: crank_deg must be finite angles within the cycle, in [0, 720)")
    amp = given["amplitude"].to_numpy(dtype=np.float64) if "amplitude" in given.columns else None
    if amp is not None and not np.all(np.isfinite(amp) & (amp > 0)):
        raise SignalError("given events: amplitude must be positive m/s^2")
    if "cycle" not in given.columns:
        return list(ang), list(sides), list(amp) if amp is not None else [None] * ang.size, np.arange(ang.size)
    klass = np.empty(ang.size, dtype=np.int64)
    angles: list[float] = []
    cl_sides: list[str] = []
    cl_amps: list = []
    for side in ("TS", "ATS"):
        rows = np.flatnonzero(sides == side)
        order = rows[np.argsort(ang[rows], kind="stable")]
        start = 0
        for i in range(1, order.size + 1):
            if i == order.size or ang[order[i]] - ang[order[i - 1]] > CLASS_WINDOW_DEG:
                members = order[start:i]
                klass[members] = len(angles)
                angles.append(float(np.median(ang[members])))
                cl_sides.append(side)
                cl_amps.append(float(np.median(amp[members])) if amp is not None else None)
                start = i
    return angles, cl_sides, cl_amps, klass


def _instances(
    spec: EngineSignalSpec,
    rng: np.random.Generator,
    motion: ShaftMotion,
    classes: list[EventClass],
    t_range: tuple[float, float],
    given: pd.DataFrame | None,
    given_class: np.ndarray | None,
) -> pd.DataFrame:
    deg0, deg1 = motion.angle(np.array(t_range))
    rows = []
    # the given table when it places each slap in a cycle of its own
    by_cycle = given if (given is not None and "cycle" in given.columns) else None
    for ci, c in enumerate(classes):
        if by_cycle is not None and c.kind == "slap":
            sel = np.flatnonzero(given_class == ci)
            cyc = by_cycle["cycle"].to_numpy()[sel].astype(np.int64)
            th = 720.0 * cyc + by_cycle["crank_deg"].to_numpy(dtype=np.float64)[sel]
            amp = (
                by_cycle["amplitude"].to_numpy(dtype=np.float64)[sel]
                if "amplitude" in by_cycle.columns
                else np.full(sel.size, c.amplitude)
            )
        else:
            cyc = np.arange(int(np.floor(deg0 / 720.0)) - 1, int(np.floor(deg1 / 720.0)) + 2)
            jit = spec.valve_jitter_deg if c.kind == "valve" else spec.angle_jitter_deg
            th = 720.0 * cyc + c.angle_deg + jit * rng.standard_normal(cyc.size)
            amp = c.amplitude * (1.0 + rng.uniform(-1.0, 1.0, cyc.size) * spec.amplitude_variation)
        inside = (th >= deg0) & (th < deg1)
        for th_i, a_i in zip(th[inside], amp[inside], strict=True):
            rows.append((ci, float(th_i), float(a_i)))
    tab = pd.DataFrame(rows, columns=["klass", "crank_deg_unwrapped", "amplitude"])
    tab["time_s"] = motion.time(tab["crank_deg_unwrapped"].to_numpy()) if len(tab) else np.zeros(0)
    tab = tab.sort_values("time_s", kind="stable").reset_index(drop=True)
    tab["cycle"] = np.floor(tab["crank_deg_unwrapped"].to_numpy() / 720.0).astype(np.int64)
    tab["kind"] = [classes[k].kind for k in tab["klass"]]
    tab["name"] = [classes[k].name for k in tab["klass"]]
    tab["side"] = [classes[k].side for k in tab["klass"]]
    tab["rise_s"] = [classes[k].rise_s for k in tab["klass"]]
    return tab


def _excitations(
    spec: EngineSignalSpec, rng: np.random.Generator, tab: pd.DataFrame, classes: list[EventClass], all_modes: Modes
) -> tuple[dict[str, list[ModalExcitation]], list[ModalExcitation]]:
    sensors: dict[str, list[ModalExcitation]] = {"TS": [], "ATS": []}
    source: list[ModalExcitation] = []
    klass = tab["klass"].to_numpy()
    t_on = tab["time_s"].to_numpy()
    for ci, c in enumerate(classes):
        rows = np.flatnonzero(klass == ci)
        if rows.size == 0:
            continue
        k = c.modes.size
        shares = c.shares[None, :] * np.clip(
            1.0 + spec.shape_variation * rng.standard_normal((rows.size, k)), 0.05, None
        )

        def exc(onset: np.ndarray, coef: np.ndarray, rows=rows, k=k, c=c) -> ModalExcitation:
            return ModalExcitation(
                np.repeat(rows, k),
                np.repeat(onset, k),
                np.full(rows.size * k, c.rise_s),
                np.tile(all_modes.f_hz[c.modes], rows.size),
                np.tile(all_modes.zeta[c.modes], rows.size),
                np.tile(c.modes, rows.size),
                coef.ravel(),
            )

        if c.kind == "valve":
            e = exc(t_on[rows], shares * c.signs_ts[None, :])
            sensors["TS"].append(e)
            sensors["ATS"].append(e)
            source.append(e)
        else:
            signs = {"TS": c.signs_ts, "ATS": c.signs_ats}
            own = exc(t_on[rows], shares * signs[c.side][None, :])
            sensors[c.side].append(own)
            other = _OTHER[c.side]
            coef = spec.cross_ratio * shares * signs[other][None, :]
            sensors[other].append(exc(t_on[rows] + spec.cross_delay_s, coef))
            source.append(own)
    return sensors, source


def plan_events(
    spec: EngineSignalSpec,
    rng: np.random.Generator,
    motion: ShaftMotion,
    valve_timing: dict[str, float],
    t_range: tuple[float, float],
    given: pd.DataFrame | None = None,
) -> EventPlan:
    """Classes, their modes and every event with onset in ``t_range`` (see the module docstring).

    ``given`` replaces the drawn slaps: a table with ``crank_deg`` (in the
    cycle) and ``side`` (TS/ATS), optionally ``amplitude`` (m/s^2) and
    ``cycle``.  Without ``cycle`` each row is a class repeated every cycle
    (with jitter and amplitude variation); with it, the rows are the events
    themselves, placed as given (their classes, for the modes, are the rows
    of one side within :data:`CLASS_WINDOW_DEG`).
    """
    block = draw_modes(rng, spec.n_block_modes, spec.mode_band_hz, spec.damping)
    valve_m = draw_modes(rng, spec.n_valve_modes, spec.valve_band_hz, spec.damping)
    valve = Modes(valve_m.f_hz, valve_m.zeta, first=block.f_hz.size)
    all_modes = Modes(np.concatenate([block.f_hz, valve.f_hz]), np.concatenate([block.zeta, valve.zeta]))
    given_class = None
    if given is not None:
        angles, sides, amps, given_class = _given_classes(given)
    elif spec.slap_angles_deg is not None:
        angles, sides, amps = (
            list(spec.slap_angles_deg),
            list(spec.slap_sides or ()),
            [None] * len(spec.slap_angles_deg),
        )
    else:
        gap_deg = spec.min_gap_s * spec.rpm * 6.0
        angles = draw_slap_angles(rng, spec.n_slaps, gap_deg, [float(valve_timing[v]) for v in spec.valves])
        sides = list(rng.choice(["TS", "ATS"], size=len(angles)))
        amps = [None] * len(angles)
    classes = _slap_classes(spec, rng, block, angles, [str(s) for s in sides], amps)
    classes += _valve_classes(spec, rng, valve, valve_timing)
    tab = _instances(spec, rng, motion, classes, t_range, given, given_class)
    sensors, source = _excitations(spec, rng, tab, classes, all_modes)
    return EventPlan(
        tab,
        {s: ModalExcitation.concat(v) for s, v in sensors.items()},
        ModalExcitation.concat(source),
        classes,
        block,
        valve,
    )
