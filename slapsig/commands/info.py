"""Summarise a recording: channels, speed, cycles, firing TDC, pressure and IMEP.

  slapsig info                                    # the bundled SYNTHETIC demo
  slapsig info run12.tdms --channels run12.toml
  slapsig info run12.tdms --channels run12.toml --json
  slapsig info hammer.uff                         # roles guessed; no speed without encoder/pressure/rpm

Lists every channel (role, side, unit, rate, duration, min/max, clipped and
NaN samples, how its role was guessed), then the crank angle (encoder,
cylinder pressure or nominal speed), detected speed, complete cycles, firing
TDC (given or estimated, with its uncertainty), peak pressure and IMEP with
its COV.  Where no crank angle can be had, it says why.  ``--json`` prints
the same as JSON with stable keys.  Nothing is written, except the figure
that ``--figure PNG`` asks for (speed against time, the pressure cycles
against crank angle, log p - log V of the mean cycle).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from slapsig.commands import argtypes

__all__ = ["add_arguments", "run", "summarise", "JSON_KEYS"]

#: Top-level keys of ``--json`` (stable; scripts rely on them).
JSON_KEYS = (
    "file",
    "format",
    "description",
    "sha256",
    "channel_map",
    "engine",
    "nominal_speed_rpm",
    "torque_nm",
    "duration_s",
    "channels",
    "crank_angle",
    "pressure",
    "warnings",
)
CHANNEL_KEYS = (
    "name",
    "role",
    "side",
    "unit",
    "fs_hz",
    "t0_s",
    "n_samples",
    "duration_s",
    "min",
    "max",
    "n_nan",
    "n_clipped",
    "source",
    "guessed",
)
CRANK_KEYS = (
    "method",
    "reason",
    "n_cycles",
    "speed_rpm",
    "speed_min_rpm",
    "speed_max_rpm",
    "tdc_offset_deg",
    "tdc_uncertainty_deg",
    "tdc_source",
    "firing_known",
    "encoder",
)
PRESSURE_KEYS = (
    "channel",
    "peak_pressure_pa",
    "peak_pressure_max_pa",
    "peak_pressure_deg",
    "imep_gross_pa",
    "imep_net_pa",
    "imep_gross_cov",
    "imep_net_cov",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        nargs="?",
        default=None,
        help="recording (TDMS, CSV/TSV, WAV, MDF, UFF); default: the bundled SYNTHETIC demo",
    )
    parser.add_argument("--channels", default=None, metavar="MAP", help="channel map (TOML)")
    parser.add_argument("--engine", default=None, help="bundled engine name or engine TOML (default: the map's)")
    parser.add_argument("--rpm", type=argtypes.rpm, default=None, help="nominal speed, rpm (default: the map's)")
    parser.add_argument(
        "--allow-truncated",
        action="store_true",
        help="read what a truncated file (a crashed acquisition) holds instead of refusing it",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--figure",
        default=None,
        metavar="PNG",
        help="also write a figure of speed and pressure cycles to this PNG file",
    )


def _finite(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


def summarise(
    path: str,
    channels: str | None = None,
    *,
    engine: str | None = None,
    speed_rpm: float | None = None,
    figure: str | None = None,
    allow_truncated: bool = False,
) -> dict[str, Any]:
    """The summary of a recording as a dict with :data:`JSON_KEYS`.

    Reading errors (missing file, bad map ...) raise; problems that only
    prevent a crank angle (no encoder, a recording shorter than a cycle, an
    undecodable encoder) are reported under ``crank_angle.reason``.  With
    ``figure``, :func:`write_figure` draws the crank angle and pressure there.
    An impact-test array (``.npy``, shape (3, N): time, force, response) is
    read as ``slapsig mobility`` reads it.
    """
    from slapsig.crank.angle import crank_angle, pressure_channel
    from slapsig.crank.indicating import cov
    from slapsig.errors import ChannelError, SignalError
    from slapsig.io import quality

    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = _read(path, channels, allow_truncated)
    notes += [str(w.message) for w in caught if "guessed:" not in str(w.message)]  # guesses go in the table
    chans = []
    for c in rec:
        q = quality(c)
        chans.append(
            {
                "name": c.name,
                "role": c.role,
                "side": c.side,
                "unit": c.unit,
                "fs_hz": c.fs,
                "t0_s": c.t0,
                "n_samples": c.n,
                "duration_s": c.duration,
                "min": _finite(q.min),
                "max": _finite(q.max),
                "n_nan": q.n_nan,
                "n_clipped": q.n_clipped,
                "source": c.info.source,
                "guessed": c.info.guessed,
            }
        )
    crank: dict[str, Any] = dict.fromkeys(CRANK_KEYS)
    crank["n_cycles"] = 0
    pressure: dict[str, Any] | None = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ca = crank_angle(rec, spec=engine, speed_rpm=speed_rpm)
        notes += list(ca.warnings)
    except (SignalError, ChannelError) as exc:
        crank["reason"] = " ".join(str(exc).split())
        ca = None
    if ca is not None:
        tab = ca.cycles
        crank.update(
            {
                "method": ca.method,
                "n_cycles": ca.n_cycles,
                "speed_rpm": ca.mean_rpm,  # the one mean speed (analyse reports the same)
                "speed_min_rpm": float(tab["mean_rpm"].min()),
                "speed_max_rpm": float(tab["mean_rpm"].max()),
                "tdc_offset_deg": _finite(ca.tdc_offset_deg),
                "tdc_uncertainty_deg": _finite(ca.tdc_uncertainty_deg),
                "tdc_source": ca.tdc_source,
                "firing_known": ca.firing_known,
            }
        )
        if ca.encoder is not None:
            e = ca.encoder
            crank["encoder"] = {
                "pulses_per_rev": e.pulses_per_rev,
                "missing_teeth": e.missing_teeth,
                "reference": e.reference,
                "n_missing": e.n_missing,
                "n_extra": e.n_extra,
            }
        pch = pressure_channel(rec, required=False)
        if pch is not None and tab["peak_pressure_pa"].notna().any():
            pressure = {
                "channel": pch.name,
                "peak_pressure_pa": _finite(tab["peak_pressure_pa"].mean()),
                "peak_pressure_max_pa": _finite(tab["peak_pressure_pa"].max()),
                "peak_pressure_deg": _finite(tab["peak_pressure_deg"].mean()),
                "imep_gross_pa": _finite(tab["imep_gross_pa"].mean()),
                "imep_net_pa": _finite(tab["imep_net_pa"].mean()),
                "imep_gross_cov": _finite(cov(tab["imep_gross_pa"])),
                "imep_net_cov": _finite(cov(tab["imep_net_pa"])),
            }
            if pressure["imep_net_pa"] is None:
                notes.append("no engine geometry: IMEP not computed (name the engine in the map or with --engine)")
    if figure is not None:
        write_figure(figure, rec, ca, engine)
    m = rec.meta
    return {
        "file": m.source_file,
        "format": m.extra.get("format") or Path(path).suffix.lower().lstrip(".") or None,
        "description": _description(m.extra),
        "sha256": m.sha256,
        "channel_map": m.channel_map or None,
        "engine": engine or m.engine,
        "nominal_speed_rpm": speed_rpm if speed_rpm is not None else m.speed_rpm,
        "torque_nm": m.torque_nm,
        "duration_s": rec.duration if len(rec) else 0.0,
        "channels": chans,
        "crank_angle": crank,
        "pressure": pressure,
        "warnings": notes,
    }


def _read(path: str, channels: str | None, allow_truncated: bool) -> Any:
    """The recording: ``slapsig.read``, or ``mobility``'s loader for an impact-test ``.npy`` array."""
    import slapsig

    if Path(path).suffix.lower() == ".npy":
        from slapsig.errors import ChannelMapError
        from slapsig.mobility.io import load_hit_array

        if channels is not None:
            raise ChannelMapError(
                f"{path}: a .npy impact-test array has fixed rows (time, force, response); leave out --channels"
            )
        return load_hit_array(path)
    return slapsig.read(path, channels, nonfinite="keep", allow_truncated=allow_truncated)


