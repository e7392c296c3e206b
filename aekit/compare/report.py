"""Reports of a comparison: Markdown (figures linked) and one self-contained HTML file.

The HTML report holds everything in one file: the figures as base64 PNG ``data:`` URIs, the
tables, the comparison's settings, the provenance (inputs with their sizes and SHA-256, the
software versions, when it was made) and what each metric means. It loads no script, style
sheet, font or image from anywhere, so it opens from disk with no server and no network.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import io
import math
import platform
from pathlib import Path
from typing import Any

import numpy as np

from aekit.compare.result import METRIC_UNITS

__all__ = ["to_markdown", "to_html", "METRIC_MEANINGS", "PAIR_MEANINGS", "figure_png"]

FIGURE_TITLES = {
    "hits": "AE hits per bin",
    "energy": "Cumulative energy",
    "bvalue": "b-value (sliding windows, least squares)",
    "cumulative": "Cumulative hits and energy with the stress over the whole loading",
}

#: What each per-catalogue metric means (the report's glossary).
METRIC_MEANINGS: dict[str, str] = {
    "source": "where the rows come from: lab-hardware, detected, pvbm or mtm",
    "n_total": "number of rows (hits or events)",
    "x_basis": "what the axis measures for this catalogue: strain or time",
    "peak_from": "curve: x_peak is at the peak stress of the load curve; end: no curve, "
                 "x_peak is the last row",
    "peak_time": "time of the peak stress (or of the last row)",
    "peak_strain": "axial strain at the peak stress",
    "peak_stress": "peak axial stress of the load curve",
    "peak_x": "axis position x_peak of the peak",
    "n_pre_peak": "rows before the peak stage (x < stage_fraction x_peak)",
    "n_peak_stage": "rows in the peak stage (stage_fraction x_peak <= x <= (1 + post_peak) "
                    "x_peak)",
    "n_post_peak": "rows after the peak stage",
    "peak_to_pre_ratio": "n_peak_stage / n_pre_peak",
    "energy_unit": "unit of the energy column",
    "energy_kind": "what the energy measures: electrical (sensor signal), kinetic (PVBM "
                   "particle), radiated (MTM source) or signal",
    "energy_total": "sum of the energy column",
    "energy_pre_peak": "energy of the pre-peak rows",
    "energy_peak_stage": "energy of the peak-stage rows",
    "energy_peak_to_pre_ratio": "energy_peak_stage / energy_pre_peak",
    "first_x": "axis position of the first row",
    "onset_x": "axis position where the cumulative count reaches onset_fraction of the rows",
    "onset_norm": "onset_x / x_peak",
    "b_windows": "number of sliding windows with a b-value",
    "b_min": "smallest b-value of the windows",
    "b_max": "largest b-value of the windows",
    "b_range": "b_max - b_min",
    "b_drop_start": "axis position where the last b-value drop (>= b_drop, zig-zag filter) "
                    "starts",
    "b_drop_end": "axis position where the last b-value drop ends",
    "b_drop_size": "b-value at the drop's start minus at its end",
    "b_drop_start_norm": "b_drop_start / x_peak (1 = at the peak)",
    "b_note": "why there is no b-value, if so",
    "n_ratio_to_ref": "n_total / n_total of the reference catalogue",
    "energy_ratio_to_ref": "energy_total / that of the reference; only for the same energy "
                           "kind and unit, else empty",
    "spearman_hits_to_ref": "Spearman rank correlation of the normalised cumulative hit "
                            "curves (this and the reference) on a common grid",
    "ks_hits_to_ref": "Kolmogorov-Smirnov distance of the hit distributions along the axis "
                      "(0 = identical, 1 = disjoint)",
    "spearman_energy_to_ref": "as spearman_hits_to_ref, each row weighted by its energy "
                              "(shape only: any energy kind)",
    "ks_energy_to_ref": "as ks_hits_to_ref, energy-weighted (shape only: any energy kind)",
    "spearman_rate_hits_to_ref": "Spearman correlation of the hits per bin on the common bins",
    "spearman_rate_energy_to_ref": "Spearman correlation of the energy per bin on the common "
                                   "bins",
}

#: What each pair metric means.
PAIR_MEANINGS: dict[str, str] = {
    "hits_ratio": "rows of the first / rows of the second",
    "pre_peak_ratio": "pre-peak rows, first / second",
    "peak_stage_ratio": "peak-stage rows, first / second",
    "energy_ratio": "total energy, first / second; only for the same energy kind and unit",
    "energy_note": "why the energies are not divided, if so",
    "spearman_hits": "Spearman correlation of the normalised cumulative hit curves",
    "ks_hits": "Kolmogorov-Smirnov distance of the hit distributions (0 = identical)",
    "spearman_energy": "Spearman correlation of the normalised cumulative energy curves",
    "ks_energy": "Kolmogorov-Smirnov distance of the energy-weighted distributions",
    "spearman_rate_hits": "Spearman correlation of the hits per bin",
    "spearman_rate_energy": "Spearman correlation of the energy per bin",
}


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            return "–"
        return f"{float(v):.4g}"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def _unit(comp, col: str) -> str:
    unit = METRIC_UNITS.get(col, "-")
    return comp.x_unit if unit == "x" else "energy unit" if unit == "E" else unit


def _input_rows(comp) -> list[list[Any]]:
    rows = []
    for name in comp.names:
        info = comp.sources.get(name, {})
        m = comp.metrics.loc[name]
        rows.append([name, m["source"], int(m["n_total"]), m["energy_unit"] or "none",
                     m.get("energy_kind") or "none", m["x_basis"], m["peak_from"],
                     ", ".join(info.get("files", [])) or "–"])
    return rows


_INPUT_HEADER = ["name", "source", "rows", "energy unit", "energy kind", "axis basis",
                 "peak from", "files"]


def _definitions(comp) -> list[str]:
    s = comp.settings
    return [
        "x_peak: axis position of the peak stress of the catalogue's curve; without a curve, "
        "of its last row (`peak_from = end`: no stages are shaded on its panels).",
        f"pre-peak stage: x < {s['stage_fraction']:g} x_peak; peak stage: "
        f"{s['stage_fraction']:g} x_peak <= x <= {1 + s['post_peak']:g} x_peak; post-peak: "
        "after it.",
        f"onset: x where the cumulative count reaches {100 * s['onset_fraction']:g} % of the "
        "rows.",
        f"b-value: least squares (the paper's estimator) in windows of {s['bvalue_window']} "
        "rows; each point sits at the midpoint of its window's first and last row, the bar "
        "under it spans the window.",
        f"last b-value drop: last downswing of at least {s['b_drop']:g} in b (zig-zag filter); "
        "`b_drop_start_norm` = its start / x_peak (1 = at the peak).",
        "spearman_*: Spearman rank correlation of the normalised cumulative curves on a common "
        f"grid of {s['grid']} points over the rows' joint range; ks_*: Kolmogorov-Smirnov "
        "distance of the normalised cumulative distributions (0 = identical).",
        f"spearman_rate_*: Spearman correlation of the hits (energy) per bin on {s['bins']} "
        "common bins.",
        "energy ratios: only between catalogues with the same energy kind and the same stated "
        "unit; energies of different kinds (electrical at the sensor, PVBM kinetic, MTM "
        "radiated) are compared by the shape of their curves only, never divided.",
    ]


# ---------------------------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------------------------
def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v).replace("|", "\\|") for v in r) + " |" for r in rows]
    return "\n".join(lines)


def to_markdown(comp, format: str = "png") -> str:
    """The Markdown report of a :class:`~aekit.compare.Comparison` (figures linked)."""
    s = comp.settings
    out = ["# AE catalogue comparison", "",
           f"Axis: **{comp.x}** ({comp.x_label}; values in tables in [{comp.x_unit}]). "
           f"Reference catalogue: **{comp.reference}**. Stages: pre-peak x < "
           f"{s['stage_fraction']:g} x_peak; peak stage up to {1 + s['post_peak']:g} x_peak. "
           f"b-values: least squares, windows of {s['bvalue_window']} rows. A self-contained "
           "version with the figures embedded: [report.html](report.html).", "",
           "## Inputs", "", _md_table(_INPUT_HEADER, _input_rows(comp)), "",
           "## Metrics per catalogue", ""]
    rows = [[f"`{col}`", _unit(comp, col), *[comp.metrics.loc[n, col] for n in comp.names]]
            for col in comp.metrics.columns]
    out += [_md_table(["metric", "unit", *comp.names], rows), ""]
    if len(comp.pairs):
        out += ["## Ratios and similarity between catalogues", "",
                "Ratios are first / second of each pair.", ""]
        rows = [[f"`{c}`", *[comp.pairs.loc[p, c] for p in comp.pairs.index]]
                for c in comp.pairs.columns if c not in ("a", "b")]
        out += [_md_table(["metric", *comp.pairs.index], rows), ""]
    out += ["## Figures", ""]
    for name in comp.data:
        out += [f"### {FIGURE_TITLES.get(name, name)}", "", f"![{name}]({name}.{format})", "",
                f"Data: [{name}.csv]({name}.csv)", ""]
    out += ["## Definitions", "", *[f"- {d}" for d in _definitions(comp)], ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1100px;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.9em;color:#444}code{background:#f5f5f5;padding:0 .2em}
.note{color:#555;font-size:.9em}
"""


