"""Spectra on a bounded window (``spectrum_window``, issue 14): the option that keeps all features
within a few times the read bound on dense signals (docs/performance.md, docs/accuracy.md §1.5).

Checked against independent answers: a pure tone's frequency (analytic, within one bin), a direct
DFT of the window's samples written out in ``tests/naive_detect.py``, the row-filling kernel
against the summation rule written out here, and any chunking against the whole array.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from aekit.core import Trace
from aekit.hits import HitDetector, detect
from aekit.hits import _kernels as K
from naive_detect import naive_detect, naive_spectrum

FS = 1e6


def _tone_hit(n=40_000, f0=123_456.0, at=3_000, amp=2.0, dtype=np.float64):
    t = np.arange(n) / FS
    x = np.zeros(n)
    x[at:at + 30_000] = amp * np.sin(2 * np.pi * f0 * t[at:at + 30_000] + 0.3)
    return x.astype(dtype)


@pytest.mark.parametrize("window", [256, 1024, 4096])
def test_a_pure_tone_peaks_within_one_bin_of_its_frequency(window):
    f0 = 123_456.0
    x = _tone_hit(f0=f0)
    cat = detect(x, 0.5, hdt="20us", sampling_rate=FS, spectrum_window=f"{window} samples")
    assert len(cat) == 1
    assert int(round(float(cat.duration[0]) * FS)) + 1 > window     # the window is a part of it
    assert abs(float(cat.frequency_peak[0]) - f0) <= FS / window
    # the exact whole-hit spectrum has 32768-point bins: within one of those
    exact = detect(x, 0.5, hdt="20us", sampling_rate=FS)
    assert abs(float(exact.frequency_peak[0]) - f0) <= FS / 32768


def test_window_features_equal_a_direct_dft_of_the_first_samples():
    x = _tone_hit(f0=87_000.0) + np.random.default_rng(2).standard_normal(40_000) * 0.05
    cat = detect(x, 0.5, hdt="20us", pdt="5us", sampling_rate=FS, spectrum_window="1024 samples")
    ref = naive_detect(x, 0.5, fs=FS, hdt=20, pdt=5)
    assert cat.step.tolist() == [r["step"] for r in ref]
    k = int(np.argmax([len(r["waveform"]) for r in ref]))
    assert len(ref[k]["waveform"]) > 20_000
    fp, fc = naive_spectrum(list(ref[k]["waveform"][:1024]), FS)
    assert float(cat.frequency_peak[k]) == pytest.approx(fp, rel=1e-12)
    assert float(cat.frequency_centroid[k]) == pytest.approx(fc, rel=1e-9)


@pytest.mark.parametrize("dtype", ["float32", "int16"])
def test_windowed_spectra_do_not_depend_on_the_chunking(dtype):
    rng = np.random.default_rng(7)
    x = _tone_hit(f0=150_000.0) + rng.standard_normal(40_000) * 0.3
    x[33_500:34_000] += 3.0 * np.sin(np.arange(500) / 2.0)
    calib = 1.0
    if dtype == "int16":
        calib = 1e-3
        x = np.round(x / calib).astype(np.int16)
    else:
        x = x.astype(np.float32)
    kw = dict(hdt="30us", pdt="10us", hlt="10us", max_duration="9ms",
              spectrum_window="1024 samples")
    whole = detect(Trace(x, sampling_rate=FS, units="V", calib=calib, channel="0"), 0.5, **kw)
    assert len(whole) >= 4
    assert (whole.duration * FS + 1 > 1024).sum() >= 3       # hits longer than the window
    assert whole.cut.sum() >= 3                              # cut at max duration, chunk-wide
    det = HitDetector(0.5, sampling_rate=FS, calib=calib, **kw)
    parts, a = [], 0
    while a < x.size:
        b = a + int(rng.integers(1, 3_000))
        parts.append(det.feed(x[a:b]))
        a = b
    parts.append(det.flush())
    got = pd.concat([pd.DataFrame(p) for p in parts if len(p)], ignore_index=True)
    pd.testing.assert_frame_equal(got, pd.DataFrame(whole), check_exact=True)


def _rule_row(vals):
    """A spectrum row as the rule says: non-finite -> 0; the mean of the row from 32 position
    lanes (position i of the row to lane i mod 32, each lane summed in order, then the lanes in
    order 0..31, then the samples after the last whole group one by one); the row minus it."""
    v = [float(a) if math.isfinite(float(a)) else 0.0 for a in vals]
    m = len(v)
    ng = m // 32
    lanes = [0.0] * 32
    for i in range(ng * 32):
        lanes[i % 32] += v[i]
    tot = 0.0
    for ln in range(32):
        tot += lanes[ln]
    for i in range(ng * 32, m):
        tot += v[i]
    mean = tot / m
    return [a - mean for a in v], max(v) - min(v) <= 1e-12 * max(abs(max(v)), abs(min(v)))


def test_fill_spectrum_rows_follows_the_rule_bit_for_bit():
    """Rows of every size class (below one group, 1-3 groups, 4+ groups with a ragged end) taken
    partly from the retained tail and partly from the chunk, with masked samples and a DC row."""
    rng = np.random.default_rng(11)
    g0 = 10_000                     # global index of the chunk's first sample
    x = (rng.standard_normal(6_000) * 2.0 + 0.7).astype(np.float32)
    x[rng.choice(6_000, 20, replace=False)] = np.nan
    tb_start = 8_000                # the tail holds global [8000, 10000)
    tb = rng.standard_normal(2_000) * 1.5 - 0.2
    tb[rng.choice(2_000, 10, replace=False)] = np.inf
    x[3_000:3_300] = 0.25           # a DC window (all within the chunk)
    starts = np.array([8_100, 9_950, 10_000, 12_345, 9_000, 13_000, 10_500], dtype=np.int64)
    lens = np.array([20, 100, 32, 1_029, 1_800, 300, 127], dtype=np.int64)
    nfft = 2048
    rows = np.full((starts.size, nfft), 7.0)
    dc = np.zeros(starts.size, dtype=np.bool_)
    K.fill_spectrum_rows(rows, x, g0, tb, tb_start, starts, lens, 1e-12, dc,
                         np.zeros((3, K.LANES)))
    for r, (s, m) in enumerate(zip(starts.tolist(), lens.tolist())):
        vals = [tb[g - tb_start] if g < g0 else np.float64(x[g - g0]) for g in range(s, s + m)]
        want, want_dc = _rule_row(vals)
        assert rows[r, :m].tolist() == want, r
        assert not rows[r, m:].any(), r            # zero padding
        assert bool(dc[r]) == want_dc, r
    assert dc.tolist() == [False] * 5 + [True, False]
