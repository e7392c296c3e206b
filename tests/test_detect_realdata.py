"""The detector on real lab recordings against the acquisition hardware's own hit features.

* Vallen AMSY-6 steel plate (``vallen-steel-plate``): 4 transients (5 MHz, int16 counts, FLAC)
  and the 4 hits the hardware measured (pridb). Thr = the stored 100.47 uV, DDT 250 us as HDT,
  no PDT (Vallen has none), RAT 2 as HLT.
* MISTRAS Express-8 / AEwin (``mistras-dta``): 8 hits and their 3072-sample, 10 MHz waveforms;
  setup threshold 25 dB(AE), PDT 100 / HDT 200 / HLT 200 us. Waveforms are read with MistrasDTA
  (volts at the preamp *output*); the preamp gain, 60 dB, is read from the file (hardware setup,
  sub-message 20) and given to the trace as ``gain_db``: that is the "60 dB offset" between the
  waveform peak and AMP (ae-signal.md 2.2).
"""

from __future__ import annotations

import math
import sqlite3
import struct

import numpy as np
import pytest

from aekit.core import Trace
from aekit.hits import detect

vae = pytest.importorskip("vallenae")
MistrasDTA = pytest.importorskip("MistrasDTA")


# --- Vallen -----------------------------------------------------------------------------------
def _vallen(shared_data):
    d = shared_data / "vallen-steel-plate"
    hits = vae.io.PriDatabase(str(d / "sample.pridb")).read_hits()
    tra = vae.io.TraDatabase(str(d / "sample.tradb"))
    info = tra.read().drop(columns="data")
    with sqlite3.connect(f"file:{d / 'sample.tradb'}?mode=ro", uri=True) as con:
        tr_mv = {int(p): float(f) for p, f in
                 con.execute("select ID, TR_mV from tr_params where TR_mV > 0")}
    return d, hits, tra, info, tr_mv


def _check_vallen(cat, h):
    assert len(cat) == 1, "one hit per transient"
    c = cat.iloc[0]
    assert float(c.amplitude) == pytest.approx(h.amplitude, rel=0.01)
    assert abs(float(c.rise_time) - h.rise_time) <= 1e-6
    assert abs(float(c.duration) - h.duration) <= 1e-6
    assert float(c.energy) == pytest.approx(h.energy, rel=0.005)          # eu
    assert float(c.signal_strength) * 1e9 == pytest.approx(h.signal_strength, rel=0.005)  # nVs
    assert int(c.counts) == pytest.approx(h.counts, rel=0.02)
    return c


def test_vallen_steel_plate_int16_counts_reproduce_hardware(shared_data):
    d, hits, tra, info, tr_mv = _vallen(shared_data)
    assert len(info) == 4
    for trai, row in info.iterrows():
        raw, _ = tra.read_wave(trai, raw=True)
        assert raw.dtype == np.int16
        h = hits[hits.trai == trai].iloc[0]
        tr = Trace(raw, sampling_rate=float(row.samplerate), units="V",
                   calib=tr_mv[int(row.param_id)] * 1e-3, channel=str(row.channel))
        cat = detect(tr, float(h.threshold), hdt="250us", hlt="2us", pdt=None)
        c = _check_vallen(cat, h)
        # the first crossing is at the end of the 500-sample pretrigger
        assert int(c.step) in (row.pretrigger, row.pretrigger + 1)
        assert cat.units["energy"] == "eu"
        assert float(c.amplitude_db) == pytest.approx(20 * math.log10(c.amplitude / 1e-6))


def test_vallen_steel_plate_through_aekit_io(shared_data):
    import aekit.io as aio
    d, hits, *_ = _vallen(shared_data)
    st = aio.read(d / "sample.tradb")
    assert len(st) == 4
    cat = detect(st, float(hits.threshold.iloc[0]), hdt="250us", hlt="2us")
    assert len(cat) == 4
    for _, h in hits.iterrows():
        sub = cat[cat.channel == str(int(h.channel))]
        _check_vallen(sub, h)
        # the catalogue's time is on the recording's clock: within a sample of the hardware's
        assert abs(float(sub.time.iloc[0]) - h.time) <= 2e-7 + 1e-9


# --- MISTRAS ----------------------------------------------------------------------------------
def _preamp_gain_db(path) -> dict[int, int]:
    """Preamp gain per channel from the DTA hardware setup (ID 42, sub-message 20: CID, dB)."""
    b = path.read_bytes()
    pos = 0
    while pos < len(b):
        length, mid = struct.unpack_from("<HB", b, pos)
        if mid == 42:
            body = b[pos + 3:pos + 2 + length]
            q, out = 3, {}           # 2nd ID byte + MVERN (2), then LSUB(2) SUBID(1) ...
            while q < len(body):
                lsub = struct.unpack_from("<H", body, q)[0]
                if body[q + 2] == 20:
                    out[body[q + 3]] = body[q + 4]
                q += 2 + lsub
            return out
        pos += 2 + length
    raise AssertionError("no hardware setup message")


def _dta(shared_data):
    path = shared_data / "mistras-dta" / "210527-CH1-15.DTA"
    rec, wfm = MistrasDTA.read_bin(str(path))
    gains = _preamp_gain_db(path)
    out = []
    for r, w in zip(rec, wfm):
        assert r["CH"] == w["CH"]
        _, v = MistrasDTA.get_waveform_data(w)
        tr = Trace(v, sampling_rate=float(w["SRATE"]), units="V", channel=str(w["CH"]),
                   gain_db=float(gains[int(w["CH"])]), pretrigger=-int(w["TDLY"]))
        out.append((r, tr))
    return out


