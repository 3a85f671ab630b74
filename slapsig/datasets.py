"""Bundled data: engine specs, reference tables and the demo recording.

>>> from slapsig import datasets
>>> datasets.path("demo")            # doctest: +SKIP
"""

from __future__ import annotations

from model.data import datasets_root, path

__all__ = ["datasets_root", "path", "recording_or_demo"]


def recording_or_demo(file: str | None, channels: str | None = None) -> tuple[str, str | None]:
    """The recording and channel map a command reads: ``file`` and
    ``channels`` as given, or, without a file, the bundled SYNTHETIC demo
    recording with its channel map (unless ``channels`` names another)."""
    if file is not None:
        return file, channels
    demo = path("demo")
    return str(demo / "demo.tdms"), channels if channels is not None else str(demo / "demo_channels.toml")
