"""The model's prediction for a recording: which cycles run through which
model, and the predicted events placed on the recording's own cycles.

Cycles and models (the choice, and why)
---------------------------------------
* The chosen model (``transient`` by default, or ``lumped``) runs once, on
  the *ensemble-average cycle* of the measured pressure with the
  ensemble-average speed at each angle (so the crank-speed fluctuation and
  its angular acceleration drive it, seed 003), until its motion repeats
  (``run_in="periodic"``): one periodic cycle, the *reference cycle*.  The
  transient model costs seconds per cycle (seed 004's 5 us steps over
  6858 steps a cycle at 3500 rpm) and needs about two cycles of run-in, so
  running every measured cycle would cost minutes for a few seconds of
  recording; its events are then placed at the same angles on every cycle.
* The quasi-static model runs on *every measured cycle* (milliseconds a
  cycle) with that cycle's own pressure and speed.  Its lateral-force
  reversals show how far cycle-to-cycle variation moves a predicted event:
  :attr:`Prediction.qs_spread`.  The reversals at the dead centres do not
  move (the rod angle changes sign there); the mid-stroke ones, where the
  gas and inertia forces cancel slowly, move with the pressure and the
  speed fluctuation: on the demo (3 % COV, 3 % speed swing) by up to
  1.7 deg, inside the matching tolerance, which is what lets one transient
  cycle stand for all.  The validation reports the spread it measured and
  warns when it exceeds the tolerance (then ``mode="quasi-static"``
  follows every cycle).
* ``mode="quasi-static"`` uses the per-cycle quasi-static events themselves.

Transient resolution: :data:`TRANSIENT_SETTINGS` (grid 30 x 15 nodes per
pad, steps of at most 20 us).  Measured on the CRF450R at 3500 rpm against
seed 004's resolution (40 x 20, 5 us): every predicted event within
0.32 deg and the energy-average SPL within 0.11 dB, at a quarter of the
run time (8.9 s against 35 s on the shared 2-core machine under load).

Events placed on the recording: a predicted event at angle ``theta`` of the
model's cycle becomes, in every complete recording cycle ``k``, an event at
``crank_deg = theta`` of cycle ``k`` with ``time_s`` the recording's time at
``720 k + theta`` (its crank angle), in the one events schema
(:mod:`slapsig.events.schema`), plus ``event_class``: the event of the
reference cycle it repeats (``P1``, ``P2``, ... by angle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from model.slap_events import MERGE_TOL_DEG  # near-duplicates of one side within this are one event
from slapsig.errors import SignalError
from slapsig.events.schema import to_events_table

if TYPE_CHECKING:
    from model.result import SimulationResult
    from slapsig.crank.timing import CrankAngle
    from slapsig.validate.model_input import ModelInput

__all__ = ["Prediction", "predict", "place_events", "MODES", "TRANSIENT_SETTINGS", "MERGE_TOL_DEG"]

#: Models the prediction can come from.
MODES = ("transient", "lumped", "quasi-static")

#: Settings of the transient reference run (module docstring: measured cost and accuracy).
TRANSIENT_SETTINGS: dict[str, Any] = {"grid": (30, 15), "dt": 2e-5}


#: Cycles the lumped model runs from rest; the last is taken as periodic.
LUMPED_CYCLES = 3


@dataclass(frozen=True, eq=False)
class Prediction:
    """The model's prediction for a recording.

    Attributes
    ----------
    mode : str
        The model of the reference cycle (:data:`MODES`).
    reference : SimulationResult
        That model on the ensemble-average cycle.
    reference_cycle : int
        The cycle of ``reference`` used (the periodic one).
    per_cycle : SimulationResult
        The quasi-static model on every measured cycle (run cycle ``j`` is
        recording cycle ``cycles[j]``).
    cycles : ndarray of int
        Recording cycles predicted.
    classes : DataFrame
        One row per event of the reference cycle: ``event_class``, ``side``,
        ``crank_deg``, ``method``, ``methods``, ``channel``, ``power_db``,
        ``power_ref``.
    events : DataFrame
        Predicted events on the recording's cycles (events schema, source
        ``predicted``, plus ``methods`` and ``event_class``).
    qs_spread : DataFrame
        Per quasi-static reversal of the ensemble-average cycle: ``side``,
        ``crank_deg`` (of the average cycle), ``max_shift_deg`` and
        ``std_deg`` of the per-cycle reversals around it, ``n_cycles``.
    settings : dict
        The model settings used.
    """

    mode: str
    reference: SimulationResult
    reference_cycle: int
    per_cycle: SimulationResult
    cycles: np.ndarray
    classes: pd.DataFrame
    events: pd.DataFrame
    qs_spread: pd.DataFrame
    settings: dict[str, Any] = field(default_factory=dict)

    def reference_traces(self) -> pd.DataFrame:
        """Traces of the reference cycle, ``crank_deg`` within it (0..720, the closing sample included)."""
        tr = self.reference.traces
        th = tr["crank_deg"].to_numpy(float)
        lo = 720.0 * self.reference_cycle
        keep = (th >= lo - 1e-9) & (th <= lo + 720.0 + 1e-9)
        out = tr[keep].reset_index(drop=True).copy()
        out["crank_deg"] = out["crank_deg"] - lo
        return out


def _classes(events: pd.DataFrame, cycle: int) -> pd.DataFrame:
    ev = events[events["cycle"] == cycle].sort_values("crank_deg", kind="stable").reset_index(drop=True)
    cols = ["side", "crank_deg", "method", "methods", "channel", "power_db", "power_ref"]
    out = pd.DataFrame({c: ev[c] if c in ev.columns else np.nan for c in cols})
    for c in ("method", "methods", "channel", "power_ref"):
        out[c] = out[c].astype(object).fillna("").astype(str)
    out.insert(0, "event_class", [f"P{i + 1}" for i in range(len(out))])
    return out


def place_events(classes: pd.DataFrame, ca: CrankAngle, cycles: np.ndarray) -> pd.DataFrame:
    """Events of the reference cycle (``classes``) on every recording cycle in
    ``cycles``, in the events schema with the recording's time (module docstring)."""
    cycles = np.asarray(cycles, dtype=np.int64)
    n, m = cycles.size, len(classes)
    if n == 0 or m == 0:
        base = pd.DataFrame(columns=["cycle", "crank_deg", "side", "method", "methods", "channel", "event_class"])
        return to_events_table(base.astype({"cycle": np.int64, "crank_deg": float}), "predicted")
    cyc = np.repeat(cycles, m)
    th = np.tile(classes["crank_deg"].to_numpy(float), n)
    ev = pd.DataFrame(
        {
            "cycle": cyc,
            "time_s": ca.time(720.0 * cyc + th),
            "crank_deg": th,
            "channel": np.tile(classes["channel"].to_numpy(object), n),
            "side": np.tile(classes["side"].to_numpy(object), n),
            "power_db": np.tile(classes["power_db"].to_numpy(float), n),
            "label": "slap",
            "method": np.tile(classes["method"].to_numpy(object), n),
            "power_ref": np.tile(classes["power_ref"].to_numpy(object), n),
            "methods": np.tile(classes["methods"].to_numpy(object), n),
            "event_class": np.tile(classes["event_class"].to_numpy(object), n),
        }
    )
    return to_events_table(ev, "predicted")


