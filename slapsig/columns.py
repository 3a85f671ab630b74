"""The column dictionary of every CSV slapsig writes (issue 11): per command
and file, each column's name, unit and meaning.

:data:`TABLES` holds, per command (``analyse``, ``validate``, ``score``,
``simulate``, ``simulate --sweep``, ``mobility``, ``batch``) and file, a
:class:`Table`: what one row is and its :class:`Column` s;
:data:`DICTIONARY` is the same as plain column lists (command -> file ->
columns) and :data:`SCHEMA` the events schema every events table starts
with.  ``python -m slapsig.columns`` prints it all as Markdown, the text of
docs/columns.md (tests/test_columns.py checks that the two agree, that the
names here are the code's, and that real outputs hold exactly these
columns).

The names come from the code's own constants wherever a module has them
(:data:`slapsig.events.detection.EVENT_COLUMNS`,
:data:`model.result.TRACE_COLUMNS`, :data:`slapsig.batch.task.COLUMNS`,
...); this module adds only unit and meaning (:func:`_columns`).  A column
the code gains or renames then has no unit and meaning here, and one this
module describes but the code no longer writes is left over: both are
listed by :func:`problems`, so that the test fails instead of the
dictionary drifting.  ``validate``'s tables are
:data:`slapsig.validate.result.COLUMNS` as they are.  Files whose names are
written inline (analyse's ``cycles.csv`` count columns, ``score``'s
``matches.csv``, ``mobility``'s ``frf.csv`` and ``modes.csv``,
``impacts.csv``'s ``primary``, the sweep's first four columns) are named
here and checked against real outputs by the test.

A name in angle brackets stands for one column per channel, FRF kind or
swept key (:data:`PLACEHOLDERS`), e.g. ``<channel>_raw_db``.  An
``optional`` column is written only where its meaning says (e.g. the
traces of one model mode).
"""

from __future__ import annotations

import inspect
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property

from model.result import TRACE_COLUMNS as MODEL_TRACE_COLUMNS
from model.slap_events import EVENT_COLUMNS as MODEL_EVENT_COLUMNS
from model.slap_events import MERGE_TOL_DEG, POWER_WINDOW_DEG, PRIORITY
from slapsig.batch.sweep import RESULT_COLUMNS as SWEEP_RESULT_COLUMNS
from slapsig.batch.task import CLUSTER_COLUMNS as BATCH_CLUSTER_COLUMNS
from slapsig.batch.task import COLUMNS as BATCH_COLUMNS
from slapsig.crank.cycles import PEAK_WINDOW_DEG
from slapsig.crank.timing import CYCLE_COLUMNS
from slapsig.events.classes import CLUSTER_COLUMNS
from slapsig.events.detection import DETECTION_COLUMNS, EVENT_COLUMNS, DetectSettings
from slapsig.events.schema import COLUMN_UNITS, SCHEMA_COLUMNS
from slapsig.mobility.conversions import KINDS, UNITS
from slapsig.signal.levels import level_table
from slapsig.validate.match import DEFAULT_TOLERANCE_DEG
from slapsig.validate.result import COLUMNS as VALIDATE_COLUMNS

__all__ = ["Column", "Table", "TABLES", "DICTIONARY", "SCHEMA", "PLACEHOLDERS", "markdown", "problems"]

#: What a name in angle brackets stands for: (regular expression, meaning).
PLACEHOLDERS: dict[str, tuple[str, str]] = {
    "channel": (r".+", "a channel's name in slapsig (the channel map's table name)"),
    "ch": (r".+", "an accelerometer's channel name"),
    "mic": (r".+", "a microphone's channel name"),
    "kind": ("|".join(KINDS), "the FRF's measured kind: " + ", ".join(KINDS)),
    "key": (r".+", "a swept engine-spec key or model setting, e.g. piston.clearance"),
}


@dataclass(frozen=True)
class Column:
    """One column of a CSV: ``name`` (a pattern where it holds ``<placeholder>``,
    :data:`PLACEHOLDERS`), ``unit`` (SI, ``deg``, ``rpm``, ``ms`` as named,
    ``dB re ...`` or ``-``), ``meaning``, and whether it is ``optional``
    (written only where the meaning says)."""

    name: str
    unit: str
    meaning: str
    optional: bool = False

    @property
    def is_pattern(self) -> bool:
        return "<" in self.name

    @cached_property
    def _regex(self) -> re.Pattern[str]:
        parts = re.split(r"<(\w+)>", self.name)
        rx = "".join(
            re.escape(p) if i % 2 == 0 else f"(?:{PLACEHOLDERS.get(p, (r'.+', ''))[0]})" for i, p in enumerate(parts)
        )
        return re.compile(rf"^{rx}$")

    def matches(self, column: str) -> bool:
        """Whether a written column's name is this column (a pattern: one of its instances)."""
        return column == self.name if not self.is_pattern else bool(self._regex.match(column))


