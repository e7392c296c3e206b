"""The mechanical state of a run: particles, contacts/bonds, platens, work blocks, counters.

:func:`build_state` turns a scene and its specimen (:class:`~dem.packing.ParticleSet`) into a
:class:`State`, a few named groups of arrays (:mod:`dem._kernels.state`) that the step kernel
takes as they are. :func:`rebuild` renews the neighbour list and :func:`critical_timestep`
estimates the stability limit. Recorder buffers are not here: each recorder owns its own
(:mod:`dem.recorders`).

Examples
--------
>>> import numpy as np
>>> from dem.packing import ParticleSet
>>> from dem.scene import Scene, Loading
>>> p = ParticleSet([0.0, 0.0005], [0.0, 0.0], [2.5e-4, 2.5e-4], np.array([[0, 1]]))
>>> st = build_state(Scene(loading=Loading(platens=False)), p)
>>> st.n, int(st.contacts.bonded.sum()), st.contacts.pi.tolist(), st.contacts.pj.tolist()
(2, 1, [0], [1])
"""

from __future__ import annotations

import math

import numpy as np

from dem._kernels import contacts as C
from dem._kernels import grid
from dem._kernels import integrate as K
from dem._kernels.state import Blocks, Clock, Contacts, Laws, Particles, Walls
from dem.packing import ParticleSet
from dem.scene import Scene

__all__ = ["State", "build_state", "rebuild", "refresh_topology", "critical_timestep",
           "laws_from_scene", "spatial_order", "reorder_particles"]


class State:
    """The named array groups of a run plus the Verlet skin (m).

    Attributes
    ----------
    particles, contacts, walls, blocks, laws, clock : namedtuple
        The groups of :mod:`dem._kernels.state`.
    skin : float
    n_bonds0 : int
        Intact bonds at the start of the run.
    """

    def __init__(self, particles: Particles, contacts: Contacts, walls: Walls, blocks: Blocks,
                 laws: Laws, clock: Clock, skin: float, n_bonds0: int):
        self.particles = particles
        self.contacts = contacts
        self.walls = walls
        self.blocks = blocks
        self.laws = laws
        self.clock = clock
        self.skin = skin
        self.n_bonds0 = n_bonds0

    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.particles.ps.shape[0])

    @property
    def platens(self) -> bool:
        """Whether the platens are modelled."""
        return bool(self.clock.ris[K.IPLATENS])


def laws_from_scene(scene: Scene) -> Laws:
    """The contact-law parameter arrays (``mat``, ``jp``) of a scene's material and joints."""
    m = scene.material
    mat = np.zeros(C.NMAT)
    mat[C.EMOD] = m.emod
    mat[C.KRATIO] = m.kratio
    mat[C.FRIC] = m.friction
    mat[C.DAMP] = m.damping
    mat[C.PBEMOD] = m.pb_emod
    mat[C.PBKRATIO] = m.pb_kratio
    mat[C.PBTEN] = m.pb_ten
    mat[C.PBCOH] = m.pb_coh
    mat[C.PBTANFA] = math.tan(math.radians(m.pb_fa))
    mat[C.PBRMUL] = m.pb_rmul
    mat[C.PBMCF] = m.pb_mcf
    mat[C.THICK] = scene.specimen.thickness
    mat[C.INVKRATIO] = 1.0 / m.kratio
    mat[C.INVPBKRATIO] = 1.0 / m.pb_kratio
    jp = np.zeros((max(1, len(scene.joints)), C.NJP))
    for q, js in enumerate(scene.joints):
        a = math.radians(js.dip)
        jp[q] = [-math.sin(a), math.cos(a), js.kn, js.ks, js.ten, js.coh,
                 math.tan(math.radians(js.fa)), js.fric, math.tan(math.radians(js.dilation)),
                 js.rmul]
    return Laws(mat, jp)


