"""The comparison itself: :func:`compare` checks the inputs, aligns every catalogue on the axis,
computes the per-catalogue metrics and the pair metrics and assembles a :class:`Comparison`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from aekit.compare.align import Aligned, align, energy_note
from aekit.compare.bvalues import add_bvalues, bvalue_metrics
from aekit.compare.curves import check_curve
from aekit.compare.figdata import figure_data
from aekit.compare.metrics import ks_distance, onset, rank_corr, ratio, spearman_on_grid
from aekit.compare.result import Comparison
from aekit.compare.stages import stage_metrics
from aekit.errors import ParameterError

__all__ = ["compare", "X_AXES"]

#: Accepted values of ``compare(x=...)``.
X_AXES = ("strain", "time", "normalised")

PAIR_COLUMNS = ["a", "b", "hits_ratio", "pre_peak_ratio", "peak_stage_ratio", "energy_ratio",
                "energy_note", "spearman_hits", "ks_hits", "spearman_energy", "ks_energy",
                "spearman_rate_hits", "spearman_rate_energy"]


def compare(catalogues: Mapping[str, Any], curves: Mapping[str, pd.DataFrame] | None = None,
            x: str = "strain", *, reference: str | None = None, stage_fraction: float = 0.7,
            post_peak: float = 0.05, onset_fraction: float = 0.01, bins: int = 50,
            grid: int = 200, bvalue: bool = True, bvalue_window: int = 50,
            bvalue_step: int | None = None, b_drop: float = 0.2) -> Comparison:
    """Compare AE catalogues side by side on a common axis.

    Parameters
    ----------
    catalogues : mapping of str -> Catalogue
        Name -> catalogue (at least ``time``; optionally ``strain``, ``energy``, ``magnitude``
        or ``amplitude_db`` for b-values). Order is kept in tables and figures.
    curves : mapping of str -> DataFrame, optional
        Name -> stress-strain history of that catalogue's test: columns ``time`` [s],
        ``stress`` [Pa, compression positive] and optionally ``strain`` [-] (as a DEM run writes
        it, or a lab load curve read with :func:`read_curve`). Where a catalogue lacks strain,
        it is interpolated from the curve at each row's time (``numpy.interp``: times outside the
        curve take its end values).
    x : {"strain", "time", "normalised"}
        The common axis. ``"normalised"``: strain where the catalogue has it (else time) divided
        by its value at the peak stress of the curve, or at the catalogue's last row if there is
        no curve (peak = 1).
    reference : str, optional
        Catalogue the ``*_to_ref`` metric columns compare against (default: the first).
    stage_fraction, post_peak : float
        Stage boundaries (see the module docstring): pre-peak ``x < stage_fraction * x_peak``;
        peak stage up to ``(1 + post_peak) * x_peak``.
    onset_fraction : float
        Fraction of the rows at which the onset of AE activity is read.
    bins : int
        Number of bins of the hit histograms (common edges for all catalogues).
    grid : int
        Points of the common grid of the Spearman scores.
    bvalue : bool
        Compute sliding b-values (``aekit.stats.bvalue(cat, method="lsq", window=...)``).
    bvalue_window, bvalue_step : int
        Rows per window and rows between window starts (default ``bvalue_window // 5``).
    b_drop : float
        Smallest b-value downswing counted as a drop.

    Returns
    -------
    Comparison

    Raises
    ------
    ParameterError
        Unknown axis, a catalogue without time (or without strain for ``x="strain"``), an empty
        catalogue, a curve without time/stress, a curve for an unknown name.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from aekit.catalogue import make_catalogue
    >>> curve = pd.DataFrame({"time": [0.0, 10.0, 12.0], "strain": [0.0, 0.005, 0.006],
    ...                       "stress": [0.0, 150e6, 60e6]})
    >>> cat = make_catalogue({"time": [1.0, 5.0, 8.0, 9.0, 10.0, 11.0]}, source="mtm")
    >>> comp = compare({"mtm": cat}, curves={"mtm": curve}, bvalue=False)
    >>> float(comp.metrics.loc["mtm", "peak_x"])
    0.005
    >>> comp.metrics.loc["mtm", ["n_pre_peak", "n_peak_stage", "n_post_peak"]].tolist()
    [2, 3, 1]
    """
    names = _check_inputs(catalogues, curves, x, reference, bins, grid, bvalue_window,
                          stage_fraction, post_peak, onset_fraction, b_drop)
    curves = dict(curves or {})
    reference = names[0] if reference is None else reference
    aligned: list[Aligned] = []
    for key, cat in catalogues.items():
        name = str(key)
        curve = check_curve(curves[key], name) if key in curves else None
        al = align(name, cat, curve, x)
        if bvalue:
            add_bvalues(al, x, bvalue_window, bvalue_step)
        else:
            al.b_note = "not computed"
        aligned.append(al)
    rows = {a.name: _catalogue_metrics(a, stage_fraction, post_peak, onset_fraction, b_drop)
            for a in aligned}

    # similarity and ratios between catalogues, on a grid and bins over the rows' joint range
    lo = min(float(a.x[0]) for a in aligned)
    hi = max(float(a.x[-1]) for a in aligned)
    common = np.linspace(lo, hi, grid) if hi > lo else np.array([lo - 1.0, lo, lo + 1.0])
    edges = np.linspace(lo, hi, bins + 1) if hi > lo else np.array([lo - 0.5, lo + 0.5])
    ref = next(a for a in aligned if a.name == reference)
    for a in aligned:
        p = _pair(a, ref, rows, common, edges)
        rows[a.name].update({f"{k}_to_ref": p[k] for k in (
            "spearman_hits", "ks_hits", "spearman_energy", "ks_energy", "spearman_rate_hits",
            "spearman_rate_energy")})
        rows[a.name]["n_ratio_to_ref"] = p["hits_ratio"]
        rows[a.name]["energy_ratio_to_ref"] = p["energy_ratio"]
    metrics = pd.DataFrame.from_dict(rows, orient="index")
    metrics.index.name = "catalogue"
    pair_rows = {f"{a.name}/{b.name}": _pair(a, b, rows, common, edges)
                 for i, a in enumerate(aligned) for b in aligned[i + 1:]}
    pairs = pd.DataFrame.from_dict(pair_rows, orient="index", columns=PAIR_COLUMNS) \
        if pair_rows else pd.DataFrame(columns=PAIR_COLUMNS)
    pairs.index.name = "pair"

    settings = {"stage_fraction": stage_fraction, "post_peak": post_peak,
                "onset_fraction": onset_fraction, "bins": bins, "grid": grid,
                "bvalue": bvalue, "bvalue_window": bvalue_window, "bvalue_step": bvalue_step,
                "b_drop": b_drop}
    sources = {a.name: {"files": list(a.cat.attrs.get("files", []) or []),
                        "peak_x": a.peak_x, "peak_from": a.peak_from,
                        "peak_stage": (stage_fraction * a.peak_x, (1 + post_peak) * a.peak_x)}
               for a in aligned}
    return Comparison(metrics=metrics, pairs=pairs, data=figure_data(aligned, bins, grid), x=x,
                      reference=reference, settings=settings, sources=sources,
                      catalogues={a.name: a.cat for a in aligned},
                      positions={a.name: a.x for a in aligned},
                      bvalues={a.name: a.b for a in aligned if a.b is not None})


def _check_inputs(catalogues: Any, curves: Any, x: str, reference: str | None, bins: Any,
                  grid: Any, bvalue_window: Any, stage_fraction: float, post_peak: float,
                  onset_fraction: float, b_drop: float) -> list[str]:
    """Raise a ParameterError naming the first bad argument; returns the catalogue names."""
    if x not in X_AXES:
        raise ParameterError("x", x, f"must be one of {X_AXES}")
    if not isinstance(catalogues, Mapping) or not catalogues:
        raise ParameterError("catalogues", type(catalogues).__name__,
                             "give a non-empty dict of name -> Catalogue")
    names = [str(k) for k in catalogues]
    if len(set(names)) != len(names):
        raise ParameterError("catalogues", names, "names must be unique")
    unknown = [k for k in dict(curves or {}) if k not in catalogues]
    if unknown:
        raise ParameterError("curves", unknown, f"no catalogue of that name (have {names})")
    if reference is not None and reference not in names:
        raise ParameterError("reference", reference, f"must be one of {names}")
    for nm, v, ok in (("bins", bins, isinstance(bins, int) and bins >= 1),
                      ("grid", grid, isinstance(grid, int) and grid >= 2),
                      ("bvalue_window", bvalue_window,
                       isinstance(bvalue_window, int) and bvalue_window >= 2)):
        if not ok:
            raise ParameterError(nm, v, "must be an integer >= " + ("1" if nm == "bins" else "2"))
    for nm, v, ok, why in (
            ("stage_fraction", stage_fraction, 0 < stage_fraction <= 1, "must be in (0, 1]"),
            ("post_peak", post_peak, post_peak >= 0, "must be >= 0"),
            ("onset_fraction", onset_fraction, 0 <= onset_fraction <= 1, "must be in [0, 1]"),
            ("b_drop", b_drop, b_drop > 0, "must be > 0")):
        if not ok:
            raise ParameterError(nm, v, why)
    return names


def _catalogue_metrics(a: Aligned, stage_fraction: float, post_peak: float,
                       onset_fraction: float, b_drop: float) -> dict[str, Any]:
    """The per-catalogue metrics (one row of ``Comparison.metrics``, before the *_to_ref)."""
    m: dict[str, Any] = {
        "source": a.cat.attrs.get("source"), "n_total": len(a.x), "x_basis": a.basis,
        "peak_from": a.peak_from, "peak_time": a.peak_time, "peak_strain": a.peak_strain,
        "peak_stress": a.peak_stress, "peak_x": a.peak_x}
    stages = stage_metrics(a.x, a.peak_x, a.energy, stage_fraction, post_peak)
    m.update({k: stages[k] for k in ("n_pre_peak", "n_peak_stage", "n_post_peak",
                                      "peak_to_pre_ratio")})
    m["energy_unit"] = a.energy_unit
    m["energy_kind"] = a.energy_kind
    m.update({k: stages[k] for k in ("energy_total", "energy_pre_peak", "energy_peak_stage",
                                      "energy_peak_to_pre_ratio")})
    m["first_x"] = float(a.x[0])
    m["onset_x"] = onset(a.x, onset_fraction)
    m["onset_norm"] = m["onset_x"] / a.peak_x
    m.update(bvalue_metrics(a, b_drop))
    return m


def _weights(a: Aligned) -> np.ndarray | None:
    if a.energy is None:
        return None
    w = np.where(np.isfinite(a.energy), a.energy, 0.0)
    return w if w.sum() > 0 else None


def _pair(a: Aligned, b: Aligned, rows: dict[str, dict[str, Any]], common: np.ndarray,
          edges: np.ndarray) -> dict[str, Any]:
    """Ratios (first / second) and similarity scores of two aligned catalogues."""
    ma, mb = rows[a.name], rows[b.name]
    note = energy_note(a, b)
    wa, wb = _weights(a), _weights(b)
    both_e = wa is not None and wb is not None
    nan = float("nan")
    return {
        "a": a.name, "b": b.name,
        "hits_ratio": ratio(ma["n_total"], mb["n_total"]),
        "pre_peak_ratio": ratio(ma["n_pre_peak"], mb["n_pre_peak"]),
        "peak_stage_ratio": ratio(ma["n_peak_stage"], mb["n_peak_stage"]),
        "energy_ratio": nan if note else ratio(ma["energy_total"], mb["energy_total"]),
        "energy_note": note,
        "spearman_hits": spearman_on_grid(a.x, b.x, common),
        "ks_hits": ks_distance(a.x, b.x),
        "spearman_energy": spearman_on_grid(a.x, b.x, common, wa, wb) if both_e else nan,
        "ks_energy": ks_distance(a.x, b.x, wa, wb) if both_e else nan,
        "spearman_rate_hits": rank_corr(np.histogram(a.x, edges)[0],
                                        np.histogram(b.x, edges)[0]),
        "spearman_rate_energy": rank_corr(np.histogram(a.x, edges, weights=wa)[0],
                                          np.histogram(b.x, edges, weights=wb)[0])
        if both_e else nan,
    }
