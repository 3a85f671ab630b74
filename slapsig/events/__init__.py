"""Slap-event detection on block accelerometers and microphones, one module
per layer:

- :mod:`~slapsig.events.cf`: characteristic functions (tones removed,
  band-passed record, AR prediction error, energy and its rise);
- :mod:`~slapsig.events.trigger`: triggers without a class (free picks,
  hysteresis);
- :mod:`~slapsig.events.onset`: AIC onsets and template alignment;
- :mod:`~slapsig.events.classes`: cycle-synchronous classes, their per-cycle
  fits, and the repeatability clusters;
- :mod:`~slapsig.events.attribution`: TS/ATS side, microphones' acoustic
  delay, coincidence across channels;
- :mod:`~slapsig.events.labels`: valve labels;
- :mod:`~slapsig.events.features`: peak frequency (CWT) and duration;
- :mod:`~slapsig.events.detection`: the :func:`detect` orchestrator and
  :class:`DetectSettings`;
- :mod:`~slapsig.events.schema`: the events table shared with predicted and
  reference events.
"""

from __future__ import annotations

from slapsig.events.classes import CLUSTER_COLUMNS, repeatability
from slapsig.events.detection import (
    DETECTION_COLUMNS,
    EVENT_COLUMNS,
    ChannelSummary,
    DetectSettings,
    EventsResult,
    detect,
)
from slapsig.events.labels import valve_labels

__all__ = [
    "EVENT_COLUMNS",
    "DETECTION_COLUMNS",
    "CLUSTER_COLUMNS",
    "DetectSettings",
    "ChannelSummary",
    "EventsResult",
    "detect",
    "valve_labels",
    "repeatability",
]
