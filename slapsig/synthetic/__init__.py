"""Synthetic test-cell recordings of a running single-cylinder engine, with
ground truth, for measuring event detection (issue 9).

Made independently of the detector (slapsig.events), and as hard as the
physics: block modes of 1-6 % damping that ring for 5-15 ms, past the next
event; 4-12 events per cycle at fixed crank angles with jitter and
amplitude variation, gaps down to 1 ms; the other side's accelerometer later
and weaker; microphones after the acoustic delay; valve events at the
engine's valve timing; combustion, tones, knock, mains and broadband noise
set from a requested in-band SNR; a fluctuating speed read through an
encoder; channels stored in volts.

>>> from slapsig.synthetic import EngineSignalSpec, generate, write_case
>>> rec = generate(EngineSignalSpec(rpm=3000, duration_s=0.5, snr_db=12, seed=1))   # doctest: +SKIP
>>> write_case(rec, "case_dir")           # recording.tdms, channels.toml, truth.json  # doctest: +SKIP

Public names: :class:`EngineSignalSpec` (every knob), :func:`generate` ->
:class:`SyntheticRecording` (volts, SI signals, their components, the true
crank angle, the events table in the events schema, the modes of every
event, truth.json's content), :func:`write_case`, :func:`channel_map_text`,
:func:`case_matrix`.
"""

from __future__ import annotations

from slapsig.synthetic.files import CASE_FILES, channel_map_text, write_case
from slapsig.synthetic.generate import CHANNELS, SyntheticRecording, generate
from slapsig.synthetic.matrix import case_matrix
from slapsig.synthetic.spec import VALVE_EVENTS, EngineSignalSpec

__all__ = [
    "EngineSignalSpec",
    "VALVE_EVENTS",
    "SyntheticRecording",
    "CHANNELS",
    "generate",
    "write_case",
    "channel_map_text",
    "CASE_FILES",
    "case_matrix",
]
