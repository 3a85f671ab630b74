"""Units and SI conversion (re-exported from :mod:`model.units`, the one
implementation shared by ``slapsig`` and ``model``)."""

from model.units import (  # noqa: F401
    STANDARD_GRAVITY,
    Unit,
    UnitError,
    accepted_units,
    dimension_of,
    parse_unit,
    sensitivity_scale,
    to_si,
)

__all__ = [
    "STANDARD_GRAVITY",
    "Unit",
    "UnitError",
    "accepted_units",
    "dimension_of",
    "parse_unit",
    "sensitivity_scale",
    "to_si",
]
