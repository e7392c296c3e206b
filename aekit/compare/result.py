"""The result of a comparison: :class:`Comparison` (tables, figure data, figures, saving)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue
from aekit.errors import ParameterError
from aekit.utils import atomic_write

__all__ = ["Comparison", "METRIC_UNITS", "FIGURE_FORMATS"]

#: Units of the per-catalogue metric columns (``"x"``: the comparison axis unit, ``"E"``: the
#: catalogue's energy unit).
METRIC_UNITS: dict[str, str] = {
    "source": "-", "n_total": "-", "x_basis": "-", "peak_from": "-",
    "peak_time": "s", "peak_strain": "-", "peak_stress": "Pa", "peak_x": "x",
    "n_pre_peak": "-", "n_peak_stage": "-", "n_post_peak": "-", "peak_to_pre_ratio": "-",
    "energy_unit": "-", "energy_kind": "-", "energy_total": "E", "energy_pre_peak": "E",
    "energy_peak_stage": "E", "energy_peak_to_pre_ratio": "-",
    "first_x": "x", "onset_x": "x", "onset_norm": "-",
    "b_windows": "-", "b_min": "-", "b_max": "-", "b_range": "-",
    "b_drop_start": "x", "b_drop_end": "x", "b_drop_size": "-", "b_drop_start_norm": "-",
    "b_note": "-",
    "n_ratio_to_ref": "-", "energy_ratio_to_ref": "-",
    "spearman_hits_to_ref": "-", "ks_hits_to_ref": "-",
    "spearman_energy_to_ref": "-", "ks_energy_to_ref": "-",
    "spearman_rate_hits_to_ref": "-", "spearman_rate_energy_to_ref": "-",
}

#: Figure file formats :meth:`Comparison.save` writes (matplotlib's Agg and vector backends).
FIGURE_FORMATS = ("png", "svg", "pdf")


@dataclass
class Comparison:
    """Result of :func:`compare`: metrics, the data behind each figure, the figures.

    Attributes
    ----------
    metrics : pandas.DataFrame
        One row per catalogue (index: its name); columns in :data:`METRIC_UNITS` (counts per
        stage, energies, onset, b-value range and last drop, ratios and similarity to the
        reference catalogue).
    pairs : pandas.DataFrame
        One row per pair ``"a/b"`` (every pair, in input order): ratios ``a / b`` of counts per
        stage and of total energy, and the similarity scores.
    data : dict of str -> pandas.DataFrame
        Tidy tables that the figures are drawn from (``hits``, ``energy``, ``bvalue``,
        ``cumulative``), columns ``catalogue, series, x, x_right, y, y_std``.
    x : str
        The comparison axis (``"strain"``, ``"time"`` or ``"normalised"``).
    reference : str
        The catalogue that ``*_to_ref`` columns compare against.
    settings : dict
        Parameters of the comparison.
    catalogues : dict of str -> Catalogue
        The inputs as compared: rows in axis order, ``strain`` filled in from the curve where it
        was missing, ``magnitude`` from ``amplitude_db / 20`` where it was missing.
    positions : dict of str -> numpy.ndarray
        Axis position of each row of ``catalogues[name]``.
    bvalues : dict of str -> pandas.DataFrame
        The b-value window tables (from :func:`aekit.stats.bvalue`) with the window centre on
        the axis in column ``x``.
    """

    metrics: pd.DataFrame
    pairs: pd.DataFrame
    data: dict[str, pd.DataFrame]
    x: str
    reference: str
    settings: dict[str, Any]
    catalogues: dict[str, Catalogue] = field(default_factory=dict)
    positions: dict[str, np.ndarray] = field(default_factory=dict)
    bvalues: dict[str, pd.DataFrame] = field(default_factory=dict)
    sources: dict[str, dict[str, Any]] = field(default_factory=dict)
    _figures: dict[str, Any] | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return (f"Comparison(x={self.x!r}, catalogues={self.names}, "
                f"reference={self.reference!r}, figures={list(self.data)})")

    @property
    def names(self) -> list[str]:
        """Catalogue names in input order."""
        return list(self.metrics.index)

    @property
    def x_label(self) -> str:
        """Axis label with unit, as used on the figures."""
        if self.x == "strain":
            return "axial strain [%]"
        if self.x == "time":
            return "time [s]"
        bases = {str(b) for b in self.metrics["x_basis"]}
        what = "strain" if bases == {"strain"} else "time" if bases == {"time"} else \
            "strain or time"
        return f"{what} / value at peak stress [-]"

    @property
    def x_unit(self) -> str:
        """Unit of the axis values in :attr:`metrics` and :attr:`data` (strain as a fraction)."""
        return {"strain": "-", "time": "s"}.get(self.x, "-")

    @property
    def figures(self) -> dict[str, Any]:
        """Figures by name (matplotlib ``Figure`` objects, drawn on first access)."""
        if self._figures is None:
            from aekit.plot.compare import plot_comparison

            self._figures = plot_comparison(self)
        return self._figures

    def save(self, folder: str | os.PathLike, dpi: int = 110, format: str = "png",
             html: bool = True) -> Path:
        """Write the report folder; every file atomically.

        ``<name>.<format>`` beside ``<name>.csv`` (the data it was drawn from) for each figure,
        ``metrics.csv``, ``pairs.csv``, ``report.md`` (figures linked) and, with ``html``,
        ``report.html``: one self-contained file (figures embedded as PNG, tables, settings,
        provenance and what each metric means) that opens from disk in any browser.

        Parameters
        ----------
        folder : str or os.PathLike
            Created if needed; files of the same names are replaced.
        dpi : int
            Resolution of the raster figures (PNG, and the PNGs embedded in the HTML).
        format : {"png", "svg", "pdf"}
            File format of the figures beside the CSV data.
        html : bool
            Also write ``report.html``.

        Returns
        -------
        pathlib.Path
            The path of ``report.md``.
        """
        from aekit.compare.report import to_html

        if format not in FIGURE_FORMATS:
            raise ParameterError("format", format, f"must be one of {FIGURE_FORMATS}")
        if not (isinstance(dpi, (int, np.integer)) and 20 <= dpi <= 1200):
            raise ParameterError("dpi", dpi, "must be an integer from 20 to 1200")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, fig in self.figures.items():
            table = self.data.get(name)
            if table is not None:
                _write(folder / f"{name}.csv",
                       lambda tmp, t=table: t.to_csv(tmp, index=False, float_format="%.10g"))
            _write(folder / f"{name}.{format}",
                   lambda tmp, f=fig: f.savefig(tmp, format=format, dpi=dpi))
        _write(folder / "metrics.csv", lambda tmp: self.metrics.to_csv(
            tmp, index_label="catalogue", float_format="%.10g"))
        _write(folder / "pairs.csv", lambda tmp: self.pairs.to_csv(
            tmp, index_label="pair", float_format="%.10g"))
        report = folder / "report.md"
        _write(report, lambda tmp: tmp.write_text(self.to_markdown(format), encoding="utf-8"))
        if html:
            _write(folder / "report.html",
                   lambda tmp: tmp.write_text(to_html(self, dpi=dpi), encoding="utf-8"))
        return report

    def to_markdown(self, format: str = "png") -> str:
        """The Markdown report (as written by :meth:`save`; figures linked as ``name.format``)."""
        from aekit.compare.report import to_markdown

        return to_markdown(self, format)

    def to_html(self, dpi: int = 110) -> str:
        """The self-contained HTML report (as written by :meth:`save`)."""
        from aekit.compare.report import to_html

        return to_html(self, dpi=dpi)


def _write(path: Path, writer: Any) -> None:
    """Write one report file atomically."""
    with atomic_write(path) as tmp:
        writer(tmp)
