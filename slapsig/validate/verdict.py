"""The verdict of a validation in plain words and a few numbers.

What decides it (detected slaps: the detector's events labelled ``slap``
in complete cycles; predicted: the model's events on the same cycles):

* *explained*: the fraction of detected slaps that lie within the tolerance
  of a predicted event of their side (the match's precision over the
  detections labelled ``slap`` and the valve-coincident ones a prediction
  matched: an unmatched valve-coincident detection is the valve train's), set against
  *chance*: the fraction of the cycle within the tolerance of a predicted
  event of that side (:func:`slapsig.validate.match.chance_coverage`),
  which slaps at random angles would reach.  A model with twenty events a
  cycle covers a sixth of it at 3 deg, so "explained" means something only
  well above chance;
* the median onset error of the pairs;
* the band-power lag: where the measured and predicted band power against
  crank angle fit best (:mod:`slapsig.validate.signals`).

``agrees``: explained >= :data:`AGREE_EXPLAINED` and at least
:data:`AGREE_ABOVE_CHANCE` above chance, median |error| within half the
tolerance and every band-power lag within the tolerance.  ``disagrees``:
explained within :data:`CHANCE_MARGIN` of chance (or nothing detected or
predicted), or a band-power lag beyond :data:`LAG_FACTOR` tolerances.
Otherwise ``partly``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["Verdict", "make_verdict", "AGREE_EXPLAINED", "AGREE_ABOVE_CHANCE", "CHANCE_MARGIN", "LAG_FACTOR"]

AGREE_EXPLAINED = 0.7
AGREE_ABOVE_CHANCE = 0.4
CHANCE_MARGIN = 0.15
LAG_FACTOR = 3.0
#: A predicted event class counts as found when detected in at least this fraction of the cycles.
FOUND_FRACTION = 0.5


@dataclass(frozen=True)
class Verdict:
    """``status`` (``agrees``, ``partly``, ``disagrees``), a ``headline`` in
    plain words, ``numbers`` as (label, text) pairs and explaining ``lines``."""

    status: str
    headline: str
    numbers: tuple[tuple[str, str], ...]
    lines: tuple[str, ...] = ()
    values: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "headline": self.headline,
            "numbers": [{"label": k, "value": v} for k, v in self.numbers],
            "lines": list(self.lines),
            "values": self.values,
        }


def _pct(x: float | None) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.0f} %"


def _class_list(classes: pd.DataFrame, most: int = 6) -> str:
    """The classes (the loudest first where the model gives their level), at most ``most`` named."""
    if "power_db" in classes.columns and classes["power_db"].notna().any():
        classes = classes.sort_values("power_db", ascending=False, kind="stable")
    named = classes.head(most)

    def one(r: Any) -> str:
        lw = getattr(r, "power_db", np.nan)
        level = f", Lw {lw:.0f} dB" if np.isfinite(lw) else ""
        return f"{r.event_class} {r.side} {r.crank_deg:.0f} deg ({_pct(r.fraction_detected)}{level})"

    text = ", ".join(one(r) for r in named.itertuples())
    rest = classes.iloc[most:]
    if len(rest):
        quieter = ""
        if "power_db" in rest.columns and rest["power_db"].notna().any():
            quieter = f", Lw {rest['power_db'].max():.0f} dB or less"
        text += f" and {len(rest)} more{quieter} (the match table lists them)"
    return text


def _unmatched_clusters(detected: pd.DataFrame, matched: np.ndarray, n_cycles: int, tol: float) -> list[str]:
    """Angles in the cycle where detected slaps repeat (in >= half the cycles) without a predicted event."""
    ev = detected[~matched]
    out = []
    for side in ("TS", "ATS", ""):
        a = np.sort(np.mod(ev.loc[ev["side"] == side, "crank_deg"].to_numpy(float), 720.0))
        if a.size == 0:
            continue
        cut = np.flatnonzero(np.diff(a) > 2 * tol) + 1
        for g in np.split(a, cut):
            if n_cycles and g.size >= FOUND_FRACTION * n_cycles:
                out.append(f"{side or 'no side'} {np.median(g):.0f} deg ({g.size} in {n_cycles} cycles)")
    return out


def make_verdict(
    metrics: dict[str, Any],
    expl: dict[str, Any],
    classes: pd.DataFrame,
    chance: float,
    lags: dict[str, float],
    *,
    detected: pd.DataFrame,
    matched_detected: np.ndarray,
    n_cycles: int,
    tolerance_deg: float,
    sound: str | None = None,
) -> Verdict:
    """The verdict (module docstring) from the match metrics (detected as the
    first table, predicted the second), the share of detected slaps
    explained (:func:`slapsig.validate.validation.explained`), the per-class
    recall, the chance level, the band-power lag of each side and an
    optional sentence on sound."""
    explained = expl.get("explained")
    recall = metrics.get("recall")
    err = metrics.get("error_deg_median")
    found = classes[classes["fraction_detected"] >= FOUND_FRACTION] if len(classes) else classes
    missed = classes[classes["fraction_detected"] < FOUND_FRACTION] if len(classes) else classes
    finite_lags = {k: v for k, v in lags.items() if v is not None and np.isfinite(v)}
    worst_lag = max(finite_lags.values(), key=abs) if finite_lags else None
    n_det, n_pred = int(expl.get("counted", 0)), int(metrics.get("n_b", 0))

    lag_off = worst_lag is not None and abs(worst_lag) > LAG_FACTOR * tolerance_deg
    if n_det == 0 or n_pred == 0 or explained is None or explained <= chance + CHANCE_MARGIN or lag_off:
        status = "disagrees"
    elif (
        explained >= AGREE_EXPLAINED
        and explained >= chance + AGREE_ABOVE_CHANCE
        and err is not None
        and err <= tolerance_deg / 2
        and (worst_lag is None or abs(worst_lag) <= tolerance_deg)
    ):
        status = "agrees"
    else:
        status = "partly"

    if n_det == 0:
        headline = "Nothing to compare: the detector found no slap events in the complete cycles."
    elif n_pred == 0:
        headline = "Nothing to compare: the model predicts no slap events."
    else:
        words = {
            "agrees": "The model's slap events agree with the recording",
            "partly": "The model's slap events agree with the recording only in part",
            "disagrees": "The model's slap events do not agree with the recording",
        }[status]
        headline = (
            f"{words}: {_pct(explained)} of the {n_det} detected slaps lie within {tolerance_deg:g} deg of a "
            f"predicted event of their side ({_pct(chance)} would by chance), and {len(found)} of the model's "
            f"{len(classes)} predicted events per cycle are detected in at least half the cycles."
        )
    lines = []
    if worst_lag is not None:
        side = max(finite_lags, key=lambda k: abs(finite_lags[k]))
        if abs(worst_lag) > tolerance_deg:
            when = "late" if worst_lag > 0 else "early"
            lines.append(
                f"Band power against crank angle fits best with the prediction shifted by {-worst_lag:+.0f} deg "
                f"({side}): the model's events come {abs(worst_lag):.0f} deg {when}."
            )
        else:
            lines.append(
                f"Band power against crank angle lines up: the best lag is {worst_lag:+.0f} deg ({side}), "
                f"within the {tolerance_deg:g} deg tolerance."
            )
    if len(found):
        lines.append(f"Detected in most cycles: {_class_list(found)}.")
    if len(missed):
        lines.append(f"Predicted but detected in fewer than half the cycles: {_class_list(missed)}.")
    slaps = (detected["label"] == "slap").to_numpy()
    extra = _unmatched_clusters(detected[slaps], matched_detected[slaps], n_cycles, tolerance_deg)
    if extra:
        lines.append("Detected repeatedly without a predicted event: " + ", ".join(extra) + ".")
    if sound:
        lines.append(sound)
    numbers = (
        ("detected slaps explained", f"{_pct(explained)} (chance {_pct(chance)})"),
        ("predicted events detected", _pct(recall)),
        ("median onset error", "-" if err is None else f"{err:.2f} deg"),
        ("band-power lag", "-" if worst_lag is None else f"{worst_lag:+.0f} deg"),
    )
    values = {
        "explained": explained,
        "chance": chance,
        "predicted_detected": recall,
        "median_error_deg": err,
        "band_power_lag_deg": worst_lag,
        "classes_found": int(len(found)),
        "classes": int(len(classes)),
    }
    return Verdict(status, headline, numbers, tuple(lines), values)
