"""The engine's per-step moment-tensor accumulation: against a naive re-computation (zig-zag
chain), and against an analytic source whose tensor is known by hand (symmetric chain)."""

from __future__ import annotations


import numpy as np
import pytest

from dem import mtm
from dem.engine import Simulation
from dem.packing import ParticleSet
from dem.scene import Loading, Material, Recording, Scene

R = 2.8e-4


def naive_tensor(sim, x, f0, centre):
    """sum over the contacts of the source particles of (F - F0) (x_c - centre), symmetrised.

    ``x`` are the positions at which the last step evaluated its forces; ``f0`` maps
    (particle, i, j) to the force the particle exerts on its neighbour at the event start
    (the Hazzard-Young convention: ``pf`` is the force on j, so particle j exerts ``-pf``)."""
    M = np.zeros((2, 2))
    for (p, i, j), F0 in f0.items():
        k = np.nonzero((sim.pi == i) & (sim.pj == j))[0]
        if k.size == 0:
            continue
        k = int(k[0])
        F = -sim.pf[k, :2] if p == j else sim.pf[k, :2]
        d = x[j] - x[i]
        dist = np.linalg.norm(d)
        xc = x[i] + 0.5 * (dist + sim.pc[i, 0] - sim.pc[j, 0]) / dist * d
        M += np.outer(F - F0, xc - centre)
    return 0.5 * (M + M.T)


def test_event_moment_tensor_matches_naive_sum_and_peak():
    # a zig-zag chain of 6 bonded discs; the middle pair is pulled apart, so its bond breaks
    # in tension while the neighbouring bonds are compressed
    n = 6
    x = np.arange(n) * 2.02 * R
    y = np.array([0.0, 0.3, -0.2, 0.25, -0.3, 0.1]) * R
    p = ParticleSet(x, y, np.full(n, R), np.column_stack([np.arange(n - 1), np.arange(1, n)]))
    sc = Scene(material=Material(damping=0.0, pb_ten=20e6, pb_coh=1e12),
               loading=Loading(platens=False), record=Recording(mtm=True, vs=1500.0))
    sim = Simulation(sc, particles=p)
    a, b = 2, 3
    sim.velocities[a, 0] = -2.3
    sim.velocities[b, 0] = 2.3
    for _ in range(2000):
        sim.advance(1)
        if sim.n_cracks:
            break
    assert sim.n_cracks == 1
    cr = sim.cracks[0]
    assert {int(cr[6]), int(cr[7])} == {a, b}
    # forces on the source particles at the event start (the crack step)
    f0 = {}
    for q in (a, b):
        for k in np.nonzero((sim.pi == q) | (sim.pj == q))[0]:
            i, j = int(sim.pi[k]), int(sim.pj[k])
            f0[(q, i, j)] = -sim.pf[k, :2].copy() if q == j else sim.pf[k, :2].copy()
    centre = cr[3:5].copy()
    td_steps = 2 * R / (0.5 * 1500.0) / sim.dt
    m0s, steps = [], []
    for _ in range(int(td_steps) + 5):
        xb = sim.positions.copy()
        s = sim.step
        sim.advance(1)
        if sim.n_cracks > 1:
            break
        if s - int(cr[0]) >= td_steps:
            break
        M = naive_tensor(sim, xb, f0, centre)
        if not m0s:
            first_M = M
        got = np.array([[sim.ev_M[0, 0], sim.ev_M[0, 1]], [sim.ev_M[0, 1], sim.ev_M[0, 2]]])
        assert np.allclose(got, M, rtol=1e-9, atol=1e-12 * np.abs(M).max())
        m0s.append(float(mtm.scalar_moment(M)))
        steps.append(s)
    assert len(m0s) >= 5 and max(m0s) > 0
    ev = sim.result().events
    assert len(ev) == 1 and int(ev["n_cracks"][0]) == 1
    k = int(np.argmax(m0s))
    assert int(ev["step"][0]) == steps[k]
    assert float(ev["m0"][0]) == pytest.approx(m0s[k], rel=1e-9)
    assert float(ev["x"][0]) == pytest.approx(centre[0]) and float(ev["y"][0]) == pytest.approx(
        centre[1])
    # sign convention (Hazzard-Young: the force the source region exerts on its surroundings):
    # right after the tensile break the pair, no longer held back by its bond, pushes its outer
    # neighbours outwards, so the first tensor is explosive along the chain (M_xx > 0); later
    # steps oscillate with the undamped chain
    assert first_M[0, 0] > 0 and abs(first_M[0, 0]) > abs(first_M[1, 1])


