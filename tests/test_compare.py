"""Metrics of aekit.compare on constructed catalogues with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from aekit.catalogue import make_catalogue
from aekit.compare import (
    compare,
    ks_distance,
    last_drop,
    onset,
    read_curve,
    spearman_on_grid,
    stage_masks,
)
from aekit.errors import FormatError, ParameterError


def _cat(time, source="mtm", energy=None, unit="J", **cols):
    data = {"time": np.asarray(time, dtype=float), **cols}
    if energy is not None:
        data["energy"] = np.asarray(energy, dtype=float)
    return make_catalogue(data, source=source, units={"energy": unit} if unit else None)


def _gr_db(n, seed, b=1.0, a_min=40):
    """Integer dB amplitudes with a Gutenberg-Richter tail of slope b (magnitude A_dB / 20)."""
    rng = np.random.default_rng(seed)
    m = a_min / 20 + rng.exponential(1 / (b * np.log(10)), n)
    return np.round(m * 20)


# --- identical, scaled and shifted copies ---------------------------------------------------------
def test_identical_catalogues_score_perfect_similarity():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 100, 300))
    e = rng.lognormal(0, 2, 300)
    a = _cat(t, energy=e)
    perm = rng.permutation(300)  # row order must not matter
    b = _cat(t[perm], energy=e[perm])
    comp = compare({"a": a, "b": b}, x="time", bvalue=False)
    p = comp.pairs.loc["a/b"]
    assert p["spearman_hits"] == 1.0 and p["spearman_energy"] == 1.0
    assert p["ks_hits"] == 0.0 and p["ks_energy"] == 0.0
    assert p["spearman_rate_hits"] == 1.0 and p["spearman_rate_energy"] == 1.0
    assert p["hits_ratio"] == 1.0 and p["energy_ratio"] == 1.0
    assert comp.metrics.loc["b", "ks_hits_to_ref"] == 0.0


@pytest.mark.parametrize("k", [4.0, 0.05, 1e-10])
def test_energy_scaled_copy_gives_ratio_k(k):
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 10, 120))
    e = rng.lognormal(-3, 1.5, 120)
    comp = compare({"ref": _cat(t, energy=e), "scaled": _cat(t, energy=k * e)}, x="time",
                   bvalue=False)
    ratio = comp.pairs.loc["ref/scaled", "energy_ratio"]
    if k == 4.0:  # scaling by a power of two is exact in floating point
        assert 1.0 / ratio == 4.0
    assert 1.0 / ratio == pytest.approx(k, rel=1e-14)
    assert comp.metrics.loc["scaled", "energy_ratio_to_ref"] == pytest.approx(k, rel=1e-14)
    assert comp.metrics.loc["scaled", "energy_total"] == pytest.approx(k * math.fsum(e),
                                                                       rel=1e-14)
    # the shapes are the same: energy curves agree perfectly
    assert comp.pairs.loc["ref/scaled", "ks_energy"] == pytest.approx(0.0, abs=1e-12)


def test_energy_in_different_units_is_not_divided():
    t = np.arange(1.0, 11.0)
    comp = compare({"lab": _cat(t, "lab-hardware", np.ones(10), "eu"),
                    "mtm": _cat(t, "mtm", np.ones(10), "J"),
                    "raw": _cat(t, "pvbm", np.ones(10), None)}, x="time", bvalue=False)
    assert np.isnan(comp.pairs.loc["lab/mtm", "energy_ratio"])
    assert comp.pairs.loc["lab/mtm", "energy_note"] == "not comparable: eu vs J"
    assert np.isnan(comp.pairs.loc["mtm/raw", "energy_ratio"])
    assert "not stated" in comp.pairs.loc["mtm/raw", "energy_note"]
    # shape scores do not depend on the unit
    assert comp.pairs.loc["lab/mtm", "ks_energy"] == 0.0


@pytest.mark.parametrize("shift, expected", [(10.0, 0.10), (2.5, 0.03), (0.0, 0.0)])
def test_time_shifted_copy_gives_known_ks_distance(shift, expected):
    t = np.arange(100.0)  # F_a(t) = (floor(t) + 1) / 100 on [0, 99]
    comp = compare({"a": _cat(t + 1, energy=np.full(100, 2.0)),
                    "b": _cat(t + 1 + shift, energy=np.full(100, 2.0))}, x="time",
                   bvalue=False)
    ks = comp.pairs.loc["a/b", "ks_hits"]
    assert ks == pytest.approx(expected, abs=1e-15)
    assert ks == pytest.approx(sps.ks_2samp(t, t + shift).statistic, abs=1e-15)
    assert comp.pairs.loc["a/b", "ks_energy"] == pytest.approx(expected, abs=1e-15)


def _naive_ks(a, b):
    """sup |F_a - F_b| by counting, at every value of either sample."""
    return max(abs(sum(u <= v for u in a) / len(a) - sum(u <= v for u in b) / len(b))
               for v in set(a) | set(b))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 30), min_size=1, max_size=40),
       st.lists(st.integers(0, 30), min_size=1, max_size=40))
def test_ks_distance_matches_naive_counting(a, b):
    assert ks_distance(a, b) == pytest.approx(_naive_ks(a, b), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 20), st.integers(1, 5)), min_size=1, max_size=30),
       st.lists(st.tuples(st.integers(0, 20), st.integers(1, 5)), min_size=1, max_size=30))
def test_weighted_ks_equals_ks_of_repeated_samples(a, b):
    xa, wa = np.array(a).T
    xb, wb = np.array(b).T
    naive = _naive_ks(np.repeat(xa, wa).tolist(), np.repeat(xb, wb).tolist())
    assert ks_distance(xa, xb, wa, wb) == pytest.approx(naive, abs=1e-12)


def test_spearman_on_grid_with_ties_matches_hand_value():
    # F_a = .25 .5 .75 1, F_b = .75 .75 .75 1: ranks (1 2 3 4) and (2 2 2 4)
    rho = spearman_on_grid([0, 1, 2, 3], [0, 0, 0, 3], [0.5, 1.5, 2.5, 3.5])
    assert rho == pytest.approx(3 / math.sqrt(15), abs=1e-14)
    assert np.isnan(spearman_on_grid([5.0], [0.0, 1.0], [0.5, 1.5]))  # constant curve


# --- stages, onset, drops ---------------------------------------------------------------------
def _curve_peak_at_50():
    """Linear strain 1e-4 per s, stress rising to 150 MPa at t = 50 s, then falling."""
    t = np.linspace(0, 70, 141)
    stress = np.where(t <= 50, 3e6 * t, 150e6 - 4e6 * (t - 50))
    return pd.DataFrame({"time": t, "strain": 1e-4 * t, "stress": stress})


def test_counts_and_energy_per_stage_on_constructed_catalogue():
    # peak strain 0.005; pre-peak: strain < 0.0035 (t < 35 s); peak stage to t = 52.5 s
    pre_t = [1, 5, 10, 20, 30, 33, 34.9]
    peak_t = [35.1, 40, 45, 50, 52.4]
    post_t = [53, 60, 69]
    t = np.array(pre_t + peak_t + post_t, dtype=float)
    e = np.r_[np.full(7, 1.0), np.full(5, 10.0), np.full(3, 100.0)]
    rng = np.random.default_rng(0)
    order = rng.permutation(t.size)
    cat = _cat(t[order], energy=e[order])
    comp = compare({"mtm": cat}, curves={"mtm": _curve_peak_at_50()}, bvalue=False)
    m = comp.metrics.loc["mtm"]
    assert (m["n_pre_peak"], m["n_peak_stage"], m["n_post_peak"]) == (7, 5, 3)
    assert m["peak_to_pre_ratio"] == pytest.approx(5 / 7)
    assert (m["energy_pre_peak"], m["energy_peak_stage"], m["energy_total"]) == (7, 50, 357)
    assert m["peak_time"] == 50.0 and m["peak_stress"] == 150e6
    assert m["peak_x"] == pytest.approx(0.005, rel=1e-12)
    assert m["first_x"] == pytest.approx(1e-4)
    # the same rows on the time axis and normalised give the same stages
    for x in ("time", "normalised"):
        mx = compare({"mtm": cat}, curves={"mtm": _curve_peak_at_50()}, x=x,
                     bvalue=False).metrics.loc["mtm"]
        assert (mx["n_pre_peak"], mx["n_peak_stage"], mx["n_post_peak"]) == (7, 5, 3)


def test_stage_ratios_between_catalogues():
    curve = _curve_peak_at_50()
    a = _cat([10, 20, 30, 40, 50])          # 3 pre, 2 peak stage
    b = _cat([10, 40, 41, 42, 43, 44, 45])  # 1 pre, 6 peak stage
    p = compare({"a": a, "b": b}, curves={"a": curve, "b": curve},
                bvalue=False).pairs.loc["a/b"]
    assert (p["pre_peak_ratio"], p["peak_stage_ratio"], p["hits_ratio"]) == (3.0, 2 / 6, 5 / 7)


def test_stage_masks_boundaries():
    pre, peak, post = stage_masks([0.1, 0.69, 0.7, 1.0, 1.05, 1.2], 1.0)
    assert pre.tolist() == [True, True, False, False, False, False]
    assert peak.tolist() == [False, False, True, True, True, False]
    assert post.tolist() == [False] * 5 + [True]
    pre, peak, post = stage_masks([1, 4, 6], 10.0, stage_fraction=0.5, post_peak=0.0)
    assert pre.tolist() == [True, True, False] and peak.tolist() == [False, False, True]
    with pytest.raises(ParameterError, match="x_peak"):
        stage_masks([1.0], 0.0)


def test_onset_is_where_the_cumulative_count_reaches_one_percent():
    x = np.arange(1, 201) * 0.1  # 200 rows: 1 % is the 2nd row
    assert onset(x[::-1], 0.01) == pytest.approx(0.2)
    assert onset(x, 0.0) == pytest.approx(0.1)
    assert onset(x, 0.5) == pytest.approx(10.0)  # the 100th row
    assert onset(np.arange(1, 301) * 1.0, 0.01) == 3.0  # 0.01 * 300 is 3.0000000000000004
    comp = compare({"c": _cat(x)}, x="time", bvalue=False, onset_fraction=0.05)
    assert comp.metrics.loc["c", "onset_x"] == pytest.approx(1.0)  # the 10th row
    assert comp.metrics.loc["c", "onset_norm"] == pytest.approx(1.0 / 20.0)


def test_last_drop_on_constructed_series():
    assert last_drop([0, 1, 2, 3, 4, 5, 6], [1.0, 1.5, 1.4, 1.6, 1.0, 1.1, 0.9], 0.3) == \
        (3.0, 6.0, 1.6, 0.9)
    assert last_drop([0, 1, 2, 3], [2.0, 1.0, 2.0, 1.5], 0.4) == (2.0, 3.0, 2.0, 1.5)
    # the 0.3 dip is below the threshold: the last drop is the first one
    assert last_drop([0, 1, 2, 3, 4], [2.0, 1.0, 2.0, 1.7, 1.9], 0.4) == (0.0, 1.0, 2.0, 1.0)
    assert all(np.isnan(last_drop([0, 1, 2], [1.0, 2.0, 3.0], 0.1)))
    assert last_drop([0, 1, 2, 3], [1.0, np.nan, 3.0, 1.0], 0.5) == (2.0, 3.0, 3.0, 1.0)


def test_long_cumulative_energy_curves_are_thinned_but_end_at_the_total():
    from aekit.compare import MAX_CURVE_POINTS

    n = 3 * MAX_CURVE_POINTS
    e = np.random.default_rng(4).lognormal(0, 1, n)
    comp = compare({"big": _cat(np.linspace(1, 2, n), energy=e)}, x="time", bvalue=False)
    cum = comp.data["energy"].query("series == 'cum_energy'")
    assert len(cum) <= MAX_CURVE_POINTS + 1
    assert cum["y"].iloc[-1] == pytest.approx(math.fsum(e), rel=1e-12)
    assert cum["x"].iloc[0] == 1.0 and cum["x"].iloc[-1] == 2.0
    np.testing.assert_allclose(cum["y"], np.cumsum(e)[np.searchsorted(
        np.linspace(1, 2, n), cum["x"])], rtol=1e-12)


# --- axes and strain interpolation --------------------------------------------------------------
def test_strain_is_interpolated_from_the_curve_like_np_interp():
    ct = np.array([0.0, 10.0, 20.0, 40.0, 50.0])
    cs = np.array([0.0, 0.001, 0.0015, 0.004, 0.0042])
    curve = pd.DataFrame({"time": ct, "strain": cs, "stress": [0, 50e6, 80e6, 120e6, 90e6]})
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 55, 60)  # some beyond the curve: np.interp holds the end value
    comp = compare({"lab": _cat(t, "lab-hardware")}, curves={"lab": curve}, bvalue=False)
    got = comp.catalogues["lab"]
    np.testing.assert_array_equal(got["strain"].to_numpy(), np.interp(got["time"], ct, cs))
    np.testing.assert_array_equal(comp.positions["lab"], np.interp(np.sort(t), ct, cs))
    assert comp.metrics.loc["lab", "peak_x"] == 0.004
    # a partly filled strain column keeps its values; only the gaps are interpolated
    s = np.where(np.arange(60) % 2 == 0, 1e-3, np.nan)
    comp = compare({"lab": _cat(t, "lab-hardware", strain=s, row=np.arange(60))},
                   curves={"lab": curve}, bvalue=False)
    got = comp.catalogues["lab"]
    s_rows = s[got["row"].to_numpy()]
    want = np.where(np.isfinite(s_rows), s_rows, np.interp(got["time"], ct, cs))
    np.testing.assert_array_equal(got["strain"].to_numpy(), want)
    np.testing.assert_array_equal(comp.positions["lab"], want)


def test_normalised_axis_puts_the_peak_at_one():
    curve = _curve_peak_at_50()
    with_curve = _cat([10.0, 25.0, 60.0])
    without = _cat([2.0, 4.0, 8.0])  # no strain, no curve: time / last time
    partial = _cat([1.0, 2.0, 5.0], strain=[0.001, np.nan, 0.003])  # incomplete strain: time
    comp = compare({"a": with_curve, "b": without, "c": partial}, curves={"a": curve},
                   x="normalised", bvalue=False)
    np.testing.assert_array_equal(comp.positions["c"], [0.2, 0.4, 1.0])
    assert comp.metrics.loc["c", "x_basis"] == "time"
    np.testing.assert_allclose(comp.positions["a"], [0.2, 0.5, 1.2], rtol=1e-12)
    np.testing.assert_array_equal(comp.positions["b"], [0.25, 0.5, 1.0])
    assert comp.metrics.loc["a", "x_basis"] == "strain"
    assert comp.metrics.loc["b", "x_basis"] == "time"
    assert comp.metrics.loc["b", "peak_from"] == "end"
    st = comp.data["hits"].query("catalogue == 'a' and series == 'stress'")
    assert st["x"].iloc[np.argmax(st["y"].to_numpy())] == pytest.approx(1.0)


# --- b-value glue ----------------------------------------------------------------------------
def test_bvalues_are_the_lsq_windows_of_aekit_stats():
    from aekit.stats import bvalue

    n = 400
    t = np.linspace(1.0, 100.0, n)
    db = _gr_db(n, seed=7)
    cat = _cat(t, "lab-hardware", amplitude_db=db, strain=t * 1e-4)
    comp = compare({"lab": cat}, bvalue_window=50, bvalue_step=25, b_drop=0.3)
    ref = bvalue(cat.assign(magnitude=db / 20), method="lsq", window=50, step=25)
    got = comp.bvalues["lab"]
    np.testing.assert_array_equal(got["b"].to_numpy(), ref["b"].to_numpy())
    np.testing.assert_array_equal(got["x"].to_numpy(), ref["strain"].to_numpy())
    b = ref["b"].to_numpy()
    m = comp.metrics.loc["lab"]
    assert (m["b_min"], m["b_max"], m["b_windows"]) == (b.min(), b.max(), b.size)
    d = last_drop(ref["strain"].to_numpy(), b, 0.3)
    assert (m["b_drop_start"], m["b_drop_end"]) == (d[0], d[1])
    assert m["b_drop_start_norm"] == pytest.approx(d[0] / (100.0 * 1e-4))
    # too few magnitudes: no b-value, and the reason is recorded
    small = compare({"s": _cat(t[:20], magnitude=db[:20] / 20)}, x="time")
    assert small.metrics.loc["s", "b_windows"] == 0
    assert "window" in small.metrics.loc["s", "b_note"]


def test_a_failing_bvalue_is_noted_and_the_other_metrics_stay(monkeypatch):
    import aekit.stats

    def refuse(*args, **kwargs):
        raise ParameterError("magnitudes", 2.013, "not binned")

    monkeypatch.setattr(aekit.stats, "bvalue", refuse)
    t = np.linspace(1.0, 10.0, 60)
    comp = compare({"a": _cat(t, amplitude_db=np.full(60, 45.0))}, x="time")
    m = comp.metrics.loc["a"]
    assert m["b_windows"] == 0 and m["b_note"].startswith("b-value failed: parameter")
    assert m["n_total"] == 60 and np.isnan(m["b_min"])


def test_magnitudes_missing_in_the_column_come_from_amplitude_db():
    comp = compare({"a": _cat([1.0, 2.0], magnitude=[2.5, np.nan], amplitude_db=[40.0, 47.0])},
                   x="time", bvalue=False)
    assert comp.catalogues["a"]["magnitude"].tolist() == [2.5, 47.0 / 20]


def test_continuous_magnitudes_use_the_same_estimator():
    from aekit.compare import CONTINUOUS_FMD_BIN
    from aekit.stats import bvalue

    rng = np.random.default_rng(2)
    mw = -6.0 + rng.exponential(1 / np.log(10), 200)  # continuous Mw, b = 1
    cat = _cat(np.linspace(1, 10, 200), magnitude=mw)
    comp = compare({"mtm": cat}, x="time", bvalue_window=100, bvalue_step=50)
    ref = bvalue(cat, method="lsq", window=100, step=50, fmd_bin=CONTINUOUS_FMD_BIN)
    np.testing.assert_array_equal(comp.bvalues["mtm"]["b"].to_numpy(), ref["b"].to_numpy())


# --- curves from CSV and bad input -------------------------------------------------------------
def test_read_curve_converts_units(tmp_path):
    p = tmp_path / "load.csv"
    p.write_text("# lab load curve\ntime (ms),stress [MPa],strain_%\n2000,10,0.1\n0,0,0\n")
    c = read_curve(p)
    assert c["time"].tolist() == [0.0, 2.0]
    assert c["stress"].tolist() == [0.0, 10e6]
    assert c["strain"].tolist() == [0.0, 0.001]
    q = tmp_path / "plain.csv"
    q.write_text("time,stress\n0,0\n1,5e6\n")
    assert list(read_curve(q).columns) == ["time", "stress"]
    with pytest.raises(FormatError, match="stress"):
        (tmp_path / "bad.csv").write_text("time,load\n0,1\n1,2\n")
        read_curve(tmp_path / "bad.csv")
    with pytest.raises(FormatError, match="unknown unit"):
        (tmp_path / "unit.csv").write_text("time,stress [psi]\n0,1\n1,2\n")
        read_curve(tmp_path / "unit.csv")
    with pytest.raises(FormatError, match="no such"):
        read_curve(tmp_path / "missing.csv")


def test_read_curve_takes_a_dem_history_as_it_is(tmp_path):
    """A run folder's history.csv: stress_top/stress_bottom/cracks are quantities, not units."""
    p = tmp_path / "history.csv"
    p.write_text("step,time,strain,stress,stress_top,stress_bottom,cracks\n"
                 "0,0.0,0.0,0.0,0.0,0.0,0\n100,1e-5,1e-4,2e6,2.2e6,1.8e6,3\n")
    c = read_curve(p)
    assert list(c.columns) == ["time", "stress", "strain"]
    assert c["stress"].tolist() == [0.0, 2e6] and c["strain"].tolist() == [0.0, 1e-4]
    # the Parquet twin gives the same curve
    pd.read_csv(p).to_parquet(tmp_path / "history.parquet")
    pd.testing.assert_frame_equal(read_curve(tmp_path / "history.parquet"), c)
    # a known unit after the underscore is still a unit; two columns for one quantity are not
    (tmp_path / "kpa.csv").write_text("time_ms,stress_kPa\n0,0\n1000,5\n")
    k = read_curve(tmp_path / "kpa.csv")
    assert k["time"].tolist() == [0.0, 1.0] and k["stress"].tolist() == [0.0, 5e3]
    with pytest.raises(FormatError, match="both stress"):
        (tmp_path / "two.csv").write_text("time,stress,stress [MPa]\n0,0,0\n1,1,1\n")
        read_curve(tmp_path / "two.csv")


