"""Numba kernels of the hit detector (private; the API is in :mod:`aekit.hits.detector`).

Two passes per chunk:

1. ``scan_*``: for each block of ``B`` samples, one flag byte saying whether the block holds a
   sample with ``|x| >= threshold`` *or a non-finite sample*. This is a pure read-and-reduce loop
   (integer max over the sign-cleared bit patterns for floats, min/max for integers) that LLVM
   vectorises, so it runs at the speed of ``np.max``. Blocks are independent, so the scan can be
   split over threads (the kernels release the GIL).
2. :func:`process_chunk`: the sequential state machine (threshold, PDT, HDT, HLT, max duration and
   the running feature sums). It visits a sample only where a flag is set or a hit is open and
   jumps over quiet blocks, so on sparse AE signals it costs next to nothing.

The state lives in two small arrays carried from chunk to chunk (see ``ST_*`` / ``SF_*``), which
is what makes any chunking give the same hits as the whole array.

Every kernel allocates nothing and is compiled without reference counting (``_nrt=False``,
see :mod:`aekit._numba`); the small helpers are inlined into the state machine.

Float bit trick: for IEEE floats with the sign bit cleared, the integer order of the bit patterns
is the order of the values, and every NaN pattern is above +inf. So ``max(bits & ~sign) >=
bits(threshold)`` flags a block that has a crossing, an infinity or a NaN, exactly.
"""

from __future__ import annotations

import numpy as np

from aekit.hits._intrinsics import fma, prefetch, square_is_exact
from aekit._numba import njit

# --- integer state (int64 array) -------------------------------------------------------------
ST_IN_HIT = 0       # 1 while a hit is open
ST_FIRST = 1        # global index of the first crossing of the open hit
ST_LAST = 2         # global index of its last crossing so far
ST_PEAK = 3         # global index of its peak (PDT rule)
ST_COUNTS = 4       # positive crossings so far
ST_CTP = 5          # positive crossings up to and including the peak
ST_REARM = 6        # first global index at which a new hit may start (HLT lockout)
ST_PREV_ABOVE = 7   # 1 if the previous sample was >= +threshold (for positive crossings)
ST_MASKED = 8       # number of non-finite samples masked so far
ST_SAT = 9          # 1 if the open hit has a sample at or beyond full scale
ST_APOS = 10        # the lane sums hold the open hit's samples [first, apos)
ST_PVK = 11         # magnitude key of the peak sample (see ``key_of``)
ST_AMK = 12         # magnitude key of the largest |x| of the open hit
ST_SIZE = 13

# --- float state (float64 array) -------------------------------------------------------------
SF_PEAK = 0         # |x| at the peak (raw units)
SF_S2_LAST = 1      # sum of x^2 over [first, last] (raw units; kept when apos > last + 1)
SF_S1_LAST = 2      # sum of |x| over [first, last]
SF_AMAX = 3         # largest |x| of the open hit (the amplitude, whatever the PDT)
SF_SIZE = 4

#: How far ahead of the in-hit unit the detector asks for the samples (bytes; see
#: :func:`aekit.hits._intrinsics.prefetch`).
PREFETCH_BYTES = 8192

#: Lanes of the running sums (a power of two): sample ``g`` goes to lane ``g % LANES``.
LANES = 32
# rows of the lane array (float64, shape (LANE_ROWS, LANES))
LN_S2 = 0           # per-lane sums of x^2
LN_S1 = 1           # per-lane sums of |x|
LN_TMP = 2          # scratch for the pairwise total
LANE_ROWS = 3

# --- parameters (int64 array) ----------------------------------------------------------------
P_HDT = 0           # samples
P_PDT = 1           # samples, -1: no PDT (peak = maximum of the hit)
P_REARM_GAP = 2     # a new hit may start at last crossing + this (HDT/HLT rule, see detector)
P_MAXDUR = 3        # samples, -1: unlimited
P_MASK = 4          # 1: non-finite samples are masked (treated as 0), 0: they stop the kernel
P_UNIT = 5          # samples per unit of the in-hit fast path (<= HDT, see process_chunk)
P_LANE0 = 6         # lane of the detector's first sample: start_index mod LANES
P_SIZE = 7

# --- output columns --------------------------------------------------------------------------
OI_FIRST, OI_LAST, OI_PEAK, OI_COUNTS, OI_CTP, OI_CUT, OI_SAT = range(7)
OI_SIZE = 7
OF_PEAK, OF_S2, OF_S1, OF_AMAX = range(4)
OF_SIZE = 4

