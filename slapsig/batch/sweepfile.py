"""The sweep TOML: which model runs a sweep makes (``slapsig simulate --sweep``).

::

    # sweep.toml: every table is optional except that [grid] or [[case]] must
    # give at least one value to vary
    [sweep]                      # the base of every case (over the command line's)
    engine = "honda-crf450r"     # bundled name or engine TOML (relative to this file)
    mode = "lumped"              # quasi-static | lumped | transient
    cycles = 1                   # engine cycles per case
    rpm = 3500                   # crank speed, rpm
    torque = 40                  # brake torque, N m (sets the synthetic pressure's IMEP)
    pressure = "p.csv"           # measured cylinder pressure (relative to this file)
    scheduler = "tcp://host:8786"  # a running dask scheduler (default: a local cluster)
    workers = 2                  # local cluster's worker processes (0: in this process)

    [set]                        # the same in every case
    step_deg = 0.5               # a model setting (plain key: model.simulation.SETTINGS)
    "piston.cog_offset" = "0.2 mm"   # an engine spec override (dotted key, model.spec)

    [grid]                       # every combination of these (full factorial)
    "piston.clearance" = ["20 um", "30 um", 40e-6]   # a number is SI, a string may carry a unit
    "geometry.pin_offset" = [0.0, "0.5 mm"]
    "operating.oil_temperature" = ["60 degC", "90 degC"]
    rpm = [3000, 3500, 4000]     # speed
    torque = [20, 40]            # load (or the settings imep / peak_pressure, Pa)

    [[case]]                     # and/or a list of cases; each is crossed with the grid
    name = "tight"               # optional, unique (default "case 1", "case 2", ...)
    "piston.clearance" = "15 um"
    rpm = 3000

Keys of ``[set]``, ``[grid]`` and ``[[case]]``: ``rpm`` and ``torque`` (the
operating point); dotted engine-spec keys (``piston.clearance``,
``geometry.pin_offset``, ``operating.oil_temperature``, ...: any key of
:mod:`model.spec`, checked against the engine for every case before
anything runs; speed and load are swept with ``rpm`` and ``torque``, not
``operating.speed_rpm`` / ``operating.torque_nm``); plain model settings
(:data:`model.simulation.SETTINGS`, and in transient mode those of
``model.transient.TransientSettings``), also checked for every case before
anything runs.  A case that then fails (a solver that does not converge)
is its row's error; the other cases carry on.  In ``[grid]`` every key takes a
non-empty list of values (a list-valued setting, a list of lists).

Precedence: the command line (or :func:`load_sweep`'s keywords) is the
base, ``[sweep]`` and ``[set]`` replace it, each ``[[case]]`` and the grid
point on top; a key given both by a case and by the grid is an error.
Cases are numbered 0, 1, ... in the order: cases as listed, the grid's
points within each, the grid's last key varying fastest.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slapsig.errors import SlapsigError

__all__ = ["SweepSpec", "SweepCase", "SweepFileError", "load_sweep", "sweep_spec", "OPERATING_KEYS"]

#: Keys of the operating point (not spec overrides, not settings).
OPERATING_KEYS = ("rpm", "torque")
_SWEEP_KEYS = ("engine", "mode", "cycles", "rpm", "torque", "pressure", "scheduler", "workers")
_TABLES = ("sweep", "set", "grid", "case")
_USE_INSTEAD = {"operating.speed_rpm": "rpm", "operating.torque_nm": "torque"}


class SweepFileError(SlapsigError, ValueError):
    """A sweep definition that cannot be run (one line naming the file and key)."""


@dataclass(frozen=True)
class SweepCase:
    """One model run of a sweep.

    Attributes
    ----------
    case : int
        Number in the sweep (0, 1, ...).
    name : str
        The case's name and grid point (``"tight; rpm=3000"``).
    values : dict
        The swept keys' values in SI (spec keys as the spec holds them,
        ``rpm`` in rpm, ``torque`` in N m, settings as given).
    rpm, torque : float, float or None
        Operating point.
    overrides, settings : dict
        Spec overrides (dotted keys) and model settings of this run.
    """

    case: int
    name: str
    values: dict[str, Any]
    rpm: float
    torque: float | None
    overrides: dict[str, Any]
    settings: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A sweep definition (module docstring), checked and expanded.

    Attributes
    ----------
    source : str
        The TOML file, or ``"<dict>"``.
    engine : str
        Bundled engine name or resolved engine TOML.
    mode : str
    cycles : int
    pressure : str or None
        Resolved pressure CSV.
    scheduler : str or None
    workers : int or None
    swept : tuple of str
        Keys that vary between cases, in the order first given.
    cases : tuple of SweepCase
    """

    source: str
    engine: str
    mode: str
    cycles: int
    pressure: str | None
    scheduler: str | None
    workers: int | None
    swept: tuple[str, ...]
    cases: tuple[SweepCase, ...] = field(repr=False)

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the sweep's summary.json."""
        return {
            "source": self.source,
            "engine": self.engine,
            "mode": self.mode,
            "cycles": self.cycles,
            "pressure": self.pressure,
            "swept": list(self.swept),
            "cases": [
                {
                    "case": c.case,
                    "name": c.name,
                    "rpm": c.rpm,
                    "torque": c.torque,
                    "overrides": c.overrides,
                    "settings": c.settings,
                }
                for c in self.cases
            ],
        }


