"""Pegging the cylinder pressure of a recording, and telling unpegged pressure.

A piezoelectric transducer measures pressure changes only: its trace carries
an offset that drifts from cycle to cycle, which must be fixed ("pegged")
before peak pressures, log p - log V diagrams or the model can use it.
:func:`peg_pressure` pegs every complete cycle with one of the methods of
:mod:`slapsig.crank.indicating` (``--peg`` on the command line, ``peg = ...``
in the channel map's pressure table):

``"intake"``
    the mean pressure within 5 deg of intake BDC (540 deg) is the intake
    pressure (``intake_pressure_pa``; 101325 Pa when not given, assumed: a
    naturally aspirated engine at wide-open throttle);
``"absolute"``
    an absolute (piezo-resistive) transducer's channel gives it at 550 deg
    (seed 003 section 5);
``"polytropic"``
    the compression 590-660 deg follows ``(p + a) V^n = K`` with ``n``
    (``polytropic_exponent``; 1.32 when not given, assumed), which needs the
    engine's geometry;
``"none"``
    the trace is taken as absolute (a piezo-resistive transducer).

Each cycle's offset applies at the angle where it was measured (540, 550 or
625 deg); between those the offset is interpolated linearly in time, so a
transducer's drift is removed rather than turned into steps.

Unpegged pressure is flagged: with ``"none"``, a level near intake BDC
outside :data:`INTAKE_LEVEL_PA` (0.1-5 bar absolute, the range of throttled to
boosted engines) means the trace is not absolute, and a
:class:`~slapsig.errors.DataWarning` says so.  Pegging and the check need
firing TDC (intake BDC is 540 deg after it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from model.spec import Geometry
from slapsig.crank.cycles import channel_span, complete_cycles, to_angle_grid
from slapsig.crank.indicating import Pegging, geometry_kwargs, peg_absolute, peg_intake, peg_polytropic
from slapsig.crank.timing import CrankAngle
from slapsig.errors import SignalError
from slapsig.io.recording import PEG_METHODS, Channel, Recording

__all__ = ["peg_pressure", "Pegging", "INTAKE_LEVEL_PA", "PEG_METHODS", "DEFAULT_INTAKE_PA", "DEFAULT_EXPONENT"]

#: Absolute cylinder pressure near intake BDC of an engine, Pa (assumed: deep
#: throttling at idle ~0.3 bar, boost ~3-4 bar; with margin).
INTAKE_LEVEL_PA = (0.1e5, 5.0e5)
#: Intake pressure assumed for intake pegging when none is given (Pa).
DEFAULT_INTAKE_PA = 101325.0
#: Polytropic exponent assumed for polytropic pegging when none is given.
DEFAULT_EXPONENT = 1.32
#: Cycles (spread evenly) whose level near intake BDC is checked when not pegging.
_CHECK_CYCLES = 50
_STEP_DEG = 1.0


@dataclass(frozen=True, eq=False)
class _OffsetSource:
    """A pressure channel's samples plus an offset (in raw units) that varies
    linearly in time between knots (one per pegged cycle, where its offset was
    measured), and beyond the first and last knot along their segment: a
    transducer's drift is removed, not turned into steps at cycle boundaries."""

    base: object
    knots: np.ndarray  # source sample positions (float) of the offsets
    offsets: np.ndarray  # raw-unit offset at each

    @property
    def n(self) -> int:
        return int(self.base.n)  # type: ignore[attr-defined]

    @property
    def daq_range(self) -> tuple[float, float] | None:
        return getattr(self.base, "daq_range", None)

    def offset_at(self, i: np.ndarray) -> np.ndarray:
        """Raw-unit offset at source sample positions ``i``."""
        k, o = self.knots, self.offsets
        if k.size == 1:
            return np.full(i.shape, o[0])
        out = np.interp(i, k, o)
        lo, hi = i < k[0], i > k[-1]
        out[lo] = o[0] + (i[lo] - k[0]) * (o[1] - o[0]) / (k[1] - k[0])
        out[hi] = o[-1] + (i[hi] - k[-1]) * (o[-1] - o[-2]) / (k[-1] - k[-2])
        return out

    def read(self, start: int, stop: int) -> np.ndarray:
        x = np.asarray(self.base.read(start, stop), dtype=np.float64)  # type: ignore[attr-defined]
        if x.size:
            x = x + self.offset_at(np.arange(start, start + x.size, dtype=np.float64))
        return x


#: Crank angle in the cycle at which each method measures its offset (where it applies exactly).
_REFERENCE_DEG = {"intake": 540.0, "absolute": 550.0, "polytropic": 625.0}


