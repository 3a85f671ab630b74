"""Generate the bundled SYNTHETIC demo recording of slapsig.

A made-up 1 s test-cell recording of a single-cylinder Honda CRF450R at a
nominal 3500 rpm / 40 Nm (seed 004's nominal case), sampled at 51.2 kHz and
stored the way a DAQ stores it (every transducer channel in float32 volts,
calibrated by the channel map).  Nothing in it was measured.  Its slap
events come from the bundled transient tribodynamic model:

1. *Model* (:func:`model_events`): the transient model
   (``model.simulation.simulate(mode="transient")``, seed 004's resolution:
   40 x 20 nodes per skirt pad, 5 us steps) of the CRF450R at 3500 rpm on the
   engine spec's synthetic cylinder pressure (60 bar peak), one periodic
   cycle.  Its slaps are its *energy maxima* (seed 000 section 4.9's
   maximum energy transfer; seed 004 eq 7: the energy the film passes to
   the liner), each with the side's peak sound power level Lw within
   +-5 deg (``power_db``).  The loudest gets a peak of
   :data:`PEAK_AMPLITUDE` on the block, the others ``10^((Lw - Lw_max)/20)``
   of it (amplitude as the square root of power).  The table is written as
   ``demo_model_events.csv``.
2. *Recording* (:func:`generate`): ``slapsig.synthetic.generate`` with those
   events given (angle jitter 0.5 deg and +-30 % amplitude from cycle to
   cycle) and the knobs of :data:`SPEC`: five block modes 800-3200 Hz at
   2-5 % damping that ring past the next event, the four valve events at
   the engine's timing, combustion response and combustion noise, knock in
   a tenth of the cycles, test-cell tones (1400 Hz and 2900 Hz), mains
   pickup, broadband noise (in-band SNR 20 dB for the median event), the
   cylinder pressure with 3 % cycle-to-cycle variation (100 mV/bar), microphones 0.5 m
   from the block, a 60-tooth encoder with an index pulse 36 deg after
   firing TDC, speed fluctuating 1 % once per revolution and 0.5 % once per
   cycle.  The true crank angle is stored too (``Truth/crank_angle_deg``,
   deg, not in the channel map) for checking angle decoding.

    python datasets/demo/make_demo.py [OUT_DIR] [--from-model]

writes ``demo.tdms``, ``demo_channels.toml``, ``demo_events.csv`` (ground
truth in the events schema) into OUT_DIR (default: this folder); step 1 is
run with ``--from-model`` (about half a minute), otherwise the bundled
``demo_model_events.csv`` is used, so that the recording depends only on it,
:data:`SEED` and :data:`SPEC` (tests/test_demo_data.py regenerates it, and
checks that today's model still predicts those events).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
SEED = 20261218
ENGINE = "honda-crf450r"
RPM = 3500.0
TORQUE_NM = 40.0
DURATION_S = 1.0
#: seed 004 section 4: 5 us steps; the grid of the model's default
MODEL_SETTINGS = {"grid": (40, 20), "dt": 5e-6}
#: Peak of the loudest slap on the block, m/s^2 (assumed: a few g, as block
#: accelerometers on small engines read; the model gives forces, not this level).
PEAK_AMPLITUDE = 30.0
FILES = {
    "tdms": "demo.tdms",
    "map": "demo_channels.toml",
    "events": "demo_events.csv",
    "model_events": "demo_model_events.csv",
}
MODEL_COLUMNS = ["crank_deg", "side", "amplitude", "power_db", "method", "methods", "channel"]


def spec():
    """The generator's knobs (module docstring)."""
    from slapsig.synthetic import EngineSignalSpec

    return EngineSignalSpec(
        fs=51200.0,
        duration_s=DURATION_S,
        seed=SEED,
        engine=ENGINE,
        start_deg=250.0,
        rpm=RPM,
        speed_fluctuation=0.01,
        firing_fluctuation=0.005,
        angle_jitter_deg=0.5,
        amplitude_variation=0.3,
        n_block_modes=5,
        mode_band_hz=(800.0, 3200.0),
        damping=(0.02, 0.05),
        modes_per_event=(2, 4),
        snr_db=20.0,
        tones=((1400.0, 2.0), (2900.0, 1.0)),
        knock_fraction=0.1,
        cov_imep=0.03,
        mic_distance_m=0.5,
        ppr=60,
        missing_teeth=0,
        tdc_offset_deg=36.0,
        pressure_sensitivity_mv=100.0,  # charge amplifier scaled to 10 V at 100 bar: mains pickup 0.02 bar
    )


def model_events() -> pd.DataFrame:
    """The demo's slaps from the transient model (module docstring, step 1)."""
    from model.simulation import simulate

    # no torque: the pressure is the engine spec's synthetic trace to its 60 bar peak, as the generator's
    res = simulate(ENGINE, RPM, mode="transient", cycles=1, settings=MODEL_SETTINGS)
    ev = res.events
    ev = ev[(ev["cycle"] == 0) & ev["methods"].str.contains("energy maximum")]
    ev = ev.sort_values("crank_deg", kind="stable").reset_index(drop=True)
    amp = PEAK_AMPLITUDE * 10.0 ** ((ev["power_db"] - ev["power_db"].max()) / 20.0)
    out = ev.assign(amplitude=amp)[MODEL_COLUMNS]
    return out


