"""slapsig: piston-slap signal analysis for engine test cells.

Read a recording, turn time into crank angle, band-pass and wavelet-analyse
the block accelerometers and microphones, detect slap events, and compare
them with the bundled tribodynamic model (``model``).

>>> import slapsig
>>> rec = slapsig.read(slapsig.datasets.path("demo") / "demo.tdms")   # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

from slapsig import datasets
from slapsig._version import __version__
from slapsig.errors import SlapsigError
from slapsig.io.recording import Channel, ChannelInfo, Recording

__all__ = ["read", "Recording", "Channel", "ChannelInfo", "SlapsigError", "datasets", "__version__"]


# Heavier entry points load on first use so that ``import slapsig`` stays fast.
_LAZY = {"read": ("slapsig.io", "read")}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'slapsig' has no attribute {name!r}")
