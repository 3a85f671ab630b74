"""Every knob of a synthetic engine recording: :class:`EngineSignalSpec`.

Mechanical sources (slaps, valve events, tones, combustion, knock) are given
in SI units of the block surface (m/s^2) or of the cylinder (bar); the
broadband sensor noise follows from the requested in-band SNR, so that the
ratio of events to tones, combustion and knock stays what the spec says
whatever the SNR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from slapsig.errors import SignalError

__all__ = ["EngineSignalSpec", "VALVE_EVENTS"]

#: Valve events the generator knows, in the engine spec's naming.
VALVE_EVENTS = ("EVO", "IVO", "EVC", "IVC")

_SIDES = ("TS", "ATS")


def _range(name: str, v: tuple[float, float], lo: float, hi: float) -> None:
    if not (isinstance(v, tuple) and len(v) == 2 and all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)):
        raise SignalError(f"EngineSignalSpec.{name} = {v!r}: expected a (low, high) pair of numbers")
    if not (lo <= v[0] <= v[1] <= hi):
        raise SignalError(f"EngineSignalSpec.{name} = {v!r}: expected {lo:g} <= low <= high <= {hi:g}")


def _between(name: str, v: float, lo: float, hi: float, *, open_low: bool = False) -> None:
    ok = isinstance(v, (int, float)) and math.isfinite(v) and (lo < v if open_low else lo <= v) and v <= hi
    if not ok:
        lo_s = f"{lo:g} <" if open_low else f"{lo:g} <="
        raise SignalError(f"EngineSignalSpec.{name} = {v!r}: expected a number with {lo_s} {name} <= {hi:g}")


@dataclass(frozen=True)
class EngineSignalSpec:
    """Parameters of :func:`slapsig.synthetic.generate` (all SI unless named otherwise).

    Record
    ------
    fs : float
        Sample rate, Hz.
    duration_s : float
        Length of the record, s.
    seed : int
        Seed of the ``numpy.random.Generator`` behind every random choice.
    engine : str
        Bundled engine name or engine TOML: valve timing, geometry (for the
        cylinder pressure), microphone distance, air density.
    start_deg : float or None
        Crank angle of the first sample in [0, 720); None draws one.

    Speed (the crank angle integrates ``dtheta/dt = omega(theta)``)
    -----------------------------------------------------------
    rpm : float
        Mean speed.
    speed_fluctuation : float
        Relative amplitude of the once-per-revolution speed fluctuation.
    firing_fluctuation : float
        Relative amplitude of the once-per-cycle (half-order) fluctuation of
        the power stroke; positive speeds up after firing TDC.
    cycle_variation : float
        Relative standard deviation of the mean speed from cycle to cycle.
    fluctuation_variation : float
        Relative standard deviation of the fluctuation amplitudes per cycle.

    Slap events
    -----------
    n_slaps : int
        Slap events per cycle when ``slap_angles_deg`` is None (drawn).
    slap_angles_deg, slap_sides : tuple or None
        Fixed slap angles (deg in the cycle) and their sides; None draws them.
    min_gap_s : float
        The closest two successive events of a cycle (slaps and valve
        events) at the mean speed; drawn angles put one pair this close and
        no pair closer (before jitter).
    slap_amplitude : float
        Median peak of a slap's burst on its own side, m/s^2.
    class_spread_db : float
        The slap classes' levels spread uniformly over this many dB around
        ``slap_amplitude`` (as do the valve events' around theirs).
    amplitude_variation : float
        Cycle-to-cycle amplitude variation, uniform within +-this fraction.
    shape_variation : float
        Relative standard deviation of each mode's share from cycle to cycle.
    angle_jitter_deg : float
        Standard deviation of a slap's angle from cycle to cycle.
    rise_time_s : (float, float)
        Range of the impact duration (half-sine force) per event class; the
        burst's envelope rises over about this time.
    cross_delay_s, cross_ratio : float
        The other side's accelerometer sees a slap this much later and with
        its modal amplitudes times this ratio.

    Block modes
    -----------
    n_block_modes : int
        Modes of the block in ``mode_band_hz``, shared by all slaps.
    mode_band_hz : (float, float)
        Band of the block modes' natural frequencies, Hz.
    damping : (float, float)
        Range of the modal damping ratios.
    modes_per_event : (int, int)
        Each event class excites this many (low, high) of the modes.

    Valve events (at the engine spec's valve timing)
    ------------------------------------------------
    valves : tuple of str
        Which of EVO, IVO, EVC, IVC are present (``()`` for none).
    valve_amplitude : float
        Median peak of a valve closure's burst, m/s^2 (openings: 0.6 x).
    valve_jitter_deg : float
        Standard deviation of a valve event's angle.
    n_valve_modes : int
        Modes of the valve train/head in ``valve_band_hz``.
    valve_band_hz : (float, float)
        Their band, Hz.

    Background
    ----------
    snr_db : float
        In-band SNR of the median event: its own in-band peak over the
        in-band RMS of the broadband noise (band ``band_hz``; see
        :mod:`slapsig.synthetic.bursts`).
    band_hz : (float, float)
        The band of the SNR, Hz (slapsig's default band-pass).
    tones : tuple of (Hz, m/s^2)
        Stationary tones on the block (amplitude on TS; ATS 0.6-1.2 x).
    mains_hz, mains_v : float
        Mains frequency and the pickup of its fundamental on every analog
        channel, V (odd harmonics to the 9th at 1/k, even ones at 0.2/k).
    combustion_peak : float
        Peak of the block's low-frequency response to the gas force, m/s^2.
    combustion_modes : tuple of (Hz, zeta)
        The low block modes that response comes through.
    combustion_noise : float
        RMS of the in-band combustion noise at the steepest pressure rise,
        m/s^2 (white noise shaped by the pressure-rise rate, through the block modes).
    knock_fraction : float
        Fraction of the cycles with knock (0 for none).
    knock_hz, knock_damping : float
        Frequency (Hz) and damping ratio of the knock ringing.
    knock_amplitude : float
        Its peak on the block, m/s^2 (per knocking cycle 0.5-1.5 x).
    knock_bar : float
        Its peak on the cylinder pressure, bar.

    Cylinder pressure
    -----------------
    peak_pressure_bar : float or None
        Peak of the synthetic trace; None takes the engine spec's.
    cov_imep : float
        Cycle-to-cycle variation of the heat released.
    pressure_noise_bar : float
        RMS noise of the pressure channel, bar.

    Microphones
    -----------
    mic_distance_m : float or None
        Distance from the block side; None takes the engine spec's.
    sound_speed : float
        Speed of sound, m/s.
    radiating_area_m2 : float
        Area of each block side radiating as a monopole.
    mic_far_gain : float
        How much of the far block side a microphone hears (shadowed), relative.
    mic_height_m : float
        Height of microphone and source above a reflecting floor.
    floor_reflection : float
        Pressure reflection coefficient of the floor (0 for none).
    mic_highpass_hz : float
        Corner of the radiation high-pass (2nd order): a block side radiates
        poorly below it.
    mic_noise_db : float
        In-band microphone noise over the radiated equivalent of the
        accelerometer noise, dB (positive: the microphones are noisier).

    Encoder
    -------
    ppr : int
        Tooth positions per revolution, missing ones included.
    missing_teeth : int
        0 for an encoder with an index channel, e.g. 2 for a 60-2 wheel (no index).
    tdc_offset_deg : float
        Crank angle of the reference mark (index edge, or first tooth after
        the gap) after firing TDC, in [0, 360).
    write_tdc_offset : bool
        Put ``tdc_offset_deg`` in the channel map (False: slapsig estimates it).
    tooth_error_deg : float
        RMS of the fixed tooth-position errors of the wheel.
    encoder_noise_v : float
        RMS noise on the encoder and index channels, V.

    Transducers (stored volts = sensitivity x SI quantity + mains)
    --------------------------------------------------------------
    acc_sensitivity_mv : (float, float)
        TS, ATS accelerometers, mV/(m/s^2).
    mic_sensitivity_mv : (float, float)
        TS, ATS microphones, mV/Pa.
    pressure_sensitivity_mv : float
        Cylinder pressure, mV/bar.
    """

    # record
    fs: float = 51200.0
    duration_s: float = 1.0
    seed: int = 0
    engine: str = "honda-crf450r"
    start_deg: float | None = None
    # speed
    rpm: float = 3000.0
    speed_fluctuation: float = 0.01
    firing_fluctuation: float = 0.005
    cycle_variation: float = 0.003
    fluctuation_variation: float = 0.1
    # slaps
    n_slaps: int = 6
    slap_angles_deg: tuple[float, ...] | None = None
    slap_sides: tuple[str, ...] | None = None
    min_gap_s: float = 1.5e-3
    slap_amplitude: float = 10.0
    class_spread_db: float = 12.0
    amplitude_variation: float = 0.3
    shape_variation: float = 0.1
    angle_jitter_deg: float = 0.5
    rise_time_s: tuple[float, float] = (1.0e-4, 2.0e-4)
    cross_delay_s: float = 0.15e-3
    cross_ratio: float = 0.35
    # block modes
    n_block_modes: int = 5
    mode_band_hz: tuple[float, float] = (800.0, 3200.0)
    damping: tuple[float, float] = (0.01, 0.06)
    modes_per_event: tuple[int, int] = (1, 4)
    # valves
    valves: tuple[str, ...] = VALVE_EVENTS
    valve_amplitude: float = 7.0
    valve_jitter_deg: float = 0.3
    n_valve_modes: int = 3
    valve_band_hz: tuple[float, float] = (1500.0, 3200.0)
    # background
    snr_db: float = 15.0
    band_hz: tuple[float, float] = (450.0, 3500.0)
    tones: tuple[tuple[float, float], ...] = ((1400.0, 2.0),)
    mains_hz: float = 50.0
    mains_v: float = 2.0e-3
    combustion_peak: float = 20.0
    combustion_modes: tuple[tuple[float, float], ...] = ((320.0, 0.08), (610.0, 0.1))
    combustion_noise: float = 0.5
    knock_fraction: float = 0.0
    knock_hz: float = 6800.0
    knock_damping: float = 0.015
    knock_amplitude: float = 40.0
    knock_bar: float = 2.0
    # pressure
    peak_pressure_bar: float | None = None
    cov_imep: float = 0.03
    pressure_noise_bar: float = 0.02
    # microphones
    mic_distance_m: float | None = None
    sound_speed: float = 343.0
    radiating_area_m2: float = 0.2
    mic_far_gain: float = 0.3
    mic_height_m: float = 0.5
    floor_reflection: float = 0.5
    mic_highpass_hz: float = 300.0
    mic_noise_db: float = 3.0
    # encoder
    ppr: int = 60
    missing_teeth: int = 0
    tdc_offset_deg: float = 52.0
    write_tdc_offset: bool = True
    tooth_error_deg: float = 0.02
    encoder_noise_v: float = 0.02
    # transducers
    acc_sensitivity_mv: tuple[float, float] = (10.2, 9.95)
    mic_sensitivity_mv: tuple[float, float] = (50.0, 48.6)
    pressure_sensitivity_mv: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):  # lists from TOML/JSON become tuples, so that the spec stays hashable
            v = getattr(self, f.name)
            if isinstance(v, list):
                object.__setattr__(self, f.name, tuple(tuple(x) if isinstance(x, list) else x for x in v))
        self._check_record()
        self._check_events()
        self._check_background()
        self._check_encoder()

    def _check_record(self) -> None:
        _between("fs", self.fs, 8000.0, 1e6)
        _between("duration_s", self.duration_s, 0.0, 3600.0, open_low=True)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise SignalError(f"EngineSignalSpec.seed = {self.seed!r}: expected a whole number >= 0")
        if self.start_deg is not None:
            _between("start_deg", self.start_deg, 0.0, 720.0)
            if self.start_deg == 720.0:
                raise SignalError("EngineSignalSpec.start_deg = 720: expected an angle in [0, 720)")
        _between("rpm", self.rpm, 100.0, 20000.0)
        _between("speed_fluctuation", self.speed_fluctuation, 0.0, 0.2)
        _between("firing_fluctuation", self.firing_fluctuation, -0.2, 0.2)
        _between("cycle_variation", self.cycle_variation, 0.0, 0.05)
        _between("fluctuation_variation", self.fluctuation_variation, 0.0, 1.0)
        if abs(self.speed_fluctuation) + abs(self.firing_fluctuation) + 4 * self.cycle_variation >= 0.5:
            raise SignalError(
                "EngineSignalSpec: speed_fluctuation + firing_fluctuation + 4 cycle_variation must stay below 0.5 "
                "(the engine would nearly stop)"
            )

    def _check_events(self) -> None:
        nyq = self.fs / 2.0
        if not isinstance(self.n_slaps, int) or not 0 <= self.n_slaps <= 24:
            raise SignalError(f"EngineSignalSpec.n_slaps = {self.n_slaps!r}: expected a whole number 0-24")
        if self.slap_angles_deg is not None:
            if not all(isinstance(a, (int, float)) and 0.0 <= a < 720.0 for a in self.slap_angles_deg):
                raise SignalError(
                    f"EngineSignalSpec.slap_angles_deg = {self.slap_angles_deg!r}: expected angles in [0, 720)"
                )
            sides = self.slap_sides
            if sides is None or len(sides) != len(self.slap_angles_deg) or any(s not in _SIDES for s in sides):
                raise SignalError(
                    f"EngineSignalSpec.slap_sides = {sides!r}: give one side (TS or ATS) per slap angle "
                    f"({len(self.slap_angles_deg)} angles)"
                )
        elif self.slap_sides is not None:
            raise SignalError("EngineSignalSpec.slap_sides given without slap_angles_deg; give both or neither")
        _between("min_gap_s", self.min_gap_s, 0.0, 0.1, open_low=True)
        _between("slap_amplitude", self.slap_amplitude, 0.0, 1e5, open_low=True)
        _between("class_spread_db", self.class_spread_db, 0.0, 40.0)
        _between("amplitude_variation", self.amplitude_variation, 0.0, 0.9)
        _between("shape_variation", self.shape_variation, 0.0, 1.0)
        _between("angle_jitter_deg", self.angle_jitter_deg, 0.0, 10.0)
        _range("rise_time_s", self.rise_time_s, 1.0 / self.fs, 2e-3)
        _between("cross_delay_s", self.cross_delay_s, 0.0, 5e-3)
        _between("cross_ratio", self.cross_ratio, 0.0, 1.0)
        if not isinstance(self.n_block_modes, int) or not 1 <= self.n_block_modes <= 16:
            raise SignalError(f"EngineSignalSpec.n_block_modes = {self.n_block_modes!r}: expected 1-16")
        _range("mode_band_hz", self.mode_band_hz, 1.0, 0.45 * self.fs)
        _range("damping", self.damping, 1e-4, 0.5)
        lo, hi = self.modes_per_event
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi <= self.n_block_modes):
            raise SignalError(
                f"EngineSignalSpec.modes_per_event = {self.modes_per_event!r}: expected whole numbers "
                f"1 <= low <= high <= n_block_modes ({self.n_block_modes})"
            )
        bad = [v for v in self.valves if v not in VALVE_EVENTS]
        if bad or len(set(self.valves)) != len(self.valves):
            raise SignalError(
                f"EngineSignalSpec.valves = {self.valves!r}: expected distinct names among {', '.join(VALVE_EVENTS)}"
            )
        _between("valve_amplitude", self.valve_amplitude, 0.0, 1e5, open_low=True)
        _between("valve_jitter_deg", self.valve_jitter_deg, 0.0, 10.0)
        if not isinstance(self.n_valve_modes, int) or not 1 <= self.n_valve_modes <= 16:
            raise SignalError(f"EngineSignalSpec.n_valve_modes = {self.n_valve_modes!r}: expected 1-16")
        _range("valve_band_hz", self.valve_band_hz, 1.0, 0.45 * self.fs)
        if self.mode_band_hz[1] >= nyq or self.valve_band_hz[1] >= nyq:
            raise SignalError(f"EngineSignalSpec: mode bands must lie below Nyquist ({nyq:g} Hz)")

    def _check_background(self) -> None:
        _between("snr_db", self.snr_db, -20.0, 80.0)
        _range("band_hz", self.band_hz, 1.0, self.fs / 2.0)
        for f, a in self.tones:
            if not (0.0 < f < self.fs / 2.0 and a >= 0.0):
                raise SignalError(
                    f"EngineSignalSpec.tones: ({f!r}, {a!r}); expected (Hz below Nyquist, amplitude >= 0 m/s^2)"
                )
        _between("mains_hz", self.mains_hz, 1.0, 1000.0)
        _between("mains_v", self.mains_v, 0.0, 1.0)
        _between("combustion_peak", self.combustion_peak, 0.0, 1e5)
        for f, z in self.combustion_modes:
            if not (0.0 < f < self.fs / 4.0 and 0.0 < z < 1.0):
                raise SignalError(f"EngineSignalSpec.combustion_modes: ({f!r}, {z!r}); expected (Hz, 0 < zeta < 1)")
        _between("combustion_noise", self.combustion_noise, 0.0, 1e4)
        _between("knock_fraction", self.knock_fraction, 0.0, 1.0)
        _between("knock_hz", self.knock_hz, 100.0, 0.45 * self.fs)
        _between("knock_damping", self.knock_damping, 1e-4, 0.5)
        _between("knock_amplitude", self.knock_amplitude, 0.0, 1e5)
        _between("knock_bar", self.knock_bar, 0.0, 100.0)
        if self.peak_pressure_bar is not None:
            _between("peak_pressure_bar", self.peak_pressure_bar, 5.0, 400.0)
        _between("cov_imep", self.cov_imep, 0.0, 0.5)
        _between("pressure_noise_bar", self.pressure_noise_bar, 0.0, 10.0)
        if self.mic_distance_m is not None:
            _between("mic_distance_m", self.mic_distance_m, 0.01, 50.0)
        _between("sound_speed", self.sound_speed, 100.0, 2000.0)
        _between("radiating_area_m2", self.radiating_area_m2, 0.0, 10.0, open_low=True)
        _between("mic_far_gain", self.mic_far_gain, 0.0, 1.0)
        _between("mic_height_m", self.mic_height_m, 0.01, 10.0)
        _between("floor_reflection", self.floor_reflection, 0.0, 1.0)
        _between("mic_highpass_hz", self.mic_highpass_hz, 1.0, self.fs / 4.0)
        _between("mic_noise_db", self.mic_noise_db, -40.0, 60.0)

    def _check_encoder(self) -> None:
        if not isinstance(self.ppr, int) or self.ppr < 1:
            raise SignalError(f"EngineSignalSpec.ppr = {self.ppr!r}: expected a whole number >= 1")
        if not isinstance(self.missing_teeth, int) or not 0 <= self.missing_teeth < self.ppr // 2:
            raise SignalError(
                f"EngineSignalSpec.missing_teeth = {self.missing_teeth!r}: expected 0 <= missing_teeth < ppr/2"
            )
        fastest = self.rpm * (1.0 + abs(self.speed_fluctuation) + abs(self.firing_fluctuation) + 0.1) / 60.0
        if fastest * self.ppr > self.fs / 4.0:
            raise SignalError(
                f"EngineSignalSpec: {self.ppr} pulses/rev at up to {fastest * 60:.0f} rpm give "
                f"{fastest * self.ppr:.0f} pulses/s, more than fs/4 = {self.fs / 4:.0f}: the DAQ cannot resolve "
                "the edges; use fewer pulses per revolution or a higher fs"
            )
        _between("tdc_offset_deg", self.tdc_offset_deg, 0.0, 360.0)
        if self.tdc_offset_deg == 360.0:
            raise SignalError("EngineSignalSpec.tdc_offset_deg = 360: expected [0, 360)")
        _between("tooth_error_deg", self.tooth_error_deg, 0.0, 1.0)
        _between("encoder_noise_v", self.encoder_noise_v, 0.0, 1.0)
        for name in ("acc_sensitivity_mv", "mic_sensitivity_mv"):
            v = getattr(self, name)
            if not (len(v) == 2 and all(isinstance(x, (int, float)) and x > 0 for x in v)):
                raise SignalError(f"EngineSignalSpec.{name} = {v!r}: expected two positive sensitivities (TS, ATS)")
        _between("pressure_sensitivity_mv", self.pressure_sensitivity_mv, 0.0, 1e4, open_low=True)

    @property
    def has_index(self) -> bool:
        """Whether the recording has an index channel (an encoder without missing teeth)."""
        return self.missing_teeth == 0

    def as_dict(self) -> dict:
        """The spec as plain data (tuples as lists), for JSON."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = [list(x) if isinstance(x, tuple) else x for x in v] if isinstance(v, tuple) else v
        return out
