"""The one result type of every fidelity level of the model."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from model.cylinder_pressure import PressureTrace
from model.spec import EngineSpec

__all__ = ["SimulationResult", "TRACE_COLUMNS", "MODES"]

MODES = ("quasi-static", "lumped", "transient")

#: Traces columns of the contract (SI), present where the mode computes them.
#: Extra columns of this implementation: ``pressure_pa`` (every mode),
#: ``impedance_*_n_s_m`` / ``attenuation_*`` (transient: seed 004 eqs 8-14
#: per side, :func:`model.transient.solve_transient`) and
#: ``contact_force_ts_n`` / ``contact_force_ats_n`` (lumped: the force the
#: piston exerts on each wall, >= 0).
TRACE_COLUMNS = (
    "time_s",
    "crank_deg",
    "cycle",
    "pressure_pa",
    "side_force_qs_n",
    "side_force_n",
    "gas_force_n",
    "e_t_m",
    "e_b_m",
    "e_t_dot_m_s",
    "e_b_dot_m_s",
    "tilt_rad",
    "h_min_ts_m",
    "h_min_ats_m",
    "f_hyd_ts_n",
    "f_hyd_ats_n",
    "squeeze_velocity_ts_m_s",
    "squeeze_velocity_ats_m_s",
    "energy_ts_j",
    "energy_ats_j",
    "impact_power_ts_w",
    "impact_power_ats_w",
    "impedance_ts_n_s_m",
    "impedance_ats_n_s_m",
    "attenuation_ts",
    "attenuation_ats",
    "lw_ts_db",
    "lw_ats_db",
    "spl_ts_db",
    "spl_ats_db",
    "block_accel_ts_m_s2",
    "block_accel_ats_m_s2",
    "contact_force_ts_n",
    "contact_force_ats_n",
    "predicted_signal_ts",
    "predicted_signal_ats",
)


@dataclass
class SimulationResult:
    """Output of :func:`model.simulation.simulate`.

    Attributes
    ----------
    traces : DataFrame
        One row per time step / crank angle; columns of :data:`TRACE_COLUMNS`
        (``crank_deg`` unwrapped, 0 = firing TDC; ``cycle`` = floor(crank_deg / 720)).
    events : DataFrame
        Predicted events, :data:`model.slap_events.EVENT_COLUMNS`.
    summary : dict
        Plain data (JSON-ready apart from numpy scalars): inputs, settings,
        pressure used, peak forces, counts per cycle and method; transient
        mode: the solver's diagnostics in ``summary["transient"]``, among
        them ``["periodicity"]`` (cycles run, run-in, the mismatch of each
        cycle against the one before, whether the motion repeated: see
        :func:`model.transient.solve_transient`), and ``summary["acoustics"]``.
    spec : EngineSpec
        The spec after overrides.
    mode : str
        "quasi-static" | "lumped" | "transient".
    impacts : DataFrame, optional
        Lumped mode: cycle, time_s, crank_deg (unwrapped), side, location
        (top/bottom of the skirt), impact_velocity_m_s, duration_s,
        peak_force_n, restitution.
    pressure : PressureTrace, optional
        The pressure trace the run used.
    """

    traces: pd.DataFrame
    events: pd.DataFrame
    summary: dict[str, Any]
    spec: EngineSpec
    mode: str
    impacts: pd.DataFrame | None = None
    pressure: PressureTrace | None = field(default=None, repr=False)

    def cycle_traces(self, k: int) -> pd.DataFrame:
        """Rows of cycle ``k``."""
        return self.traces[self.traces["cycle"] == k]