def load_sweep(path: str | os.PathLike[str], **base: Any) -> SweepSpec:
    """Read and check a sweep TOML file (module docstring).

    Parameters
    ----------
    path : path
        The sweep TOML.
    **base
        The command line's base: ``engine``, ``mode``, ``cycles``, ``rpm``,
        ``torque``, ``pressure``, ``overrides`` and ``settings`` (mappings).

    Raises
    ------
    SlapsigError
        One line naming the file and the key at fault.
    """
    from model.data import read_toml

    p = Path(path)
    if not p.is_file():
        raise SweepFileError(f"sweep file {p} does not exist; check the path given with --sweep")
    raw = read_toml(p, SweepFileError, f"sweep file {p}")
    return sweep_spec(raw, where=str(p), folder=p.parent, **base)


def _err(where: str, text: str) -> SweepFileError:
    return SweepFileError(f"{where}: {text}")


def _number(where: str, key: str, v: Any, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        raise _err(where, f"{key} = {v!r}: expected a {'positive ' if positive else ''}number")
    return float(v)


def _path(folder: Path | None, text: str) -> Path:
    p = Path(text)
    return p if p.is_absolute() or folder is None else folder / p


def _base(raw: Mapping[str, Any], where: str, folder: Path | None, base: Mapping[str, Any]) -> dict[str, Any]:
    """The [sweep] table over the command line's base."""
    from model.result import MODES
    from slapsig.batch.runner import resolve_engine

    sw = raw.get("sweep", {})
    if not isinstance(sw, Mapping):
        raise _err(where, "sweep must be a table [sweep]")
    unknown = sorted(set(sw) - set(_SWEEP_KEYS))
    if unknown:
        raise _err(where, f"[sweep] has unknown key(s) {', '.join(unknown)}; expected {', '.join(_SWEEP_KEYS)}")
    b = {k: base.get(k) for k in ("engine", "mode", "cycles", "rpm", "torque", "pressure")}
    b.update(scheduler=None, workers=None)
    b.update(sw)
    if not b.get("engine"):
        raise _err(where, 'no engine: give engine = "NAME or file.toml" in [sweep] (or --engine)')
    engine = str(b["engine"])
    if "engine" in sw and (engine.lower().endswith(".toml") or len(Path(engine).parts) > 1):
        engine = str(_path(folder, engine))
    try:
        b["engine"] = resolve_engine(engine)
    except SlapsigError as exc:
        raise _err(where, f"engine: {exc}") from None
    b["mode"] = b.get("mode") or "quasi-static"
    if b["mode"] not in MODES:
        raise _err(where, f"mode = {b['mode']!r}: expected one of {', '.join(MODES)}")
    cyc = 3 if b.get("cycles") is None else b["cycles"]
    if isinstance(cyc, bool) or not isinstance(cyc, int) or cyc < 1:
        raise _err(where, f"cycles = {cyc!r}: expected a whole number >= 1")
    b["cycles"] = cyc
    if b.get("rpm") is not None:
        b["rpm"] = _number(where, "rpm", b["rpm"], positive=True)
    if b.get("torque") is not None:
        b["torque"] = _number(where, "torque", b["torque"])
    if b.get("pressure") is not None:
        pp = _path(folder, str(b["pressure"])) if "pressure" in sw else Path(str(b["pressure"]))
        if not pp.is_file():
            raise _err(where, f"pressure = {str(b['pressure'])!r}: no such file (a CSV of crank_deg, pressure_pa)")
        b["pressure"] = str(pp.resolve())
    w = b.get("workers")
    if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 0):
        raise _err(where, f"workers = {w!r}: expected a whole number >= 0")
    if b.get("scheduler") is not None and not isinstance(b["scheduler"], str):
        raise _err(where, f"scheduler = {b['scheduler']!r}: expected an address such as 'tcp://host:8786'")
    return b