@dataclass(frozen=True)
class Table:
    """One CSV: what a row is, its columns, and a note on when it is written."""

    row: str
    columns: list[Column]
    note: str = ""

    def lookup(self, column: str) -> Column | None:
        """The column a written name is: an exact name first, else the first pattern it matches."""
        for c in self.columns:
            if not c.is_pattern and c.name == column:
                return c
        return next((c for c in self.columns if c.is_pattern and c.matches(column)), None)


#: Filled by :func:`_columns`: (table, what is wrong) for :func:`problems`.
_PROBLEMS: list[tuple[str, str]] = []

#: A column's unit and meaning, or just its meaning (the unit given apart).
Described = Mapping[str, str | tuple[str, str]]


def _columns(
    where: str,
    names: Iterable[str],
    described: Described,
    *,
    units: Mapping[str, str] | None = None,
    optional: Iterable[str] = (),
    source: str = "",
) -> list[Column]:
    """Columns named by the code (``names``, in its order) with the unit and
    meaning given here: ``described[name]`` is ``(unit, meaning)`` or just a
    meaning whose unit is ``units[name]``.  A name without a description,
    and a description of no name, are recorded for :func:`problems`."""
    names = list(names)
    units = units or {}
    optional = set(optional)
    out = []
    for n in names:
        d = described.get(n)
        if d is None:
            _PROBLEMS.append((where, f"column {n!r} ({source or 'the code'}) has no unit and meaning here"))
            out.append(Column(n, "?", "UNDOCUMENTED", n in optional))
            continue
        unit, meaning = (units.get(n, "?"), d) if isinstance(d, str) else d
        if unit == "?":
            _PROBLEMS.append((where, f"column {n!r} has no unit here"))
        out.append(Column(n, unit, meaning, n in optional))
    for n in described:
        if n not in names:
            _PROBLEMS.append((where, f"column {n!r} is described here but not written ({source or 'the code'})"))
    for n in optional - set(names):
        _PROBLEMS.append((where, f"optional column {n!r} is not a column"))
    return out


def _default(func: Callable[..., object], name: str) -> object:
    """A keyword's default (the settings the commands run with)."""
    return inspect.signature(func).parameters[name].default


_DS = DetectSettings()
_WINDOW_DEG = _default(level_table, "window_deg")
_HOP_DEG = _default(level_table, "hop_deg")
_BAND = f"{_DS.band[0]:g}-{_DS.band[1]:g} Hz"

# ----------------------------------------------------------------------------- the events schema
_SCHEMA_MEANINGS: dict[str, str] = {
    "cycle": "engine cycle, floor(unwrapped crank angle / 720); cycle 0 is the cycle the recording starts in",
    "time_s": "onset in the recording's time (predicted events: placed on the recording's cycles by their angle)",
    "crank_deg": "onset angle within `cycle`, in [0, 720); 0 = firing TDC",
    "channel": "channel (detected), model trace (predicted) or empty",
    "side": "`TS`, `ATS`, `both` (a reference valve event heard on both sides) or empty (not attributed)",
    "peak_freq_hz": "frequency of the CWT power maximum (seed 004 eqs 18-19)",
    "power_db": "peak level; its reference is in `power_ref`",
    "snr_db": "peak over the noise of the channel",
    "duration_ms": "duration of the event (see each table)",
    "label": "`slap`, `valve-coincident`, ...",
    "source": "`detected`, `predicted` or `reference`",
    "method": "how the event was found",
    "power_ref": "what `power_db` is relative to (e.g. `1e-06 m/s^2`)",
    "crank_deg_unwrapped": "`720 cycle + crank_deg`",
}

#: The columns every events table starts with (slapsig.events.schema).
SCHEMA: list[Column] = _columns(
    "events schema", SCHEMA_COLUMNS, _SCHEMA_MEANINGS, units=COLUMN_UNITS, source="slapsig.events.schema"
)

