"""Shared fixtures: paths of the real files in ../shared/real (tests that use
them skip, with a reason, where that folder is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _find_real() -> Path:
    """The shared real-file folder: $SLAPSIG_REAL_DATA, else ../shared/real
    beside the checkout."""
    if "SLAPSIG_REAL_DATA" in os.environ:
        return Path(os.environ["SLAPSIG_REAL_DATA"])
    return Path(__file__).resolve().parents[2] / "shared" / "real"


REAL = _find_real()


@pytest.fixture(autouse=True)
def _no_progress(monkeypatch):
    monkeypatch.setenv("SLAPSIG_PROGRESS", "0")


@pytest.fixture
def real_dir() -> Path:
    if not REAL.is_dir():
        pytest.skip(f"real test files not found at {REAL} (set SLAPSIG_REAL_DATA to the shared/real folder)")
    return REAL


def real_file(*parts: str) -> Path:
    """Path of a real file, skipping the calling test when it is absent."""
    p = REAL.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real test file {p} not found (set SLAPSIG_REAL_DATA to the shared/real folder)")
    return p