def _h(v: Any) -> str:
    return html.escape(_fmt(v))


def _html_table(header: list[str], rows: list[list[Any]]) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for r in rows:
        cells = []
        for v in r:
            num = isinstance(v, (int, float, np.integer, np.floating)) and \
                not isinstance(v, (bool, np.bool_))
            cells.append(f'<td class="num">{_h(v)}</td>' if num else f"<td>{_h(v)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def figure_png(fig, dpi: int = 110) -> bytes:
    """A matplotlib Figure as PNG bytes (Agg canvas, no file)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def img_tag(png: bytes, alt: str) -> str:
    """An ``<img>`` with the PNG embedded as a base64 ``data:`` URI."""
    data = base64.b64encode(png).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


#: Input files up to this size get their SHA-256 in the provenance table.
MAX_HASH_BYTES = 256 * 2**20


def _file_row(f: str) -> list[Any]:
    p = Path(f)
    if not p.is_file():
        return [f, "–", "(not found now)"]
    if p.stat().st_size > MAX_HASH_BYTES:
        return [f, p.stat().st_size, f"(not hashed: over {MAX_HASH_BYTES // 2**20} MiB)"]
    h = hashlib.sha256()
    with open(p, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return [f, p.stat().st_size, h.hexdigest()]


def provenance_rows() -> list[list[Any]]:
    """Software versions and the time the report was made."""
    import matplotlib
    import pandas as pd

    import aekit

    when = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    return [["made", when], ["aekit", aekit.__version__], ["python", platform.python_version()],
            ["numpy", np.__version__], ["pandas", pd.__version__],
            ["matplotlib", matplotlib.__version__], ["platform", platform.platform()]]


def html_page(title: str, body: list[str]) -> str:
    """A complete HTML document around ``body`` (inline style, no external resource)."""
    return "\n".join(["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
                      '<meta name="viewport" content="width=device-width, initial-scale=1">',
                      f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style>",
                      "</head>", "<body>", *body, "</body>", "</html>", ""])


def comparison_sections(comp, dpi: int = 110, level: int = 2) -> list[str]:
    """The HTML body parts of a comparison (used by :func:`to_html` and the demo report)."""
    h = f"h{level}"
    s = comp.settings
    out = [f"<p>Axis: <b>{html.escape(comp.x)}</b> ({html.escape(comp.x_label)}; values in "
           f"the tables in [{html.escape(comp.x_unit)}]). Reference catalogue: "
           f"<b>{html.escape(comp.reference)}</b>.</p>",
           f"<{h}>Inputs</{h}>", _html_table(_INPUT_HEADER, _input_rows(comp))]
    out += [f"<{h}>Figures</{h}>"]
    for name, fig in comp.figures.items():
        title = FIGURE_TITLES.get(name, name)
        out.append(f"<figure>{img_tag(figure_png(fig, dpi), title)}<figcaption>{html.escape(title)}"
                   f" (data: <code>{name}.csv</code>)</figcaption></figure>")
    out += [f"<{h}>Metrics per catalogue</{h}>", _html_table(
        ["metric", "unit", *comp.names, "meaning"],
        [[col, _unit(comp, col), *[comp.metrics.loc[n, col] for n in comp.names],
          METRIC_MEANINGS.get(col, "")] for col in comp.metrics.columns])]
    if len(comp.pairs):
        out += [f"<{h}>Ratios and similarity between catalogues</{h}>",
                "<p>Ratios are first / second of each pair.</p>", _html_table(
                    ["metric", *comp.pairs.index, "meaning"],
                    [[c, *[comp.pairs.loc[p, c] for p in comp.pairs.index],
                      PAIR_MEANINGS.get(c, "")] for c in comp.pairs.columns
                     if c not in ("a", "b")])]
    shown = dict(s)
    if shown.get("bvalue_step") is None:
        shown["bvalue_step"] = f"{max(1, int(s['bvalue_window']) // 5)} (window // 5)"
    out += [f"<{h}>Settings</{h}>", _html_table(["setting", "value"],
                                                 [[k, v] for k, v in shown.items()])]
    out += [f"<{h}>Definitions</{h}>", "<ul>",
            *[f"<li>{html.escape(d).replace('`', '')}</li>" for d in _definitions(comp)],
            "</ul>"]
    files = sorted({f for info in comp.sources.values() for f in info.get("files", [])})
    out += [f"<{h}>Provenance</{h}>", _html_table(["item", "value"], provenance_rows())]
    if files:
        out += ["<p>Input files:</p>",
                _html_table(["file", "bytes", "SHA-256"], [_file_row(f) for f in files])]
    for name, cat in comp.catalogues.items():
        st = cat.attrs.get("settings") or {}
        if st:
            text = html.escape(_short(st))
            out.append(f'<p class="note"><b>{html.escape(name)}</b> settings: {text}</p>')
    return out


def _short(obj: Any, most: int = 600) -> str:
    import json

    text = json.dumps(obj, default=str, sort_keys=True)
    return text if len(text) <= most else text[:most] + " ..."


def to_html(comp, dpi: int = 110) -> str:
    """The self-contained HTML report of a :class:`~aekit.compare.Comparison`.

    Examples
    --------
    >>> import numpy as np
    >>> from aekit.catalogue import make_catalogue
    >>> from aekit.compare import compare
    >>> cat = make_catalogue({"time": np.arange(1.0, 21.0)}, source="mtm")
    >>> page = to_html(compare({"mtm": cat}, x="time", bvalue=False), dpi=30)
    >>> page.startswith("<!DOCTYPE html>"), page.count('src="data:image/png;base64,')
    (True, 4)
    >>> "http" in page.replace("http-equiv", "")
    False
    """
    body = ["<h1>AE catalogue comparison</h1>", *comparison_sections(comp, dpi)]
    return html_page("AE catalogue comparison", body)
