"""The detector's summation rule (docs/theory_detect.md section 3), against a slow reference.

A hit's sum(x^2) and sum(|x|) are 32 lane sums (sample g, counted on the recording's sample
counter, goes to lane g mod 32, each lane summed in index order from 0.0) added pairwise in a
fixed order. ``lane_rule`` below writes that rule out in plain Python, sample by sample; the
detector (vectorised, by ranges, over any chunking and either path of its state machine) must
give the same bits. The hit boundaries come from the detector and are checked against the naive
reference detector.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aekit.core import Stream, Trace
from aekit.hits import HitDetector, detect
from aekit.hits.features import EU
from naive_detect import naive_detect

FS = 1e6
LANES = 32


def lane_rule(values, first_index):
    """(sum x^2, sum |x|) of ``values`` whose first sample has counter index ``first_index``."""
    s2 = [0.0] * LANES
    s1 = [0.0] * LANES
    for i, v in enumerate(values):
        v = float(v)
        if not math.isfinite(v):
            v = 0.0
        ln = (first_index + i) % LANES
        s2[ln] += v * v
        s1[ln] += abs(v)

    def pairwise(a):
        while len(a) > 1:
            a = [a[2 * i] + a[2 * i + 1] for i in range(len(a) // 2)]
        return a[0]

    return pairwise(s2), pairwise(s1)


def _signal(rng, n, dtype):
    t = np.arange(n)
    x = rng.standard_normal(n) * 0.2
    for s in rng.choice(n - 3000, 12, replace=False):
        m = int(rng.integers(50, 3000))
        x[s:s + m] += rng.uniform(1, 5) * np.sin(t[:m] / rng.uniform(1.5, 6)) * np.exp(-t[:m] / m)
    if dtype == "int16":
        return np.round(x * 1000).astype(np.int16), 1e-3
    return x.astype(dtype), 1.0


@pytest.mark.parametrize("dtype", ["float64", "float32", "int16"])
@pytest.mark.parametrize("start_index", [0, 7, -45, 1_000_003])
def test_energy_and_signal_strength_follow_the_lane_rule_bit_for_bit(dtype, start_index):
    rng = np.random.default_rng(abs(start_index) + len(dtype))
    x, calib = _signal(rng, 40_000, dtype)
    kw = dict(hdt="40us", pdt="10us", hlt="30us", max_duration="1500us")
    tr = Trace(x, sampling_rate=FS, units="V", calib=calib, start_index=start_index)
    ref = naive_detect(x, 1.0, fs=FS, hdt=40, pdt=10, hlt=30, max_duration=1500, calib=calib,
                       start_index=start_index)
    for chunk in (1 << 22, 777, 64):
        cat = detect(tr, 1.0, chunk_size=chunk, **kw)
        assert cat.step.tolist() == [r["step"] for r in ref]
        assert len(cat) > 10
        for k in range(len(cat)):
            f = int(cat.step.iloc[k]) - start_index
            n = int(round(float(cat.duration.iloc[k]) * FS)) + 1
            s2, s1 = lane_rule(x[f:f + n], start_index + f)
            # the detector scales the raw sums afterwards, by calib^2 / fs / 1 eu and calib / fs
            g = calib * 10.0 ** (-0.0 / 20.0)
            assert float(cat.energy.iloc[k]) == s2 * (g * g) / FS * (1.0 / EU), (chunk, k)
            assert float(cat.signal_strength.iloc[k]) == s1 * g / FS, (chunk, k)


def test_masked_samples_add_nothing_to_the_lanes():
    rng = np.random.default_rng(3)
    x, _ = _signal(rng, 20_000, "float64")
    bad = rng.choice(20_000, 40, replace=False)
    x[bad] = np.nan
    cat = detect(x, 1.0, hdt="40us", sampling_rate=FS, mask_nonfinite=True, chunk_size=999)
    assert len(cat) > 5
    for k in range(len(cat)):
        f = int(cat.step.iloc[k])
        n = int(round(float(cat.duration.iloc[k]) * FS)) + 1
        s2, _ = lane_rule(x[f:f + n], f)
        assert float(cat.energy.iloc[k]) == s2 * (1.0 * 1.0) / FS * (1.0 / EU)


def test_a_stream_of_records_sums_as_the_merged_trace():
    """Records of one channel detected one by one sum on the recording's counter, so a hit that
    lies inside a record has the bits it has in the whole trace."""
    rng = np.random.default_rng(8)
    x, _ = _signal(rng, 30_000, "float64")
    whole = detect(Trace(x, sampling_rate=FS, units="V", start_index=5), 1.0, hdt="40us")
    cuts = [0, 9_001, 20_013, 30_000]
    recs = Stream([Trace(x[a:b], sampling_rate=FS, units="V", start_index=5 + a, channel="0")
                   for a, b in zip(cuts[:-1], cuts[1:])])
    parts = detect(recs, 1.0, hdt="40us", threads=1)
    inside = [s for s in whole.step.tolist() if all(not (s - 5 < c <= s - 5 + 3000)
                                                     for c in cuts[1:-1])]
    w = whole.set_index("step").energy
    p = parts.set_index("step").energy
    assert len(inside) > 5
    for s in inside:
        assert p[s] == w[s], s


def test_streaming_feed_equals_detect():
    rng = np.random.default_rng(4)
    x, _ = _signal(rng, 12_000, "float32")
    det = HitDetector(1.0, sampling_rate=FS, hdt="40us", start_index=3)
    got = []
    for a in range(0, x.size, 501):
        got += det.feed(x[a:a + 501]).energy.tolist()
    got += det.flush().energy.tolist()
    want = detect(Trace(x, sampling_rate=FS, units="V", start_index=3), 1.0, hdt="40us")
    assert got == want.energy.tolist()


def lane_arrays(values, first_index, mask=False):
    """The 32 per-lane sums themselves (not their total), sample by sample in index order."""
    s2 = [0.0] * LANES
    s1 = [0.0] * LANES
    for i, v in enumerate(values):
        v = float(v)
        if mask and not math.isfinite(v):
            v = 0.0
        ln = (first_index + i) % LANES
        s2[ln] += v * v
        s1[ln] += abs(v)
    return s2, s1


@pytest.mark.parametrize("dtype", ["float64", "float32", "int16"])
@pytest.mark.parametrize("mask", [False, True])
def test_lane_sums_kernel_over_ranges_matches_the_rule_lane_by_lane(dtype, mask):
    """``_kernels.lane_sums`` (whole groups of 32 taken four at a time, then one at a time, then
    the ragged ends) over ranges of every size class, starting anywhere on the lane counter, and
    added range after range into the same lanes, gives each lane's sum in index order."""
    from aekit.hits import _kernels as K

    rng = np.random.default_rng(len(dtype) + 10 * mask)
    n = 5000
    x = rng.standard_normal(n) * 3.0
    if dtype == "int16":
        x = np.round(x * 100).astype(np.int16)
    else:
        x = x.astype(dtype)
        if mask:
            x[rng.choice(n, 25, replace=False)] = np.nan
            x[rng.choice(n, 5, replace=False)] = -np.inf
    for g0 in (0, 5, 31, 1_000_001):
        # consecutive ranges of 0 .. 700 samples (0, part of one group, 1-3 groups, 4+ groups)
        cuts = [0]
        while cuts[-1] < n:
            cuts.append(min(n, cuts[-1] + int(rng.choice([0, 1, 17, 32, 45, 96, 127, 128, 129,
                                                          300, 700]))))
        acc2 = np.zeros(K.LANES)
        acc1 = np.zeros(K.LANES)
        for a, b in zip(cuts[:-1], cuts[1:]):
            K.lane_sums(x, a, b, g0, acc2, acc1, mask)
        want2, want1 = lane_arrays(x, g0, mask)
        assert acc2.tolist() == want2, g0
        assert acc1.tolist() == want1, g0


