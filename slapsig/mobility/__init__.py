"""Mobility identification: FRFs from impact or shaker tests, dynamic mass,
stiffness and damping with uncertainty (seeds 001/002, done properly).

Typical use::

    from slapsig.mobility import measure_frf, fit_model, select_model
    m = measure_frf(rec, force="hammer", response="acc_ts")      # hits, windows, H1
    fit = fit_model(m.frf, "series", band_hz=(20, 2000), bootstrap=200)
    fit.params, fit.estimates, fit.warnings

Frequencies are :class:`Frequency` objects or ``freq_hz=`` keywords, never
bare arrays.  Modules: ``frequency`` (units), ``frf`` (FRF type, H1/H2/Hv,
Welch), ``hits`` (hit detection), ``windows``, ``hammer`` (hits -> FRF),
``conversions``, ``models``, ``rational`` (linear start), ``fit`` (nonlinear
fit, uncertainty, model choice, mode by mode), ``asymptote`` (the seeds'
biased method), ``operational`` (engine orders), ``synthetic`` (impact tests
in silico), ``io`` (FRF files, hit arrays), ``plots``.
"""

from slapsig.errors import ImpactTestWarning, MobilityFitWarning
from slapsig.mobility.asymptote import AsymptoteEstimate, asymptote_bias, asymptote_method
from slapsig.mobility.conversions import convert, kind_for_response
from slapsig.mobility.fit import (
    FitResult,
    ModeFit,
    ModelSelection,
    ParameterEstimate,
    bootstrap_hits,
    fit_model,
    fit_modes,
    mode_peaks,
    select_model,
)
from slapsig.mobility.frequency import Frequency
from slapsig.mobility.frf import FRF, AverageSpectra, estimate, welch_frf
from slapsig.mobility.hammer import MeasuredFRF, hammer_frf, measure_frf
from slapsig.mobility.hits import Hit, HitDetection, detect_hits
from slapsig.mobility.models import MODELS, Feature, LumpedModel, get_model
from slapsig.mobility.operational import OperationalMobility, operational_mobility
from slapsig.mobility.rational import RationalFit, rational_fit

__all__ = [
    "Frequency",
    "FRF",
    "AverageSpectra",
    "estimate",
    "welch_frf",
    "convert",
    "kind_for_response",
    "Hit",
    "HitDetection",
    "detect_hits",
    "MeasuredFRF",
    "ImpactTestWarning",
    "hammer_frf",
    "measure_frf",
    "MODELS",
    "LumpedModel",
    "Feature",
    "get_model",
    "RationalFit",
    "rational_fit",
    "FitResult",
    "ParameterEstimate",
    "ModelSelection",
    "ModeFit",
    "MobilityFitWarning",
    "fit_model",
    "select_model",
    "fit_modes",
    "mode_peaks",
    "bootstrap_hits",
    "AsymptoteEstimate",
    "asymptote_method",
    "asymptote_bias",
    "OperationalMobility",
    "operational_mobility",
]