def _check_key(where: str, table: str, key: str, mode: str) -> None:
    from model.simulation import SETTINGS

    if key in _USE_INSTEAD:
        raise _err(
            where,
            f"[{table}] {key}: sweep the {'speed' if key.endswith('rpm') else 'load'} with "
            f"{_USE_INSTEAD[key]} (the operating point), not the spec's default",
        )
    if key in OPERATING_KEYS or "." in key:
        return  # spec keys are checked against the engine, case by case
    if mode != "transient" and key not in SETTINGS:
        raise _err(
            where,
            f"[{table}] {key}: not rpm, torque, a dotted engine-spec key (e.g. piston.clearance) or a model setting "
            f"of mode {mode!r} ({', '.join(SETTINGS)})",
        )


def _check_settings(mode: str, settings: Mapping[str, Any]) -> None:
    """A case's model settings checked as the model will check them (values
    and ranges; the keys are checked by :func:`_check_key`)."""
    from model.settings import from_mapping
    from model.simulation import SETTINGS, SimulationSettings

    from_mapping(SimulationSettings, {k: v for k, v in settings.items() if k in SETTINGS}, "simulation")
    rest = {k: v for k, v in settings.items() if k not in SETTINGS}
    if mode == "transient" and rest:
        from model.transient import transient_settings

        transient_settings(rest)


def _value(where: str, what: str, key: str, v: Any) -> Any:
    """A value of one run: rpm/torque numbers, a setting's list as a tuple."""
    if isinstance(v, Mapping):
        raise _err(where, f"{what} {key} = {v!r}: expected a number, text or list, not a table")
    if key == "rpm":
        return _number(where, f"{what} rpm", v, positive=True)
    if key == "torque":
        return _number(where, f"{what} torque", v)
    if isinstance(v, list):
        return tuple(v)
    return v


def _table(raw: Mapping[str, Any], name: str, where: str) -> Mapping[str, Any]:
    t = raw.get(name, {})
    if not isinstance(t, Mapping):
        raise _err(where, f"{name} must be a table [{name}]")
    return t


def _cases(raw: Mapping[str, Any], where: str, mode: str) -> list[tuple[str, dict[str, Any]]]:
    cases = raw.get("case", [])
    if not isinstance(cases, list) or not all(isinstance(c, Mapping) for c in cases):
        raise _err(where, "case must be a list of tables [[case]]")
    out: list[tuple[str, dict[str, Any]]] = []
    names: set[str] = set()
    for i, c in enumerate(cases, 1):
        name = c.get("name", f"case {i}")
        if not isinstance(name, str) or not name.strip():
            raise _err(where, f"[[case]] {i}: name = {name!r}: expected text")
        if name in names:
            raise _err(where, f"[[case]] {i}: name {name!r} given twice; names must be unique")
        names.add(name)
        vals = {}
        for k, v in c.items():
            if k == "name":
                continue
            _check_key(where, f"case {name!r}", k, mode)
            vals[k] = _value(where, f"[[case]] {name!r}", k, v)
        out.append((name, vals))
    return out


def _grid(raw: Mapping[str, Any], where: str, mode: str) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for k, vs in _table(raw, "grid", where).items():
        _check_key(where, "grid", k, mode)
        if not isinstance(vs, list) or not vs:
            raise _err(where, f"[grid] {k} = {vs!r}: expected a non-empty list of values, e.g. {k} = [1, 2]")
        grid[k] = [_value(where, "[grid]", k, v) for v in vs]
        if len({repr(v) for v in grid[k]}) < len(vs):
            raise _err(where, f"[grid] {k} lists a value twice")
    return grid


