"""The demo's report in one self-contained HTML file (``aekit demo`` -> ``report.html``).

Everything is inside the file: the figures as base64 PNG, the tables, the run's settings and the
provenance; it loads nothing from anywhere else, so it opens from disk with no server. The
building blocks (tables, embedded images, the comparison's sections) are those of
:mod:`aekit.compare.report`.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import pandas as pd

from aekit.compare.report import (
    comparison_sections,
    figure_png,
    html_page,
    img_tag,
    provenance_rows,
)

__all__ = ["demo_html", "png_file_tag"]


def png_file_tag(path: Path, alt: str) -> str:
    """An ``<img>`` embedding the PNG file ``path`` (a note where it is missing)."""
    if not path.is_file():
        return f'<p class="note">({html.escape(alt)}: not made)</p>'
    return img_tag(path.read_bytes(), alt)


def _table(df: pd.DataFrame, most: int = 60) -> str:
    shown = df.head(most)
    text = shown.to_html(index=False, float_format=lambda v: f"{v:.4g}", border=0,
                         na_rep="–", escape=True)
    more = f'<p class="note">({len(df) - most} more rows in the CSV)</p>' if len(df) > most \
        else ""
    return text + more


def _lab_sections(folder: Path) -> list[str]:
    out = ["<h2>1. Lab: the built-in recordings re-detected</h2>",
           "<p>Pencil-lead breaks on a steel plate (Vallen AMSY-6) and a handful of hits of an "
           "AEwin system (MISTRAS DTA): aekit's detector with the hardware's own settings, "
           "next to the hardware's hits and features. Not a rock compression test: these "
           "records have no strain axis.</p>",
           "<figure>" + png_file_tag(folder / "lab" / "vallen_waveform.png", "Vallen waveforms")
           + "<figcaption>Every channel of the Vallen record with its threshold and the first "
             "hit aekit detects.</figcaption></figure>"]
    for name, title in (("vallen_hardware_vs_aekit.csv", "Vallen: hardware vs aekit"),
                        ("mistras_hardware_vs_aekit.csv", "MISTRAS DTA: hardware vs aekit")):
        path = folder / "lab" / name
        if path.is_file():
            out += [f"<h3>{html.escape(title)}</h3>", _table(pd.read_csv(path))]
    return out


def _dem_sections(result: Any, history: pd.DataFrame | None) -> list[str]:
    dem = result.summary.get("dem")
    if not dem:
        return ["<h2>2. DEM</h2>", "<p>Skipped (<code>--no-dem</code>).</p>"]
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
                   for k, v in dem.items())
    out = ["<h2>2. DEM: the paper's uniaxial compression test on a small specimen</h2>",
           f"<table>{rows}</table>"]
    if history is not None:
        from aekit.plot.compare import plot_stress_strain

        fig = plot_stress_strain(history, "DEM specimen: axial stress and cumulative cracks")
        out.append(f"<figure>{img_tag(figure_png(fig), 'stress-strain')}<figcaption>Stress-strain"
                   " curve and cumulative bond breaks of the run (dem/history.csv)."
                   "</figcaption></figure>")
    return out


def demo_html(result: Any, comp: Any, history: pd.DataFrame | None) -> str:
    """The demo's HTML report: summary, lab, DEM, comparison, settings and provenance."""
    summary = "".join(f"<li>{html.escape(s)}</li>" for s in result.lines())
    body = ["<h1>aekit demo report</h1>", f"<ul>{summary}</ul>",
            *_lab_sections(Path(result.folder)), *_dem_sections(result, history)]
    if comp is not None:
        body += ["<h2>3. Comparison of the PVBM, MTM and lab catalogues</h2>",
                 *comparison_sections(comp, level=3)]
    settings = result.summary.get("settings", {})
    rows = [[k, v] for k, v in settings.items()]
    rows.append(["wall time of the demo [s]", f"{result.summary.get('wall_s', float('nan')):.1f}"])
    body += ["<h2>Settings and provenance</h2>", "<table>", *[
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
        for k, v in rows + provenance_rows()], "</table>"]
    return html_page("aekit demo report", body)
