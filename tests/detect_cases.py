"""Helpers shared by the detector's property tests (test_detect_property, test_detect_units)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from aekit.catalogue import make_catalogue
from aekit.hits import HitDetector, detect
from naive_detect import naive_detect

FS = 1e6


def detector_kwargs(p: dict) -> tuple[dict, int | None]:
    """``detect`` keywords (in samples) of a drawn ``{hdt, pdt, hlt, extra, origin}``, and the
    max duration in samples (``hdt + extra``; None without max duration)."""
    md = None if p["extra"] is None else p["hdt"] + p["extra"]
    return dict(hdt=f"{p['hdt']} samples",
                pdt=None if p["pdt"] is None else f"{p['pdt']} samples",
                hlt=f"{p['hlt']} samples",
                max_duration=None if md is None else f"{md} samples",
                hlt_origin=p["origin"]), md


def fed_in_chunks(parts: list, threshold: float, **kw) -> pd.DataFrame | None:
    """The catalogue of one HitDetector fed ``parts`` in turn and flushed (None: no hit)."""
    det = HitDetector(threshold, sampling_rate=FS, **kw)
    cols = [det._feed_cols(q) for q in parts] + [det._flush_cols()]
    cols = [c for c in cols if c is not None]     # None: nothing finished in that chunk
    if not cols:
        return None
    return pd.DataFrame(make_catalogue({c: np.concatenate([q[c] for q in cols])
                                        for c in cols[0]}, source="detected"))


def assert_any_chunking_is_whole(x: np.ndarray, threshold: float, cuts, **kw) -> None:
    """Feeding ``x`` cut at ``cuts`` gives the whole-array catalogue, bit for bit."""
    whole = pd.DataFrame(detect(x, threshold, sampling_rate=FS, **kw))
    edges = sorted({0, x.size, *[c for c in cuts if c <= x.size]})
    got = fed_in_chunks([x[a:b] for a, b in zip(edges[:-1], edges[1:])], threshold, **kw)
    if got is None:
        assert len(whole) == 0
        return
    pd.testing.assert_frame_equal(got, whole, check_exact=True)


def assert_equals_naive(cat, x: np.ndarray, threshold: float, *, hdt, pdt=None, hlt=0,
                        max_duration=None, hlt_origin="hdt") -> None:
    """Every hit of ``cat`` equals the naive reference's on ``x`` (timing in samples)."""
    ref = naive_detect(x, threshold, fs=FS, hdt=hdt, pdt=pdt, hlt=hlt,
                       max_duration=max_duration, hlt_origin=hlt_origin)
    assert len(cat) == len(ref)
    for c in ("step", "counts", "counts_to_peak", "cut"):
        assert cat[c].tolist() == [r[c] for r in ref], c
    for c in ("amplitude", "rise_time", "duration", "energy", "signal_strength", "rms"):
        np.testing.assert_allclose(cat[c].to_numpy(float), [r[c] for r in ref], rtol=1e-12,
                                   err_msg=c)
