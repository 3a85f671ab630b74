"""The model's input taken from a recording (slapsig.validate.model_input):
pressure per cycle and speed per angle against a synthetic recording's
truth, pegging refused or done, no pressure channel; and the quasi-static
prediction placed on the recording's cycles."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import slapsig
from model.spec import load_engine
from slapsig.crank.angle import crank_angle
from slapsig.errors import SignalError, ValidationWarning
from slapsig.synthetic import EngineSignalSpec, generate, write_case
from slapsig.validate.model_input import model_input
from slapsig.validate.prediction import predict

SPEC = load_engine("honda-crf450r")


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    spec = EngineSignalSpec(
        rpm=3500.0, duration_s=0.3, seed=5, start_deg=100.0, speed_fluctuation=0.015, firing_fluctuation=0.006
    )
    rec = generate(spec)
    paths = write_case(rec, tmp_path_factory.mktemp("case") / "c")
    return rec, paths


def _read(paths, cmap_text=None, tmp=None):
    cmap = paths["channels"]
    if cmap_text is not None:
        cmap = tmp / "map.toml"
        cmap.write_text(cmap_text)
    r = slapsig.read(paths["recording"], cmap)
    return r, crank_angle(r, spec=SPEC)


def test_pressure_and_speed_per_cycle_equal_the_truth(case):
    truth, paths = case
    rec, ca = _read(paths)
    inp = model_input(rec, ca, SPEC, "honda-crf450r")
    tr = inp.trace
    assert tr.n_cycles == inp.cycles.size == len(ca.cycles) >= 6
    assert inp.pegging["method"] == "as recorded" and inp.pegging["looked_absolute"]
    # the pressure at each grid angle of each cycle: the recorded channel (mains pickup included) at the true
    # crank angle
    ang = 720.0 * inp.cycles[:, None] + tr.crank_deg[None, :]
    p_true = np.interp(ang, truth.crank_deg, truth.calibrated("pressure"))
    err = np.abs(tr.pressure - p_true)
    assert np.median(err) < 0.05e5 and err.max() < 1.5e5  # noise 0.02 bar; 0.2 deg of angle at 2 bar/deg
    # the speed at each angle: the true crank speed there (encoder), fluctuation included
    t = np.arange(truth.n) / truth.fs
    rpm_true = np.interp(ang, truth.crank_deg, np.gradient(truth.crank_deg, t) / 6.0)
    rel = tr.speed_rpm / rpm_true - 1.0  # the encoder's tooth intervals are smoothed: 0.5 % at the sharpest turns
    assert np.sqrt(np.mean(rel**2)) < 2e-3 and np.abs(rel).max() < 7e-3
    fluct_true = float(np.mean((rpm_true.max(axis=1) - rpm_true.min(axis=1)) / rpm_true.mean(axis=1)))
    assert inp.speed_fluctuation == pytest.approx(fluct_true, rel=0.15)
    assert fluct_true > 0.02  # the recording's speed swings, and the model gets it
    # the ensemble average, per angle
    np.testing.assert_allclose(inp.mean.pressure[0], tr.pressure.mean(axis=0))
    np.testing.assert_allclose(inp.mean.speed_rpm[0], tr.speed_rpm.mean(axis=0))
    assert inp.speed_rpm == pytest.approx(3500.0, rel=0.01)
    # per cycle: the peak and the net IMEP of what the model gets
    np.testing.assert_allclose(inp.per_cycle["peak_pressure_pa"], tr.pressure.max(axis=1))
    assert all(4e5 < v < 20e5 for v in inp.per_cycle["imep_net_pa"])


def _with_offset(paths, volts: float) -> str:
    text = paths["channels"].read_text()
    head, sep, rest = text.partition("[channels.pressure]\n")
    return head + sep + f"offset = {volts}\n" + rest


def test_unpegged_pressure_is_refused_or_pegged(case, tmp_path):
    truth, paths = case
    # the charge amplifier's output offset left in: the trace reads 1.2 bar low, below zero at intake BDC
    rec, ca = _read(paths, _with_offset(paths, 0.012), tmp_path)
    with pytest.raises(SignalError, match=r"not absolute \(pegged\).*--peg intake"):
        model_input(rec, ca, SPEC, "honda-crf450r")
    inp = model_input(rec, ca, SPEC, "honda-crf450r", peg="intake")
    assert inp.pegging["method"] == "intake" and not inp.pegging["looked_absolute"]
    # pegged: each cycle moved so that its mean at 540 +- 5 deg is the engine's intake pressure; against the
    # same recording read without the offset, each cycle's shift is the 1.2 bar plus that cycle's difference
    # of its intake-BDC pressure (mains pickup included) from the engine's
    ref = model_input(*_read(paths), SPEC, "honda-crf450r").trace
    bdc = np.abs(ref.crank_deg - 540.0) <= 5.0
    expect = 0.012 / 0.01 * 1e5 + SPEC.operating.intake_pressure - ref.pressure[:, bdc].mean(axis=1)
    np.testing.assert_allclose(inp.pegging["offset_pa"], expect, atol=20.0)
    shift = np.broadcast_to(np.asarray(expect)[:, None] - 1.2e5, ref.pressure.shape)
    np.testing.assert_allclose(inp.trace.pressure - ref.pressure, shift, atol=20.0)
    assert "pegged (intake)" in inp.trace.source
    with pytest.raises(SignalError, match="peg 'guess'"):
        model_input(rec, ca, SPEC, "honda-crf450r", peg="guess")


def test_no_pressure_channel_warns_and_uses_the_synthetic_trace(case):
    _, paths = case
    rec, ca = _read(paths)
    rec = rec.pick([n for n in rec.names if n != "pressure"])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        inp = model_input(rec, ca, SPEC, "honda-crf450r")
    assert inp.trace is None and any(issubclass(x.category, ValidationWarning) for x in w)
    assert "no cylinder-pressure channel" in inp.notes[0]


def test_quasi_static_prediction_on_the_recordings_cycles(case):
    _, paths = case
    rec, ca = _read(paths)
    inp = model_input(rec, ca, SPEC, "honda-crf450r")
    pred = predict(inp, ca, mode="quasi-static")
    ev = pred.events
    assert set(ev["cycle"]) == set(inp.cycles) and set(ev["source"]) == {"predicted"}
    np.testing.assert_allclose(ca.angle(ev["time_s"].to_numpy()), ev["crank_deg_unwrapped"], atol=1e-6)
    # each cycle's own quasi-static reversals recur in every cycle: those at the dead centres (the rod angle's
    # sign change) do not move; the mid-stroke ones move with the cycle's pressure and speed swing
    assert (ev["event_class"] != "").all()
    sp = pred.qs_spread
    assert len(sp) == len(pred.classes) >= 4 and (sp["n_cycles"] == inp.cycles.size).all()
    dead = np.isclose(np.mod(sp["crank_deg"], 180.0), 0.0, atol=0.01) | np.isclose(
        np.mod(sp["crank_deg"], 180.0), 180.0, atol=0.01
    )
    assert dead.sum() >= 3 and (sp.loc[dead, "max_shift_deg"] < 1e-6).all()
    assert (sp.loc[~dead, "max_shift_deg"] > 0.1).all() and (sp.loc[~dead, "max_shift_deg"] < 15.0).all()