def read_model_events(folder: Path = HERE) -> pd.DataFrame:
    """The bundled ``demo_model_events.csv``."""
    return pd.read_csv(folder / FILES["model_events"], comment="#")


def generate(events: pd.DataFrame | None = None):
    """The recording (module docstring, step 2) from the model's events
    (default the bundled ones)."""
    from slapsig.synthetic import generate as synth

    events = read_model_events() if events is None else events
    return synth(spec(), events=events[["crank_deg", "side", "amplitude"]])


def _map_text(rec) -> str:
    from slapsig.synthetic import channel_map_text

    text = channel_map_text(rec)
    head = (
        "# Channel map of the SYNTHETIC demo recording demo.tdms (made by datasets/demo/make_demo.py with\n"
        "# slapsig.synthetic; its slap events come from the transient model).  Not measured data.\n"
    )
    body = text.split("\n", 2)[2]  # the generator's own two comment lines are replaced by the above
    return head + body.replace(f"speed_rpm = {RPM:g}\n", f"speed_rpm = {RPM:g}\ntorque_nm = {TORQUE_NM:g}\n", 1)


def _events_text(rec, model: pd.DataFrame) -> str:
    ev = rec.events.copy()
    head = (
        "# SYNTHETIC ground truth of datasets/demo/demo.tdms, made by make_demo.py (not measured).\n"
        "# Events schema (slapsig.events.schema) with source = reference; slaps at the transient model's energy\n"
        "# maxima (demo_model_events.csv), valve events at the engine's timing; amplitude: peak on the block on\n"
        "# the event's own side, m/s^2; power_db: peak re 1e-6 m/s^2; snr_db: in-band SNR (slapsig.synthetic).\n"
    )
    return head + ev.to_csv(index=False, float_format="%.10g", lineterminator="\n")


def _model_text(model: pd.DataFrame) -> str:
    head = (
        "# SYNTHETIC demo: the slaps of the transient model (CRF450R, 3500 rpm, 40 Nm, the spec's synthetic\n"
        "# pressure, 40 x 20 nodes, 5 us) that make datasets/demo/demo.tdms (make_demo.py --from-model).\n"
        "# crank_deg: energy maximum in the cycle (deg, 0 = firing TDC); amplitude: the slap's peak on the block,\n"
        "# m/s^2; power_db: the model's peak sound power level Lw re 1 pW within +-5 deg (seed 004 eq 15).\n"
    )
    return head + model.to_csv(index=False, float_format="%.10g", lineterminator="\n")


def _add_truth_angle(tdms: Path, rec) -> None:
    """Append the true crank angle as ``Truth/crank_angle_deg`` (not in the channel map)."""
    from nptdms import ChannelObject, GroupObject, TdmsWriter

    props = {"wf_increment": 1.0 / rec.fs, "wf_start_offset": 0.0, "unit_string": "deg", "description": "SYNTHETIC"}
    group = GroupObject("Truth", properties={"description": "SYNTHETIC ground truth, not a transducer"})
    with TdmsWriter(str(tdms), mode="a") as w:
        angle = rec.crank_deg.astype(np.float32)  # 0.002 deg at the end of the record: far below any decoding error
        w.write_segment([group, ChannelObject("Truth", "crank_angle_deg", angle, properties=props)])


def write(out: str | os.PathLike[str] = HERE, rec=None, model: pd.DataFrame | None = None) -> dict[str, Path]:
    """Write the demo files into ``out``; returns their paths."""
    from slapsig.synthetic import write_case

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = read_model_events() if model is None else model
    rec = generate(model) if rec is None else rec
    with tempfile.TemporaryDirectory(prefix=".demo.", dir=out) as tmp:
        case = write_case(rec, Path(tmp) / "case")
        _add_truth_angle(case["recording"], rec)
        staged = {
            "tdms": case["recording"],
            "map": Path(tmp) / FILES["map"],
            "events": Path(tmp) / FILES["events"],
            "model_events": Path(tmp) / FILES["model_events"],
        }
        staged["map"].write_text(_map_text(rec), encoding="utf-8")
        staged["events"].write_text(_events_text(rec, model), encoding="utf-8")
        staged["model_events"].write_text(_model_text(model), encoding="utf-8")
        for key, src in staged.items():
            os.replace(src, out / FILES[key])
        shutil.rmtree(Path(tmp) / "case", ignore_errors=True)
    return {k: out / v for k, v in FILES.items()}


def main(argv: list[str]) -> int:
    args = [a for a in argv if not a.startswith("--")]
    model = model_events() if "--from-model" in argv else None
    paths = write(Path(args[0]) if args else HERE, model=model)
    for p in paths.values():
        print(f"{p} ({p.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
