"""Writing a synthetic case: ``recording.tdms``, ``channels.toml``, ``truth.json``.

The layout of ../shared/cases: TDMS group ``Measurement`` with channels
``Dev1/ai0`` ... in volts at the spec's rate, a channel map in the contract
of DESIGN.md that calibrates them, and the ground truth.  The folder is
written atomically (:func:`slapsig.output.atomic_dir`); an existing folder
is replaced only when it holds nothing but an earlier case of this
generator, so that no one else's files are lost.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from slapsig.errors import SlapsigError
from slapsig.synthetic.generate import CHANNELS, TDMS_GROUP, SyntheticRecording

__all__ = ["CASE_FILES", "channel_map_text", "write_case"]

#: The files of a case folder.
CASE_FILES = ("recording.tdms", "channels.toml", "truth.json")

_UNITS = {"acceleration": "mV/(m/s^2)", "sound_pressure": "mV/Pa", "cylinder_pressure": "mV/bar"}


def _q(s: str) -> str:
    return json.dumps(str(s))  # a TOML basic string


def channel_map_text(rec: SyntheticRecording) -> str:
    """The case's channel map (TOML)."""
    spec = rec.spec
    lines = [
        "# Channel map of a SYNTHETIC recording made by slapsig.synthetic (not measured data).",
        "# Stored channels are volts; the sensitivities below calibrate them to SI.",
        "",
        "[recording]",
        f"engine = {_q(spec.engine)}",
        f"speed_rpm = {spec.rpm:g}",
    ]
    for name, (role, side, source) in CHANNELS.items():
        if name not in rec.volts:
            continue
        lines += ["", f"[channels.{name}]", f"source = {_q(TDMS_GROUP + '/' + source)}", f"role = {_q(role)}"]
        if side:
            lines.append(f"side = {_q(side)}")
        if name in rec.sensitivities_mv:
            lines += [f"sensitivity = {rec.sensitivities_mv[name]:.10g}", f"sensitivity_unit = {_q(_UNITS[role])}"]
        if role == "encoder":
            lines += [f"pulses_per_rev = {spec.ppr}", f"missing_teeth = {spec.missing_teeth}"]
            if spec.write_tdc_offset:
                what = "index pulse" if spec.has_index else "first tooth after the gap"
                lines.append(f"tdc_offset_deg = {spec.tdc_offset_deg:.10g}   # the {what}'s angle after firing TDC")
    return "\n".join(lines) + "\n"


def _check_target(out: Path) -> None:
    if not out.exists():
        return
    if not out.is_dir():
        raise SlapsigError(f"{out} exists and is not a folder; give a new folder for the synthetic case")
    entries = sorted(p.name for p in out.iterdir())
    foreign = [e for e in entries if e not in CASE_FILES]
    ours = False
    if not foreign and "truth.json" in entries:
        try:
            ours = json.loads((out / "truth.json").read_text(encoding="utf-8")).get("generator") == "slapsig.synthetic"
        except (OSError, ValueError, AttributeError):
            ours = False
    if entries and (foreign or not ours):
        shown = ", ".join(foreign[:5] or entries[:5])
        raise SlapsigError(
            f"{out} holds files this generator did not write ({shown}); give an empty or new folder "
            "(an earlier synthetic case there is replaced)"
        )


def write_case(rec: SyntheticRecording, out: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``rec`` into the folder ``out`` (module docstring); returns the files' paths.

    Raises
    ------
    SlapsigError
        ``out`` is a file, or a folder with files this generator did not write.
    """
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    from slapsig.output import atomic_dir, write_json

    out = Path(out)
    _check_target(out)
    spec = rec.spec
    start = np.datetime64("2026-01-01T12:00:00.000000")
    root = RootObject(
        properties={
            "name": "SYNTHETIC test-cell recording",
            "description": "SYNTHETIC recording made by slapsig.synthetic; not measured data",
            "synthetic": True,
            "generator": "slapsig.synthetic",
            "seed": int(spec.seed),
            "engine": spec.engine,
            "speed_rpm": float(spec.rpm),
            "spec_json": json.dumps(spec.as_dict()),
        }
    )
    objs = [root, GroupObject(TDMS_GROUP, properties={"description": "SYNTHETIC"})]
    for name, (role, _side, source) in CHANNELS.items():
        if name not in rec.volts:
            continue
        props = {
            "wf_increment": 1.0 / rec.fs,
            "wf_start_offset": 0.0,
            "wf_start_time": start,
            "wf_samples": int(rec.volts[name].size),
            "unit_string": "V",
            "NI_ChannelName": source,
            "description": f"SYNTHETIC {name} ({role})",
        }
        objs.append(ChannelObject(TDMS_GROUP, source, rec.volts[name], properties=props))
    with atomic_dir(out) as tmp:
        with TdmsWriter(str(tmp / "recording.tdms")) as w:
            w.write_segment(objs)
        (tmp / "channels.toml").write_text(channel_map_text(rec), encoding="utf-8")
        write_json(tmp / "truth.json", rec.truth)
    return {name.split(".")[0]: out / name for name in CASE_FILES}