# ----------------------------------------------------------------------------- analyse
_DETECTED: dict[str, str | tuple[str, str]] = {
    "cycle": "engine cycle, floor(unwrapped crank angle / 720); cycle 0 is the cycle the recording starts in",
    "time_s": "onset, recording time (a microphone's onset moved back by its acoustic delay)",
    "crank_deg": "onset angle within `cycle`, in [0, 720); 0 = firing TDC",
    "channel": "the accelerometer with the largest `z` (a microphone where there is no accelerometer)",
    "side": "`TS` or `ATS` (see `attribution`), empty when ambiguous",
    "peak_freq_hz": "frequency of the CWT band-power maximum 0.5 ms after the onset (class events: of the class's "
    "cycle average)",
    "power_db": "in-band (band-passed) peak on `channel`, 20 log10(peak / `power_ref`)",
    "snr_db": "that peak over the channel's in-band noise RMS, 20 log10",
    "duration_ms": "from the onset until the squared envelope of the band-passed signal falls 20 dB below its "
    "maximum (within 20 ms; class events: of the class's cycle average)",
    "label": f"`valve-coincident` (within {_DS.valve_tolerance_deg:g} deg of a valve event and heard alike on both "
    f"sides, |`ratio_db`| <= {_DS.valve_max_ratio_db:g} dB) or `slap`",
    "source": "`detected`",
    "method": "`class` (a cycle-synchronous class fitted in this cycle) or `free` (a free trigger pick)",
    "power_ref": "ISO 1683 reference of the channel's role: `1e-06 m/s^2` (accelerometer), `2e-05 Pa` (microphone)",
    "crank_deg_unwrapped": "`720 cycle + crank_deg`",
    "event": ("-", "row number (0, 1, ...; `event` of detections.csv)"),
    "valve": ("-", f"nearest valve event (IVO, IVC, EVO, EVC) within {_DS.valve_tolerance_deg:g} deg, else empty"),
    "attribution": (
        "-",
        "how the side was decided: `power` (accelerometer levels differ by at least "
        f"{_DS.power_margin_db:g} dB), `arrival` (first arrival), `microphones` or `ambiguous`",
    ),
    "ratio_db": ("dB", "TS over ATS accelerometer level the side was decided from (empty without both sides)"),
    "z": (
        "-",
        "detection statistic: class events the fitted amplitude over its noise (standard deviations), free picks "
        "the smoothed squared prediction error at its maximum (noise variances)",
    ),
    "n_channels": ("-", "channels that saw the event"),
    "channels": ("-", "those channels in arrival order, `;`-joined"),
    "klass": ("-", "the event's class (0, 1, ...), -1 for free picks"),
    "cluster": ("-", "its repeatability cluster (`cluster` of clusters.csv), -1 where the angle is unknown"),
}

_DETECTIONS = {
    "channel": ("-", "the channel"),
    "role": ("-", "its role: `acceleration` or `sound_pressure`"),
    "sensor_side": ("-", "the side it sits on (`TS`, `ATS`; channel map), or empty"),
    "time_s": ("s", "onset on this channel: the class onset of the cycle (class events) or its own pick (free)"),
    "crank_deg": ("deg", "that onset's angle within `cycle`, [0, 720)"),
    "cycle": ("-", "engine cycle of that onset"),
    "amplitude": ("m/s^2 or Pa", "in-band peak of the event on this channel, in the channel's SI unit"),
    "snr_db": ("dB", "that peak over the channel's in-band noise RMS, 20 log10"),
    "z": ("-", "this channel's detection statistic (as `z` of events.csv)"),
    "method": ("-", "the event's method: `class` or `free`"),
    "klass": ("-", "the event's class, -1 for free picks"),
    "event": ("-", "the event (`event` of events.csv)"),
}

_CLUSTERS = {
    "cluster": ("-", "number, in order of `mean_deg`"),
    "side": ("-", "the side of its events (`TS`, `ATS`, or empty: not attributed)"),
    "mean_deg": ("deg", "circular mean of its events' angles in the cycle, 0 = firing TDC"),
    "spread_deg": ("deg", "circular standard deviation of those angles"),
    "n_events": ("-", "events in the cluster"),
    "n_cycles_present": ("-", "complete cycles holding at least one of them"),
    "fraction_of_cycles": ("-", "`n_cycles_present` / complete cycles"),
    "label": ("-", "the most frequent label of its events"),
}

_CYCLES = {
    "cycle": ("-", "complete engine cycle (720 deg from its firing TDC)"),
    "t_start_s": ("s", "time of its firing TDC"),
    "t_end_s": ("s", "time of the next firing TDC"),
    "mean_rpm": ("rpm", "mean crank speed, 120 / (`t_end_s` - `t_start_s`)"),
    "peak_pressure_pa": (
        "Pa",
        f"peak cylinder pressure of the samples within {PEAK_WINDOW_DEG[0]:g}..{PEAK_WINDOW_DEG[1]:g} deg of its "
        "firing TDC, pegged where asked (empty without pressure)",
    ),
    "peak_pressure_deg": ("deg", "its angle from firing TDC (in [0, 720) of the cycle when firing TDC is unknown)"),
    "imep_gross_pa": ("Pa", "gross IMEP: p dV over compression and power strokes / swept volume (needs an engine)"),
    "imep_net_pa": ("Pa", "net IMEP: p dV over the whole cycle / swept volume (needs an engine)"),
    # slapsig.analysis.Analysis.cycles_table
    "events_ts": ("-", "detected events (every label) attributed to TS in the cycle"),
    "events_ats": ("-", "the same on ATS"),
    "events_no_side": ("-", "detected events without a side"),
    "events_total": ("-", "all detected events in the cycle"),
}
_EVENT_COUNTS = ("events_ts", "events_ats", "events_no_side", "events_total")

_LEVEL_UNIT = "dB re 20 uPa (microphone) or dB re 1 um/s^2 (accelerometer)"
_LEVELS = [
    Column("crank_deg", "deg", f"window centre, unwrapped crank angle (every {_HOP_DEG:g} deg)"),
    Column("time_s", "s", "time of the window's middle sample"),
    Column(
        "<channel>_raw_db",
        _LEVEL_UNIT,
        f"level 10 log10(mean(x^2) / ref^2) of the calibrated signal over the {_WINDOW_DEG:g} deg window; the "
        "microphones, or the accelerometers when there is none",
    ),
    Column("<channel>_filtered_db", _LEVEL_UNIT, f"the same of the band-passed signal (`--band`, default {_BAND})"),
]

