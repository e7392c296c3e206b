"""AEwin DTA reader: the real Express-8 file, its MistrasDTA reference npz, and files built here
byte by byte following the AEwin data file definition (SPEC.md)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import aekit.io as aio
from aekit.catalogue import Catalogue
from aekit.errors import FormatError


@pytest.fixture(scope="module")
def dta_path(shared_data):
    return shared_data / "mistras-dta" / "210527-CH1-15.DTA"


@pytest.fixture(scope="module")
def rec(dta_path):
    return aio.read_dta(dta_path)


@pytest.fixture(scope="module")
def ref(shared_data):
    with np.load(shared_data / "mistras-dta" / "210527-CH1-15.reference.npz",
                 allow_pickle=False) as z:
        return z["rec"], z["wfm"]


# -- the real file ----------------------------------------------------------------------------
def test_facts(rec):
    assert len(rec.hits) == 8
    assert len(rec.waveforms) == 8
    assert all(tr.stats.npts == 3072 for tr in rec.waveforms)
    assert all(tr.stats.sampling_rate == 10e6 for tr in rec.waveforms)
    assert all(tr.stats.pretrigger == 1280 for tr in rec.waveforms)
    for ch, s in rec.settings["channels"].items():
        assert s["threshold_db"] == 25
        assert s["threshold"] == pytest.approx(1e-6 * 10 ** (25 / 20))
        assert s["pdt"] == pytest.approx(100e-6)
        assert s["hdt"] == pytest.approx(200e-6)
        assert s["hlt"] == pytest.approx(200e-6)
        assert s["sampling_rate"] == 10e6 and s["hit_length"] == 3072
        assert s["preamp_gain_db"] == 60 and s["gain_db"] == 0
    assert sorted(rec.settings["channels"], key=int) == [str(i) for i in range(1, 16)]
    assert rec.settings["hit_features"] == ["RISE", "COUN", "ENER", "DURATION", "AMP",
                                            "ABS-ENERGY", "FRQ-C", "P-FRQ"]
    assert "Express-8" in rec.settings["product"]
    assert rec.settings["test_start"] == "2021-05-27T10:53:54"


def test_hits_agree_with_reference_npz(rec, ref):
    r, _ = ref
    h = rec.hits
    assert isinstance(h, Catalogue) and h.source == "lab-hardware"
    np.testing.assert_allclose(h["time"], r["SSSSSSSS.mmmuuun"], rtol=0, atol=1e-9)
    assert h["channel"].tolist() == [str(c) for c in r["CH"]]
    np.testing.assert_allclose(h["rise_time"], r["RISE"] * 1e-6, rtol=1e-12)
    np.testing.assert_allclose(h["duration"], r["DURATION"] * 1e-6, rtol=1e-12)
    assert h["counts"].tolist() == r["COUN"].tolist()
    assert h["energy_counts"].tolist() == r["ENER"].tolist()
    assert h["amplitude_db"].tolist() == r["AMP"].tolist()
    np.testing.assert_allclose(h["amplitude"], 1e-6 * 10 ** (r["AMP"] / 20), rtol=1e-12)
    np.testing.assert_allclose(h["magnitude"], r["AMP"] / 20, rtol=1e-12)
    np.testing.assert_allclose(h["energy"], r["ABS-ENERGY"] * 1e-18, rtol=1e-12)
    np.testing.assert_allclose(h["frequency_centroid"], r["FRQ-C"] * 1e3, rtol=1e-12)
    np.testing.assert_allclose(h["frequency_peak"], r["P-FRQ"] * 1e3, rtol=1e-12)
    assert h.units["energy"] == "J"


def test_waveforms_agree_with_reference_npz(rec, ref):
    _, w = ref
    for k, tr in enumerate(rec.waveforms):
        v_ref = np.frombuffer(w["WAVEFORM"][k], dtype=np.float64)  # MistrasDTA: preamp output
        # aekit: preamp input = MistrasDTA volts / 10**(60/20)
        np.testing.assert_allclose(tr.data * 1000.0, v_ref, rtol=1e-12, atol=0)
        assert tr.stats.channel == str(w["CH"][k])
        assert tr.stats.sampling_rate == w["SRATE"][k]
        assert tr.stats.pretrigger == -w["TDLY"][k]
        assert tr.stats.trigger_time == pytest.approx(w["SSSSSSSS.mmmuuun"][k], abs=1e-9)
        assert tr.stats.preamp_gain_db == 60 and tr.stats.reference == "preamp input"
        assert tr.stats.gain_db == 0  # nothing of the gain is left in the samples
        assert rec.hits["waveform_index"].iloc[tr.stats.hit_index] == k


def test_amplitude_reference_explained(rec):
    """With the preamp gain of sub 20 removed, AMP is the truncated waveform peak in dB(AE) and
    the first threshold crossing falls on the pretrigger sample, for every hit."""
    for tr in rec.waveforms:
        hit = rec.hits.iloc[tr.stats.hit_index]
        peak_db = 20 * np.log10(np.abs(tr.data).max() / 1e-6)
        assert np.floor(peak_db) == hit["amplitude_db"]
        first = int(np.flatnonzero(np.abs(tr.data) >= tr.stats.threshold)[0])
        assert first in (1280, 1281)
    assert all(s["amplitude_offset_db"] == 60 for s in rec.settings["channels"].values())
    raw = aio.read_dta(rec.hits.files[0], waveform_reference="preamp-output").waveforms
    assert np.abs(raw[0].data).max() == pytest.approx(1000 * np.abs(rec.waveforms[0].data).max())


def test_time_driven(rec):
    td = rec.time_driven
    times = np.unique(td["time"].to_numpy())
    assert times.size == 26721
    np.testing.assert_allclose(np.diff(times), rec.settings["demand_interval"], atol=1e-6)
    assert rec.settings["demand_interval"] == 1.0
    per = td.groupby("time")["channel"].apply(list)
    assert per.iloc[0] == [str(i) for i in range(1, 16)]
    assert times[-1] / 3600 == pytest.approx(7.42, abs=0.01)


def test_read_returns_hits(dta_path, tmp_path):
    odd = tmp_path / "renamed.bin"
    odd.write_bytes(dta_path.read_bytes())
    assert aio.detect_format(odd) == "mistras-dta"
    cat = aio.read(odd)
    assert isinstance(cat, Catalogue) and len(cat) == 8
    assert cat.attrs["settings"]["channels"]["7"]["threshold_db"] == 25


def test_truncated_real_file(dta_path, tmp_path):
    raw = dta_path.read_bytes()
    for cut in (1, 2, 100, 34977 + 500, 83920 + 3000, len(raw) - 1):
        p = tmp_path / f"cut{cut}.DTA"
        p.write_bytes(raw[:cut])
        with pytest.raises(FormatError, match=p.name):
            aio.read_dta(p)


# -- files built here -------------------------------------------------------------------------
def _msg(mid: int, body: bytes) -> bytes:
    if 40 <= mid <= 49:
        return struct.pack("<HB", len(body) + 2, mid) + b"\x00" + body
    return struct.pack("<HB", len(body) + 1, mid) + body


def _sub(sid: int, body: bytes) -> bytes:
    return struct.pack("<HB", len(body) + 1, sid) + body


def _tot(t: float) -> bytes:
    ticks = int(round(t / 0.25e-6))
    return struct.pack("<IH", ticks & 0xFFFFFFFF, ticks >> 32)


HIT_CHIDS = [1, 2, 3, 4, 5, 6, 17, 20, 21, 13, 23, 24]


def _hit(t, cid, rise, pcnts, coun, ener, dur, amp, rms, ss, abse, afrq, frqc, pfrq) -> bytes:
    body = _tot(t) + bytes([cid]) + struct.pack("<HHHHiBHifHHH", rise, pcnts, coun, ener, dur,
                                                  amp, rms, ss, abse, afrq, frqc, pfrq)
    return _msg(1, body)


def _build_dta(path, waveform, amp=73, preamp=40):
    """A DTA with one hit on channel 2 and its waveform. The defaults are consistent: the
    waveform peak (3000 counts, 10 V / 32768, 6 dB system gain) is 113.2 dB at the preamp
    output, so with a 40 dB preamp AMP = floor(73.2) = 73."""
    setup = struct.pack("<H", 103)
    setup += _sub(5, bytes([len(HIT_CHIDS)] + HIT_CHIDS + [0]))
    setup += _sub(6, bytes([2, 3, 8, 1, 1]))  # demand set: COUN, ASL; parametric 1
    setup += _sub(102, struct.pack("<HH", 500, 0))
    for c in (1, 2):
        setup += _sub(20, bytes([c, preamp]))                 # preamp 40 dB
        setup += _sub(22, bytes([c, 45, 6]))                  # threshold 45 dB
        setup += _sub(23, bytes([c, 6, 0x14]))                # system gain 6 dB
        setup += _sub(24, bytes([c]) + struct.pack("<H", 400))  # HDT 800 us
        setup += _sub(25, bytes([c]) + struct.pack("<H", 500))  # HLT 1000 us
        setup += _sub(26, bytes([c]) + struct.pack("<H", 200))  # PDT 200 us
        setup += _sub(173, bytes([42]) + struct.pack("<HBBxHBHHHHHhHH", 100, 2, 1, 17, c, 1, 0,
                                                       5000, 0, 1, -256, 10, 45))
    out = _msg(41, struct.pack("<H", 100) + b"Test Rig\n\rVersion 1.00\n\r")
    out += _msg(7, b"unit test\x00")
    out += _msg(99, b"Mon Jan 02 03:04:05 2023\n\x00")
    out += _msg(42, setup)
    out += _msg(128, _tot(0.0))
    for k in range(3):  # time-driven records at 0.5 s, both channels
        body = _tot(0.5 * (k + 1)) + bytes([1]) + struct.pack("<H", 3277 * (k + 1))
        body += bytes([1]) + struct.pack("<HB", 10 * k, 20 + k)
        body += bytes([2]) + struct.pack("<HB", 5 * k, 30 + k)
        out += _msg(2, body)
        if k == 0:
            out += _hit(0.75, 2, 38, 4, 17, 3, 175, amp, 500, 1000, 1e6, 120, 250, 180)
            out += _msg(173, bytes([1]) + _tot(0.75) + bytes([2, 0]) +
                        waveform.astype("<i2").tobytes())
    out += _msg(129, _tot(2.0))
    path.write_bytes(out)


@pytest.fixture
def built(tmp_path):
    wave = (np.sin(np.arange(1024) / 7.0) * 3000).astype(np.int16)
    p = tmp_path / "built.DTA"
    _build_dta(p, wave)
    return p, wave


def test_built_file_hits_and_units(built):
    p, _ = built
    r = aio.read_dta(p)
    h = r.hits.iloc[0]
    assert len(r.hits) == 1
    assert h["time"] == pytest.approx(0.75, abs=1e-12)
    assert h["channel"] == "2"
    assert h["rise_time"] == pytest.approx(38e-6)
    assert h["counts_to_peak"] == 4 and h["counts"] == 17 and h["energy_counts"] == 3
    assert h["duration"] == pytest.approx(175e-6)
    assert h["amplitude_db"] == 73
    assert h["amplitude"] == pytest.approx(1e-6 * 10 ** (73 / 20))
    assert h["rms"] == pytest.approx(500 / 5000)
    assert h["signal_strength"] == pytest.approx(1000 * 3.05e-12)
    assert h["energy"] == pytest.approx(1e6 * 9.31e-4 * 1e-18)
    assert h["frequency_avg"] == pytest.approx(120e3)
    assert h["frequency_centroid"] == pytest.approx(250e3)
    assert h["frequency_peak"] == pytest.approx(180e3)
    assert h["waveform_index"] == 0


def test_built_file_setup(built):
    p, _ = built
    s = aio.read_dta_settings(p)
    assert s["product"] == "Test Rig Version 1.00"
    assert s["test_label"] == "unit test"
    assert s["demand_interval"] == 0.5
    assert s["demand_features"] == ["COUN", "ASL"] and s["demand_parametrics"] == [1]
    for c in ("1", "2"):
        ch = s["channels"][c]
        assert ch["threshold_db"] == 45 and ch["gain_db"] == 6 and ch["preamp_gain_db"] == 40
        assert ch["hdt"] == pytest.approx(800e-6)
        assert ch["hlt"] == pytest.approx(1000e-6)
        assert ch["pdt"] == pytest.approx(200e-6)
        assert ch["sampling_rate"] == 5e6 and ch["pretrigger"] == 256
        assert ch["hit_length"] == 1024 and ch["max_input"] == 10
        assert ch["amplitude_offset_db"] == 40


def test_built_file_waveform_scaling(built):
    p, wave = built
    tr = aio.read_dta(p).waveforms[0]
    # counts * MXIN / 32768 / system gain (6 dB) / preamp gain (40 dB)
    expect = wave * 10.0 / 32768 / 10 ** (6 / 20) / 10 ** (40 / 20)
    np.testing.assert_allclose(tr.data, expect, rtol=1e-12)
    assert tr.stats.gain_db == 0
    assert tr.stats.preamp_gain_db == 40 and tr.stats.system_gain_db == 6
    assert tr.stats.sampling_rate == 5e6
    assert tr.stats.starttime == pytest.approx(0.75 - 256 / 5e6, abs=1e-12)
    assert tr.stats.hit_index == 0


def test_built_file_time_driven(built):
    p, _ = built
    td = aio.read_dta(p).time_driven
    assert len(td) == 6
    assert td["time"].tolist() == pytest.approx([0.5, 0.5, 1.0, 1.0, 1.5, 1.5])
    assert td["channel"].tolist() == ["1", "2"] * 3
    assert td["counts"].tolist() == [0, 0, 10, 5, 20, 10]
    assert td["asl"].tolist() == [20, 30, 21, 31, 22, 32]
    assert td["parametric1"].tolist() == pytest.approx(
        [3277 * 10 / 32768, 3277 * 10 / 32768, 6554 * 10 / 32768, 6554 * 10 / 32768,
         9831 * 10 / 32768, 9831 * 10 / 32768])
    assert set(td["kind"]) == {"time-driven"}


def test_built_file_without_setup_is_rejected(tmp_path):
    p = tmp_path / "nosetup.DTA"
    p.write_bytes(_msg(41, struct.pack("<H", 100) + b"X\n\r") + _msg(128, _tot(0)))
    with pytest.raises(FormatError, match="no hardware setup"):
        aio.read_dta(p)


def test_detected_when_the_setup_comes_first_and_is_long(tmp_path):
    """A file starting with a hardware setup longer than the sniffed head is still a DTA."""
    setup = struct.pack("<H", 103) + b"".join(_sub(200, bytes(100)) for _ in range(60))
    setup += _sub(5, bytes([1, 6, 0]))
    p = tmp_path / "long_setup.bin"
    p.write_bytes(_msg(42, setup) + _msg(128, _tot(0.0)))
    assert len(setup) > 4096
    assert aio.detect_format(p) == "mistras-dta"
    assert len(aio.read(p)) == 0
    assert aio.read_dta_settings(p)["hit_features"] == ["AMP"]


def test_file_without_start_date(tmp_path):
    """MistrasDTA 0.1.7 needs message 99 (test start); aekit reads the hits without it."""
    wave = np.zeros(16, dtype=np.int16)
    full = tmp_path / "full.DTA"
    _build_dta(full, wave)
    raw = full.read_bytes()
    i = raw.index(b"Mon Jan 02") - 3
    (n,) = struct.unpack_from("<H", raw, i)
    p = tmp_path / "no99.DTA"
    p.write_bytes(raw[:i] + raw[i + 2 + n:])
    r = aio.read_dta(p)
    assert len(r.hits) == 1 and r.hits["amplitude_db"].iloc[0] == 73
    assert "test_start" not in r.settings


def test_hits_round_trip_through_csv(rec, tmp_path):
    from aekit.catalogue import read_catalogue

    back = read_catalogue(rec.hits.write(tmp_path / "hits.csv"))
    assert back["amplitude_db"].tolist() == rec.hits["amplitude_db"].tolist()
    assert back["waveform_index"].tolist() == list(range(8))
    assert back.attrs["settings"]["channels"]["15"]["hlt"] == pytest.approx(200e-6)