def _qs_reversals(events: pd.DataFrame) -> pd.DataFrame:
    """The quasi-static lateral-force reversals of an events table."""
    if events.empty:
        return events
    ch = events["channel"].astype(str) if "channel" in events.columns else pd.Series("", index=events.index)
    return events[ch == "side_force_qs_n"]


def _qs_spread(mean_qs: pd.DataFrame, per_cycle: pd.DataFrame, tol: float) -> pd.DataFrame:
    ref = _qs_reversals(mean_qs)
    ref = ref[ref["cycle"] == 0] if len(ref) else ref
    cyc = _qs_reversals(per_cycle)
    rows = []
    for r in ref.itertuples():
        same = cyc[cyc["side"] == r.side]
        shifts = []
        for _, g in same.groupby("cycle"):
            d = g["crank_deg"].to_numpy(float) - r.crank_deg
            d = (d + 360.0) % 720.0 - 360.0
            j = int(np.argmin(np.abs(d)))
            if abs(d[j]) <= 10.0 * tol:
                shifts.append(d[j])
        s = np.asarray(shifts)
        rows.append(
            {
                "side": r.side,
                "crank_deg": float(r.crank_deg),
                "max_shift_deg": float(np.max(np.abs(s))) if s.size else np.nan,
                "std_deg": float(np.std(s)) if s.size else np.nan,
                "n_cycles": int(s.size),
            }
        )
    return pd.DataFrame(rows, columns=["side", "crank_deg", "max_shift_deg", "std_deg", "n_cycles"])


