"""The step's derived pair tables (issue 15) against naive references.

``pk``: the per-pair law constants, against the formulas of docs/dem.md evaluated in plain
Python. ``gslot``/``gbuf``: each particle's force slots must hold exactly its pairs' forces in
the order a naive gather through the particle's pair list (increasing pair index) reads them,
so that summing the slots is bit-identical to that gather.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem._kernels.contacts import linear_springs_of_pairs
from dem.engine import Simulation
from dem.presets import longmaxi_shale


@pytest.fixture(scope="module")
def sim():
    s = Simulation(longmaxi_shale(n_particles=600), threads=1)
    s.advance(200)
    return s


def test_pair_constants_match_the_law(sim):
    m = sim.scene.material
    t = sim.scene.specimen.thickness
    con, pc = sim.state.contacts, sim.state.particles.pc
    for k in range(0, con.pi.size, 7):
        ri, rj = pc[con.pi[k], 0], pc[con.pj[k], 0]
        rmin = min(ri, rj)
        if con.kind[k] == 0:
            kn = 2 * m.emod * t * rmin / (ri + rj)
            rb = m.pb_rmul * rmin
            area, inert = 2 * rb * t, 2 / 3 * rb ** 3 * t
            knb = m.pb_emod / (ri + rj)
            want = [knb * area, knb / m.pb_kratio * area, knb * inert, 1 / area, rb / inert]
            lin = linear_springs_of_pairs(con.pi[k:k + 1], con.pj[k:k + 1], pc,
                                          sim.state.laws.mat)[0]
            assert lin == pytest.approx([kn, kn / m.kratio], rel=1e-12)
        else:
            js = sim.scene.joints[con.jset[k]]
            area = 2 * js.rmul * rmin * t
            want = [area, js.kn * area, js.ks * area, js.ten * area, 0.0]
        assert con.pk[k] == pytest.approx(want, rel=1e-12)
    assert (con.kind != 0).any() and (con.kind == 0).any()


def test_force_slots_hold_the_gather_in_pair_order(sim):
    con = sim.state.contacts
    n = sim.n
    s = con.gbuf.shape[0] // n
    assert s == int(np.diff(con.cptr).max())
    # each pair's two slots hold opposite forces (the force on i is minus the force on j)
    si, sj = con.gslot[:, 0].astype(np.int64), con.gslot[:, 1].astype(np.int64)
    assert np.array_equal(con.gbuf[si, 0:2], -con.gbuf[sj, 0:2])
    assert len(set(si.tolist()) | set(sj.tolist())) == 2 * len(si)  # no slot shared
    pf = sim.pf  # per pair, read back through gslot
    fx = np.zeros(n)
    fy = np.zeros(n)
    mm = np.zeros(n)
    for p in range(n):
        ks = [int(c) >> 1 for c in con.cidx[con.cptr[p]:con.cptr[p + 1]]]
        sides = [int(c) & 1 for c in con.cidx[con.cptr[p]:con.cptr[p + 1]]]
        assert ks == sorted(ks)  # increasing pair index
        gx = gy = gm = 0.0
        for k, side in zip(ks, sides):  # the gather the step used to do
            if side:
                gx += pf[k, 0]
                gy += pf[k, 1]
                gm += pf[k, 3]
            else:
                gx -= pf[k, 0]
                gy -= pf[k, 1]
                gm += pf[k, 2]
        sx = sy = sm = 0.0
        for e in range(s):  # the slots, summed as the step sums them
            sx += con.gbuf[p * s + e, 0]
            sy += con.gbuf[p * s + e, 1]
            sm += con.gbuf[p * s + e, 2]
        fx[p], fy[p], mm[p] = gx, gy, gm
        assert (sx, sy, sm) == (gx, gy, gm), p  # bit for bit
    assert np.abs(fx).max() > 0 and math.isfinite(float(np.abs(mm).max()))