_ANALYSE = {
    "events.csv": Table(
        "detected event",
        _columns("analyse/events.csv", EVENT_COLUMNS, _DETECTED, units=COLUMN_UNITS, source="EVENT_COLUMNS"),
    ),
    "detections.csv": Table(
        "channel that saw an event (its own detection)",
        _columns("analyse/detections.csv", DETECTION_COLUMNS, _DETECTIONS, source="DETECTION_COLUMNS"),
    ),
    "clusters.csv": Table(
        f"recurring event: events of one side whose angles in the cycle lie within {_DS.cluster_gap_deg:g} deg "
        "of their neighbours",
        _columns("analyse/clusters.csv", CLUSTER_COLUMNS, _CLUSTERS, source="CLUSTER_COLUMNS"),
    ),
    "cycles.csv": Table(
        "complete engine cycle",
        _columns("analyse/cycles.csv", [*CYCLE_COLUMNS, *_EVENT_COUNTS], _CYCLES, source="CYCLE_COLUMNS"),
    ),
    "levels.csv": Table(f"{_WINDOW_DEG:g} deg window of the level histories", _LEVELS),
}

# ----------------------------------------------------------------------------- validate
#: model_traces.csv columns every mode writes (the others only where the meaning says).
_VALIDATE_TRACES_ALWAYS = ("crank_deg", "time_s", "pressure_pa", "gas_force_n", "side_force_qs_n")


def _validate_table(name: str) -> list[Column]:
    out = []
    for n, u, m in VALIDATE_COLUMNS[name]:
        out.append(Column(n, u, m, name == "model_traces.csv" and n not in _VALIDATE_TRACES_ALWAYS))
    return out


_VALIDATE_ROWS = {
    "events.csv": "detected (every label) or predicted event of the complete cycles compared",
    "matches.csv": f"matched pair (detected, predicted), one-to-one within `--tolerance` (default "
    f"{DEFAULT_TOLERANCE_DEG:g} deg), side-aware",
    "classes.csv": "predicted event class (an event of the model's reference cycle)",
    "cycles.csv": "complete engine cycle compared",
    "band_power.csv": "crank-angle bin of the ensemble average over the complete cycles",
    "spl.csv": "crank-angle window of the ensemble average over the complete cycles",
    "model_traces.csv": "sample of the model's reference cycle",
}
_VALIDATE = {
    name: Table(
        _VALIDATE_ROWS.get(name, "?"),
        _validate_table(name),
        "optional columns: only the modes that compute them write them"
        if any(c.optional for c in _validate_table(name))
        else "",
    )
    for name in VALIDATE_COLUMNS
}
for _name in set(VALIDATE_COLUMNS) ^ set(_VALIDATE_ROWS):
    _PROBLEMS.append((f"validate/{_name}", "a table without a row description, or a description of no table"))

# ----------------------------------------------------------------------------- score
_SCORE = {
    "matches.csv": Table(
        f"matched pair (event, reference event), one-to-one within `--tolerance` (default "
        f"{DEFAULT_TOLERANCE_DEG:g} deg); side-aware with `--by-side`",
        [
            Column("index_a", "-", "row of the event in the events table (first argument), 0-based"),
            Column("index_b", "-", "row of the reference event (second argument; JSON: position in its list)"),
            Column("cycle", "-", "engine cycle of the reference event"),
            Column("crank_deg_a", "deg", "the event's angle in its cycle, [0, 720)"),
            Column("crank_deg_b", "deg", "the reference event's angle in its cycle"),
            Column("error_deg", "deg", "event minus reference event, unwrapped angle"),
            Column("error_ms", "ms", "event minus reference event time (empty unless both tables have `time_s`)"),
            Column("side_a", "-", "side of the event"),
            Column("side_b", "-", "side of the reference event"),
            Column("stroke", "-", "stroke of the reference event: power, exhaust, intake, compression (from 0 deg)"),
        ],
        "the two tables are read as events tables (the events schema above): `cycle` and `crank_deg`, or "
        "`crank_deg_unwrapped`; `side`, `time_s`, `snr_db`, `label` or `kind` where present",
    ),
}

