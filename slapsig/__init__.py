"""slapsig: piston-slap signal analysis for engine test cells.

Read a recording, turn time into crank angle, band-pass and wavelet-analyse
the block accelerometers and microphones, detect slap events, and compare
them with the bundled tribodynamic model (``model``).

>>> import slapsig
>>> rec = slapsig.read(slapsig.datasets.path("demo") / "demo.tdms")   # doctest: +SKIP
>>> result = slapsig.validate()          # the bundled SYNTHETIC demo   # doctest: +SKIP
>>> result.verdict.headline               # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

from slapsig import datasets
from slapsig._version import __version__
from slapsig.errors import SlapsigError
from slapsig.io.recording import Channel, ChannelInfo, Recording

__all__ = ["read", "validate", "Recording", "Channel", "ChannelInfo", "SlapsigError", "datasets", "__version__"]


# Heavier entry points load on first use so that ``import slapsig`` stays fast.
# ``validate`` is the subpackage slapsig.validate, which is callable: importing
# it binds it to this attribute anyway, so ``slapsig.validate(...)`` is the same
# object whether it was reached here or by ``import slapsig.validate``.
_LAZY = {"read": ("slapsig.io", "read"), "validate": ("slapsig.validate", None)}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        mod, attr = _LAZY[name]
        module = importlib.import_module(mod)
        return module if attr is None else getattr(module, attr)
    raise AttributeError(f"module 'slapsig' has no attribute {name!r}")