def test_long_units_follow_the_lane_rule_bit_for_bit():
    """With a long HDT the in-hit units are 384 samples (12 groups of 32, three passes of four
    groups): energies and signal strengths still follow the lane rule exactly, for any chunking."""
    rng = np.random.default_rng(21)
    n = 60_000
    t = np.arange(n)
    x = rng.standard_normal(n) * 0.2
    for s in (1_000, 9_000, 30_000, 41_000):
        m = int(rng.integers(3_000, 9_000))
        x[s:s + m] += 3.0 * np.sin(t[:m] / 3.3) * np.exp(-t[:m] / m)
    x = x.astype(np.float32)
    kw = dict(hdt="400us", pdt="50us", hlt="100us")
    ref = naive_detect(x, 1.0, fs=FS, hdt=400, pdt=50, hlt=100, start_index=13)
    tr = Trace(x, sampling_rate=FS, units="V", start_index=13)
    for chunk in (1 << 22, 4_099, 1_000):
        cat = detect(tr, 1.0, chunk_size=chunk, spectra=False, **kw)
        assert cat.step.tolist() == [r["step"] for r in ref]
        assert len(cat) >= 4
        for k in range(len(cat)):
            f = int(cat.step.iloc[k]) - 13
            m = int(round(float(cat.duration.iloc[k]) * FS)) + 1
            assert m > 2_000
            s2, s1 = lane_rule(x[f:f + m], 13 + f)
            assert float(cat.energy.iloc[k]) == s2 / FS * (1.0 / EU), (chunk, k)
            assert float(cat.signal_strength.iloc[k]) == s1 / FS, (chunk, k)
