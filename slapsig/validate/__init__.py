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
the result with its summary and tables (``result``).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from slapsig.validate.match import (
        DEFAULT_TOLERANCE_DEG,
        MatchResult,
        MatchSettings,
        chance_coverage,
        class_recall,
        match_events,
    )
    from slapsig.validate.reference import read_events
    from slapsig.validate.result import ValidateSettings, ValidationResult
    from slapsig.validate.validation import validate, write_validation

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

# the names load on first use: the command line builds every command's parser
# at start-up, and `slapsig score` needs only the matcher
_WHERE = {
    **dict.fromkeys(("validate", "write_validation"), "validation"),
    **dict.fromkeys(("ValidateSettings", "ValidationResult"), "result"),
    **dict.fromkeys(
        ("DEFAULT_TOLERANCE_DEG", "MatchResult", "MatchSettings", "match_events", "class_recall", "chance_coverage"),
        "match",
    ),
    "read_events": "reference",
}


class _CallablePackage(types.ModuleType):
    """``slapsig.validate`` is this package once imported (Python binds a
    subpackage to its parent's attribute of the same name), so the package
    itself calls :func:`validate`: ``slapsig.validate(path)`` works either way."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from slapsig.validate.validation import validate

        return validate(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        if name in _WHERE:
            return getattr(importlib.import_module(f"slapsig.validate.{_WHERE[name]}"), name)
        raise AttributeError(f"module 'slapsig.validate' has no attribute {name!r}")


sys.modules[__name__].__class__ = _CallablePackage
