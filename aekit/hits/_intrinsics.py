"""LLVM intrinsics that numba does not expose, for the hit detector's kernels (private).

Kept beside the kernels that inline them: numba's cache of a kernel is stamped with every file of
its folder (:mod:`aekit._numba`), so an edit here recompiles them.

* :func:`prefetch` asks the CPU to bring the cache line holding ``arr[idx]`` into every cache
  level ahead of its use (``llvm.prefetch``: a hint; it never faults, not even past the end of
  the array, and changes no result). The hit detector's in-hit loop reads a recording once,
  a few hundred samples per step with work between the reads, and the hardware prefetcher
  alone leaves it waiting on memory (``docs/performance.md``, "State machine at the read
  bound").
* :func:`fma` is ``llvm.fma``: ``a * b + c`` with one rounding. Where ``a * b`` is exact
  (:func:`square_is_exact`: the square of a float32 or 16-bit sample is a float64 without
  rounding) it is the same number as ``a * b + c``, in one instruction instead of two.
"""

from __future__ import annotations

import llvmlite.binding as _llvm
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic

__all__ = ["fma", "prefetch", "square_is_exact"]

# the intrinsic's name carries the pointer type: "p0" since LLVM's opaque pointers (15), "p0i8"
# before
_PREFETCH = "llvm.prefetch.p0" if _llvm.llvm_version_info[0] >= 15 else "llvm.prefetch.p0i8"


@intrinsic
def prefetch(typingctx, arr, idx):
    """Prefetch the cache line of ``arr[idx]`` for reading (1-D contiguous array, integer
    index; nothing is read, so any index is safe)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(idx, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        i = context.cast(builder, args[1], sig.args[1], types.intp)
        i8p = ir.IntType(8).as_pointer()
        ptr = builder.bitcast(builder.gep(ary.data, [i]), i8p)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _PREFETCH)
        # read (0), keep in every level (locality 3), data cache (1)
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.void(arr, idx), codegen


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (``llvm.fma``, float64; vectorised by LLVM like ``+``)."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None

    def codegen(context, builder, sig, args):
        vals = [context.cast(builder, v, t, types.float64) for v, t in zip(args, sig.args)]
        f64 = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(f64, [f64] * 3),
                                            "llvm.fma.f64")
        return builder.call(fn, vals)

    return types.float64(a, b, c), codegen


@intrinsic
def square_is_exact(typingctx, arr):
    """True (a compile-time constant) when the square of every value of ``arr``'s dtype is a
    float64 without rounding: float32 (24-bit significands, 48-bit squares) and integers of at
    most 16 bits. Then ``fma(v, v, s)`` and ``s + v * v`` are the same number."""
    if not isinstance(arr, types.Array):
        return None
    dt = arr.dtype
    exact = ((isinstance(dt, types.Float) and dt.bitwidth <= 32)
             or (isinstance(dt, types.Integer) and dt.bitwidth <= 16))

    def codegen(context, builder, sig, args):
        return context.get_constant(types.boolean, exact)

    return types.boolean(arr), codegen
