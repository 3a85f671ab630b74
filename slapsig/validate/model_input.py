"""The model's input taken from the recording itself: its measured cylinder
pressure (per cycle and the ensemble average), pegged; its crank speed from
the encoder, including the speed fluctuation within the cycle; the engine.

Pegging.  The model needs absolute pressure (``model.cylinder_pressure``
refuses values <= 0).  A trace counts as absolute when its cycle-averaged
pressure around intake BDC (540 +- 5 deg) lies within
:data:`ABSOLUTE_BDC_PA` and no sample is <= 0: a piezoelectric trace left
unpegged sits near 0 there (or below it), a pegged one near the manifold
pressure (0.2-3 bar from throttled to boosted).  Otherwise it is refused
with a message saying how to peg it, unless ``peg`` asks for it:
``"intake"`` (:func:`slapsig.crank.indicating.peg_intake`: every cycle's
mean at 540 +- 5 deg set to the engine's ``operating.intake_pressure``) or
``"polytropic"`` (:func:`slapsig.crank.indicating.peg_polytropic_for`: the
compression 590-660 deg made polytropic with n = 1.32).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.errors import SignalError

if TYPE_CHECKING:
    from model.cylinder_pressure import PressureTrace
    from model.spec import EngineSpec
    from slapsig.crank.timing import CrankAngle
    from slapsig.io.recording import Recording

__all__ = ["ModelInput", "model_input", "PEG_METHODS", "ABSOLUTE_BDC_PA", "STEP_DEG"]

#: Ways to peg an unpegged trace (None: refuse it).
PEG_METHODS = ("intake", "polytropic")

#: Range of the cycle-averaged pressure at intake BDC that counts as absolute, Pa
#: (assumed: 0.1 bar, below any throttled manifold, to 4 bar, above usual boost).
ABSOLUTE_BDC_PA = (0.1e5, 4.0e5)

#: Crank-angle step of the pressure and speed given to the model, deg (the
#: transient model interpolates between them; 0.5 deg resolves the pressure
#: rise of combustion, about 2 bar/deg).
STEP_DEG = 0.5


@dataclass(frozen=True, eq=False)
class ModelInput:
    """What drives the model, taken from the recording.

    Attributes
    ----------
    spec : EngineSpec
    engine : str
        The name or path the engine was given by.
    trace : PressureTrace or None
        Measured absolute pressure of every complete cycle with the measured
        crank speed at each angle; None without a pressure channel.
    mean : PressureTrace or None
        Its ensemble average over the cycles (pressure and speed per angle).
    cycles : ndarray of int
        The recording's cycle of each row of ``trace``.
    speed_rpm : float
        Mean crank speed of the complete cycles.
    pegging : dict
        ``method`` (``"as recorded"``, ``"intake"``, ``"polytropic"``),
        ``offset_pa`` (per cycle; 0 as recorded), the intake-BDC pressure
        that decided it.
    per_cycle : dict of str to list
        Per cycle: ``cycle``, ``mean_rpm``, ``min_rpm``, ``max_rpm``,
        ``peak_pressure_pa``, ``imep_net_pa``.
    notes : tuple of str
        What was assumed or substituted (also issued as warnings).
    """

    spec: EngineSpec
    engine: str
    trace: PressureTrace | None
    mean: PressureTrace | None
    cycles: np.ndarray
    speed_rpm: float
    pegging: dict[str, Any] = field(default_factory=dict)
    per_cycle: dict[str, list[Any]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def speed_fluctuation(self) -> float | None:
        """Mean over the cycles of (max - min) / mean speed within a cycle (None without a speed trace)."""
        if self.trace is None or self.trace.speed_rpm is None:
            return None
        sp = self.trace.speed_rpm
        return float(np.mean((sp.max(axis=1) - sp.min(axis=1)) / sp.mean(axis=1)))

    def summary(self) -> dict[str, Any]:
        """Plain data for ``summary.json``."""
        return {
            "engine": self.spec.name,
            "engine_given_as": self.engine,
            "pressure": None if self.trace is None else self.trace.source,
            "pressure_step_deg": None if self.trace is None else self.trace.step_deg,
            "cycles": [int(c) for c in self.cycles],
            "speed_rpm": self.speed_rpm,
            "speed_from": "encoder / crank angle, per angle of every cycle" if self.trace is not None else "nominal",
            "speed_fluctuation_in_cycle": self.speed_fluctuation,
            "pegging": self.pegging,
            "per_cycle": self.per_cycle,
            "notes": list(self.notes),
        }


def _bdc_pressure(crank_deg: np.ndarray, values: np.ndarray) -> float:
    m = np.abs(crank_deg - 540.0) <= 5.0
    return float(values[:, m].mean())


def _peg(method: str, crank_deg: np.ndarray, values: np.ndarray, spec: EngineSpec) -> tuple[np.ndarray, np.ndarray]:
    from slapsig.crank.indicating import peg_intake, peg_polytropic_for

    if method == "intake":
        res = peg_intake(crank_deg, values, spec.operating.intake_pressure)
    else:
        res = peg_polytropic_for(spec.geometry, crank_deg, values)
    return np.asarray(res.pressure), np.atleast_1d(np.asarray(res.offset_pa, dtype=float))


def _checked_pressure(
    where: str, crank_deg: np.ndarray, values: np.ndarray, spec: EngineSpec, peg: str | None
) -> tuple[np.ndarray, dict[str, Any]]:
    """The pressure made absolute (or refused) and what was done."""
    bdc = _bdc_pressure(crank_deg, values)
    low = float(values.min())
    absolute = ABSOLUTE_BDC_PA[0] <= bdc <= ABSOLUTE_BDC_PA[1] and low > 0.0
    info: dict[str, Any] = {"intake_bdc_pa": bdc, "min_pa": low, "looked_absolute": bool(absolute)}
    if peg is None:
        if not absolute:
            raise SignalError(
                f"{where}: the cylinder pressure is not absolute (pegged): {bdc / 1e5:.3g} bar on average at "
                f"intake BDC (540 deg) and {low / 1e5:.3g} bar at its lowest, where an absolute trace reads "
                f"{ABSOLUTE_BDC_PA[0] / 1e5:g}-{ABSOLUTE_BDC_PA[1] / 1e5:g} bar and never <= 0; the model needs "
                "absolute pressure. Give the transducer's offset in the channel map, or peg it: --peg intake "
                f"(to the engine's intake pressure, {spec.operating.intake_pressure / 1e5:.3g} bar, at 540 deg) "
                "or --peg polytropic (polytropic compression 590-660 deg)"
            )
        return values, {**info, "method": "as recorded", "offset_pa": [0.0] * values.shape[0]}
    if peg not in PEG_METHODS:
        raise SignalError(f"peg {peg!r}: expected one of {', '.join(PEG_METHODS)} (or none)")
    pegged, offset = _peg(peg, crank_deg, values, spec)
    if float(pegged.min()) <= 0.0:
        raise SignalError(
            f"{where}: pegged by the {peg} method the pressure still falls to {pegged.min() / 1e5:.3g} bar; "
            "check the channel's calibration (sensitivity, charge gain) in the channel map"
        )
    return pegged, {**info, "method": peg, "offset_pa": [float(v) for v in offset]}


def model_input(
    rec: Recording,
    ca: CrankAngle,
    spec: EngineSpec,
    engine: str,
    *,
    peg: str | None = None,
) -> ModelInput:
    """The model's input from a recording and its crank angle (module docstring).

    Parameters
    ----------
    rec : Recording
    ca : CrankAngle
        Of the recording (:func:`slapsig.crank.angle.crank_angle`).
    spec : EngineSpec
    engine : str
        What the engine was named by (for the summary).
    peg : {"intake", "polytropic"}, optional
        Peg the pressure so; by default an unpegged trace is refused.

    Returns
    -------
    ModelInput

    Raises
    ------
    SignalError
        Unpegged pressure without ``peg``; no complete cycle.
    """
    import warnings

    from model.cylinder_pressure import PressureTrace, imep
    from slapsig.crank.angle import pressure_channel, pressure_cycles
    from slapsig.errors import ValidationWarning

    cyc = ca.cycles
    if len(cyc) == 0:
        raise SignalError(f"{rec.meta.source_file or 'recording'}: no complete engine cycle to drive the model with")
    speed = float(120.0 / np.mean(cyc["t_end_s"] - cyc["t_start_s"]))
    pch = pressure_channel(rec, required=False)
    if pch is None:
        note = (
            "no cylinder-pressure channel: the model runs on its synthetic pressure for the map's torque "
            "(or the engine's), not on the recording's; map one with role = \"cylinder_pressure\""
        )
        warnings.warn(note, ValidationWarning, stacklevel=2)
        return ModelInput(spec, engine, None, None, cyc["cycle"].to_numpy(np.int64), speed, notes=(note,))
    grid = pressure_cycles(rec, ca, step_deg=STEP_DEG)
    where = f"{rec.meta.source_file or 'recording'}: channel {grid.name!r}"
    values, pegging = _checked_pressure(where, grid.crank_deg, grid.values, spec, peg)
    t = ca.time(720.0 * grid.cycles[:, None] + grid.crank_deg[None, :])
    rpm = ca.speed_rpm(t)
    src = f"{rec.meta.source_file or 'recording'} channel {grid.name!r}, cycles {grid.cycles[0]}-{grid.cycles[-1]}"
    if pegging["method"] != "as recorded":
        src += f", pegged ({pegging['method']})"
    trace = PressureTrace(grid.crank_deg, values, rpm, src)
    net = imep(grid.crank_deg, values, spec.geometry, "net")
    per_cycle: dict[str, list[Any]] = {
        "cycle": [int(c) for c in grid.cycles],
        "mean_rpm": [float(v) for v in rpm.mean(axis=1)],
        "min_rpm": [float(v) for v in rpm.min(axis=1)],
        "max_rpm": [float(v) for v in rpm.max(axis=1)],
        "peak_pressure_pa": [float(v) for v in values.max(axis=1)],
        "imep_net_pa": [float(v) for v in np.atleast_1d(net)],
    }
    if not math.isfinite(speed):
        raise SignalError(f"{where}: the crank speed of the complete cycles is not finite")
    return ModelInput(spec, engine, trace, trace.mean(), grid.cycles.astype(np.int64), speed, pegging, per_cycle)
