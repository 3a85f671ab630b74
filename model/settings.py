"""Settings dataclasses: one way to declare, check and build them.

A settings class is a frozen dataclass whose fields are declared with
:func:`setting` (default, the accepted values in words, a check and an
optional conversion); its ``__post_init__`` calls :func:`check_fields`,
which refuses a bad value with one line naming the field, the value and
what is accepted.  :func:`from_mapping` builds one from a plain mapping
(the command line's ``--set KEY=VALUE``, ``simulate(settings={...})``),
refusing unknown keys with the list of accepted ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import field, fields
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from model.errors import ModelInputError

__all__ = ["is_number", "is_whole", "setting", "check_fields", "from_mapping", "accepted"]

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")


def is_number(v: Any) -> bool:
    """A finite real number (bools are not numbers here)."""
    return (
        isinstance(v, (int, float, np.integer, np.floating))
        and not isinstance(v, (bool, np.bool_))
        and math.isfinite(float(v))
    )


def is_whole(v: Any, low: float = -math.inf) -> bool:
    """A whole number (int or integral float) >= ``low``."""
    return is_number(v) and float(v).is_integer() and v >= low


def setting(default: Any, accepts: str, check: Callable[[Any], bool], convert: Callable[[Any], Any] | None = None):
    """A settings field: ``default``, ``accepts`` (the accepted values in
    words, for the error), ``check(value) -> bool`` and ``convert`` (applied
    to an accepted value, e.g. ``int``)."""
    return field(default=default, metadata={"accepts": accepts, "check": check, "convert": convert})


def check_fields(obj: Any, what: str) -> None:
    """Check (and convert) every field of a settings dataclass declared with
    :func:`setting`; the first bad one raises :class:`ModelInputError`."""
    for f in fields(obj):
        check = f.metadata.get("check")
        if check is None:
            continue
        value = getattr(obj, f.name)
        if not check(value):
            raise ModelInputError(f"{what} setting {f.name} = {value!r}: expected {f.metadata['accepts']}")
        convert = f.metadata.get("convert")
        if convert is not None:
            object.__setattr__(obj, f.name, convert(value))  # frozen: the one sanctioned write, in __post_init__


def accepted(cls: type) -> dict[str, str]:
    """Field name -> accepted values in words."""
    return {f.name: f.metadata.get("accepts", "") for f in fields(cls)}


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | None, what: str) -> T:
    """Build ``cls`` from a mapping of some of its fields; unknown keys are
    refused with the list of accepted ones."""
    mapping = dict(mapping or {})
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ModelInputError(f"unknown {what} setting(s) {', '.join(unknown)}; accepted: {', '.join(sorted(names))}")
    return cls(**mapping)
