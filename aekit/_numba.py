"""The one place for numba settings.

Every kernel in aekit and dem is compiled with :data:`njit` from this module, so caching and
flags are set once. ``fastmath`` is deliberately off: it would let LLVM assume there are no NaNs or
infinities, and the detectors and the DEM check for exactly those.

A kernel that allocates nothing may pass ``_nrt=False`` (numba's own option): it is then
compiled without reference counting of its arrays, which numba otherwise emits (atomic
increments and decrements) wherever an array is passed to an inlined function inside a loop.
The DEM's block kernels do (dem/_kernels/integrate.py).
"""

from __future__ import annotations

import os

# GNU OpenMP (numba's threading layer here: TBB is not installed, and the workqueue layer
# aborts on concurrent launches from several Python threads, e.g. dask workers) spins at every
# barrier for ~300,000 iterations before it sleeps. On a busy machine a spinning thread burns
# the time slice that the thread it waits for needs: two threads ran 10x slower than one
# (issue 15; the DEM step has since left the threading layer: dem/_kernels/integrate.py runs
# its own threads). Passive waiting yields at once. Read by libgomp when it loads (at numba's first
# parallel launch), so set here, before any kernel runs; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402

__all__ = ["njit", "pnjit", "prange", "set_threads", "get_threads", "max_threads"]

_FLAGS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")

_PACKAGES = tuple(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), name)
                  + os.sep for name in ("aekit", "dem"))


def _folder_stamp(py_file: str) -> bytes:
    """sha256 over every ``.py`` file in the kernel's folder (names and contents).

    numba keys a cached kernel on its own source file only, but our step kernels inline
    functions from sibling modules (``dem/_kernels/integrate.py`` inlines ``contacts.py``'s
    ``pair_force``): an edit of the sibling alone would load the stale machine code. Stamping
    with the whole folder recompiles every kernel of a folder when any of its files changes.
    """
    import hashlib

    from numba.core.caching import _hash_source_file

    folder = os.path.dirname(py_file)
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            path = os.path.join(folder, name)
            st = os.stat(path)
            h.update(name.encode())
            h.update(_hash_source_file(path, st.st_mtime, st.st_size))
    return h.digest()


def _install_cache_locators() -> None:
    """Put folder-stamped cache locators in front of numba's for aekit's and dem's kernels."""
    try:
        from numba.core import caching
        bases = (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator)
        impl = caching.CacheImpl
    except AttributeError:  # numba internals moved: keep numba's own (file-stamped) caching
        return

    def make(base):
        class Locator(base):
            def get_source_stamp(self):
                return _folder_stamp(self._py_file)

            @classmethod
            def from_function(cls, py_func, py_file):
                if not os.path.abspath(py_file).startswith(_PACKAGES):
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = "Aekit" + base.__name__
        return Locator

    ours = [make(b) for b in bases]
    if not any(k.__name__.startswith("Aekit") for k in impl._locator_classes):
        impl._locator_classes[:0] = ours


_install_cache_locators()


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