# ----------------------------------------------------------------------------- simulate
_TRACES = {
    "time_s": ("s", "time of the run, 0 at its first row"),
    "crank_deg": ("deg", "unwrapped crank angle, 0 = firing TDC of cycle 0"),
    "cycle": ("-", "engine cycle, floor(`crank_deg` / 720)"),
    "pressure_pa": ("Pa", "cylinder pressure driving the model (absolute)"),
    "side_force_qs_n": ("N", "quasi-static side force on the piston (seed 004 eq 1), + towards TS"),
    "side_force_n": ("N", "transient: film forces on the liner, TS minus ATS, + towards TS"),
    "gas_force_n": ("N", "gas force on the crown, (p - crankcase pressure) x bore area (seed 000 eq 4.21)"),
    "e_t_m": ("m", "lumped, transient: eccentricity of the skirt top, + towards TS (lumped: relative to the liner)"),
    "e_b_m": ("m", "lumped, transient: eccentricity of the skirt bottom, + towards TS"),
    "e_t_dot_m_s": ("m/s", "lumped, transient: velocity of `e_t_m`"),
    "e_b_dot_m_s": ("m/s", "lumped, transient: velocity of `e_b_m`"),
    "tilt_rad": ("rad", "lumped, transient: piston tilt, + with the skirt top towards TS"),
    "h_min_ts_m": ("m", "transient: minimum film thickness on the TS skirt pad"),
    "h_min_ats_m": ("m", "transient: minimum film thickness on the ATS skirt pad"),
    "f_hyd_ts_n": ("N", "transient: film force on the TS wall (>= 0)"),
    "f_hyd_ats_n": ("N", "transient: film force on the ATS wall (>= 0)"),
    "squeeze_velocity_ts_m_s": ("m/s", "transient: -dh/dt at the TS film's minimum, + while the skirt approaches"),
    "squeeze_velocity_ats_m_s": ("m/s", "transient: the same on ATS"),
    "energy_ts_j": ("J", "transient: energy passed through the TS film since the previous row (seed 004 eq 7)"),
    "energy_ats_j": ("J", "transient: the same on ATS"),
    "impact_power_ts_w": ("W", "transient: impact power P_v, that energy over the row interval (seed 004 eq 10)"),
    "impact_power_ats_w": ("W", "transient: the same on ATS"),
    "impedance_ts_n_s_m": (
        "N s/m",
        "transient: impact impedance of the TS side for which eq 13 holds (seed 004 eqs 10, 14); empty where "
        "nothing radiates",
    ),
    "impedance_ats_n_s_m": ("N s/m", "transient: the same on ATS"),
    "attenuation_ts": ("-", "transient: structural attenuation P_a / P_v, TS (seed 004 eqs 8, 13)"),
    "attenuation_ats": ("-", "transient: the same on ATS"),
    "lw_ts_db": ("dB re 1 pW", "transient: sound power level of the TS source (seed 004 eq 15)"),
    "lw_ats_db": ("dB re 1 pW", "transient: the same of the ATS source"),
    "spl_ts_db": (
        "dB re 20 uPa",
        "transient: SPL of the TS source at the spec's microphone distance (seed 004 eq 16)",
    ),
    "spl_ats_db": ("dB re 20 uPa", "transient: the same of the ATS source"),
    "block_accel_ts_m_s2": ("m/s^2", "lumped: block acceleration as the TS sensor reads it (its outward normal)"),
    "block_accel_ats_m_s2": ("m/s^2", "lumped: the same as the ATS sensor reads it (the opposite sign)"),
    "contact_force_ts_n": ("N", "lumped: contact force of the piston on the TS wall (>= 0)"),
    "contact_force_ats_n": ("N", "lumped: contact force of the piston on the ATS wall (>= 0)"),
    "predicted_signal_ts": (
        "Pa",
        "transient: predicted microphone pressure of the TS source (random-phase impulses with the predicted "
        "mean-square envelope through assumed block/air modes)",
    ),
    "predicted_signal_ats": ("Pa", "transient: the same of the ATS source"),
}
#: traces.csv columns every mode writes (model.simulation.quasi_static_traces).
_TRACES_ALWAYS = ("time_s", "crank_deg", "cycle", "pressure_pa", "gas_force_n", "side_force_qs_n")

_PREDICTED: dict[str, str | tuple[str, str]] = {
    "cycle": "engine cycle of the event, floor(unwrapped angle / 720)",
    "time_s": "time of the event from the start of the run (`time_s` of simulate's traces.csv)",
    "crank_deg": "angle within `cycle`, in [0, 720); 0 = firing TDC",
    "channel": "the traces column of the primary method (`lumped` for impacts)",
    "side": "`TS` or `ATS`: the wall the piston slaps",
    "peak_freq_hz": "empty (the model gives no spectrum per event)",
    "power_db": f"transient: peak sound power level Lw of the event's side within +-{POWER_WINDOW_DEG:g} deg "
    "(dB re 1 pW, `power_ref`); empty in the other modes",
    "snr_db": "empty (no noise in a model)",
    "duration_ms": "contact duration (lumped impacts), else empty",
    "label": "`slap`",
    "source": "`predicted`",
    "method": "the primary method: the first of " + ", ".join(PRIORITY) + " that found it",
    "power_ref": "reference of `power_db`, or empty",
    "crank_deg_unwrapped": "`720 cycle + crank_deg`",
    "methods": ("-", f"every method that found it within {MERGE_TOL_DEG:g} deg on its side, `; `-joined"),
}
_PREDICTED_COLUMNS = _columns(
    "simulate/predicted_events.csv",
    MODEL_EVENT_COLUMNS,
    _PREDICTED,
    units=COLUMN_UNITS,
    source="model.slap_events.EVENT_COLUMNS",
)

