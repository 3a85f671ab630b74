"""Atomic output folders: a command writes into a temporary folder beside the
target and renames it into place only when everything succeeded, so a failed
run leaves no partial output (DESIGN.md, Command line)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from slapsig.errors import SlapsigError

__all__ = ["atomic_dir", "dump_json", "write_json", "to_jsonable", "write_float_table"]


@contextlib.contextmanager
def atomic_dir(out: str | os.PathLike[str], inputs: tuple[str | os.PathLike[str], ...] = ()) -> Iterator[Path]:
    """Yield a temporary folder that becomes ``out`` when the block succeeds.

    An existing ``out`` is replaced only after success (its old content is
    moved aside, then removed).  ``out`` must not be, or contain, one of
    ``inputs``: inputs are never modified.
    """
    out = Path(out).resolve()
    for inp in inputs:
        p = Path(inp).resolve()
        if p == out or out in p.parents:
            raise SlapsigError(
                f"output folder {out} holds the input {p}; choose another --out so that inputs stay untouched"
            )
    if out.exists() and not out.is_dir():
        raise SlapsigError(f"output {out} exists and is not a folder; choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    # mkdtemp makes the folder private (0700); a report folder gets the usual umask
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old.{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, paths and dataclasses for ``json``."""
    import dataclasses

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: to_jsonable(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def dump_json(obj: Any, stream: IO[str]) -> None:
    """Write ``obj`` to ``stream`` as indented JSON (NaN/inf become null) and a newline."""
    json.dump(to_jsonable(obj), stream, indent=2, allow_nan=False)
    stream.write("\n")


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON (NaN/inf become null) into the file ``path``."""
    with open(path, "w", encoding="utf-8") as f:
        dump_json(obj, f)


def write_float_table(df: pd.DataFrame, path: str | Path, fmt: str = "%.6g", chunk: int = 100_000) -> None:
    """Write an all-number table as CSV (as ``df.to_csv(path, index=False,
    float_format=fmt)`` writes it, NaN as empty), with one %-format per
    chunk of rows: over four times faster than pandas on the million-row level
    tables of long records."""
    a = df.to_numpy(dtype=np.float64)
    line = ",".join([fmt] * a.shape[1])
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(map(str, df.columns)) + "\n")
        for i in range(0, a.shape[0], chunk):
            part = a[i : i + chunk]
            if np.isnan(part).any():
                rows = [",".join("" if v != v else fmt % v for v in r) for r in part.tolist()]
                if rows:
                    f.write("\n".join(rows) + "\n")
            else:  # one %-format of the whole chunk: 40 % faster than one per row
                f.write(((line + "\n") * part.shape[0]) % tuple(part.ravel().tolist()))
