"""Pegging from the command line and the channel map, and unpegged pressure flagged."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from io_helpers import write_tdms
from synth_engine import GEOMETRY, Motion, engine_recording, fired_pressure

from slapsig.cli import main
from slapsig.crank.angle import crank_angle
from slapsig.errors import ChannelMapError, DataWarning, SignalError
from slapsig.io.channelmap import channel_map_from_dict
from slapsig.io.recording import PegInfo

P_INTAKE = 0.9e5  # the synthetic cycle's intake pressure (synth_engine.fired_pressure)


class _Offset:
    """The synthetic fired cycle as a charge amplifier gives it: plus an offset, and a drift per second."""

    def __init__(self, offset_pa: float, drift_pa_s: float = 0.0, motion: Motion | None = None):
        self.offset, self.drift, self.motion = offset_pa, drift_pa_s, motion

    def at(self, crank_deg):
        p = fired_pressure(crank_deg, gamma=1.33)
        t = np.asarray(crank_deg) / (6.0 * 3000.0)  # about the time at 3000 rpm
        return p + self.offset + self.drift * t


def _rec(offset_pa: float, drift: float = 0.0, peg: PegInfo | None = None, absolute: bool = False):
    rec, crank = engine_recording(
        Motion(3000.0), tdc_offset_deg=210.0, pressure=_Offset(offset_pa, drift), duration_s=0.6
    )
    if peg is not None or absolute:
        import dataclasses

        from slapsig import Channel

        chans = []
        for c in rec:
            if c.role == "cylinder_pressure":
                c = c.replace(peg=peg)
                if absolute:  # a piezo-resistive transducer beside the piezo: the true pressure
                    t = c.times()
                    chans.append(Channel.from_array(fired_pressure(crank(t), gamma=1.33), c.fs, "p_abs", unit="Pa"))
            chans.append(c)
        rec = dataclasses.replace(rec, channels=tuple(chans))
    return rec


def _ca(rec, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ca = crank_angle(rec, spec=GEOMETRY, **kw)
    return ca, [str(m.message) for m in w if issubclass(m.category, DataWarning)]


TRUE_PEAK = float(np.max(fired_pressure(np.arange(-30, 60, 0.01), gamma=1.33)))


def test_unpegged_pressure_is_flagged():
    ca, notes = _ca(_rec(57e5))  # a trace whose minimum is 58 bar
    assert ca.pegging.method == "none" and ca.pegging.unpegged
    assert ca.pegging.intake_level_pa == pytest.approx(P_INTAKE + 57e5, rel=1e-3)
    assert any("looks unpegged: its level near intake BDC is 57.9 bar" in n and "--peg" in n for n in notes)
    ca, notes = _ca(_rec(0.0))  # an absolute trace
    assert not ca.pegging.unpegged and not notes


@pytest.mark.parametrize(
    "method, peg, absolute",
    [
        ("intake", PegInfo("intake", intake_pressure_pa=P_INTAKE), False),
        ("polytropic", PegInfo("polytropic", exponent=1.33), False),
        ("absolute", PegInfo("absolute", channel="p_abs"), True),
    ],
)
def test_pegging_recovers_the_absolute_pressure(method, peg, absolute):
    rec = _rec(-3.2e5, drift=2e5, peg=peg, absolute=absolute)  # offset and a drift of 0.12 bar per cycle
    ca, notes = _ca(rec)
    assert ca.pegging.method == method and not ca.pegging.unpegged and not notes
    tab = ca.cycles
    # each cycle pegged on its own, the offset interpolated between cycles: the drift (2 bar/s, 0.08 bar per
    # cycle) is gone too
    np.testing.assert_allclose(tab["peak_pressure_pa"], TRUE_PEAK, atol=0.01e5)
    assert ca.pegging.intake_level_pa == pytest.approx(P_INTAKE, abs=0.05e5)
    pegged = ca.pegging.channel
    assert pegged.name == "pressure" and float(np.min(pegged.data)) > 0.5e5


def test_command_line_option_overrides_the_map_and_needs_what_the_method_needs():
    rec = _rec(-3.2e5, peg=PegInfo("polytropic", exponent=1.33))
    ca, _ = _ca(rec, peg="intake")
    assert ca.pegging.method == "intake" and "intake pressure assumed 101325 Pa" in " ".join(ca.warnings)
    with pytest.raises(SignalError, match="absolute pegging needs the absolute transducer's channel"):
        _ca(rec, peg="absolute")
    with pytest.raises(SignalError, match="polytropic pegging needs the engine's geometry"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        crank_angle(rec, peg="polytropic")


@pytest.mark.parametrize(
    "table, match",
    [
        ({"role": "acceleration", "peg": "intake"}, r"peg only apply to role = \"cylinder_pressure\""),
        ({"role": "cylinder_pressure", "peg": "sometimes"}, r"peg = 'sometimes': expected one of 'none', 'intake'"),
        ({"role": "cylinder_pressure", "peg": "absolute"}, r"peg = \"absolute\" needs peg_channel"),
        (
            {"role": "cylinder_pressure", "peg": "intake", "polytropic_exponent": 1.3},
            r"polytropic_exponent do not apply to peg = 'intake'",
        ),
        ({"role": "cylinder_pressure", "peg": "intake", "intake_pressure_pa": 1e12}, r"expected 1000 to 1e\+07 Pa"),
    ],
)
def test_bad_pegging_keys(table, match):
    with pytest.raises(ChannelMapError, match=match):
        channel_map_from_dict({"channels": {"p": {"source": "x", **table}}})


def test_cli_peg_for_info_and_analyse(tmp_path, capsys):
    rec = _rec(57e5)
    groups = {"G": {c.name: (c.data, {"wf_increment": 1.0 / c.fs, "wf_start_offset": c.t0}) for c in rec}}
    path = write_tdms(tmp_path / "run.tdms", groups)
    cmap = tmp_path / "run.toml"
    cmap.write_text(
        '[recording]\nengine = "honda-crf450r"\n'
        '[channels.pressure]\nsource = "G/pressure"\nrole = "cylinder_pressure"\nunit = "Pa"\n'
        'peg = "intake"\nintake_pressure_pa = 90000\n'
        '[channels.encoder]\nsource = "G/encoder"\nrole = "encoder"\npulses_per_rev = 60\ntdc_offset_deg = 210\n'
        '[channels.index]\nsource = "G/index"\nrole = "encoder_index"\n'
        '[channels.acc_ts]\nsource = "G/acc_ts"\nrole = "acceleration"\nside = "TS"\nunit = "m/s^2"\n'
    )
    assert main(["info", str(path), "--channels", str(cmap), "--json"]) == 0
    p = json.loads(capsys.readouterr().out)["pressure"]
    assert p["pegging"] == "intake" and p["unpegged"] is False
    assert p["peak_pressure_pa"] == pytest.approx(TRUE_PEAK, abs=0.05e5)
    assert p["pegging_offset_pa"] == pytest.approx(-57e5, rel=1e-3)
    assert main(["info", str(path), "--channels", str(cmap), "--peg", "none", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["pressure"]["unpegged"] is True and any("looks unpegged" in w for w in s["warnings"])
    out = tmp_path / "out"
    assert main(["analyse", str(path), "--channels", str(cmap), "--out", str(out), "--band", "100", "3000"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pressure"]["pegging"] == "intake" and not summary["pressure"]["unpegged"]
    assert any("peg_pressure" in h for h in summary["history"])
    with pytest.raises(SystemExit):
        main(["info", str(path), "--peg", "sometimes"])
    assert "invalid choice: 'sometimes'" in capsys.readouterr().err
