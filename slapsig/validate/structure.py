"""The block's structural response: from the model's impact forces per side
to a predicted block acceleration at each accelerometer, in m/s^2.

The response is an accelerance ``A(f) = a/F`` in (m/s^2)/N, from one of:

``mobility fit``
    ``mobility.json`` of ``slapsig mobility``: its fitted lumped model
    (``sdof``, ``series``, ...: :mod:`slapsig.mobility.models`) evaluated at
    any frequency, or with ``--model modes`` the sum of its fitted modes
    ``sign s / (m s^2 + c s + k)`` (each mode's residual terms, which stand
    for the neighbouring modes already in the sum, left out).
``FRF file``
    a measured FRF: ``frf.csv`` of ``slapsig mobility`` (its measured
    ``mobility_re/_im`` columns), a UFF 58 file, or a text FRF (``freq_hz,
    re, im``, its kind given); interpolated linearly in real and imaginary
    part, zero outside the measured range, which must cover the analysis band.
``engine spec``
    the default: the block of the engine's ``[lumped]`` table, a mass
    ``block_mass`` on ``block_stiffness`` and ``block_damping`` to ground,
    ``A = s^2 / (M s^2 + C s + K)``; its provenance is the spec's (for the
    CRF450R: assumed, a block mode near 1 kHz at 5 % damping).

The force on the block at a side is the model's force on that wall: the
film force ``f_hyd_<side>_n`` (transient), the contact force
``contact_force_<side>_n`` (lumped), or the quasi-static side force's part
pushing towards that side (quasi-static).  Each accelerometer is driven by
its own side's force through the response given for that side (a hammer
FRF measured at the accelerometer is a driving-point FRF of the outer
block, while the slap acts on the liner inside it: an approximation the
report states); the cross path from the other wall is left out.

The acceleration is the convolution of the force history (the reference
cycle placed on the recording by crank angle, :func:`predicted_acceleration`)
with the response's impulse response, done by FFT over the record with a
lead-in of :data:`LEAD_IN_S` before it so that the start is not wrapped.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.errors import FileFormatError, SignalError

if TYPE_CHECKING:
    import pandas as pd

    from model.spec import EngineSpec
    from slapsig.crank.timing import CrankAngle
    from slapsig.io.recording import Channel

__all__ = ["StructureResponse", "load_structure", "engine_structure", "side_force", "predicted_acceleration"]

#: Record time simulated before the first sample so that the response's
#: ringing has built up (and circular wrap-around is outside the record), s.
LEAD_IN_S = 0.1


@dataclass(frozen=True, eq=False)
class StructureResponse:
    """An accelerance (m/s^2)/N as a function of frequency.

    Attributes
    ----------
    kind : str
        ``"mobility fit"``, ``"FRF file"`` or ``"engine spec"``.
    source : str
        File or engine it came from.
    provenance : str
        What it is and where its numbers come from, in words.
    range_hz : tuple of float
        Frequencies where it is known (inf for a model).
    evaluate : callable
        ``evaluate(freq_hz) -> complex ndarray`` of accelerance.
    sha256 : str or None
        Of the file.
    """

    kind: str
    source: str
    provenance: str
    range_hz: tuple[float, float]
    evaluate: Callable[[np.ndarray], np.ndarray]
    sha256: str | None = None

    def accelerance(self, freq_hz: np.ndarray) -> np.ndarray:
        """Accelerance at ``freq_hz``, (m/s^2)/N; 0 at 0 Hz and outside ``range_hz``."""
        f = np.asarray(freq_hz, dtype=np.float64)
        out = np.zeros(f.shape, dtype=np.complex128)
        inside = (f > 0) & (f >= self.range_hz[0]) & (f <= self.range_hz[1])
        out[inside] = self.evaluate(f[inside])
        return out

    def summary(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "source": self.source,
            "provenance": self.provenance,
            "range_hz": [float(v) if np.isfinite(v) else None for v in self.range_hz],
            "sha256": self.sha256,
        }


def engine_structure(spec: EngineSpec) -> StructureResponse:
    """The default response: the engine spec's lumped block (module docstring)."""
    lp = spec.lumped
    m, k, c = lp.block_mass, lp.block_stiffness, lp.block_damping
    if not (m > 0 and k > 0 and c >= 0):
        raise SignalError(
            f"engine {spec.name}: [lumped] block_mass {m!r} kg, block_stiffness {k!r} N/m and block_damping "
            f"{c!r} N s/m do not make a block mode; give --structure (a mobility fit or a measured FRF)"
        )
    prov = spec.provenance
    fn = float(np.sqrt(k / m) / (2 * np.pi))
    zeta = float(c / (2 * np.sqrt(k * m)))
    words = (
        f"engine spec {spec.name} [lumped] block: mass {m:g} kg ({prov.get('lumped.block_mass', 'no source')}), "
        f"stiffness {k:.4g} N/m ({prov.get('lumped.block_stiffness', 'no source')}), damping {c:.4g} N s/m "
        f"({prov.get('lumped.block_damping', 'no source')}): one mode at {fn:.0f} Hz, {100 * zeta:.1f} % damping"
    )

    def acc(f: np.ndarray) -> np.ndarray:
        s = 2j * np.pi * f
        return s * s / (m * s * s + c * s + k)

    return StructureResponse("engine spec", spec.source or spec.name, words, (0.0, np.inf), acc)


