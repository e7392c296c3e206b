"""The model's MTM definitions (issue 17): the shear-wave speed that sets the event duration,
measured from the specimen by a static probe (against the analytic moduli of a hexagonal
lattice, dem-mtm.md V5), and the distance rule's merge of two events that share a source
particle (against a hand computation of the moment tensor)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from aekit.errors import ParameterError
from dem._kernels.record import mtm_accumulate
from dem.engine import Simulation
from dem.packing import ParticleSet
from dem.presets import longmaxi_shale
from dem.properties import elastic_moduli, specimen_moduli
from dem.scene import Loading, Material, Recording, Scene, Specimen
from dem.state import set_pair_forces


def hex_lattice(nc: int, nr: int, r: float, gap: float = 0.0):
    """Rows of ``nc`` equal discs, odd rows shifted by half a spacing; neighbour pairs."""
    a = 2.0 * r + gap
    x = np.array([a * i + (k % 2) * 0.5 * a for k in range(nr) for i in range(nc)])
    y = np.array([k * math.sqrt(3) * 0.5 * a for k in range(nr) for i in range(nc)])
    pairs = np.array(sorted(cKDTree(np.c_[x, y]).query_pairs(a * 1.001)))
    return x, y, pairs


def lattice_answer(kn, ks, t, rho):
    """dem-mtm.md V5: the hexagonal lattice's long-wavelength moduli (plane, per thickness)."""
    E = 2.0 * math.sqrt(3) / t * kn * (kn + ks) / (3 * kn + ks)
    nu = (kn - ks) / (3 * kn + ks)
    mu = math.sqrt(3) / (4 * t) * (kn + ks)
    rho_eff = math.pi * rho / (2 * math.sqrt(3))
    return E, nu, math.sqrt(mu / rho_eff)


@pytest.mark.parametrize("kn, ks", [(44e9, 29.3e9), (44e9, 0.0), (10e9, 10e9)])
def test_probe_gives_the_hexagonal_lattice_moduli(kn, ks):
    # 40 x 40 discs; the free lateral faces make the probe converge as 1/nc (measured: E to
    # 0.2 %, nu to 0.85/nc relative), so the tolerances are those of a 40-disc-wide strip
    nc = nr = 40
    r, t, rho = 2.8e-4, 1.0, 3000.0
    x, y, p = hex_lattice(nc, nr, r)
    m = np.full(x.size, rho * math.pi * r * r * t)
    # the load-bearing width of the staggered rows is (nc - 1/2) spacings; a row is sqrt(3) r
    mod = elastic_moduli(x, y, np.full(x.size, r), m, p[:, 0], p[:, 1], kn, ks, 1e3, t,
                         width=(nc - 0.5) * 2 * r, height=nr * math.sqrt(3) * r)
    E, nu, vs = lattice_answer(kn, ks, t, rho)
    assert mod.young == pytest.approx(E, rel=3e-3)
    assert mod.poisson == pytest.approx(nu, abs=1.0 / nc * max(nu, 0.05))
    # the density is the mass over that width x height: the lattice's pi rho / (2 sqrt 3) times
    # nc / (nc - 1/2) (the same edge effect, which V_s feels as its square root: 0.6 %)
    rho_eff = math.pi * rho / (2 * math.sqrt(3))
    assert mod.density == pytest.approx(rho_eff * nc / (nc - 0.5), rel=1e-12)
    assert mod.vs == pytest.approx(vs, rel=1e-2)
    if ks == 0.0:
        assert mod.poisson == pytest.approx(1.0 / 3.0, abs=0.01)  # the central-force lattice


def test_probe_is_linear_and_independent_of_the_bending_spring():
    x, y, p = hex_lattice(12, 12, 1e-3)
    args = (x, y, np.full(x.size, 1e-3), np.ones(x.size), p[:, 0], p[:, 1], 5e9, 2e9)
    a = elastic_moduli(*args, 1e4, strain=1e-6)
    b = elastic_moduli(*args, 1e4, strain=1e-3)
    c = elastic_moduli(*args, 0.0, strain=1e-6)
    assert b.young == pytest.approx(a.young, rel=1e-9)  # a linear problem
    assert b.poisson == pytest.approx(a.poisson, rel=1e-9)
    # the affine deformation of a centro-symmetric lattice leaves its discs unrotated, so the
    # bending springs act only at the free faces (measured 0.1 % on this 12-disc strip)
    assert c.young == pytest.approx(a.young, rel=5e-3)
    assert c.young != a.young


