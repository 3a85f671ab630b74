"""Validation: matching event tables one-to-one by crank angle and their
metrics (:mod:`~slapsig.validate.match`), and reading reference events
(:mod:`~slapsig.validate.reference`)."""

from __future__ import annotations

from slapsig.validate.match import DEFAULT_TOLERANCE_DEG, MatchResult, MatchSettings, match_events
from slapsig.validate.reference import read_events

__all__ = ["DEFAULT_TOLERANCE_DEG", "MatchResult", "MatchSettings", "match_events", "read_events"]
