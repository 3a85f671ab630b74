"""Exceptions of the slapsig distribution.

The root, :class:`SlapsigError`, lives here because ``model`` is the lower
layer: ``slapsig`` imports ``model`` but ``model`` never imports ``slapsig``,
and one root must catch errors from both.  ``slapsig.errors`` re-exports
everything defined here.

Warnings have one root too, :class:`SlapsigWarning`.

The command line maps :class:`ModelError` to exit status 3 and every other
:class:`SlapsigError` to exit status 2.
"""

from __future__ import annotations

__all__ = ["SlapsigError", "SpecError", "ModelError", "ModelInputError", "SlapsigWarning", "ModelWarning"]


class SlapsigError(Exception):
    """Root of every error raised on purpose by ``slapsig`` and ``model``.

    Messages name the file, channel, key or value at fault, what was
    expected, and what to do about it, on one line.
    """


class SpecError(SlapsigError, ValueError):
    """An engine spec (TOML) or an operating point is invalid."""


class ModelInputError(SlapsigError, ValueError):
    """Inputs to the model (pressure trace, overrides, settings) are invalid."""


class ModelError(SlapsigError, RuntimeError):
    """The model failed to converge; the message says where (crank angle,
    time step, solver) and why.  CLI exit status 3."""


class SlapsigWarning(UserWarning):
    """Root of every warning issued on purpose by ``slapsig`` and ``model``:
    something was assumed, repaired or left out, and the result may be off.
    The command line prints each as one ``warning: ...`` line and records it
    in ``summary.json``; ``warnings.simplefilter("error", SlapsigWarning)``
    turns them into errors."""


class ModelWarning(SlapsigWarning):
    """The model ran, but a result is doubtful (not periodic yet, a setting
    outside its tested range)."""
