"""Crank angle: time to crank angle from a shaft encoder
(:mod:`~slapsig.crank.encoder`), firing TDC from the cylinder pressure and
the angle of a recording (:mod:`~slapsig.crank.angle`), the time-angle map
(:mod:`~slapsig.crank.timing`), engine cycles and crank-angle grids
(:mod:`~slapsig.crank.cycles`), and the indicating analysis of the cylinder
pressure: pegging, IMEP, polytropic fits (:mod:`~slapsig.crank.indicating`).
"""

from __future__ import annotations

from slapsig.crank.angle import (
    CrankAngleSettings,
    crank_angle,
    estimate_tdc,
    pressure_channel,
    pressure_cycles,
    pressure_trace,
)
from slapsig.crank.cycles import AngleGrid, complete_cycles, cycle_table, to_angle_grid
from slapsig.crank.encoder import EncoderDecode, ToothKinematics, decode, tooth_kinematics
from slapsig.crank.timing import CrankAngle, TdcEstimate

__all__ = [
    "CrankAngle",
    "CrankAngleSettings",
    "TdcEstimate",
    "AngleGrid",
    "EncoderDecode",
    "ToothKinematics",
    "crank_angle",
    "estimate_tdc",
    "decode",
    "tooth_kinematics",
    "to_angle_grid",
    "complete_cycles",
    "cycle_table",
    "pressure_channel",
    "pressure_cycles",
    "pressure_trace",
]
