"""Morlet continuous wavelet transform (seed 004 eqs 18-19): the transform,
band power and scalograms (:mod:`~slapsig.signal.wavelets.transform`), the
wavelet and its constants (:mod:`~slapsig.signal.wavelets.morlet`), the
block-wise FFT engine (:mod:`~slapsig.signal.wavelets.engine`), significance
against an AR(1) background (:mod:`~slapsig.signal.wavelets.significance`)
and the scalogram plot (:mod:`~slapsig.signal.wavelets.plot`).

>>> from slapsig.signal.wavelets import cwt, band_power, scalogram
"""

from __future__ import annotations

from slapsig.signal.wavelets.morlet import (
    NORMS,
    MorletConstants,
    band_weights,
    frequencies,
    frequencies_for,
    max_decimation,
    morlet_constants,
    scales_for,
)
from slapsig.signal.wavelets.plot import plot_scalogram
from slapsig.signal.wavelets.significance import (
    BandSignificance,
    Significance,
    band_significance,
    fit_ar1,
    significance,
)
from slapsig.signal.wavelets.transform import (
    CWTResult,
    Scalogram,
    band_power,
    band_power_channel,
    cwt,
    cwt_channel,
    scalogram,
    scalogram_channel,
)

__all__ = [
    "NORMS",
    "MorletConstants",
    "morlet_constants",
    "frequencies",
    "scales_for",
    "frequencies_for",
    "max_decimation",
    "CWTResult",
    "Scalogram",
    "cwt",
    "cwt_channel",
    "band_power",
    "band_power_channel",
    "band_weights",
    "scalogram",
    "scalogram_channel",
    "plot_scalogram",
    "Significance",
    "BandSignificance",
    "fit_ar1",
    "significance",
    "band_significance",
]
