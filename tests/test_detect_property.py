"""Property tests: any chunking gives the whole-array catalogue; the kernel equals the reference."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aekit.hits import detect
from detect_cases import FS, assert_any_chunking_is_whole, assert_equals_naive, detector_kwargs

params = st.fixed_dictionaries({
    "hdt": st.integers(1, 30),
    "pdt": st.one_of(st.none(), st.integers(0, 12)),
    "hlt": st.integers(0, 30),
    "extra": st.one_of(st.none(), st.integers(0, 60)),     # max_duration - hdt
    "origin": st.sampled_from(["hdt", "last"]),
})


@st.composite
def signals(draw):
    n = draw(st.integers(1, 1500))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["sparse", "dense", "levels", "int16"]))
    if kind == "sparse":
        x = rng.standard_normal(n) * (rng.random(n) < draw(st.floats(0.001, 0.3)))
    elif kind == "dense":
        x = rng.standard_normal(n).astype(np.float32)
    elif kind == "levels":       # many samples exactly at +-threshold
        x = rng.integers(-2, 3, n).astype(np.float64) * 0.5
    else:
        x = rng.integers(-4, 5, n).astype(np.int16)
    return x


def _threshold(x):
    return 2.0 if x.dtype == np.int16 else 1.0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=signals(), p=params, cuts=st.lists(st.integers(0, 1500), max_size=8))
def test_random_chunking_gives_identical_catalogue(x, p, cuts):
    kw, _ = detector_kwargs(p)
    assert_any_chunking_is_whole(x, _threshold(x), cuts, **kw)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=signals(), p=params)
def test_kernel_equals_naive_reference(x, p):
    kw, md = detector_kwargs(p)
    thr = _threshold(x)
    cat = detect(x, thr, sampling_rate=FS, spectra=False, chunk_size=257, **kw)
    assert_equals_naive(cat, x, thr, hdt=p["hdt"], pdt=p["pdt"], hlt=p["hlt"], max_duration=md,
                        hlt_origin=p["origin"])