def _text(v: Any) -> str:
    return ",".join(map(str, v)) if isinstance(v, tuple) else f"{v:g}" if isinstance(v, float) else str(v)


def _si(spec: Any, key: str) -> Any:
    """A spec key's value in SI, as the (overridden) spec holds it."""
    table, _, name = key.partition(".")
    v = getattr(getattr(spec, table), name)
    return str(v) if isinstance(v, (tuple, list)) else v


def sweep_spec(
    raw: Mapping[str, Any],
    *,
    where: str = "<dict>",
    folder: Path | None = None,
    engine: str | None = None,
    mode: str | None = None,
    cycles: int | None = None,
    rpm: float | None = None,
    torque: float | None = None,
    pressure: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
) -> SweepSpec:
    """Check and expand a sweep definition given as TOML content (a dict;
    see :func:`load_sweep`).  ``folder``: where relative paths start."""
    from model.spec import load_engine

    unknown = sorted(set(raw) - set(_TABLES))
    if unknown:
        raise _err(where, f"unknown table(s) {', '.join(unknown)}; expected [sweep], [set], [grid], [[case]]")
    b = _base(
        raw,
        where,
        folder,
        {"engine": engine, "mode": mode, "cycles": cycles, "rpm": rpm, "torque": torque, "pressure": pressure},
    )
    fixed: dict[str, Any] = {**(overrides or {}), **(settings or {})}
    for k, v in _table(raw, "set", where).items():
        _check_key(where, "set", k, b["mode"])
        fixed[k] = _value(where, "[set]", k, v)
    grid = _grid(raw, where, b["mode"])
    cases = _cases(raw, where, b["mode"])
    for name, vals in cases:
        both = sorted(set(vals) & set(grid))
        if both:
            raise _err(where, f"[[case]] {name!r} and [grid] both set {', '.join(both)}; give each key in one of them")
    if not grid and not cases:
        raise _err(where, "nothing to sweep: give a [grid] of values or a list of [[case]] tables")
    listed: list[str] = []
    for k in [*(k for _, vals in cases for k in vals), *grid]:
        if k not in listed:
            listed.append(k)
    runs: list[SweepCase] = []
    points = list(itertools.product(*grid.values())) if grid else [()]
    for cname, cvals in cases or [("", {})]:
        for point in points:
            gvals = dict(zip(grid, point, strict=True))
            merged = {**fixed, **cvals, **gvals}
            label = "; ".join(x for x in (cname, ", ".join(f"{k}={_text(v)}" for k, v in gvals.items())) if x)
            over = {k: v for k, v in merged.items() if "." in k}
            sets = {k: v for k, v in merged.items() if "." not in k and k not in OPERATING_KEYS}
            try:
                spec = load_engine(b["engine"], over or None)
                _check_settings(b["mode"], sets)
            except SlapsigError as exc:
                raise _err(where, f"case {len(runs)} ({label}): {exc}") from None
            speed = merged.get("rpm", b["rpm"])
            speed = spec.operating.speed_rpm if speed is None else float(speed)
            tq = merged.get("torque", b["torque"])
            # every listed key's value in this case: a spec key as the spec holds it, also where this case
            # leaves it at the engine's value; a setting as given (None: the model's default)
            values = {k: _si(spec, k) if "." in k else merged.get(k) for k in listed}
            values.update({k: v for k, v in (("rpm", speed), ("torque", tq)) if k in values})
            runs.append(
                SweepCase(
                    case=len(runs),
                    name=label,
                    values=values,
                    rpm=float(speed),
                    torque=None if tq is None else float(tq),
                    overrides=over,
                    settings=sets,
                )
            )
    swept = tuple(k for k in listed if len({repr(r.values.get(k)) for r in runs}) > 1)
    return SweepSpec(
        source=where,
        engine=b["engine"],
        mode=b["mode"],
        cycles=b["cycles"],
        pressure=b["pressure"],
        scheduler=b["scheduler"],
        workers=b["workers"],
        swept=swept,
        cases=tuple(runs),
    )
