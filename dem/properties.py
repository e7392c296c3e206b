"""Material properties of a scene and of a run: elastic moduli, shear-wave speed, E.

See :func:`specimen_moduli` (the moduli of a run's bonded packing, by a static probe),
:func:`elastic_moduli` (the same probe on plain arrays), :func:`estimate_vs` (the hexagonal-lattice
estimate from micro-properties alone) and :func:`young_modulus` (E of a loading history), each
with its example.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pandas as pd

from aekit.errors import ParameterError
from dem.scene import Scene

__all__ = ["ElasticModuli", "elastic_moduli", "specimen_moduli", "estimate_vs",
           "young_modulus"]


class ElasticModuli(NamedTuple):
    """Elastic moduli of a bonded packing from a static uniaxial probe (:func:`elastic_moduli`)."""

    #: Young's modulus along y (Pa), per unit thickness (2D plane stress of the disc layer)
    young: float
    #: Poisson's ratio -eps_x / eps_y
    poisson: float
    #: shear modulus ``E / (2 (1 + nu))`` (Pa), the isotropic reading of the packing
    shear: float
    #: bulk density: particle mass over specimen area over thickness (kg/m^3)
    density: float
    #: shear-wave speed ``sqrt(G / density)`` (m/s)
    vs: float


def elastic_moduli(x: npt.ArrayLike, y: npt.ArrayLike, r: npt.ArrayLike, mass: npt.ArrayLike,
                   pi: npt.ArrayLike, pj: npt.ArrayLike, kn: npt.ArrayLike, ks: npt.ArrayLike,
                   kr: npt.ArrayLike, thickness: float = 1.0, *,
                   frame: npt.ArrayLike | None = None, width: float | None = None,
                   height: float | None = None, strain: float = 1e-6) -> ElasticModuli:
    r"""Static elastic moduli of a disc packing with linear contact springs (uniaxial probe).

    Assembles the linear stiffness matrix of the packing (three degrees of freedom per disc:
    ``ux, uy, theta``) from its contact springs, exactly as the engine's contact laws load them
    at small strain (dem-mtm.md V10, the static patch test): for pair ``(i, j)`` with unit
    normal ``n`` from i to j, tangent ``t = (-n_y, n_x)`` and contact point at ``d_i = r_i -
    ov/2`` from i (``ov`` the overlap), a spring along a unit direction ``e`` stretches by
    ``e . (u_j - u_i) - (e . t)(d_i theta_i + d_j theta_j)``; the normal spring has ``e = n``
    (stiffness ``kn``), the shear spring ``e = t`` (``ks``), and a bending spring ``kr`` resists
    ``theta_j - theta_i``. Then it compresses the packing between frictionless ends: the discs of
    the bottom layer (lower edge within ``r_min / 2`` of the lowest) have ``u_y = 0``, those of
    the top layer ``u_y = -strain * H_c`` (``H_c`` the distance between the two layers' mean
    centres), x and rotations free, and solves ``K u = 0`` for the rest (``scipy.sparse``).
    ``E`` is the end reaction over ``width * thickness`` over the strain, ``nu`` minus the
    slope of ``u_x`` against ``x`` (least squares over all discs) over ``-strain``.

    Parameters
    ----------
    x, y, r, mass : array_like
        Disc centres (m), radii (m) and masses (kg).
    pi, pj : array_like of int
        The two discs of each spring-carrying pair.
    kn, ks, kr : array_like
        Normal and shear stiffness (N/m) and bending stiffness (N m/rad) of each pair.
    thickness : float
        Disc thickness (m): stresses are forces over ``width * thickness``.
    frame : array_like, optional
        (n_pairs, 2) unit normal of a fixed spring frame per pair (a smooth joint's, in global
        axes); a row of zeros (or None) uses the pair's own normal.
    width, height : float, optional
        Specimen width and height (m) for the stress and the bulk density; default the extent
        of the discs.
    strain : float
        Axial strain of the probe (the problem is linear, so the moduli do not depend on it).

    Returns
    -------
    ElasticModuli

    Raises
    ------
    ParameterError
        For arrays of unequal length, bad pair ids, non-positive sizes or a packing that does
        not carry the load (no spring joins the two ends).

    Examples
    --------
    Two columns of four discs (radius 1 mm, spacing L = 2 mm) joined by springs of 1e6 N/m,
    vertical and horizontal: each column carries ``k eps L``, two over the width ``W = 2 L``,
    so ``E = k / t = 1e6`` Pa; the horizontal springs are not loaded, so ``nu = 0``.

    >>> import numpy as np
    >>> x, y = np.repeat([0.0, 2e-3], 4), np.tile(np.arange(4) * 2e-3, 2)
    >>> pi, pj = [0, 1, 2, 4, 5, 6, 0, 1, 2, 3], [1, 2, 3, 5, 6, 7, 4, 5, 6, 7]
    >>> mod = elastic_moduli(x, y, np.full(8, 1e-3), np.ones(8), pi, pj, 1e6, 1e5, 0.0)
    >>> round(mod.young), round(mod.poisson, 9)
    (1000000, 0.0)
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    x, y, r, mass = (np.ascontiguousarray(v, dtype=np.float64).ravel() for v in (x, y, r, mass))
    n = x.size
    if not (y.size == r.size == mass.size == n) or n < 2:
        raise ParameterError("x, y, r, mass", (x.size, y.size, r.size, mass.size),
                             "need one centre, radius and mass per disc (at least two discs)")
    if not np.all(r > 0):
        raise ParameterError("r", float(r.min()), "radii must be positive (m)")
    pi = np.ascontiguousarray(pi, dtype=np.int64).ravel()
    pj = np.ascontiguousarray(pj, dtype=np.int64).ravel()
    kn, ks, kr = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, np.float64), pi.shape))
                  for v in (kn, ks, kr))
    if pj.size != pi.size:
        raise ParameterError("pj", pj.size, f"must have one entry per pair ({pi.size})")
    if pi.size and (min(pi.min(), pj.min()) < 0 or max(pi.max(), pj.max()) >= n
                    or np.any(pi == pj)):
        raise ParameterError("pi, pj", "out of range",
                             f"pair ids must be distinct discs in 0..{n - 1}")
    if not (np.all(kn >= 0) and np.all(ks >= 0) and np.all(kr >= 0)):
        raise ParameterError("kn, ks, kr", "negative", "stiffnesses must be >= 0")
    if not (thickness > 0 and strain > 0):
        raise ParameterError("thickness, strain", (thickness, strain), "must be positive")
    dx, dy = x[pj] - x[pi], y[pj] - y[pi]
    d = np.hypot(dx, dy)
    if np.any(d <= 0):
        raise ParameterError("x, y", "coincident discs", "the discs of a pair must not coincide")
    nx, ny = dx / d, dy / d
    tx, ty = -ny, nx
    ov = r[pi] + r[pj] - d
    di, dj = r[pi] - 0.5 * ov, r[pj] - 0.5 * ov
    if frame is None:
        fx, fy = nx, ny
    else:
        f = np.asarray(frame, dtype=np.float64).reshape(-1, 2)
        if f.shape[0] != pi.size:
            raise ParameterError("frame", f.shape, f"must be (n_pairs, 2) = ({pi.size}, 2)")
        own = (f[:, 0] == 0) & (f[:, 1] == 0)
        fx, fy = np.where(own, nx, f[:, 0]), np.where(own, ny, f[:, 1])
    gx, gy = -fy, fx  # second spring direction (the frame's tangent)
    # B vectors over the dofs (3i, 3i+1, 3i+2, 3j, 3j+1, 3j+2) of each spring
    dofs = np.stack([3 * pi, 3 * pi + 1, 3 * pi + 2, 3 * pj, 3 * pj + 1, 3 * pj + 2], axis=1)
    rows, cols, vals = [], [], []
    for ex, ey, k in ((fx, fy, kn), (gx, gy, ks)):
        c = ex * tx + ey * ty
        b = np.stack([-ex, -ey, -c * di, ex, ey, -c * dj], axis=1)
        rows.append(np.repeat(dofs, 6, axis=1))
        cols.append(np.tile(dofs, (1, 6)))
        vals.append((k[:, None, None] * b[:, :, None] * b[:, None, :]).reshape(-1, 36))
    b = np.zeros((pi.size, 6))
    b[:, 2], b[:, 5] = -1.0, 1.0
    rows.append(np.repeat(dofs, 6, axis=1))
    cols.append(np.tile(dofs, (1, 6)))
    vals.append((kr[:, None, None] * b[:, :, None] * b[:, None, :]).reshape(-1, 36))
    K = sp.csr_matrix((np.concatenate(vals).ravel(),
                       (np.concatenate(rows).ravel(), np.concatenate(cols).ravel())),
                      shape=(3 * n, 3 * n))
    lo, hi = y - r, y + r
    tol = 0.5 * float(r.min())
    bot = np.nonzero(lo <= lo.min() + tol)[0]
    top = np.nonzero(hi >= hi.max() - tol)[0]
    if np.intersect1d(bot, top).size:
        raise ParameterError("y", "too short", "the packing's top and bottom layers overlap")
    h_c = float(y[top].mean() - y[bot].mean())
    u = np.zeros(3 * n)
    fixed = np.zeros(3 * n, bool)
    fixed[3 * bot + 1] = True
    fixed[3 * top + 1] = True
    u[3 * top + 1] = -strain * h_c
    fixed[3 * bot[np.argmin(x[bot])]] = True  # the x translation (a zero-energy mode)
    free = np.nonzero(~fixed)[0]
    kff = K[free][:, free]
    # a vanishing spring to ground for loose discs and mechanisms (rattlers, a disc held by
    # one contact): 1e-12 of the mean diagonal changes the moduli by ~1e-12
    diag = kff.diagonal()
    reg = 1e-12 * float(diag[diag > 0].mean()) if np.any(diag > 0) else 1.0
    kff = kff + sp.identity(free.size, format="csr") * reg
    rhs = -(K[free][:, np.nonzero(fixed)[0]] @ u[fixed])
    u[free] = spla.spsolve(kff.tocsc(), rhs)
    react = K @ u
    force = -float(react[3 * top + 1].sum())  # compressive end load (N)
    w = float(width) if width is not None else float((x + r).max() - (x - r).min())
    h = float(height) if height is not None else float(hi.max() - lo.min())
    if not (w > 0 and h > 0):
        raise ParameterError("width, height", (w, h), "must be positive (m)")
    young = force / (w * thickness) / strain
    if not young > 0:
        raise ParameterError("pi, pj", "no load path",
                             "no spring path joins the packing's top and bottom layers")
    ux = u[0::3]
    if not np.ptp(x) > 0:
        raise ParameterError("x", "one column", "the packing needs a lateral extent for nu")
    slope = float(np.polyfit(x, ux, 1)[0])
    poisson = slope / strain
    shear = young / (2.0 * (1.0 + poisson))
    density = float(mass.sum()) / (w * h * thickness)
    return ElasticModuli(young, poisson, shear, density, math.sqrt(shear / density))


