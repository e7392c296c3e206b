"""The tidy tables the comparison figures are drawn from (saved as CSV beside each PNG).

Every table has the columns ``catalogue, series, x, x_right, y, y_std`` (x on the comparison
axis). Tables and their series:

``hits``
    ``hits``: hits per bin (``x`` .. ``x_right``, common bins over the whole loading);
    ``stress`` [Pa] of the catalogue's curve.
``energy``
    ``cum_energy``: cumulative energy at each row (thinned to :data:`MAX_CURVE_POINTS`), in the
    catalogue's energy unit; ``stress``.
``bvalue``
    ``b``: b-value at the midpoint of its window's first and last row, ``y_std`` its standard
    error; ``window``: where each window runs (``x``: its first row, ``x_right``: its last
    row, ``y``: its b-value); ``stress``.
``cumulative``
    ``cum_hits_norm``, ``cum_energy_norm``: normalised cumulative curves on a grid from the
    start of loading to its end; ``cum_hits``: the cumulative count at each row; ``stress``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from aekit.compare.align import Aligned
from aekit.compare.metrics import weighted_cdf

__all__ = ["MAX_CURVE_POINTS", "figure_data", "figure_span"]

#: Most points of a cumulative curve kept for the figure and its CSV.
MAX_CURVE_POINTS = 5000

_COLS = ["catalogue", "series", "x", "x_right", "y", "y_std"]


def _tidy(rows: list[dict[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=_COLS) if rows else pd.DataFrame(columns=_COLS)
    for c in _COLS[2:]:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(np.float64)
    return df


def _series(name: str, series: str, x: np.ndarray, y: np.ndarray,
            x_right: np.ndarray | None = None, y_std: np.ndarray | None = None) -> pd.DataFrame:
    n = len(x)
    nan = np.full(n, np.nan)
    return pd.DataFrame({"catalogue": [name] * n, "series": [series] * n,
                         "x": np.asarray(x, np.float64),
                         "x_right": nan if x_right is None else np.asarray(x_right, np.float64),
                         "y": np.asarray(y, np.float64),
                         "y_std": nan if y_std is None else np.asarray(y_std, np.float64)})


def _concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    return pd.concat(parts, ignore_index=True) if parts else _tidy([])


def _thin(n: int, most: int = MAX_CURVE_POINTS) -> np.ndarray:
    """Row indices of a cumulative curve to keep: all, or ``most`` evenly spaced ranks + last."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.r_[np.linspace(0, n - 1, most).round().astype(np.int64), n - 1])


def figure_span(aligned: list[Aligned]) -> tuple[float, float]:
    """Axis range of the figures: the rows and the whole of every load curve, from 0 (the start
    of loading) on."""
    spans = [(a.x[0], a.x[-1]) for a in aligned]
    spans += [(float(a.curve["x"].min()), float(a.curve["x"].max()))
              for a in aligned if a.curve is not None]
    lo = min(0.0, min(s[0] for s in spans))
    hi = max(s[1] for s in spans)
    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    return float(lo), float(hi)


def _energy_weights(a: Aligned) -> np.ndarray | None:
    if a.energy is None:
        return None
    return np.where(np.isfinite(a.energy), a.energy, 0.0)


def figure_data(aligned: list[Aligned], bins: int, grid: int) -> dict[str, pd.DataFrame]:
    """The four tidy tables (``hits``, ``energy``, ``bvalue``, ``cumulative``)."""
    lo, hi = figure_span(aligned)
    edges = np.linspace(lo, hi, bins + 1)
    fgrid = np.linspace(lo, hi, max(grid, 2 * bins, 200))
    hits, energy, bval, cum = [], [], [], []
    for a in aligned:
        stress = []
        if a.curve is not None:
            stress = [_series(a.name, "stress", a.curve["x"].to_numpy(),
                              a.curve["stress"].to_numpy())]
        counts, _ = np.histogram(a.x, bins=edges)
        hits += [_series(a.name, "hits", edges[:-1], counts, x_right=edges[1:]), *stress]
        w = _energy_weights(a)
        if w is not None:
            keep = _thin(len(w))
            energy.append(_series(a.name, "cum_energy", a.x[keep], np.cumsum(w)[keep]))
        energy += stress
        if a.b is not None and len(a.b):
            std = a.b["b_std"].to_numpy(np.float64) if "b_std" in a.b.columns else None
            bval.append(_series(a.name, "b", a.b["x"].to_numpy(), a.b["b"].to_numpy(),
                                y_std=std))
            # where each window runs: x = its first row, x_right = its last row, y = its b
            bval.append(_series(a.name, "window", a.b["x_first"].to_numpy(),
                                a.b["b"].to_numpy(), x_right=a.b["x_last"].to_numpy()))
        bval += stress
        keep = _thin(len(a.x))
        cum.append(_series(a.name, "cum_hits", a.x[keep], (np.arange(len(a.x)) + 1.0)[keep]))
        cum.append(_series(a.name, "cum_hits_norm", fgrid, weighted_cdf(a.x, None, fgrid)))
        if w is not None and w.sum() > 0:
            cum.append(_series(a.name, "cum_energy_norm", fgrid, weighted_cdf(a.x, w, fgrid)))
        cum += stress
    return {"hits": _concat(hits), "energy": _concat(energy), "bvalue": _concat(bval),
            "cumulative": _concat(cum)}
