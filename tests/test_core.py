"""Trace, Stats and Stream: linked fields, the exact time axis, slicing, processing, merging."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from aekit.core import Stats, Stream, Trace
from aekit.errors import ParameterError


def test_linked_fields_stay_consistent():
    tr = Trace(np.zeros(10), sampling_rate=2e6)
    assert tr.stats.delta == 5e-7
    tr.stats.delta = 1e-7
    assert tr.stats.sampling_rate == pytest.approx(1e7, rel=1e-15)
    tr.stats.start_index = 100
    tr.stats.origin_time = 2.0
    assert tr.stats.starttime == pytest.approx(2.0 + 100e-7, abs=1e-15)
    assert tr.stats.npts == 10
    assert tr.stats.endtime == pytest.approx(2.0 + 109e-7, abs=1e-15)
    tr.stats.starttime = 5.0  # moves the origin, keeps the index
    assert tr.stats.start_index == 100
    assert tr.stats.origin_time == pytest.approx(5.0 - 100e-7, abs=1e-15)
    tr.data = np.zeros(3)
    assert tr.stats.npts == 3
    with pytest.raises(AttributeError):
        tr.stats.npts = 5
    with pytest.raises(ParameterError, match="sampling_rate"):
        tr.stats.sampling_rate = 0
    with pytest.raises(ParameterError, match="axis"):
        Trace(np.zeros(2), axis="depth")


def test_inconsistent_rate_and_delta_rejected():
    with pytest.raises(ParameterError, match="delta"):
        Stats(sampling_rate=1e6, delta=2e-6)
    assert Stats(sampling_rate=1e6, delta=1e-6).delta == 1e-6


@settings(max_examples=50, deadline=None)
@given(rate=hst.sampled_from([1e6, 2e6, 5e6, 1e7]), start=hst.integers(0, 10**10),
       origin=hst.floats(0, 1e4))
def test_times_have_no_drift_at_mhz_rates(rate, start, origin):
    """Sample times equal the exact rational value to float64 rounding, however far out."""
    n = 1000
    tr = Trace(np.zeros(n), sampling_rate=rate, start_index=start, origin_time=origin)
    t = tr.times("absolute")
    idx = tr.times("index")
    assert idx[0] == start and idx[-1] == start + n - 1
    dt = Fraction(1, int(rate))
    for i in (0, n // 2, n - 1):
        exact = Fraction(origin) + (start + i) * dt
        assert abs(Fraction(float(t[i])) - exact) <= abs(exact) * 2**-51 + Fraction(1, 10**15)
    # relative times are exact multiples of delta from the first sample
    rel = tr.times()
    assert np.array_equal(rel, np.arange(n) * tr.stats.delta)
    # neighbouring samples never collapse (ObsPy's default 1 us precision would make them equal)
    if origin < 1e3:
        assert np.all(np.diff(t) > 0)


def test_step_axis():
    tr = Trace(np.arange(4.0), delta=3.5e-8, axis="step", start_index=200, units="m/s")
    assert list(tr.times("index")) == [200, 201, 202, 203]
    assert tr.slice(201, 202, by="index").data.tolist() == [1.0, 2.0]
    assert "steps 200..203" in repr(tr)


def test_slice_and_trim_by_time_and_index():
    tr = Trace(np.arange(10.0), sampling_rate=1e6, start_index=5)
    # times of samples: (5 + i) us
    sl = tr.slice(7e-6, 9e-6)
    assert sl.data.tolist() == [2.0, 3.0, 4.0]
    assert sl.stats.start_index == 7
    assert sl.times("absolute")[0] == pytest.approx(7e-6)
    # between samples: inclusive of the samples inside
    assert tr.slice(7.5e-6, 9.5e-6).data.tolist() == [3.0, 4.0]
    assert tr.slice(by="index", start=12).data.tolist() == [7.0, 8.0, 9.0]
    assert len(tr.slice(1.0, 2.0)) == 0
    assert np.shares_memory(sl.data, tr.data)  # a view, like ObsPy
    c = tr.copy().trim(6, 7, by="index")
    assert c.data.tolist() == [1.0, 2.0] and len(tr) == 10
    with pytest.raises(ParameterError, match="by"):
        tr.slice(0, 1, by="sample")


def test_int16_with_calib_and_scaled():
    raw = np.array([-32768, 0, 100, 32767], dtype=np.int16)
    tr = Trace(raw, sampling_rate=1e6, calib=10 / 32768, units="V")
    assert tr.data.dtype == np.int16
    assert np.allclose(tr.scaled(), raw.astype(float) * 10 / 32768)
    assert tr.max() == pytest.approx(-10.0)


def test_detrend_matches_least_squares():
    rng = np.random.default_rng(1)
    x = 3.0 + 0.01 * np.arange(500) + rng.normal(0, 0.1, 500)
    tr = Trace(x.copy(), sampling_rate=1e3).detrend("linear")
    coef = np.polyfit(np.arange(500), x, 1)
    assert np.allclose(tr.data, x - np.polyval(coef, np.arange(500)), atol=1e-10)
    assert Trace(x.copy()).detrend("demean").data.mean() == pytest.approx(0.0, abs=1e-12)


def test_filter_bandpass_passes_band_and_rejects_outside():
    fs = 1e6
    t = np.arange(50000) / fs
    inband = np.sin(2 * np.pi * 150e3 * t)
    x = inband + np.sin(2 * np.pi * 5e3 * t) + np.sin(2 * np.pi * 450e3 * t)
    tr = Trace(x, sampling_rate=fs).filter("bandpass", freqmin=100e3, freqmax=200e3, corners=4)
    mid = slice(5000, 45000)
    assert np.max(np.abs(tr.data[mid] - inband[mid])) < 0.02
    with pytest.raises(ParameterError, match="Nyquist"):
        Trace(x, sampling_rate=fs).filter("lowpass", freq=600e3)


def test_obspy_round_trip_keeps_mhz_timing_and_metadata():
    tr = Trace(np.linspace(-1, 1, 64), sampling_rate=5e6, start_index=1234, origin_time=3.25,
               channel="4", units="V", gain_db=34.0, position=(0.1, 0.2, 0.0), trai=7)
    ob = tr.to_obspy()
    assert ob.stats.sampling_rate == 5e6
    assert abs(float(ob.stats.starttime.timestamp) - tr.stats.starttime) < 1e-9
    back = Trace.from_obspy(ob)
    assert np.array_equal(back.data, tr.data)
    assert back.stats.start_index == 1234
    assert back.stats.starttime == pytest.approx(tr.stats.starttime, abs=1e-9)
    assert back.stats.gain_db == 34.0 and back.stats.trai == 7
    assert back.stats.position == (0.1, 0.2, 0.0)


def test_stream_select_and_merge():
    a = Trace(np.array([1.0, 2.0]), channel="1", start_index=0)
    b = Trace(np.array([3.0, 4.0]), channel="1", start_index=2)
    c = Trace(np.array([9.0]), channel="2", start_index=0)
    st = Stream([b, c, a])
    assert st.channels() == ["1", "2"]
    merged = st.merge()
    assert [tr.stats.channel for tr in merged] == ["1", "2"]
    assert merged[0].data.tolist() == [1.0, 2.0, 3.0, 4.0]
    # identical overlap is fine
    d = Trace(np.array([2.0, 3.0, 4.0, 5.0]), channel="1", start_index=1)
    assert Stream([a, d]).merge()[0].data.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    # conflicting overlap raises
    e = Trace(np.array([7.0, 7.0]), channel="1", start_index=1)
    with pytest.raises(ParameterError, match="overlap"):
        Stream([a, e]).merge()
    # gap: error unless a fill policy is given
    g = Trace(np.array([10.0]), channel="1", start_index=5)
    with pytest.raises(ParameterError, match="gap of 3 samples at index 2"):
        Stream([a, g]).merge()
    assert Stream([a, g]).merge(fill=0.0)[0].data.tolist() == [1, 2, 0, 0, 0, 10]
    assert Stream([a, g]).merge(fill="interpolate")[0].data.tolist() == [1, 2, 4, 6, 8, 10]
    # mismatched rates
    h = Trace(np.array([1.0]), channel="1", start_index=2, sampling_rate=2.0)
    with pytest.raises(ParameterError, match="delta"):
        Stream([a, h]).merge()


def test_plots_draw(tmp_path):
    tr = Trace(np.sin(np.arange(1000) / 10), sampling_rate=1e6, channel="1", units="V")
    ax = tr.plot()
    assert ax.get_xlabel() == "time [µs]"
    fig = Stream([tr, tr.copy()]).plot()
    assert len(fig.axes) == 2
    fig.savefig(tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_obspy_round_trip_of_raw_counts_applies_calib_once():
    raw = np.array([100, -200, 300], dtype=np.int16)
    tr = Trace(raw, sampling_rate=5e6, units="V", calib=3e-6)
    back = Trace.from_obspy(tr.to_obspy())
    assert np.allclose(back.scaled(), raw * 3e-6, rtol=1e-12)
    assert back.max() == pytest.approx(9e-4)
    # a plain ObsPy trace: its calib (units = data * calib) is kept
    import obspy

    ob = obspy.Trace(raw.astype(np.int32), header={"sampling_rate": 100.0, "calib": 0.002})
    assert np.allclose(Trace.from_obspy(ob).scaled(), raw * 0.002)


def test_merge_refuses_records_with_different_gain():
    a = Trace(np.ones(2), channel="1", start_index=0)
    b = Trace(np.ones(2), channel="1", start_index=2, gain_db=40.0)
    with pytest.raises(ParameterError, match="gain_db"):
        Stream([a, b]).merge()


# -- issue 13: every Trace/Stats setter refuses what it cannot hold, as a ParameterError ------
@pytest.mark.parametrize("field, value", [
    ("start_index", 2**70), ("start_index", -(2**70)), ("start_index", 1.5),
    ("start_index", float("inf")), ("start_index", "3"), ("start_index", None),
    ("start_index", True),
    ("sampling_rate", 10**400), ("sampling_rate", "fast"), ("sampling_rate", None),
    ("sampling_rate", 0.0), ("sampling_rate", float("nan")), ("sampling_rate", 1e-320),
    ("delta", 10**400), ("delta", "x"), ("delta", -1.0), ("delta", 1e-320),
    ("origin_time", float("inf")), ("origin_time", 10**400), ("origin_time", "now"),
    ("starttime", float("nan")), ("starttime", [1.0]),
    ("gain_db", float("nan")), ("gain_db", float("inf")), ("gain_db", "34 dB"),
    ("gain_db", None), ("calib", 0.0), ("calib", float("inf")), ("calib", "1"),
    ("pretrigger", 2.5), ("pretrigger", "many"), ("position", (1.0, float("nan"))),
    ("position", 3.0), ("npts", -1),
])
def test_stats_setters_refuse(field, value):
    with pytest.raises(ParameterError) as exc:
        Trace(np.zeros(3), **{field: value})
    assert exc.value.name == field
    if field != "npts":
        tr = Trace(np.zeros(3))
        with pytest.raises(ParameterError):
            setattr(tr.stats, field, value)


def test_stats_setters_accept_numpy_and_integral_values():
    tr = Trace(np.zeros(3), start_index=np.int64(2**62 - 10), sampling_rate=np.float32(1e6),
               gain_db=np.float64(34), pretrigger=np.int32(5), position=np.array([1, 2, 3]))
    assert tr.stats.start_index == 2**62 - 10 and isinstance(tr.stats.start_index, int)
    assert tr.stats.gain_db == 34.0 and tr.stats.pretrigger == 5
    assert tr.stats.position == (1.0, 2.0, 3.0)
    tr.stats.start_index = 7.0
    assert tr.stats.start_index == 7 and isinstance(tr.stats.start_index, int)


def test_starttime_that_overflows_is_refused():
    tr = Trace(np.zeros(3), start_index=2**62, delta=1e300)
    with pytest.raises(ParameterError, match="starttime"):
        tr.stats.starttime = 0.0


def test_slice_with_bad_bounds():
    tr = Trace(np.arange(5.0), sampling_rate=1.0)
    with pytest.raises(ParameterError):
        tr.slice("a", 3)
    with pytest.raises(ParameterError):
        tr.slice(float("nan"), 3)
    assert tr.slice(-float("inf"), float("inf")).data.tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ParameterError):
        tr.slice(2**70, None, by="index")
