"""The one place for numba settings.

Every kernel in aekit and dem is compiled with :data:`njit` from this module, so caching and
flags are set once. ``fastmath`` is deliberately off: it would let LLVM assume there are no NaNs or
infinities, and the detectors and the DEM check for exactly those.
"""

from __future__ import annotations

import os

# GNU OpenMP (numba's threading layer here: TBB is not installed, and the workqueue layer
# aborts on concurrent launches from several Python threads, e.g. dask workers) spins at every
# barrier for ~300,000 iterations before it sleeps. On a busy machine a spinning thread burns
# the time slice that the thread it waits for needs: two threads ran 10x slower than one
# (issue 15). Passive waiting yields at once. Read by libgomp when it loads (at numba's first
# parallel launch), so set here, before any kernel runs; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402

__all__ = ["njit", "pnjit", "prange", "set_threads", "get_threads", "max_threads"]

_FLAGS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


def njit(*args, **kwargs):
    """``numba.njit`` with aekit's settings (cache, nogil, no fastmath)."""
    opts = {**_FLAGS, **kwargs}
    if args and callable(args[0]):
        return numba.njit(**opts)(args[0])
    return numba.njit(*args, **opts)


def pnjit(*args, **kwargs):
    """Like :func:`njit` but with ``parallel=True`` (for ``prange`` loops)."""
    return njit(*args, parallel=True, **kwargs)


prange = numba.prange


def set_threads(n: int | None) -> int:
    """Set the number of threads numba's parallel loops use (``None``: all); return it."""
    if n is None:
        n = numba.config.NUMBA_NUM_THREADS
    numba.set_num_threads(int(n))
    return numba.get_num_threads()


def max_threads() -> int:
    """Most threads numba's parallel loops can use (``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def get_threads() -> int:
    """Number of threads numba's parallel loops use now."""
    return numba.get_num_threads()
