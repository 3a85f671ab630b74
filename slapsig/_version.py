"""The one version string of slapsig (the installed distribution's)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("slapsig")
except PackageNotFoundError:  # pragma: no cover - a source tree without metadata
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
