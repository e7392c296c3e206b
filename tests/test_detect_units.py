"""The in-hit fast path on long hits against the naive reference (tests/naive_detect.py).

With HDT of more than 64 samples the state machine takes an open hit in units of up to HDT
samples (aligned to the 32-sample lane groups), retries a failed unit one lane group at a time,
stops a unit where max duration ends and walks a moving PDT peak inside a unit instead of going
sample by sample (``aekit/hits/_kernels.py``, ``process_chunk``). The property tests of
``test_detect_property.py`` use HDT of at most 30 samples, where a unit is never longer than a
lane group; these draw long hits whose peaks move (growing envelopes), hits cut by max duration
in the middle of a unit, and every chunking, and check each hit against the reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aekit.hits import detect
from detect_cases import (FS, assert_any_chunking_is_whole, assert_equals_naive,
                          detector_kwargs, fed_in_chunks)

params = st.fixed_dictionaries({
    "hdt": st.integers(33, 400),
    "pdt": st.one_of(st.none(), st.integers(0, 300)),
    "hlt": st.integers(0, 500),
    "extra": st.one_of(st.none(), st.integers(0, 3000)),     # max_duration - hdt
    "origin": st.sampled_from(["hdt", "last"]),
})


@st.composite
def long_hits(draw):
    """Signals whose hits are hundreds to thousands of samples long (threshold 1)."""
    n = draw(st.integers(600, 9000))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["am", "bursts", "noise32", "int16"]))
    t = np.arange(n)
    if kind == "am":
        # a carrier of 4-12 samples per period under a slow envelope that rises and falls
        # (the peak moves many times in a hit), plus noise
        period = draw(st.floats(4.0, 12.0))
        env = 1.0 + 1.5 * np.sin(2 * np.pi * t / draw(st.floats(300.0, 5000.0))) ** 2
        x = env * np.sin(2 * np.pi * t / period) * draw(st.floats(0.6, 2.0))
        x += rng.standard_normal(n) * 0.2
    elif kind == "bursts":
        # decaying bursts (rising for a few periods first) at random places
        x = rng.standard_normal(n) * 0.05
        for s in rng.integers(0, n, draw(st.integers(1, 12))):
            m = min(int(rng.integers(50, 2000)), n - s)
            u = np.arange(m)
            shape = np.minimum(u / 40.0, 1.0) * np.exp(-u / rng.uniform(50, 800))
            x[s:s + m] += rng.uniform(1.0, 6.0) * shape * np.sin(2 * np.pi * u / rng.uniform(4, 15))
    elif kind == "noise32":
        x = (rng.standard_normal(n) * draw(st.floats(0.5, 2.0))).astype(np.float32)
    else:
        x = (np.sin(2 * np.pi * t / 9.0) * (2 + (t // 700) % 4) + rng.integers(-1, 2, n)
             ).astype(np.int16)
    return x


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=long_hits(), p=params, chunk=st.sampled_from([97, 1000, 4096, 1 << 20]))
def test_long_hits_equal_the_naive_reference(x, p, chunk):
    kw, md = detector_kwargs(p)
    cat = detect(x, 1.0, sampling_rate=FS, spectra=False, chunk_size=chunk, **kw)
    assert_equals_naive(cat, x, 1.0, hdt=p["hdt"], pdt=p["pdt"], hlt=p["hlt"], max_duration=md,
                        hlt_origin=p["origin"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=long_hits(), p=params, cuts=st.lists(st.integers(0, 9000), max_size=8))
def test_long_hits_any_chunking_gives_identical_catalogue(x, p, cuts):
    kw, _ = detector_kwargs(p)
    assert_any_chunking_is_whole(x, 1.0, cuts, **kw)


@pytest.mark.parametrize("pdt", [None, 50])
def test_peak_walk_compares_values_not_keys_for_int64_beyond_2_53(pdt):
    # 2^53 and 2^53 + 1 are the same float64: sample by sample the later one is no new peak,
    # though its integer key is larger (found in review of the PDT walk)
    x = np.zeros(400, np.int64)
    x[10], x[15], x[20] = 2 ** 53, 2 ** 53 + 1, 5
    kw = dict(hdt="100 samples", pdt=None if pdt is None else f"{pdt} samples")
    cat = detect(x, 1.0, sampling_rate=FS, spectra=False, **kw)
    assert_equals_naive(cat, x, 1.0, hdt=100, pdt=pdt)
    assert cat.counts_to_peak.tolist() == [1] and cat.rise_time.tolist() == [0.0]


@pytest.mark.parametrize("dtypes", [(np.float32, np.float64), (np.int16, np.float64),
                                    (np.float64, np.float32), (np.float64, np.int16)])
@pytest.mark.parametrize("pdt", [None, 0, 1000])
@pytest.mark.parametrize("peak_at", [105, 250])
def test_a_hit_across_chunks_of_different_dtypes(dtypes, pdt, peak_at):
    # feed() lets the dtype change between chunks: the open hit's peak and maximum keys are
    # moved to the new dtype's scale, so the peak and the amplitude are the whole array's
    n = 600
    x = np.zeros(n)
    x[100:300] = np.sin(np.arange(200) / 2.0) * 2.0
    x[peak_at] = 5.0
    parts = [x[:200].astype(dtypes[0]), x[200:].astype(dtypes[1])]
    whole = np.concatenate([p.astype(np.float64) for p in parts])
    got = fed_in_chunks(parts, 1.0, hdt="100 samples",
                        pdt=None if pdt is None else f"{pdt} samples", spectra=False)
    assert len(got) == 1
    assert_equals_naive(got, whole, 1.0, hdt=100, pdt=pdt)


@pytest.mark.parametrize("hdt", [20, 100])
def test_the_int64_minimum_is_a_crossing(hdt):
    # |-2^63| does not fit an int64: the magnitude key saturates instead of wrapping negative
    # (a review found the unit statistics skipping such a sample as below the threshold)
    x = np.zeros(400, np.int64)
    x[10], x[30], x[35] = 5, np.iinfo(np.int64).min, 3
    cat = detect(x, 1.0, sampling_rate=FS, spectra=False, hdt=f"{hdt} samples")
    assert_equals_naive(cat, x, 1.0, hdt=hdt)