DTA_SETUP = dict(pdt="100us", hdt="200us", hlt="200us")


def test_mistras_amplitude_reference_is_the_preamp_gain(shared_data):
    hits = _dta(shared_data)
    assert len(hits) == 8
    for r, tr in hits:
        assert tr.stats.gain_db == 60.0
        cat = detect(tr, "25dB", **DTA_SETUP)
        c = cat.iloc[0]
        # AEwin stores whole dB, truncated: AMP = floor(dB(AE) at the preamp input)
        assert math.floor(float(c.amplitude_db)) == int(r["AMP"])
        # the hit starts where the hardware triggered: at the end of the 1280-sample pretrigger
        assert int(c.step) in (1280, 1281)
    # without the gain the same waveform reads 60 dB too high
    r, tr = hits[0]
    tr0 = Trace(tr.data, sampling_rate=tr.stats.sampling_rate, units="V")
    c0 = detect(tr0, 1e-6 * 10 ** (85 / 20), **DTA_SETUP).iloc[0]
    assert math.floor(float(c0.amplitude_db)) == int(r["AMP"]) + 60


def test_mistras_rise_time_duration_counts(shared_data):
    """Tolerances: AEwin reports RISE and DURATION in whole us (truncated), so
    0 <= ours - hardware <= 1 us + one 10 MHz sample. Counts within 3 (see the exceptions)."""
    clock = 1e-6 + 1e-7 + 1e-12
    hits = _dta(shared_data)
    dur_exceptions = {}
    for k, (r, tr) in enumerate(hits):
        cat = detect(tr, "25dB", **DTA_SETUP)
        c = cat.iloc[0]
        rise_hw, dur_hw = r["RISE"] * 1e-6, r["DURATION"] * 1e-6
        assert 0 <= float(c.rise_time) - rise_hw <= clock, k
        assert abs(int(c.counts) - int(r["COUN"])) <= 3, k
        if 0 <= float(c.duration) - dur_hw <= clock:
            continue
        dur_exceptions[k] = (tr.stats.channel, r, tr, c)
    # Three durations fall outside the clock tolerance; each has a reason that is checked here.
    assert sorted((v[0], k) for k, v in dur_exceptions.items()) == [("15", 7), ("5", 1), ("6", 3)]
    # ch 15: the hardware hit (213 us) is longer than the waveform after the trigger
    # (3072 - 1280 samples = 179.2 us). The waveform cannot show the end of the hit; our last
    # crossing is within HDT of the end of the record, i.e. the hit is still open there.
    ch, r, tr, c = dur_exceptions.pop(7)
    post = (tr.stats.npts - 1 - int(c.step)) / tr.stats.sampling_rate
    assert r["DURATION"] * 1e-6 > post >= float(c.duration)
    assert post - float(c.duration) < 200e-6
    # ch 5 (hit 1) and ch 6 (hit 3): the hit's tail has crossings within half a dB of the
    # threshold (ch 6: two samples 1 ADC count = 0.11 dB above it). AEwin sets thresholds and
    # reports AMP in whole dB; within +-0.5 dB of the set threshold the duration spans the
    # hardware's value.
    for k, (ch, r, tr, c) in dur_exceptions.items():
        durs = [float(detect(tr, f"{25 + d}dB", **DTA_SETUP).duration.iloc[0])
                for d in (-0.5, 0.0, 0.5)]
        assert min(durs) - 1.1e-6 <= r["DURATION"] * 1e-6 <= max(durs), (ch, durs)


def test_vallen_counts_to_peak_and_peak_frequency_match_visualtr(shared_data):
    """VisualTR's features (trfdb) were computed from the same 5 MHz transients: counts to peak
    within 1, spectral peak within one bin of VisualTR's spectrum (5 MHz / 1024 = 4.9 kHz)."""
    d, hits, tra, info, tr_mv = _vallen(shared_data)
    trf = vae.io.TrfDatabase(str(d / "sample.trfdb")).read()
    for trai, row in info.iterrows():
        raw, _ = tra.read_wave(trai, raw=True)
        h = hits[hits.trai == trai].iloc[0]
        tr = Trace(raw, sampling_rate=float(row.samplerate), units="V",
                   calib=tr_mv[int(row.param_id)] * 1e-3)
        c = detect(tr, float(h.threshold), hdt="250us").iloc[0]
        assert abs(int(c.counts_to_peak) - int(trf.loc[trai, "CTP"])) <= 1
        assert abs(float(c.frequency_peak) - 1e3 * trf.loc[trai, "FFT_FoM"]) <= 5e6 / 1024


def test_mistras_through_aekit_io_agrees(shared_data):
    """aekit.io's DTA waveforms (volts referred to the preamp input) give the same hits."""
    import aekit.io as aio
    rec = aio.read_dta(shared_data / "mistras-dta" / "210527-CH1-15.DTA")
    assert len(rec.waveforms) == 8
    for (r, tr), tr_io in zip(_dta(shared_data), rec.waveforms):
        ours = detect(tr, "25dB", **DTA_SETUP).iloc[0]
        theirs = detect(tr_io, "25dB", **DTA_SETUP).iloc[0]
        assert math.floor(float(theirs.amplitude_db)) == int(r["AMP"])
        assert float(theirs.amplitude_db) == pytest.approx(float(ours.amplitude_db), abs=1e-9)
        for c in ("rise_time", "duration", "counts", "counts_to_peak"):
            assert theirs[c] == ours[c], c
