"""The step loop: contact forces (per pair), gather + local damping + central-difference update
(per particle), platens, then the recorders' kernels (:mod:`dem._kernels.record`).

One call runs up to ``nsteps`` steps and returns early with a code when Python has to act
(neighbour-list rebuild, new cracks for the MTM clustering, a stop rule, a blow-up).

Threads: :func:`run_chunk` runs the compiled :func:`thread_main` on the calling thread and on
helper threads of a pool (the kernel releases the GIL), each for the whole call, every step:
no threading layer, no fork and join per step. Each step has three phases: A, pair forces, and B, the particle update,
are cut into work blocks (``blocks.pblk``, ``blocks.qblk``) that the threads claim one at a time
from a shared counter (:func:`_claim`: the first thread from the front of the list, the second
from the back, so each keeps about the same half of the specimen in its cache from step to
step, while the split follows the work); C, the serial bookkeeping and recorders
(:func:`_serial_phase`), runs on whichever thread claims it. Between phases the threads wait
for the phase's done-counter (:mod:`dem._kernels.sync`: spin, then yield the core). This
replaced two numba ``prange`` regions per step, whose fork and join put the other thread to
sleep and woke it twice per step (docs/performance.md, "One parallel region per call").

Every block writes only its own pair / particle / block slots, and the per-particle gather walks
a fixed CSR map, so results do not depend on the number of threads, nor on which thread ran a
block. A thread that arrives late (a helper that starts after the others are done, or one the
OS holds back) finds its step's blocks taken and catches up, so the call always finishes.

The block kernels and :func:`thread_main` are compiled without numba's reference counting
(``_nrt=False``; they allocate nothing): counting every array passed to the inlined contact
law, atomically, on cache lines both threads write, cost more than the law itself.
"""

from __future__ import annotations

import os

import numpy as np

from aekit._numba import njit
from dem._kernels.sync import atomic_add, atomic_cas, atomic_load, atomic_store, wait_at_least
from dem._kernels.contacts import (DAMP, EMOD, FRIC, INVKRATIO, PBCOH, PBMCF, PBTANFA, PBTEN,
                                   THICK, pair_force)
from dem._kernels.record import (IBADP, IBADSTEP, INCRACK, INHIST, INSENS, IPLATENS, ISTEP,
                                 NCRACK, NHIST, RPEAK, RSTRAIN, RSTRESS, RTIME, mtm_accumulate,
                                 record_cracks, record_history, record_sensors)

__all__ = ["run_chunk", "RET_CHUNK", "RET_REBUILD", "RET_CRACKS", "RET_STOP", "RET_BLOWUP"]

RET_CHUNK, RET_REBUILD, RET_CRACKS, RET_STOP, RET_BLOWUP = 0, 1, 2, 3, 4
# wall state columns
WYB, WYT, WV, WH0, WWIDTH, WTRAVEL, WFB, WFT = range(8)
# re-exported for the Python side (one place to look up a column)
_COLUMNS = (RTIME, RPEAK, RSTRESS, RSTRAIN, ISTEP, INCRACK, INHIST, INSENS, IBADP, IBADSTEP,
            IPLATENS, NHIST, NCRACK)


@njit
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit
def _platens(walls, yb, yt, dt, t, platens):
    """Sum the platen forces, move the platens; return (stress, strain, top, bottom) in Pa."""
    wst = walls.wst
    fbs = 0.0
    fts = 0.0
    if platens:
        wf = walls.wf
        wlist = walls.wlist
        for a in range(wlist.shape[0]):
            p = wlist[a]
            fbs += wf[p, 0]
            fts += wf[p, 1]
        wst[WFB] = fbs
        wst[WFT] = fts
        wst[WYB] = yb + wst[WV] * dt
        wst[WYT] = yt - wst[WV] * dt
        wst[WTRAVEL] += wst[WV] * dt
    area = wst[WWIDTH] * t
    sb = fbs / area
    st = fts / area
    stress = 0.5 * (sb + st)
    strain = (wst[WH0] - (yt - yb)) / wst[WH0] if platens else 0.0
    return stress, strain, st, sb


# ---- the two parallel phases, one work block at a time ----

