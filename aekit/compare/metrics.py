"""Metric building blocks: pure functions over arrays (distributions, similarity, onset, drops).

Nothing here knows about catalogues; :mod:`aekit.compare.core` applies these to the rows of each
catalogue on the comparison axis.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import numpy.typing as npt

from aekit.errors import ParameterError

__all__ = ["ks_distance", "spearman_on_grid", "onset", "last_drop", "weighted_cdf", "rank_corr",
           "fsum", "ratio"]


def weighted_cdf(x: np.ndarray, w: np.ndarray | None, at: np.ndarray) -> np.ndarray:
    """Right-continuous (weighted) empirical distribution function of ``x`` evaluated ``at``."""
    order = np.argsort(x, kind="stable")
    xs = x[order]
    if w is None:
        cw = np.arange(1, xs.size + 1, dtype=np.float64)
    else:
        cw = np.cumsum(np.asarray(w, dtype=np.float64)[order])
    total = cw[-1]
    idx = np.searchsorted(xs, at, side="right")
    out = np.zeros(at.shape, dtype=np.float64)
    hit = idx > 0
    out[hit] = cw[idx[hit] - 1] / total
    return out


def _check_weights(x: np.ndarray, w: npt.ArrayLike | None, name: str) -> np.ndarray | None:
    if w is None:
        return None
    w = np.asarray(w, dtype=np.float64)
    if w.shape != x.shape:
        raise ParameterError(name, f"shape {w.shape}", f"must match the positions {x.shape}")
    if np.any(~np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(name, "negative or non-finite weights", "weights must be >= 0")
    if not w.sum() > 0:
        raise ParameterError(name, "all zero", "weights must not all be zero")
    return w


def ks_distance(xa: npt.ArrayLike, xb: npt.ArrayLike, wa: npt.ArrayLike | None = None,
                wb: npt.ArrayLike | None = None) -> float:
    """Kolmogorov-Smirnov distance of two (weighted) empirical distributions.

    ``sup_x |F_a(x) - F_b(x)|`` with ``F`` the right-continuous empirical distribution function
    (weighted by ``w`` if given, e.g. by energy). The supremum of two step functions is reached at
    a jump, so it is evaluated exactly at all positions of both samples.

    Parameters
    ----------
    xa, xb : array_like
        Positions (e.g. strain or time of each hit). Must be finite and non-empty.
    wa, wb : array_like, optional
        Non-negative weights of the positions (default: 1 each).

    Returns
    -------
    float
        In [0, 1]; 0 for identical samples.

    Examples
    --------
    >>> ks_distance([0, 1, 2, 3], [1, 2, 3, 4])
    0.25
    >>> ks_distance([0, 1], [0, 1], wa=[1, 3], wb=[3, 1])
    0.5
    """
    xa = np.asarray(xa, dtype=np.float64).ravel()
    xb = np.asarray(xb, dtype=np.float64).ravel()
    for nm, arr in (("xa", xa), ("xb", xb)):
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ParameterError(nm, f"{arr.size} values", "need finite, non-empty positions")
    wa_ = _check_weights(xa, wa, "wa")
    wb_ = _check_weights(xb, wb, "wb")
    at = np.union1d(xa, xb)
    return float(np.max(np.abs(weighted_cdf(xa, wa_, at) - weighted_cdf(xb, wb_, at))))


def spearman_on_grid(xa: npt.ArrayLike, xb: npt.ArrayLike, grid: npt.ArrayLike,
                     wa: npt.ArrayLike | None = None,
                     wb: npt.ArrayLike | None = None) -> float:
    """Spearman rank correlation of two normalised cumulative curves sampled on a grid.

    Each curve is the (weighted) empirical distribution function of its positions, evaluated at
    ``grid``. Two curves rise together wherever they are ranked alike; both curves are
    non-decreasing, so the score is driven by where each is flat (tied ranks) or rising: it is 1
    for identical curves and drops where one curve rises while the other is flat.

    Parameters
    ----------
    xa, xb : array_like
        Positions of the rows of the two catalogues.
    grid : array_like
        Common sample points (e.g. ``numpy.linspace`` over the joint range).
    wa, wb : array_like, optional
        Non-negative weights (e.g. energies) for energy curves.

    Returns
    -------
    float
        In [-1, 1], NaN where a curve is constant on the grid.

    Examples
    --------
    >>> g = [0.5, 1.5, 2.5, 3.5]
    >>> spearman_on_grid([0, 1, 2, 3], [0, 1, 2, 3], g)
    1.0
    """
    xa = np.asarray(xa, dtype=np.float64).ravel()
    xb = np.asarray(xb, dtype=np.float64).ravel()
    grid = np.asarray(grid, dtype=np.float64).ravel()
    if xa.size == 0 or xb.size == 0:
        raise ParameterError("xa/xb", (xa.size, xb.size), "need non-empty positions")
    fa = weighted_cdf(xa, _check_weights(xa, wa, "wa"), grid)
    fb = weighted_cdf(xb, _check_weights(xb, wb, "wb"), grid)
    return rank_corr(fa, fb)


def onset(x: npt.ArrayLike, fraction: float = 0.01) -> float:
    """Axis position where the cumulative count reaches ``fraction`` of all rows.

    The ``k``-th position in ascending order with ``k = max(1, ceil(fraction * n))``; with
    ``fraction = 0`` it is the first row.

    Examples
    --------
    >>> onset(np.arange(1, 201) * 0.1, 0.01)
    0.2
    """
    x = np.sort(np.asarray(x, dtype=np.float64).ravel())
    if x.size == 0:
        return float("nan")
    if not 0 <= fraction <= 1:
        raise ParameterError("onset_fraction", fraction, "must be in [0, 1]")
    k = max(1, math.ceil(round(fraction * x.size, 9)))
    return float(x[k - 1])


def last_drop(x: npt.ArrayLike, b: npt.ArrayLike, min_drop: float = 0.2
              ) -> tuple[float, float, float, float]:
    """The last downswing of at least ``min_drop`` in a series (zig-zag filter).

    A downswing starts at a local maximum and ends at the following minimum, once the series
    rises again by ``min_drop`` above that minimum, or at the series' end. Smaller wiggles are
    ignored.

    Parameters
    ----------
    x, b : array_like
        Positions (ascending) and values (e.g. window centres and b-values); NaN values of ``b``
        are skipped.
    min_drop : float
        Smallest swing that counts (> 0), in units of ``b``.

    Returns
    -------
    x_start, x_end, b_start, b_end : float
        Where the last drop starts and ends, and the values there; NaN if there is none.

    Examples
    --------
    >>> last_drop([0, 1, 2, 3, 4, 5, 6], [1.0, 1.5, 1.4, 1.6, 1.0, 1.1, 0.9], 0.3)
    (3.0, 6.0, 1.6, 0.9)
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != b.shape:
        raise ParameterError("x/b", (x.shape, b.shape), "must have the same length")
    if not min_drop > 0:
        raise ParameterError("b_drop", min_drop, "must be > 0")
    ok = np.isfinite(b) & np.isfinite(x)
    x, b = x[ok], b[ok]
    nan4 = (float("nan"),) * 4
    if b.size < 2:
        return nan4
    drops: list[tuple[int, int]] = []
    hi = lo = 0
    state = 0  # 0: undecided, 1: rising (tracking a maximum), -1: falling (tracking a minimum)
    for k in range(1, b.size):
        v = b[k]
        if state == 0:
            if v > b[hi]:
                hi = k
            if v < b[lo]:
                lo = k
            if b[hi] - v >= min_drop and hi < k:
                state, lo = -1, k
            elif v - b[lo] >= min_drop and lo < k:
                state, hi = 1, k
        elif state == -1:
            if v < b[lo]:
                lo = k
            elif v - b[lo] >= min_drop:
                drops.append((hi, lo))
                state, hi = 1, k
        else:
            if v > b[hi]:
                hi = k
            elif b[hi] - v >= min_drop:
                state, lo = -1, k
    if state == -1:
        drops.append((hi, lo))
    if not drops:
        return nan4
    i, j = drops[-1]
    return float(x[i]), float(x[j]), float(b[i]), float(b[j])


def rank_corr(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Spearman correlation of two equally long series; NaN where one is constant."""
    from scipy.stats import spearmanr

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size < 2 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    if np.array_equal(a, b):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(spearmanr(a, b).statistic)


def fsum(v: np.ndarray) -> float:
    """Exactly rounded sum of the finite values of ``v``."""
    return math.fsum(v[np.isfinite(v)].tolist())


def ratio(a: float, b: float) -> float:
    """``a / b``, NaN where either is not finite or ``b`` is 0."""
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return float("nan")
    return a / b