# --- return status ---------------------------------------------------------------------------
STATUS_DONE = 0
STATUS_FULL = 1
STATUS_NONFINITE = 2


@njit(_nrt=False)
def scan_bits32(xu, tbits, flags, B, b0, b1):
    """Flag blocks ``b0..b1-1`` of a float32 chunk viewed as uint32 (see module docstring)."""
    n = xu.size
    mask = np.uint32(0x7FFFFFFF)
    for b in range(b0, b1):
        s = b * B
        e = min(s + B, n)
        blk = xu[s:e]
        m = np.uint32(0)
        for j in range(e - s):
            v = np.uint32(blk[j] & mask)
            m = v if v > m else m
        flags[b] = m >= tbits


@njit(_nrt=False)
def scan_bits64(xu, tbits, flags, B, b0, b1):
    """Flag blocks of a float64 chunk viewed as uint64."""
    n = xu.size
    mask = np.uint64(0x7FFFFFFFFFFFFFFF)
    for b in range(b0, b1):
        s = b * B
        e = min(s + B, n)
        blk = xu[s:e]
        m = np.uint64(0)
        for j in range(e - s):
            v = np.uint64(blk[j] & mask)
            m = v if v > m else m
        flags[b] = m >= tbits


@njit(_nrt=False)
def scan_int(x, hi, lo, flags, B, b0, b1):
    """Flag blocks of an integer chunk: any ``x >= hi`` or ``x <= lo`` (hi, lo as int64)."""
    n = x.size
    for b in range(b0, b1):
        s = b * B
        e = min(s + B, n)
        blk = x[s:e]
        mx = blk[0]
        mn = blk[0]
        for j in range(e - s):
            v = blk[j]
            mx = v if v > mx else mx
            mn = v if v < mn else mn
        flags[b] = (np.int64(mx) >= hi) | (np.int64(mn) <= lo)


@njit(inline="always")
def _lane_sums_one_by_one(x, a, b, g0, msk, acc2, acc1, mask):
    """The samples ``x[a:b]`` added to their lanes one at a time (a range's unaligned ends)."""
    inf = np.inf
    for k in range(a, b):
        v = np.float64(x[k])
        if mask and not (abs(v) < inf):
            v = 0.0
        ln = (g0 + k) & msk
        acc2[ln] += v * v
        acc1[ln] += abs(v)


@njit(_nrt=False)
def lane_sums(x, a, b, g0, acc2, acc1, mask):
    """Add the samples ``x[a:b]`` (``x[0]`` has index ``g0`` on the lanes' counter: the
    recording's sample counter, ``start_index`` + the detector's own index) to the lane sums.

    ``acc2[l]`` / ``acc1[l]`` are the float64 sums of ``x^2`` / ``|x|`` over the samples whose
    global index is ``l`` modulo ``L = acc2.size`` (a power of two), each added in index order.
    So a lane's sum depends only on which samples were added, never on how the range was split
    into calls: every chunking gives the same bits. The middle of the range runs over whole
    groups of ``L`` samples aligned to the global index; the inner loop over the lanes is
    element-wise (not a reduction), so LLVM vectorises it without fastmath. With ``mask``
    non-finite samples add 0.
    """
    L = acc2.size
    msk = L - 1
    inf = np.inf
    k = min(b, a + ((-(g0 + a)) & msk))  # the first sample whose global index is aligned
    _lane_sums_one_by_one(x, a, k, g0, msk, acc2, acc1, mask)
    ng = (b - k) // L
    if mask:
        for q in range(ng):
            blk = x[k + q * L:k + q * L + L]
            for ln in range(L):
                v = np.float64(blk[ln])
                v = v if abs(v) < inf else 0.0
                acc2[ln] += v * v
                acc1[ln] += abs(v)
    else:
        # four groups per pass over the lanes: each lane still adds its four samples in index
        # order (the same bits as one group at a time), but the lanes are loaded and stored once
        # per 4 L samples, and the vectorised loop's set-up is paid once per 4 L samples too
        # (0.23 -> 0.16 ns per sample in L1, benchmarks/bench_detect.py's dense signal). More
        # groups per pass exceed LLVM's limit of run-time alias checks and lose the vectors.
        # Where a square is exact (float32 and 16-bit samples) s + x^2 is one fused
        # multiply-add, the same number in one instruction.
        exact = square_is_exact(x)
        q = 0
        while q + 4 <= ng:
            s0 = k + q * L
            b0 = x[s0:s0 + L]
            b1 = x[s0 + L:s0 + 2 * L]
            b2 = x[s0 + 2 * L:s0 + 3 * L]
            b3 = x[s0 + 3 * L:s0 + 4 * L]
            for ln in range(L):
                v0 = np.float64(b0[ln])
                v1 = np.float64(b1[ln])
                v2 = np.float64(b2[ln])
                v3 = np.float64(b3[ln])
                if exact:
                    acc2[ln] = fma(v3, v3, fma(v2, v2, fma(v1, v1, fma(v0, v0, acc2[ln]))))
                else:
                    acc2[ln] = (((acc2[ln] + v0 * v0) + v1 * v1) + v2 * v2) + v3 * v3
                acc1[ln] = (((acc1[ln] + abs(v0)) + abs(v1)) + abs(v2)) + abs(v3)
            q += 4
        while q < ng:
            blk = x[k + q * L:k + q * L + L]
            for ln in range(L):
                v = np.float64(blk[ln])
                acc2[ln] += v * v
                acc1[ln] += abs(v)
            q += 1
    _lane_sums_one_by_one(x, k + ng * L, b, g0, msk, acc2, acc1, mask)


