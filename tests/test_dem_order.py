"""Spatial ordering of the particles (issue 15): any input order, the same physics.

A run keeps its particles in :func:`dem.state.spatial_order` (row bands, by x in a band), the
order :func:`dem.packing.generate_specimen` writes. A shuffled copy of a packing is therefore
sorted back to exactly the packing's order: the run is bit-identical to the run of the packing,
and every output is reported in the shuffled (the user's) numbering.
"""

from __future__ import annotations

import numpy as np
import pytest

from dem.engine import Simulation
from dem.packing import ParticleSet, generate_specimen
from dem.presets import longmaxi_shale
from dem.state import reorder_particles, spatial_order


def _scene(n):
    sc = longmaxi_shale(n_particles=n, sensors=True, mtm=True)
    for obj in (sc.material,):
        obj.pb_ten *= 0.02
        obj.pb_coh *= 0.02
    for j in sc.joints:
        j.ten *= 0.02
        j.coh *= 0.02
    sc.loading.velocity = 0.5
    sc.record.snapshot_every = 100
    sc.record.history_every = 20
    return sc


def _shuffle(p: ParticleSet, seed: int):
    perm = np.random.default_rng(seed).permutation(p.n)  # shuffled q holds packing's perm[q]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(p.n)
    return ParticleSet(p.x[perm], p.y[perm], p.r[perm], inv[p.bonds], dict(p.info)), perm, inv


def test_spatial_order_against_naive_sort():
    rng = np.random.default_rng(3)
    x, y, r = rng.uniform(0, 1, 500), rng.uniform(0, 2, 500), rng.uniform(0.01, 0.02, 500)
    h = 4.0 * r.max()
    naive = sorted(range(500), key=lambda i: (int(np.floor(y[i] / h)), x[i]))
    assert spatial_order(x, y, r).tolist() == naive


def test_packing_is_already_in_spatial_order_and_reorder_renumbers_bonds():
    sc = longmaxi_shale(n_particles=600)
    p = generate_specimen(sc.specimen)
    assert np.array_equal(spatial_order(p.x, p.y, p.r), np.arange(p.n))
    s, perm, inv = _shuffle(p, 1)
    back, order = reorder_particles(s)
    assert np.array_equal(order, inv)  # run particle k is the shuffled particle inv[k]
    assert np.array_equal(back.x, p.x) and np.array_equal(back.r, p.r)
    assert {tuple(b) for b in back.bonds} == {tuple(b) for b in p.bonds}


def test_shuffled_specimen_runs_bit_identical_and_reports_user_order(monkeypatch):
    monkeypatch.setattr(Simulation, "sort_min_particles", 0)
    sc = _scene(600)
    own = generate_specimen(sc.specimen)
    shuf, perm, inv = _shuffle(own, 5)
    a = Simulation(sc, particles=own, threads=1)
    b = Simulation(sc, particles=shuf, threads=1)
    assert np.array_equal(a.order, np.arange(own.n)) and np.array_equal(b.order, inv)
    ra = a.run(max_steps=1500, progress=False)
    rb = b.run(max_steps=1500, progress=False)
    assert len(ra.cracks) > 20  # the comparison covers bond breaks and MTM events
    # the physics is bit-identical (the run's order is the same), outputs in the user's order
    assert ra.history.equals(rb.history)
    for col in ra.cracks.columns:
        va, vb = ra.cracks[col].to_numpy(), rb.cracks[col].to_numpy()
        if col in ("i", "j"):
            va = inv[va]  # packing index -> shuffled index
        assert np.array_equal(va, vb), col
    for ta, tb in zip(ra.sensors, rb.sensors):
        assert np.array_equal(ta.data, tb.data)
        assert tb.stats["particles"] == [int(inv[v]) for v in ta.stats["particles"]]
    assert ra.events.equals(rb.events) and len(ra.events) > 0
    sa, sb = ra.snapshots["state"], rb.snapshots["state"]
    assert sa.shape[0] >= 10 and np.array_equal(sb, sa[:, perm])
    assert np.array_equal(b.contact_forces(), a.contact_forces()[perm])
    # the state itself is in the run's order: equal to the packing's run
    assert np.array_equal(a.state.particles.ps, b.state.particles.ps)


def test_order_survives_a_checkpoint(tmp_path, monkeypatch):
    monkeypatch.setattr(Simulation, "sort_min_particles", 0)
    sc = longmaxi_shale(n_particles=300)
    own = generate_specimen(sc.specimen)
    shuf, perm, inv = _shuffle(own, 9)
    sim = Simulation(sc, particles=shuf)
    sim.advance(10)
    back = Simulation.load(sim.save(tmp_path / "c.npz"))
    assert np.array_equal(back.order, inv)


@pytest.mark.parametrize("n", [300])
def test_small_specimens_keep_the_user_numbering(n):
    sc = longmaxi_shale(n_particles=n)
    shuf, perm, inv = _shuffle(generate_specimen(sc.specimen), 2)
    sim = Simulation(sc, particles=shuf)
    assert n < Simulation.sort_min_particles
    assert np.array_equal(sim.order, np.arange(n))
    assert np.array_equal(sim.positions[:, 0], shuf.x)
