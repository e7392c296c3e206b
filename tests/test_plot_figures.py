"""The demo's own figures: every Vallen channel with a visible threshold, and the stress-strain
figure with its legend."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aekit.plot.compare import plot_stress_strain
from aekit.plot.traces import plot_hit_waveforms


def test_waveform_figure_shows_every_channel_and_its_threshold(shared_data):
    from aekit.io import read_vallen

    d = shared_data / "vallen-steel-plate"
    rec = read_vallen(d / "sample.pridb", tradb=d / "sample.tradb")
    hits = pd.DataFrame({"time": [float(tr.stats.trigger_time) for tr in rec.waveforms],
                         "duration": [1e-3] * len(rec.waveforms)},
                        index=[tr.stats.channel for tr in rec.waveforms])
    fig = plot_hit_waveforms(list(rec.waveforms), hits)
    axes = [ax for ax in fig.get_axes() if ax.get_ylabel() == "voltage [mV]"]
    assert len(axes) == len(rec.waveforms) == 4
    assert sorted(ax.get_title(loc="left") for ax in axes) == [
        f"channel {c}" for c in sorted(tr.stats.channel for tr in rec.waveforms)]
    for ax, tr in zip(axes, sorted(rec.waveforms, key=lambda t: t.stats.channel)):
        thr_mv = float(tr.stats.threshold) * 1e3
        levels = sorted(ln.get_ydata()[0] for ln in ax.get_lines()[1:3])
        assert levels == pytest.approx([-thr_mv, thr_mv])
        # visible: the symlog axis gives the threshold a tenth or more of the panel's height,
        # where a linear axis of +-max|x| would give it far less than a pixel's worth
        assert ax.get_yscale() == "symlog"
        lo, hi = ax.get_ylim()
        to_px = ax.transData.transform
        band = abs(to_px((0, thr_mv))[1] - to_px((0, -thr_mv))[1])
        height = abs(to_px((0, hi))[1] - to_px((0, lo))[1])
        assert band / height > 0.1, band / height
        assert thr_mv / np.max(np.abs(tr.data * 1e3)) < 0.01  # the case the issue describes
        assert any("threshold" in t.get_text() for t in ax.get_legend().get_texts())


def test_stress_strain_figure_has_a_legend_and_units():
    e = np.linspace(0, 0.008, 200)
    s = 150e6 * np.sin(np.pi * e / 0.012)
    fig = plot_stress_strain(pd.DataFrame({"strain": e, "stress": s,
                                           "cracks": (e > 0.004).cumsum()}))
    ax = fig.get_axes()[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "axial stress" and "cumulative cracks" in labels
    assert labels[1] == f"peak {s.max() / 1e6:.1f} MPa"
    assert ax.get_xlabel() == "axial strain [%]" and ax.get_ylabel() == "axial stress [MPa]"
    assert fig.get_axes()[1].get_ylabel() == "cumulative cracks [-]"