_IMPACTS = [
    Column("cycle", "-", "engine cycle of the contact, floor(`crank_deg` / 720)"),
    Column("time_s", "s", "contact onset, the run's time"),
    Column("crank_deg", "deg", "unwrapped crank angle of the onset"),
    Column("side", "-", "`TS` or `ATS`: the wall touched"),
    Column("location", "-", "`top` or `bottom` of the skirt"),
    Column("impact_velocity_m_s", "m/s", "speed of the contact point towards the wall at onset"),
    Column("duration_s", "s", "time in contact (to the end of the run when still in contact there)"),
    Column("peak_force_n", "N", "largest contact force"),
    Column("restitution", "-", "rebound over approach speed (empty when still in contact at the end)"),
    Column("primary", "-", "`True` for a slap (the first contact after crossing the clearance), `False` for rebounds"),
]

_SIMULATE = {
    "traces.csv": Table(
        "output sample of the run",
        _columns(
            "simulate/traces.csv",
            MODEL_TRACE_COLUMNS,
            _TRACES,
            optional=[c for c in MODEL_TRACE_COLUMNS if c not in _TRACES_ALWAYS],
            source="model.result.TRACE_COLUMNS",
        ),
        "optional columns: written by the modes their meaning names (`--mode`)",
    ),
    "predicted_events.csv": Table(
        "predicted slap (near-duplicates found by several methods merged)", _PREDICTED_COLUMNS
    ),
    "impacts.csv": Table(
        "contact of the skirt top or bottom with a wall",
        _IMPACTS,
        "lumped mode only",
    ),
}

# ----------------------------------------------------------------------------- simulate --sweep
_SWEEP = {
    "mode": ("-", "`quasi-static`, `lumped` or `transient`"),
    "cycles": ("-", "engine cycles run"),
    "speed_rpm": ("rpm", "crank speed"),
    "torque_nm": ("N m", "brake torque that set the pressure (empty: the spec's or the settings' pressure)"),
    "imep_net_pa": ("Pa", "net IMEP of the pressure used (mean over its cycles)"),
    "peak_pressure_pa": ("Pa", "peak cylinder pressure (mean over its cycles)"),
    "side_force_max_ts_n": ("N", "largest quasi-static side force towards TS"),
    "side_force_max_ats_n": ("N", "largest quasi-static side force towards ATS"),
    "slap_method": (
        "-",
        "the method of the next two columns: impact (lumped), lateral-force reversal (quasi-static) or (transient)",
    ),
    "slaps_ts_per_cycle": ("-", "predicted events onto TS per cycle that `slap_method` found (alone or merged)"),
    "slaps_ats_per_cycle": ("-", "the same onto ATS"),
    "events_per_cycle": ("-", "predicted events per cycle, every method (near-duplicates merged)"),
    "impact_velocity_max_m_s": ("m/s", "lumped: largest impact speed"),
    "block_accel_max_m_s2": ("m/s^2", "lumped: largest block acceleration magnitude"),
    "block_accel_db": ("dB re 1 um/s^2", "lumped: level of the block acceleration over the run"),
    "spl_ts_db": ("dB re 20 uPa", "transient: energy-average SPL of the TS source at the microphone (eq 16)"),
    "spl_ats_db": ("dB re 20 uPa", "transient: the same of the ATS source"),
    "spl_db": ("dB re 20 uPa", "transient: both sources at one microphone (seed 004 eq 17)"),
}
_SWEEP_TABLES = {
    "sweep.csv": Table(
        "case of the sweep",
        [
            Column("case", "-", "number of the case (0, 1, ...: cases as listed, then the grid, last key fastest)"),
            Column("name", "-", "the case's name and grid point"),
            Column("status", "-", "`ok` or `error`"),
            Column("error", "-", "the one-line error of a failed case, else empty"),
            Column("<key>", "SI", "its value in the case, SI as the spec holds it (m, K, kg, ...); not rpm or torque"),
            *_columns("simulate --sweep/sweep.csv", SWEEP_RESULT_COLUMNS, _SWEEP, source="RESULT_COLUMNS"),
        ],
        "an empty field is NaN: a value the mode does not compute, or a failed case",
    ),
    "events.csv": Table(
        "predicted event of a case",
        [Column("case", "-", "the case (`case` of sweep.csv)"), *_PREDICTED_COLUMNS],
        "the columns after `case` are those of simulate's predicted_events.csv",
    ),
}