def _per_cycle_events(per_cycle: SimulationResult, cycles: np.ndarray, ca: CrankAngle, tol: float) -> pd.DataFrame:
    """Quasi-static events of every measured cycle on the recording (mode quasi-static)."""
    ev = per_cycle.events
    ev = ev[(ev["cycle"] >= 0) & (ev["cycle"] < cycles.size)].copy()
    ev["cycle"] = cycles[ev["cycle"].to_numpy(np.int64)]
    ev["crank_deg_unwrapped"] = 720.0 * ev["cycle"].to_numpy(float) + ev["crank_deg"].to_numpy(float)
    ev["time_s"] = ca.time(ev["crank_deg_unwrapped"].to_numpy())
    return ev


def _assign_classes(events: pd.DataFrame, classes: pd.DataFrame, tol: float) -> np.ndarray:
    """The class (nearest reference event of the side within 5 x ``tol``) of each per-cycle event."""
    out = np.full(len(events), "", dtype=object)
    for i, (side, th) in enumerate(zip(events["side"], events["crank_deg"], strict=True)):
        c = classes[classes["side"] == side]
        if len(c) == 0:
            continue
        d = np.abs((c["crank_deg"].to_numpy(float) - th + 360.0) % 720.0 - 360.0)
        j = int(np.argmin(d))
        if d[j] <= 5.0 * tol:
            out[i] = c["event_class"].iat[j]
    return out


def predict(
    inp: ModelInput,
    ca: CrankAngle,
    *,
    mode: str = "transient",
    torque_nm: float | None = None,
    transient: dict[str, Any] | None = None,
    merge_tol_deg: float = MERGE_TOL_DEG,
) -> Prediction:
    """Run the model for a recording (module docstring).

    Parameters
    ----------
    inp : ModelInput
        From :func:`slapsig.validate.model_input.model_input`.
    ca : CrankAngle
        The recording's crank angle (places the events on its time).
    mode : {"transient", "lumped", "quasi-static"}
    torque_nm : float, optional
        For the synthetic pressure when the recording has none.
    transient : dict, optional
        Settings of the transient run, replacing :data:`TRANSIENT_SETTINGS` key by key.
    merge_tol_deg : float
        Near-duplicate tolerance of predicted events, deg.

    Raises
    ------
    SignalError
        Unknown mode.
    ModelError
        The model failed (CLI exit 3).
    """
    from model.simulation import simulate

    if mode not in MODES:
        raise SignalError(f"model mode {mode!r}: expected one of {', '.join(MODES)}")
    spec, speed = inp.spec, inp.speed_rpm
    common: dict[str, Any] = {"torque_nm": torque_nm} if inp.trace is None else {}
    mean, trace = inp.mean, inp.trace
    cycles = inp.cycles
    n = max(1, int(cycles.size)) if trace is not None else max(1, len(ca.cycles))
    ev_set = {"merge_tol_deg": float(merge_tol_deg)}  # the model merges near-duplicates (model.slap_events)
    per_cycle = simulate(spec, speed, pressure=trace, mode="quasi-static", cycles=n, settings=ev_set, **common)
    mean_qs = simulate(spec, speed, pressure=mean, mode="quasi-static", cycles=1, settings=ev_set, **common)
    settings: dict[str, Any] = {}
    if mode == "transient":
        settings = {**TRANSIENT_SETTINGS, **(transient or {})}
        run = {**settings, **ev_set}
        reference = simulate(spec, speed, pressure=mean, mode="transient", cycles=1, settings=run, **common)
        ref_cycle = 0
    elif mode == "lumped":
        reference = simulate(spec, speed, pressure=mean, mode="lumped", cycles=LUMPED_CYCLES, settings=ev_set, **common)
        ref_cycle = LUMPED_CYCLES - 1
    else:
        reference, ref_cycle = mean_qs, 0
    classes = _classes(reference.events, ref_cycle)
    if mode == "quasi-static":
        events = _per_cycle_events(per_cycle, cycles, ca, merge_tol_deg)
        events["event_class"] = _assign_classes(events, classes, merge_tol_deg)
        events = to_events_table(events, "predicted")
    else:
        events = place_events(classes, ca, cycles)
    return Prediction(
        mode=mode,
        reference=reference,
        reference_cycle=ref_cycle,
        per_cycle=per_cycle,
        cycles=np.asarray(cycles, dtype=np.int64),
        classes=classes,
        events=events,
        qs_spread=_qs_spread(mean_qs.events, per_cycle.events, merge_tol_deg),
        settings=settings,
    )
