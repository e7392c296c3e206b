"""Contact laws: PFC linear + linear parallel bond, smooth joint (2D, per unit thickness t).

Conventions (see docs/dem.md): for pair k = (i, j), i < j, the unit normal n points from i to j
and the tangent is t = (-n_y, n_x). Normal forces are compression-positive; the force *on j* is
``F = Fn n + Fs t`` and the force on i is ``-F``. The relative velocity is that of j's contact
point relative to i's, rotations included, so every displacement increment is ``v dt``.

Contact state ``cs[k]``: 0 linear (or joint) shear force, 1-3 bond normal force, shear force and
moment (and, after a break, the values at break), 4 smooth-joint normal overlap, 5 smooth-joint
side: +1 or -1, the sign of the joint-plane normal that points from i to j's side of the plane,
fixed when the joint contact is installed (as PFC does; 0 for linear pairs).
Output (returned, :func:`pair_force`): force on j (x, y), moment on i, moment on j; the step
writes them straight into the particles' force slots (``gbuf``), nothing else keeps them.

Per-pair constants ``pk[k]`` (:func:`pair_constants`, computed whenever the pair list is built):
what the bond (or joint) law needs that depends only on the pair's radii and the material, so
that a bonded pair's step evaluates no division but ``1 / d``. The linear contact's stiffnesses
(:func:`linear_springs`) are evaluated in the step instead, only for the few pairs that overlap:
keeping them would add 16 bytes per pair to what every step reads. Each is the same
floating-point expression, in the same order, that the step evaluated before it was hoisted, so
the results are bit-identical.
"""

from __future__ import annotations

import numpy as np

from aekit._numba import njit

# material array indices
(EMOD, KRATIO, FRIC, DAMP, PBEMOD, PBKRATIO, PBTEN, PBCOH, PBTANFA, PBRMUL, PBMCF, THICK,
 INVKRATIO, INVPBKRATIO) = range(14)
NMAT = 14
# joint-set array columns
JNX, JNY, JKN, JKS, JTEN, JCOH, JTANFA, JFRIC, JTANDIL, JRMUL = range(10)
NJP = 10
NCS = 6
# contact-state columns
CSHEAR, CBFN, CBFS, CBM, CJUN, CJSIDE = range(NCS)
# per-pair constant columns: linear + parallel bond (kind 0) ...
PKNBA, PKSBA, PKNBI, PINVA, PRBI = range(5)
# ... and smooth joint (kind 1)
PJAREA, PJKNA, PJKSA, PJTENA = range(4)
NPK = 5


@njit(inline="always")
def linear_springs(ri, rj, knfac, invkratio):
    """Normal and shear stiffness of the linear contact of discs ri, rj:
    ``kn = 2 E* t min(R) / (R_i + R_j)`` (``knfac = 2 E* t``), ``ks = kn / kappa*``.

    Evaluated in the step only where the discs overlap (few pairs), so not kept per pair."""
    kn = knfac * min(ri, rj) * (1.0 / (ri + rj))
    return kn, kn * invkratio


@njit
def linear_springs_of_pairs(pi, pj, pc, mat):
    """:func:`linear_springs` of every pair, (m, 2) (for :func:`dem.properties.specimen_moduli`)."""
    out = np.empty((pi.shape[0], 2))
    knfac = 2.0 * mat[EMOD] * mat[THICK]
    for k in range(pi.shape[0]):
        kn, ks = linear_springs(pc[pi[k], 0], pc[pj[k], 0], knfac, mat[INVKRATIO])
        out[k, 0] = kn
        out[k, 1] = ks
    return out


@njit
def pair_constants(pi, pj, kind, jset, pc, mat, jp):
    """Per-pair constants ``pk`` (m, NPK) of the contact laws (see the module docstring)."""
    m = pi.shape[0]
    pk = np.zeros((m, NPK))
    t = mat[THICK]
    for k in range(m):
        ri = pc[pi[k], 0]
        rj = pc[pj[k], 0]
        rs = ri + rj
        rmin = min(ri, rj)
        if kind[k] == 0:
            inv_rs = 1.0 / rs
            rb = mat[PBRMUL] * rmin
            area = 2.0 * rb * t
            inert = (2.0 / 3.0) * rb * rb * rb * t
            inv_area = 1.0 / area
            knb = mat[PBEMOD] * inv_rs
            ksb = knb * mat[INVPBKRATIO]
            pk[k, PKNBA] = knb * area
            pk[k, PKSBA] = ksb * area
            pk[k, PKNBI] = knb * inert
            pk[k, PINVA] = inv_area
            pk[k, PRBI] = 3.0 * inv_area / rb
        else:
            js = jset[k]
            area = 2.0 * jp[js, JRMUL] * rmin * t
            pk[k, PJAREA] = area
            pk[k, PJKNA] = jp[js, JKN] * area
            pk[k, PJKSA] = jp[js, JKS] * area
            pk[k, PJTENA] = jp[js, JTEN] * area
    return pk