def specimen_moduli(sim) -> ElasticModuli:
    """Elastic moduli and shear-wave speed of a run's bonded specimen, measured at set-up.

    The static probe :func:`elastic_moduli` on the run's own packing and contact laws as they
    stand (before loading, or at any later step), with the engine's own per-pair stiffnesses
    (``Contacts.pk``, :func:`dem._kernels.contacts.pair_constants`, and
    :func:`~dem._kernels.contacts.linear_springs`): per pair, the linear part
    where the discs overlap (``kn = 2 E* t min(R)/(R_i + R_j)``, ``ks = kn / kappa*``), plus an intact parallel
    bond (``kn_b = E_b* / (R_i + R_j) * A``, ``ks_b = kn_b / kappa_b*``, bending
    ``E_b* / (R_i + R_j) * I``, ``A = 2 R_b t``, ``I = 2/3 R_b^3 t``, ``R_b = lambda min(R)``),
    or, for a bonded smooth joint, its normal and shear springs ``k A`` in the joint's own frame.
    The platens are replaced by frictionless ends, so these are the packing's moduli, not the
    platen test's; the bulk density is the particle mass over the specimen's area and thickness.
    This is what :class:`dem.recorders.events.MtmEvents` uses for the MTM event duration when
    ``scene.record.vs`` is None (docs/theory_mtm.md, "Shear-wave speed").

    Parameters
    ----------
    sim : dem.Simulation

    Returns
    -------
    ElasticModuli

    Examples
    --------
    >>> from dem import Simulation, longmaxi_shale
    >>> mod = specimen_moduli(Simulation(longmaxi_shale(n_particles=300)))
    >>> 1000 < mod.vs < 3000 and 0 < mod.poisson < 0.5
    True
    """
    from dem._kernels import contacts as C

    st = sim.state
    ps, pc = st.particles.ps, st.particles.pc
    con = st.contacts
    pk, jp = con.pk, st.laws.jp  # the engine's own per-pair stiffnesses (pair_constants)
    t = float(st.laws.mat[C.THICK])
    pi, pj = con.pi.astype(np.int64), con.pj.astype(np.int64)
    x, y, r = ps[:, 0], ps[:, 1], pc[:, 0]
    d = np.hypot(x[pj] - x[pi], y[pj] - y[pi])
    lin = con.kind == 0
    bonded = con.bonded != 0
    touch = lin & (d < r[pi] + r[pj])
    bond = lin & bonded
    lk = C.linear_springs_of_pairs(con.pi, con.pj, pc, st.laws.mat)  # the step's own formula
    kn = np.where(touch, lk[:, 0], 0.0) + np.where(bond, pk[:, C.PKNBA], 0.0)
    ks = np.where(touch, lk[:, 1], 0.0) + np.where(bond, pk[:, C.PKSBA], 0.0)
    kr = np.where(bond, pk[:, C.PKNBI], 0.0)
    frame = np.zeros((pi.size, 2))
    joint = (~lin) & bonded
    if joint.any():
        q = con.jset[joint].astype(np.int64)
        kn[joint] = pk[joint, C.PJKNA]
        ks[joint] = pk[joint, C.PJKSA]
        frame[joint, 0] = jp[q, C.JNX]
        frame[joint, 1] = jp[q, C.JNY]
    use = (kn > 0) | (ks > 0) | (kr > 0)
    sp_ = sim.scene.specimen
    return elastic_moduli(x, y, r, pc[:, 1], pi[use], pj[use], kn[use], ks[use], kr[use], t,
                          frame=frame[use], width=sp_.width, height=sp_.height)


