"""Where batch work runs: a dask.distributed client, a LocalCluster by default.

Threads and workers
-------------------
Every task is single-threaded: hit detection runs with ``threads=1`` and DEM runs with one numba
thread, so a worker process with one thread keeps one core busy. The parallelism is across
worker processes (one task per file, piece of a long file, or DEM run), which sidesteps the GIL
and keeps numba's thread pool from oversubscribing the cores.

* :func:`cluster` with no arguments starts a ``LocalCluster`` of ``workers`` processes
  (default: the cores this process may use, ``os.sched_getaffinity``, but never more than there
  are tasks), ``threads_per_worker=1``, with ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``,
  ``MKL_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` set to 1 in the workers' environment.
* ``scheduler="tcp://host:8786"`` connects to a running scheduler (a cluster started by
  ``dask scheduler`` / ``dask worker``, or by dask-jobqueue on SLURM): its workers are used as
  they are; start them with ``--nthreads 1`` (and ``NUMBA_NUM_THREADS=1``) for the same layout.
* ``client=`` uses a client you already hold; it is not closed.

Examples
--------
>>> from aekit.batch.cluster import default_workers
>>> default_workers(n_tasks=1)
1
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import sys
from collections.abc import Iterator
from typing import Any

from aekit.errors import ParameterError

__all__ = ["cluster", "default_workers", "Progress", "WORKER_ENV"]

#: Environment of LocalCluster workers: one thread for every numeric library.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def _cores() -> int:
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def default_workers(n_tasks: int | None = None) -> int:
    """Worker processes of the default LocalCluster: the usable cores, at most ``n_tasks``."""
    n = _cores()
    if n_tasks is not None:
        n = min(n, max(int(n_tasks), 1))
    return n


def _check_workers(workers: int | None) -> None:
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "must be a positive number of processes")


@contextlib.contextmanager
def cluster(client: Any = None, *, workers: int | None = None, scheduler: str | None = None,
            n_tasks: int | None = None, quiet: bool = False) -> Iterator[Any]:
    """A ``distributed.Client`` for the duration of a ``with`` block.

    Parameters
    ----------
    client : distributed.Client, optional
        Use this client (left open afterwards); ``workers``/``scheduler`` must then be None.
    workers : int, optional
        Worker processes of the LocalCluster (default :func:`default_workers`).
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``) instead of a LocalCluster.
    n_tasks : int, optional
        Number of tasks to come, to start no more workers than useful.
    quiet : bool
        Do not print the dashboard address.

    Yields
    ------
    distributed.Client
    """
    _check_workers(workers)
    if client is not None:
        if workers is not None or scheduler is not None:
            raise ParameterError("client", "given", "give either a client or workers/scheduler")
        yield client
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise ParameterError("workers", workers, "is set by the cluster behind --scheduler")
        try:
            cl = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError("scheduler", scheduler,
                                 f"cannot connect ({type(exc).__name__}: {exc})") from None
        try:
            _announce(cl, quiet)
            yield cl
        finally:
            cl.close()
        return
    n = workers if workers is not None else default_workers(n_tasks)
    # a free port: several batches (or users) on one machine must not fight over 8787
    lc = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=dict(WORKER_ENV),
                      dashboard_address=":0", silence_logs=logging.ERROR)
    try:
        cl = Client(lc)
        try:
            _announce(cl, quiet)
            yield cl
        finally:
            cl.close()
    finally:
        lc.close()


def _announce(cl: Any, quiet: bool) -> None:
    if quiet:
        return
    try:
        services = cl.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - a diagnostic only
        services = {}
    if "dashboard" in services:
        hint = "" if importlib.util.find_spec("bokeh") is not None else \
            " (install bokeh for its plots)"
        print(f"dask dashboard: {cl.dashboard_link}{hint}", file=sys.stderr)


class Progress:
    """Whole-batch progress on the terminal: items done, failures, ETA (tqdm).

    Examples
    --------
    >>> p = Progress(3, "files", enabled=False)
    >>> p.done(); p.done(ok=False); p.done(skipped=True)
    >>> p.n_done, p.n_failed, p.n_skipped
    (3, 1, 1)
    >>> p.close()
    """

    def __init__(self, total: int, desc: str, enabled: bool = True):
        self.n_done = 0
        self.n_failed = 0
        self.n_skipped = 0
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit="item", dynamic_ncols=True,
                             file=sys.stderr)

    def done(self, ok: bool = True, skipped: bool = False) -> None:
        """Count one finished item (``ok=False``: it failed; ``skipped``: it was current)."""
        self.n_done += 1
        self.n_failed += 0 if ok else 1
        self.n_skipped += 1 if skipped else 0
        if self._bar is not None:
            self._bar.set_postfix(failed=self.n_failed, skipped=self.n_skipped, refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        """Close the bar."""
        if self._bar is not None:
            self._bar.close()
