"""Output folders that never lose a user's files.

A command writes its files into a temporary folder inside the target and
moves them into place only when everything succeeded, so a failed run leaves
no partial output (DESIGN.md, Command line).  The protocol:

- Every folder slapsig writes holds a manifest, :data:`MANIFEST`, listing the
  files slapsig wrote there.  A later run replaces those files (and removes
  the ones it no longer writes); every other file in the folder stays.
- An existing folder without a manifest (not written by slapsig) is refused
  unless ``overwrite`` is given (``--overwrite``); even then slapsig only adds
  its own files, and refuses to replace a file of the same name that no
  manifest lists.  An empty folder counts as slapsig's.
- :func:`check_output` does these checks (and refuses an output whose parent
  is a file) before any work; every command that writes calls it first.
- The move into place runs under an exclusive lock (``fcntl.flock`` on the
  folder, or on :data:`LOCK` inside it where the file system needs a file),
  one file or folder at a time by atomic renames, with SIGINT/SIGTERM held
  back until it is done: two runs
  finishing on the same folder at once follow each other, and neither fails
  or leaves its temporary folder behind.  Temporary folders of runs killed
  outright (SIGKILL) are removed by the next run.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from slapsig.errors import SlapsigError

__all__ = [
    "MANIFEST",
    "LOCK",
    "check_output",
    "atomic_dir",
    "dump_json",
    "write_json",
    "to_jsonable",
    "write_float_table",
]

#: The file in an output folder that lists what slapsig wrote there.
MANIFEST = ".slapsig-manifest.json"
#: The lock file of an output folder (held while files are moved into place).
LOCK = ".slapsig.lock"
_TMP = ".slapsig-tmp."
_OURS = (MANIFEST, LOCK)

#: Output folders that :func:`check_output` cleared with ``overwrite`` in this
#: process, so that an :func:`atomic_dir` called without ``overwrite`` later
#: (e.g. by a command that checked first) honours the choice.
_CLEARED: dict[Path, bool] = {}
_CLEARED_LOCK = threading.Lock()


def _foreign(folder: Path) -> list[str]:
    """Entries of ``folder`` that are not slapsig's bookkeeping (manifest, lock, temporary folders)."""
    return sorted(e.name for e in folder.iterdir() if e.name not in _OURS and not e.name.startswith(_TMP))


