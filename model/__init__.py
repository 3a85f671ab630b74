"""model: the bundled tribodynamic model of piston secondary motion and slap.

Usable on its own: an engine spec and an operating point (with an optional
cylinder-pressure trace) in, predictions out.  It never imports ``slapsig``.
"""

from model.errors import ModelError, ModelInputError, SlapsigError, SpecError

__all__ = ["ModelError", "ModelInputError", "SlapsigError", "SpecError"]
