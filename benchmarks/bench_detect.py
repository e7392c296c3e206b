"""Speed and memory of the hit detector (run by hand; figures go to docs/performance.md).

    .venv/bin/python benchmarks/bench_detect.py            # everything (~3-5 min)
    .venv/bin/python benchmarks/bench_detect.py --quick    # 1e7 samples, no 4 GiB file
    .venv/bin/python benchmarks/bench_detect.py --smoke    # tiny sizes, a few seconds (tests)

Every table is timed *interleaved*: each repetition runs every case of that table once, in
turn, so load changes on a shared machine hit all cases alike; medians of ``--repeat``. Each table
has the read bound ``np.max`` of the same samples on one core in it. Times are process CPU time
(all threads; on a shared, overloaded machine wall time mostly measures the other users), or wall
time with ``--wall``; with 2 threads the CPU time adds both threads.

1. Sparse: a 1e8-sample AE signal (1 MHz, 100 s: Gaussian noise of 10 uV rms with 500 decaying
   150 kHz bursts of 0.3-30 mV). aekit on float32 and int16 (with calib), 1 and 2 threads, with
   and without spectra; a 4-channel Stream; ObsPy ``recursive_sta_lta`` + ``trigger_onset`` and
   vallenae 0.14's feature functions on the same hits (all in the interleaved loop).
2. Dense: a real-like bearing signal (500 kHz carrier band of narrow-band noise, amplitude
   modulated at the shaft rate, plus impacts) where hits cover > 50 % of the samples: aekit with
   all features (exact spectra, spectra on a 4096- and a 1024-sample window) and without
   spectra, one core; each case against issue 14's target (4x ``np.max``, same run). Hits are
   cut at 100 ms (50,000 samples, the issue's case) and, in a second table (``dense-short``,
   2e7 samples), at 4 ms (2,000-sample hits: ten thousand hits, each with its own FFT).
3. Many short traces: a Stream of 1 ms records (the per-call and per-trace cost); ns per sample
   and per trace, and the fixed cost of one ``detect`` call on 100 samples.
4. Streaming cost: ``HitDetector.feed`` in chunks of 1, 64 and 4096 samples inside one long hit:
   ns per sample (amortised O(1): the same for every chunk size up to the per-call cost).
5. Memory (not with --quick/--smoke): a 4 GiB float32 file (np.memmap in /tmp, deleted
   afterwards) detected in a fresh subprocess, once as a memmapped Trace and once fed chunk by
   chunk (``readinto`` one reused 4 Mi-sample buffer); peak RSS from ``resource.getrusage``.
6. Spectra on a bounded window (``--parts spectra``, not timed): peak and centroid frequency
   with ``spectrum_window`` = 256, 1024, 4096 samples against the exact FFT of the hit, on the
   real AEwin DTA hits (beside the hardware's FRQ-C / P-FRQ) and on the dense signal; and the
   bounded estimators of :data:`ESTIMATORS` at equal FFT work (the first window against Welch
   averages of segments spread over the hit; peak, centroid and partial powers), in numpy, the
   first-window one checked against the detector.

``--parts`` picks the tables (default: 1-4 with both dense tables; 5 unless ``--no-memory``/``--quick``/``--smoke``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _machine import machine  # noqa: E402  (benchmarks/, beside this script)

FS = 1e6
NOISE = 1e-5
CALIB = 3e-6          # V per count for the int16 copy


def make_signal(n: int, n_hits: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Sparse AE signal (float32, V) and its starts of bursts."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n, dtype=np.float32)
    x *= np.float32(NOISE)
    t = np.arange(3000) / FS
    burst = (np.exp(-t / 3e-4) * np.sin(2 * np.pi * 150e3 * t)).astype(np.float32)
    starts = np.sort(rng.choice(n - burst.size, n_hits, replace=False))
    for s in starts:
        x[s:s + burst.size] += np.float32(10 ** rng.uniform(-3.5, -1.5)) * burst
    return x, starts


#: Clock of every figure: "cpu" (process CPU time, all threads: on a shared, overloaded machine
#: wall time measures the other users' load) or "wall" (--wall).
CLOCK = {"fn": time.process_time, "name": "cpu"}


def timeit(fn, repeat: int) -> float:
    ts = []
    clock = CLOCK["fn"]
    for _ in range(repeat):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return float(np.median(ts))



def interleaved(cases: dict, repeat: int) -> dict[str, float]:
    """Median seconds of each case; every repetition runs all cases once, in turn."""
    times = {k: [] for k in cases}
    for _ in range(repeat):
        for k, fn in cases.items():
            times[k].append(timeit(fn, 1))
    return {k: float(np.median(v)) for k, v in times.items()}


def bench_speed(n: int, n_hits: int, repeat: int) -> dict:
    from obspy.signal.trigger import recursive_sta_lta, trigger_onset
    import vallenae.features as vf

    from aekit.core import Stream, Trace
    from aekit.hits import detect

    x, _ = make_signal(n, n_hits)
    xi = np.round(x / CALIB).clip(-32768, 32767).astype(np.int16)
    params = dict(pdt="200us", hdt="800us", hlt="1000us")
    tr32 = Trace(x, sampling_rate=FS, units="V", channel="1")
    tr16 = Trace(xi, sampling_rate=FS, units="V", calib=CALIB, channel="1")
    # warm up (compile / load the numba cache)
    detect(tr32.slice(0, 1e-1), "45dB", **params)
    detect(tr16.slice(0, 1e-1), "45dB", **params)
    res: dict = {"n": n, "bursts": n_hits}
    cat = detect(tr32, "45dB", **params, threads=1)
    res["hits"] = len(cat)
    first = (cat.step.to_numpy(np.int64))
    last = first + np.round(cat.duration.to_numpy() * FS).astype(np.int64)
    thr = float(cat.settings["threshold"])
    res["hit_samples"] = int(np.sum(last - first + 1))

    cases = {
        "np.max float32": lambda: np.max(x),
        "np.max int16": lambda: np.max(xi),
    }
    for th in (1, 2):
        for name, tr in (("float32", tr32), ("int16", tr16)):
            cases[f"aekit {name} {th} thread(s)"] = (
                lambda tr=tr, th=th: detect(tr, "45dB", **params, threads=th))
            cases[f"aekit {name} {th} thread(s), no spectra"] = (
                lambda tr=tr, th=th: detect(tr, "45dB", **params, threads=th, spectra=False))
    # the same samples as a 4-channel Stream (channels in parallel with 2 threads)
    q = n // 4
    st = Stream([Trace(x[k * q:(k + 1) * q], sampling_rate=FS, units="V", channel=str(k + 1))
                 for k in range(4)])
    for th in (1, 2):
        cases[f"aekit float32 4-channel Stream, {th} thread(s)"] = (
            lambda th=th: detect(st, "45dB", **params, threads=th))

    # ObsPy: STA 20 us, LTA 2 ms (samples), on/off 4/1.5; a float64 copy is made inside
    nsta, nlta = 20, 2000

    def obspy_run():
        cft = recursive_sta_lta(x, nsta, nlta)
        return trigger_onset(cft, 4.0, 1.5)

    def vallenae_run():
        # vallenae features on the same hits (our first/last crossings; volts)
        for f, l in zip(first, last):
            seg = x[f:l + 1]
            vf.peak_amplitude(seg)
            vf.rise_time(seg, thr, FS)
            vf.duration(seg, thr, FS)
            vf.energy(seg, FS)
            vf.signal_strength(seg, FS)
            vf.counts(seg, thr)
            vf.rms(seg)

    cases["obspy recursive_sta_lta+trigger_onset"] = obspy_run
    cases["vallenae features on the hits"] = vallenae_run
    res["times"] = interleaved(cases, repeat)
    res["obspy_triggers"] = len(obspy_run())
    return res


def make_dense(n: int, fs: float = 5e5, seed: int = 0) -> np.ndarray:
    """Real-like bearing signal (float32 V): narrow-band noise around 80 kHz (a resonance),
    amplitude-modulated at a 25 Hz shaft rate, with an impact every 7 ms; hits cover most of it."""
    rng = np.random.default_rng(seed)
    out = np.empty(n, dtype=np.float32)
    step = 1 << 22
    for i0 in range(0, n, step):
        m = min(step, n - i0)
        t = (i0 + np.arange(m)) / fs
        noise = rng.standard_normal(m)
        # narrow-band: a 2-pole resonator driven by the noise, done by FFT filtering of the block
        spec = np.fft.rfft(noise)
        f = np.fft.rfftfreq(m, 1 / fs)
        spec *= 1.0 / (1.0 + ((f - 8e4) / 6e3) ** 2)
        band = np.fft.irfft(spec, m)
        band *= 2e-3 / band.std()
        env = 1.0 + 0.8 * np.sin(2 * np.pi * 25 * t)
        imp = np.exp(-((t * 1e3) % 7.0) / 0.4) * np.sin(2 * np.pi * 1.2e5 * t) * 8e-3
        out[i0:i0 + m] = (band * env + imp + rng.standard_normal(m) * 2e-5).astype(np.float32)
    return out


def bench_dense(n: int, repeat: int, max_duration: str = "100ms",
                windows: tuple[int, ...] = (4096, 1024)) -> dict:
    """The dense bearing-like signal, hits cut at ``max_duration`` (100 ms: 50,000-sample hits,
    the issue's case; 4 ms: 2,000-sample hits, many hits, each with its own FFT)."""
    from aekit.core import Trace
    from aekit.hits import detect

    fs = 5e5
    x = make_dense(n, fs)
    tr = Trace(x, sampling_rate=fs, units="V", channel="1")
    params = dict(pdt="200us", hdt="800us", hlt="1000us", max_duration=max_duration, threads=1)
    detect(tr.slice(0, 2e-2), "50dB", **params)
    cat = detect(tr, "50dB", **params, spectra=False)
    cover = float((cat.duration.sum() * fs + len(cat)) / n)
    cases = {"np.max float32": lambda: np.max(x),
             "aekit, all features, exact spectra": lambda: detect(tr, "50dB", **params)}
    for w in windows:
        cases[f"aekit, all features, spectra on {w} samples"] = (
            lambda w=w: detect(tr, "50dB", spectrum_window=f"{w} samples", **params))
    cases["aekit, no spectra"] = lambda: detect(tr, "50dB", spectra=False, **params)
    # each bounded window's error against the exact spectrum, hit for hit (|relative error|,
    # median / max over the hits longer than the window)
    exact = detect(tr, "50dB", **params)
    errors = {}
    for w in windows:
        c = detect(tr, "50dB", spectrum_window=f"{w} samples", **params)
        longer = (np.round(exact.duration.to_numpy() * fs) + 1) > w
        e = {}
        for col in ("frequency_peak", "frequency_centroid"):
            a, b = c[col].to_numpy(float)[longer], exact[col].to_numpy(float)[longer]
            rel = np.abs(a - b) / b
            e[col] = (float(np.median(rel)), float(rel.max())) if rel.size else (0.0, 0.0)
        errors[f"aekit, all features, spectra on {w} samples"] = e
    return {"n": n, "fs": fs, "hits": len(cat), "cover": cover, "max_duration": max_duration,
            "mean_hit_samples": float(cat.duration.mean() * fs + 1), "errors": errors,
            "times": interleaved(cases, repeat)}


def bench_many_short(n_traces: int, length: int, repeat: int) -> dict:
    from aekit.core import Stream, Trace
    from aekit.hits import detect

    x, _ = make_signal(n_traces * length, max(n_traces // 2, 1), seed=3)
    st = Stream([Trace(x[k * length:(k + 1) * length], sampling_rate=FS, units="V",
                       channel=str(k % 4), start_index=k * 10 * length)
                 for k in range(n_traces)])
    one = x[:100].copy()
    params = dict(pdt="200us", hdt="200us", hlt="200us", threads=1)
    detect(st[:4], "45dB", **params)
    cat = detect(st, "45dB", **params)
    cases = {
        "np.max over the same samples": lambda: np.max(x),
        "aekit Stream of short traces": lambda: detect(st, "45dB", **params),
        "aekit one call on 100 samples": lambda: detect(one, "45dB", sampling_rate=FS, **params),
    }
    return {"traces": n_traces, "length": length, "hits": len(cat),
            "times": interleaved(cases, repeat)}


def bench_streaming(n: int, repeat: int) -> dict:
    """ns per sample of detection in chunks inside one long hit (a 20 kHz tone above threshold),
    through ``detect(chunk_size=c)`` (the streaming path without a Catalogue per chunk), and the
    cost of one public ``HitDetector.feed`` call that finishes no hit."""
    from aekit.hits import HitDetector, detect

    x = (np.sin(2 * np.pi * 2e4 * np.arange(n) / FS) * 1e-2).astype(np.float32)
    kw = dict(sampling_rate=FS, hdt="200us", pdt="100us", threads=1)
    detect(x[:5000], "45dB", chunk_size=64, **kw)
    cases = {f"chunks of {c}": (lambda c=c: detect(x, "45dB", chunk_size=c, **kw))
             for c in (1, 64, 4096)}
    cases["np.max"] = lambda: np.max(x)
    det = HitDetector("45dB", **{k: v for k, v in kw.items() if k != "threads"})
    det.feed(x[:1])
    one = x[1:2]
    calls = 200

    def feeds():
        for _ in range(calls):
            det.feed(one)

    cases["HitDetector.feed, 1 sample, per call"] = feeds
    t = interleaved(cases, repeat)
    t["HitDetector.feed, 1 sample, per call"] /= calls
    return {"n": n, "times": t}


def spectra_accuracy(windows=(256, 1024, 4096), dense_n=int(2.5e6)) -> dict:
    """Spectral features on a bounded window (``spectrum_window``) against the exact FFT of the
    whole hit and, on the real AEwin DTA file, against the hardware's own FRQ-C / P-FRQ: the
    8 hits of ``mistras-dta`` (waveform records of 3072 samples at 10 MHz), with the file's
    PDT/HDT/HLT, and the dense bearing-like signal. Not timed."""
    from aekit.core import Trace
    from aekit.datasets import fetch
    from aekit.hits import detect
    from aekit.io import read_dta

    out: dict = {}
    try:
        rec = read_dta(fetch("mistras-dta") / "210527-CH1-15.DTA")
    except Exception as exc:                       # no data: say so, keep the dense part
        rec = None
        out["dta"] = {"skipped": str(exc)}
    if rec is not None:
        hw = rec.hits.reset_index(drop=True)
        setup = dict(pdt="100us", hdt="200us", hlt="200us")
        rows = []
        dta_hits, dta_det = [], []
        for k, tr in enumerate(rec.waveforms):
            ref = detect(tr, "25dB", **setup).iloc[0]
            f0 = int(ref.step) - tr.stats.start_index
            m0 = int(round(float(ref.duration) * tr.stats.sampling_rate)) + 1
            dta_hits.append(tr.data[f0:f0 + m0].astype(np.float64) * tr.stats.calib)
            r = {"hit": k, "samples": int(round(float(ref.duration) * tr.stats.sampling_rate)) + 1,
                 "hw_frq_c": float(hw.frequency_centroid[k]),
                 "hw_p_frq": float(hw.frequency_peak[k]),
                 "exact_fc": float(ref.frequency_centroid), "exact_fp": float(ref.frequency_peak)}
            for w in windows:
                c = detect(tr, "25dB", spectrum_window=f"{w} samples", **setup).iloc[0]
                r[f"w{w}_fc"] = float(c.frequency_centroid)
                r[f"w{w}_fp"] = float(c.frequency_peak)
            dta_det.append(r)
            rows.append(r)
        out["dta"] = rows
        fs_dta = rec.waveforms[0].stats.sampling_rate
        out["estimators_dta"] = estimator_errors(
            dta_hits, fs_dta, {w: ([r[f"w{w}_fp"] for r in dta_det],
                                   [r[f"w{w}_fc"] for r in dta_det]) for w in windows})
    x = make_dense(dense_n)
    tr = Trace(x, sampling_rate=5e5, units="V")
    kw = dict(pdt="200us", hdt="800us", hlt="1000us", max_duration="100ms")
    ref = detect(tr, "50dB", **kw)
    dense = {"hits": len(ref)}
    f0 = ref.step.to_numpy(np.int64)
    m0 = np.round(ref.duration.to_numpy() * 5e5).astype(np.int64) + 1
    dense_hits = [x[a:a + m].astype(np.float64) for a, m in zip(f0, m0)]
    det_w = {}
    for w in windows:
        c = detect(tr, "50dB", spectrum_window=f"{w} samples", **kw)
        det_w[w] = (c.frequency_peak.to_numpy(float), c.frequency_centroid.to_numpy(float))
        e = {}
        for col in ("frequency_peak", "frequency_centroid"):
            a, b = c[col].to_numpy(float), ref[col].to_numpy(float)
            rel = np.abs(a - b) / b
            e[col] = {"median": float(np.median(rel)), "max": float(rel.max())}
        dense[w] = e
    out["dense"] = dense
    out["estimators_dense"] = estimator_errors(dense_hits, 5e5, det_w)
    return out


#: Bounded spectrum estimators compared at equal FFT work (numpy, not in the detector):
#: ``(segments K, segment length L)``; K = 1 is the detector's ``spectrum_window=L`` (the first
#: L samples), K > 1 a Welch average of K segments of L samples spread evenly over the hit.
ESTIMATORS = ((1, 256), (1, 1024), (2, 512), (4, 256), (8, 128), (1, 4096), (4, 1024),
              (16, 256))


def _power(w: np.ndarray, fs: float, k: int, seg: int) -> tuple[np.ndarray, float]:
    """Power spectrum and bin width of the estimator ``(k, seg)`` on the hit samples ``w``:
    the exact one (FFT of the hit minus its mean, zero-padded to 2^j) where the hit is at most
    ``seg`` samples; else the mean of ``|X|^2`` over ``m = min(k, ceil(n / seg))`` segments of
    ``seg`` samples starting at ``round(i (n - seg) / (m - 1))`` (each minus its own mean,
    rectangular window, as the exact FFT), or the first ``seg`` samples when ``m = 1``."""
    from aekit.hits.features import next_pow2

    n = w.size
    if n <= seg:
        parts = [w]
    else:
        m = min(k, -(-n // seg))
        starts = [0] if m == 1 else [int(np.floor(i * (n - seg) / (m - 1) + 0.5))
                                      for i in range(m)]
        parts = [w[s:s + seg] for s in starts]
    nfft = next_pow2(parts[0].size)
    p = sum(np.abs(np.fft.rfft(q - q.mean(), nfft)) ** 2 for q in parts) / len(parts)
    return p, fs / nfft


def _features(p: np.ndarray, df: float, fs: float, bands: int = 4):
    """Peak (first maximum), magnitude-weighted centroid, and partial powers: percent of the
    power in ``bands`` equal bands of [0, fs/2] (a bin goes to the band holding its frequency)."""
    mag = np.sqrt(p)
    k = np.arange(p.size)
    f = k * df
    band = np.minimum((f / (fs / 2) * bands).astype(int), bands - 1)
    pp = np.array([p[band == b].sum() for b in range(bands)]) / p.sum() * 100.0
    return float(np.argmax(mag) * df), float((mag * k).sum() / mag.sum() * df), pp


def estimator_errors(hits: list, fs: float, detector: dict) -> dict:
    """|relative error| (median / max over hits) of peak and centroid frequency, and the
    absolute error of the partial powers (percentage points, median / max over hits and bands),
    of each bounded estimator (:data:`ESTIMATORS`) against the exact FFT of the whole hit.
    ``detector``: ``{W: (peaks, centroids)}`` of the detector's ``spectrum_window=W`` on the same
    hits; the numpy first-``W`` estimate must equal it (a check of this reference code: exit 1
    otherwise)."""
    exact = [_features(*_power(w, fs, 1, w.size), fs) for w in hits]
    fp0 = np.array([e[0] for e in exact])
    fc0 = np.array([e[1] for e in exact])
    pp0 = np.array([e[2] for e in exact])
    keep = np.array([w.size > 2 for w in hits])       # a 2-sample hit has no spectrum to speak of
    res = {}
    for k, seg in ESTIMATORS:
        est = [_features(*_power(w, fs, k, seg), fs) for w in hits]
        fp = np.array([e[0] for e in est])
        fc = np.array([e[1] for e in est])
        pp = np.array([e[2] for e in est])
        if k == 1 and seg in detector:
            dfp, dfc = (np.asarray(v, float) for v in detector[seg])
            if not (np.allclose(dfp, fp, rtol=1e-9) and np.allclose(dfc, fc, rtol=1e-9)):
                print(f"reference estimator disagrees with spectrum_window={seg}", file=sys.stderr)
                sys.exit(1)
        rp = np.abs(fp - fp0)[keep] / fp0[keep]
        rc = np.abs(fc - fc0)[keep] / fc0[keep]
        ap = np.abs(pp - pp0)[keep]
        longer = int(np.sum([w.size > seg for w in hits]))
        res[f"{k}x{seg}"] = {"fft_samples": k * seg, "hits_longer": longer,
                             "peak": [float(np.median(rp)), float(rp.max())],
                             "centroid": [float(np.median(rc)), float(rc.max())],
                             "partial_pp": [float(np.median(ap)), float(ap.max())]}
    return res


def _report_spectra(res: dict) -> None:
    d = res["spectra"]
    print("\n5. spectra on a bounded window against the exact FFT of the hit (and the hardware)")
    if isinstance(d.get("dta"), list):
        ws = [int(k[1:-3]) for k in d["dta"][0] if k.startswith("w") and k.endswith("_fc")]
        print("DTA hits: samples | FRQ-C hw, exact, " + ", ".join(f"W={w}" for w in ws)
              + " [kHz] | P-FRQ hw, exact, " + ", ".join(f"W={w}" for w in ws) + " [kHz]")
        for r in d["dta"]:
            fc = " ".join(f"{r[f'w{w}_fc'] / 1e3:6.0f}" for w in ws)
            fp = " ".join(f"{r[f'w{w}_fp'] / 1e3:6.0f}" for w in ws)
            print(f"  {r['hit']} {r['samples']:5d} | {r['hw_frq_c'] / 1e3:5.0f} "
                  f"{r['exact_fc'] / 1e3:6.0f} {fc} | {r['hw_p_frq'] / 1e3:5.0f} "
                  f"{r['exact_fp'] / 1e3:6.0f} {fp}")
    else:
        print(f"DTA: {d.get('dta')}")
    for key, name in (("estimators_dta", "DTA hits"), ("estimators_dense", "dense")):
        if key not in d:
            continue
        print(f"{name}: bounded estimators against the exact FFT of the hit (K x L: K segments "
              "of L samples; 1 x L = spectrum_window L); median / max")
        print(f"  {'K x L':8s} {'FFT samples':>11s} {'hits > L':>8s} {'peak rel':>15s} "
              f"{'centroid rel':>15s} {'partial powers, pp':>19s}")
        for lab, e in d[key].items():
            print(f"  {lab:8s} {e['fft_samples']:11d} {e['hits_longer']:8d} "
                  f"{e['peak'][0]:7.3g} {e['peak'][1]:7.3g} {e['centroid'][0]:7.3g} "
                  f"{e['centroid'][1]:7.3g} {e['partial_pp'][0]:9.3g} {e['partial_pp'][1]:9.3g}")
    dn = d["dense"]
    print(f"dense bearing-like, {dn['hits']} hits: |relative error| median / max")
    for w, e in dn.items():
        if w == "hits":
            continue
        print(f"  W={w}: peak {e['frequency_peak']['median']:.3g} / "
              f"{e['frequency_peak']['max']:.3g}, centroid "
              f"{e['frequency_centroid']['median']:.3g} / {e['frequency_centroid']['max']:.3g}")


_CHILD = r"""
import resource, sys, time, json, numpy as np
mode, path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
import aekit.hits
from aekit.core import Trace
from aekit.hits import detect, HitDetector
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
# compile/load kernels on a small piece first
detect(np.zeros(10000, np.float32), 1e-3, hdt="800us", sampling_rate=1e6)
t0 = time.perf_counter()
if mode == "memmap":
    mm = np.memmap(path, dtype=np.float32, mode="r", shape=(n,))
    cat = detect(Trace(mm, sampling_rate=1e6, units="V"), "45dB", pdt="200us", hdt="800us",
                 hlt="1000us", threads=2)
    hits = len(cat)
else:
    det = HitDetector("45dB", sampling_rate=1e6, pdt="200us", hdt="800us", hlt="1000us",
                      threads=2)
    hits = 0
    buf = np.empty(1 << 22, dtype=np.float32)    # one reused buffer (the detector copies
    with open(path, "rb") as fh:                 # only the samples it keeps)
        while True:
            got = fh.readinto(memoryview(buf).cast("B")) // 4
            if got == 0:
                break
            hits += len(det.feed(buf[:got]))
    hits += len(det.flush())
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
hwm = None
with open("/proc/self/status") as fh:
    for line in fh:
        if line.startswith("VmHWM:"):
            hwm = int(line.split()[1]) / 1024
print(json.dumps({"mode": mode, "hits": hits, "seconds": dt, "peak_rss_mb": peak,
                  "rss_after_import_mb": base, "vmhwm_mb": hwm}))
"""

_GEN = r"""
import sys, numpy as np
sys.path.insert(0, sys.argv[3])
from bench_detect import make_signal
path, n = sys.argv[1], int(sys.argv[2])
mm = np.memmap(path, dtype=np.float32, mode="w+", shape=(n,))
step = 1 << 24
for k, i0 in enumerate(range(0, n, step)):
    i1 = min(i0 + step, n)
    mm[i0:i1] = make_signal(i1 - i0, 5, seed=k + 1)[0]
mm.flush()
"""


def bench_memory(gib: float, tmpdir: str) -> list[dict]:
    n = int(gib * 2**30 // 4)
    fd, path = tempfile.mkstemp(suffix=".f32", dir=tmpdir)
    os.close(fd)
    out = []
    try:
        # written by a subprocess: Linux keeps ru_maxrss across fork+exec, so the parent that
        # starts the measuring child must itself stay small (this test runs before the speed
        # test for the same reason)
        subprocess.run([sys.executable, "-c", _GEN, path, str(n), str(Path(__file__).parent)],
                       check=True)
        for mode in ("memmap", "readinto"):
            r = subprocess.run([sys.executable, "-c", _CHILD, mode, path, str(n)],
                               capture_output=True, text=True, check=True)
            d = json.loads(r.stdout.strip().splitlines()[-1])
            d["file_gib"] = n * 4 / 2**30
            d["samples"] = n
            out.append(d)
    finally:
        os.unlink(path)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1e7 samples, no memory test")
    ap.add_argument("--smoke", action="store_true",
                    help="tiny sizes, every table, a few seconds (for the smoke test)")
    ap.add_argument("--n", type=float, default=1e8, help="samples of the sparse speed test")
    ap.add_argument("--dense-n", type=float, default=5e7, help="samples of the dense test")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--gib", type=float, default=4.0, help="size of the streaming file")
    ap.add_argument("--tmp", default="/tmp")
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--memory-only", action="store_true", help="only the streaming test")
    ap.add_argument("--no-memory", action="store_true", help="skip the 4 GiB streaming test")
    ap.add_argument("--parts", default="speed,dense,dense-short,short,streaming",
                    help="comma-separated tables to run (speed = the sparse table; 'spectra': "
                         "the bounded-window spectra against the exact ones and the DTA "
                         "hardware, not timed)")
    ap.add_argument("--wall", action="store_true",
                    help="time with the wall clock (default: process CPU time, all threads)")
    args = ap.parse_args(argv)
    if args.wall:
        CLOCK.update(fn=time.perf_counter, name="wall")
    if args.smoke:
        n, dense_n, repeat, short, stream_n = int(2e5), int(1e5), 1, (100, 1000), 2000
    elif args.quick:
        n, dense_n, repeat, short, stream_n = int(1e7), int(1e7), args.repeat, (5000, 1000), 50000
    else:
        n, dense_n, repeat = int(args.n), int(args.dense_n), args.repeat
        short, stream_n = (100_000, 1000), 200_000
    n_hits = max(int(500 * n / 1e8), 5)
    res = {"machine": machine()}
    if not (args.quick or args.smoke or args.no_memory):
        res["memory"] = bench_memory(args.gib, args.tmp)
    if args.memory_only:
        for m in res["memory"]:
            print(json.dumps(m))
        return 0
    parts = set(args.parts.split(","))
    res["loadavg_start"] = os.getloadavg()
    if "speed" in parts:
        res["speed"] = bench_speed(n, n_hits, repeat)
    if "dense" in parts:
        res["dense"] = bench_dense(dense_n, repeat)
    if "dense-short" in parts:
        res["dense_short"] = bench_dense(min(dense_n, int(2e7)), repeat, "4ms", (1024, 256))
    if "short" in parts:
        res["short"] = bench_many_short(*short, repeat)
    if "streaming" in parts:
        res["streaming"] = bench_streaming(stream_n, repeat)
    if "spectra" in parts:
        res["spectra"] = spectra_accuracy(dense_n=min(dense_n, int(2.5e6)))
    res["loadavg_end"] = os.getloadavg()
    res["clock"] = CLOCK["name"]
    print(json.dumps(res["machine"]))
    print(f"clock: {CLOCK['name']} time (medians of {repeat} interleaved repeats); load average "
          f"(1/5/15 min) at the start {res['loadavg_start']}, at the end {res['loadavg_end']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    report(res, n)
    return 0


def report(res: dict, n: int) -> None:
    """Print the tables of ``main``'s results (those that were run)."""
    if "speed" in res:
        _report_sparse(res, n)
    if "dense" in res:
        _report_dense(res)
    if "dense_short" in res:
        _report_dense(res, "dense_short")
    if "short" in res:
        _report_short(res)
    if "streaming" in res or "memory" in res:
        _report_streaming(res)
    if "spectra" in res:
        _report_spectra(res)


def _report_sparse(res: dict, n: int) -> None:
    t = res["speed"]["times"]
    print(f"\n1. sparse: {n:.3g} samples, {res['speed']['hits']} hits "
          f"({res['speed']['hit_samples']} samples in hits), "
          f"obspy triggers {res['speed']['obspy_triggers']}")
    mx = t["np.max float32"]
    print(f"{'case':48s} {'median s':>10s} {'Msamples/s':>11s} {'x np.max f32':>13s}")
    for k, v in t.items():
        rate = n / v / 1e6 if not k.startswith("vallenae") else float("nan")
        print(f"{k:48s} {v:10.4f} {rate:11.0f} {v / mx:13.2f}")
    ob = t["obspy recursive_sta_lta+trigger_onset"]
    for th in (1, 2):
        print(f"speed-up over ObsPy, float32, {th} thread(s): "
              f"{ob / t[f'aekit float32 {th} thread(s)']:.1f}x")


def _report_dense(res: dict, key: str = "dense") -> None:
    d = res[key]
    t = d["times"]
    print(f"\n2. {key.replace('_', ', ')}: {d['n']:.3g} samples at {d['fs'] / 1e3:g} kHz, "
          f"{d['hits']} hits of {d['mean_hit_samples']:.0f} samples on average (max duration "
          f"{d['max_duration']}) covering {100 * d['cover']:.0f} % of the samples")
    mx = t["np.max float32"]
    print(f"{'case':48s} {'median s':>10s} {'ns/sample':>10s} {'x np.max':>9s} "
          f"{'4x target':>10s}   error against the exact spectrum: peak, centroid "
          f"(median / max)")
    for k, v in t.items():
        verdict = "-" if k.startswith("np.max") else ("met" if v <= 4 * mx else "not met")
        err = d.get("errors", {}).get(k)
        es = "" if err is None else "   " + ", ".join(
            f"{a:.3g} / {b:.3g}" for a, b in (err["frequency_peak"], err["frequency_centroid"]))
        print(f"{k:48s} {v:10.4f} {1e9 * v / d['n']:10.2f} {v / mx:9.2f} {verdict:>10s}{es}")
    met = [k for k, v in t.items() if not k.startswith("np.max") and "spectra on" in k
           and v <= 4 * mx]
    print("issue 14's target (all features, spectra included, within 4x np.max on one core): "
          + ("met with " + " and with ".join(k.split(", ")[-1] for k in met) if met
             else "not met in this run"))


def _report_short(res: dict) -> None:
    d = res["short"]
    t = d["times"]
    ns = d["traces"] * d["length"]
    per = t["aekit Stream of short traces"]
    print(f"\n3. many short traces: {d['traces']} traces of {d['length']} samples, "
          f"{d['hits']} hits")
    print(f"np.max over the same samples: {1e9 * t['np.max over the same samples'] / ns:.2f} "
          f"ns/sample; aekit: {1e9 * per / ns:.2f} ns/sample, {1e6 * per / d['traces']:.1f} "
          f"us/trace, {per / t['np.max over the same samples']:.1f}x np.max; one detect call on "
          f"100 samples: {1e3 * t['aekit one call on 100 samples']:.2f} ms")


def _report_streaming(res: dict) -> None:
    d = res.get("streaming", {"n": 0, "times": {}})
    t = d["times"]
    print(f"\n4. streaming inside one {d['n']}-sample hit, detect(chunk_size=c), ns per sample:")
    for k, v in t.items():
        if k.startswith("HitDetector"):
            print(f"{k:40s} {1e6 * v:10.1f} us per call")
        else:
            print(f"{k:40s} {1e9 * v / d['n']:10.1f}")
    for m in res.get("memory", []):
        print(f"streaming {m['mode']:8s}: {m['file_gib']:.2f} GiB, {m['samples']:.3g} samples, "
              f"{m['hits']} hits, {m['seconds']:.1f} s ({m['samples'] / m['seconds'] / 1e6:.0f} "
              f"MS/s), peak RSS {m['peak_rss_mb']:.0f} MB (getrusage; after imports "
              f"{m['rss_after_import_mb']:.0f} MB; VmHWM {m['vmhwm_mb']:.0f} MB)")


if __name__ == "__main__":
    sys.exit(main())
