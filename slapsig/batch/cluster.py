"""The dask.distributed cluster that batches and sweeps run on, and one way
to run tasks on it with a progress bar.

Without a scheduler address :func:`client` starts a ``LocalCluster`` of
worker processes on the loopback interface only (no dashboard), one thread
each (the work is numpy-bound and holds the GIL in parts), sized to the CPUs
this process may use and splitting the machine's memory between them
unless ``memory_limit`` is given.  With an address (or dask's own
``scheduler-address`` setting, e.g. ``DASK_SCHEDULER_ADDRESS``) it connects
to that cluster, whose workers must see the same file paths.  ``workers=0``
runs everything in this process, one task after another (no dask at all):
the reference the tests and benchmarks compare the cluster against.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from slapsig.errors import MissingDependencyError, SlapsigError

__all__ = ["ClusterSettings", "client", "run_tasks", "usable_cpus", "quiet_in_worker"]


@dataclass(frozen=True)
class ClusterSettings:
    """Where tasks run.

    Attributes
    ----------
    scheduler : str or None
        Address of a running dask scheduler (``tcp://host:8786``); None: a
        local cluster (or dask's ``scheduler-address`` setting when set).
    workers : int or None
        Worker processes of the local cluster (default: :func:`usable_cpus`);
        0 runs the tasks in this process, one after another.
    memory_limit : str, int or None
        Memory of each local worker (``"2GiB"``, bytes); default the
        machine's memory divided between the workers.
    """

    scheduler: str | None = None
    workers: int | None = None
    memory_limit: str | int | None = None

    def __post_init__(self) -> None:
        w = self.workers
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 0):
            raise SlapsigError(f"workers = {w!r}: expected a whole number >= 0 (0: run in this process)")
        if self.scheduler is not None and w is not None:
            raise SlapsigError(
                f"workers = {w} applies to the local cluster only; the cluster at {self.scheduler} has its own "
                "workers: leave out one of the two"
            )
        if self.scheduler is not None and not str(self.scheduler).strip():
            raise SlapsigError("scheduler address is empty; give e.g. tcp://host:8786 or leave it out")


def usable_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "running on a cluster needs dask.distributed: pip install 'slapsig[batch]' (or workers=0 / --workers 0 "
            "to run in this process)"
        ) from None
    return distributed


@contextlib.contextmanager
def client(settings: ClusterSettings) -> Iterator[Any]:
    """A ``distributed.Client`` of the cluster ``settings`` name (None for
    ``workers=0``), closed (and a local cluster shut down) afterwards."""
    if settings.workers == 0:
        yield None
        return
    distributed = _distributed()
    import dask

    address = settings.scheduler or dask.config.get("scheduler-address", None)
    if address:
        try:
            c = distributed.Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise SlapsigError(
                f"cannot reach the dask scheduler at {address} ({' '.join(str(exc).split()) or type(exc).__name__}); "
                "start one (dask scheduler) or leave out the address for a local cluster"
            ) from None
        try:
            yield c
        finally:
            c.close()
        return
    n = settings.workers or usable_cpus()
    cluster = distributed.LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",  # loopback only: nothing listens on the network
        dashboard_address=None,
        memory_limit=settings.memory_limit if settings.memory_limit is not None else "auto",
        silence_logs=40,  # logging.ERROR: workers' chatter (restarts, GC) stays out of the user's terminal
    )
    try:
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
    finally:
        cluster.close()


def run_tasks(
    c: Any,
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    desc: str,
    on_error: Callable[[Any, BaseException], Any],
) -> list[Any]:
    """``[fn(item) for item in items]`` on the cluster of client ``c`` (in
    this process when ``c`` is None), with one progress bar over the tasks
    as they finish (``as_completed``).

    A task that raises (its worker killed, e.g. over the memory limit) gives
    ``on_error(item, exception)`` in its place; the others carry on.
    Results come back in the order of ``items``.
    """
    from slapsig.progress import progress

    out: list[Any] = [None] * len(items)
    if c is None:
        for i in progress(range(len(items)), total=len(items), desc=desc, unit="task"):
            try:
                out[i] = fn(items[i])
            except Exception as exc:  # one task's failure is its row, not the batch's end
                out[i] = on_error(items[i], exc)
        return out
    distributed = _distributed()
    futures = [c.submit(fn, item, pure=False) for item in items]
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for fut in progress(distributed.as_completed(futures), total=len(futures), desc=desc, unit="task"):
            i = index[fut.key]
            try:
                out[i] = fut.result()
            except Exception as exc:  # as above: KilledWorker, a lost worker, ...
                out[i] = on_error(items[i], exc)
            fut.release()  # the result is held in ``out``: the cluster need not keep it
    finally:
        c.cancel([f for f in futures if not f.done()])
    return out


def quiet_in_worker() -> None:
    """Progress bars off inside a dask worker (the batch has its own bar;
    workers' bars would interleave on the terminal); in this process the
    caller's setting holds."""
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return
    from slapsig.progress import set_enabled

    set_enabled(False)
