"""Slow, obviously correct reference hit detector and features (pure Python, no numba).

Written from the rules in ``docs/theory_detect.md``, independently of the kernel: first list every
threshold crossing, then group the list into hits (HDT, max duration, HLT), then compute each
feature with its own plain loop over the hit's samples. Used only by the tests.
"""

from __future__ import annotations

import math

import numpy as np


def crossings(x, thr_raw):
    """Indices i with |x[i]| >= thr_raw (compared as Python floats, exactly)."""
    return [i for i in range(len(x)) if abs(float(x[i])) >= thr_raw]


def segment(cross, hdt, hlt=0, max_duration=None, hlt_origin="hdt"):
    """Group crossing indices into hits: list of (first, last, cut)."""
    hits = []
    rearm = 0
    k = 0
    while k < len(cross):
        c = cross[k]
        if c < rearm:          # inside the lockout: ignored
            k += 1
            continue
        first = last = c
        k += 1
        cut = False
        while k < len(cross) and cross[k] - last <= hdt:
            if max_duration is not None and cross[k] - first > max_duration:
                cut = True
                break
            last = cross[k]
            k += 1
        hits.append((first, last, cut))
        if cut:
            rearm = cross[k]   # the next hit starts at the crossing that cut this one
        elif hlt_origin == "hdt":
            rearm = last + hdt + hlt + 1
        else:
            rearm = last + max(hdt, hlt) + 1
    return hits


def peak_index(x, first, last, pdt):
    """Peak of the hit: first sample of largest |x|; with PDT a larger value replaces the current
    peak only within PDT samples of it."""
    p = first
    for i in range(first + 1, last + 1):
        if abs(float(x[i])) > abs(float(x[p])):
            if pdt is None or i - p <= pdt:
                p = i
    return p


def positive_crossings(x, thr_raw, first, upto):
    """Count i in [first, upto] with x[i] >= thr and x[i-1] < thr (x[-1] counts as below)."""
    n = 0
    for i in range(first, upto + 1):
        prev_below = True if i == 0 else float(x[i - 1]) < thr_raw
        if float(x[i]) >= thr_raw and prev_below:
            n += 1
    return n


def naive_detect(x, threshold, *, fs, hdt, pdt=None, hlt=0, max_duration=None,
                 hlt_origin="hdt", calib=1.0, gain_db=0.0, ref=1e-6, energy_scale=1e14,
                 start_index=0, origin_time=0.0):
    """Hits of a whole array; timing parameters in samples. Returns a list of dicts.

    Features are referred to the preamp input: the samples times ``calib`` still contain
    ``gain_db``, so the input signal is ``x * calib / 10**(gain_db / 20)``."""
    thr_raw = threshold / abs(calib)
    x = [float(v) for v in np.asarray(x)]
    dt = 1.0 / fs
    ac = abs(calib) / 10 ** (gain_db / 20)  # raw count -> volts at the preamp input
    out = []
    for first, last, cut in segment(crossings(x, thr_raw), hdt, hlt, max_duration, hlt_origin):
        p = peak_index(x, first, last, pdt)
        n = last - first + 1
        s2 = 0.0
        s1 = 0.0
        for i in range(first, last + 1):
            s2 += (x[i] * ac) ** 2
            s1 += abs(x[i]) * ac
        # AEwin AMP: the largest |x| of the hit whatever the PDT (PDT sets p for rise/CTP only)
        amp = max(abs(x[i]) for i in range(first, last + 1)) * ac
        amp_db = 20 * math.log10(amp / ref)
        counts = positive_crossings(x, thr_raw, first, last)
        duration = (last - first) * dt
        out.append(dict(
            time=origin_time + (start_index + first) * dt,
            step=start_index + first,
            first=first, last=last, peak=p, cut=cut,
            amplitude=amp,
            amplitude_db=amp_db,
            rise_time=(p - first) * dt,
            duration=duration,
            counts=counts,
            counts_to_peak=positive_crossings(x, thr_raw, first, p),
            energy=s2 * dt * energy_scale,
            signal_strength=s1 * dt,
            rms=math.sqrt(s2 / n),
            asl=20 * math.log10(s1 / n / ref),
            frequency_avg=counts / duration if duration > 0 else math.nan,
            magnitude=amp_db / 20,
            waveform=np.array(x[first:last + 1]) * abs(calib),
        ))
    return out


def naive_spectrum(w, fs):
    """Peak and magnitude-weighted centroid from a direct DFT (no FFT) of w - mean(w) zero-padded
    to 2^k."""
    mean = sum(float(v) for v in w) / len(w)
    w = [float(v) - mean for v in w]
    nfft = 1
    while nfft < len(w):
        nfft *= 2
    mags = []
    for k in range(nfft // 2 + 1):
        re = im = 0.0
        for i, v in enumerate(w):
            ang = -2 * math.pi * k * i / nfft
            re += v * math.cos(ang)
            im += v * math.sin(ang)
        mags.append(math.hypot(re, im))
    freqs = [k * fs / nfft for k in range(len(mags))]
    kmax = max(range(len(mags)), key=lambda k: (mags[k], -k))
    total = sum(mags)
    if total == 0:
        return math.nan, math.nan       # nothing but DC (e.g. a one-sample hit)
    return freqs[kmax], sum(f * m for f, m in zip(freqs, mags)) / total
