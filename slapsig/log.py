"""The ``slapsig`` logger, warnings collected for reports, and processing notes.

- :data:`logger` is ``logging.getLogger("slapsig")``; it is silent until the
  application configures logging (the command line's ``--verbose`` sends
  INFO and above to stderr, :func:`set_log_level` does the same from Python).
- :func:`collect_warnings` records the warnings issued inside its block
  (every :class:`~slapsig.errors.SlapsigWarning`, and any other warning,
  e.g. numpy's "overflow encountered", which is named by its class) so that
  a command can list them in ``summary.json`` and its report as well as
  print them.
- :func:`processing_note` spells one processing step as ObsPy's
  ``stats.processing`` does, ``"slapsig 0.1.0: bandpass(low_hz=450, ...)"``:
  the history a summary and a report carry.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from slapsig.errors import SlapsigWarning

__all__ = ["logger", "set_log_level", "WarningRecord", "collect_warnings", "processing_note"]

logger = logging.getLogger("slapsig")
logger.addHandler(logging.NullHandler())
_HANDLER: logging.Handler | None = None


def set_log_level(level: int | str | None) -> None:
    """Log ``level`` and above (``"INFO"``, ``logging.DEBUG``...) to stderr as
    ``slapsig: message``; None removes that handler again."""
    global _HANDLER
    if _HANDLER is not None:
        logger.removeHandler(_HANDLER)
        _HANDLER = None
    if level is None:
        logger.setLevel(logging.NOTSET)
        return
    _HANDLER = logging.StreamHandler(sys.stderr)
    _HANDLER.setFormatter(logging.Formatter("slapsig: %(message)s"))
    logger.addHandler(_HANDLER)
    logger.setLevel(level)


@dataclass(frozen=True)
class WarningRecord:
    """One collected warning: its class name and its one-line message."""

    category: str
    message: str

    def __str__(self) -> str:
        """The message; a warning that is not slapsig's own is prefixed with its class."""
        return self.message if self.category in _OUR_NAMES else f"{self.category}: {self.message}"

    def to_dict(self) -> dict[str, str]:
        return {"category": self.category, "message": self.message}


def _our_names() -> frozenset[str]:
    import slapsig.errors as e

    return frozenset(n for n in dir(e) if isinstance(getattr(e, n), type) and issubclass(getattr(e, n), SlapsigWarning))


_OUR_NAMES = _our_names()


@contextlib.contextmanager
def collect_warnings(*, reissue: bool = False) -> Iterator[list[WarningRecord]]:
    """Record every warning issued in the block (each once, in order).

    With ``reissue`` the warnings are issued again after the block, so that a
    caller's own filters (``pytest.warns``, printing) see them too; without it
    (default) they are only recorded: a command prints them from its summary.
    """
    records: list[WarningRecord] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield records
        finally:
            seen: set[tuple[str, str]] = set()
            for w in caught:
                key = (w.category.__name__, " ".join(str(w.message).split()))
                if key not in seen:
                    seen.add(key)
                    records.append(WarningRecord(*key))
    if reissue:
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)


def processing_note(step: str, **params: Any) -> str:
    """One entry of a processing history: ``"slapsig X.Y: step(k=v, ...)"``."""
    from slapsig._version import __version__

    args = ", ".join(f"{k}={v!r}" for k, v in params.items())
    return f"slapsig {__version__}: {step}({args})"
