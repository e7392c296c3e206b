"""Measurements on a run's state: net contact forces per particle and the energy balance.

Examples
--------
>>> import numpy as np
>>> from dem.packing import ParticleSet
>>> from dem.scene import Scene, Loading
>>> from dem.state import build_state
>>> p = ParticleSet([0.0, 0.01], [0.0, 0.0], [1e-3, 1e-3], np.zeros((0, 2)))
>>> contact_forces(build_state(Scene(loading=Loading(platens=False)), p)).shape
(2, 3)
"""

from __future__ import annotations

import numpy as np

from dem._kernels import contacts as C
from dem.scene import Scene
from dem.state import State, pair_forces

__all__ = ["contact_forces", "energy"]


def contact_forces(state: State) -> np.ndarray:
    """Net contact force (x, y) and moment on every particle from the last step (n, 3)."""
    con = state.contacts
    pf = pair_forces(con)
    out = np.zeros((state.n, 3))
    np.add.at(out[:, 0], con.pj, pf[:, 0])
    np.add.at(out[:, 1], con.pj, pf[:, 1])
    np.add.at(out[:, 0], con.pi, -pf[:, 0])
    np.add.at(out[:, 1], con.pi, -pf[:, 1])
    np.add.at(out[:, 2], con.pi, pf[:, 2])
    np.add.at(out[:, 2], con.pj, pf[:, 3])
    return out


def energy(state: State, scene: Scene, dt: float) -> dict[str, float]:
    """Kinetic and elastic energy (J per metre of thickness) at the last force evaluation.

    After a step the state holds positions ``x(n+1)``, velocities ``v(n+1/2)`` and the
    contact forces and spring states of ``x(n)``. The energy is evaluated at ``x(n)``: the
    kinetic part is the time-centred product ``m v(n-1/2) . v(n+1/2)`` / 2 (with
    ``v(n-1/2)`` recovered from the undamped update); the elastic part is linear contacts
    ``Fn^2/2kn + Fs^2/2ks``, bonds ``Fn^2/2knA + Fs^2/2ksA + M^2/2knI`` and joints likewise.

    What the undamped central-difference scheme conserves (measured on a bonded pair of discs,
    ``tests/test_measure_energy.py``):

    * **exactly** (to round-off), for springs that are linear in the motion along a fixed
      direction: an intact bond's normal spring (discs pulled apart and let go) and its bending
      spring (discs counter-rotating);
    * **not exactly** the shear springs: they are incremental along the current tangent, with
      the rotations entering through the contact lever arms, so modes with spin or a rotating
      contact lose energy: a pair spinning the same way loses a fraction of its energy
      proportional to dt (it halves when dt halves) and to the squared amplitude (1e-7 of it
      over 2e-5 s at 900 rad/s and dt = 8e-8 s);
    * **not at all** across a linear contact opening or closing between two steps (the linear
      part switches on at touch, within a step): each switch gains or loses an irregular
      amount (0.07 % to 7 % over 2e-5 s for a pair with a 1 nm gap, no order in dt).

    So use the balance as a check of the bookkeeping (damping, breaks, slips), not as proof of
    a conservative scheme.
    """
    m = scene.material
    t = scene.specimen.thickness
    f = contact_forces(state)
    ps, pc = state.particles.ps, state.particles.pc
    con, jp = state.contacts, state.laws.jp
    mass, inert = pc[:, 1], pc[:, 2]
    v1 = ps[:, 2:4]
    w1 = ps[:, 4]
    v0 = v1 - f[:, 0:2] / mass[:, None] * dt
    w0 = w1 - f[:, 2] / inert * dt
    ek = 0.5 * float((mass * (v0 * v1).sum(axis=1)).sum() + (inert * w0 * w1).sum())
    ri, rj = pc[con.pi, 0], pc[con.pj, 0]
    x = ps[:, 0:2] - v1 * dt
    d = np.linalg.norm(x[con.pj] - x[con.pi], axis=1)
    rmin, rsum = np.minimum(ri, rj), ri + rj
    lin = con.kind == 0
    ov = np.where(lin, rsum - d, 0.0)
    kn = 2.0 * m.emod * t * rmin / rsum
    es = 0.0
    if m.emod > 0:
        es += float(np.where(ov > 0, 0.5 * kn * ov ** 2, 0.0).sum())
        es += float(np.where(lin, con.cs[:, 0] ** 2 / (2 * kn / m.kratio), 0.0).sum())
    b = (con.bonded != 0) & lin
    rb = m.pb_rmul * rmin
    area, ib = 2 * rb * t, (2.0 / 3.0) * rb ** 3 * t
    knb = m.pb_emod / rsum
    eb = np.where(b, con.cs[:, 1] ** 2 / (2 * knb * area)
                  + con.cs[:, 2] ** 2 / (2 * knb / m.pb_kratio * area)
                  + con.cs[:, 3] ** 2 / (2 * knb * ib), 0.0)
    es += float(eb.sum())
    if scene.joints:
        q = con.jset
        aj = 2.0 * jp[q, C.JRMUL] * rmin * t
        kna, ksa = jp[q, C.JKN] * aj, jp[q, C.JKS] * aj
        un = con.cs[:, 4]
        fn = np.where(con.bonded != 0, kna * un, np.maximum(kna * un, 0.0))
        ej = np.where(~lin, fn ** 2 / (2 * kna) + con.cs[:, 0] ** 2 / (2 * ksa), 0.0)
        es += float(ej.sum())
    return {"kinetic": ek, "elastic": es, "total": ek + es}
