"""Locate the bundled data (``datasets/``) after any kind of install.

A wheel carries the folder as ``model/_datasets`` (hatchling force-include);
a source checkout or an editable install finds it beside the packages.
"""

from __future__ import annotations

from pathlib import Path

from model.errors import SlapsigError

__all__ = ["datasets_root", "path"]

_HERE = Path(__file__).resolve().parent


def datasets_root() -> Path:
    """Return the folder holding the bundled data."""
    for candidate in (_HERE / "_datasets", _HERE.parent / "datasets"):
        if candidate.is_dir():
            return candidate
    raise SlapsigError(
        f"bundled datasets not found beside {_HERE}: reinstall slapsig "
        "(pip install .) so that the wheel carries them"
    )


def path(name: str = "") -> Path:
    """Return the path of a bundled dataset, e.g. ``path("demo")`` or
    ``path("engines/honda-crf450r.toml")``.

    Raises
    ------
    SlapsigError
        If nothing of that name is bundled; the message lists what is.
    """
    root = datasets_root()
    p = root / name
    if not p.exists():
        have = sorted(q.name for q in root.iterdir() if not q.name.startswith((".", "_")))
        raise SlapsigError(f"no bundled dataset {name!r} in {root}; available: {', '.join(have)}")
    return p
