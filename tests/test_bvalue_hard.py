"""Hard cases: tiny, degenerate, tied, NaN and badly binned inputs give NaN with a reason or a
ParameterError, never inf and never a crash."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import naive_bvalue as nv
from aekit.errors import ParameterError
from aekit.stats import METHODS, bvalue, infer_delta_m

OPTS = {"censored": {"saturation": 3.0}}


def _run(m, method, **kw):
    return bvalue(m, method, **{**OPTS.get(method, {}), **kw})


def _check_nan(r, reason_part):
    assert len(r) >= 1
    assert np.isnan(r.b).all() and np.isnan(r.b_std).all() and np.isnan(r.a).all()
    assert all(reason_part in s for s in r.reason), list(r.reason)


@pytest.mark.parametrize("method", METHODS)
def test_empty_input(method):
    r = _run(np.array([]), method, delta_m=0.1)
    _check_nan(r, "no finite magnitudes")
    assert r.n[0] == 0 and (r.start[0], r.stop[0]) == (0, 0)


@pytest.mark.parametrize("method", METHODS)
def test_single_event(method):
    r = _run([2.0], method, delta_m=0.1)
    _check_nan(r, "fewer than")
    assert r.n[0] == (0 if method == "bpositive" else 1)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dm", [0.0, 0.1])
def test_all_equal_magnitudes(method, dm):
    extra = {"fmd_bin": 0.1} if (method == "lsq" and dm == 0) else {}
    r = _run([2.0] * 20, method, delta_m=dm, mc=2.0, **extra)
    assert np.isnan(r.b[0]) and r.reason[0] != ""
    assert not np.isinf(r.b).any()


@pytest.mark.parametrize("method", ["mle", "aki", "utsu", "censored"])
def test_every_event_at_mc_with_others_below(method):
    # the events below mc are dropped; the rest all sit in the mc bin
    # (Utsu's half-bin shift would give a finite log10(e)/(dm/2): also reported as unbounded)
    r = _run([1.5, 1.6, 2.0, 2.0, 2.0], method, delta_m=0.1, mc=2.0)
    _check_nan(r, "all magnitudes at mc")
    assert r.n[0] == 3


def test_no_events_above_mc():
    r = bvalue([1.0, 1.1, 1.2], mc=2.0, delta_m=0.1)
    _check_nan(r, "no magnitudes at or above mc")


@pytest.mark.parametrize("method", METHODS)
def test_nan_magnitudes_dropped_or_raised(method):
    m = np.array([2.0, np.nan, 2.3, 2.1, np.nan, 2.6, 2.2, 2.0, 2.9])
    a = _run(m, method, delta_m=0.1)
    b = _run(m[np.isfinite(m)], method, delta_m=0.1)
    np.testing.assert_array_equal(a.b.to_numpy(), b.b.to_numpy())
    assert a.stop[0] == 9 and a.attrs["n_finite"] == 7
    with pytest.raises(ParameterError, match="NaN"):
        _run(m, method, delta_m=0.1, nan_policy="raise")


def test_all_nan_and_infinite():
    _check_nan(bvalue([np.nan, np.nan], delta_m=0.1), "no finite magnitudes")
    with pytest.raises(ParameterError, match="infinite"):
        bvalue([2.0, np.inf], delta_m=0.1)


def test_empty_time_windows_have_a_reason():
    df = pd.DataFrame({"time": [0.0, 0.5, 0.9, 5.0, 5.2, 5.4, 5.5],
                       "magnitude": [2.0, 2.3, 2.1, 2.0, 2.5, 2.2, 2.1]})
    r = bvalue(df, window=1.0, stride=1.0, by="time", delta_m=0.1)
    assert len(r) == 5  # [0,1) ... [4,5); the event at 5.5 is in no full window
    assert r.n.tolist() == [3, 0, 0, 0, 0]
    assert r.reason.tolist()[1:] == ["empty window"] * 4
    assert r.time.tolist() == [0.5, 1.5, 2.5, 3.5, 4.5]
    assert r.b[0] == pytest.approx(nv.tm([2.0, 2.3, 2.1], 2.0, 0.1))


def test_few_events_in_a_window_gives_reason():
    df = pd.DataFrame({"time": [0.0, 0.5, 1.2, 1.4, 1.6], "magnitude": [2.0, 2.3, 2.1, 2.0, 2.5]})
    r = bvalue(df, window=1.0, stride=1.0, by="time", delta_m=0.1, n_min=3)
    assert r.n.tolist() == [2] and r.reason[0] == "fewer than 3 events"


def test_ties_in_bpositive_are_dropped_with_default_dmc():
    m = [2.0, 2.0, 2.0, 2.1, 2.1, 2.3, 2.3, 2.0, 2.4]
    r = bvalue(m, "bpositive", delta_m=0.1)
    assert r.n[0] == 3  # +0.1, +0.2, +0.4; the zero differences are ties
    want, n = nv.bpositive(m, 2.0, 0.1)
    assert n == 3 and r.b[0] == pytest.approx(want, rel=1e-12)
    r0 = bvalue(m, "bpositive", delta_m=0.1, dmc=0.0)  # ties included on request
    assert r0.n[0] == 7


def test_ties_everywhere_in_ib_and_lsq():
    m = np.array([45] * 10 + [46] * 5 + [47] * 2 + [50]) / 20
    assert bvalue(m, "ib", delta_m=0.05).b[0] == pytest.approx(nv.ib(m, None, 0.05), rel=1e-12)
    assert bvalue(m, "lsq", delta_m=0.05).b[0] == pytest.approx(nv.lsq(m, 2.25, 0.05)[0],
                                                                rel=1e-9)


def test_ib_threshold_above_every_event():
    # mu + 2 sigma above the largest event -> N = 0 -> NaN with a reason
    r = bvalue([2.0] * 9 + [2.1], "ib", delta_m=0.1, alpha2=3.5)
    _check_nan(r, "no event at or above")


def test_lsq_single_bin():
    _check_nan(bvalue([2.0, 2.0, 2.0], "lsq", delta_m=0.1), "fewer than 2 magnitude bins")


def test_censored_all_censored():
    _check_nan(bvalue([2.0, 3.0, 3.0], "censored", mc=2.5, delta_m=0.1, saturation=3.0),
               "all events censored")
    with pytest.raises(ParameterError, match="saturation"):
        bvalue([2.0, 3.0], "censored", delta_m=0.1)
    with pytest.raises(ParameterError, match="saturation"):
        bvalue([2.0, 3.0], "censored", delta_m=0.1, saturation=3.03)


@pytest.mark.parametrize("dm", [0.25, 0.03, 0.07])
def test_non_power_of_ten_bins(dm):
    rng = np.random.default_rng(11)
    k = rng.geometric(1 - 10 ** (-dm), 400) - 1
    m = 1.0 + k * dm
    r = bvalue(m, mc=1.0, delta_m=dm)
    assert r.b[0] == pytest.approx(nv.tm(m, 1.0, dm), rel=1e-12)
    assert abs(r.b[0] - 1.0) < 0.25
    # an off-grid mc is moved to the lowest kept bin (m >= mc - dm/2)
    r2 = bvalue(m, mc=1.0 + 0.4 * dm, delta_m=dm)
    assert r2.mc[0] == pytest.approx(1.0) and r2.b[0] == r.b[0]
    assert infer_delta_m(m) == dm  # the gcd of the steps on the 0.05 / 0.01 grid


def test_bin_offset_grid():
    m = np.array([0.11, 0.21, 0.11, 0.41, 0.31, 0.11, 0.21, 0.71])
    r = bvalue(m, mc=0.11, delta_m=0.1)
    assert r.b[0] == pytest.approx(nv.tm(m, 0.11, 0.1), rel=1e-12)


def test_badly_binned_and_bad_parameters():
    with pytest.raises(ParameterError, match="not binned"):
        bvalue([2.0, 2.13, 2.2], delta_m=0.1)
    with pytest.raises(ParameterError, match="delta_m"):
        bvalue([2.0, 2.1], delta_m=-0.1)
    with pytest.raises(ParameterError, match="method"):
        bvalue([2.0, 2.1], method="nope")
    with pytest.raises(ParameterError, match="window"):
        bvalue([2.0, 2.1, 2.2], window=1, delta_m=0.1)
    with pytest.raises(ParameterError, match="window"):
        bvalue([2.0, 2.1, 2.2], window=2.5, delta_m=0.1)
    with pytest.raises(ParameterError, match="by"):
        bvalue([2.0, 2.1, 2.2], window=2, by="strain", delta_m=0.1)
    with pytest.raises(ParameterError, match="uncertainty"):
        bvalue([2.0, 2.1], method="lsq", uncertainty="shibolt", delta_m=0.1)
    with pytest.raises(ParameterError, match="fmd_bin"):
        bvalue([2.01, 2.13], method="lsq", delta_m=0)
    with pytest.raises(ParameterError, match="dmc"):
        bvalue([2.0, 2.1, 2.3], method="bpositive", delta_m=0.1, dmc=0.15)
    with pytest.raises(ParameterError, match="bootstrap"):
        bvalue(np.arange(20) * 0.1, "lsq", window=10, delta_m=0.1, uncertainty="bootstrap")
    with pytest.raises(ParameterError, match="magnitude"):
        bvalue(pd.DataFrame({"x": [1.0]}))
    with pytest.raises(ParameterError, match="mc"):
        bvalue([2.0, 2.1], mc="median", delta_m=0.1)


def test_fewer_hits_than_window_gives_empty_table():
    r = bvalue([2.0, 2.1, 2.2], window=5, delta_m=0.1)
    assert len(r) == 0 and {"b", "b_std", "n", "reason"} <= set(r.columns)


def test_no_inf_anywhere_on_random_small_windows():
    rng = np.random.default_rng(5)
    m = np.round(rng.choice([2.0, 2.05, 2.1, 2.5], 500, p=[0.7, 0.1, 0.1, 0.1]), 2)
    for method in METHODS:
        r = _run(m, method, window=3, stride=1, delta_m=0.05)
        assert not np.isinf(r.b).any() and not np.isinf(r.b_std).any(), method
        assert ((r.reason == "") == np.isfinite(r.b)).all(), method


@pytest.mark.parametrize("window,step", [(float("nan"), 1), ("ten", 1), (10, 0), (10, 1.5),
                                         (10, None)])
def test_bad_hit_window_and_step_are_parameter_errors(window, step):
    with pytest.raises(ParameterError):
        bvalue(np.arange(30) * 0.1, window=window, stride=step, delta_m=0.1)


def test_delta_m_inference():
    # whole-dB amplitudes: 1 dB -> 0.05 even when few distinct values share a larger step
    df = pd.DataFrame({"amplitude_db": [40.0, 45.0, 50.0, 40.0]})
    assert bvalue(df).attrs["delta_m"] == 0.05
    # magnitudes rounded to 0.1 with enough distinct values -> 0.1
    assert infer_delta_m([1.0, 1.1, 1.3, 1.4, 1.7, 2.0]) == 0.1
    # too few distinct values to tell -> the base grid
    assert infer_delta_m([1.0, 1.2, 1.4]) == 0.05
    # continuous
    rng = np.random.default_rng(0)
    assert infer_delta_m(rng.random(50)) == 0.0
    assert bvalue(pd.DataFrame({"amplitude_db": rng.random(20) * 30 + 40})).attrs[
        "delta_m"] == 0.0


def test_no_finite_magnitudes_in_coordinate_windows():
    df = pd.DataFrame({"time": [0.0, 0.5, 1.5, 2.5], "magnitude": [np.nan] * 4})
    r = bvalue(df, window=1.0, stride=1.0, by="time", mc=2.0, delta_m=0.1)
    assert r.reason.tolist() == ["no finite magnitudes", "no finite magnitudes"]
    e = bvalue(pd.DataFrame({"time": [], "magnitude": []}), "lsq", mc=2.0)
    assert e.reason[0] == "no finite magnitudes"
