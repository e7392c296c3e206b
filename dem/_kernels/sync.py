"""Atomic operations on int64 arrays for kernels whose threads share one parallel region.

The step loop (:mod:`dem._kernels.integrate`) runs many steps in one call on several threads: the
threads hand out work blocks and wait for each other with these, instead of a fork and a join
of numba's threading layer twice per step (each a sleep and a wake-up of the other thread: on
this 2-core VM two empty regions per step cost 0.1-5 ms per step with two threads, more than
the step's work; ``bench_dem.py --case regions``, docs/performance.md).

All operations are sequentially consistent (LLVM ``seq_cst``): a thread that sees a counter
reach its target also sees every store made before the increments that brought it there.
"""

from __future__ import annotations

import platform
import sys

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic

from aekit._numba import njit

__all__ = ["atomic_load", "atomic_store", "atomic_add", "atomic_cas", "spin_pause",
           "os_yield", "wait_at_least"]

_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


def _check(arr, idx, *vals):
    return (isinstance(arr, types.Array) and arr.dtype == types.int64 and arr.ndim == 1
            and isinstance(idx, types.Integer)
            and all(isinstance(v, types.Integer) for v in vals))


def _operands(context, builder, sig, args):
    """The element pointer ``&arr[idx]`` and the further integer arguments as int64."""
    aryty = sig.args[0]
    arr = context.make_array(aryty)(context, builder, args[0])
    idx = context.cast(builder, args[1], sig.args[1], types.intp)
    ptr = cgutils.get_item_pointer(context, builder, aryty, arr, [idx])
    vals = [context.cast(builder, v, t, types.int64) for v, t in zip(args[2:], sig.args[2:])]
    return ptr, vals


@intrinsic
def atomic_load(typingctx, arr, idx):
    """``arr[idx]`` read atomically (int64, 1-D)."""
    if not _check(arr, idx):
        return None

    def codegen(context, builder, sig, args):
        ptr, _ = _operands(context, builder, sig, args)
        return builder.load_atomic(ptr, "seq_cst", 8)

    return types.int64(arr, idx), codegen


@intrinsic
def atomic_store(typingctx, arr, idx, val):
    """``arr[idx] = val`` atomically."""
    if not _check(arr, idx, val):
        return None

    def codegen(context, builder, sig, args):
        ptr, (v,) = _operands(context, builder, sig, args)
        builder.store_atomic(v, ptr, "seq_cst", 8)
        return context.get_dummy_value()

    return types.none(arr, idx, val), codegen


@intrinsic
def atomic_add(typingctx, arr, idx, val):
    """``arr[idx] += val`` atomically; returns the old value."""
    if not _check(arr, idx, val):
        return None

    def codegen(context, builder, sig, args):
        ptr, (v,) = _operands(context, builder, sig, args)
        return builder.atomic_rmw("add", ptr, v, "seq_cst")

    return types.int64(arr, idx, val), codegen


@intrinsic
def atomic_cas(typingctx, arr, idx, old, new):
    """If ``arr[idx] == old`` set it to ``new``, atomically; returns whether it did."""
    if not _check(arr, idx, old, new):
        return None

    def codegen(context, builder, sig, args):
        ptr, (o, n) = _operands(context, builder, sig, args)
        res = builder.cmpxchg(ptr, o, n, "seq_cst", "seq_cst")
        return builder.extract_value(res, 1)

    return types.boolean(arr, idx, old, new), codegen


@intrinsic
def spin_pause(typingctx):
    """The CPU's spin-wait hint (x86 ``pause``; nothing elsewhere)."""

    def codegen(context, builder, sig, args):
        if _X86:
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), []), "llvm.x86.sse2.pause")
            builder.call(fn, [])
        return context.get_dummy_value()

    return types.none(), codegen


_YIELD = "SwitchToThread" if sys.platform == "win32" else "sched_yield"


@intrinsic
def os_yield(typingctx):
    """Give the core to another runnable thread (POSIX ``sched_yield``, Windows
    ``SwitchToThread``)."""

    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(32), []), _YIELD)
        builder.call(fn, [])
        return context.get_dummy_value()

    return types.none(), codegen


@njit(inline="always")
def wait_at_least(arr, idx, target, spins):
    """Wait until ``arr[idx] >= target``: spin ``spins`` times, then yield the core between
    looks (so that a thread waiting on a busy machine does not take the time slice of the one
    it waits for)."""
    n = 0
    while atomic_load(arr, idx) < target:
        if n < spins:
            spin_pause()
            n += 1
        else:
            os_yield()

