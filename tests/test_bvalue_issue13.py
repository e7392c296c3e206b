"""Issue 13 (and 18, 12) on b-values: no silent garbage, a defined order, warnings with reasons.

Independent answers come from ``naive_bvalue`` (plain loops over the events in a hand-made time
order) and from the magnitudes themselves.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

import naive_bvalue as nv
from aekit.errors import AEKitWarning, ParameterError
from aekit.stats import bvalue
from aekit.stats.bvalue import MAX_ABS_MAGNITUDE, N_WARN

DM = 0.05


def _catalogue(n=400, seed=3):
    rng = np.random.default_rng(seed)
    m = np.round((2.0 + rng.exponential(1 / (np.log(10) * 1.0), n)) / DM) * DM
    t = np.cumsum(rng.exponential(1.0, n))
    return pd.DataFrame({"time": t, "magnitude": m})


def test_nan_time_does_not_disable_the_sort():
    df = _catalogue()
    shuffled = df.sample(frac=1.0, random_state=1).reset_index(drop=True)
    shuffled.loc[7, "time"] = np.nan  # one row with no time
    # the expected answer: the time-sorted catalogue without the row whose time is NaN
    ref = shuffled.drop(index=7).sort_values("time")["magnitude"].to_numpy()
    with pytest.warns(AEKitWarning, match="1 of 400 rows have no finite time"):
        r = bvalue(shuffled, "bpositive", mc=2.0, delta_m=DM)
    assert r.b[0] == pytest.approx(nv.bpositive(ref, 2.0, DM)[0], rel=1e-12)
    assert r.attrs["n_dropped_no_time"] == 1
    with pytest.raises(ParameterError, match="time"):
        bvalue(shuffled, "bpositive", mc=2.0, delta_m=DM, nan_policy="raise")
    # a whole-catalogue MLE does not use the order: the row is kept, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", AEKitWarning)
        r = bvalue(shuffled, "mle", mc=2.0, delta_m=DM)
    assert r.n[0] == 400


def test_bpositive_tie_rule_is_independent_of_row_order():
    df = _catalogue(300)
    df["time"] = np.floor(df["time"] / 5.0)  # coarse clock: many equal times
    assert df["time"].duplicated().sum() > 100
    results = set()
    for seed in range(6):
        sh = df.sample(frac=1.0, random_state=seed)
        results.add(float(bvalue(sh, "bpositive", mc=2.0, delta_m=DM, n_warn=None).b[0]))
    assert len(results) == 1
    # the documented rule: time order, ties by magnitude, largest first
    ref = df.sort_values(["time", "magnitude"], ascending=[True, False])["magnitude"].to_numpy()
    assert results.pop() == pytest.approx(nv.bpositive(ref, 2.0, DM)[0], rel=1e-12)


@pytest.mark.parametrize("big", [1e300, -1e300, 1e20, MAX_ABS_MAGNITUDE * 1.01])
@pytest.mark.parametrize("dm", [DM, 0.0])
def test_huge_magnitudes_are_refused(big, dm):
    m = np.r_[np.round(np.linspace(2, 3, 60) / DM) * DM, big]
    with pytest.raises(ParameterError, match="magnitude"):
        bvalue(m, mc=2.0, delta_m=dm)


def test_bin_span_that_would_overflow_the_sums_is_refused():
    m = np.r_[np.full(1000, 0.0), 9e5]  # 9e5 / 1e-6 bins between mc and the top
    with pytest.raises(ParameterError, match="delta_m"):
        bvalue(m, mc=0.0, delta_m=1e-6)


def test_window_longer_than_the_catalogue_warns_with_the_reason():
    df = _catalogue(40)
    with pytest.warns(AEKitWarning, match="window of 100 events is longer than the 40"):
        r = bvalue(df, window=100, stride=10, mc=2.0, delta_m=DM)
    assert len(r) == 0


@pytest.mark.parametrize("method", ["lsq", "ib", "censored"])
def test_unbiased_refused_where_it_has_no_meaning(method):
    kw = {"saturation": 4.0} if method == "censored" else {}
    with pytest.raises(ParameterError, match="unbiased"):
        bvalue(_catalogue(), method, mc=2.0, delta_m=DM, unbiased=True, **kw)


@pytest.mark.parametrize("method", ["mle", "aki", "utsu", "bpositive"])
def test_unbiased_applies_to_the_closed_forms(method):
    df = _catalogue()
    a = bvalue(df, method, mc=2.0, delta_m=DM)
    b = bvalue(df, method, mc=2.0, delta_m=DM, unbiased=True)
    n = a.n[0]
    assert b.b[0] == pytest.approx(a.b[0] * (n - 1) / n, rel=1e-12)


def test_few_events_warn():
    # issue 18: b = 2.99 +- 1.43 from 4 hits came with no warning
    m = np.array([2.0, 2.05, 2.1, 2.0])
    with pytest.warns(AEKitWarning, match=f"fewer than {N_WARN} events .*as low as 4"):
        r = bvalue(m, mc=2.0, delta_m=DM)
    assert np.isfinite(r.b[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", AEKitWarning)
        bvalue(m, mc=2.0, delta_m=DM, n_warn=None)
        bvalue(_catalogue(200)["magnitude"], mc=2.0, delta_m=DM)  # 200 events: no warning
    with pytest.warns(AEKitWarning, match="in 5 of 5 windows"):
        bvalue(_catalogue(200), window=40, stride=40, mc=2.0, delta_m=DM)


def test_stride_is_the_new_name_of_step():
    df = _catalogue()
    new = bvalue(df, window=100, stride=50, mc=2.0, delta_m=DM)
    with pytest.warns(DeprecationWarning, match="stride"):
        old = bvalue(df, window=100, step=50, mc=2.0, delta_m=DM)
    pd.testing.assert_frame_equal(new, old)
    assert new.attrs["stride"] == 50
    assert new.start.tolist() == list(range(0, 301, 50))
    with pytest.raises(ParameterError, match="stride"):
        bvalue(df, window=100, stride=20, step=50, mc=2.0, delta_m=DM)
