"""Signal processing of block accelerometers and microphones: zero-phase
band-pass filters (:mod:`~slapsig.signal.filters`), spectral-line removal
(:mod:`~slapsig.signal.tones`), sound and vibration levels
(:mod:`~slapsig.signal.levels`) and the Morlet wavelet transform
(:mod:`~slapsig.signal.wavelets`)."""

from __future__ import annotations

from slapsig.signal.filters import bandpass, bandpass_channel, bandpass_recording, check_band, design_bandpass
from slapsig.signal.levels import level_db, reference_for, spl_history, spl_history_angle

__all__ = [
    "bandpass",
    "bandpass_channel",
    "bandpass_recording",
    "check_band",
    "design_bandpass",
    "level_db",
    "reference_for",
    "spl_history",
    "spl_history_angle",
]
