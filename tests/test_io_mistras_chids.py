"""AEwin DTA files MistrasDTA 0.1.7 cannot read: partial powers (CHID 22), undocumented CHID 31,
characteristics of unknown size, continued files (message 8), and the preamp-gain cross-check.

The synthetic files are built here from the AEwin data file definition (MistrasDTA's
docs/SPEC.md and SPEC_supplement.md); the hit message is the supplement's worked example, byte
for byte, with the values the supplement states for it.
"""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest

import aekit.io as aio
from aekit.errors import ParameterError
from aekit.io import mistras as mio

# SPEC_supplement.md, "Example": message 5 body, message 109 and one hit message (ID 1).
EX_SUB5 = bytes.fromhex("08 01 03 04 05 06 15 16 17 01")
EX_109 = bytes.fromhex("00 04 00 00 00 00 00 03 00 01 00 04 00 09 00 02 00"
                       "0A 00 0D 00 03 00 0E 00 13 00 01 00 01 00 00 00 13 00")
EX_HIT = bytes.fromhex("20 00 01 EF 11 28 01 00 00 01 62 00 10 00 1F 00 6C 00 00 00"
                       "46 1C 14 40 4C 00 00 01 62 C0 00 01 1F 00")
EX_RTOT = bytes.fromhex("EF 11 28 01 00 00")
EX_TIME = 0x012811EF * 0.25e-6          # 00:00:04.8508117 in the supplement's line display


def _msg(mid: int, body: bytes) -> bytes:
    if 40 <= mid <= 49:
        return struct.pack("<HB", len(body) + 2, mid) + b"\x00" + body
    return struct.pack("<HB", len(body) + 1, mid) + body


def _sub(sid: int, body: bytes) -> bytes:
    return struct.pack("<HB", len(body) + 1, sid) + body


def _wave(amp_counts=1098, n=1024):
    return (np.sin(np.arange(n) / 5.0) * amp_counts).astype(np.int16)


def _setup(sub5=EX_SUB5, preamp=40, with_gain=True) -> bytes:
    setup = struct.pack("<H", 200) + _sub(5, sub5) + _sub(109, EX_109)
    setup += _sub(20, bytes([1, preamp]))
    setup += _sub(22, bytes([1, 45, 6]))
    if with_gain:
        setup += _sub(23, bytes([1, 0, 0x14]))
    setup += _sub(24, bytes([1]) + struct.pack("<H", 400))
    setup += _sub(26, bytes([1]) + struct.pack("<H", 200))
    setup += _sub(173, bytes([42]) + struct.pack("<HBBxHBHHHHHhHH", 100, 2, 1, 17, 1, 1, 0,
                                                   5000, 0, 1, -256, 10, 45))
    return _msg(42, setup)


def _head(**kw) -> bytes:
    return (_msg(41, struct.pack("<H", 401) + b"Micro-SHM-4\r\nVersion 4.01\r\n")
            + _msg(99, b"Wed Jan 14 06:11:58 2026\n\x00") + _setup(**kw))


def _data(hit=EX_HIT, wave=None) -> bytes:
    wave = _wave() if wave is None else wave
    return (_msg(128, bytes(6) + b"\x01") + hit
            + _msg(173, bytes([1]) + EX_RTOT + bytes([1, 0]) + wave.astype("<i2").tobytes())
            + _msg(129, bytes(6) + b"\x01"))