@njit(_nrt=False)
def lane_total(acc, tmp):
    """The lanes' total in a fixed pairwise order: ``(a0+a1)+(a2+a3)...`` level by level."""
    w = acc.size
    for i in range(w):
        tmp[i] = acc[i]
    while w > 1:
        w //= 2
        for i in range(w):
            tmp[i] = tmp[2 * i] + tmp[2 * i + 1]
    return tmp[0]


@njit(inline="always")
def _iabs(v):
    """``|v|`` as int64; the one int64 whose magnitude does not fit, -2^63, gives 2^63 - 1
    (it then ties with +-(2^63 - 1), whose float64 magnitude is the same 2^63)."""
    u = abs(np.int64(v))
    return u if u >= 0 else np.int64(0x7FFFFFFFFFFFFFFF)


@njit(inline="always")
def key_of(x, xk, isint, kmask, k):
    """Magnitude key of sample ``k``: ordered like ``|x|`` (floats: the sign-cleared bit pattern,
    so NaN and inf sort above every finite value; integers: ``|x|`` as int64)."""
    if isint:
        return _iabs(x[k])
    return np.int64(xk[k] & kmask)


@njit(inline="always")
def _stats_bits(xk, s, e, kmask, hik, pa0):
    # one pass: the largest key and the rising edges of key >= hik
    blk = xk[s:e]
    m = e - s
    mx = blk[0] & kmask
    cnt = np.int64(1 if (blk[0] >= hik and pa0 == 0) else 0)
    for k in range(1, m):
        u = blk[k] & kmask
        mx = u if u > mx else mx
        cnt += np.int64(1) if (blk[k] >= hik) & (blk[k - 1] < hik) else np.int64(0)
    return np.int64(mx), cnt


@njit(inline="always")
def _stats_bits32(xk, s, e, kmask, hik, pa0):
    # as _stats_bits in int32 throughout: numba widens int32 arithmetic to int64, so the count
    # is cast back after every add; LLVM then keeps 8 lanes per 256-bit register, not 4
    blk = xk[s:e]
    m = e - s
    mx = np.int32(blk[0] & kmask)
    cnt = np.int32(1 if (blk[0] >= hik and pa0 == 0) else 0)
    for k in range(1, m):
        u = np.int32(blk[k] & kmask)
        mx = u if u > mx else mx
        c = np.int32(1) if (blk[k] >= hik) & (blk[k - 1] < hik) else np.int32(0)
        cnt = np.int32(cnt + c)
    return np.int64(mx), np.int64(cnt)


@njit(inline="always")
def _stats_int(x, s, e, hi, pa0):
    blk = x[s:e]
    m = e - s
    mx = _iabs(blk[0])
    cnt = np.int64(1 if (blk[0] >= hi and pa0 == 0) else 0)
    for k in range(1, m):
        u = _iabs(blk[k])
        mx = u if u > mx else mx
        cnt += np.int64(1) if (blk[k] >= hi) & (blk[k - 1] < hi) else np.int64(0)
    return mx, cnt


