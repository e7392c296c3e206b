"""b-value glue: sliding-window b-values of a catalogue on the comparison axis, and their metrics.

The estimator is the source paper's least squares (:func:`aekit.stats.bvalue` with
``method="lsq"``) in windows of a fixed number of rows; each window's position on the axis is
that of its centre row (``x``), and ``x_first`` / ``x_last`` are its first and last rows, so a
figure can show where in its window a point sits.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from aekit.compare.align import Aligned
from aekit.compare.metrics import last_drop
from aekit.errors import AEKitError

__all__ = ["CONTINUOUS_FMD_BIN", "add_bvalues", "bvalue_metrics"]

#: Magnitude interval of the least-squares b-value fit for continuous magnitudes (that of 1 dB
#: hardware amplitudes, ``A_dB / 20``).
CONTINUOUS_FMD_BIN = 0.05


def _on_axis(al: Aligned, times: np.ndarray, x: str) -> np.ndarray:
    """Map times through the rows' (time, basis) pairs onto the comparison axis."""
    cat = al.cat
    t = pd.to_numeric(cat["time"]).to_numpy(np.float64)
    src = t if al.basis == "time" else cat["strain"].to_numpy(np.float64)
    o = np.argsort(t, kind="stable")
    base = np.interp(times, t[o], src[o])
    return base / al.peak_basis if x == "normalised" else base


def add_bvalues(al: Aligned, x: str, window: int, step: int | None) -> None:
    """Sliding-window b-values (LSQ, the source paper's estimator) on the comparison axis.

    Sets ``al.b`` (the window table with ``x``: the midpoint of the window's first and last row
    on the axis, ``x_first`` and ``x_last``) or ``al.b_note`` (why there is none).
    """
    cat = al.cat
    if "magnitude" not in cat.columns:
        al.b_note = "no magnitude or amplitude_db column"
        return
    mags = pd.to_numeric(cat["magnitude"], errors="coerce").to_numpy(np.float64)
    n_ok = int(np.isfinite(mags).sum())
    if n_ok < window:
        al.b_note = f"{n_ok} magnitudes < window {window}"
        return
    from aekit.stats import bvalue, infer_delta_m

    sub = cat[np.isfinite(mags)]
    kw: dict[str, Any] = {"method": "lsq", "window": window,
                          "stride": max(1, window // 5) if step is None else step}
    if infer_delta_m(sub["magnitude"].to_numpy(np.float64)) == 0:
        # continuous magnitudes (Mw, log10 A/A_ref): the LSQ fit needs a histogram interval;
        # use the lab's 1 dB = 0.05 so that all catalogues are fitted alike
        kw["fmd_bin"] = CONTINUOUS_FMD_BIN
    try:
        res = pd.DataFrame(bvalue(sub, **kw)).reset_index(drop=True)
    except AEKitError as exc:  # e.g. magnitudes off any bin grid: keep the other metrics
        al.b_note = f"b-value failed: {exc}"
        return
    if al.basis in res.columns:
        base = pd.to_numeric(res[al.basis], errors="coerce").to_numpy(np.float64)
        res["x"] = base / al.peak_basis if x == "normalised" else base
    else:  # map the window-centre times through the rows' (time, basis) pairs
        res["x"] = _on_axis(al, pd.to_numeric(res["time"]).to_numpy(np.float64), x)
    # first and last row of each window (start/stop: row positions in time order, half-open)
    t_sorted = np.sort(pd.to_numeric(sub["time"]).to_numpy(np.float64), kind="stable")
    start = res["start"].to_numpy(np.int64)
    stop = res["stop"].to_numpy(np.int64) - 1
    res["x_first"] = _on_axis(al, t_sorted[start], x)
    res["x_last"] = _on_axis(al, t_sorted[stop], x)
    al.b = res
    if not np.any(np.isfinite(res["b"].to_numpy(np.float64))):
        al.b_note = "no window gave a b-value"


def bvalue_metrics(al: Aligned, b_drop: float) -> dict[str, Any]:
    """The ``b_*`` metrics of one catalogue: windows, range and the last drop."""
    bx = np.array([])
    bb = np.array([])
    if al.b is not None:
        bb = al.b["b"].to_numpy(np.float64)
        bx = al.b["x"].to_numpy(np.float64)
        ok = np.isfinite(bb) & np.isfinite(bx)
        bx, bb = bx[ok], bb[ok]
        o = np.argsort(bx, kind="stable")
        bx, bb = bx[o], bb[o]
    nan = float("nan")
    m: dict[str, Any] = {"b_windows": int(bb.size),
                         "b_min": float(bb.min()) if bb.size else nan,
                         "b_max": float(bb.max()) if bb.size else nan}
    m["b_range"] = m["b_max"] - m["b_min"]
    d0, d1, v0, v1 = last_drop(bx, bb, b_drop) if bb.size else (nan,) * 4
    m["b_drop_start"], m["b_drop_end"], m["b_drop_size"] = d0, d1, v0 - v1
    m["b_drop_start_norm"] = d0 / al.peak_x
    m["b_note"] = al.b_note
    return m
