"""Property tests: any chunking gives the whole-array catalogue; the kernel equals the reference."""

from __future__ import annotations

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aekit.catalogue import make_catalogue
from aekit.hits import HitDetector, detect
from naive_detect import naive_detect

FS = 1e6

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


def _kwargs(p):
    md = None if p["extra"] is None else p["hdt"] + p["extra"]
    return dict(hdt=f"{p['hdt']} samples",
                pdt=None if p["pdt"] is None else f"{p['pdt']} samples",
                hlt=f"{p['hlt']} samples",
                max_duration=None if md is None else f"{md} samples",
                hlt_origin=p["origin"]), md


def _threshold(x):
    return 2.0 if x.dtype == np.int16 else 1.0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=signals(), p=params, cuts=st.lists(st.integers(0, 1500), max_size=8))
def test_random_chunking_gives_identical_catalogue(x, p, cuts):
    kw, _ = _kwargs(p)
    thr = _threshold(x)
    whole = pd.DataFrame(detect(x, thr, sampling_rate=FS, **kw))
    det = HitDetector(thr, sampling_rate=FS, **kw)
    edges = sorted({0, x.size, *[c for c in cuts if c <= x.size]})
    parts = [det._feed_cols(x[a:b]) for a, b in zip(edges[:-1], edges[1:])]
    parts.append(det._flush_cols())
    parts = [q for q in parts if q is not None]     # None: nothing finished in that chunk
    if not parts:
        assert len(whole) == 0
        return
    cols = {c: np.concatenate([q[c] for q in parts]) for c in parts[0]}
    got = pd.DataFrame(make_catalogue(cols, source="detected"))
    pd.testing.assert_frame_equal(got, whole, check_exact=True)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=signals(), p=params)
def test_kernel_equals_naive_reference(x, p):
    kw, md = _kwargs(p)
    thr = _threshold(x)
    cat = detect(x, thr, sampling_rate=FS, spectra=False, chunk_size=257, **kw)
    ref = naive_detect(x, thr, fs=FS, hdt=p["hdt"], pdt=p["pdt"], hlt=p["hlt"],
                       max_duration=md, hlt_origin=p["origin"])
    assert len(cat) == len(ref)
    for c in ("step", "counts", "counts_to_peak", "cut"):
        assert cat[c].tolist() == [r[c] for r in ref], c
    for c in ("amplitude", "rise_time", "duration", "energy", "signal_strength", "rms"):
        np.testing.assert_allclose(cat[c].to_numpy(float), [r[c] for r in ref], rtol=1e-12,
                                   err_msg=c)