def _from_mobility_json(p: Path, data: dict[str, Any], sha: str) -> StructureResponse:
    from slapsig.mobility.models import get_model

    name = data.get("model")
    if name == "modes":
        modes = [md for md in data.get("modes") or [] if md.get("fit")]
        if not modes:
            raise FileFormatError(f"{p}: a 'modes' fit without fitted modes; fit the FRF again or give the FRF")
        terms = []
        for md in modes:
            par = {k: v["value"] for k, v in md["fit"]["parameters"].items()}
            sign = -1.0 if "negative" in str(md["fit"].get("model", "")) else 1.0
            terms.append((sign, par["m"], par["k"], par["c"]))

        def acc(f: np.ndarray) -> np.ndarray:
            s = 2j * np.pi * f
            return s * sum(sg * s / (m * s * s + c * s + k) for sg, m, k, c in terms)

        words = f"mobility fit {p.name}: {len(terms)} fitted modes (" + ", ".join(
            f"{md['freq_hz']:.0f} Hz {100 * md['damping_ratio']:.1f} %" for md in modes
        )
        return StructureResponse("mobility fit", str(p), words + ")", (0.0, np.inf), acc, sha)
    fit = data.get("fit")
    if not name or not isinstance(fit, dict) or "parameters" not in fit:
        raise FileFormatError(
            f"{p}: not a mobility.json of slapsig mobility (no 'model' and 'fit' with parameters); "
            "give that file, its frf.csv, or an FRF file"
        )
    model = get_model(name)
    params = {k: float(v["value"]) for k, v in fit["parameters"].items()}

    def acc_fit(f: np.ndarray) -> np.ndarray:
        return 2j * np.pi * f * model.mobility(freq_hz=f, params=params)

    words = f"mobility fit {p.name}: model {name} (" + ", ".join(f"{k} = {v:.4g}" for k, v in params.items()) + ")"
    return StructureResponse("mobility fit", str(p), words, (0.0, np.inf), acc_fit, sha)


