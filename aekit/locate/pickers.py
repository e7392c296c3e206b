"""Arrival-time pickers on a hit's waveform, with sub-sample refinement.

Every picker takes a 1-D window of samples that holds noise before the onset and the hit after
it, and returns the onset as a *fractional sample index* into that window (a pick of 12.3 means
12.3 sample intervals after the window's first sample), or NaN when the window has no onset.

* :func:`pick_threshold`: the first sample with ``|x| >= threshold`` (the detector's rule),
  refined by linear interpolation of ``|x|`` between it and the sample before; always late by the
  time the signal needs to rise to the threshold.
* :func:`pick_aic`: the Akaike information criterion of Maeda (1985), computed by ObsPy's
  :func:`obspy.signal.trigger.aic_simple`; the minimum ``k`` is the last noise sample, so the
  onset lies in ``(k, k + 1]`` and the pick is ``k + 0.5`` plus the vertex offset of a parabola
  through the AIC at ``k - 1, k, k + 1`` (clipped to half a sample).
* :func:`pick_hinkley`: the Hinkley criterion on the cumulative energy with a negative trend
  (as vallenae's ``hinkley``), refined the same way.

Accuracy against SNR on synthetic onsets: ``docs/accuracy.md`` (section "Arrival-time pickers"),
made by ``benchmarks/accuracy_pickers.py``.

References
----------
.. [1] Maeda, N. (1985). A method for reading and checking phase times in auto-processing
   system of seismic wave data. Zisin 38, 365-379.
.. [2] Hinkley, D. V. (1971). Inference about the change-point from cumulative sum tests.
   Biometrika 58, 509-523.

Examples
--------
A decaying 50 kHz burst starting at sample 400.25 of a 1 MHz record, in noise (SNR 40 dB):

>>> import numpy as np
>>> rng = np.random.default_rng(1)
>>> t = np.arange(1000.0)
>>> s = np.where(t >= 400.25, np.sin(2 * np.pi * 0.05 * (t - 400.25)), 0.0)
>>> x = s * np.exp(-np.clip(t - 400.25, 0, None) / 200) + 0.01 * rng.normal(size=t.size)
>>> bool(abs(pick_aic(x) - 400.25) < 1), bool(abs(pick_hinkley(x) - 400.25) < 1)
(True, True)
>>> round(pick_threshold(x, 0.2) - 400.25)    # late: the burst needs ~1 sample to reach 0.2
1
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from aekit.errors import ParameterError

__all__ = ["PICKERS", "pick", "pick_threshold", "pick_aic", "pick_hinkley", "aic"]

FloatArray = npt.NDArray[np.float64]


def _window(x: Any, name: str = "x", minimum: int = 4) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ParameterError(name, f"array of shape {a.shape}", "a picker needs 1-D samples")
    if a.size < minimum:
        raise ParameterError(name, f"{a.size} samples", f"a picker needs at least {minimum}")
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ParameterError(name, float(a[bad]), f"non-finite sample at index {bad}")
    return np.ascontiguousarray(a)


def _vertex(f: FloatArray, k: int) -> float:
    """Offset of the vertex of the parabola through ``f[k-1], f[k], f[k+1]`` (within +-0.5)."""
    if k <= 0 or k >= f.size - 1:
        return 0.0
    a, b, c = f[k - 1], f[k], f[k + 1]
    den = a - 2.0 * b + c
    if not (den > 0 and math.isfinite(den)):
        return 0.0
    return float(min(0.5, max(-0.5, 0.5 * (a - c) / den)))


def aic(x: npt.ArrayLike) -> FloatArray:
    r"""The AIC function of Maeda (1985), ObsPy's ``aic_simple``.

    .. math::
        \mathrm{AIC}(k) = k \log \mathrm{Var}(x_{0..k}) + (N - k - 1)\log \mathrm{Var}(x_{k+1..N-1})

    Parameters
    ----------
    x : array_like
        1-D samples.

    Returns
    -------
    ndarray
        Same length as ``x`` (ObsPy repeats the last value); the end points are set to ``+inf``
        (one-sample segments have no variance).
    """
    from obspy.signal.trigger import aic_simple

    a = _window(x)
    out = np.asarray(aic_simple(a), dtype=np.float64).copy()
    out[0] = np.inf
    out[-2:] = np.inf
    return out


def pick_aic(x: npt.ArrayLike) -> float:
    """AIC onset (fractional sample index into ``x``); see the module docstring.

    Parameters
    ----------
    x : array_like
        Noise, then the hit. The window should not hold a second hit: AIC finds the one change
        of variance that splits the window best.

    Returns
    -------
    float
        ``k + 0.5 + offset`` with ``k`` the AIC minimum; NaN for a constant window.
    """
    a = _window(x)
    if np.ptp(a) == 0:
        return math.nan
    f = aic(a)
    fin = np.isfinite(f)
    if not fin.any():
        return math.nan
    f = np.where(fin, f, np.inf)
    k = int(np.argmin(f))
    return k + 0.5 + _vertex(f, k)


def pick_hinkley(x: npt.ArrayLike, alpha: float = 5.0) -> float:
    r"""Hinkley-criterion onset (fractional sample index into ``x``).

    :math:`S_k = \sum_{i \le k} x_i^2 - k\,\delta` with the trend
    :math:`\delta = \sum_i x_i^2 / (\alpha N)`; the onset follows the minimum of ``S``.

    Parameters
    ----------
    x : array_like
        Noise, then the hit.
    alpha : float
        Trend divisor (vallenae's default 5); a larger alpha picks earlier but lets noise in.

    Returns
    -------
    float
        ``k + 0.5 + offset`` with ``k`` the minimum of ``S``; NaN for an all-zero window.
    """
    a = _window(x)
    if not (math.isfinite(alpha) and alpha > 0):
        raise ParameterError("alpha", alpha, "must be a positive number")
    e = a * a
    total = float(e.sum())
    if total == 0:
        return math.nan
    s = np.cumsum(e) - np.arange(1, a.size + 1) * (total / (alpha * a.size))
    k = int(np.argmin(s))
    return k + 0.5 + _vertex(s, k)


def pick_threshold(x: npt.ArrayLike, threshold: float) -> float:
    """First threshold crossing, linearly interpolated (fractional sample index into ``x``).

    Parameters
    ----------
    x : array_like
        Samples.
    threshold : float
        In the units of ``x`` (> 0); a crossing is ``|x| >= threshold``, as the hit detector.

    Returns
    -------
    float
        ``i - 1 + (thr - |x[i-1]|) / (|x[i]| - |x[i-1]|)`` for the first crossing ``i > 0``
        (``0.0`` when the window starts above the threshold); NaN when nothing crosses.

    Examples
    --------
    >>> pick_threshold([0.0, 0.1, 0.3, 0.9], 0.6)
    2.5
    """
    a = _window(x, minimum=1)
    thr = float(threshold)
    if not (math.isfinite(thr) and thr > 0):
        raise ParameterError("threshold", threshold, "must be a positive level in trace units")
    idx = np.flatnonzero(np.abs(a) >= thr)
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return 0.0
    lo, hi = abs(a[i - 1]), abs(a[i])
    return float(i - 1 + (thr - lo) / (hi - lo))


#: Picker names accepted by :func:`pick` (and ``aekit locate --picker``).
PICKERS = ("threshold", "aic", "hinkley")


def pick(x: npt.ArrayLike, method: str = "aic", *, threshold: float | None = None,
         alpha: float = 5.0) -> float:
    """Onset of ``x`` by name: ``"aic"``, ``"hinkley"`` or ``"threshold"`` (needs ``threshold``).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.r_[np.full(50, 0.01) * (-1) ** np.arange(50), np.sin(np.arange(50) / 2 + 0.3)]
    >>> bool(49 <= pick(x, "aic") <= 50)     # the first signal sample is 50
    True
    """
    if method == "aic":
        return pick_aic(x)
    if method == "hinkley":
        return pick_hinkley(x, alpha)
    if method == "threshold":
        if threshold is None:
            raise ParameterError("threshold", None, "the threshold picker needs a level")
        return pick_threshold(x, threshold)
    raise ParameterError("picker", method, f"must be one of {PICKERS}")