@njit(_nrt=False)
def _pairs_block(b, dt, part, con, blocks, laws):
    """Phase A on pair block b: each pair's forces, written into its particles' force slots."""
    ps = part.ps
    pc = part.pc
    pi = con.pi
    pj = con.pj
    kind = con.kind
    jset = con.jset
    bonded = con.bonded
    cs = con.cs
    broke = con.broke
    pk = con.pk
    gslot = con.gslot
    gbuf = con.gbuf
    pblk = blocks.pblk
    mat = laws.mat
    jp = laws.jp
    fric = mat[FRIC]
    pbten = mat[PBTEN]
    pbcoh = mat[PBCOH]
    pbtanfa = mat[PBTANFA]
    pbmcf = mat[PBMCF]
    knfac = 2.0 * mat[EMOD] * mat[THICK]
    invkratio = mat[INVKRATIO]
    c = 0
    for k0 in range(pblk[b], pblk[b + 1]):
        k = np.uint64(k0)
        mode, fx, fy, mi, mj = pair_force(k, ps, pc, pi, pj, kind, jset, bonded, cs, pk, jp,
                                          dt, fric, pbten, pbcoh, pbtanfa, pbmcf, knfac,
                                          invkratio)
        # the pair's contributions to i and to j, in their particles' slots (the only copy of
        # the pair's forces: dem.state.pair_forces reads them back)
        si = gslot[k, 0]
        sj = gslot[k, 1]
        gbuf[si, 0] = -fx
        gbuf[si, 1] = -fy
        gbuf[si, 2] = mi
        gbuf[sj, 0] = fx
        gbuf[sj, 1] = fy
        gbuf[sj, 2] = mj
        if mode != 0:
            broke[k] = mode
            c += 1
    blocks.bbrk[b] = c


@njit(_nrt=False)
def _particles_block(b, dt, yb, yt, kw, alpha, part, con, walls, blocks):
    """Phase B on particle block b: gather, platens, local damping, central-difference update."""
    ps = part.ps
    pc = part.pc
    xref = part.xref
    gbuf = con.gbuf
    nslot = gbuf.shape[0] // max(ps.shape[0], 1)
    wflag = walls.wflag
    wf = walls.wf
    qblk = blocks.qblk
    mx = 0.0
    bad = -1
    for p0 in range(qblk[b], qblk[b + 1]):
        p = np.uint64(p0)
        fx = 0.0
        fy = 0.0
        mm = 0.0
        # the particle's contributions in increasing pair index (its cidx order): the same
        # sums as a gather through cidx; unused slots add 0.0, which changes no sum (a sum
        # that starts at +0.0 is never -0.0)
        g0 = p * np.uint64(nslot)
        for e in range(nslot):
            g = g0 + np.uint64(e)
            fx += gbuf[g, 0]
            fy += gbuf[g, 1]
            mm += gbuf[g, 2]
        r = pc[p, 0]
        if wflag[p] != 0:
            fb = 0.0
            ft = 0.0
            ovb = r - (ps[p, 1] - yb)
            if ovb > 0.0:
                fb = kw * ovb
            ovt = ps[p, 1] + r - yt
            if ovt > 0.0:
                ft = kw * ovt
            fy += fb - ft
            wf[p, 0] = fb
            wf[p, 1] = ft
        vx = ps[p, 2]
        vy = ps[p, 3]
        w = ps[p, 4]
        if alpha > 0.0:
            fx -= alpha * abs(fx) * _sign(vx)
            fy -= alpha * abs(fy) * _sign(vy)
            mm -= alpha * abs(mm) * _sign(w)
        minv = pc[p, 3] * dt
        vx += fx * minv
        vy += fy * minv
        w += mm * pc[p, 4] * dt
        ps[p, 2] = vx
        ps[p, 3] = vy
        ps[p, 4] = w
        ps[p, 0] += vx * dt
        ps[p, 1] += vy * dt
        ps[p, 5] += w * dt
        ddx = ps[p, 0] - xref[p, 0]
        ddy = ps[p, 1] - xref[p, 1]
        dd = ddx * ddx + ddy * ddy
        if dd > mx:
            mx = dd
        sp = (vx * vx + vy * vy) * dt * dt
        # a spinning disc is not unstable by itself (a disc held only by a smooth joint can
        # spin up freely), so the spin is checked for finiteness only
        if not (sp < 0.0625 * r * r) or not (abs(w) < 1e300):
            if bad < 0:
                bad = p0
    blocks.qmax[b] = mx
    blocks.qbad[b] = bad