def _read_manifest(folder: Path) -> list[str] | None:
    """The files a manifest lists, or None without a (readable, well-formed) manifest."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) and _plain_name(f) for f in files):
        return None
    return list(files)


def _plain_name(name: str) -> bool:
    return bool(name) and name not in (".", "..", *_OURS) and "/" not in name and "\\" not in name and "\0" not in name


def _write_manifest(folder: Path, files: Sequence[str]) -> None:
    from slapsig._version import __version__

    tmp = folder / f"{_TMP}{os.getpid()}.manifest"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump({"written_by": f"slapsig {__version__}", "files": sorted(set(files))}, f, indent=2)
        f.write("\n")
    os.replace(tmp, folder / MANIFEST)


def check_output(
    out: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    inputs: Sequence[str | os.PathLike[str]] = (),
) -> Path:
    """Refuse an output folder that cannot or may not be written, before any work.

    Parameters
    ----------
    out : path
        The output folder (``--out``).
    overwrite : bool
        Allow writing into an existing folder that slapsig did not write (no
        :data:`MANIFEST` in it); its other files stay.
    inputs : sequence of path
        Files the run reads: ``out`` must not be one of them.

    Returns
    -------
    Path
        ``out``, resolved.

    Raises
    ------
    SlapsigError
        ``out`` or one of its parents is a file, ``out`` is an input, or
        ``out`` exists, is not empty and was not written by slapsig (without
        ``overwrite``).
    """
    res = Path(out).resolve()
    for inp in inputs:
        if Path(inp).resolve() == res:
            raise SlapsigError(f"output folder {out} is the input {inp}; choose another --out")
    if res.exists() and not res.is_dir():
        raise SlapsigError(f"output {out} exists and is not a folder; choose another --out")
    anc = res.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise SlapsigError(f"output folder {out} cannot be made: {anc} is a file, not a folder; choose another --out")
    if not os.access(res if res.exists() else anc, os.W_OK | os.X_OK):
        raise SlapsigError(f"output folder {out}: no permission to write in {res if res.exists() else anc}")
    if res.is_dir() and _read_manifest(res) is None and _foreign(res) and not overwrite:
        shown = _foreign(res)
        more = f" and {len(shown) - 3} more" if len(shown) > 3 else ""
        raise SlapsigError(
            f"output folder {out} exists and was not written by slapsig (no {MANIFEST} in it; it holds "
            f"{', '.join(shown[:3])}{more}); choose another --out, or pass --overwrite to add slapsig's files "
            "to it (its other files stay)"
        )
    with _CLEARED_LOCK:
        _CLEARED[res] = bool(overwrite) or _CLEARED.get(res, False)
    return res


@contextlib.contextmanager
def atomic_dir(
    out: str | os.PathLike[str],
    inputs: Sequence[str | os.PathLike[str]] = (),
    *,
    overwrite: bool | None = None,
) -> Iterator[Path]:
    """Yield a temporary folder whose files move into ``out`` when the block succeeds.

    The protocol is the module docstring's: ``out`` is checked as
    :func:`check_output` checks it; the files of the block replace those a
    previous run of slapsig wrote (its manifest lists them) and nothing
    else; a failed or interrupted block leaves ``out`` as it was and no
    temporary folder.  ``overwrite=None`` takes the choice a
    :func:`check_output` of this process made for ``out`` (default False).

    Raises
    ------
    SlapsigError
        As :func:`check_output`; or when a file the block wrote would replace
        one that slapsig did not write, or one of ``inputs``.
    """
    res = Path(out).resolve()
    if overwrite is None:
        with _CLEARED_LOCK:
            overwrite = _CLEARED.get(res, False)
    res = check_output(out, overwrite=overwrite, inputs=inputs)
    created = not res.exists()
    for attempt in range(5):  # another run that made the folder and failed may remove it in between
        res.mkdir(parents=True, exist_ok=True)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f"{_TMP}{os.getpid()}.", dir=res))
            break
        except FileNotFoundError:
            if attempt == 4:
                raise
    # mkdtemp makes the folder private (0700); a report folder gets the usual umask
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    done = False
    try:
        yield tmp
        with _locked(res), _signals_held():
            _merge(tmp, res, bool(overwrite), [Path(i).resolve() for i in inputs])
        done = True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if created and not done:
            _remove_if_unused(res)


def _remove_if_unused(folder: Path) -> None:
    """Remove a folder this run made, when it is empty (another run may be using it)."""
    with contextlib.suppress(OSError):
        folder.rmdir()


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder``: ``flock`` on the folder itself
    (nothing is added to it), or, where a file system refuses that (NFS), on
    its :data:`LOCK` file; where ``fcntl`` does not exist (Windows), atomic
    renames alone order the runs."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:  # e.g. EBADF on NFS, where flock is a byte-range lock that needs a writable file
        os.close(fd)
        fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
        fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        yield
    finally:
        os.close(fd)  # releases the lock


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while files move into place (main thread, POSIX)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(folder: Path) -> None:
    """Remove the temporary folders of runs that were killed outright (their process is gone)."""
    for e in folder.iterdir():
        if not e.name.startswith(_TMP):
            continue
        pid = e.name[len(_TMP) :].split(".", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            if e.is_dir() and not e.is_symlink():
                shutil.rmtree(e, ignore_errors=True)
            else:
                e.unlink(missing_ok=True)


def _check_merge(tmp: Path, out: Path, overwrite: bool, inputs: Sequence[Path]) -> tuple[list[str], set[str]]:
    """The entries of ``tmp`` and the files of ``out`` slapsig wrote, after
    refusing a merge that would replace what is not slapsig's, or an input."""
    new = sorted(e.name for e in tmp.iterdir())
    listed = _read_manifest(out)
    if listed is None and _foreign(out) and not overwrite:  # filled by someone else since the check
        check_output(out, overwrite=False)
    listed_set = set(listed or ())
    taken = [n for n in new if n not in listed_set and os.path.lexists(out / n)]
    if taken:
        raise SlapsigError(
            f"output folder {out}: {', '.join(taken)} {'is' if len(taken) == 1 else 'are'} there and not written by "
            "slapsig (no manifest lists it); slapsig does not replace them: move them away or choose another --out"
        )
    touched = [out / n for n in sorted(set(new) | listed_set)]
    for inp in inputs:
        for t in touched:
            if inp == t or t in inp.parents:
                raise SlapsigError(
                    f"output folder {out}: writing {t.name} would replace the input {inp}; choose another --out "
                    "so that inputs stay untouched"
                )
    return new, listed_set


def _merge(tmp: Path, out: Path, overwrite: bool, inputs: Sequence[Path]) -> None:
    """Move the entries of ``tmp`` into ``out`` (under the lock), replacing
    only what the manifest of ``out`` lists."""
    _remove_stale(out)
    new, listed_set = _check_merge(tmp, out, overwrite, inputs)
    _write_manifest(out, sorted(listed_set | set(new)))  # lists everything of ours while files move
    trash = Path(tempfile.mkdtemp(prefix="trash.", dir=tmp))
    for n in new:
        src, dst = tmp / n, out / n
        if os.path.lexists(dst) and (dst.is_dir() and not dst.is_symlink()):
            os.replace(dst, trash / n)  # a folder of ours: moved aside, removed with the temporary folder
        os.replace(src, dst)
    for n in sorted(listed_set - set(new)):
        if os.path.lexists(out / n):
            os.replace(out / n, trash / n)
    _write_manifest(out, new)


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