def write_figure(path: str, rec: Any, ca: Any, engine: str | None = None) -> None:
    """Speed against time, pressure cycles against crank angle and log p - log V
    of the mean cycle, as a PNG written atomically (temporary file, then rename).

    Raises
    ------
    SlapsigError
        If ``path`` is the recording itself, or without a crank angle to draw.
    """
    import os

    from slapsig.crank.angle import _resolve_geometry, pressure_channel, to_angle_grid
    from slapsig.crank.indicating import cylinder_volume_for
    from slapsig.errors import SlapsigError
    from slapsig.report import figures as F

    out = Path(path).resolve()
    if out == Path(rec.meta.source_file).resolve():
        raise SlapsigError(f"--figure {out} is the recording itself; choose another file name")
    if ca is None:
        raise SlapsigError(f"no crank angle in {rec.meta.source_file}, so no figure for {out}; see the summary")
    pch = pressure_channel(rec, required=False)
    geometry = _resolve_geometry(rec, engine)
    panels = 1 + (pch is not None) + (pch is not None and geometry is not None)
    fig, axes = F.figure(1, panels, width=5.0 * panels, row_height=4.0, sharex=False)
    ax = axes[0, 0]
    t = np.linspace(ca.span[0], ca.span[1], 4000)
    ax.plot(t, ca.speed_rpm(t), lw=0.8, label=f"instantaneous ({ca.method})")
    tab = ca.cycles
    ax.step(tab["t_start_s"], tab["mean_rpm"], where="post", lw=1.2, label="cycle mean")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("crank speed (rpm)")
    ax.legend(fontsize=8)
    if pch is not None:
        g = to_angle_grid(pch, ca, 1.0)
        ax = axes[0, 1]
        ax.plot(g.crank_deg, g.values.T / 1e5, color="0.7", lw=0.5)
        ax.plot(g.crank_deg, g.mean() / 1e5, color="k", lw=1.2, label=f"mean of {g.cycles.size} cycles")
        ax.set_xlabel(F.CRANK_LABEL if ca.tdc_source != "unknown" else "crank angle (deg, TDC unknown)")
        ax.set_ylabel(f"{pch.name} (bar)")
        ax.set_xlim(0, 720)
        ax.legend(fontsize=8)
        if geometry is not None:
            ax = axes[0, 2]
            vol = cylinder_volume_for(geometry, g.crank_deg)
            p = g.mean()
            good = p > 0
            ax.loglog(vol[good] * 1e6, p[good] / 1e5, lw=1.0)
            ax.set_xlabel("cylinder volume (cm^3)")
            ax.set_ylabel("pressure (bar)")
            ax.set_title("log p - log V, mean cycle", fontsize=9)
    fig.suptitle(f"{Path(rec.meta.source_file).name}: {ca.n_cycles} cycles, TDC {ca.tdc_source}", fontsize=10)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}.png")
    try:
        F.save(fig, tmp)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()


