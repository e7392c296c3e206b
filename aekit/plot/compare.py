"""Figures of a catalogue comparison (:class:`aekit.compare.Comparison`).

Every figure is drawn only from the tidy tables in ``Comparison.data`` (the CSV files saved beside
the PNGs), so a figure can be redrawn from its CSV. Figures are plain ``matplotlib.figure.Figure``
objects (no pyplot state; saved with the Agg canvas). All panels of a figure share the x range
(the whole loading, from its start to the end of the longest curve), the y range where the
quantity is the same, and one stress range on the right-hand axes; a catalogue keeps its colour
in every figure.

* ``hits``: AE hits per bin (bin width stated), one panel per catalogue, stress on a twin axis
  (paper figure 11);
* ``energy``: cumulative energy on a log scale, one panel per energy unit with every catalogue
  of that unit on it, its kind in the legend (PVBM kinetic and MTM radiated energy, both J, on
  one axis; shown together, never divided), stress on a twin axis (paper figure 12);
* ``bvalue``: sliding-window b-values, each point at the midpoint of its window with a bar
  spanning the window, standard errors, stress on a twin axis (paper figure 13);
* ``cumulative``: cumulative hits and energy, each divided by its total, of all catalogues on
  one axis with the stress curves over the whole loading (what the similarity scores compare;
  the cumulative hits with stress of the paper's figures 4 and 10).

A catalogue without a load curve (a lab recording with no strain axis) has its axis normalised to
its last row: its panels mark "end of record" and get no loading-stage shading.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

__all__ = ["plot_comparison", "plot_hits", "plot_energy", "plot_bvalue", "plot_cumulative",
           "plot_stress_strain"]

_STRESS_COLOUR = "0.35"
_LEGEND = {"loc": "upper left", "bbox_to_anchor": (1.10, 1.0), "fontsize": 8,
           "frameon": False, "borderaxespad": 0.0}


def _colours(comp) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {name: cmap(i % 10) for i, name in enumerate(comp.names)}


def _xscale(comp) -> float:
    """Factor from stored axis values to plotted ones (strain is shown in %)."""
    return 100.0 if comp.x == "strain" else 1.0


def _x_unit_shown(comp) -> str:
    return {"strain": "%", "time": "s"}.get(comp.x, "x_peak")


def _panels(n: int, height: float = 2.1, sharey: bool = True):
    from matplotlib.figure import Figure

    n = max(n, 1)
    fig = Figure(figsize=(10.0, 1.0 + height * n), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, sharey=sharey, squeeze=False)[:, 0]
    return fig, axes


def _sel(table: pd.DataFrame, name: str, series: str) -> pd.DataFrame:
    return table[(table["catalogue"] == name) & (table["series"] == series)]


def _xlim(comp, table: pd.DataFrame) -> tuple[float, float]:
    k = _xscale(comp)
    x = pd.concat([table["x"], table["x_right"]]).dropna()
    lo = min(0.0, float(x.min())) if len(x) else 0.0
    hi = float(x.max()) if len(x) else 1.0
    pad = 0.01 * (hi - lo) if hi > lo else 0.5
    return (lo - pad) * k, (hi + pad) * k


def _stress_top(table: pd.DataFrame) -> float:
    s = table[table["series"] == "stress"]["y"]
    return float(s.max()) / 1e6 * 1.08 if len(s) and s.max() > 0 else 1.0


def _stress_curves(table: pd.DataFrame, names: list[str]) -> list[tuple[str, pd.DataFrame]]:
    """The distinct stress curves of ``names`` (a curve shared by several is drawn once)."""
    out: list[tuple[str, pd.DataFrame]] = []
    for name in names:
        s = _sel(table, name, "stress")
        if not len(s):
            continue
        if any(len(o) == len(s) and np.array_equal(o["x"].to_numpy(), s["x"].to_numpy())
               and np.array_equal(o["y"].to_numpy(), s["y"].to_numpy()) for _, o in out):
            continue
        out.append((name, s))
    return out


def _draw_stress(comp, ax, table: pd.DataFrame, names: list[str], handles: list,
                 top: float) -> None:
    curves = _stress_curves(table, names)
    if not curves:
        return
    k = _xscale(comp)
    tw = ax.twinx()
    for i, (name, s) in enumerate(curves):
        label = "axial stress" if len(curves) == 1 else f"axial stress ({name})"
        (h,) = tw.plot(s["x"] * k, s["y"] / 1e6, color=_STRESS_COLOUR, lw=1.2,
                       ls=("--", ":", "-.")[i % 3], label=label)
        handles.append(h)
    tw.set_ylabel("axial stress [MPa]", color=_STRESS_COLOUR)
    tw.tick_params(axis="y", colors=_STRESS_COLOUR)
    tw.set_ylim(0, top)


def _mark_peak(comp, ax, name: str, handles: list) -> None:
    """The peak stress (and the peak stage) of a catalogue with a curve; the end of record
    (no stage shading) of one without."""
    k = _xscale(comp)
    info = comp.sources.get(name, {})
    peak = info.get("peak_x")
    if peak is None or not np.isfinite(peak):
        return
    if comp.metrics.loc[name, "peak_from"] == "curve":
        handles.append(ax.axvline(peak * k, color="crimson", lw=0.9, ls=":", label="peak stress"))
        lo, hi = info.get("peak_stage", (None, None))
        if lo is not None:
            handles.append(ax.axvspan(lo * k, hi * k, color="crimson", alpha=0.07,
                                      label="peak stage"))
    else:
        handles.append(ax.axvline(peak * k, color="0.5", lw=0.9, ls=":",
                                  label="end of record (no load curve: no stages)"))


def _finish(ax, title: str, handles: list) -> None:
    ax.set_title(title, fontsize=10, loc="left")
    if handles:  # outside the panel, right of the stress axis: never hides data
        ax.legend(handles=handles, **_LEGEND)
    ax.grid(alpha=0.3)


def plot_hits(comp):
    """AE hits per bin (common bins, width stated), one panel per catalogue; returns the Figure."""
    t = comp.data["hits"]
    fig, axes = _panels(len(comp.names))
    k = _xscale(comp)
    col = _colours(comp)
    top = _stress_top(t)
    for ax, name in zip(axes, comp.names):
        h = _sel(t, name, "hits")
        width = float((h["x_right"] - h["x"]).iloc[0]) * k if len(h) else float("nan")
        bar = ax.bar(h["x"] * k, h["y"], width=(h["x_right"] - h["x"]) * k, align="edge",
                     color=col[name], edgecolor="white", lw=0.3,
                     label=f"AE hits per bin (n = {int(comp.metrics.loc[name, 'n_total'])})")
        ax.set_ylabel("hits per bin [-]")
        handles = [bar]
        _draw_stress(comp, ax, t, [name], handles, top)
        _mark_peak(comp, ax, name, handles)
        _finish(ax, f"{name} ({comp.metrics.loc[name, 'source']}): AE hits", handles)
    axes[0].set_xlim(*_xlim(comp, t))
    axes[-1].set_xlabel(comp.x_label)
    fig.suptitle(f"AE hits per bin (bin width {width:.3g} {_x_unit_shown(comp)}; "
                 f"{comp.settings['bins']} bins over the whole loading)", fontsize=11)
    return fig


def _energy_groups(comp) -> list[tuple[str, list[str]]]:
    """Catalogues with energy grouped by unit, in input order: [(unit, [names])]."""
    groups: dict[str, list[str]] = {}
    for name in comp.names:
        unit = comp.metrics.loc[name, "energy_unit"] or "unit not stated"
        groups.setdefault(str(unit), []).append(name)
    return list(groups.items())


def plot_energy(comp):
    """Cumulative energy (log scale), one panel per energy unit; returns the Figure."""
    t = comp.data["energy"]
    groups = _energy_groups(comp)
    fig, axes = _panels(len(groups), height=2.4, sharey=False)
    k = _xscale(comp)
    col = _colours(comp)
    top = _stress_top(t)
    for ax, (unit, names) in zip(axes, groups):
        handles: list = []
        kinds = []
        for name in names:
            e = _sel(t, name, "cum_energy")
            kind = comp.metrics.loc[name, "energy_kind"] or "kind not stated"
            if len(e) and (e["y"] > 0).any():
                pos = e[e["y"] > 0]
                (h,) = ax.step(pos["x"] * k, pos["y"], where="post", color=col[name], lw=1.4,
                               label=f"{name}: {kind} energy")
                handles.append(h)
                kinds.append(f"{name} {kind}")
        if handles:
            ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "no energy column", transform=ax.transAxes, ha="center")
        ax.set_ylabel(f"cumulative energy [{unit}]")
        _draw_stress(comp, ax, t, names, handles, top)
        marked: set = set()
        for name in names:  # one mark per distinct peak (PVBM and MTM share one run)
            key = (comp.metrics.loc[name, "peak_from"], comp.sources[name].get("peak_x"))
            if key not in marked:
                marked.add(key)
                _mark_peak(comp, ax, name, handles)
        what = ", ".join(kinds) or ", ".join(names)
        note = ": different kinds, never divided" if len({comp.metrics.loc[n, "energy_kind"]
                                                          for n in names}) > 1 else ""
        _finish(ax, f"energy in {unit} ({what}){note}", _dedupe(handles))
    axes[0].set_xlim(*_xlim(comp, t))
    axes[-1].set_xlabel(comp.x_label)
    fig.suptitle("Cumulative AE energy (one panel per unit)", fontsize=11)
    return fig


def _dedupe(handles: list) -> list:
    seen, out = set(), []
    for h in handles:
        if h.get_label() not in seen:
            seen.add(h.get_label())
            out.append(h)
    return out


def _draw_b(comp, ax, b: pd.DataFrame, win: pd.DataFrame, name: str, colour, handles: list):
    k = _xscale(comp)
    w = comp.settings.get("bvalue_window")
    ok = np.isfinite(b["y"].to_numpy())
    if len(win):
        wv = win[np.isfinite(win["y"].to_numpy())]
        lines = ax.hlines(wv["y"], wv["x"] * k, wv["x_right"] * k, color=colour, lw=0.8,
                          alpha=0.35, label="window: first to last hit")
        handles.append(lines)
    (h,) = ax.plot(b["x"][ok] * k, b["y"][ok], color=colour, lw=1.3, marker="o", ms=3,
                   label=f"b-value (LSQ, {w} hits; point at the window's midpoint)")
    handles.append(h)
    if np.isfinite(b["y_std"]).any():
        handles.append(ax.fill_between(b["x"] * k, b["y"] - b["y_std"], b["y"] + b["y_std"],
                                       color=colour, alpha=0.2, lw=0, label="± 1 standard error"))
    d0 = comp.metrics.loc[name, "b_drop_start"]
    d1 = comp.metrics.loc[name, "b_drop_end"]
    if np.isfinite(d0) and np.isfinite(d1):
        seg = b[(b["x"] >= d0) & (b["x"] <= d1)]
        (hd,) = ax.plot(seg["x"] * k, seg["y"], color="crimson", lw=2.6, alpha=0.8,
                        label=f"last b drop (>= {comp.settings['b_drop']:g})")
        handles.append(hd)


def plot_bvalue(comp):
    """Sliding-window b-values, each point at its window's midpoint with the window's extent."""
    t = comp.data["bvalue"]
    fig, axes = _panels(len(comp.names))
    col = _colours(comp)
    top = _stress_top(t)
    for ax, name in zip(axes, comp.names):
        b = _sel(t, name, "b")
        handles: list = []
        if len(b) and np.isfinite(b["y"]).any():
            _draw_b(comp, ax, b, _sel(t, name, "window"), name, col[name], handles)
        else:
            note = comp.metrics.loc[name, "b_note"] or "no b-value"
            ax.text(0.5, 0.5, f"no b-value: {note}", transform=ax.transAxes, ha="center")
        ax.set_ylabel("b-value [-]")
        _draw_stress(comp, ax, t, [name], handles, top)
        _mark_peak(comp, ax, name, handles)
        _finish(ax, f"{name} ({comp.metrics.loc[name, 'source']}): b-value", handles)
    axes[0].set_xlim(*_xlim(comp, comp.data["hits"]))
    axes[-1].set_xlabel(comp.x_label)
    fig.suptitle("b-value in sliding windows (least squares)", fontsize=11)
    return fig


def plot_cumulative(comp):
    """Cumulative hits and energy / their totals, all catalogues on one axis, with stress."""
    from matplotlib.figure import Figure

    t = comp.data["cumulative"]
    fig = Figure(figsize=(10.0, 6.4), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    k = _xscale(comp)
    col = _colours(comp)
    top = _stress_top(t)
    for ax, series, what in ((axes[0], "cum_hits_norm", "hits"),
                             (axes[1], "cum_energy_norm", "energy")):
        handles: list = []
        for name in comp.names:
            d = _sel(t, name, series)
            if not len(d):
                continue
            n = int(comp.metrics.loc[name, "n_total"])
            label = f"{name} (n = {n})"
            if what == "energy":
                label = f"{name} ({comp.metrics.loc[name, 'energy_kind'] or 'kind?'})"
            if name != comp.reference:
                ks = comp.metrics.loc[name, f"ks_{what}_to_ref"]
                if np.isfinite(ks):
                    label += f", KS {ks:.2f} to {comp.reference}"
            (h,) = ax.step(d["x"] * k, d["y"], where="post", color=col[name], lw=1.5,
                           label=label)
            handles.append(h)
        ax.set_ylabel(f"cumulative {what} / total [-]")
        ax.set_ylim(-0.02, 1.02)
        if not handles:
            ax.text(0.5, 0.5, f"no {what} to compare", transform=ax.transAxes, ha="center")
        _draw_stress(comp, ax, t, comp.names, handles, top)
        if any(comp.metrics.loc[n, "peak_from"] == "curve" for n in comp.names) and \
                comp.x == "normalised":
            handles.append(ax.axvline(1.0 * k, color="crimson", lw=0.9, ls=":",
                                      label="peak stress"))
        _finish(ax, f"cumulative {what}, each divided by its total", handles)
    axes[0].set_xlim(*_xlim(comp, t))
    axes[-1].set_xlabel(comp.x_label)
    fig.suptitle("Cumulative AE over the whole loading", fontsize=11)
    return fig


def plot_stress_strain(history: pd.DataFrame, title: str = "axial stress and cracks"):
    """Stress-strain curve (and cumulative cracks where the history has them), the style of the
    comparison figures: legend outside on the right, grid, units in brackets."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.6), layout="constrained")
    ax = fig.subplots()
    handles = ax.plot(history["strain"] * 100, history["stress"] / 1e6, color="k", lw=1.3,
                      label="axial stress")
    i = int(np.argmax(history["stress"].to_numpy()))
    handles.append(ax.axvline(float(history["strain"].iloc[i]) * 100, color="crimson", lw=0.9,
                              ls=":", label=f"peak {history['stress'].iloc[i] / 1e6:.1f} MPa"))
    ax.set_ylabel("axial stress [MPa]")
    ax.set_ylim(bottom=0)
    if "cracks" in history.columns:
        tw = ax.twinx()
        (h,) = tw.step(history["strain"] * 100, history["cracks"], where="post",
                       color="tab:red", lw=1.1, label="cumulative cracks")
        tw.set_ylabel("cumulative cracks [-]", color="tab:red")
        tw.tick_params(axis="y", colors="tab:red")
        tw.set_ylim(bottom=0)
        handles.append(h)
    ax.set_xlabel("axial strain [%]")
    _finish(ax, title, handles)
    return fig


def plot_comparison(comp) -> dict[str, Any]:
    """All figures of a comparison: ``{"hits", "energy", "bvalue", "cumulative"} -> Figure``."""
    return {"hits": plot_hits(comp), "energy": plot_energy(comp), "bvalue": plot_bvalue(comp),
            "cumulative": plot_cumulative(comp)}