@njit(inline="always")
def unit_stats(x, xk, isint, kmask, hik, hi, s, e, pa0):
    """``(largest magnitude key, positive crossings)`` over ``x[s:e]``: two integer reductions
    that LLVM vectorises (``pa0``: whether ``x[s-1] >= +threshold``)."""
    if isint:
        return _stats_int(x, s, e, hi, pa0)
    if xk.itemsize == 4:
        return _stats_bits32(xk, s, e, kmask, hik, pa0)
    return _stats_bits(xk, s, e, kmask, hik, pa0)


@njit(_nrt=False)
def block_flag(x, xk, isint, kmask, hik, hi, lo, s, e):
    """1 if ``x[s:e]`` has a crossing or a non-finite sample (the scan's flag, on demand)."""
    if isint:
        blk = x[s:e]
        mx = blk[0]
        mn = blk[0]
        for j in range(e - s):
            v = blk[j]
            mx = v if v > mx else mx
            mn = v if v < mn else mn
        return 1 if (mx >= hi) | (mn <= lo) else 0
    blk = xk[s:e]
    if xk.itemsize == 4:          # reduce in int32: 8 lanes per 256-bit register, not 4
        m32 = np.int32(0)
        for j in range(e - s):
            u32 = np.int32(blk[j] & kmask)
            m32 = u32 if u32 > m32 else m32
        return 1 if m32 >= hik else 0
    m = blk[0] & kmask
    for j in range(e - s):
        u = blk[j] & kmask
        m = u if u > m else m
    return 1 if m >= hik else 0


@njit(_nrt=False)
def next_flagged(x, xk, isint, kmask, hik, hi, lo, b, nb, B, flags):
    """The first block ``>= b`` (of ``nb``) whose flag is set, scanning unknown flags (2) on the
    way in one tight loop (the up-front scan's loop, run lazily outside hits only)."""
    n = x.size
    while b < nb:
        fl = flags[b]
        if fl == 2:
            fl = block_flag(x, xk, isint, kmask, hik, hi, lo, b * B, min((b + 1) * B, n))
            flags[b] = fl
        if fl != 0:
            return b
        b += 1
    return nb


