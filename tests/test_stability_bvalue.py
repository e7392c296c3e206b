"""Hard cases of the b-value engine (issue 8, short CI versions).

* the degenerate cases inside sliding windows (N < 2, all equal, all at Mc, empty windows, NaN
  rows), next to healthy windows that must still match the slow reference;
* catalogues of 1e7 hits (mle: whole, windowed and with NaN rows) and 1e6 hits (the other
  estimators), each against an independent closed form on integer bin indices computed here with
  plain numpy, and against the statistical tolerance of a b = 1 sample.

Whole-catalogue degenerate inputs (empty, one event, all equal, all NaN) are in
``tests/test_bvalue_hard.py``; the bias/RMSE study is ``benchmarks/speed_error_bvalue.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import naive_bvalue as nv
from aekit.stats import METHODS, bvalue

LN10 = math.log(10)
MC, DM = 2.0, 0.05


def gr_indices(n, seed, b=1.0):
    """Integer bin indices k >= 0 of a binned GR sample (geometric, q = 10^(-b dm))."""
    rng = np.random.default_rng(seed)
    return rng.geometric(1 - 10 ** (-b * DM), n) - 1


def mags(k):
    return MC + k * DM


def tm_from_k(k):
    kbar = k.sum(dtype=np.int64) / k.size           # exact integer sum
    return math.log1p(1 / kbar) / (DM * LN10)


OPTS = {"censored": {"saturation": 3.0}}


def _naive(method, m):
    if method in ("mle", "aki", "utsu"):
        return {"mle": nv.tm, "aki": nv.aki, "utsu": nv.utsu}[method](m, MC, DM)
    if method == "bpositive":
        return nv.bpositive(m, MC, DM)[0]
    if method == "censored":
        return nv.censored(m, MC, DM, 3.0)
    if method == "lsq":
        return nv.lsq(m, MC, DM)[0]
    return nv.ib(m, MC, DM)


# --- degenerate windows among healthy ones -----------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
def test_degenerate_time_windows_among_healthy_ones(method):
    """Time windows of 1 s: healthy | empty | one event | all equal at mc | healthy with NaNs.
    Healthy windows match the reference, the others are NaN with the right reason, never inf."""
    k = gr_indices(60, 11)
    healthy1 = mags(k[:30])
    healthy2 = mags(k[30:])
    t = np.concatenate([np.linspace(0.01, 0.99, 30),       # [0, 1)
                        [2.5],                              # [2, 3): one event ([1, 2) empty)
                        np.linspace(3.1, 3.9, 8),           # [3, 4): all at mc
                        np.linspace(4.01, 4.99, 34),        # [4, 5): 30 events + 4 NaN
                        [5.5]])                             # closes the last full window
    m5 = healthy2.astype(float).copy()
    m5 = np.insert(m5, [3, 10, 10, 20], np.nan)
    m = np.concatenate([healthy1, [2.3], [MC] * 8, m5, [2.1]])
    df = pd.DataFrame({"time": t, "magnitude": m})
    r = bvalue(df, method, window=1.0, stride=1.0, by="time", delta_m=DM, mc=MC,
               **OPTS.get(method, {}))
    assert len(r) == 5
    assert not np.isinf(r.b).any()
    b = r.b.to_numpy()
    assert b[0] == pytest.approx(_naive(method, healthy1), rel=1e-9)
    assert b[4] == pytest.approx(_naive(method, healthy2), rel=1e-9)
    assert r.reason[1] == "empty window"
    assert np.isnan(b[1:4]).all()
    assert "fewer than" in r.reason[2]
    assert r.reason[3] != "" and r.reason[0] == "" and r.reason[4] == ""
    # NaN rows are not events (b-positive counts pairs)
    assert r.n[4] == (nv.bpositive(healthy2, MC, DM)[1] if method == "bpositive" else 30)
    if method in ("mle", "aki", "utsu", "censored"):
        assert r.reason[3] == "all magnitudes at mc: b unbounded"


@pytest.mark.parametrize("method", ["mle", "utsu", "bpositive", "ib"])
def test_hit_windows_skip_nan_rows(method):
    """Windows of N hits count finite events only: NaN rows inside change nothing."""
    k = gr_indices(2000, 12)
    m = mags(k).astype(float)
    rng = np.random.default_rng(13)
    pos = np.sort(rng.choice(m.size, 150, replace=False))
    m_nan = np.insert(m, pos, np.nan)
    a = bvalue(m_nan, method, window=200, stride=50, delta_m=DM, mc=MC)
    b = bvalue(m, method, window=200, stride=50, delta_m=DM, mc=MC)
    np.testing.assert_array_equal(a.b.to_numpy(), b.b.to_numpy())
    assert len(a) == (2000 - 200) // 50 + 1
    for w in (0, 17):
        assert a.b[w] == pytest.approx(_naive(method, m[w * 50:w * 50 + 200]), rel=1e-9)


def test_window_of_one_and_n_min():
    """Windows smaller than n_min: all NaN with a reason, no crash; a window of one hit is a
    ParameterError naming ``window``; b-positive windows of 2 events have at most one pair."""
    from aekit.errors import ParameterError

    m = mags(gr_indices(50, 14))
    r = bvalue(m, window=2, stride=2, delta_m=DM, mc=MC, n_min=3)
    assert len(r) == 25 and np.isnan(r.b).all()
    assert set(r.reason) == {"fewer than 3 events"}
    with pytest.raises(ParameterError, match="window"):
        bvalue(m, window=1, delta_m=DM, mc=MC)
    r = bvalue(m, "bpositive", window=2, delta_m=DM, mc=MC)
    assert np.isnan(r.b).all() and all("positive magnitude differences" in s for s in r.reason)


# --- 1e7 and 1e6 hits ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def k1e7():
    return gr_indices(10_000_000, 15)


def test_mle_on_1e7_hits_whole_and_windowed(k1e7):
    k = k1e7
    m = mags(k)
    want = tm_from_k(k)
    r = bvalue(m, delta_m=DM, mc=MC)
    assert int(r.n[0]) == k.size
    assert float(r.b[0]) == pytest.approx(want, rel=1e-11)
    # Shi & Bolt from the integer variance
    kk = k.astype(np.float64)
    var_m = DM * DM * float(np.sum((kk - kk.mean()) ** 2))
    sb = LN10 * want ** 2 * math.sqrt(var_m / (k.size * (k.size - 1)))
    assert float(r.b_std[0]) == pytest.approx(sb, rel=1e-8)
    # the truth is b = 1: within 5 standard errors (b / sqrt(N) = 3e-4)
    assert abs(float(r.b[0]) - 1.0) < 5 / math.sqrt(k.size)
    # 1000 windows of 1e4 hits, against a reshape of the indices
    rw = bvalue(m, window=10_000, stride=10_000, delta_m=DM, mc=MC, uncertainty="none")
    kb = k.reshape(1000, 10_000).sum(axis=1) / 10_000
    np.testing.assert_allclose(rw.b.to_numpy(), np.log1p(1 / kb) / (DM * LN10), rtol=1e-11)
    assert rw.stop.iloc[-1] == k.size


def test_1e7_hits_with_nan_rows(k1e7):
    m = mags(k1e7).astype(float)
    m[::97] = np.nan
    keep = np.isfinite(m)
    r = bvalue(m, delta_m=DM, mc=MC)
    assert r.attrs["n_finite"] == int(keep.sum()) and r.attrs["n_events"] == m.size
    assert float(r.b[0]) == pytest.approx(tm_from_k(k1e7[keep]), rel=1e-11)


@pytest.fixture(scope="module")
def k1e6():
    return gr_indices(1_000_000, 16)


def test_bpositive_on_1e6_hits(k1e6):
    d = np.diff(k1e6)
    d = d[d >= 1]                                   # dmc = dm: ties and negatives dropped
    want = math.log1p(1 / (d.sum() / d.size - 1)) / (DM * LN10)
    r = bvalue(mags(k1e6), "bpositive", delta_m=DM, mc=MC)
    assert int(r.n[0]) == d.size
    assert float(r.b[0]) == pytest.approx(want, rel=1e-11)
    assert abs(float(r.b[0]) - 1.0) < 5 / math.sqrt(d.size)


def test_censored_on_1e6_hits(k1e6):
    kk = round((3.0 - MC) / DM)
    kc = np.minimum(k1e6, kk)                       # clipped at mc + 1: 10 % of hits (b = 1)
    assert 0.09 < np.mean(kc == kk) < 0.11
    nu = int(np.sum(kc < kk))
    want = math.log1p(nu / kc.sum(dtype=np.int64)) / (DM * LN10)
    r = bvalue(mags(kc), "censored", delta_m=DM, mc=MC, saturation=3.0)
    assert float(r.b[0]) == pytest.approx(want, rel=1e-11)
    assert abs(float(r.b[0]) - 1.0) < 5 / math.sqrt(nu)
    # the plain MLE on the clipped data is biased upward (the saturation problem)
    assert float(bvalue(mags(kc), delta_m=DM, mc=MC).b[0]) > float(r.b[0]) + 0.05


def test_lsq_and_ib_on_1e6_hits(k1e6):
    k = k1e6
    m = mags(k)
    # least squares on log10 N(>= M_j), every bin from mc to the largest event
    ncum = np.cumsum(np.bincount(k)[::-1])[::-1]
    j = np.arange(ncum.size)
    slope = np.polyfit(MC + j * DM, np.log10(ncum), 1)[0]
    r = bvalue(m, "lsq", delta_m=DM, mc=MC)
    assert float(r.b[0]) == pytest.approx(-slope, rel=1e-9)
    # Ib with alpha1 = alpha2 = 1 on the magnitude scale
    mu, sd = float(np.mean(m)), float(np.std(m))
    eps = 1e-9 * DM
    n1 = np.count_nonzero(m >= mu - sd - eps)
    n2 = np.count_nonzero(m >= mu + sd - eps)
    want = (math.log10(n1) - math.log10(n2)) / (2 * sd)
    assert float(bvalue(m, "ib", delta_m=DM, mc=MC).b[0]) == pytest.approx(want, rel=1e-9)