# ----------------------------------------------------------------------------- mobility
_KIND_UNITS = ", ".join(f"{UNITS[k]} ({k})" for k in KINDS)
_MOBILITY = {
    "frf.csv": Table(
        "frequency line of the FRF",
        [
            Column("freq_hz", "Hz", "frequency"),
            Column("<kind>_re", _KIND_UNITS, "real part of the FRF as estimated, of the response's kind"),
            Column("<kind>_im", _KIND_UNITS, "its imaginary part"),
            Column("mobility_re", UNITS["mobility"], "real part of the mobility (velocity over force)"),
            Column("mobility_im", UNITS["mobility"], "imaginary part of the mobility"),
            Column("mobility_abs", UNITS["mobility"], "magnitude of the mobility"),
            Column("mobility_phase_deg", "deg", "phase of the mobility"),
            Column("coherence", "-", "ordinary coherence (empty for an FRF file without it)"),
            Column(
                "random_error",
                "-",
                "normalised random error of the magnitude (Bendat & Piersol 2010, 9.3); empty below 2 averages",
            ),
            Column("fit_mobility_re", UNITS["mobility"], "real part of the fitted model's mobility, in its band"),
            Column("fit_mobility_im", UNITS["mobility"], "imaginary part of it (empty outside the band, or modes)"),
        ],
        "with an exponential window the values are the FRF at s = sigma_w + j omega (mobility.json)",
    ),
    "hits.csv": Table(
        "impact detected on the force channel",
        [
            Column("hit", "-", "running number, 1-based over all records"),
            Column("record", "-", "which input file, 0-based"),
            Column("time_s", "s", "threshold crossing, from the start of its record"),
            Column("peak_force_n", "N", "force at the peak (signed)"),
            Column("width_ms", "ms", "time above the threshold"),
            Column("accepted", "-", "`True` when the hit is in the FRF"),
            Column("reason", "-", "why it was rejected (double hit, clipping, record overrun), else empty"),
        ],
        "time records with `--method hits` (the default) only",
    ),
    "modes.csv": Table(
        "mode, fitted peak by peak",
        [
            Column("mode", "-", "number, 1-based, in order of frequency"),
            Column("peak_hz", "Hz", "the peak of the mobility magnitude it was fitted around"),
            Column("freq_hz", "Hz", "undamped natural frequency of the fitted mode (window corrected)"),
            Column("damping_ratio", "-", "its damping ratio (window corrected)"),
            Column("modal_mass_kg", "kg", "modal mass at this point, negative for a negative modal constant"),
            Column("nrmse", "-", "rms of |fitted - measured| / |measured| in the mode's band"),
            Column("error", "-", "why the mode could not be fitted, else empty"),
        ],
        "`--model modes` only",
    ),
}

# ----------------------------------------------------------------------------- batch
_BATCH = {
    "recording": ("-", "the recording's path as the glob matched it"),
    "folder": ("-", "its report folder, relative to the batch folder"),
    "status": ("-", "`ok`, `skipped` (up to date, not recomputed) or `error`"),
    "error": ("-", "the one-line error of a failed recording, else empty"),
    "sha256": ("-", "SHA-256 of the recording file"),
    "engine": ("-", "engine spec used (empty: none, no valve labels)"),
    "duration_s": ("s", "length of the recording"),
    "n_cycles": ("-", "complete engine cycles (720 deg)"),
    "speed_rpm": ("rpm", "mean crank speed measured (encoder or pressure)"),
    "nominal_speed_rpm": ("rpm", "speed the channel map or file states"),
    "torque_nm": ("N m", "brake torque the channel map or file states (the load)"),
    "imep_net_pa": ("Pa", "net IMEP from the cylinder pressure, mean over cycles"),
    "peak_pressure_pa": ("Pa", "peak cylinder pressure, mean over cycles"),
    "events_per_cycle_ts": ("-", "detected events on TS per complete cycle"),
    "events_per_cycle_ats": ("-", "detected events on ATS per complete cycle"),
    "events_per_cycle": ("-", "all detected events (TS, ATS, no side) per complete cycle"),
    "verdict": ("-", "the validation's verdict (`agrees`, `partly`, `disagrees`, ...; its index.html says why)"),
    "f1": ("-", "F1 of the detected against the predicted events (matched as in validate's matches.csv)"),
    "explained": ("-", "share of the detected slaps that a predicted event explains"),
    "spl_ts_db": ("dB re 20 uPa", "measured band-passed SPL at the TS microphone(s) (energy mean of several)"),
    "spl_ats_db": ("dB re 20 uPa", "the same at the ATS microphone(s)"),
    "spl_predicted_ts_db": (
        "dB re 20 uPa",
        "the model's band-passed SPL at the TS microphone(s), uncalibrated (empty: quasi-static, lumped)",
    ),
    "spl_predicted_ats_db": ("dB re 20 uPa", "the same at the ATS microphone(s)"),
    "n_warnings": ("-", "warnings of the validation (listed in its summary.json)"),
}
_BATCH_EVENTS = {"recording": ("-", "the recording (`recording` of batch.csv)"), **_CLUSTERS}
_BATCH_EVENTS["cluster"] = ("-", "number of the recurring event in the recording (its clusters of analyse)")
_BATCH_TABLES = {
    "batch.csv": Table(
        "recording, sorted by path",
        _columns("batch/batch.csv", BATCH_COLUMNS, _BATCH, source="slapsig.batch.task.COLUMNS"),
        "each recording's folder `<folder>/` holds the files of `slapsig validate` (above); an empty field is NaN",
    ),
    "batch_events.csv": Table(
        "recurring event of a recording (its clusters.csv row)",
        _columns(
            "batch/batch_events.csv",
            ["recording", *BATCH_CLUSTER_COLUMNS],
            {k: v for k, v in _BATCH_EVENTS.items() if k in ("recording", *BATCH_CLUSTER_COLUMNS)},
            source="slapsig.batch.task.CLUSTER_COLUMNS",
        ),
    ),
}

