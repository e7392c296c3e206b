"""Arrival-time location of one event: grid search, then Geiger's method; uncertainty ellipse.

Model: ``t_i = t0 + T(x, s_i)`` for the picks ``t_i`` at sensors ``s_i``, unknowns the source
``x`` (2D or 3D) and origin time ``t0``; ``T`` from :class:`~aekit.locate.geometry.Velocity`.

* Grid search: travel times from every node of a regular grid over the specimen to every sensor
  are computed once per array (:class:`TravelTimeGrid`); per event the least-squares origin time
  at each node is the mean of ``t_i - T_i`` and the node of least RMS residual wins.
* Geiger (1912): Gauss-Newton on ``(x, t0)`` from the best grid node, with Levenberg-Marquardt
  damping so that it cannot run away at poor geometry.
* Uncertainty: ``C = sigma^2 (J^T J)^-1`` at the solution, ``J`` the Jacobian of the modelled
  times, ``sigma`` the pick error (given, s) or, without one, the residual standard error
  ``sqrt(sum r^2 / (n - m))`` (NaN when ``n = m``: an exactly determined event has no error
  estimate of its own). The error ellipse of ``(x, y)`` has semi-axes ``k sqrt(eig C_xy)``,
  ``k = sqrt(chi2_2^-1(confidence))`` (k = 1 for the standard ellipse, the default).

No numba here: per event the work is a few (n x m) matrices; the grid search is one vectorised
(nodes x sensors) array operation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from aekit.errors import ParameterError
from aekit.locate.geometry import SensorArray, Velocity

__all__ = ["TravelTimeGrid", "Solution", "solve_event"]

FloatArray = npt.NDArray[np.float64]


class TravelTimeGrid:
    """Travel times from the nodes of a regular grid to every sensor of an array.

    Parameters
    ----------
    array : SensorArray
    velocity : Velocity
    step : float, optional
        Node spacing (m); default 1/50 of the largest bound extent in 2D, 1/25 in 3D.
    lower, upper : array_like, optional
        Grid bounds (m); default :meth:`SensorArray.grid_bounds`.

    Examples
    --------
    >>> arr = SensorArray.from_mapping({"a": (0, 0), "b": (0.1, 0), "c": (0, 0.1)})
    >>> g = TravelTimeGrid(arr, Velocity(5000.0), step=0.01)
    >>> g.nodes.shape, g.times.shape
    ((121, 2), (121, 3))
    """

    def __init__(self, array: SensorArray, velocity: Velocity, step: float | None = None,
                 lower: npt.ArrayLike | None = None, upper: npt.ArrayLike | None = None):
        lo, hi = array.grid_bounds()
        lo = np.asarray(lo if lower is None else lower, float)
        hi = np.asarray(hi if upper is None else upper, float)
        if lo.shape != (array.dim,) or hi.shape != (array.dim,) or not np.all(hi >= lo):
            raise ParameterError("grid bounds", (lo, hi), f"need {array.dim} lower <= upper values")
        ext = float((hi - lo).max())
        if not ext > 0:
            raise ParameterError("grid bounds", (lo, hi), "span no volume")
        if step is None:
            step = ext / (50.0 if array.dim == 2 else 25.0)
        if not (math.isfinite(step) and step > 0):
            raise ParameterError("grid_step", step, "must be a positive length (m)")
        axes = [np.linspace(a, b, max(2, int(round((b - a) / step)) + 1)) for a, b in zip(lo, hi)]
        mesh = np.meshgrid(*axes, indexing="ij")
        nodes = np.stack([m.ravel() for m in mesh], axis=1)
        if nodes.shape[0] * len(array) > 5e7:
            raise ParameterError("grid_step", step,
                                 f"gives {nodes.shape[0]} nodes x {len(array)} sensors; too many")
        if array.outline is not None:
            inside = array.outline.contains(nodes, tol=1e-12)
            if inside.any():
                nodes = nodes[inside]
        self.array = array
        self.velocity = velocity
        self.step = float(step)
        self.nodes = nodes
        self.times = velocity.times(nodes, array.positions)


@dataclass(frozen=True)
class Solution:
    """One located event (SI units).

    ``position`` (dim,), ``t0`` (s), ``residual`` (RMS, s), ``cov`` ((dim+1)^2, order x, y, (z),
    t0), ``sigma`` (the pick error used, s), ``converged``, ``iterations``, ``n`` (picks).
    """

    position: FloatArray
    t0: float
    residual: float
    cov: FloatArray
    sigma: float
    converged: bool
    iterations: int
    n: int

    def ellipse(self, confidence: float | None = None) -> tuple[float, float, float]:
        """``(major, minor, angle)`` of the x-y error ellipse: semi-axes (m), angle (deg from x).

        Examples
        --------
        >>> s = Solution(np.zeros(2), 0.0, 0.0, np.diag([4e-6, 1e-6, 1e-12]), 1e-7, True, 1, 4)
        >>> [round(v, 6) for v in s.ellipse()]
        [0.002, 0.001, 0.0]
        """
        c = self.cov[:2, :2]
        if not np.all(np.isfinite(c)):
            return math.nan, math.nan, math.nan
        w, v = np.linalg.eigh(c)
        w = np.clip(w, 0.0, None)
        k = 1.0
        if confidence is not None:
            if not 0.0 < confidence < 1.0:
                raise ParameterError("confidence", confidence, "must be in (0, 1)")
            k = math.sqrt(-2.0 * math.log(1.0 - confidence))    # chi2 with 2 dof
        ang = math.degrees(math.atan2(v[1, 1], v[0, 1]))
        ang = (ang + 90.0) % 180.0 - 90.0
        return k * math.sqrt(w[1]), k * math.sqrt(w[0]), ang


def _grid_best(t: FloatArray, w: FloatArray, cols: npt.NDArray[np.int64],
               grid: TravelTimeGrid) -> tuple[FloatArray, float]:
    T = grid.times[:, cols]
    d = t[None, :] - T
    t0 = (d * w).sum(axis=1) / w.sum()
    r = d - t0[:, None]
    cost = (r * r * w).sum(axis=1)
    k = int(np.argmin(cost))
    return grid.nodes[k].copy(), float(t0[k])


def solve_event(t: npt.ArrayLike, cols: npt.ArrayLike, array: SensorArray, velocity: Velocity,
                grid: TravelTimeGrid | None, *, method: str = "geiger",
                pick_error: float | npt.ArrayLike | None = None, max_iter: int = 50,
                start: npt.ArrayLike | None = None) -> Solution:
    """Locate one event from arrival times ``t`` (s) at sensors ``array.positions[cols]``.

    Parameters
    ----------
    t : array_like
        Arrival times (s), one per pick.
    cols : array_like of int
        Sensor rows of the picks (distinct).
    array, velocity : SensorArray, Velocity
    grid : TravelTimeGrid or None
        Start (and the answer for ``method="grid"``); None needs ``start``.
    method : {"geiger", "grid"}
    pick_error : float or array_like, optional
        Standard error of each pick (s); weights the fit and scales the covariance.
    max_iter : int
        Gauss-Newton iterations.
    start : array_like, optional
        Start position instead of the grid's best node.

    Returns
    -------
    Solution

    Examples
    --------
    A source at (30, 40) mm in a 100 mm square of four sensors, v = 5 km/s, exact picks:

    >>> arr = SensorArray.from_mapping({"a": (0, 0), "b": (0.1, 0), "c": (0.1, 0.1),
    ...                                 "d": (0, 0.1)})
    >>> v = Velocity(5000.0)
    >>> t = 1e-4 + v.times(np.array([0.03, 0.04]), arr.positions)
    >>> s = solve_event(t, [0, 1, 2, 3], arr, v, TravelTimeGrid(arr, v))
    >>> np.round(s.position * 1e3, 6).tolist(), round(s.t0 * 1e4, 9), s.converged
    ([30.0, 40.0], 1.0, True)
    """
    t = np.asarray(t, float)
    cols = np.asarray(cols, dtype=np.int64)
    n = t.size
    dim = array.dim
    m = dim + 1
    if cols.shape != t.shape:
        raise ParameterError("cols", cols.shape, f"need one sensor per pick ({n})")
    if method not in ("geiger", "grid"):
        raise ParameterError("method", method, "must be 'geiger' or 'grid'")
    if np.unique(cols).size != n:
        raise ParameterError("cols", cols.tolist(), "one pick per sensor")
    if pick_error is None:
        sig = np.ones(n)
    else:
        sig = np.broadcast_to(np.asarray(pick_error, float), (n,)).copy()
        if not np.all(np.isfinite(sig) & (sig > 0)):
            raise ParameterError("pick_error", pick_error, "must be positive (s)")
    w = 1.0 / sig ** 2
    P = array.positions[cols]
    if start is not None:
        x = np.asarray(start, float).copy()
        t0 = float(np.average(t - velocity.times(x, P), weights=w))
    elif grid is not None:
        x, t0 = _grid_best(t, w, cols, grid)
    else:
        raise ParameterError("grid", None, "give a TravelTimeGrid or a start position")
    converged = method == "grid"
    it = 0
    if method == "geiger" and n >= m:
        sw = np.sqrt(w)
        T, G = velocity.gradient(x, P)
        r = t - t0 - T
        cost = float((w * r * r).sum())
        lam = 1e-3
        scale = max(array.aperture, 1e-12)
        for it in range(1, max_iter + 1):
            J = np.c_[G, np.ones(n)]                 # d(model)/d(x, t0)
            A = (J * sw[:, None])
            b = r * sw
            H = A.T @ A
            g = A.T @ b
            D = np.diag(np.diag(H)) + 1e-300
            improved = False
            for _ in range(20):
                try:
                    dp = np.linalg.solve(H + lam * D, g)
                except np.linalg.LinAlgError:
                    lam *= 10.0
                    continue
                xn, t0n = x + dp[:dim], t0 + dp[dim]
                Tn, Gn = velocity.gradient(xn, P)
                rn = t - t0n - Tn
                cn = float((w * rn * rn).sum())
                if cn <= cost:
                    improved = True
                    break
                lam *= 10.0
            if not improved:
                converged = True                     # no downhill step left: at the minimum
                break
            step = float(np.linalg.norm(dp[:dim]))
            x, t0, T, G, r, cost = xn, t0n, Tn, Gn, rn, cn
            lam = max(lam / 10.0, 1e-12)
            if step < 1e-9 * scale:
                converged = True
                break
    T, G = velocity.gradient(x, P)
    r = t - t0 - T
    J = np.c_[G, np.ones(n)]
    rms = float(math.sqrt(np.mean(r * r)))
    if pick_error is not None:
        sigma = 1.0
        s_used = float(np.sqrt(np.mean(sig ** 2)))
    elif n > m:
        sigma = math.sqrt(float((r * r).sum()) / (n - m))
        s_used = sigma
    else:
        sigma = math.nan
        s_used = math.nan
    try:
        JwJ = (J * w[:, None]).T @ J
        cov = np.linalg.inv(JwJ) * sigma ** 2 if n >= m else np.full((m, m), np.nan)
        if not np.all(np.isfinite(cov)) and np.isfinite(sigma):
            cov = np.full((m, m), np.nan)
    except np.linalg.LinAlgError:
        cov = np.full((m, m), np.nan)
    return Solution(x, float(t0), rms, cov, s_used, bool(converged), it, n)
