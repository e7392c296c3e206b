"""Trace and Stream plots."""

from __future__ import annotations

import numpy as np


def _time_axis(tr):
    """Axis values and label: steps for DEM traces, s/ms/us scaled to the span for lab traces."""
    if tr.stats.axis == "step":
        return tr.times("index"), "step"
    t = tr.times("absolute")
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    for factor, unit in ((1.0, "s"), (1e3, "ms"), (1e6, "µs")):
        if span >= 1.0 / factor or unit == "µs":
            return t * factor, f"time [{unit}]"
    return t, "time [s]"  # pragma: no cover


def plot_trace(tr, ax=None, **kwargs):
    """Line plot of one trace; returns the Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3), layout="constrained")
    x, xlabel = _time_axis(tr)
    ax.plot(x, tr.scaled(), lw=kwargs.pop("lw", 0.6), **kwargs)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"{tr.stats.channel or 'amplitude'} [{tr.stats.units or '-'}]")
    return ax


def plot_stream(st, **kwargs):
    """One panel per trace; returns the Figure."""
    import matplotlib.pyplot as plt

    n = max(len(st), 1)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 + 1.4 * n), squeeze=False, layout="constrained")
    for ax, tr in zip(np.ravel(axes), st):
        plot_trace(tr, ax=ax, **kwargs)
    return fig


def plot_hit_waveforms(traces, hits, title: str = "waveforms and the hits aekit detects"):
    """One panel per channel: the waveform, its threshold and the first hit aekit detects in it.

    The voltage axis is linear within two thresholds and logarithmic beyond (``symlog``), so a
    threshold of 0.1 mV stays visible next to a transient of tens of mV. Returns a matplotlib
    ``Figure`` (no pyplot state).

    Parameters
    ----------
    traces : sequence of Trace
        Lab waveforms in V (``stats.threshold`` in V, ``stats.trigger_time`` in s).
    hits : pandas.DataFrame
        One row per channel (index: the channel) with ``time`` [s] and ``duration`` [s].
    title : str
        Figure title.
    """
    from matplotlib.figure import Figure

    n = max(len(traces), 1)
    fig = Figure(figsize=(10.0, 0.9 + 1.9 * n), layout="constrained")
    axes = np.ravel(fig.subplots(n, 1, sharex=True, squeeze=False))
    for ax, tr in zip(axes, sorted(traces, key=lambda tr: str(tr.stats.channel))):
        t0 = float(tr.stats.trigger_time)
        t = (tr.times("absolute") - t0) * 1e6
        thr = float(tr.stats.threshold) * 1e3
        ax.plot(t, tr.data * 1e3, lw=0.4, color="0.25", label="waveform")
        ax.set_yscale("symlog", linthresh=2 * thr, linscale=1.0)
        h = ax.axhline(thr, color="tab:red", lw=1.1, ls="--",
                       label=f"threshold ± {thr * 1e3:.0f} µV")
        ax.axhline(-thr, color=h.get_color(), lw=1.1, ls="--")
        ch = tr.stats.channel
        if ch in hits.index:
            row = hits.loc[ch]
            a = (float(row["time"]) - t0) * 1e6
            d = float(row["duration"]) * 1e6
            ax.axvspan(a, a + d, color="tab:blue", alpha=0.12, label=f"aekit hit: {d:.0f} µs")
        ax.set_ylabel("voltage [mV]")
        ax.set_title(f"channel {ch}", fontsize=10, loc="left")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time after the hardware trigger [µs]")
    fig.suptitle(title + "\nvoltage at the preamp input; symlog axis: linear within "
                 "± 2 thresholds, logarithmic beyond", fontsize=10)
    return fig
