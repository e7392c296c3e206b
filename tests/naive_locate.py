"""Slow, obviously correct references for aekit.locate tests."""

from __future__ import annotations

import math

import numpy as np


def naive_aic(x, textbook=False):
    """AIC by definition; +inf where a segment has fewer than two samples or no variance.

    ``x[0..k]`` against ``x[k+1..N-1]`` with population variances. ``textbook=True``: Maeda's
    ``k log var1 + (N - k - 1) log var2``; else the weights ObsPy's ``aic_simple`` uses,
    ``(k + 1) log var1 + (N - k - 2) log var2`` (its segment lengths, the second minus one).
    """
    x = [float(v) for v in x]
    n = len(x)
    out = [math.inf] * n
    for k in range(1, n - 2):
        a, b = x[: k + 1], x[k + 1:]
        va = sum((v - sum(a) / len(a)) ** 2 for v in a) / len(a)
        vb = sum((v - sum(b) / len(b)) ** 2 for v in b) / len(b)
        if va > 0 and vb > 0:
            wa, wb = (k, n - k - 1) if textbook else (k + 1, n - k - 2)
            out[k] = wa * math.log(va) + wb * math.log(vb)
    return np.array(out)


def brute_force_locate(t, sensors, v, lower, upper, step):
    """Least-squares source by exhaustive search of a fine grid (origin time eliminated)."""
    best = (math.inf, None)
    xs = np.arange(lower[0], upper[0] + step / 2, step)
    ys = np.arange(lower[1], upper[1] + step / 2, step)
    for x in xs:
        for y in ys:
            tt = [math.hypot(x - sx, y - sy) / v for sx, sy in sensors]
            t0 = sum(ti - T for ti, T in zip(t, tt)) / len(t)
            cost = sum((ti - t0 - T) ** 2 for ti, T in zip(t, tt))
            if cost < best[0]:
                best = (cost, (x, y))
    return np.array(best[1])
