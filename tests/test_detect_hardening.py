"""Detector hardening (issues 13 and 14): streaming in tiny chunks, many short traces, clipped
input, thresholds above full scale, DC offsets, and parameters that used to raise raw errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from aekit.cli import main
from aekit.core import Stream, Trace
from aekit.errors import ParameterError
from aekit.hits import HitDetector, detect
from naive_detect import naive_detect, naive_spectrum

FS = 1e6


def _long_hit_signal(n=24_000):
    t = np.arange(n)
    x = np.zeros(n)
    x[2000:14000] = np.sin(2 * np.pi * t[2000:14000] / 9.0) * 2.0      # a 12k-sample hit
    x[18000:18300] = np.sin(2 * np.pi * t[18000:18300] / 5.0) * 1.5
    return x


def test_chunk_size_one_equals_whole_with_spectra_and_waveforms():
    """The open hit's tail is kept in one growing buffer (amortised O(1) per sample), so 24,000
    one-sample feeds inside a 12,000-sample hit finish and give the whole-array catalogue."""
    x = _long_hit_signal()
    kw = dict(hdt="30us", pdt="20us", sampling_rate=FS, keep_waveforms=True,
              pretrigger="64 samples")
    whole = detect(x, 1.0, **kw)
    ones = detect(x, 1.0, chunk_size=1, **kw)
    assert len(whole) == 2
    pd.testing.assert_frame_equal(pd.DataFrame(ones).drop(columns="waveform"),
                                  pd.DataFrame(whole).drop(columns="waveform"), check_exact=True)
    for a, b in zip(ones.waveform, whole.waveform):
        np.testing.assert_array_equal(a.data, b.data)
    ref = naive_detect(x, 1.0, fs=FS, hdt=30, pdt=20)
    assert [r["step"] for r in ref] == whole.step.tolist()
    fp, fc = naive_spectrum(list(ref[1]["waveform"]), FS)
    assert float(whole.frequency_peak[1]) == pytest.approx(fp)


def test_spectrum_window_is_the_first_samples_of_the_hit():
    x = _long_hit_signal()
    cat = detect(x, 1.0, hdt="30us", sampling_rate=FS, spectrum_window="256 samples")
    ref = naive_detect(x, 1.0, fs=FS, hdt=30)
    for k, r in enumerate(ref):
        fp, fc = naive_spectrum(list(r["waveform"][:256]), FS)
        assert float(cat.frequency_peak[k]) == pytest.approx(fp, rel=1e-12)
        assert float(cat.frequency_centroid[k]) == pytest.approx(fc, rel=1e-9)
    # streaming in chunks gives the same (only the window is kept of the open hit)
    det = HitDetector(1.0, sampling_rate=FS, hdt="30us", spectrum_window="256 samples")
    parts = [det.feed(x[i:i + 777]) for i in range(0, x.size, 777)] + [det.flush()]
    got = pd.concat([pd.DataFrame(p) for p in parts if len(p)], ignore_index=True)
    pd.testing.assert_frame_equal(got, pd.DataFrame(cat), check_exact=True)
    assert det._tb.size <= 4096           # never held the 12k-sample hit


def test_many_short_traces_equal_one_by_one():
    """A Stream of short records is run as one batch; each record gives what it gives alone."""
    rng = np.random.default_rng(5)
    traces = []
    for k in range(60):
        x = (rng.standard_normal(800) * 0.2).astype(np.float32)
        at = rng.integers(0, 700)
        x[at:at + 90] += np.float32(rng.uniform(1, 3)) * np.sin(np.arange(90) / 2.0).astype(
            np.float32)
        if k % 7 == 0:
            x[-3:] = 2.5                      # a hit still open at the end of the record
        if k % 5 == 0:
            x[0] = -2.0                       # a crossing on the first sample
        traces.append(Trace(x, sampling_rate=FS, units="V", channel=str(k % 3),
                            start_index=10_000 * k + 7, origin_time=0.5))
    kw = dict(hdt="12us", pdt="5us", hlt="20us", max_duration="60us")
    batch = pd.DataFrame(detect(Stream(traces), 1.0, **kw))
    one = pd.concat([pd.DataFrame(detect(tr, 1.0, **kw)) for tr in traces], ignore_index=True)
    one = one.sort_values(["time", "channel"], kind="stable").reset_index(drop=True)
    assert len(batch) > 60
    pd.testing.assert_frame_equal(batch, one, check_exact=True)
    # and against the slow reference, record by record
    for tr in traces[:5]:
        ref = naive_detect(tr.data, 1.0, fs=FS, hdt=12, pdt=5, hlt=20, max_duration=60,
                           start_index=tr.stats.start_index, origin_time=0.5)
        got = batch[batch.step.between(tr.stats.start_index, tr.stats.end_index - 1)]
        assert got.step.tolist() == [r["step"] for r in ref]
        np.testing.assert_allclose(got.energy, [r["energy"] for r in ref], rtol=1e-12)


def test_clipped_int16_is_flagged_saturated():
    x = np.zeros(3000, np.int16)
    t = np.arange(400)
    x[100:500] = np.clip(np.sin(t / 3.0) * 40000, -32768, 32767).astype(np.int16)   # clipped
    x[2000:2400] = (np.sin(t / 3.0) * 20000).astype(np.int16)
    cat = detect(x, 1000 * 3e-6, hdt="50us", sampling_rate=FS, calib=3e-6)
    assert cat.saturated.tolist() == [True, False]
    # floats: with the full scale given
    y = x.astype(np.float64) * 3e-6
    cat = detect(y, 3e-3, hdt="50us", sampling_rate=FS, full_scale=32767 * 3e-6)
    assert cat.saturated.tolist() == [True, False]
    assert not detect(y, 3e-3, hdt="50us", sampling_rate=FS).saturated.any()   # unknown scale


def test_threshold_above_full_scale_warns():
    x = np.zeros(100, np.int16)
    with pytest.warns(UserWarning, match="above the full scale"):
        assert len(detect(x, 40000.0, hdt="5us", sampling_rate=FS)) == 0
    tr = Trace(np.zeros(100), sampling_rate=FS, units="V", full_scale=0.5)
    with pytest.warns(UserWarning, match="above the full scale"):
        detect(tr, 0.6, hdt="5us")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        detect(tr, 0.4, hdt="5us")


def test_dc_offset_gives_no_spurious_frequency():
    """A pure DC offset above threshold used to report a centroid of tens of kHz (the zero-padded
    box's sidelobes); the spectrum is now taken of the hit minus its mean."""
    x = np.full(3000, 0.2)
    c = detect(x, 0.1, hdt="20us", sampling_rate=FS).iloc[0]
    assert math.isnan(c.frequency_centroid) and math.isnan(c.frequency_peak)
    # a 100 kHz tone on a DC offset: the peak is the tone, as without the offset
    t = np.arange(4096) / FS
    tone = 0.05 * np.sin(2 * np.pi * 100e3 * t)
    a = detect(tone + 0.2, 0.1, hdt="20us", sampling_rate=FS).iloc[0]
    b = detect(tone, 0.01, hdt="20us", sampling_rate=FS).iloc[0]
    assert a.frequency_peak == pytest.approx(100e3, abs=FS / 4096)
    assert b.frequency_peak == pytest.approx(100e3, abs=FS / 4096)


@pytest.mark.parametrize("kw,name", [
    (dict(hdt=1e300), "hdt"),
    (dict(hdt="20us", pdt=1e300), "pdt"),
    (dict(hdt="20us", hlt=1e300), "hlt"),
    (dict(hdt="20us", max_duration=1e300), "max_duration"),
    (dict(hdt="20us", sampling_rate=1e300), "hdt"),
    (dict(hdt="20us", sampling_rate="fast"), "sampling_rate"),
    (dict(hdt="20us", calib="x"), "calib"),
    (dict(hdt="20us", gain_db="x"), "gain_db"),
    (dict(hdt="20us", gain_db=float("inf")), "gain_db"),
    (dict(hdt="20us", start_index="x"), "start_index"),
    (dict(hdt="20us", start_index=1.5), "start_index"),
    (dict(hdt="20us", origin_time="x"), "origin_time"),
    (dict(hdt="20us", db_reference="x"), "db_reference"),
    (dict(hdt="20us", energy_scale="x"), "energy_scale"),
    (dict(hdt="20us", spectrum_window="0 samples"), "spectrum_window"),
])
def test_bad_parameters_raise_parameter_error_naming_them(kw, name):
    kw = {"sampling_rate": FS, **kw}
    with pytest.raises(ParameterError) as e:
        HitDetector(0.5, **kw)
    assert e.value.name == name


def test_threshold_in_db_beyond_float_range():
    with pytest.raises(ParameterError, match="threshold"):
        HitDetector("1e308dB", sampling_rate=FS, hdt="20us")


@pytest.mark.parametrize("extra,hint", [
    (["--threshold", "40", "--hdt", "250us"], "40dB"),
    (["--threshold", "40dB", "--hdt", "250"], "250us"),
    (["--threshold", "40dB", "--hdt", "250us", "--pdt", "50"], "50us"),
])
def test_cli_refuses_unitless_values_for_physical_traces(tmp_path, capsys, extra, hint):
    src = tmp_path / "rec.npy"
    np.save(src, np.zeros(1000))
    out = tmp_path / "h.csv"
    rc = main(["detect", str(src), "--sampling-rate", "1e6", "--units", "V", *extra,
               "-o", str(out), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and hint in err[0] and "no unit" in err[0]
    assert not out.exists()


def test_fast_catalogue_equals_make_catalogue():
    """The detector builds its Catalogue in one go; it must equal make_catalogue's, dtypes too."""
    from aekit.catalogue import make_catalogue
    from aekit.hits.detector import _fast_catalogue

    x = _long_hit_signal()
    det = HitDetector(1.0, sampling_rate=FS, hdt="30us", keep_waveforms=True)
    cols = det._feed_cols(x)
    assert det._flush_cols() is None and len(cols["step"]) == 2
    fast = _fast_catalogue(cols, units={"energy": "eu"}, settings={"a": 1}, files=["f"])
    ref = make_catalogue(cols, source="detected", units={"energy": "eu"}, settings={"a": 1},
                         files=["f"])
    pd.testing.assert_frame_equal(pd.DataFrame(fast).drop(columns="waveform"),
                                  pd.DataFrame(ref).drop(columns="waveform"), check_exact=True)
    assert list(fast.columns) == list(ref.columns)
    assert fast.attrs == ref.attrs
    empty = HitDetector(1.0, sampling_rate=FS, hdt="30us").feed(np.zeros(5))
    assert list(empty.columns) == list(detect(x, 1.0, hdt="30us", sampling_rate=FS).columns)
    assert str(empty.step.dtype) == "Int64" and str(empty.channel.dtype) == "string"


def test_a_hit_is_returned_by_the_feed_that_decides_it():
    """A hit whose HDT runs out inside a chunk comes back from that feed (the block fast path
    stops where the hit ends), also after long in-hit blocks."""
    x = np.zeros(5000)
    x[100:3000] = np.sin(np.arange(2900) / 2.0) * 2.0
    det = HitDetector(1.0, sampling_rate=FS, hdt="20us")
    # the last crossing is near 2999, HDT (20 samples) runs out near 3020, inside the chunk's
    # last block [2560, 3050), which has crossings
    first = det.feed(x[:3050])
    assert len(first) == 1 and int(first.step[0]) == 102   # sin(1) * 2 is the first >= 1
    assert len(det.feed(x[3050:])) == 0 and len(det.flush()) == 0