def _quiet_read(path, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = aio.read_dta(path, **kw)
    return rec, [str(x.message) for x in w]


def test_supplement_example_with_partial_powers(tmp_path):
    p = tmp_path / "pp.DTA"
    p.write_bytes(_head() + _data())
    rec, warns = _quiet_read(p)
    assert warns == []
    h = rec.hits.iloc[0]
    assert len(rec.hits) == 1 and h["channel"] == "1"
    assert h["time"] == pytest.approx(4.8508117, abs=1e-7)
    # the values the supplement gives for this message
    assert h["rise_time"] == pytest.approx(98e-6) and h["counts"] == 16
    assert h["energy_counts"] == 31 and h["duration"] == pytest.approx(108e-6)
    assert h["amplitude_db"] == 70
    assert h["energy"] == pytest.approx(46.878e3 * 1e-18, rel=1e-4)   # 46.878E+03 aJ
    assert [h[f"partial_power_{k}"] for k in (1, 2, 3, 4)] == [0, 0, 1, 98]
    assert h["frequency_centroid"] == pytest.approx(192e3)
    assert rec.hits.units["partial_power_1"] == "%"
    assert rec.settings["partial_power_segments"] == 4
    assert rec.settings["decoder"].startswith("aekit")
    # the waveform is not lost: 10 V / 32768 per count, 40 dB preamp, linked to its hit
    assert len(rec.waveforms) == 1
    tr = rec.waveforms[0]
    np.testing.assert_allclose(tr.data, _wave() * (10.0 / 32768) / 100.0, rtol=1e-12)
    assert tr.stats.sampling_rate == 5e6 and tr.stats.pretrigger == 256
    assert tr.stats.hit_index == 0 and rec.hits["waveform_index"].iloc[0] == 0
    assert rec.settings["channels"]["1"]["preamp_gain_check"]["agrees"]


def test_chid31_is_kept_raw_with_a_warning(tmp_path):
    sub5 = bytes([9, 1, 3, 4, 5, 6, 21, 22, 23, 31, 1])
    hit = bytearray(EX_HIT)
    hit[0] += 2                                    # two more bytes for CHID 31
    hit = bytes(hit[:31]) + struct.pack("<H", 0xBEEF) + bytes(hit[31:])
    p = tmp_path / "c31.DTA"
    p.write_bytes(_head(sub5=sub5) + _data(hit=hit))
    rec, warns = _quiet_read(p)
    assert any("CHID 31" in w and "raw" in w for w in warns)
    h = rec.hits.iloc[0]
    assert h["chid31_raw"] == 0xBEEF
    assert h["frequency_centroid"] == pytest.approx(192e3) and h["amplitude_db"] == 70
    assert len(rec.waveforms) == 1


def test_characteristic_of_unknown_size_keeps_times_and_waveforms(tmp_path):
    sub5 = bytes([3, 1, 99, 6, 1])
    hit = _msg(1, EX_RTOT + bytes([1]) + struct.pack("<H", 98) + bytes([7, 7, 70, 1, 0, 0]))
    p = tmp_path / "c99.DTA"
    p.write_bytes(_head(sub5=sub5) + _data(hit=hit))
    rec, warns = _quiet_read(p)
    assert any("CHID 99" in w and "no size" in w for w in warns)
    h = rec.hits.iloc[0]
    assert h["time"] == pytest.approx(EX_TIME) and h["rise_time"] == pytest.approx(98e-6)
    assert "amplitude_db" not in rec.hits.columns          # after the unknown one: not located
    assert len(rec.waveforms) == 1 and rec.waveforms[0].stats.npts == 1024


def test_continued_file_with_embedded_setup(tmp_path):
    """Message 8 (type B) at the start: 8 DOS time bytes, then the first file's setup."""
    first = tmp_path / "first.DTA"
    first.write_bytes(_head() + _data())
    cont = tmp_path / "first__2.DTA"
    cont.write_bytes(_msg(8, bytes(range(8)) + _head()) + _data())
    a, wa = _quiet_read(first)
    b, wb = _quiet_read(cont)
    assert wa == wb == []
    assert b.settings["continued_file"] is True
    assert b.settings["channels"]["1"]["threshold_db"] == 45
    for c in ("time", "rise_time", "counts", "amplitude_db", "partial_power_4"):
        assert b.hits[c].tolist() == a.hits[c].tolist()
    np.testing.assert_array_equal(b.waveforms[0].data, a.waveforms[0].data)
    assert aio.detect_format(cont) == "mistras-dta"


def test_waveforms_of_a_channel_without_gain_setting(tmp_path):
    """MistrasDTA fails with KeyError on such files (gain[CID]); aekit reads them at 0 dB."""
    p = tmp_path / "nogain.DTA"
    p.write_bytes(_head(with_gain=False) + _data())
    rec, warns = _quiet_read(p)
    assert any("no gain setting" in w for w in warns)
    assert len(rec.waveforms) == 1


def test_preamp_gain_cross_check_and_override(tmp_path):
    """Setup says 26 dB, the waveform says 40 dB (its peak is 110.5 dB at the preamp output and
    AMP is 70): a warning names the implied gain; the user's value silences it."""
    p = tmp_path / "gain26.DTA"
    p.write_bytes(_head(preamp=26) + _data())
    rec, warns = _quiet_read(p)
    assert len(warns) == 1 and "preamp gain disagrees" in warns[0]
    chk = rec.settings["channels"]["1"]["preamp_gain_check"]
    assert not chk["agrees"] and chk["implied_gain_db"] == pytest.approx(40.2, abs=0.5)
    fixed, warns = _quiet_read(p, preamp_gain_db=40)
    assert warns == []
    ch = fixed.settings["channels"]["1"]
    assert ch["preamp_gain_source"] == "user" and ch["preamp_gain_db_setup"] == 26
    peak_db = 20 * np.log10(np.abs(fixed.waveforms[0].data).max() / 1e-6)
    assert np.floor(peak_db) == fixed.hits["amplitude_db"].iloc[0] == 70
    per_ch, warns = _quiet_read(p, preamp_gain_db={"1": 40.0})
    assert warns == [] and per_ch.waveforms[0].stats.preamp_gain_db == 40
    with pytest.raises(ParameterError, match="preamp_gain_db"):
        aio.read_dta(p, preamp_gain_db="forty")


def test_own_decoder_equals_mistrasdta_on_the_real_file(shared_data):
    """The decoder used where MistrasDTA cannot read a file gives MistrasDTA's values on the real
    Express-8 file, which MistrasDTA reads."""
    from MistrasDTA import MistrasDTA as M

    path = shared_data / "mistras-dta" / "210527-CH1-15.DTA"
    data = path.read_bytes()
    msgs = mio._messages(path, data)
    settings = mio._setup(path, data, msgs)
    rec = mio._decode_hits(path, data, msgs, settings)
    wfm = mio._decode_waveforms(path, data, msgs, settings)
    ref, ref_w = M.read_bin(str(path))
    assert len(rec["CH"]) == len(ref) == 8
    for name in ["SSSSSSSS.mmmuuun", "CH"] + settings["hit_features"]:
        np.testing.assert_array_equal(rec[name], np.asarray(ref[name], dtype=float), name)
    assert len(wfm) == len(ref_w) == 8
    for mine, theirs in zip(wfm, ref_w):
        assert mine["SSSSSSSS.mmmuuun"] == theirs["SSSSSSSS.mmmuuun"]
        assert mine["CH"] == theirs["CH"] and mine["SRATE"] == theirs["SRATE"]
        assert mine["TDLY"] == theirs["TDLY"]
        assert mine["WAVEFORM"] == theirs["WAVEFORM"]            # bit for bit


def test_real_file_gain_check_agrees(shared_data):
    rec, warns = _quiet_read(shared_data / "mistras-dta" / "210527-CH1-15.DTA")
    assert not [w for w in warns if "preamp" in w]
    checks = [c["preamp_gain_check"] for c in rec.settings["channels"].values()
              if "preamp_gain_check" in c]
    assert sum(c["hits"] for c in checks) == 8
    assert all(c["agrees"] and 60 <= c["waveform_peak_minus_amp_db"] < 61 for c in checks)
