"""Progress bars for long work, on stderr, that can be turned off.

Off when ``SLAPSIG_PROGRESS=0`` is set, when :func:`set_enabled` turned them
off (the CLI's ``--no-progress``), or when stderr is not a terminal and
``SLAPSIG_PROGRESS=1`` does not force them on.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Generator, Iterable
from typing import Any, TypeVar

__all__ = ["progress", "StepBar", "set_enabled", "enabled"]

T = TypeVar("T")
_enabled: bool | None = None


def set_enabled(flag: bool | None) -> None:
    """Turn progress bars on (True), off (False) or back to automatic (None)."""
    global _enabled
    _enabled = flag


def enabled() -> bool:
    if _enabled is not None:
        return _enabled
    env = os.environ.get("SLAPSIG_PROGRESS")
    if env is not None:
        return env not in ("0", "false", "no", "off", "")
    return sys.stderr.isatty()


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "", **kw: Any) -> Generator[T, None, None]:
    """Wrap ``iterable`` in a tqdm bar when progress bars are enabled."""
    if not enabled():
        yield from iterable
        return
    from tqdm.auto import tqdm

    yield from tqdm(iterable, total=total, desc=desc, leave=False, file=sys.stderr, **kw)


class StepBar:
    """A progress bar (:func:`progress`, so off where
    progress bars are off) of ``total`` steps, advanced by calling it once per
    step done; :meth:`close` ends it."""

    def __init__(self, total: int, desc: str) -> None:
        self._steps = progress(range(int(total)), total=int(total), desc=desc, unit="step")
        next(self._steps, None)  # the bar shows 0 done; each call moves it on by one

    def __call__(self) -> None:
        next(self._steps, None)

    def close(self) -> None:
        self._steps.close()