def _interpolated(f: np.ndarray, acc: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def evaluate(q: np.ndarray) -> np.ndarray:
        return np.interp(q, f, acc.real) + 1j * np.interp(q, f, acc.imag)

    return evaluate


def _from_frf_csv(p: Path, sha: str) -> StructureResponse | None:
    """``frf.csv`` of ``slapsig mobility`` (None when the file is not one)."""
    import pandas as pd

    try:
        head = pd.read_csv(p, nrows=0).columns
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return None
    if not {"freq_hz", "mobility_re", "mobility_im"} <= set(head):
        return None
    tab = pd.read_csv(p, usecols=["freq_hz", "mobility_re", "mobility_im"]).dropna()
    f = tab["freq_hz"].to_numpy(float)
    if f.size < 2 or np.any(np.diff(f) <= 0):
        raise FileFormatError(f"{p}: freq_hz must increase over at least two rows")
    acc = 2j * np.pi * f * (tab["mobility_re"].to_numpy(float) + 1j * tab["mobility_im"].to_numpy(float))
    words = f"measured FRF {p.name} (frf.csv of slapsig mobility, {f[0]:g}-{f[-1]:g} Hz, {f.size} lines)"
    return StructureResponse("FRF file", str(p), words, (float(f[0]), float(f[-1])), _interpolated(f, acc), sha)


def load_structure(path: str | os.PathLike[str], *, kind: str | None = None) -> StructureResponse:
    """A structural response from a file (module docstring).

    Parameters
    ----------
    path : path
        ``mobility.json`` or ``frf.csv`` of ``slapsig mobility``, a UFF 58
        FRF file, or a text FRF.
    kind : str, optional
        ``accelerance``, ``mobility`` or ``receptance`` of a text FRF.

    Raises
    ------
    FileFormatError
        Missing or unreadable file, or not a structural response.
    """
    from slapsig.io.raw import sha256_of
    from slapsig.mobility.io import read_frf_file

    p = Path(path)
    if not p.is_file():
        raise FileFormatError(
            f"{p}: no such structure file; give mobility.json or frf.csv of slapsig mobility, or an FRF file"
        )
    sha = sha256_of(p)
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FileFormatError(f"{p}: not a readable JSON file ({' '.join(str(exc).split())})") from None
        if not isinstance(data, dict):
            raise FileFormatError(f"{p}: expected the object of a mobility.json")
        return _from_mobility_json(p, data, sha)
    if p.suffix.lower() == ".csv":
        res = _from_frf_csv(p, sha)
        if res is not None:
            return res
    frfs = read_frf_file(p, kind=kind)
    frf = frfs[0].to("accelerance")
    f = frf.freq.hz
    if f.size < 2:
        raise FileFormatError(f"{p}: an FRF of {f.size} line cannot be interpolated; give at least two")
    words = f"measured FRF {p.name} ({frfs[0].kind}, {f[0]:g}-{f[-1]:g} Hz, {f.size} lines"
    words += f"; the first of {len(frfs)} records)" if len(frfs) > 1 else ")"
    return StructureResponse("FRF file", str(p), words, (float(f[0]), float(f[-1])), _interpolated(f, frf.values), sha)


def side_force(traces: pd.DataFrame, side: str) -> tuple[np.ndarray, str]:
    """The model's force on the wall of ``side`` (N, >= 0) over its traces and
    the column it came from (module docstring)."""
    key = side.lower()
    for col in (f"f_hyd_{key}_n", f"contact_force_{key}_n"):
        if col in traces.columns:
            return np.nan_to_num(traces[col].to_numpy(float)), col
    f = traces["side_force_qs_n"].to_numpy(float)  # positive towards TS (model.spec)
    return (np.maximum(f, 0.0) if side == "TS" else np.maximum(-f, 0.0)), "side_force_qs_n"


def predicted_acceleration(
    crank_deg: np.ndarray,
    force: np.ndarray,
    channel: Channel,
    ca: CrankAngle,
    response: StructureResponse,
) -> np.ndarray:
    """The block acceleration (m/s^2) at ``channel``'s samples from a force per
    cycle (``force`` at ``crank_deg`` of one cycle, 0..720, periodic) placed
    on the recording by its crank angle and passed through ``response``."""
    from scipy import fft

    th = np.asarray(crank_deg, dtype=np.float64)
    fc = np.asarray(force, dtype=np.float64)
    if th.size < 2 or th[0] > 1e-6 or th[-1] < 720.0 - 2 * np.max(np.diff(th)):
        raise SignalError("the force must cover one cycle, 0-720 deg")
    lead = int(np.ceil(LEAD_IN_S * channel.fs))
    n = channel.n + lead
    t = channel.t0 + (np.arange(n) - lead) / channel.fs
    phase = np.mod(ca.angle(t), 720.0)
    f_t = np.interp(phase, th, fc, period=720.0)
    f_t -= f_t.mean()  # the mean force moves nothing (A(0) = 0); removing it keeps the FFT well-conditioned
    nfft = fft.next_fast_len(n + lead, real=True)
    spec = fft.rfft(f_t, nfft)
    spec *= response.accelerance(fft.rfftfreq(nfft, 1.0 / channel.fs))
    return fft.irfft(spec, nfft)[lead:n]