# inline="always": inlined by numba into the step loop, which saves a call with 13 array
# arguments (and their reference counting) per pair and step: about 30 % of the step time.
# Indices are cast to unsigned so that numba emits no negative-index wrap-around per access.
@njit(inline="always")
def pair_force(k, ps, pc, pi, pj, kind, jset, bonded, cs, pk, jp, dt, fric, pbten, pbcoh,
               pbtanfa, pbmcf, knfac, invkratio):
    """Update the state of pair k; return ``(mode, fx, fy, mi, mj)``: the force on j, the
    moments on i and j.

    ``fric``, ``pbten``, ``pbcoh``, ``pbtanfa``, ``pbmcf``: the material's linear friction and
    bond strength parameters (``mat[FRIC]``, ...), passed as scalars; ``knfac``, ``invkratio``
    those of :func:`linear_springs`. ``mode`` is 0, or the
    failure mode of a bond that broke in this call (1 tension, 2 shear).
    """
    i = np.uint32(pi[k])
    j = np.uint32(pj[k])
    dx = ps[j, 0] - ps[i, 0]
    dy = ps[j, 1] - ps[i, 1]
    ri = pc[i, 0]
    rj = pc[j, 0]
    d2 = dx * dx + dy * dy
    rs = ri + rj
    bnd = bonded[k]
    knd = kind[k]
    if knd == 0 and bnd == 0 and d2 >= rs * rs:
        # candidate pair not in contact: nothing to do (the common case in the skin)
        cs[k, CSHEAR] = 0.0
        return 0, 0.0, 0.0, 0.0, 0.0
    d = np.sqrt(d2)
    inv_d = 1.0 / d
    nx = dx * inv_d
    ny = dy * inv_d
    tx = -ny
    ty = nx
    ov = rs - d
    di = ri - 0.5 * ov
    dj = rj - 0.5 * ov
    wi = ps[i, 4]
    wj = ps[j, 4]
    rvx = ps[j, 2] - ps[i, 2]
    rvy = ps[j, 3] - ps[i, 3]
    mode = 0
    if knd == 0:
        vn = rvx * nx + rvy * ny
        vs = rvx * tx + rvy * ty - wi * di - wj * dj
        fn = 0.0
        fs = 0.0
        mb = 0.0
        if ov > 0.0:
            kn, ks = linear_springs(ri, rj, knfac, invkratio)
            fnl = kn * ov
            fsl = cs[k, CSHEAR] - ks * vs * dt
            lim = fric * fnl
            if fsl > lim:
                fsl = lim
            elif fsl < -lim:
                fsl = -lim
            cs[k, CSHEAR] = fsl
            fn = fnl
            fs = fsl
        else:
            cs[k, CSHEAR] = 0.0
        if bnd != 0:
            inv_area = pk[k, PINVA]
            fnb = cs[k, CBFN] - pk[k, PKNBA] * vn * dt
            fsb = cs[k, CBFS] - pk[k, PKSBA] * vs * dt
            mmb = cs[k, CBM] - pk[k, PKNBI] * (wj - wi) * dt
            cs[k, CBFN] = fnb
            cs[k, CBFS] = fsb
            cs[k, CBM] = mmb
            sn = -fnb * inv_area
            sig = sn + pbmcf * abs(mmb) * pk[k, PRBI]
            if sig >= pbten:
                mode = 1
            else:
                if sn > pbten:
                    sn = pbten
                tauc = pbcoh - sn * pbtanfa
                if abs(fsb) * inv_area >= tauc:
                    mode = 2
            if mode != 0:
                bonded[k] = 0
            else:
                fn += fnb
                fs += fsb
                mb = mmb
        fx = fn * nx + fs * tx
        fy = fn * ny + fs * ty
        return mode, fx, fy, -di * fs - mb, -dj * fs + mb
    # ---- smooth joint: joint frame fixed in global axes, on the side chosen at installation
    # (re-choosing it from the current centre line flipped the force of a pair pushed past
    # the plane's direction) ----
    js = np.uint32(jset[k])
    jnx = jp[js, JNX]
    jny = jp[js, JNY]
    side = cs[k, CJSIDE]
    if side == 0.0:
        # not installed (dem.state installs every joint pair with its side; a checkpoint of
        # an older version has none): the side of the plane that j is on now
        side = -1.0 if dx * jnx + dy * jny < 0.0 else 1.0
        cs[k, CJSIDE] = side
    if side < 0.0:
        jnx = -jnx
        jny = -jny
    jtx = -jny
    jty = jnx
    # relative velocity of the contact points (rotations included), so that the work of the
    # joint force acting at the contact point equals the change of its stored energy
    rot = wi * di + wj * dj
    cvx = rvx - rot * tx
    cvy = rvy - rot * ty
    vn = cvx * jnx + cvy * jny
    vs = cvx * jtx + cvy * jty
    area = pk[k, PJAREA]
    kna = pk[k, PJKNA]
    ksa = pk[k, PJKSA]
    un = cs[k, CJUN] - vn * dt
    fs = cs[k, CSHEAR] - ksa * vs * dt
    fn = kna * un
    if bnd != 0:
        if -fn >= pk[k, PJTENA]:
            mode = 1
        else:
            sn = -fn / area
            if sn > jp[js, JTEN]:
                sn = jp[js, JTEN]
            tauc = jp[js, JCOH] - sn * jp[js, JTANFA]
            if abs(fs) >= tauc * area:
                mode = 2
        if mode != 0:
            bonded[k] = 0
            bnd = 0
            cs[k, CBFN] = fn
            cs[k, CBFS] = fs
            cs[k, CBM] = 0.0
    if bnd == 0:
        if fn <= 0.0:
            fn = 0.0
            fs = 0.0
        else:
            lim = jp[js, JFRIC] * fn
            a = abs(fs)
            if a > lim:
                slip = a - lim
                fs = lim if fs > 0.0 else -lim
                if jp[js, JTANDIL] > 0.0:
                    un += jp[js, JTANDIL] * slip / ksa
                    fn = kna * un
    cs[k, CJUN] = un
    cs[k, CSHEAR] = fs
    fx = fn * jnx + fs * jtx
    fy = fn * jny + fs * jty
    # torques of the force acting at the contact point (joint itself carries no moment)
    return mode, fx, fy, -di * (nx * fy - ny * fx), -dj * (nx * fy - ny * fx)
