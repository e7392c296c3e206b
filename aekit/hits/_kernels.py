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

Float bit trick: for IEEE floats with the sign bit cleared, the integer order of the bit patterns
is the order of the values, and every NaN pattern is above +inf. So ``max(bits & ~sign) >=
bits(threshold)`` flags a block that has a crossing, an infinity or a NaN, exactly.
"""

from __future__ import annotations

import numpy as np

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
ST_SIZE = 10

# --- float state (float64 array) -------------------------------------------------------------
SF_PEAK = 0         # |x| at the peak (raw units)
SF_S2 = 1           # running sum of x^2 from the first crossing (raw units)
SF_S1 = 2           # running sum of |x|
SF_S2_LAST = 3      # the sums up to and including the last crossing
SF_S1_LAST = 4
SF_AMAX = 5         # largest |x| of the open hit (the amplitude, whatever the PDT)
SF_SIZE = 6

# --- parameters (int64 array) ----------------------------------------------------------------
P_HDT = 0           # samples
P_PDT = 1           # samples, -1: no PDT (peak = maximum of the hit)
P_REARM_GAP = 2     # a new hit may start at last crossing + this (HDT/HLT rule, see detector)
P_MAXDUR = 3        # samples, -1: unlimited
P_MASK = 4          # 1: non-finite samples are masked (treated as 0), 0: they stop the kernel
P_SIZE = 5

# --- output columns --------------------------------------------------------------------------
OI_FIRST, OI_LAST, OI_PEAK, OI_COUNTS, OI_CTP, OI_CUT, OI_SAT = range(7)
OI_SIZE = 7
OF_PEAK, OF_S2, OF_S1, OF_AMAX = range(4)
OF_SIZE = 4

# --- return status ---------------------------------------------------------------------------
STATUS_DONE = 0
STATUS_FULL = 1
STATUS_NONFINITE = 2


@njit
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


@njit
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


@njit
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


@njit
def process_chunk(x, flags, B, g0, start, par, hi, lo, sat, st, sf, out_i, out_f):
    """Run the hit state machine over ``x[start:]`` (global index of ``x[0]`` is ``g0``).

    ``hi``/``lo`` are the threshold and its negative in the dtype of ``x`` (floats; for float32
    rounded up so that ``x >= hi`` iff ``float64(x) >= threshold``) or as int64 (integer data,
    ``hi = ceil(threshold)``). ``sat`` is the full scale in raw units as float64 (``inf``: not
    known): a hit with a sample ``|x| >= sat`` is flagged saturated. Finished hits are written to
    ``out_i``/``out_f``.

    Inside an open hit a block with crossings is first tried in one pass that only adds up the
    block (sums in the same sequential order as the sample-by-sample rule, so the results are
    bit-identical): it is accepted when no gap between crossings exceeds HDT, no crossing passes
    max duration, there is no non-finite sample and the PDT peak cannot move (the block's maximum
    is not above the current peak, or the PDT has passed). Otherwise the block is redone sample by
    sample.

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
    inf = np.inf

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
    pv = sf[SF_PEAK]
    s2 = sf[SF_S2]
    s1 = sf[SF_S1]
    s2l = sf[SF_S2_LAST]
    s1l = sf[SF_S1_LAST]
    amax = sf[SF_AMAX]

    n_out = 0
    status = STATUS_DONE
    j = start
    slow_end = -1   # local index up to which blocks go sample by sample (a fast try failed)
    while j < n:
        if n_out >= cap:
            status = STATUS_FULL
            break
        g = g0 + j
        if in_hit == 1:
            if g - last > hdt:
                # HDT expired: the hit ended at its last crossing.
                out_i[n_out, OI_FIRST] = first
                out_i[n_out, OI_LAST] = last
                out_i[n_out, OI_PEAK] = peak
                out_i[n_out, OI_COUNTS] = counts
                out_i[n_out, OI_CTP] = ctp
                out_i[n_out, OI_CUT] = 0
                out_i[n_out, OI_SAT] = satf
                out_f[n_out, OF_PEAK] = pv
                out_f[n_out, OF_S2] = s2l
                out_f[n_out, OF_S1] = s1l
                out_f[n_out, OF_AMAX] = amax
                n_out += 1
                in_hit = 0
                rearm = last + gap
                continue
            b = j // B
            e = min((b + 1) * B, n)
            if flags[b] == 0:
                # quiet block: no crossing here, only the sums move (in case the hit goes on)
                stop = last + hdt + 1 - g0  # the hit is decided there if nothing crosses
                if stop <= e:
                    prev_above = 0
                    j = stop
                    continue
                for k in range(j, e):
                    fv = np.float64(x[k])
                    s2 += fv * fv
                    s1 += abs(fv)
                prev_above = 0
                j = e
                continue
            if j >= slow_end:
                # fast try of the block [j, e): local copies, committed only if it is valid
                t2 = s2
                t1 = s1
                t2l = s2l
                t1l = s1l
                lastc = last
                maxgap = np.int64(0)
                cnt = np.int64(0)
                pa = prev_above
                bmax = 0.0
                ok = True
                for k in range(j, e):
                    v = x[k]
                    fv = np.float64(v)
                    a = abs(fv)
                    if not (a < inf):
                        ok = False
                        break
                    t2 += fv * fv
                    t1 += a
                    bmax = a if a > bmax else bmax
                    above = v >= hi
                    if above or v <= lo:
                        gk = g0 + k
                        d = gk - lastc
                        maxgap = d if d > maxgap else maxgap
                        lastc = gk
                        t2l = t2
                        t1l = t1
                    if above and pa == 0:
                        cnt += 1
                    pa = 1 if above else 0
                if ok and maxgap <= hdt and (maxdur < 0 or lastc - first <= maxdur) and \
                        (bmax <= pv or (pdt >= 0 and g - peak > pdt)):
                    s2 = t2
                    s1 = t1
                    s2l = t2l
                    s1l = t1l
                    last = lastc
                    counts += cnt
                    amax = bmax if bmax > amax else amax
                    if bmax >= sat:
                        satf = 1
                    stop = last + hdt + 1 - g0
                    if stop < e:
                        # the hit ends inside the block (HDT after its last crossing): stop
                        # there so that it is emitted now; nothing after it crosses
                        prev_above = 0
                        j = stop
                    else:
                        prev_above = pa
                        j = e
                    continue
                slow_end = e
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
                # cut at max duration; this crossing starts a new hit right away
                out_i[n_out, OI_FIRST] = first
                out_i[n_out, OI_LAST] = last
                out_i[n_out, OI_PEAK] = peak
                out_i[n_out, OI_COUNTS] = counts
                out_i[n_out, OI_CTP] = ctp
                out_i[n_out, OI_CUT] = 1
                out_i[n_out, OI_SAT] = satf
                out_f[n_out, OF_PEAK] = pv
                out_f[n_out, OF_S2] = s2l
                out_f[n_out, OF_S1] = s1l
                out_f[n_out, OF_AMAX] = amax
                n_out += 1
                in_hit = 0
                rearm = g
                continue
            a = abs(fv)
            s2 += fv * fv
            s1 += a
            above = v >= hi
            if above and prev_above == 0:
                counts += 1
            if a > amax:
                amax = a
            if a >= sat:
                satf = 1
            if a > pv and (pdt < 0 or g - peak <= pdt):
                pv = a
                peak = g
                ctp = counts
            if cross:
                last = g
                s2l = s2
                s1l = s1
            prev_above = 1 if above else 0
            j += 1
        else:
            b = j // B
            if flags[b] == 0:
                prev_above = 0
                j = (b + 1) * B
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
                    # first crossing: a new hit
                    in_hit = 1
                    first = g0 + j
                    last = first
                    peak = first
                    a = abs(fv)
                    pv = a
                    amax = a
                    satf = 1 if a >= sat else 0
                    s2 = fv * fv
                    s1 = a
                    s2l = s2
                    s1l = s1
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
    sf[SF_PEAK] = pv
    sf[SF_S2] = s2
    sf[SF_S1] = s1
    sf[SF_S2_LAST] = s2l
    sf[SF_S1_LAST] = s1l
    sf[SF_AMAX] = amax
    return n_out, status, j
