"""The exception hierarchy of slapsig: one root, specific subclasses.

Every error raised on purpose derives from :class:`SlapsigError`; the
command line prints it as one ``error: ...`` line and exits 2
(:class:`ModelError`, a failed model convergence, exits 3).
"""

from __future__ import annotations

from model.errors import ModelError, ModelInputError, SlapsigError, SpecError

__all__ = [
    "SlapsigError",
    "SpecError",
    "ModelError",
    "ModelInputError",
    "FileFormatError",
    "MissingDependencyError",
    "ChannelMapError",
    "ChannelError",
    "SignalError",
    "EncoderError",
    "FitError",
]


class FileFormatError(SlapsigError, ValueError):
    """A file is missing, of an unknown type, empty, truncated or garbled."""


class MissingDependencyError(SlapsigError, ImportError):
    """An optional dependency is not installed; the message names the extra
    (``pip install 'slapsig[mdf]'``)."""


class ChannelMapError(SlapsigError, ValueError):
    """A channel map (TOML) is invalid, or roles/sides could not be guessed
    unambiguously without one."""


class ChannelError(SlapsigError, ValueError):
    """A channel is absent, has the wrong role, or holds unusable data
    (NaN/inf samples, too short, wrong rate)."""


class SignalError(SlapsigError, ValueError):
    """A signal cannot be processed as asked: a sample rate that cannot carry
    the band, a recording shorter than one cycle, an empty selection."""


class EncoderError(SignalError):
    """An encoder pulse train cannot be decoded (too many missing or extra
    pulses, no reference mark)."""


class FitError(SlapsigError, ValueError):
    """A fit (mobility, FRF) is impossible with the data given."""