def test_specimen_moduli_uses_the_engine_bond_stiffness():
    # a bonded hexagonal specimen, discs 1 nm apart (the linear part inactive): per bond
    # kn = E_b / (2r) * 2 lambda r t = lambda E_b t and ks = kn / kappa_b (dem-mtm.md §1.3)
    nc = nr = 30
    r, rho, eb, kap, lam, t = 2.8e-4, 2500.0, 20e9, 2.5, 1.0, 1.0
    x, y, p = hex_lattice(nc, nr, r, gap=1e-9)
    w, h = (nc - 0.5) * 2 * r, nr * math.sqrt(3) * r
    sc = Scene(specimen=Specimen(width=w, height=h, thickness=t),
               material=Material(density=rho, emod=50e9, kratio=1.0, pb_emod=eb,
                                 pb_kratio=kap, pb_rmul=lam),
               loading=Loading(platens=False))
    sim = Simulation(sc, particles=ParticleSet(x, y, np.full(x.size, r), p))
    mod = specimen_moduli(sim)
    E, nu, vs = lattice_answer(lam * eb * t, lam * eb * t / kap, t, rho)
    assert mod.young == pytest.approx(E, rel=5e-3)
    assert mod.poisson == pytest.approx(nu, abs=1.0 / nc * nu)
    assert mod.vs == pytest.approx(vs, rel=1e-2)


def test_probe_refuses_a_packing_without_load_path():
    x = np.array([0.0, 2e-3, 0.0, 2e-3])
    y = np.array([0.0, 0.0, 5e-3, 5e-3])
    with pytest.raises(ParameterError, match="load path"):
        elastic_moduli(x, y, np.full(4, 1e-3), np.ones(4), [0, 2], [1, 3], 1e9, 1e9, 0.0)
    with pytest.raises(ParameterError, match="pair ids"):
        elastic_moduli(x, y, np.full(4, 1e-3), np.ones(4), [0], [7], 1e9, 1e9, 0.0)


def test_paper_preset_clusters_within_one_particle_diameter():
    assert longmaxi_shale(n_particles=500).record.mtm_rule == "distance"
    assert longmaxi_shale(n_particles=500, mtm_rule="shared-particle").record.mtm_rule == \
        "shared-particle"
    assert longmaxi_shale(n_particles=500, calibrated=True).record.mtm_rule == "distance"


# ---------------------------------------------------------------- distance rule: merges
RP, RQ = 1.0e-3, 0.9e-3
GAP = 1e-9


def star(rule: str) -> Simulation:
    """Disc p (0) with four bonded neighbours q (1, left), s (2, right), u (3, up), w (4, down).

    Mean radius 0.92 mm, so the distance rule's window is 1.84 mm: the cracks p-q at (-1, 0) mm
    and p-s at (1, 0) mm are 2 mm apart (two events, both with p as a source particle), and the
    crack p-u at (0, 1) mm is 1.41 mm from each, so it merges them.
    """
    a = RP + RQ + GAP
    x = np.array([0.0, -a, a, 0.0, 0.0])
    y = np.array([0.0, 0.0, 0.0, a, -a])
    r = np.array([RP, RQ, RQ, RQ, RQ])
    bonds = np.array([[0, 1], [0, 2], [0, 3], [0, 4]])
    sc = Scene(loading=Loading(platens=False),
               record=Recording(mtm=True, mtm_rule=rule, vs=1500.0))
    sim = Simulation(sc, particles=ParticleSet(x, y, r, bonds))
    assert (sim.order == np.arange(5)).all()
    return sim


def contact_of(sim, j):
    k = np.nonzero((sim.pi == 0) & (sim.pj == j))[0]
    assert k.size == 1
    return int(k[0])


@pytest.mark.parametrize("rule", ["distance", "shared-particle"])
def test_merged_events_count_each_source_particle_once(rule):
    sim = star(rule)
    rec = sim.recorder("mtm")
    d = RP + 0.5 * GAP  # contact point: r_i - overlap / 2 from disc i
    rows = sim.crack_rows
    for c, (step, j, cx, cy) in enumerate([(10, 1, -d, 0.0), (11, 2, d, 0.0), (12, 3, 0.0, d)]):
        rows[c, :8] = [step, step * sim.dt, 0.0, cx, cy, 1, 0, j]
    rec.new_cracks(sim, 0, 1)
    rec.new_cracks(sim, 1, 2)
    n_before = 2 if rule == "distance" else 1  # the distance rule: p is in two events
    assert len(rec.clusterer.active) == n_before
    rec.new_cracks(sim, 2, 3)
    assert rec.clusterer.active == (0,)
    # the entries of the surviving event: every (source particle, contact) once
    live = rec.a["en_ev"][: rec.n_en] == 0
    got = sorted(zip(rec.a["en_p"][: rec.n_en][live].tolist(),
                     rec.a["en_k"][: rec.n_en][live].tolist()))
    want = sorted([(0, contact_of(sim, j)) for j in (1, 2, 3, 4)]
                  + [(j, contact_of(sim, j)) for j in (1, 2, 3)])
    assert got == want
    # forces after the event start (all zero at registration): pf[k] is the force on j
    pf = sim.pf
    rng = np.random.default_rng(3)
    F = {j: rng.normal(size=2) * 1e3 for j in (1, 2, 3, 4)}
    for j, f in F.items():
        pf[contact_of(sim, j), :2] = f
    set_pair_forces(sim.state.contacts, pf)
    buf = rec.buffer(sim, 1)
    mtm_accumulate(13, sim.dt, 0.0, sim.state.particles, sim.state.contacts, buf)
    # by hand: the contacts p-q, p-s, p-u join two source particles, so their forces appear
    # from both sides and cancel; only p-w (w is not a source) remains, at (0, -d) from p
    centre = np.array([0.0, d / 3.0])
    M = np.outer(F[4], np.array([0.0, -d]) - centre)
    M = 0.5 * (M + M.T)
    ev = rec.a["ev_M"][0]
    assert np.allclose([ev[0], ev[1], ev[2]], [M[0, 0], M[0, 1], M[1, 1]], rtol=1e-12,
                       atol=1e-12 * np.abs(M).max())


