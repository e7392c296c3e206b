"""Loading stages: the pre-peak stage, the peak stage and the post-peak rows of a catalogue.

With ``u = x / x_peak`` (``x`` on the comparison axis, ``x_peak`` its value at the peak stress):
pre-peak ``u < stage_fraction``; peak stage ``stage_fraction <= u <= 1 + post_peak``; post-peak
after it. :func:`stage_metrics` counts rows and sums energy per stage.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from aekit.compare.metrics import fsum, ratio
from aekit.errors import ParameterError

__all__ = ["stage_masks", "stage_metrics"]


def stage_masks(x: npt.ArrayLike, x_peak: float, stage_fraction: float = 0.7,
                post_peak: float = 0.05) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boolean masks of the pre-peak stage, the peak stage and the post-peak rows.

    With ``u = x / x_peak``: pre-peak ``u < stage_fraction``; peak stage
    ``stage_fraction <= u <= 1 + post_peak``; post-peak ``u > 1 + post_peak``.

    Parameters
    ----------
    x : array_like
        Axis positions of the rows (strain or time, origin at the start of loading).
    x_peak : float
        Axis position of the peak stress (> 0).
    stage_fraction : float
        End of the pre-peak stage as a fraction of ``x_peak`` (0 < f <= 1).
    post_peak : float
        Length of the post-peak part of the peak stage, as a fraction of ``x_peak`` (>= 0).

    Returns
    -------
    pre, peak, post : numpy.ndarray of bool

    Examples
    --------
    >>> pre, peak, post = stage_masks([0.1, 0.69, 0.7, 1.0, 1.05, 1.2], 1.0)
    >>> int(pre.sum()), int(peak.sum()), int(post.sum())
    (2, 3, 1)
    """
    x = np.asarray(x, dtype=np.float64)
    if not (math.isfinite(x_peak) and x_peak > 0):
        raise ParameterError("x_peak", x_peak, "the peak position must be a positive number "
                                               "(axis origin at the start of loading)")
    if not 0 < stage_fraction <= 1:
        raise ParameterError("stage_fraction", stage_fraction, "must be in (0, 1]")
    if not post_peak >= 0:
        raise ParameterError("post_peak", post_peak, "must be >= 0")
    # compare x against the boundaries in axis units (no division: exact at the boundaries)
    lo = stage_fraction * x_peak
    hi = (1.0 + post_peak) * x_peak
    pre = x < lo
    post = x > hi
    return pre, ~pre & ~post, post


def stage_metrics(x: np.ndarray, x_peak: float, energy: np.ndarray | None,
                  stage_fraction: float, post_peak: float) -> dict[str, Any]:
    """Rows and energy per stage of one catalogue (the ``n_*`` and ``energy_*`` metrics).

    Examples
    --------
    >>> m = stage_metrics(np.array([0.1, 0.8, 0.9, 1.2]), 1.0, np.array([1.0, 2, 3, 4]), 0.7,
    ...                   0.05)
    >>> m["n_pre_peak"], m["n_peak_stage"], m["energy_peak_stage"], m["peak_to_pre_ratio"]
    (1, 2, 5.0, 2.0)
    """
    pre, peak, post = stage_masks(x, x_peak, stage_fraction, post_peak)
    nan = float("nan")
    m: dict[str, Any] = {
        "n_pre_peak": int(pre.sum()), "n_peak_stage": int(peak.sum()),
        "n_post_peak": int(post.sum()),
        "peak_to_pre_ratio": ratio(float(peak.sum()), float(pre.sum())),
        "energy_total": fsum(energy) if energy is not None else nan,
        "energy_pre_peak": fsum(energy[pre]) if energy is not None else nan,
        "energy_peak_stage": fsum(energy[peak]) if energy is not None else nan,
    }
    m["energy_peak_to_pre_ratio"] = ratio(m["energy_peak_stage"], m["energy_pre_peak"])
    return m
