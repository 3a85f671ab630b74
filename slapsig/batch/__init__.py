"""Many recordings and model sweeps on dask.distributed (the ``batch`` extra).

- :func:`run_batch` (``slapsig batch``): every recording one task, its
  report in its own folder, ``batch.csv``, trend figures and an index page;
  reruns skip what is up to date (:mod:`slapsig.batch.runner`).
- :func:`sweep` / :func:`load_sweep` (``slapsig simulate --sweep``): the
  model over a grid or list of overrides, a tidy table per case
  (:mod:`slapsig.batch.sweep`, whose docstring defines the sweep TOML).
- :class:`ClusterSettings`: a local cluster sized to the machine, a running
  one, or this process (:mod:`slapsig.batch.cluster`).

Modules: ``cluster`` (the cluster and running tasks with progress),
``task`` (one recording in a worker), ``record`` (the up-to-date record of
a recording's folder), ``runner`` (the batch), ``index`` (trend figures,
index page), ``sweepfile`` (the sweep TOML), ``sweep`` (running a sweep,
its tables and figures).
"""

from __future__ import annotations

from slapsig.batch.cluster import ClusterSettings
from slapsig.batch.runner import BatchResult, expand_inputs, run_batch
from slapsig.batch.sweep import RESULT_COLUMNS as SWEEP_COLUMNS
from slapsig.batch.sweep import SweepResult, sweep, write_sweep
from slapsig.batch.sweepfile import SweepCase, SweepFileError, SweepSpec, load_sweep
from slapsig.batch.task import COLUMNS as BATCH_COLUMNS

__all__ = [
    "run_batch",
    "BatchResult",
    "expand_inputs",
    "BATCH_COLUMNS",
    "ClusterSettings",
    "sweep",
    "write_sweep",
    "load_sweep",
    "SweepSpec",
    "SweepCase",
    "SweepResult",
    "SweepFileError",
    "SWEEP_COLUMNS",
]
