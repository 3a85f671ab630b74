"""Slap-event detection on block accelerometers and microphones: the
detector's layers (:mod:`~slapsig.events.layers`) and the orchestrator with
its settings, attribution to TS/ATS, valve labels and repeatability clusters
(:mod:`~slapsig.events.detector`)."""

from __future__ import annotations

from slapsig.events.detector import (
    CLUSTER_COLUMNS,
    DETECTION_COLUMNS,
    EVENT_COLUMNS,
    ChannelDetections,
    DetectSettings,
    EventsResult,
    acoustic_delays,
    coincidence,
    detect,
    detect_array,
    detect_channel,
    onset_filter,
    peak_frequencies,
    repeatability,
    valve_labels,
)

__all__ = [
    "EVENT_COLUMNS",
    "DETECTION_COLUMNS",
    "CLUSTER_COLUMNS",
    "DetectSettings",
    "ChannelDetections",
    "EventsResult",
    "onset_filter",
    "peak_frequencies",
    "detect_array",
    "detect_channel",
    "coincidence",
    "acoustic_delays",
    "valve_labels",
    "repeatability",
    "detect",
]