@njit(_nrt=False)
def process_chunk(x, xk, isint, kmask, hik, infk, flags, B, g0, start, par, hi, lo, sat, st,
                  sf, lanes, out_i, out_f):
    """Run the hit state machine over ``x[start:]`` (global index of ``x[0]`` is ``g0``).

    ``hi``/``lo`` are the threshold and its negative in the dtype of ``x`` (floats; for float32
    rounded up so that ``x >= hi`` iff ``float64(x) >= threshold``) or as int64 (integer data,
    ``hi = ceil(threshold)``). ``xk`` is ``x`` viewed as signed integers of its size (floats) or
    ``x`` itself (``isint``); ``kmask`` clears the sign bit, ``hik`` is the threshold's key and
    ``infk`` the key of +inf (see :func:`key_of`). ``flags``: the scan's flag per block of ``B``
    samples (0/1), or 2 where not scanned yet (then computed here when needed: inside a hit the
    samples are read anyway). ``sat`` is the full scale in raw units as float64 (``inf``: not
    known): a hit with a sample ``|x| >= sat`` is flagged saturated. ``lanes`` holds the open
    hit's lane sums (:func:`lane_sums`). Finished hits are written to ``out_i``/``out_f``.

    Inside an open hit the samples go in units of at most ``par[P_UNIT] <= HDT`` samples,
    ending on a lane group or where max duration ends. A unit is first summarised by one
    vectorised integer pass (largest magnitude key, positive crossings); it is taken whole when
    nothing in it is non-finite, its first crossing is within HDT of the hit's last one (gaps
    inside the unit are shorter than the unit, so shorter than HDT) and no crossing passes max
    duration. If the PDT peak can move in it (a key above the peak's while the PDT runs), its
    new highs are walked in float64 ``|x|`` as sample by sample, and the counts to the new peak
    are one more integer pass. A unit that fails is tried again one lane group at a time, and a
    group that fails goes sample by sample. The sums ``x^2``/``|x|`` do not take part in any
    decision, so they are added afterwards by range (:func:`lane_sums`, in whole passes of four
    aligned groups as the hit goes on, the rest up to the last crossing when the hit ends or the
    chunk does). The keys of the open hit's peak and maximum (``ST_PVK``/``ST_AMK``) are lower
    bounds on this chunk's scale when the dtype changed between chunks (the detector re-keys
    them): wherever a key says a sample may be larger, the floats decide.

    Returns ``(n_out, status, pos)``: ``status`` 0 when the chunk is done, 1 when the output is
    full (call again with ``start=pos``), 2 on a non-finite sample at local index ``pos`` (when
    not masking).
    """
    n = x.size
    cap = out_i.shape[0]
    hdt = par[P_HDT]
    pdt = par[P_PDT]
    gap = par[P_REARM_GAP]
    maxdur = par[P_MAXDUR]
    mask = par[P_MASK] != 0
    unit = par[P_UNIT]
    gl = g0 + par[P_LANE0]      # lane alignment: sample x[k] is in lane (gl + k) % LANES
    inf = np.inf
    acc2 = lanes[LN_S2]
    acc1 = lanes[LN_S1]
    tmp = lanes[LN_TMP]
    galign = ~np.int64(acc2.size - 1)
    galign4 = ~np.int64(4 * acc2.size - 1)
    pfl = max(64 // x.itemsize, 1)      # samples per cache line
    pfd = PREFETCH_BYTES // x.itemsize

    in_hit = st[ST_IN_HIT]
    first = st[ST_FIRST]
    last = st[ST_LAST]
    peak = st[ST_PEAK]
    counts = st[ST_COUNTS]
    ctp = st[ST_CTP]
    rearm = st[ST_REARM]
    prev_above = st[ST_PREV_ABOVE]
    masked = st[ST_MASKED]
    satf = st[ST_SAT]
    apos = st[ST_APOS]
    pvk = st[ST_PVK]
    amk = st[ST_AMK]
    pv = sf[SF_PEAK]
    s2l = sf[SF_S2_LAST]
    s1l = sf[SF_S1_LAST]
    amax = sf[SF_AMAX]

    n_out = 0
    status = STATUS_DONE
    j = start
    slow_end = -1   # local index up to which samples go one by one (a unit's fast try failed)
    sub_end = -1    # local index up to which the units are single lane groups (a unit failed)
    sub = min(acc2.size, unit)
    while j < n:
        if n_out >= cap:
            status = STATUS_FULL
            break
        g = g0 + j
        if in_hit == 1:
            cut = False
            if g - last > hdt:
                end_hit = True          # HDT expired: the hit ended at its last crossing
            else:
                end_hit = False
                b = j // B
                e = min((b + 1) * B, n)
                if flags[b] == 0:
                    # quiet block: no crossing here; the hit is decided at last + HDT + 1
                    stop = last + hdt + 1 - g0
                    prev_above = 0
                    j = stop if stop <= e else e
                    continue
                if j >= slow_end:
                    if j < sub_end:
                        # a unit failed: its lane groups are tried one by one, so that only
                        # the group where something happens goes sample by sample
                        e2 = min(((gl + j + sub) & galign) - gl, j + sub, sub_end)
                    else:
                        # a unit ends on a lane group (the lane sums then start aligned), not
                        # at the block's end: a unit may run into the next block
                        e2 = min(((gl + j + unit) & galign) - gl, n)
                        if e2 <= j:
                            e2 = min(j + unit, n)
                    if maxdur >= 0:
                        # a unit stops where max duration ends: a crossing beyond it cuts the
                        # hit, so the unit before it can still be taken whole
                        md_end = first + maxdur + 1 - g0
                        if j < md_end < e2:
                            e2 = md_end
                    # ask for the samples one prefetch distance ahead of this unit, a line at
                    # a time (the next units' reads then find them in cache)
                    p = j + pfd
                    while p < e2 + pfd:
                        prefetch(x, p)
                        p += pfl
                    mx, cnt = unit_stats(x, xk, isint, kmask, hik, hi, j, e2, prev_above)
                    if mx < hik:
                        # no crossing (and nothing non-finite: those keys are above hik)
                        stop = last + hdt + 1 - g0
                        prev_above = 0
                        j = stop if stop <= e2 else e2
                        continue
                    if mx < infk:
                        lc = e2 - 1
                        while key_of(x, xk, isint, kmask, lc) < hik:
                            lc -= 1
                        fc = j
                        while key_of(x, xk, isint, kmask, fc) < hik:
                            fc += 1
                        if g0 + fc - last <= hdt and (maxdur < 0 or g0 + lc - first <= maxdur):
                            if mx > pvk and (pdt < 0 or g - peak <= pdt):
                                # the peak moves in this unit: walk its new highs while the
                                # PDT runs (each restarts it; without PDT the first sample of
                                # the largest magnitude), then the counts up to the peak
                                # (in float64 |x|, as sample by sample: the keys only
                                # filter, since int64 keys beyond 2^53 and the keys of an
                                # earlier chunk's dtype can order two samples the floats tie)
                                k = j
                                while k < e2 and (pdt < 0 or g0 + k - peak <= pdt):
                                    a = abs(np.float64(x[k]))
                                    if a > pv:
                                        pv = a
                                        pvk = key_of(x, xk, isint, kmask, k)
                                        peak = g0 + k
                                    k += 1
                                if peak >= g:      # it moved (the PDT may end first)
                                    _, c2 = unit_stats(x, xk, isint, kmask, hik, hi, j,
                                                       peak - g0 + 1, prev_above)
                                    ctp = counts + c2
                            counts += cnt
                            last = g0 + lc
                            if mx > amk:
                                k = j
                                while key_of(x, xk, isint, kmask, k) != mx:
                                    k += 1
                                a = abs(np.float64(x[k]))
                                if a > amax:    # (amk may be a lower bound: see _feed_cols)
                                    amax = a
                                    if amax >= sat:
                                        satf = 1
                                amk = mx
                            prev_above = 1 if x[e2 - 1] >= hi else 0
                            # the lanes follow the hit in whole passes of four groups (the
                            # four-group loop of lane_sums, no single groups in between)
                            na = ((last + 1 + par[P_LANE0]) & galign4) - par[P_LANE0]
                            if na > apos:
                                lane_sums(x, apos - g0, na - g0, gl, acc2, acc1, mask)
                                apos = na
                            j = e2
                            continue
                    if e2 - j > sub:
                        sub_end = e2
                        continue
                    slow_end = e2
                # one sample at a time
                v = x[j]
                fv = np.float64(v)
                if not (abs(fv) < inf):
                    if not mask:
                        status = STATUS_NONFINITE
                        break
                    masked += 1
                    prev_above = 0
                    j += 1
                    continue
                cross = (v >= hi) or (v <= lo)
                if cross and maxdur >= 0 and g - first > maxdur:
                    end_hit = True      # cut at max duration; this crossing starts a new hit
                    cut = True
                else:
                    a = abs(fv)
                    above = v >= hi
                    if above and prev_above == 0:
                        counts += 1
                    if a > amax:
                        amax = a
                        amk = key_of(x, xk, isint, kmask, j)
                    if a >= sat:
                        satf = 1
                    if a > pv and (pdt < 0 or g - peak <= pdt):
                        pv = a
                        pvk = key_of(x, xk, isint, kmask, j)
                        peak = g
                        ctp = counts
                    if cross:
                        last = g
                    prev_above = 1 if above else 0
                    j += 1
                    continue
            # the hit ends: its sums up to the last crossing (apos > last + 1: the lanes went
            # past it at the end of an earlier chunk, which kept these sums then)
            if apos <= last + 1:
                lane_sums(x, apos - g0, last + 1 - g0, gl, acc2, acc1, mask)
                apos = last + 1
                s2l = lane_total(acc2, tmp)
                s1l = lane_total(acc1, tmp)
            out_i[n_out, OI_FIRST] = first
            out_i[n_out, OI_LAST] = last
            out_i[n_out, OI_PEAK] = peak
            out_i[n_out, OI_COUNTS] = counts
            out_i[n_out, OI_CTP] = ctp
            out_i[n_out, OI_CUT] = 1 if cut else 0
            out_i[n_out, OI_SAT] = satf
            out_f[n_out, OF_PEAK] = pv
            out_f[n_out, OF_S2] = s2l
            out_f[n_out, OF_S1] = s1l
            out_f[n_out, OF_AMAX] = amax
            n_out += 1
            in_hit = 0
            rearm = g if cut else last + gap
            continue
        else:
            b = j // B
            if flags[b] != 1:
                b2 = next_flagged(x, xk, isint, kmask, hik, hi, lo, b, flags.size, B, flags)
                if b2 != b:
                    prev_above = 0
                    j = b2 * B
                    continue
            e = min((b + 1) * B, n)
            started = False
            while j < e:
                v = x[j]
                fv = np.float64(v)
                if not (abs(fv) < inf):
                    if not mask:
                        status = STATUS_NONFINITE
                        break
                    masked += 1
                    prev_above = 0
                    j += 1
                    continue
                above = v >= hi
                if (above or v <= lo) and g0 + j >= rearm:
                    # first crossing: a new hit (which the last one's failed unit, if any,
                    # does not concern: its units start whole)
                    in_hit = 1
                    slow_end = -1
                    sub_end = -1
                    first = g0 + j
                    last = first
                    peak = first
                    a = abs(fv)
                    pv = a
                    amax = a
                    pvk = key_of(x, xk, isint, kmask, j)
                    amk = pvk
                    satf = 1 if a >= sat else 0
                    acc2[:] = 0.0
                    acc1[:] = 0.0
                    apos = first
                    counts = 1 if (above and prev_above == 0) else 0
                    ctp = counts
                    prev_above = 1 if above else 0
                    j += 1
                    started = True
                    break
                prev_above = 1 if above else 0
                j += 1
            if status == STATUS_NONFINITE:
                break
            if started:
                continue

    if status == STATUS_DONE and in_hit == 1:
        # end of the chunk inside a hit: keep the sums up to the last crossing (in case the hit
        # ends without another crossing) and take the rest of the chunk into the lanes
        if apos <= last + 1:
            lane_sums(x, apos - g0, last + 1 - g0, gl, acc2, acc1, mask)
            apos = last + 1
            s2l = lane_total(acc2, tmp)
            s1l = lane_total(acc1, tmp)
        if g0 + n > apos:
            lane_sums(x, apos - g0, n, gl, acc2, acc1, mask)
            apos = g0 + n

    st[ST_IN_HIT] = in_hit
    st[ST_FIRST] = first
    st[ST_LAST] = last
    st[ST_PEAK] = peak
    st[ST_COUNTS] = counts
    st[ST_CTP] = ctp
    st[ST_REARM] = rearm
    st[ST_PREV_ABOVE] = prev_above
    st[ST_MASKED] = masked
    st[ST_SAT] = satf
    st[ST_APOS] = apos
    st[ST_PVK] = pvk
    st[ST_AMK] = amk
    sf[SF_PEAK] = pv
    sf[SF_S2_LAST] = s2l
    sf[SF_S1_LAST] = s1l
    sf[SF_AMAX] = amax
    return n_out, status, j


@njit(_nrt=False)
def fill_spectrum_rows(rows, x, g0, tb, tb_start, starts, lens, dc_eps, dc, scratch):
    """Fill each row of ``rows`` (``(k, nfft)`` float64) with one hit's spectrum window minus its
    mean, zero-padded, straight from the samples: row ``r`` takes the global samples
    ``[starts[r], starts[r] + lens[r])`` from the retained tail ``tb`` (global start
    ``tb_start``) and the chunk ``x`` (global start ``g0``). Non-finite samples (masked ones)
    are 0. ``dc[r]`` is set when the window is nothing but DC (its range is within ``dc_eps``
    of its largest magnitude). Raw units: the frequencies do not depend on the scale.

    The mean, maximum and minimum are taken over lanes (``scratch``: ``(3, L)``), element-wise
    in the inner loop so that LLVM vectorises it, then combined in a fixed order: each row's
    result depends on its samples only.
    """
    inf = np.inf
    nfft = rows.shape[1]
    L = scratch.shape[1]
    ssum = scratch[0]
    shi = scratch[1]
    slo = scratch[2]
    pfl = max(64 // x.itemsize, 1)
    for r in range(rows.shape[0]):
        row = rows[r]
        s = starts[r]
        m = lens[r]
        if r + 1 < rows.shape[0]:
            # the next row's samples are elsewhere in the chunk (a hit's start, read long
            # ago): ask for them now, so that this row's work hides their latency
            p = max(starts[r + 1] - g0, 0)
            pe = min(starts[r + 1] + lens[r + 1] - g0, x.size)
            while p < pe:
                prefetch(x, p)
                p += pfl
        nt = min(max(g0 - s, 0), m)          # samples from the tail
        src = tb[s - tb_start:s - tb_start + nt]     # a slice: unit stride, no index checks
        head = row[:nt]
        for i in range(nt):
            v = src[i]
            head[i] = v if abs(v) < inf else 0.0
        xs = s + nt - g0
        seg = x[xs:xs + m - nt]
        out = row[nt:m]
        for i in range(m - nt):
            v = np.float64(seg[i])
            out[i] = v if abs(v) < inf else 0.0
        ssum[:] = 0.0
        shi[:] = row[0]
        slo[:] = row[0]
        ng = m // L
        q = 0
        while q + 4 <= ng:        # four groups per pass, each lane in index order (as lane_sums)
            s0 = q * L
            b0 = row[s0:s0 + L]
            b1 = row[s0 + L:s0 + 2 * L]
            b2 = row[s0 + 2 * L:s0 + 3 * L]
            b3 = row[s0 + 3 * L:s0 + 4 * L]
            for ln in range(L):
                v0 = b0[ln]
                v1 = b1[ln]
                v2 = b2[ln]
                v3 = b3[ln]
                ssum[ln] = (((ssum[ln] + v0) + v1) + v2) + v3
                h = max(max(v0, v1), max(v2, v3))
                lw = min(min(v0, v1), min(v2, v3))
                shi[ln] = h if h > shi[ln] else shi[ln]
                slo[ln] = lw if lw < slo[ln] else slo[ln]
            q += 4
        while q < ng:
            blk = row[q * L:q * L + L]
            for ln in range(L):
                v = blk[ln]
                ssum[ln] += v
                shi[ln] = v if v > shi[ln] else shi[ln]
                slo[ln] = v if v < slo[ln] else slo[ln]
            q += 1
        tot = 0.0
        hi = shi[0]
        lo = slo[0]
        for ln in range(L):
            tot += ssum[ln]
            hi = shi[ln] if shi[ln] > hi else hi
            lo = slo[ln] if slo[ln] < lo else lo
        for i in range(ng * L, m):
            v = row[i]
            tot += v
            hi = v if v > hi else hi
            lo = v if v < lo else lo
        dc[r] = hi - lo <= dc_eps * max(abs(hi), abs(lo))
        mean = tot / m
        for i in range(m):
            row[i] -= mean
        row[m:nfft] = 0.0


@njit(_nrt=False)
def peak_centroid(spec, df, power, fp, fc, mag):
    """Per row of an rfft ``spec``: the frequency of the first bin of largest magnitude and the
    centroid weighted by ``|X|`` (``power`` false) or ``|X|^2``; NaN when the spectrum is 0.
    ``mag``: scratch of at least ``spec.shape[1]`` float64. The magnitudes are computed
    element-wise (vectorised), the sums in 8 lanes combined in a fixed order."""
    nb = spec.shape[1]
    L = 8
    for r in range(spec.shape[0]):
        srow = spec[r]
        mg = mag[:nb]
        for i in range(nb):
            re = srow[i].real
            im = srow[i].imag
            p = re * re + im * im
            mg[i] = p if power else np.sqrt(p)
        t0 = t1 = t2 = t3 = t4 = t5 = t6 = t7 = 0.0
        m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = 0.0
        b0 = b1 = b2 = b3 = b4 = b5 = b6 = b7 = -1.0
        ng = nb // L
        for q in range(ng):
            k = q * L
            w0 = mg[k]
            w1 = mg[k + 1]
            w2 = mg[k + 2]
            w3 = mg[k + 3]
            w4 = mg[k + 4]
            w5 = mg[k + 5]
            w6 = mg[k + 6]
            w7 = mg[k + 7]
            t0 += w0
            t1 += w1
            t2 += w2
            t3 += w3
            t4 += w4
            t5 += w5
            t6 += w6
            t7 += w7
            m0 += w0 * k
            m1 += w1 * (k + 1)
            m2 += w2 * (k + 2)
            m3 += w3 * (k + 3)
            m4 += w4 * (k + 4)
            m5 += w5 * (k + 5)
            m6 += w6 * (k + 6)
            m7 += w7 * (k + 7)
            b0 = w0 if w0 > b0 else b0
            b1 = w1 if w1 > b1 else b1
            b2 = w2 if w2 > b2 else b2
            b3 = w3 if w3 > b3 else b3
            b4 = w4 if w4 > b4 else b4
            b5 = w5 if w5 > b5 else b5
            b6 = w6 if w6 > b6 else b6
            b7 = w7 if w7 > b7 else b7
        tot = ((t0 + t1) + (t2 + t3)) + ((t4 + t5) + (t6 + t7))
        mom = ((m0 + m1) + (m2 + m3)) + ((m4 + m5) + (m6 + m7))
        for i in range(ng * L, nb):
            tot += mg[i]
            mom += mg[i] * i
        best = max(max(max(b0, b1), max(b2, b3)), max(max(b4, b5), max(b6, b7)))
        for i in range(ng * L, nb):
            best = mg[i] if mg[i] > best else best
        kbest = 0
        while mg[kbest] != best:
            kbest += 1
        if tot > 0:
            fp[r] = kbest * df
            fc[r] = mom / tot * df
        else:
            fp[r] = np.nan
            fc[r] = np.nan