# ---------------------------------------------------------------- sign convention (issue 17)
def chain(axis: int) -> Simulation:
    """o1 (0) - a (1) - b (2) - o2 (3): four equal bonded discs on the x (axis 0) or y (axis 1)
    axis, 1 nm apart, centred on the a-b contact at the origin."""
    s = 2 * RQ + GAP
    c = (np.arange(4) - 1.5) * s
    x, y = (c, np.zeros(4)) if axis == 0 else (np.zeros(4), c)
    sc = Scene(loading=Loading(platens=False), record=Recording(mtm=True, vs=1500.0))
    sim = Simulation(sc, particles=ParticleSet(x, y, np.full(4, RQ),
                                               np.array([[0, 1], [1, 2], [2, 3]])))
    assert (sim.order == np.arange(4)).all()
    return sim


def released_source(sim, pre: np.ndarray) -> np.ndarray:
    """Break a-b with the contact forces ``pre`` (force on j of pairs 0-1, 1-2, 2-3) at the
    break, release every force (the static end state), and return the event's tensor."""
    pf = sim.pf
    ks = [int(np.nonzero((sim.pi == i) & (sim.pj == i + 1))[0][0]) for i in range(3)]
    for k, f in zip(ks, pre):
        pf[k, :2] = f
    set_pair_forces(sim.state.contacts, pf)
    rows = sim.crack_rows
    rows[0, :8] = [10, 10 * sim.dt, 0.0, 0.0, 0.0, 1, 1, 2]
    rec = sim.recorder("mtm")
    rec.new_cracks(sim, 0, 1)
    pf[:, :2] = 0.0
    set_pair_forces(sim.state.contacts, pf)
    mtm_accumulate(11, sim.dt, 0.0, sim.state.particles, sim.state.contacts, rec.buffer(sim, 1))
    mxx, mxy, myy = rec.a["ev_M"][0]
    return np.array([[mxx, mxy], [mxy, myy]])


def test_tensile_release_is_an_opening_source():
    """The chain on x in tension T, a-b breaks and the tension is released. By hand: a pulled
    o1 with +T x (pf of pair 0-1, the force on a, is -T x) and b pulled o2 with -T x; after
    the release both are 0, so dF = -T x at lever -s x (the o1-a contact) and +T x at +s x:
    M = diag(2 T s, 0), both eigenvalues >= 0, a positive isotropic part, R = +50: tensile."""
    from dem import mtm

    T = 1.7e4
    sim = chain(0)
    s = 2 * RQ + GAP
    M = released_source(sim, np.array([[-T, 0.0]] * 3))
    np.testing.assert_allclose(M, [[2 * T * s, 0.0], [0.0, 0.0]], rtol=1e-12, atol=1e-12 * T * s)
    m = mtm.principal_moments(M)
    assert m.min() >= -1e-12 * T * s and np.trace(M) > 0
    assert float(mtm.r_ratio(M)) == pytest.approx(50.0)
    assert mtm.source_type(M) == "tensile"
    ev = sim.result().events
    assert list(ev["source_type"]) == ["tensile"] and float(ev["r_ratio"][0]) == pytest.approx(50)


def test_shear_release_is_a_double_couple():
    """The chain on y; the a-b bond (normal y) carries a shear force S along x (on b: -S x),
    held by o1 (on a: -S x) and o2 (on o2: -S x). Released: dF = -S x at lever -s y (o1-a)
    and +S x at +s y (b-o2): M = sym([[0, 2 S s], [0, 0]]) = [[0, S s], [S s, 0]], the
    eigenvalues +-S s, no isotropic part, R = 0: shear."""
    from dem import mtm

    S = 9.0e3
    sim = chain(1)
    s = 2 * RQ + GAP
    M = released_source(sim, np.array([[-S, 0.0]] * 3))
    np.testing.assert_allclose(M, [[0.0, S * s], [S * s, 0.0]], rtol=1e-12, atol=1e-12 * S * s)
    np.testing.assert_allclose(np.sort(mtm.principal_moments(M)), [-S * s, S * s], rtol=1e-12)
    assert abs(np.trace(M)) <= 1e-12 * S * s
    assert float(mtm.r_ratio(M)) == pytest.approx(0.0, abs=1e-9)
    assert mtm.source_type(M) == "shear"
    assert list(sim.result().events["source_type"]) == ["shear"]