#: Command -> file -> :class:`Table`, in the order of docs/columns.md.
TABLES: dict[str, dict[str, Table]] = {
    "analyse": _ANALYSE,
    "validate": _VALIDATE,
    "score": _SCORE,
    "simulate": _SIMULATE,
    "simulate --sweep": _SWEEP_TABLES,
    "mobility": _MOBILITY,
    "batch": _BATCH_TABLES,
}

#: Command -> file -> columns: the column dictionary.
DICTIONARY: dict[str, dict[str, list[Column]]] = {
    cmd: {name: t.columns for name, t in files.items()} for cmd, files in TABLES.items()
}


def problems() -> list[str]:
    """Columns of the code without unit and meaning here, descriptions of
    columns the code does not write, and unknown placeholders (empty when
    the dictionary is whole)."""
    out = [f"{where}: {what}" for where, what in _PROBLEMS]
    for cmd, files in TABLES.items():
        for name, t in files.items():
            for c in t.columns:
                for p in re.findall(r"<(\w+)>", c.name):
                    if p not in PLACEHOLDERS:
                        out.append(f"{cmd}/{name}: column {c.name!r}: unknown placeholder <{p}>")
                if not c.unit or not c.meaning:
                    out.append(f"{cmd}/{name}: column {c.name!r} without unit or meaning")
    return out


# ----------------------------------------------------------------------------- Markdown
_INTRO = """\
# Column dictionary

<!-- Generated from slapsig/columns.py by `python -m slapsig.columns > docs/columns.md`; edit that module,
     not this file (tests/test_columns.py checks that they agree). -->

Every CSV table slapsig writes, per command and file: each column's name,
unit and meaning. Conventions (docs/design.md):

- Units are SI; `-` for none (counts, ratios, text, flags). Crank angles are
  in deg with 0 = firing TDC and a cycle of 720 deg (`crank_deg` within the
  cycle, in [0, 720), unless said unwrapped), speeds in rpm, and columns
  named `_ms` in ms. Levels name their reference (dB re 20 uPa sound
  pressure, dB re 1 um/s^2 acceleration, dB re 1 pW sound power; ISO 1683);
  a dB without reference is a ratio of two levels.
- TS is the thrust side, ATS the anti-thrust side; lateral forces and
  eccentricities are positive towards TS.
- An empty field is NaN (or no text).
- *optional* columns are written only where their meaning says.
- A name in angle brackets is one column per instance:
"""


def _cell(text: str) -> str:
    """Text for a table cell: pipes escaped, placeholders outside code spans
    in code (else Markdown takes ``<ch>`` for a tag)."""
    parts = text.split("`")
    parts = [re.sub(r"<(\w+)>", r"`<\1>`", p) if i % 2 == 0 else p for i, p in enumerate(parts)]
    return "`".join(parts).replace("|", "\\|")


def _table_md(name: str, t: Table) -> list[str]:
    lines = [f"### `{name}`", "", f"One row per {t.row}." + (f" Note: {t.note}." if t.note else ""), ""]
    lines += ["| column | unit | meaning |", "|---|---|---|"]
    for c in t.columns:
        opt = " *(optional)*" if c.optional else ""
        lines.append(f"| `{_cell(c.name)}`{opt} | {_cell(c.unit)} | {_cell(c.meaning)} |")
    return lines + [""]


def markdown() -> str:
    """docs/columns.md: the events schema, then a section per command with a table per file."""
    lines = [_INTRO.rstrip("\n")]
    lines += [f"  `<{p}>` {meaning}." for p, (_, meaning) in PLACEHOLDERS.items()]
    lines += [
        "",
        "## The events schema",
        "",
        "Every events table starts with these columns, in this order (slapsig.events.schema): the",
        "events.csv of `analyse`, `validate` and `simulate --sweep`, `simulate`'s predicted_events.csv,",
        "and the tables `score` reads. Each table below says what its events' columns hold.",
        "",
        "| column | unit | meaning |",
        "|---|---|---|",
    ]
    lines += [f"| `{c.name}` | {_cell(c.unit)} | {_cell(c.meaning)} |" for c in SCHEMA]
    lines.append("")
    for cmd, files in TABLES.items():
        lines += [f"## `slapsig {cmd}`", ""]
        for name, t in files.items():
            lines += _table_md(name, t)
    return "\n".join(lines).rstrip("\n") + "\n"


if __name__ == "__main__":
    sys.stdout.write(markdown())