def _intake_level(pch: Channel, ca: CrankAngle, cycles: np.ndarray) -> float:
    """Mean pressure within 5 deg of intake BDC over (up to :data:`_CHECK_CYCLES` of) ``cycles``."""
    pick = cycles[np.unique(np.linspace(0, cycles.size - 1, min(cycles.size, _CHECK_CYCLES)).round().astype(int))]
    g = to_angle_grid(pch, ca, _STEP_DEG, cycles=pick)
    near = np.abs(g.crank_deg - 540.0) <= 5.0
    return float(np.mean(g.values[:, near]))


def peg_pressure(
    rec: Recording,
    ca: CrankAngle,
    pch: Channel,
    method: str | None = None,
    *,
    geometry: Geometry | None = None,
) -> Pegging:
    """Peg the pressure channel ``pch`` of ``rec`` (module notes).

    Parameters
    ----------
    rec : Recording
        For the absolute transducer's channel.
    ca : CrankAngle
        With firing TDC known (``tdc_source`` not ``"unknown"``).
    pch : Channel
        The cylinder-pressure channel.
    method : str, optional
        One of :data:`PEG_METHODS`; default the channel's ``info.peg``, else ``"none"``.
    geometry : Geometry, optional
        The engine's cranktrain (polytropic pegging).

    Returns
    -------
    Pegging
        With the pegged channel (the channel itself for ``"none"``).

    Raises
    ------
    SignalError
        An unknown method, no firing TDC, no complete cycle in the channel, a
        missing absolute channel or geometry.
    """
    info = pch.info.peg
    method = method or (info.method if info is not None else "none")
    if method not in PEG_METHODS:
        raise SignalError(f"pegging method {method!r} unknown; expected one of {', '.join(PEG_METHODS)}")
    if ca.tdc_source == "unknown":
        raise SignalError(
            f"channel {pch.name!r}: pegging needs firing TDC (intake BDC is 540 deg after it), which is unknown; "
            "give tdc_offset_deg in the channel map"
        )
    cycles = complete_cycles(ca, *channel_span(pch))
    if cycles.size == 0:
        raise SignalError(f"channel {pch.name!r} covers no complete engine cycle to peg")
    if method == "none":
        level = _intake_level(pch, ca, cycles)
        lo, hi = INTAKE_LEVEL_PA
        return Pegging("none", np.zeros(cycles.size), cycles, level, not lo <= level <= hi, pch, "")
    g = to_angle_grid(pch, ca, _STEP_DEG, cycles=cycles)
    note = ""
    if method == "intake":
        p_in = info.intake_pressure_pa if info is not None and info.intake_pressure_pa is not None else None
        if p_in is None:
            p_in = DEFAULT_INTAKE_PA
            note = "intake pressure assumed 101325 Pa (give intake_pressure_pa in the channel map)"
        off = peg_intake(g.crank_deg, g.values, p_in).offset_pa
    elif method == "absolute":
        name = info.channel if info is not None else None
        if name is None or name not in rec:
            raise SignalError(
                f"channel {pch.name!r}: absolute pegging needs the absolute transducer's channel: peg_channel = "
                f'"<name>" in its channel-map table{f" ({name!r} is not a channel)" if name else ""}'
            )
        ref = to_angle_grid(rec[name], ca, _STEP_DEG, cycles=cycles)
        off = peg_absolute(g.crank_deg, g.values, ref.values).offset_pa
    else:
        if geometry is None:
            raise SignalError(
                f"channel {pch.name!r}: polytropic pegging needs the engine's geometry; name the engine (--engine, "
                "or engine in the map's [recording])"
            )
        n = info.exponent if info is not None and info.exponent is not None else None
        if n is None:
            n = DEFAULT_EXPONENT
            note = "polytropic exponent assumed 1.32 (give polytropic_exponent in the channel map)"
        off = peg_polytropic(g.crank_deg, g.values, n=n, **geometry_kwargs(geometry)).offset_pa
    off = np.asarray(off, dtype=np.float64)
    cal = pch.info.calibration
    knots = pch.start + (ca.time(720.0 * cycles + _REFERENCE_DEG[method]) - pch.t0) * pch.fs
    src = _OffsetSource(pch.source, knots, off / cal.scale)
    pegged = Channel(dataclasses.replace(pch.info), src, pch.start, pch.stop)  # type: ignore[arg-type]
    level = float(np.mean(g.values[:, np.abs(g.crank_deg - 540.0) <= 5.0]) + np.mean(off))
    return Pegging(method, off, cycles, level, False, pegged, note)