def _description(extra: Any) -> str | None:
    props = extra.get("file_properties", {}) if hasattr(extra, "get") else {}
    for key in ("description", "name", "title"):
        val = props.get(key)
        if isinstance(val, str) and val.strip():
            return " ".join(val.split())
    return None


def _num(x: float | None, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]


def render(s: dict[str, Any]) -> str:
    """The summary as text."""
    out = [f"file:        {s['file']} ({s['format']}, sha256 {s['sha256'][:12]})"]
    if s["description"]:
        out.append(f"description: {s['description']}")
    out.append(f"channel map: {s['channel_map'] or 'none (roles guessed)'}")
    op = []
    if s["engine"]:
        op.append(f"engine {s['engine']}")
    if s["nominal_speed_rpm"] is not None:
        op.append(f"nominal {s['nominal_speed_rpm']:g} rpm")
    if s["torque_nm"] is not None:
        op.append(f"{s['torque_nm']:g} N m")
    out.append(f"operating:   {', '.join(op) if op else 'not given'}")
    out.append(f"duration:    {s['duration_s']:.6g} s")
    out.append("")
    out.append(f"channels ({len(s['channels'])}):")
    rows = [["name", "role", "side", "unit", "rate Hz", "duration s", "min", "max", "clipped", "NaN", "guessed"]]
    for c in s["channels"]:
        rows.append(
            [
                c["name"],
                c["role"],
                c["side"] or "-",
                c["unit"] or "-",
                f"{c['fs_hz']:g}",
                f"{c['duration_s']:.6g}",
                _num(c["min"]),
                _num(c["max"]),
                str(c["n_clipped"]),
                str(c["n_nan"]),
                c["guessed"] or "-",
            ]
        )
    out += _table(rows)
    out.append("")
    ca = s["crank_angle"]
    if ca["method"] is None:
        out.append(f"crank angle: none ({ca['reason']})")
        out.append("speed:       not detected")
        out.append("cycles:      none")
    else:
        how = {
            "encoder": "shaft encoder",
            "pressure": "cylinder-pressure peaks (no encoder)",
            "nominal": "nominal speed (no encoder, no pressure)",
        }[ca["method"]]
        if ca["encoder"]:
            e = ca["encoder"]
            wheel = f"{e['pulses_per_rev']}-{e['missing_teeth']}" if e["missing_teeth"] else str(e["pulses_per_rev"])
            how += f", {wheel} pulses/rev, reference {e['reference']}"
            if e["n_missing"] or e["n_extra"]:
                how += f", repaired {e['n_missing']} missing / {e['n_extra']} extra pulses"
        out.append(f"crank angle: {how}")
        out.append(
            f"speed:       {ca['speed_rpm']:.1f} rpm mean over the complete cycles "
            f"({ca['speed_min_rpm']:.1f}-{ca['speed_max_rpm']:.1f} rpm)"
        )
        out.append(f"cycles:      {ca['n_cycles']} complete")
        if ca["tdc_source"] == "given":
            tdc = f"reference mark {ca['tdc_offset_deg']:.2f} deg after firing TDC (given)"
            if not ca["firing_known"]:
                tdc += "; firing revolution unknown (no pressure)"
        elif ca["tdc_source"] == "pressure":
            where = (
                f"reference mark {ca['tdc_offset_deg']:.2f} deg after firing TDC"
                if ca["tdc_offset_deg"] is not None
                else "firing TDC"
            )
            tdc = f"{where}, estimated from the pressure +- {ca['tdc_uncertainty_deg']:.2f} deg (95 %)"
        else:
            tdc = "unknown (angle 0 is not firing TDC)"
        out.append(f"firing TDC:  {tdc}")
    p = s["pressure"]
    if p is None:
        if not any(c["role"] == "cylinder_pressure" for c in s["channels"]):
            why = "no cylinder-pressure channel"
        elif ca["method"] is None:
            why = "not evaluated without a crank angle (see above)"
        else:
            why = "no complete cycle"
        out.append(f"pressure:    {why}")
    else:
        out.append(
            f"pressure:    peak {p['peak_pressure_pa'] / 1e5:.2f} bar mean "
            f"(max {p['peak_pressure_max_pa'] / 1e5:.2f} bar) at {p['peak_pressure_deg']:.1f} deg"
        )
        if p["imep_net_pa"] is not None:
            out.append(
                f"IMEP:        net {p['imep_net_pa'] / 1e5:.3f} bar (COV {_num(_pct(p['imep_net_cov']), '.2f')} %), "
                f"gross {p['imep_gross_pa'] / 1e5:.3f} bar (COV {_num(_pct(p['imep_gross_cov']), '.2f')} %)"
            )
        else:
            out.append("IMEP:        not computed (no engine geometry)")
    if s["warnings"]:
        out.append("")
        out.append("notes:")
        out += [f"  - {w}" for w in s["warnings"]]
    return "\n".join(out)


def _pct(x: float | None) -> float | None:
    return None if x is None else 100.0 * x


def run(args: argparse.Namespace) -> int:
    from slapsig.datasets import recording_or_demo

    path, cmap = recording_or_demo(args.file, args.channels)
    s = summarise(
        path, cmap, engine=args.engine, speed_rpm=args.rpm, figure=args.figure, allow_truncated=args.allow_truncated
    )
    if args.json:
        from slapsig.output import dump_json

        dump_json(s, sys.stdout)
    else:
        if args.quiet:
            s = dict(s, warnings=[])
        print(render(s))
    return 0
