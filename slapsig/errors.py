"""The exception and warning hierarchies of slapsig: one root each,
specific subclasses.

Every error raised on purpose derives from :class:`SlapsigError`; the
command line prints it as one ``error: ...`` line and exits 2
(:class:`ModelError`, a failed model convergence, exits 3).  Every warning
issued on purpose derives from :class:`SlapsigWarning`; commands print each
as one ``warning: ...`` line and list them in ``summary.json``.
"""

from __future__ import annotations

from model.errors import ModelError, ModelInputError, ModelWarning, SlapsigError, SlapsigWarning, SpecError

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
    "SlapsigWarning",
    "ModelWarning",
    "DataWarning",
    "ChannelGuessWarning",
    "CrankAngleWarning",
    "DetectionWarning",
    "ValidationWarning",
    "MobilityFitWarning",
    "ImpactTestWarning",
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


# ------------------------------------------------------------------ warnings
class DataWarning(SlapsigWarning):
    """Something in a file or channel was skipped, patched or is suspect:
    a truncated file read as far as it goes, non-finite samples bridged, a
    channel left out, clipping, unpegged pressure."""


class ChannelGuessWarning(DataWarning):
    """A channel's role, side or unit was guessed from its name or unit
    string (no channel map said it); the message says what was guessed."""


class CrankAngleWarning(SlapsigWarning):
    """The crank angle rests on an assumption or a repair: encoder pulses
    repaired, firing TDC unknown or estimated with an assumed cranktrain, the
    speed taken from the pressure or a nominal value."""


class DetectionWarning(SlapsigWarning):
    """Event detection ran with less than it needs: no vibration channel, no
    firing TDC for valve labels, too few cycles for cycle statistics."""


class ValidationWarning(SlapsigWarning):
    """The comparison with the model is limited: no measured pressure, a
    structure response assumed, too few matched events."""


class MobilityFitWarning(SlapsigWarning):
    """A mobility fit is doubtful: poorly identified parameters, a misfit
    larger than the noise, damping below the frequency resolution."""


class ImpactTestWarning(SlapsigWarning):
    """A hammer hit was rejected (double hit, overload, too short), or the
    test gives too few usable hits."""