@njit
def _serial_phase(step, dt, skin, stop, yb, yt, platens, mtm_on, part, con, walls, blocks,
                  laws, clock, hist_b, crack_b, sens_b, mtm_b):
    """Phase C of a step (one thread): reductions, platens, the recorders, the stop rules.

    Returns -1 to go on, else the code the kernel call returns with (RET_...)."""
    rs = clock.rs
    ris = clock.ris
    qmax = blocks.qmax
    qbad = blocks.qbad
    wst = walls.wst
    bad = -1
    mx = 0.0
    for b in range(qmax.shape[0]):
        if qmax[b] > mx:
            mx = qmax[b]
        if bad < 0 and qbad[b] >= 0:
            bad = qbad[b]
    ris[ISTEP] = step + 1
    rs[RTIME] += dt
    if bad >= 0:
        ris[IBADP] = bad
        ris[IBADSTEP] = step
        return RET_BLOWUP
    stress, strain, st, sb = _platens(walls, yb, yt, dt, laws.mat[THICK], platens)
    rs[RSTRESS] = stress
    rs[RSTRAIN] = strain
    if stress > rs[RPEAK]:
        rs[RPEAK] = stress
    nnew = record_cracks(step, dt, strain, part, con, blocks, crack_b, ris)
    record_sensors(step, strain, part.ps, sens_b, ris)
    if mtm_on and mtm_b.n_ev > 0:
        mtm_accumulate(step, dt, strain, part, con, mtm_b)
    # stop rules
    stopping = False
    if stop[1] >= 0 and strain >= stop[1]:
        stopping = True
    if stop[2] >= 0 and rs[RPEAK] >= stop[3] and stress < (1.0 - stop[2]) * rs[RPEAK]:
        stopping = True
    record_history(step, dt, strain, stress, st, sb, stopping, hist_b, ris)
    if stopping:
        return RET_STOP
    if stop[0] >= 0 and step + 1 >= stop[0]:
        return RET_STOP
    # the rebuild test comes first: a crack cascade (cracks in consecutive steps) must not
    # put off the neighbour-list rebuild; new cracks are registered on either return
    if mx > 0.25 * skin * skin or (platens and wst[WTRAVEL] > 0.5 * skin):
        return RET_REBUILD
    if mtm_on and nnew > 0:
        return RET_CRACKS
    return -1


# ---- the threads' shared region: work hand-out and waits (dem._kernels.sync) ----
# sync words, one per 64-byte cache line
_SA, _DA, _SB, _DB, _SC, _DC, _EXIT, _CODE, _NDONE = (8 * q for q in range(9))
NSYNC = 8 * 9
_FMASK = (1 << 20) - 1
#: spin-waits before a waiting thread starts yielding its core (a few microseconds)
SPINS = 300


def new_sync() -> np.ndarray:
    """The shared counters of one kernel call (a claim word starts at a step tag of -1)."""
    s = np.zeros(NSYNC, np.int64)
    s[_SA] = -(1 << 40)
    s[_SB] = -(1 << 40)
    return s


@njit(inline="always")
def _claim(sync, w, s, nb, back):
    """Hand out the next block of this step's phase, counting from the front (or, for
    ``back``, from the back) of the block list; -1 when none is left.

    The claim word packs (step tag << 40 | blocks taken from the front << 20 | from the back);
    a word tagged with an earlier step has none taken yet, one with a later step means this
    thread is late and every block of its step is done (so no reset, and no ABA)."""
    while True:
        v = atomic_load(sync, w)
        tag = v >> 40
        if tag > s:
            return -1
        f = 0
        bk = 0
        if tag == s:
            f = (v >> 20) & _FMASK
            bk = v & _FMASK
        if f + bk >= nb:
            return -1
        if back:
            new = (s << 40) | (f << 20) | (bk + 1)
            blk = nb - 1 - bk
        else:
            new = (s << 40) | ((f + 1) << 20) | bk
            blk = f
        if atomic_cas(sync, w, v, new):
            return blk