def estimate_vs(scene: Scene, coordination: float = 4.0, solid_fraction: float = 0.82) -> float:
    """Shear-wave speed estimate (m/s) of a bonded disc packing from its micro-properties.

    The long-wavelength shear modulus of the hexagonal lattice (dem-mtm.md V5,
    ``mu = sqrt(3)/(4t) (kn + ks)`` with kn, ks the linear + bond stiffness of equal discs),
    scaled by ``coordination / 6`` for a random packing, over the bulk density
    ``rho * solid_fraction``.

    Examples
    --------
    >>> from dem.presets import longmaxi_shale
    >>> round(estimate_vs(longmaxi_shale(n_particles=1000)))
    2934
    """
    m = scene.material
    t = scene.specimen.thickness
    kn = m.emod * t + m.pb_rmul * m.pb_emod * t
    ks = m.emod * t / m.kratio + m.pb_rmul * m.pb_emod * t / m.pb_kratio
    mu = math.sqrt(3.0) / (4.0 * t) * (kn + ks) * coordination / 6.0
    return math.sqrt(mu / (m.density * solid_fraction))


def young_modulus(history: pd.DataFrame, lo: float = 0.4, hi: float = 0.6) -> float:
    """Young's modulus (Pa): slope of stress vs strain between ``lo`` and ``hi`` x peak, pre-peak.

    A least-squares line through the pre-peak history points with ``lo * peak <= stress <= hi *
    peak`` (default: the tangent modulus at 50 % of the peak, over 40-60 %).

    Examples
    --------
    >>> import pandas as pd
    >>> h = pd.DataFrame({"strain": [0, 1e-3, 2e-3, 3e-3, 4e-3],
    ...                   "stress": [0, 1e7, 2e7, 3e7, 1e7]})
    >>> round(young_modulus(h, 0.2, 1.0) / 1e9, 6)
    10.0
    """
    s = history["stress"].to_numpy()
    e = history["strain"].to_numpy()
    if s.size < 2:
        raise ParameterError("history", s.size, "need at least two history points")
    kp = int(np.argmax(s))
    s, e = s[: kp + 1], e[: kp + 1]
    peak = s[-1]
    sel = (s >= lo * peak) & (s <= hi * peak)
    if sel.sum() < 2:
        raise ParameterError("history", int(sel.sum()), "fewer than two points in the fit window")
    return float(np.polyfit(e[sel], s[sel], 1)[0])
