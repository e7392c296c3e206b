"""Numba kernel of the seam search (private; used by :mod:`aekit.batch.detect`).

A long trace is cut into pieces that are detected independently. A cut at sample ``s`` is exact
(the pieces give the hits of the whole trace, feature for feature) when the streaming detector
is provably idle at ``s`` whatever came before: no hit open, no lockout running, the previous
sample below the threshold. That holds when the ``q = HDT + HLT`` samples before ``s``
(``max(HDT, HLT)`` for ``hlt_origin="last"``) are all below the threshold (see
``docs/scale.md``): a hit open before them has ended (more than HDT samples without a crossing)
and its lockout, which runs to ``last + gap - 1`` with ``gap - 1 = q``, is over.
"""

from __future__ import annotations

from aekit._numba import njit


# signature: (1-D int16/int32/int64/float32/float64 array, scalar, scalar, int64, int64) -> int64
@njit
def next_seam(x, hi, lo, b, q):
    """First ``s >= b`` such that ``x[s-q:s]`` are all quiet (``lo < x < hi``); ``x.size`` if none.

    Samples before index 0 count as quiet (a detector that has seen nothing is idle), so any
    ``s <= q`` qualifies when ``x[:s]`` is quiet. A NaN is never quiet. ``b <= 0`` gives 0.
    """
    n = x.size
    if b <= 0:
        return 0
    if b >= n:
        return n
    j = b - q
    run = 0
    if j <= 0:
        j = 0
        run = q
    for i in range(j, n):
        if i >= b and run >= q:
            return i
        v = x[i]
        if v < hi and v > lo:
            run += 1
        else:
            run = 0
    return n