def test_symmetric_chain_break_moment_tensor_by_hand():
    """An analytic source, independent of the engine's contact-point and tensor code.

    Four equal discs on the x axis, o1 - a - b - o2, spacing s = 2.02 R, bonded along the chain
    only, undamped. a and b are launched apart (-v0, +v0): the a-b bond breaks in tension, then
    a and b push their outer neighbours. By hand (Hazzard-Young, reference dem-mtm.md 2.3-2.4):

    * the contacts of the source particles are a-b (inside the source: its two terms cancel),
      o1-a and b-o2. The gap of 0.02 R keeps the linear part idle, so an outer contact carries
      only its parallel bond, normal along x: F = Ebar* Abar / (R1 + R2) * (d0 - d) =
      Ebar* t (d0 - d) for equal discs (kbar_n = Ebar*/(R1+R2), Abar = 2 R t, t = 1 m),
      compression positive, d the centre distance at the force evaluation, d0 = s.
    * for equal discs the contact point is the midpoint of the centres; the event centre is the
      crack's point, the midpoint of a and b at the break step.
    * a pushes o1 with -F x at lever -L1 (L1 = distance of that midpoint from the centre), b
      pushes o2 with +F x at +L2: M_xx = dF1 L1 + dF2 L2 with dF = F(t) - F(t_crack), and
      M_xy = M_yy = 0 (every force is along x, every lever arm along x).
    * eigenvalues (M_xx, 0), so M0 = |M_xx| / sqrt(2), taken at the step where it peaks.

    (Here the peak is implosive, M_xx < 0: the outer bonds were already compressed at the break
    by the launch, and once a-b is gone they push a and b back, so their compression falls.)
    """
    s = 2.02 * R
    x = np.array([0.0, 1.0, 2.0, 3.0]) * s
    p = ParticleSet(x, np.zeros(4), np.full(4, R), np.array([[0, 1], [1, 2], [2, 3]]))
    mat = Material(damping=0.0, pb_ten=20e6, pb_coh=1e12)
    sc = Scene(material=mat, loading=Loading(platens=False), record=Recording(mtm=True, vs=1500.0))
    sim = Simulation(sc, particles=p)
    sim.velocities[1, 0] = -3.0  # fast enough to break a-b, slow enough to spare o1-a, b-o2
    sim.velocities[2, 0] = 3.0
    k_bond = mat.pb_emod * 1.0  # Ebar* / (2R) * 2R t, t = 1 m
    xs = []
    for _ in range(3000):
        xs.append(sim.positions[:, 0].copy())  # the positions the next step evaluates at
        sim.advance(1)
        if sim.n_cracks:
            break
    assert sim.n_cracks == 1
    res_c = sim.result().cracks
    assert {int(res_c["i"][0]), int(res_c["j"][0])} == {1, 2}
    assert res_c["mode"][0] == "tensile"
    x0 = xs[-1]  # positions of the break step's force evaluation
    centre = 0.5 * (x0[1] + x0[2])

    def outer_forces(xp):
        return (k_bond * (s - (xp[1] - xp[0])), k_bond * (s - (xp[3] - xp[2])))

    f1_0, f2_0 = outer_forces(x0)
    td_steps = 2 * R / (0.5 * 1500.0) / sim.dt  # the event window: t_d = D / (V_s / 2)
    c_step = int(res_c["step"][0])
    mxx = []
    while sim.step - c_step < td_steps:  # the steps after the break inside the window
        xp = sim.positions[:, 0].copy()
        sim.advance(1)
        f1, f2 = outer_forces(xp)
        l1 = centre - 0.5 * (xp[0] + xp[1])
        l2 = 0.5 * (xp[2] + xp[3]) - centre
        mxx.append((f1 - f1_0) * l1 + (f2 - f2_0) * l2)
    mxx = np.array(mxx)
    sim.advance(20)  # past the window: the event is closed
    assert sim.n_cracks == 1  # the outer bonds held
    assert np.all(sim.positions[:, 1] == 0.0)  # the chain stayed on the axis
    assert len(mxx) >= 10
    ev = sim.result().events
    assert len(ev) == 1
    k = int(np.argmax(np.abs(mxx)))
    assert float(ev["m0"][0]) == pytest.approx(abs(mxx[k]) / np.sqrt(2.0), rel=1e-6)
    assert float(ev["mxx"][0]) == pytest.approx(mxx[k], rel=1e-6)
    assert abs(float(ev["mxy"][0])) <= 1e-9 * abs(mxx[k])
    assert abs(float(ev["myy"][0])) <= 1e-9 * abs(mxx[k])
    assert float(ev["x"][0]) == pytest.approx(centre, rel=1e-9)
    assert float(ev["y"][0]) == 0.0