@njit(_nrt=False)
def thread_main(t, nsteps, dt, skin, stop, sync, part, con, walls, blocks, laws, clock,
                 hist_b, crack_b, sens_b, mtm_b):
    """What each of a kernel call's threads runs (thread ``t``): every step's blocks (claimed,
    so the threads balance the work), the waits, and phase C on whichever thread claims it.

    The first thread takes blocks from the front and the second from the back, so each keeps
    roughly the same half of the specimen (and its cache lines) from step to step. A thread
    that arrives late finds its step's work taken and catches up; so the call finishes even if
    a helper starts only after the others are done."""
    back = (t % 2) == 1
    nbp = blocks.pblk.shape[0] - 1
    nbq = blocks.qblk.shape[0] - 1
    mat = laws.mat
    alpha = mat[DAMP]
    kw = 2.0 * mat[EMOD] * mat[THICK]
    platens = clock.ris[IPLATENS] != 0
    mtm_on = mtm_b.on
    wst = walls.wst
    s = 0
    while True:
        while True:
            b = _claim(sync, _SA, s, nbp, back)
            if b < 0:
                break
            _pairs_block(b, dt, part, con, blocks, laws)
            atomic_add(sync, _DA, 1)
        wait_at_least(sync, _DA, (s + 1) * nbp, SPINS)
        yb = wst[WYB]
        yt = wst[WYT]
        while True:
            b = _claim(sync, _SB, s, nbq, back)
            if b < 0:
                break
            _particles_block(b, dt, yb, yt, kw, alpha, part, con, walls, blocks)
            atomic_add(sync, _DB, 1)
        wait_at_least(sync, _DB, (s + 1) * nbq, SPINS)
        if atomic_cas(sync, _SC, s, s + 1):
            step = clock.ris[ISTEP]
            code = _serial_phase(step, dt, skin, stop, yb, yt, platens, mtm_on, part, con,
                                 walls, blocks, laws, clock, hist_b, crack_b, sens_b, mtm_b)
            if code < 0 and s + 1 >= nsteps:
                code = RET_CHUNK
            if code >= 0:
                sync[_CODE] = code
                sync[_NDONE] = s + 1
                atomic_store(sync, _EXIT, 1)
            atomic_store(sync, _DC, s + 1)
        else:
            wait_at_least(sync, _DC, s + 1, SPINS)
        if atomic_load(sync, _EXIT) != 0:
            return
        s += 1


_POOL = None


def _forget_pool() -> None:
    # a forked child has the pool object but none of its threads
    global _POOL
    _POOL = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _pool():
    """The helper threads of :func:`run_chunk` (one fewer than the most threads), made once."""
    global _POOL
    if _POOL is None:
        from concurrent.futures import ThreadPoolExecutor

        from aekit._numba import max_threads
        _POOL = ThreadPoolExecutor(max_workers=max(1, max_threads() - 1),
                                   thread_name_prefix="dem-step")
    return _POOL


def run_chunk(nsteps, dt, skin, stop, part, con, walls, blocks, laws, clock, hist_b, crack_b,
              sens_b, mtm_b, threads=1):
    """Run up to ``nsteps`` steps on ``threads`` threads; return ``(code, steps done)``.

    The calling thread runs :func:`thread_main` as thread 0 and ``threads - 1`` helper threads
    (a pool kept for the process) run the others; the kernel holds no GIL, so they run side
    by side. A helper that starts late finds the work done (see :func:`thread_main`).
    """
    if nsteps <= 0:
        return RET_CHUNK, 0
    sync = new_sync()
    args = (nsteps, dt, skin, stop, sync, part, con, walls, blocks, laws, clock, hist_b,
            crack_b, sens_b, mtm_b)
    futs = [_pool().submit(thread_main, t, *args) for t in range(1, int(threads))]
    try:
        thread_main(0, *args)
    finally:
        # the work is done when thread 0 returns: a helper that has not started yet (the pool
        # busy with another run's call) is dropped, one that has started returns at once
        for f in futs:
            if not f.cancel():
                f.result()
    return int(sync[_CODE]), int(sync[_NDONE])