def test_bad_input_raises_parameter_errors_naming_the_problem():
    cat = _cat([1.0, 2.0])
    with pytest.raises(ParameterError, match="'x'"):
        compare({"a": cat}, x="depth")
    with pytest.raises(ParameterError, match="strain"):
        compare({"a": cat}, x="strain")
    with pytest.raises(ParameterError, match="curves"):
        compare({"a": cat}, curves={"b": _curve_peak_at_50()}, x="time")
    with pytest.raises(ParameterError, match="stress"):
        compare({"a": cat}, curves={"a": pd.DataFrame({"time": [0, 1]})}, x="time")
    with pytest.raises(ParameterError, match="time"):
        compare({"a": make_catalogue({"energy": [1.0]}, source="mtm")}, x="time")
    with pytest.raises(ParameterError, match="empty"):
        compare({"a": _cat([])}, x="time")
    with pytest.raises(ParameterError, match="energ"):
        compare({"a": _cat([1.0, 2.0], energy=[1.0, -1.0])}, x="time")
    with pytest.raises(ParameterError, match="reference"):
        compare({"a": cat}, x="time", reference="z")
    for bad in ({"stage_fraction": 1.5}, {"post_peak": -0.1}, {"onset_fraction": 2.0},
                {"b_drop": 0.0}, {"bins": 0}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            compare({"a": cat}, x="time", **bad)
