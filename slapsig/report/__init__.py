"""Reports: the figures' common look (:mod:`~slapsig.report.figures`), the
self-contained HTML page builder (:mod:`~slapsig.report.builder`) and the
analysis figures and page (:mod:`~slapsig.report.analysis`)."""

from __future__ import annotations

from slapsig.report.builder import Report

__all__ = ["Report"]
