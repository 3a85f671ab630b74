"""Validation of the bundled model against recordings, and event matching.

- :func:`validate` (also ``slapsig.validate(...)``: this package is
  callable) runs the whole comparison and returns a
  :class:`ValidationResult` (:mod:`~slapsig.validate.validation`);
- :func:`match_events` matches two event tables one-to-one by crank angle,
  with :func:`class_recall` and :func:`chance_coverage`
  (:mod:`~slapsig.validate.match`, shared with ``slapsig score``);
- :func:`read_events` reads reference events (:mod:`~slapsig.validate.reference`).

The steps: the model's input from the recording (``model_input``), its
prediction (``prediction``), the structural response (``structure``),
signals (``signals``) and sound (``sound``), the verdict (``verdict``),
summary and tables (``summary``).
"""

from __future__ import annotations

import sys
import types
from typing import Any

from slapsig.validate.match import (
    DEFAULT_TOLERANCE_DEG,
    MatchResult,
    MatchSettings,
    chance_coverage,
    class_recall,
    match_events,
)
from slapsig.validate.reference import read_events
from slapsig.validate.validation import ValidateSettings, ValidationResult, validate, write_validation

__all__ = [
    "validate",
    "ValidateSettings",
    "ValidationResult",
    "write_validation",
    "DEFAULT_TOLERANCE_DEG",
    "MatchResult",
    "MatchSettings",
    "match_events",
    "class_recall",
    "chance_coverage",
    "read_events",
]


class _CallablePackage(types.ModuleType):
    """``slapsig.validate`` is this package once imported (Python binds a
    subpackage to its parent's attribute of the same name), so the package
    itself calls :func:`validate`: ``slapsig.validate(path)`` works either way."""

    def __call__(self, *args: Any, **kwargs: Any) -> ValidationResult:
        return validate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