def spatial_order(x: np.ndarray, y: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The order a run keeps its particles in: row bands of height ``4 r_max``, by x in a band.

    A band is ``floor(y / (4 r_max))`` and particles are sorted by (band, x), the order that
    :func:`dem.packing.generate_specimen` writes (so its specimens come back unchanged). In this
    order the two ends of every contact are at most about two bands apart in index, so the
    pair loop and the per-particle gather of the step kernel read particle rows that are
    already in cache, whatever order the user's file had (docs/performance.md, "DEM speed that
    holds everywhere"). Ties (same band and x) keep their input order.

    Examples
    --------
    >>> import numpy as np
    >>> spatial_order(np.array([3.0, 1.0, 2.0, 0.0]), np.array([0.0, 0.0, 9.0, 9.0]),
    ...               np.ones(4)).tolist()
    [1, 0, 3, 2]
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    band = np.floor(y / (4.0 * float(np.max(r)))).astype(np.int64)
    return np.lexsort((x, band)).astype(np.int64)


def reorder_particles(particles: ParticleSet) -> tuple[ParticleSet, np.ndarray]:
    """The same discs and bonds in :func:`spatial_order`; returns them and ``order``.

    ``order[p]`` is the input index of the run's particle ``p`` (bond ends renumbered to match).
    """
    order = spatial_order(particles.x, particles.y, particles.r)
    inv = np.empty_like(order)
    inv[order] = np.arange(order.size, dtype=np.int64)
    out = ParticleSet(particles.x[order], particles.y[order], particles.r[order],
                      inv[particles.bonds], dict(particles.info))
    return out, order


def _max_cells(n: int) -> int:
    return int(4 * math.sqrt(n)) + 8


def _pairs(ps: np.ndarray, pc: np.ndarray, skin: float, old: Contacts, keep: np.ndarray):
    n = ps.shape[0]
    new = grid.candidate_pairs(ps[:, 0].copy(), ps[:, 1].copy(), pc[:, 0].copy(), skin,
                               _max_cells(n))
    return grid.merge_pairs(new, old.keys, keep, n, old.cs, old.bonded, old.kind, old.jset, C.NCS)


def _assign_joints(scene: Scene, ps: np.ndarray, jp: np.ndarray, pi, pj, bonded, kind,
                   jset, cs) -> None:
    """Bonds that cross a joint plane become smooth-joint contacts of that set (in place).

    Each is installed with its side, ``cs[k, CJSIDE]``: +1 if j lies on the side of i's
    plane that the set's normal points to (``(x_j - x_i) . n >= 0``), else -1, the rule the
    step used to apply at every step, here applied once (dem/_kernels/contacts.py).
    """
    if not scene.joints:
        return
    cx = 0.5 * scene.specimen.width
    cy = 0.5 * scene.specimen.height
    sel = np.nonzero(bonded)[0]
    xi, yi = ps[pi[sel], 0] - cx, ps[pi[sel], 1] - cy
    xj, yj = ps[pj[sel], 0] - cx, ps[pj[sel], 1] - cy
    done = np.zeros(sel.size, bool)
    for q, js in enumerate(scene.joints):
        nx, ny = jp[q, C.JNX], jp[q, C.JNY]
        si = np.floor((xi * nx + yi * ny - js.offset) / js.spacing)
        sj = np.floor((xj * nx + yj * ny - js.offset) / js.spacing)
        cross = (si != sj) & ~done
        k = sel[cross]
        kind[k] = 1
        jset[k] = q
        along = ((ps[pj[k], 0] - ps[pi[k], 0]) * nx) + ((ps[pj[k], 1] - ps[pi[k], 1]) * ny)
        cs[k, C.CJSIDE] = np.where(along < 0.0, -1.0, 1.0)
        done |= cross


def build_state(scene: Scene, particles: ParticleSet, skin: float | None = None,
                reorder: bool = False) -> State:
    """Particles, pair list (bonds + candidates within the skin), joints, platens, blocks.

    Parameters
    ----------
    scene : Scene
    particles : ParticleSet
    skin : float, optional
        Verlet skin (m); default ``0.1 * r_min``.
    reorder : bool
        Keep the particles in :func:`spatial_order` (``particles.order`` of the state maps the
        run's indices back to the input's); otherwise in the input order.
    """
    order = np.arange(particles.n, dtype=np.int64)
    if reorder:
        sorted_particles, o = reorder_particles(particles)
        if not np.array_equal(o, order):
            particles, order = sorted_particles, o
    n = particles.n
    m = scene.material
    t = scene.specimen.thickness
    ps = np.zeros((n, 6))
    ps[:, 0] = particles.x
    ps[:, 1] = particles.y
    pc = np.zeros((n, 5))
    pc[:, 0] = particles.r
    pc[:, 1] = m.density * math.pi * particles.r ** 2 * t
    pc[:, 2] = 0.5 * pc[:, 1] * particles.r ** 2
    pc[:, 3] = 1.0 / pc[:, 1]
    pc[:, 4] = 1.0 / pc[:, 2]
    skin = float(skin) if skin is not None else 0.1 * float(particles.r.min())
    laws = laws_from_scene(scene)
    bkeys = np.unique(particles.bonds[:, 0] * n + particles.bonds[:, 1])
    nb = bkeys.size
    seed = Contacts(bkeys, None, None, np.zeros(nb, np.int8), np.zeros(nb, np.int16),
                    np.ones(nb, np.int8), np.zeros((nb, C.NCS)), *[None] * 6)
    keys, pi, pj, cs, bonded, kind, jset = _pairs(ps, pc, skin, seed, np.ones(nb, np.int8))
    _assign_joints(scene, ps, laws.jp, pi, pj, bonded, kind, jset, cs)
    wst = np.zeros(8)
    ris = np.zeros(7, np.int64)
    rs = np.zeros(4)
    r, y = pc[:, 0], ps[:, 1]
    ris[K.IPLATENS] = 1 if scene.loading.platens else 0
    wst[K.WYB] = float((y - r).min())
    wst[K.WYT] = float((y + r).max())
    wst[K.WV] = scene.loading.velocity
    wst[K.WH0] = wst[K.WYT] - wst[K.WYB]
    wst[K.WWIDTH] = scene.specimen.width
    rs[K.RPEAK] = 0.0
    state = State(Particles(ps, pc, ps[:, 0:2].copy(), order),
                  Contacts(keys, pi, pj, kind, jset, bonded, cs, *[None] * 6),
                  Walls(wst, None, None, None), None, laws, Clock(rs, ris), skin,
                  int(bonded.sum()))
    refresh_topology(state)
    return state


def _gather_slots(cptr: np.ndarray, cidx: np.ndarray, n: int) -> dict:
    """``gslot``/``gbuf`` of :class:`~dem._kernels.state.Contacts`: entry e of particle p's
    ``cidx`` list goes to slot ``p * S + (e - cptr[p])``, S the longest list."""
    cnt = np.diff(cptr)
    s = max(1, int(cnt.max()) if n else 1)
    owner = np.repeat(np.arange(n, dtype=np.int64), cnt)
    slot = owner * s + (np.arange(cidx.size, dtype=np.int64) - cptr[owner])
    gslot = np.zeros((cidx.size // 2, 2), np.uint32)
    gslot[cidx >> 1, cidx & 1] = slot
    return {"gslot": gslot, "gbuf": np.zeros((n * s, 3))}


def refresh_topology(state: State) -> None:
    """Particle -> pair map, per-pair law constants, work blocks, zeroed forces and the
    platen-neighbour list."""
    ps, pc = state.particles.ps, state.particles.pc
    con = state.contacts
    n = ps.shape[0]
    cptr, _, cidx = grid.particle_csr(con.pi, con.pj, n)
    m = con.pi.shape[0]
    nbp = max(1, min(m // 512, 4096))
    nbq = max(1, min(n // 256, 4096))
    state.blocks = Blocks(np.linspace(0, m, nbp + 1).astype(np.int64), np.zeros(nbp, np.int64),
                          np.linspace(0, n, nbq + 1).astype(np.int64), np.zeros(nbq),
                          np.zeros(nbq, np.int64))
    pk = C.pair_constants(con.pi, con.pj, con.kind, con.jset, pc, state.laws.mat, state.laws.jp)
    state.contacts = con._replace(broke=np.zeros(m, np.int8), cptr=cptr,
                                  cidx=cidx, pk=pk, **_gather_slots(cptr, cidx, n))
    wst = state.walls.wst
    r, y = pc[:, 0], ps[:, 1]
    wflag = np.zeros(n, np.int8)
    if state.platens:
        near = ((y - r - wst[K.WYB]) < state.skin) | ((wst[K.WYT] - y - r) < state.skin)
        wflag[near] = 1
    state.walls = Walls(wst, wflag, np.nonzero(wflag)[0].astype(np.int64), np.zeros((n, 2)))


def rebuild(state: State) -> np.ndarray:
    """New neighbour list around the current positions; returns the old pair keys.

    Pairs carry their spring state over by key; bonds and joint contacts are always kept. The
    last step's forces stay readable (remapped to the new pair indices), and recorders that
    point into the pair list remap with the returned keys (:func:`grid.remap_keys`).
    """
    ps, pc = state.particles.ps, state.particles.pc
    old = state.contacts
    keep = ((old.bonded != 0) | (old.kind != 0)).astype(np.int8)
    keys, pi, pj, cs, bonded, kind, jset = _pairs(ps, pc, state.skin, old, keep)
    state.particles = state.particles._replace(xref=ps[:, 0:2].copy())
    state.walls.wst[K.WTRAVEL] = 0.0
    state.contacts = Contacts(keys, pi, pj, kind, jset, bonded, cs, *[None] * 6)
    refresh_topology(state)
    idx = grid.remap_keys(keys, old.keys)
    found = idx >= 0
    pf = np.zeros((keys.size, 4))
    pf[idx[found]] = pair_forces(old)[found]
    set_pair_forces(state.contacts, pf)
    return old.keys


def pair_forces(con: Contacts) -> np.ndarray:
    """The last step's force of every pair, read back from its particles' force slots:
    (m, 4) with the force on j (x, y, N/m), the moment on i and the moment on j (N m/m).

    The slots hold exact copies (the force on i is the negated force on j), so this is bit
    for bit what the contact law returned.
    """
    si = con.gslot[:, 0].astype(np.int64)
    sj = con.gslot[:, 1].astype(np.int64)
    out = np.empty((si.size, 4))
    out[:, 0:2] = con.gbuf[sj, 0:2]
    out[:, 2] = con.gbuf[si, 2]
    out[:, 3] = con.gbuf[sj, 2]
    return out


def set_pair_forces(con: Contacts, pf: np.ndarray) -> None:
    """Write pair forces (the layout of :func:`pair_forces`) into the particles' force slots,
    as the step does (for a rebuild's carry-over, and for tests that set up forces)."""
    si = con.gslot[:, 0].astype(np.int64)
    sj = con.gslot[:, 1].astype(np.int64)
    con.gbuf[si, 0:2] = -pf[:, 0:2]
    con.gbuf[si, 2] = pf[:, 2]
    con.gbuf[sj, 0:2] = pf[:, 0:2]
    con.gbuf[sj, 2] = pf[:, 3]


def critical_timestep(state: State, scene: Scene) -> float:
    """Stability estimate ``min_p min(sqrt(m/k_tran), sqrt(I/k_rot))`` (s), no safety factor.

    ``k_tran`` sums ``kn + ks`` of the linear part and of the bond (or joint) over each
    particle's bonded, touching and nearly touching (gap < 5 % of the smaller radius) pairs,
    plus ``2 E* t`` for a platen; ``k_rot`` sums ``ks R^2`` and the bond's ``kn I`` (PFC's
    per-ball estimate).
    """
    m = scene.material
    t = scene.specimen.thickness
    ps, pc = state.particles.ps, state.particles.pc
    con = state.contacts
    jp = state.laws.jp
    n = ps.shape[0]
    ri, rj = pc[con.pi, 0], pc[con.pj, 0]
    d = np.hypot(ps[con.pj, 0] - ps[con.pi, 0], ps[con.pj, 1] - ps[con.pi, 1])
    rmin = np.minimum(ri, rj)
    rsum = ri + rj
    act = (con.bonded != 0) | (d - rsum < 0.05 * rmin)
    lin = con.kind == 0
    kn = np.where(lin, 2.0 * m.emod * t * rmin / rsum, 0.0)
    ks = kn / m.kratio
    rb = m.pb_rmul * rmin
    bond = (con.bonded != 0) & lin
    knb = np.where(bond, m.pb_emod / rsum * 2.0 * rb * t, 0.0)
    ksb = knb / m.pb_kratio
    kbr = np.where(bond, m.pb_emod / rsum * (2.0 / 3.0) * rb ** 3 * t, 0.0)
    if scene.joints:
        q = con.jset
        area = 2.0 * jp[q, C.JRMUL] * rmin * t
        kn = np.where(lin, kn, jp[q, C.JKN] * area)
        ks = np.where(lin, ks, jp[q, C.JKS] * area)
    ktr = np.where(act, kn + ks + knb + ksb, 0.0)
    kst = np.where(act, ks + ksb, 0.0)
    kro = np.where(act, kbr, 0.0)
    k_tran = np.zeros(n)
    k_rot = np.zeros(n)
    np.add.at(k_tran, con.pi, ktr)
    np.add.at(k_tran, con.pj, ktr)
    np.add.at(k_rot, con.pi, kst * ri ** 2 + kro)
    np.add.at(k_rot, con.pj, kst * rj ** 2 + kro)
    if state.platens:
        k_tran[state.walls.wflag != 0] += 2.0 * m.emod * t
    mass, inert = pc[:, 1], pc[:, 2]
    with np.errstate(divide="ignore"):
        dtt = np.sqrt(mass / k_tran)
        dtr = np.sqrt(inert / k_rot)
    dtc = float(min(dtt.min(), dtr.min()))
    if not math.isfinite(dtc):
        # free particles only: use a single linear contact between the two smallest discs
        r0 = float(pc[:, 0].min())
        kn0 = m.emod * t + m.pb_emod * t
        dtc = math.sqrt(m.density * math.pi * r0 ** 2 * t / (2.0 * kn0 * (1 + 1 / m.kratio)))
    return dtc
