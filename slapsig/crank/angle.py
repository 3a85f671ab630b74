"""Crank angle, speed and firing TDC of a recording; engine cycles.

:func:`crank_angle` gives a :class:`CrankAngle`: the unwrapped crank angle in
degrees (0 = firing TDC, cycle ``k`` is ``[720 k, 720 (k + 1))``; DESIGN.md,
Conventions), the instantaneous speed and angular acceleration at any time,
and the per-cycle table.  The angle of the recording's first sample lies in
[0, 720): cycle 0 is the (usually incomplete) cycle the recording starts
in, and only complete cycles enter the table.  It uses, in this order:

``"encoder"``
    A shaft encoder (:func:`slapsig.crank.encoder.decode`): angle by a cubic
    spline of the shaft angle through the tooth edge times, speed and
    acceleration from smoothed tooth intervals
    (:func:`slapsig.crank.encoder.tooth_kinematics`).  The reference mark (index
    pulse or missing-tooth gap) lies ``tdc_offset_deg`` after firing TDC
    (channel map or argument); which of the two revolutions fires is found
    from the cylinder pressure.  Without an offset firing TDC is estimated
    from the pressure (:func:`estimate_tdc`).
``"pressure"``
    No encoder: cycles from the cylinder-pressure peaks (period from the
    nominal speed, or from the trace's autocorrelation), TDC from
    :func:`estimate_tdc`; the speed is resolved per cycle only.
``"nominal"``
    Neither: a constant nominal speed (``Recording.meta.speed_rpm`` or the
    ``speed_rpm`` argument) from the first sample; TDC unknown (warned).

Firing TDC from pressure: the polytropic fit of
:func:`slapsig.crank.indicating.fit_polytropic` over a compression window (before
ignition) and an expansion window (after combustion) with the TDC shift as
a free parameter.  Not the pressure peak, which lies after TDC in a fired
engine and moves with combustion.  The estimate is the fit of the
ensemble-mean cycle; its uncertainty is stated at about 95 % (two standard
errors, from the per-cycle scatter or the fit's curvature, whichever is
larger).  Heat losses make a real compression slightly non-polytropic (the
"loss angle", a few tenths of a degree), which this uncertainty does not
include.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from model.spec import EngineSpec, Geometry
from slapsig.crank.cycles import AngleGrid, channel_span, complete_cycles, cycle_table, to_angle_grid
from slapsig.crank.encoder import BLOCK, EncoderDecode, decode, tooth_kinematics
from slapsig.crank.indicating import TdcEstimate, estimate_tdc
from slapsig.crank.timing import CrankAngle, from_knots, normalised
from slapsig.errors import ChannelError, CrankAngleWarning, SignalError
from slapsig.io.limits import SPEED_RPM, TDC_OFFSET_DEG, check_range
from slapsig.io.recording import Channel, Recording

__all__ = [
    "CrankAngle",
    "TdcEstimate",
    "AngleGrid",
    "crank_angle",
    "estimate_tdc",
    "to_angle_grid",
    "complete_cycles",
    "pressure_channel",
    "pressure_cycles",
    "pressure_trace",
    "GENERIC_GEOMETRY",
]

#: Cranktrain assumed for TDC estimation when no engine spec is known
#: (assumed: rod/crank ratio 3.5 and compression ratio 10, typical of SI
#: engines; only the shape of V(theta) matters for the fit, not its scale).
GENERIC_GEOMETRY = Geometry(bore=0.08, stroke=0.08, conrod_length=0.14, compression_ratio=10.0)
_GENERIC_GEOMETRY_NOTE = (
    "no engine spec: firing TDC estimated with an assumed cranktrain (rod/crank 3.5, "
    "compression ratio 10); name the engine for a better estimate"
)

#: Provisional angle of the folded pressure peak after TDC (a fired peak
#: lies 5-20 deg after TDC); the fit then finds TDC within +-25 deg of it.
_PEAK_AFTER_TDC_DEG = 8.0


# ---------------------------------------------------------------------------
# TDC from pressure
# ---------------------------------------------------------------------------
# ---------------------------------------------------------------------------
# crank angle of a recording
# ---------------------------------------------------------------------------
def _pick(rec: Recording, name: str | None, role: str) -> Channel | None:
    if name is not None:
        return rec[name]
    found = [c for c in rec if c.role == role]
    return found[0] if found else None


def pressure_channel(rec: Recording, name: str | None = None, *, required: bool = True) -> Channel | None:
    """The cylinder-pressure channel (``name``, or the first of role
    ``cylinder_pressure``: the one :func:`crank_angle` uses); None when there
    is none and it is not ``required``.

    Raises
    ------
    ChannelError
        If there is none and it is ``required``, or ``name`` is not a channel.
    """
    ch = _pick(rec, name, "cylinder_pressure")
    if ch is None and required:
        raise ChannelError(
            f"no cylinder-pressure channel in {rec.meta.source_file or 'the recording'} (channels: "
            f'{", ".join(rec.names) or "none"}); map one with role = "cylinder_pressure" in the channel map'
        )
    return ch


def pressure_cycles(
    rec: Recording, ca: CrankAngle, *, pressure: str | None = None, step_deg: float = 1.0, method: str = "auto"
) -> AngleGrid:
    """The cylinder pressure of every complete cycle on a crank-angle grid
    (e.g. for the model's ``PressureTrace``)."""
    return to_angle_grid(pressure_channel(rec, pressure), ca, step_deg, method=method)


def pressure_trace(rec: Recording, ca: CrankAngle, *, pressure: str | None = None, step_deg: float = 0.5):
    """The measured cycles as a :class:`model.cylinder_pressure.PressureTrace` for the model:
    pressure per cycle and angle, with the measured speed at each.

    The pressure must be absolute (pegged): the model refuses values <= 0.
    """
    from model.cylinder_pressure import PressureTrace

    grid = pressure_cycles(rec, ca, pressure=pressure, step_deg=step_deg)
    t = ca.time(720.0 * grid.cycles[:, None] + grid.crank_deg[None, :])
    src = f"{rec.meta.source_file or 'recording'} channel {grid.name!r}, cycles {grid.cycles[0]}-{grid.cycles[-1]}"
    return PressureTrace(grid.crank_deg, grid.values, ca.speed_rpm(t), src)


def _resolve_geometry(rec: Recording, spec: EngineSpec | Geometry | str | Path | None) -> Geometry | None:
    if isinstance(spec, Geometry):
        return spec
    if isinstance(spec, EngineSpec):
        return spec.geometry
    name = spec if spec is not None else rec.meta.engine
    if name is None:
        return None
    from model.errors import SpecError
    from model.spec import load_engine

    try:
        return load_engine(name).geometry
    except SpecError as exc:
        if spec is None and rec.meta.channel_map:  # say where the name came from
            raise SpecError(f"channel map {rec.meta.channel_map}: [recording] engine = {name!r}: {exc}") from None
        raise


def _plausible_speed(rpm: float | None, src: str) -> float | None:
    """The nominal speed, refused unless a finite speed within :data:`slapsig.io.limits.SPEED_RPM`."""
    if rpm is None:
        return None
    if not check_range(rpm, *SPEED_RPM):
        raise SignalError(
            f"{src}: nominal speed {rpm!r} rpm is not a crank speed; expected {SPEED_RPM[0]:g} to {SPEED_RPM[1]:g} rpm "
            "(--rpm, or speed_rpm in the channel map's [recording] table)"
        )
    return float(rpm)


def _warn(msgs: list[str], text: str) -> None:
    msgs.append(text)
    warnings.warn(text, CrankAngleWarning, stacklevel=3)


def _check_length(span: tuple[float, float], rpm: float, what: str) -> None:
    cycle_s = 120.0 / rpm
    if span[1] - span[0] < cycle_s:
        raise SignalError(
            f"{what} is {span[1] - span[0]:.4g} s long, shorter than one engine cycle ({cycle_s:.4g} s at "
            f"{rpm:.0f} rpm); record at least one full cycle (720 deg)"
        )


def _firing_revolution(ca: CrankAngle, pch: Channel, block: int) -> int:
    """0 if ``ca``'s TDCs at multiples of 720 fire, 1 if those 360 deg later do
    (the mean pressure within 40 deg of each; the channel read block by block)."""
    sums = np.zeros(2)
    counts = np.zeros(2, dtype=np.int64)
    for start, p in pch.iter_blocks(block):
        phase = np.mod(ca.channel_angle(pch, start, start + p.size), 720.0)
        for k, near in enumerate(((phase < 40.0) | (phase > 680.0), np.abs(phase - 360.0) < 40.0)):
            sums[k] += p[near].sum()
            counts[k] += np.count_nonzero(near)
    if not counts.all():
        raise SignalError(f"channel {pch.name!r} is too short to tell which revolution fires")
    return 0 if sums[0] / counts[0] >= sums[1] / counts[1] else 1


def _tdc_from_pressure(
    prov: CrankAngle, pch: Channel, geometry: Geometry, step_deg: float, msgs: list[str], block: int
) -> tuple[float, TdcEstimate]:
    """Angle to add to ``prov`` (any origin) so that firing TDC is at multiples of 720."""
    # the pressure folded onto 2-deg bins of the cycle, block by block
    sums = np.zeros(360)
    counts = np.zeros(360, dtype=np.int64)
    for start, p in pch.iter_blocks(block):
        phase = np.mod(prov.channel_angle(pch, start, start + p.size), 720.0)
        bins = np.minimum((phase / 2.0).astype(np.int64), 359)
        sums += np.bincount(bins, weights=p, minlength=360)
        counts += np.bincount(bins, minlength=360)
    folded = np.where(counts > 0, sums / np.maximum(counts, 1), -np.inf)
    peak = 2.0 * np.argmax(folded) + 1.0
    first = normalised(prov.shifted(_PEAK_AFTER_TDC_DEG - peak))
    try:
        grid = to_angle_grid(pch, first, step_deg)
    except SignalError as exc:
        raise SignalError(f"cannot estimate firing TDC: {exc}") from None
    est = estimate_tdc(grid.crank_deg, grid.values, geometry)
    return _PEAK_AFTER_TDC_DEG - peak - est.shift_deg, est


def _pressure_peaks(pch: Channel, nominal_rpm: float | None, msgs: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Times of the firing peaks and their cycle numbers (gaps of misfires counted)."""
    x = pch.read()  # whole, but not kept in the channel
    fs = pch.fs
    if nominal_rpm is None:
        period = _period_from_autocorrelation(x, fs, pch.name)
        _warn(
            msgs,
            f"no nominal speed: cycle period {period * 1e3:.4g} ms ({120.0 / period:.0f} rpm) taken "
            f"from the autocorrelation of {pch.name!r}",
        )
    else:
        period = 120.0 / nominal_rpm
    base = float(np.median(x))
    top = float(np.percentile(x, 99.9))
    if not top > base:
        raise SignalError(f"channel {pch.name!r} is flat: no pressure peaks to find cycles from")
    pk, _ = find_peaks(x, height=base + 0.4 * (top - base), distance=max(int(0.6 * period * fs), 1))
    if pk.size < 2:
        raise SignalError(
            f"channel {pch.name!r}: {pk.size} pressure peaks found, need at least two cycles to find the speed "
            "without an encoder; record longer"
        )
    # quadratic refinement over +-5 deg of crank at the nominal speed
    half = max(int(round(5.0 / 720.0 * period * fs)), 1)
    idx = np.clip(pk[:, None] + np.arange(-half, half + 1)[None, :], 0, x.size - 1)
    u = np.arange(-half, half + 1, dtype=np.float64)
    coef = np.polynomial.polynomial.polyfit(u, x[idx].T, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(coef[2] < 0, -coef[1] / (2.0 * coef[2]), 0.0)
    t_pk = pch.t0 + (pk + np.clip(vertex, -half, half)) / fs
    dt = np.diff(t_pk)
    local = np.median(dt)
    k = np.rint(dt / local).astype(np.int64)
    if (k < 1).any() or (np.abs(dt / local - k) > 0.25).any():
        raise SignalError(
            f"channel {pch.name!r}: pressure peaks are irregular "
            f"(intervals {dt.min() * 1e3:.3g}-{dt.max() * 1e3:.3g} ms); "
            "cannot find cycles without an encoder"
        )
    if (k > 1).any():
        _warn(msgs, f"channel {pch.name!r}: {int((k - 1).sum())} cycles without a pressure peak (misfire?) bridged")
    if nominal_rpm is not None and abs(local / period - 1.0) > 0.2:
        _warn(
            msgs,
            f"pressure peaks are {local * 1e3:.4g} ms apart ({120 / local:.0f} rpm), not the nominal "
            f"{nominal_rpm:.0f} rpm",
        )
    return t_pk, np.concatenate(([0], np.cumsum(k)))


def _period_from_autocorrelation(x: np.ndarray, fs: float, name: str) -> float:
    dec = max(int(fs // 4000), 1)
    n = (x.size // dec) * dec
    y = x[:n].reshape(-1, dec).mean(axis=1)
    y = y - y.mean()
    f = np.fft.rfft(y, 2 * y.size)
    ac = np.fft.irfft(f * np.conj(f))[: y.size]
    fsd = fs / dec
    lo, hi = int(120.0 / 20000.0 * fsd), min(int(120.0 / 200.0 * fsd), y.size // 2)
    if hi <= lo + 2:
        raise SignalError(f"channel {name!r} is too short to find the cycle period; give the nominal speed")
    lag = lo + int(np.argmax(ac[lo:hi]))
    return lag / fsd


def crank_angle(
    rec: Recording,
    *,
    spec: EngineSpec | Geometry | str | Path | None = None,
    tdc_offset_deg: float | None = None,
    speed_rpm: float | None = None,
    encoder: str | None = None,
    index: str | None = None,
    pressure: str | None = None,
    window_deg: float = 36.0,
    accel_window_deg: float = 90.0,
    max_repair_fraction: float = 0.01,
    step_deg: float = 0.5,
    smooth_angle: bool = True,
    block: int = BLOCK,
) -> CrankAngle:
    """Crank angle, speed, firing TDC and cycles of a recording.

    Parameters
    ----------
    rec : Recording
    spec : EngineSpec, Geometry, str or Path, optional
        Engine (for IMEP and TDC estimation); default ``rec.meta.engine``.
    tdc_offset_deg : float, optional
        Crank angle of the reference mark after firing TDC; default the
        encoder channel's ``info.encoder.tdc_offset_deg``; estimated from the
        pressure when neither gives it.
    speed_rpm : float, optional
        Nominal speed; default ``rec.meta.speed_rpm``.
    encoder, index, pressure : str, optional
        Channel names; default the first channel of role ``encoder``,
        ``encoder_index`` and ``cylinder_pressure``.
    window_deg, accel_window_deg : float
        Smoothing windows of speed and acceleration (encoder).
    smooth_angle : bool
        Interpolate the angle through the tooth times smoothed over
        ``window_deg`` (default; averages edge-timing noise, e.g. the
        +-1/2 sample of sharp TTL edges) rather than through the raw edges
        (exact where the edges are exact, but carries their noise).
    max_repair_fraction : float
        See :func:`slapsig.crank.encoder.decode`.
    step_deg : float
        Crank-angle grid step for TDC estimation and IMEP.
    block : int
        Samples read at a time: the encoder, index and pressure channels are
        processed block by block, so that memory is bounded by the edges, the
        cycles and a block, not by the record's length (with an encoder; the
        pressure-only fallback reads the pressure channel whole).

    Returns
    -------
    CrankAngle

    Raises
    ------
    SignalError
        Shorter than one cycle, no way to get an angle (no encoder, pressure
        or nominal speed), pressure unusable.
    EncoderError
        Undecodable encoder.
    ChannelError
        A named channel is absent.
    """
    msgs: list[str] = []
    geometry = _resolve_geometry(rec, spec)
    pch = pressure_channel(rec, pressure, required=False)
    ech = _pick(rec, encoder, "encoder")
    ich = _pick(rec, index, "encoder_index")
    src = rec.meta.source_file or "recording"
    nominal = _plausible_speed(speed_rpm if speed_rpm is not None else rec.meta.speed_rpm, src)
    t_origin = min((c.t0 for c in rec), default=0.0)
    tdc_est: TdcEstimate | None = None
    dec: EncoderDecode | None = None
    unc: float | None = None
    firing_known = False
    tdc_fit_geometry = geometry
    if pch is not None and geometry is None:
        tdc_fit_geometry = GENERIC_GEOMETRY

    if ech is not None:
        method = "encoder"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            dec = decode(ech, index=ich, max_repair_fraction=max_repair_fraction, block=block)
        for w in caught:
            _warn(msgs, str(w.message))
        kin = tooth_kinematics(dec, window_deg=window_deg, accel_window_deg=accel_window_deg)
        span = (float(dec.edge_times[0]), float(dec.edge_times[-1]))
        _check_length(span, dec.mean_speed_rpm, f"encoder {ech.name!r} of {src}")
        if nominal and not 0.8 < dec.mean_speed_rpm / nominal < 1.25:
            _warn(
                msgs,
                f"encoder {ech.name!r} gives {dec.mean_speed_rpm:.0f} rpm, the nominal speed is "
                f"{nominal:.0f} rpm: check pulses_per_rev in the channel map",
            )
        if smooth_angle:
            knots = (kin.smooth_time_s, kin.angle_deg)
        else:
            knots = (dec.edge_times, dec.angle_deg)
        shaft = CrankAngle(
            "encoder", knots[0], knots[1], kin.time_s, kin.speed_rad_s, kin.accel_rad_s2, span, encoder=dec
        )
        offset = tdc_offset_deg
        if offset is None and ech.info.encoder is not None:
            offset = ech.info.encoder.tdc_offset_deg
        if offset is not None and not check_range(offset, *TDC_OFFSET_DEG):
            raise SignalError(
                f"encoder {ech.name!r}: tdc_offset_deg {offset!r} is not an angle within "
                f"{TDC_OFFSET_DEG[0]:g} to {TDC_OFFSET_DEG[1]:g} deg (the reference mark's angle after firing TDC)"
            )
        if offset is not None and dec.reference == "none":
            _warn(msgs, f"tdc_offset_deg {offset:g} ignored: encoder {ech.name!r} has no reference mark")
            offset = None
        if offset is not None:
            shift = float(offset)
            unc = 0.0
            source = "given"
            if pch is not None:
                try:
                    shift += 360.0 * _firing_revolution(shaft.shifted(shift), pch, block)
                    firing_known = True
                except SignalError as exc:
                    _warn(msgs, f"which revolution fires is unknown ({exc})")
            else:
                _warn(
                    msgs,
                    "no cylinder pressure: which revolution fires is unknown; assumed the one whose reference "
                    f"mark comes first is the power stroke (reference at {offset:g} deg after firing TDC)",
                )
        elif pch is not None:
            if geometry is None:
                _warn(msgs, _GENERIC_GEOMETRY_NOTE)
            try:
                shift, tdc_est = _tdc_from_pressure(shaft, pch, tdc_fit_geometry, step_deg, msgs, block)
                unc = tdc_est.uncertainty_deg
                source = "pressure"
                firing_known = True
            except SignalError as exc:  # the encoder still gives angle and speed
                shift, source = 0.0, "unknown"
                _warn(msgs, f"TDC unknown: {exc}; crank angle 0 is the encoder's reference mark, not firing TDC")
        else:
            shift = 0.0
            source = "unknown"
            _warn(
                msgs,
                "TDC unknown: no tdc_offset_deg and no cylinder pressure; crank angle 0 is the encoder's "
                "reference mark" + ("" if dec.reference != "none" else " (here its first pulse)") + ", not firing TDC",
            )
        ca = normalised(shaft.shifted(shift), t_origin)
        tdc_offset = float(np.mod(shift, 360.0)) if source != "unknown" and dec.reference != "none" else None
        if source == "pressure" and dec.reference == "none":
            tdc_offset = None
    elif pch is not None:
        method = "pressure"
        span = channel_span(pch)
        if nominal is not None:
            _check_length(span, nominal, f"channel {pch.name!r} of {src}")
        t_pk, cyc = _pressure_peaks(pch, nominal, msgs)
        if geometry is None:
            _warn(msgs, _GENERIC_GEOMETRY_NOTE)
        prov = from_knots("pressure", t_pk, 720.0 * cyc + _PEAK_AFTER_TDC_DEG, span)
        _check_length(span, prov.mean_rpm, f"channel {pch.name!r} of {src}")
        try:
            grid = to_angle_grid(pch, prov, step_deg)
        except SignalError as exc:
            raise SignalError(f"cannot estimate firing TDC: {exc}") from None
        tdc_est = estimate_tdc(grid.crank_deg, grid.values, tdc_fit_geometry)
        ca = normalised(prov.shifted(-tdc_est.shift_deg), t_origin)
        unc = tdc_est.uncertainty_deg
        source = "pressure"
        firing_known = True
        tdc_offset = None
        _warn(
            msgs,
            f"no encoder: crank angle from the cylinder pressure of {pch.name!r}; the speed is resolved per cycle only",
        )
    else:
        method = "nominal"
        if nominal is None:
            raise SignalError(
                f"{src}: no encoder, no cylinder pressure and no nominal speed, so no crank angle; give speed_rpm in "
                "the channel map's [recording] table or map an encoder channel"
            )
        spans = [channel_span(c) for c in rec]
        span = (min(a for a, _ in spans), max(b for _, b in spans)) if spans else (0.0, 0.0)
        _check_length(span, nominal, src)
        ca = from_knots("nominal", np.array(span), np.array([0.0, 6.0 * nominal * (span[1] - span[0])]), span)
        source = "unknown"
        tdc_offset = None
        _warn(
            msgs,
            f"no encoder and no cylinder pressure: crank angle from the nominal {nominal:g} rpm; TDC unknown "
            "(angle 0 is the first sample, not firing TDC)",
        )

    table = cycle_table(ca, pch, geometry, step_deg=step_deg, block=block, firing_tdc=source != "unknown")
    if table.empty:
        raise SignalError(f"{src}: no complete engine cycle (720 deg) in the recording; record at least one")
    return CrankAngle(
        method=method,
        knot_time_s=ca.knot_time_s,
        knot_deg=ca.knot_deg,
        speed_time_s=ca.speed_time_s,
        speed_knots_rad_s=ca.speed_knots_rad_s,
        accel_knots_rad_s2=ca.accel_knots_rad_s2,
        span=ca.span,
        tdc_offset_deg=tdc_offset,
        tdc_uncertainty_deg=unc if source != "unknown" else None,
        tdc_source=source,
        firing_known=firing_known,
        cycles=table,
        warnings=tuple(msgs),
        encoder=dec,
        tdc=tdc_est,
    )
