"""The hit detector against the slow reference in tests/naive_detect.py and analytic cases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from aekit.catalogue import make_catalogue
from aekit.core import Stream, Trace
from aekit.errors import ParameterError
from aekit.hits import HitDetector, detect
from naive_detect import naive_detect, naive_spectrum

FS = 1e6
INT_COLS = ("step", "counts", "counts_to_peak", "cut")
FLOAT_COLS = ("time", "amplitude", "amplitude_db", "rise_time", "duration", "energy",
              "signal_strength", "rms", "asl", "frequency_avg", "magnitude")


def samples(n):
    return None if n is None else f"{n} samples"


def run(x, thr, *, hdt, pdt=None, hlt=0, md=None, origin="hdt", chunk=None, **kw):
    """aekit.hits.detect with timing parameters in samples."""
    return detect(x, thr, hdt=samples(hdt), pdt=samples(pdt), hlt=samples(hlt),
                  max_duration=samples(md), hlt_origin=origin, sampling_rate=kw.pop("fs", FS),
                  chunk_size=chunk or (1 << 22), **kw)


def assert_matches_naive(cat, ref, rtol=1e-12):
    assert len(cat) == len(ref), f"{len(cat)} hits, reference {len(ref)}"
    for k, r in enumerate(ref):
        row = cat.iloc[k]
        for c in INT_COLS:
            assert row[c] == r[c], (k, c, row[c], r[c])
        for c in FLOAT_COLS:
            a, b = float(row[c]), float(r[c])
            if math.isnan(b):
                assert math.isnan(a), (k, c, a, b)
            else:
                assert a == pytest.approx(b, rel=rtol, abs=0), (k, c, a, b)


def sparse_signal(rng, n, density=0.2, scale=1.0):
    return rng.standard_normal(n) * (rng.random(n) < density) * scale


# --- random signals against the reference ---------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_random_against_naive(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 4000))
    x = sparse_signal(rng, n, density=rng.uniform(0.02, 0.5))
    hdt = int(rng.integers(1, 40))
    pdt = None if seed % 3 == 0 else int(rng.integers(0, 15))
    hlt = int(rng.integers(0, 40))
    md = None if seed % 2 else int(rng.integers(hdt, 150))
    origin = ("hdt", "last")[seed % 2]
    ref = naive_detect(x, 1.0, fs=FS, hdt=hdt, pdt=pdt, hlt=hlt, max_duration=md,
                       hlt_origin=origin)
    assert len(ref) > 0
    for chunk in (None, int(rng.integers(1, 700)), 511, 513):
        assert_matches_naive(run(x, 1.0, hdt=hdt, pdt=pdt, hlt=hlt, md=md, origin=origin,
                                 chunk=chunk), ref)


@pytest.mark.parametrize("dtype", ["float32", "int16", "int32"])
def test_native_dtypes_against_naive(dtype):
    rng = np.random.default_rng(7)
    n = 5000
    if dtype == "float32":
        x = sparse_signal(rng, n, 0.3).astype(np.float32)
        calib, thr = 1.0, 0.9
    else:
        x = np.round(sparse_signal(rng, n, 0.3) * 300).astype(dtype)
        calib, thr = 2.5e-6, 250 * 2.5e-6      # 250 counts exactly
    ref = naive_detect(x, thr, fs=FS, hdt=17, pdt=5, hlt=9, calib=calib)
    tr = Trace(x, sampling_rate=FS, units="V", calib=calib, channel="A")
    for chunk in (1 << 22, 333):
        cat = detect(tr, thr, hdt="17 samples", pdt="5 samples", hlt="9 samples",
                     chunk_size=chunk)
        assert_matches_naive(cat, ref)
    assert set(cat.channel) == {"A"}


def test_more_hits_than_the_kernel_output_buffer():
    """10,000 hits in one chunk: the kernel returns to empty its buffer and resumes."""
    x = np.zeros(30000)
    x[::3] = 2.0
    x[1::6] = -1.5
    cat = run(x, 1.0, hdt=1, pdt=1)
    ref = naive_detect(x, 1.0, fs=FS, hdt=1, pdt=1)
    assert len(ref) > 4096
    assert_matches_naive(cat, ref)


def test_negative_calib_is_refused():
    tr = Trace(np.zeros(10, np.int16), sampling_rate=FS, units="V", calib=-1e-6)
    with pytest.raises(ParameterError, match="calib"):
        detect(tr, 1e-6, hdt="1us")


def test_int16_extremes_and_negative_full_scale():
    # |-32768| = 32768 must not overflow: it crosses a threshold of 32768 counts
    x = np.zeros(100, np.int16)
    x[10] = -32768
    x[50] = 32767
    cat = run(x, 32768.0, hdt=5)
    assert cat.step.tolist() == [10]
    assert float(cat.amplitude[0]) == 32768.0
    assert int(cat.counts[0]) == 0          # a negative crossing is not a count


def test_spectral_features_against_direct_dft():
    rng = np.random.default_rng(3)
    x = sparse_signal(rng, 3000, 0.4)
    cat = run(x, 1.0, hdt=6, pdt=3)
    ref = naive_detect(x, 1.0, fs=FS, hdt=6, pdt=3)
    assert len(cat) == len(ref) > 20
    for k, r in enumerate(ref[:40]):
        fp, fc = naive_spectrum(list(r["waveform"]), FS)
        if math.isnan(fp):
            assert math.isnan(float(cat.frequency_peak[k])), k
            assert math.isnan(float(cat.frequency_centroid[k])), k
            continue
        assert float(cat.frequency_peak[k]) == pytest.approx(fp, rel=1e-12, abs=1e-9)
        assert float(cat.frequency_centroid[k]) == pytest.approx(fc, rel=1e-9)


# --- constructed signals ----------------------------------------------------------------------
def burst(n, at, length, amp, period=10):
    x = np.zeros(n)
    t = np.arange(length)
    x[at:at + length] = amp * np.sin(2 * np.pi * (t + 0.25 * period) / period)
    return x


def test_all_chunk_splits_equal_whole():
    """Hits touching chunk edges: split a short signal at every possible point (and in three)."""
    x = burst(300, 40, 30, 2.0) + burst(300, 150, 20, -1.5) + burst(300, 240, 60, 1.2)
    x[299] = 3.0                             # a crossing on the very last sample
    x[0] = -2.0                              # and on the very first
    kw = dict(hdt=7, pdt=4, hlt=11, md=25)
    whole = run(x, 1.0, **kw)
    ref = naive_detect(x, 1.0, fs=FS, hdt=7, pdt=4, hlt=11, max_duration=25)
    assert_matches_naive(whole, ref)
    df_whole = pd.DataFrame(whole)
    for k in range(1, x.size):
        det = HitDetector(1.0, sampling_rate=FS, hdt="7 samples", pdt="4 samples",
                          hlt="11 samples", max_duration="25 samples")
        if k % 25 == 0:     # the public API (slower: a Catalogue per call)
            parts = [det.feed(x[:k]), det.feed(x[k:k + 37]), det.feed(x[k + 37:]), det.flush()]
            got = pd.concat([pd.DataFrame(p) for p in parts], ignore_index=True)
        else:               # the same path without building a Catalogue per call
            parts = [det._feed_cols(x[:k]), det._feed_cols(x[k:k + 37]),
                     det._feed_cols(x[k + 37:]), det._flush_cols()]
            parts = [p for p in parts if p is not None]     # None: nothing finished
            got = pd.DataFrame({c: np.concatenate([p[c] for p in parts]) for c in parts[0]})
            got = pd.DataFrame(make_catalogue(got, source="detected"))
        pd.testing.assert_frame_equal(got, df_whole, check_exact=True)


def test_max_duration_cuts_constant_signal():
    """A constant above threshold: hits of exactly max_duration, back to back, no lockout."""
    n, md = 1000, 99
    x = np.full(n, 2.0)
    cat = run(x, 1.0, hdt=10, hlt=50, md=md)
    # crossings at every sample; one hit covers md+1 samples, the next starts right after
    starts = list(range(0, n, md + 1))
    assert cat.step.tolist() == starts
    assert cat.cut.tolist() == [True] * (len(starts) - 1) + [False]
    assert np.allclose(cat.duration[:-1], md / FS, rtol=0, atol=0)
    # only the very first sample is a positive crossing (its predecessor counts as below)
    assert cat.counts.tolist() == [1] + [0] * (len(starts) - 1)
    assert np.all(cat.rise_time == 0.0)
    assert float(cat.energy[0]) == pytest.approx(4.0 * (md + 1) / FS * 1e14, rel=1e-14)


def test_constant_signal_without_max_duration_and_below_threshold():
    x = np.full(500, -2.0)
    cat = run(x, 1.0, hdt=10)
    assert len(cat) == 1
    assert float(cat.duration[0]) == 499 / FS
    assert int(cat.counts[0]) == 0 and float(cat.frequency_avg[0]) == 0.0
    assert float(cat.rms[0]) == 2.0
    # pure DC has no AE spectrum: NaN, not the sidelobes of the zero-padded box (issue 14 saw
    # a 36.5 kHz centroid for a DC offset above threshold)
    assert math.isnan(float(cat.frequency_peak[0]))
    assert math.isnan(float(cat.frequency_centroid[0]))
    assert len(run(np.full(500, 0.999), 1.0, hdt=10)) == 0
    assert len(run(np.zeros(500), 1e-9, hdt=10)) == 0


def test_single_sample_spikes():
    x = np.zeros(200)
    x[20], x[100], x[101 + 50] = 5.0, -3.0, 1.0
    cat = run(x, 1.0, hdt=10)
    assert cat.step.tolist() == [20, 100, 151]
    assert cat.counts.tolist() == [1, 0, 1]
    assert np.all(cat.duration == 0) and np.all(cat.rise_time == 0)
    assert np.all(np.isnan(cat.frequency_avg))
    assert np.allclose(cat.amplitude, [5.0, 3.0, 1.0], rtol=0)
    assert np.allclose(cat.rms, [5.0, 3.0, 1.0], rtol=1e-15)
    assert np.allclose(cat.energy, np.array([25.0, 9.0, 1.0]) / FS * 1e14, rtol=1e-15)
    assert np.allclose(cat.signal_strength, np.array([5.0, 3.0, 1.0]) / FS, rtol=1e-15)
    assert np.allclose(cat.amplitude_db, 20 * np.log10(np.array([5.0, 3.0, 1.0]) / 1e-6))


def test_hdt_boundary_exact():
    """A crossing exactly HDT samples after the last one extends the hit; HDT+1 does not."""
    hdt = 10
    for gap, n_hits in ((hdt, 1), (hdt + 1, 2)):
        x = np.zeros(100)
        x[20] = x[20 + gap] = 2.0
        cat = run(x, 1.0, hdt=hdt)
        assert len(cat) == n_hits, gap
        if n_hits == 1:
            assert float(cat.duration[0]) == gap / FS


@pytest.mark.parametrize("origin", ["hdt", "last"])
def test_hlt_lockout_boundary(origin):
    hdt, hlt = 10, 30
    end_lock = hdt + hlt if origin == "hdt" else max(hdt, hlt)
    for gap, expect in ((end_lock, [20]), (end_lock + 1, [20, 20 + end_lock + 1])):
        x = np.zeros(200)
        x[20] = 2.0
        x[20 + gap] = 2.0
        cat = run(x, 1.0, hdt=hdt, hlt=hlt, origin=origin)
        assert cat.step.tolist() == expect, (origin, gap)
    # a crossing inside the lockout is ignored, not merged into the next hit
    x = np.zeros(200)
    x[20], x[20 + hdt + 5], x[20 + end_lock + 3] = 2.0, 4.0, 1.5
    cat = run(x, 1.0, hdt=hdt, hlt=hlt, origin=origin)
    assert cat.step.tolist() == [20, 20 + end_lock + 3]
    assert float(cat.amplitude[1]) == 1.5


def test_pdt_freezes_the_peak():
    """Peaks growing every 8 samples: PDT 7 keeps the first, PDT 8 follows them all (each new
    peak restarts the PDT timer). The amplitude is the hit maximum whatever the PDT (AEwin AMP)."""
    x = np.zeros(100)
    for k, a in enumerate((1.5, 2.0, 2.5, 3.0)):
        x[10 + 8 * k] = a
    for pdt, peak_at in ((7, 10), (8, 34), (None, 34)):
        cat = run(x, 1.0, hdt=20, pdt=pdt)
        assert len(cat) == 1
        assert float(cat.rise_time[0]) == (peak_at - 10) / FS, pdt
        assert float(cat.amplitude[0]) == 3.0
        assert int(cat.counts_to_peak[0]) == (peak_at - 10) // 8 + 1
        assert int(cat.counts[0]) == 4


def test_threshold_hit_exactly():
    # float32 samples equal to the threshold cross; the next float32 below does not
    thr = 0.1                                   # not representable in float32
    up = np.float32(thr)                        # rounds to 0.10000000149 > 0.1
    assert float(up) > thr
    down = np.nextafter(up, np.float32(0))      # 0.099999994 < 0.1
    x = np.zeros(50, np.float32)
    x[5], x[25] = up, down
    assert run(x, thr, hdt=3).step.tolist() == [5]
    # a threshold exactly on a float32 value
    y = np.zeros(50, np.float32)
    y[7] = 0.5
    y[30] = -0.5
    assert run(y, 0.5, hdt=3).step.tolist() == [7, 30]
    # int16 counts: a threshold of exactly 100 counts
    z = np.zeros(50, np.int16)
    z[3], z[20], z[40] = 100, 99, -100
    tr = Trace(z, sampling_rate=FS, units="V", calib=0.5)
    cat = detect(tr, 50.0, hdt="3 samples")
    assert cat.step.tolist() == [3, 40]


def test_counts_follow_predecessor_across_lockout():
    """A hit that starts right after a lockout while the signal is already above: no count."""
    x = np.zeros(60)
    x[10] = 2.0
    x[17:20] = 2.0       # 17 is inside the lockout (ends at 10+5+2), 18 starts a hit
    cat = run(x, 1.0, hdt=5, hlt=2)
    ref = naive_detect(x, 1.0, fs=FS, hdt=5, hlt=2)
    assert_matches_naive(cat, ref)
    assert cat.step.tolist() == [10, 18]
    assert cat.counts.tolist() == [1, 0]


# --- data types, streams, waveforms -----------------------------------------------------------
def test_int16_equals_float64_of_scaled_counts():
    rng = np.random.default_rng(11)
    raw = np.round(sparse_signal(rng, 20000, 0.2) * 400).astype(np.int16)
    calib = 3.0445e-6
    thr = 300.5 * calib                  # between two count levels: no rounding ambiguity
    a = detect(Trace(raw, sampling_rate=5e6, units="V", calib=calib), thr, hdt="10us",
               pdt="2us", hlt="4us")
    b = detect(Trace(raw.astype(np.float64) * calib, sampling_rate=5e6, units="V"), thr,
               hdt="10us", pdt="2us", hlt="4us")
    assert len(a) == len(b) > 10
    for c in INT_COLS:
        assert a[c].tolist() == b[c].tolist()
    for c in FLOAT_COLS + ("frequency_peak", "frequency_centroid"):
        np.testing.assert_allclose(a[c].to_numpy(float), b[c].to_numpy(float), rtol=1e-9)


def test_memmap_input_equals_memory(tmp_path):
    rng = np.random.default_rng(5)
    x = sparse_signal(rng, 300_000, 0.01).astype(np.float32)
    path = tmp_path / "x.f32"
    x.tofile(path)
    mm = np.memmap(path, dtype=np.float32, mode="r")
    a = detect(Trace(mm, sampling_rate=FS, units="V"), 1.5, hdt="20us", chunk_size=65536)
    b = detect(Trace(x, sampling_rate=FS, units="V"), 1.5, hdt="20us")
    pd.testing.assert_frame_equal(pd.DataFrame(a), pd.DataFrame(b), check_exact=True)
    assert len(a) > 100
    del mm


def test_stream_channels_in_parallel_equal_each_alone():
    rng = np.random.default_rng(2)
    trs = []
    for k, gain in enumerate((0.0, 20.0, 40.0)):
        x = sparse_signal(rng, 30000, 0.05, 1e-3 * 10 ** (gain / 20))
        trs.append(Trace(x, sampling_rate=FS, units="V", gain_db=gain, channel=str(k + 1),
                         start_index=1000 * k, origin_time=0.5))
    st = Stream(trs)
    kw = dict(hdt="30us", pdt="5us", hlt="10us")
    cat1 = detect(st, "55dB", threads=1, **kw)
    cat2 = detect(st, "55dB", threads=2, **kw)
    pd.testing.assert_frame_equal(pd.DataFrame(cat1), pd.DataFrame(cat2), check_exact=True)
    assert set(cat1.channel) == {"1", "2", "3"}
    assert np.all(np.diff(cat1.time.to_numpy()) >= 0)
    for tr in trs:
        alone = detect(tr, "55dB", **kw)
        sub = cat1[cat1.channel == tr.stats.channel].reset_index(drop=True)
        pd.testing.assert_frame_equal(pd.DataFrame(sub), pd.DataFrame(alone), check_exact=True)
        # dB(AE) at the preamp input: the gain is subtracted, the threshold is 55 dB in all
        ref = naive_detect(tr.data, 1e-6 * 10 ** ((55 + tr.stats.gain_db) / 20), fs=FS, hdt=30,
                           pdt=5, hlt=10, gain_db=tr.stats.gain_db,
                           start_index=tr.stats.start_index, origin_time=0.5)
        assert_matches_naive(alone, ref)
        assert np.all(alone.amplitude_db >= 55)
    s = cat1.settings
    assert s["hdt_samples"] == 30 and s["pdt_s"] == pytest.approx(5e-6)
    assert s["channels"]["3"]["gain_db"] == 40.0


def test_progress_bar_does_not_change_the_result(capsys):
    rng = np.random.default_rng(6)
    st = Stream([Trace(sparse_signal(rng, 20000, 0.01), sampling_rate=FS, units="V",
                       channel=c) for c in ("a", "b")])
    a = detect(st, 1.5, hdt="10us", threads=2, progress=True, chunk_size=3000)
    b = detect(st, 1.5, hdt="10us", threads=1)
    pd.testing.assert_frame_equal(pd.DataFrame(a), pd.DataFrame(b), check_exact=True)
    assert "detect" in capsys.readouterr().err


def test_keep_waveforms_with_pretrigger():
    rng = np.random.default_rng(4)
    x = sparse_signal(rng, 5000, 0.02)
    tr = Trace(x, sampling_rate=FS, units="V", channel="7", start_index=100)
    cat = detect(tr, 1.0, hdt="15us", keep_waveforms=True, pretrigger="20 samples",
                 chunk_size=97)
    assert len(cat) > 10
    for _, row in cat.iterrows():
        w = row["waveform"]
        i = int(row["step"]) - 100
        pre = min(20, i)
        assert w.stats.pretrigger == pre
        assert w.stats.start_index == row["step"] - pre
        last = i + round(row["duration"] * FS)
        np.testing.assert_array_equal(w.data, x[i - pre:last + 1])


def test_dem_trace_units_and_energy_scale():
    """A DEM velocity trace (m/s, step axis): dB re 1 m/s, energy = 0.5 m sum(v^2) dt in J."""
    rng = np.random.default_rng(8)
    v = sparse_signal(rng, 4000, 0.1, 1e-3)
    dt = 2e-8
    tr = Trace(v, delta=dt, axis="step", units="m/s", channel="p1", start_index=10**6)
    m = 3e-6
    cat = detect(tr, 1.5e-3, hdt="25 steps", energy_scale=0.5 * m, energy_unit="J")
    ref = naive_detect(v, 1.5e-3, fs=1 / dt, hdt=25, ref=1.0, energy_scale=0.5 * m,
                       start_index=10**6)
    assert_matches_naive(cat, ref)
    assert cat.units["energy"] == "J" and cat.units["amplitude"] == "m/s"
    assert int(cat.step[0]) >= 10**6


# --- bad input ----------------------------------------------------------------------------------
def test_nonfinite_raises_with_channel_and_index():
    x = np.zeros(1000, np.float32)
    x[300] = 2.0
    x[777] = np.nan
    tr = Trace(x, sampling_rate=FS, units="V", channel="ch9", start_index=5000)
    with pytest.raises(ParameterError, match=r"ch9.*5777"):
        detect(tr, 1.0, hdt="10us", chunk_size=128)
    y = np.zeros(100)
    y[10] = 2.0
    y[12] = np.inf            # inside a hit
    with pytest.raises(ParameterError, match="sample index 12"):
        detect(y, 1.0, hdt="10us", sampling_rate=FS)


def test_nonfinite_in_one_channel_of_a_parallel_stream():
    a = np.zeros(5000)
    b = np.zeros(5000)
    b[4321] = np.nan
    st = Stream([Trace(a, sampling_rate=FS, units="V", channel="ok"),
                 Trace(b, sampling_rate=FS, units="V", channel="bad")])
    with pytest.raises(ParameterError, match=r"'bad' at sample index 4321"):
        detect(st, 1.0, hdt="10us", threads=2, chunk_size=1000)


def test_mask_nonfinite_equals_zeros():
    rng = np.random.default_rng(9)
    x = sparse_signal(rng, 3000, 0.2)
    bad = rng.choice(3000, 40, replace=False)
    y = x.copy()
    y[bad[:20]] = np.nan
    y[bad[20:30]] = np.inf
    y[bad[30:]] = -np.inf
    z = x.copy()
    z[bad] = 0.0
    a = detect(y, 1.0, hdt="8us", pdt="3us", sampling_rate=FS, mask_nonfinite=True,
               chunk_size=100)
    b = detect(z, 1.0, hdt="8us", pdt="3us", sampling_rate=FS)
    pd.testing.assert_frame_equal(pd.DataFrame(a), pd.DataFrame(b), check_exact=True)
    assert a.settings["n_masked"] == 40


def test_empty_inputs():
    assert len(detect(np.zeros(0), 1.0, hdt="1us", sampling_rate=FS)) == 0
    cat = detect(Trace(np.zeros(0, np.float32), sampling_rate=FS, units="V"), 1.0, hdt="1us")
    assert len(cat) == 0 and "amplitude" in cat.columns
    assert len(detect(Stream([]), 1.0, hdt="1us")) == 0
    det = HitDetector(1.0, sampling_rate=FS, hdt="1us")
    assert len(det.feed(np.zeros(0))) == 0 and len(det.flush()) == 0


@pytest.mark.parametrize("kw, name", [
    (dict(threshold=0.0), "threshold"),
    (dict(threshold=-1.0), "threshold"),
    (dict(threshold=float("nan")), "threshold"),
    (dict(threshold="45 dBx"), "threshold"),
    (dict(threshold="3 mm/s"), "threshold"),          # trace is in V
    (dict(hdt=-1e-6), "hdt"),
    (dict(hdt=0.0), "hdt"),
    (dict(hdt="1e-7"), "hdt"),                        # rounds to 0 samples at 1 MHz
    (dict(pdt="-5us"), "pdt"),
    (dict(hlt="-1 samples"), "hlt"),
    (dict(hlt="2.5 samples"), "hlt"),
    (dict(hdt="10us", max_duration="5us"), "hdt"),
    (dict(max_duration=float("inf")), "max_duration"),
    (dict(hdt="10 parsecs"), "hdt"),
    (dict(hlt_origin="peak"), "hlt_origin"),
    (dict(threads=0), "threads"),
    (dict(chunk_size=0), "chunk_size"),
    (dict(sampling_rate=-1.0), "sampling_rate"),
])
def test_bad_parameters(kw, name):
    args = dict(threshold=1.0, hdt="10us", sampling_rate=FS)
    args.update(kw)
    thr = args.pop("threshold")
    with pytest.raises(ParameterError) as info:
        detect(np.zeros(10), thr, **args)
    assert info.value.name == name


def test_bad_chunks():
    det = HitDetector(1.0, sampling_rate=FS, hdt="1us")
    with pytest.raises(ParameterError):
        det.feed(np.zeros((2, 2)))
    with pytest.raises(ParameterError):
        det.feed(np.array(["a", "b"]))
    det.flush()
    with pytest.raises(ParameterError):
        det.feed(np.zeros(3))


def test_uncommon_dtypes_are_converted_per_chunk():
    x = np.zeros(100, np.uint16)
    x[[5, 50]] = [7, 3]
    cat = run(x, 5.0, hdt=4)
    assert cat.step.tolist() == [5]
    y = np.zeros(100, ">f8")
    y[[5, 50]] = [7, 3]
    assert run(y, 2.0, hdt=4).step.tolist() == [5, 50]
