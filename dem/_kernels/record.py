"""Recorder kernels: what the step loop writes into each recorder's buffer after a step.

Each function serves one recorder of :mod:`dem.recorders` and takes that recorder's buffer group
(:mod:`dem._kernels.state`). They run in the serial phase of the step, after the update: the
particle states hold ``x(n+1)``, ``v(n+1/2)`` and the force slots ``gbuf`` the forces evaluated
at ``x(n)``.
"""

from __future__ import annotations

import numpy as np

from aekit._numba import njit

# run state (float) columns
RTIME, RPEAK, RSTRESS, RSTRAIN = range(4)
# int state columns
ISTEP, INCRACK, INHIST, INSENS, IBADP, IBADSTEP, IPLATENS = range(7)
NHIST = 7
NCRACK = 13


@njit(inline="always")
def contact_point(ps, pc, i, j, dt):
    """Contact point of pair (i, j) at the positions where this step's forces were evaluated,
    x(n) = x(n+1) - v(n+1/2) dt (the particle states already hold x(n+1))."""
    xi = ps[i, 0] - ps[i, 2] * dt
    yi = ps[i, 1] - ps[i, 3] * dt
    dx = ps[j, 0] - ps[j, 2] * dt - xi
    dy = ps[j, 1] - ps[j, 3] * dt - yi
    d = np.sqrt(dx * dx + dy * dy)
    s = 0.5 * (d + pc[i, 0] - pc[j, 0]) / d
    return xi + s * dx, yi + s * dy


@njit
def record_cracks(step, dt, strain, part, con, blocks, crack_b, ris):
    """Move this step's bond breaks into the crack buffer, in pair order (deterministic).

    Returns the number of new cracks. The bond force and moment at break are kept in the row and
    cleared in the contact state.
    """
    ps = part.ps
    pc = part.pc
    pi = con.pi
    pj = con.pj
    cs = con.cs
    broke = con.broke
    kind = con.kind
    pblk = blocks.pblk
    bbrk = blocks.bbrk
    cracks = crack_b.cracks
    nnew = 0
    for b in range(pblk.shape[0] - 1):
        if bbrk[b] == 0:
            continue
        for k in range(pblk[b], pblk[b + 1]):
            if broke[k] != 0:
                q = ris[INCRACK]
                i = pi[k]
                j = pj[k]
                cx, cy = contact_point(ps, pc, i, j, dt)
                cracks[q, 0] = step
                cracks[q, 1] = step * dt
                cracks[q, 2] = strain
                cracks[q, 3] = cx
                cracks[q, 4] = cy
                cracks[q, 5] = broke[k]
                cracks[q, 6] = i
                cracks[q, 7] = j
                cracks[q, 8] = cs[k, 1]
                cracks[q, 9] = cs[k, 2]
                cracks[q, 10] = cs[k, 3]
                cracks[q, 11] = kind[k]
                cracks[q, 12] = k
                cs[k, 1] = 0.0
                cs[k, 2] = 0.0
                cs[k, 3] = 0.0
                broke[k] = 0
                ris[INCRACK] = q + 1
                nnew += 1
    return nnew


@njit
def record_sensors(step, strain, ps, sens_b, ris):
    """One PVBM sample per sensor every ``every`` steps: weighted velocity along the direction."""
    sptr = sens_b.sptr
    nsens = sptr.shape[0] - 1
    if nsens > 0 and step % sens_b.every == 0:
        spart = sens_b.spart
        sw = sens_b.sw
        sdir = sens_b.sdir
        sbuf = sens_b.sbuf
        h = ris[INSENS]
        for s_ in range(nsens):
            acc = 0.0
            for a in range(sptr[s_], sptr[s_ + 1]):
                p = spart[a]
                acc += sw[a] * (ps[p, 2] * sdir[s_, 0] + ps[p, 3] * sdir[s_, 1])
            sbuf[s_, h] = acc
        sens_b.sstrain[h] = strain
        ris[INSENS] = h + 1


@njit
def record_history(step, dt, strain, stress, s_top, s_bottom, stopping, hist_b, ris):
    """One history row every ``every`` steps and at the step a stop rule fires."""
    every = hist_b.every
    if every > 0 and (step % every == 0 or stopping):
        hist = hist_b.hist
        h = ris[INHIST]
        hist[h, 0] = step
        hist[h, 1] = step * dt
        hist[h, 2] = strain
        hist[h, 3] = stress
        hist[h, 4] = s_top
        hist[h, 5] = s_bottom
        hist[h, 6] = ris[INCRACK]
        ris[INHIST] = h + 1


@njit
def mtm_accumulate(step, dt, strain, part, con, mb):
    """Per-step Hazzard-Young moment tensor of every active MTM event (serial; few events)."""
    ps = part.ps
    pc = part.pc
    pi = con.pi
    pj = con.pj
    gbuf = con.gbuf
    gslot = con.gslot
    en_ev = mb.en_ev
    en_k = mb.en_k
    en_side = mb.en_side
    en_f0 = mb.en_f0
    ev_on = mb.ev_on
    ev_last = mb.ev_last
    ev_td = mb.ev_td
    ev_c = mb.ev_c
    ev_M = mb.ev_M
    ev_peak = mb.ev_peak
    ev_Mpeak = mb.ev_Mpeak
    ev_speak = mb.ev_speak
    ev_epspeak = mb.ev_epspeak
    n_ev = mb.n_ev
    for e in range(n_ev):
        if ev_on[e] != 0:
            if step - ev_last[e] < ev_td[e]:
                ev_M[e, 0] = 0.0
                ev_M[e, 1] = 0.0
                ev_M[e, 2] = 0.0
            else:
                ev_on[e] = 0
    for a in range(mb.n_en):
        e = en_ev[a]
        if ev_on[e] == 0:
            continue
        k = en_k[a]
        if k < 0:
            continue
        cx, cy = contact_point(ps, pc, pi[k], pj[k], dt)
        # the force the source particle exerts on its neighbour (Hazzard-Young sign: an opening
        # crack pushes the surroundings outwards, R > 0); j's slot of pair k holds the force
        # on j
        sj = gslot[k, 1]
        if en_side[a] == 1:
            fx = -gbuf[sj, 0]
            fy = -gbuf[sj, 1]
        else:
            fx = gbuf[sj, 0]
            fy = gbuf[sj, 1]
        dfx = fx - en_f0[a, 0]
        dfy = fy - en_f0[a, 1]
        rx = cx - ev_c[e, 0]
        ry = cy - ev_c[e, 1]
        ev_M[e, 0] += dfx * rx
        ev_M[e, 1] += 0.5 * (dfx * ry + dfy * rx)
        ev_M[e, 2] += dfy * ry
    for e in range(n_ev):
        if ev_on[e] != 0:
            mxx = ev_M[e, 0]
            mxy = ev_M[e, 1]
            myy = ev_M[e, 2]
            # sum of squared eigenvalues of the symmetric tensor = its squared Frobenius norm
            m0 = np.sqrt(0.5 * (mxx * mxx + myy * myy + 2.0 * mxy * mxy))
            if m0 > ev_peak[e]:
                ev_peak[e] = m0
                ev_Mpeak[e, 0] = mxx
                ev_Mpeak[e, 1] = mxy
                ev_Mpeak[e, 2] = myy
                ev_speak[e] = step
                ev_epspeak[e] = strain
