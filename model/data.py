"""Locate the bundled data (``datasets/``) after any kind of install, and
read the TOML files that data (and users' own) come in.

A wheel carries the folder as ``model/_datasets`` (hatchling force-include);
a source checkout or an editable install finds it beside the packages.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from model.errors import SlapsigError

__all__ = ["datasets_root", "path", "read_toml", "MAX_TOML_DEPTH"]

#: Deepest nesting of tables and arrays a settings file may have (channel maps
#: and engine specs need 4); deeper is garbled or hostile, and would exhaust
#: the recursion of the parser and of what reads the content.
MAX_TOML_DEPTH = 32

_HERE = Path(__file__).resolve().parent


def datasets_root() -> Path:
    """Return the folder holding the bundled data."""
    for candidate in (_HERE / "_datasets", _HERE.parent / "datasets"):
        if candidate.is_dir():
            return candidate
    raise SlapsigError(
        f"bundled datasets not found beside {_HERE}: reinstall slapsig (pip install .) so that the wheel carries them"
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


def read_toml(file: Path, error: type[Exception], what: str) -> dict[str, Any]:
    """The content of the TOML file ``file``.

    Raises
    ------
    error
        One line starting with ``what`` (e.g. ``"channel map run.toml"``)
        when the file cannot be read, is not UTF-8 text or not TOML.
    """
    try:
        text = Path(file).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} is not UTF-8 text ({exc}); save it as UTF-8 TOML") from None
    except OSError as exc:
        raise error(f"{what}: cannot be read ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what}: TOML syntax error: {exc}; see https://toml.io") from None
    except RecursionError:
        raise error(f"{what}: tables or arrays nested too deeply to read (more than {MAX_TOML_DEPTH} levels)") from None
    depth = _depth(data)
    if depth > MAX_TOML_DEPTH:
        raise error(f"{what}: tables or arrays nested {depth} deep; at most {MAX_TOML_DEPTH} levels are read")
    return data


def _depth(obj: Any) -> int:
    """Nesting depth of dicts and lists (iterative: the depth may be what is wrong)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(obj, 0)]
    while stack:
        o, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_TOML_DEPTH:
            return deepest
        if isinstance(o, dict):
            stack.extend((v, d + 1) for v in o.values())
        elif isinstance(o, list):
            stack.extend((v, d + 1) for v in o)
    return deepest
