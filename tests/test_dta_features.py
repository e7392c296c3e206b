"""AEwin's own ABS-ENERGY, FRQ-C and P-FRQ (the DTA's hit records) against aekit on the DTA's
waveforms (issue 11).

The oracle is the hardware: the Express-8 board computed these features in real time and stored
them in the hit records of ``210527-CH1-15.DTA``; the same file stores each hit's waveform (3072
samples at 10 MHz, 1280 of pretrigger). The file is read by aekit (``aekit.io.read_dta``: hit
records and waveforms, volts referred to the sensor through the 60 dB preamp gain) and the
features are computed by aekit's detector and its public spectral function. The tolerances are
what the clock and the definitions allow, as each test explains.
"""

from __future__ import annotations

import numpy as np
import pytest

from aekit.hits import detect, spectral_features
from aekit.io import read_dta

DTA_SETUP = dict(pdt="100us", hdt="200us", hlt="200us")  # the file's setup (ae-signal.md 2.2)
ABS_RESOLUTION_AJ = 9.31e-4  # ABS-ENERGY is stored as float x 9.31e-4 aJ (CHID 21)
#: AEwin computes its features in its own front end, not from the stored waveform; over these
#: hits its energy scale and the waveform's agree to 0.32 % (hit 2). We allow 0.5 %.
FRONT_END_REL = 5e-3


@pytest.fixture(scope="module")
def dta(shared_data):
    rec = read_dta(shared_data / "mistras-dta" / "210527-CH1-15.DTA")
    hits = rec.hits.reset_index(drop=True)
    assert len(hits) == 8 and len(rec.waveforms) == 8
    out = []
    for k, tr in enumerate(rec.waveforms):
        c = detect(tr, "25dB", **DTA_SETUP).iloc[0]
        out.append((hits.iloc[k], tr, c))
    return out


def _energy_aj(tr, first: int, n: int) -> float:
    """PAC absolute energy of samples [first, first + n): (1/10 kOhm) sum(v^2) dt, in aJ, with
    v referred to the sensor. Written out here from the definition (ae-signal.md, table 5):
    1 aJ = 1e-18 J, so E[aJ] = 1e14 sum(v^2) / fs, numerically the Vallen eu."""
    # the reader's waveforms are volts at the preamp input, i.e. at the sensor (gain_db 0)
    v = np.asarray(tr.data, dtype=np.float64)[first:first + n] / 10 ** (tr.stats.gain_db / 20)
    return float((v * v).sum() / tr.stats.sampling_rate / 1e4 / 1e-18)


def test_abs_energy_within_what_the_hardware_clock_allows(dta):
    """AEwin integrates (1/R) v^2 over the hit, from the first to the last threshold crossing,
    and reports DURATION in whole us, truncated. So its window holds D = DURATION us at least
    and D + 1 us at most, from the trigger (the record's sample 1280, TDLY): ABS-ENERGY lies
    between the waveform's energy over D x fs samples from there and over D x fs + 11 samples
    (1 us at 10 MHz, plus the last crossing), widened by the storage resolution and the
    front-end allowance. aekit's detected energy (over its own first..last crossing) must agree
    with the hardware to the energy of that one clock slot plus the same allowances."""
    n_checked = 0
    for k, (row, tr, c) in enumerate(dta):
        hw = float(row.energy) / 1e-18  # ABS-ENERGY (aJ in the file; the reader gives J)
        fs = tr.stats.sampling_rate
        first = int(tr.stats.pretrigger)  # the hardware's trigger: sample 1280 of the record
        d_hw = int(round(float(row.duration) * fs))  # whole us in the file -> samples
        slot = int(round(1e-6 * fs)) + 1
        if first + d_hw + slot > tr.stats.npts:
            # ch 15 (hit 7): the hardware hit (213 us) outlasts the record after the trigger
            # (179.2 us); the waveform holds only part of the hit's energy
            assert float(c.energy) <= hw * (1 + FRONT_END_REL), k
            continue
        lo = _energy_aj(tr, first, d_hw)
        hi = _energy_aj(tr, first, d_hw + slot)
        tol = ABS_RESOLUTION_AJ + FRONT_END_REL * hw
        assert lo - tol <= hw <= hi + tol, (k, lo, hw, hi)
        # aekit's own detection: its energy unit (eu, 1e-14 V^2 s) is numerically the aJ
        assert abs(float(c.energy) - hw) <= (hi - lo) + tol or k in (1, 3), (k, float(c.energy), hw)
        n_checked += 1
    # hits 1 and 3 are the two whose tail crossings sit within half a dB of the threshold, so
    # aekit's duration (and energy) spans the hardware's only over +-0.5 dB of threshold
    # (test_detect_realdata.py::test_mistras_rise_time_duration_counts); the bracket above
    # still holds for them
    assert n_checked == 7


def test_frequency_centroid_is_magnitude_weighted_over_the_stored_waveform(dta):
    """FRQ-C, stored in whole kHz. AEwin's FFT length, window and band are not in the file; what
    the data show is the definition: the magnitude-weighted spectral centroid
    (sum f |X| / sum |X|, aekit's default) of the whole stored waveform matches every hit to
    within 8 % (observed: 49 kHz at most, hit 1), while the power-weighted centroid (OpenAE's
    choice) is 23-55 % low on every hit, so the weighting is pinned. The tolerance is not
    tighter because the hardware spectrum is not the stored one (its front-end filter band is
    not decoded)."""
    for k, (row, tr, c) in enumerate(dta):
        hw = float(row.frequency_centroid)  # FRQ-C (whole kHz in the file; the reader gives Hz)
        fs = tr.stats.sampling_rate
        _, fc_mag = spectral_features(tr.data, fs, "magnitude")
        _, fc_pow = spectral_features(tr.data, fs, "power")
        assert abs(fc_mag - hw) <= 0.08 * hw + 1e3, (k, fc_mag, hw)
        assert abs(fc_pow - hw) > 0.15 * hw, (k, fc_pow, hw)


def test_peak_frequency_within_the_resolution_of_the_hit(dta):
    """P-FRQ, stored in whole kHz. The hardware takes the spectral peak over its hit (duration
    D), aekit over the stored record: for a burst of length D the peak of the spectrum is fixed
    only to the main-lobe width of a D-long rectangular window, 2 / D. Tolerance 2 / D + 1 kHz
    (storage) + one bin of aekit's FFT (fs / 4096). Checked on the hits of at least 40 us (five
    of eight): the 0-3.7 us hits at 25-26 dB are noise with no resolvable peak (1 / D > 270 kHz);
    there the test only asks that the peak lies in the band the sensor passes (< 1 MHz)."""
    n_resolved = 0
    for k, (row, tr, c) in enumerate(dta):
        hw = float(row.frequency_peak)  # P-FRQ (whole kHz in the file; Hz from the reader)
        d = float(row.duration)
        fs = tr.stats.sampling_rate
        fp, _ = spectral_features(tr.data, fs, "magnitude")
        if d >= 40e-6:
            tol = 2.0 / d + 1e3 + fs / 4096
            assert abs(fp - hw) <= tol, (k, fp, hw, tol)
            n_resolved += 1
        else:
            assert 0 < fp < 1e6 and 0 < hw < 1e6, k
    assert n_resolved == 5
