"""Odd but valid SQLite values in Vallen databases -> FormatError naming file, table, row, field.

SQLite keeps whatever a writer put in a column (text in an INT column, 1.5 as a channel, inf);
before issue 13 these reached math.log10, int() and Int64 casts as raw ValueError, OverflowError
or TypeError, or were accepted and gave wrong numbers (NULL or inf hit times, a 1e-300 Hz sample
rate, inf samples from TR_mV = inf, two transients with one TRAI).
"""

from __future__ import annotations

import sqlite3
import zlib

import numpy as np
import pytest
import vallenae

import aekit
import aekit.io as aio
from aekit.errors import FormatError

_XML = """<?xml version="1.0" encoding="UTF-8"?>
<Vallen_XML><AcquisitionSetup>
 <TR Enabled="True" Clock="1E-6"/><AE TrueEnergy="True" Clock="1E-7"/>
 <AEChannels>
  <AEChannel Channel="2"><AE Enabled="True" DDT="400" PDT="0" Thr="{thr}" CalcGain="40"
   RAT="5"/><TR PreTrigger="{pre}" PostDuration="50"/></AEChannel>
 </AEChannels></AcquisitionSetup></Vallen_XML>"""


def _pridb(path, thr="34", pre="128"):
    db = vallenae.io.PriDatabase(str(path), mode="rwc")
    con = db.connection()
    con.execute('INSERT INTO ae_params (ID, SetupID, Chan, "ADC_µV", ADC_TE, ADC_SS) '
                "VALUES (1, 1, 2, 0.5, 1e-4, 1e-3)")
    con.execute("INSERT INTO acq_setup (ID, Data) VALUES (1, ?)",
                (zlib.compress(_XML.format(thr=thr, pre=pre).encode()),))
    con.commit()
    for k in range(3):
        db.write_hit(vallenae.io.HitRecord(
            time=0.5 + 0.25 * k, channel=2, param_id=1, amplitude=1e-3 * (k + 1),
            duration=1e-3, energy=1e3, rms=2e-6, threshold=50e-6, rise_time=1e-5,
            signal_strength=4e3, counts=10 + k, trai=k + 1))
    db.close()
    return path


def _tradb(path):
    db = vallenae.io.TraDatabase(str(path), mode="rwc")
    con = db.connection()
    con.execute('INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
                "VALUES (1, 1, 2, 0.5, 0.001)")
    con.commit()
    for k in range(2):
        x = np.array([0, 3, -3, 2, -1, 0, 0, 1], dtype=np.int16) * 1e-6
        db.write(vallenae.io.TraRecord(time=1.0 + k, channel=2, param_id=1, pretrigger=2,
                                       threshold=1e-6, samplerate=1_000_000, samples=8,
                                       data=x, trai=k + 1))
    db.close()
    return path


def _set(path, sql, *args):
    con = sqlite3.connect(path)
    con.execute(sql, args)
    con.commit()
    con.close()


def test_valid_files_read(tmp_path):
    cat = aekit.read(_pridb(tmp_path / "a.pridb"))
    assert cat["counts"].tolist() == [10, 11, 12]
    st = aekit.read(_tradb(tmp_path / "a.tradb"))
    assert [tr.stats.trai for tr in st] == [1, 2]


PRIDB_CASES = [
    # (table, field, value, where)
    ("ae_data", "Thr", 0, "SetID=2"),
    ("ae_data", "Thr", -5, "SetID=2"),
    ("ae_data", "Thr", "x", "SetID=2"),
    ("ae_params", "ADC_µV", 0.0, "ID=1"),
    ("ae_params", "ADC_µV", -0.5, "ID=1"),
    ("ae_params", "ADC_µV", "text", "ID=1"),
    ("ae_data", "Chan", 1.5, "SetID=2"),
    ("ae_data", "Chan", "two", "SetID=2"),
    ("ae_data", "Counts", 2.5, "SetID=3"),
    ("ae_data", "Counts", "many", "SetID=3"),
    ("ae_data", "TRAI", 1.5, "SetID=1"),
    ("ae_data", "TRAI", 2.0**70, "SetID=1"),
    ("ae_data", "Time", None, "SetID=2"),
    ("ae_data", "Time", float("inf"), "SetID=2"),
    ("ae_data", "Amp", float("-inf"), "SetID=2"),
    ("ae_data", "Amp", "loud", "SetID=2"),
]


@pytest.mark.parametrize("table, field, value, where", PRIDB_CASES)
def test_pridb_odd_values(tmp_path, table, field, value, where):
    p = _pridb(tmp_path / "h.pridb")
    _set(p, f'UPDATE {table} SET "{field}" = ? WHERE {where}', value)
    with pytest.raises(FormatError) as exc:
        aio.read_pridb(p)
    msg = str(exc.value)
    assert str(p) in msg and f"table {table}" in msg and f"field {field}" in msg, msg
    assert f"row {where.split('=')[0]}=" in msg, msg


def test_pridb_duplicate_trai(tmp_path):
    p = _pridb(tmp_path / "h.pridb")
    _set(p, "UPDATE ae_data SET TRAI = 1 WHERE TRAI = 2")
    with pytest.raises(FormatError, match="table ae_data, field TRAI: 1 appears in 2 rows"):
        aio.read_pridb(p)


def test_pridb_missing_param_row(tmp_path):
    p = _pridb(tmp_path / "h.pridb")
    _set(p, "UPDATE ae_data SET ParamID = 9 WHERE SetID = 2")
    with pytest.raises(FormatError, match="field ParamID: 9 is not an ID of table ae_params"):
        aio.read_pridb(p)


def test_pridb_timebase(tmp_path):
    p = _pridb(tmp_path / "h.pridb")
    _set(p, "UPDATE ae_globalinfo SET Value = '-1' WHERE Key = 'TimeBase'")
    with pytest.raises(FormatError, match="TimeBase"):
        aio.read_pridb(p)


@pytest.mark.parametrize("thr, pre", [("1e999", "128"), ("5000", "128"), ("34", "inf"),
                                      ("34", "lots")])
def test_setup_xml_odd_values(tmp_path, thr, pre):
    p = _pridb(tmp_path / "h.pridb", thr=thr, pre=pre)
    if thr == "5000":
        with pytest.raises(FormatError, match="field Thr"):
            aio.read_vallen_settings(p)
    else:  # not a number: the setting is absent, not a crash
        ch = aio.read_vallen_settings(p)["channels"]["2"]
        assert ("threshold_db" in ch) == (thr == "34") and ("pretrigger" in ch) == (pre == "128")


TRADB_CASES = [
    ("tr_data", "SampleRate", 1e-300, "SetID=1"),
    ("tr_data", "SampleRate", 2**63 - 1, "SetID=1"),
    ("tr_data", "SampleRate", 0, "SetID=1"),
    ("tr_params", "TR_mV", float("inf"), "ID=1"),
    ("tr_params", "TR_mV", "x", "ID=1"),
    ("tr_data", "Time", None, "SetID=2"),
    ("tr_data", "Time", float("inf"), "SetID=2"),
    ("tr_data", "Chan", 2.5, "SetID=1"),
    ("tr_data", "TRAI", "one", "SetID=1"),
    ("tr_data", "Samples", 1e12, "SetID=1"),
    ("tr_data", "Pretrigger", 100, "SetID=1"),
    ("tr_data", "DataFormat", 7, "SetID=1"),
]


@pytest.mark.parametrize("table, field, value, where", TRADB_CASES)
def test_tradb_odd_values(tmp_path, table, field, value, where):
    p = _tradb(tmp_path / "t.tradb")
    _set(p, f'UPDATE {table} SET "{field}" = ? WHERE {where}', value)
    with pytest.raises(FormatError) as exc:
        aio.read_tradb(p)
    msg = str(exc.value)
    assert str(p) in msg and f"table {table}" in msg, msg
    assert f"field {field}" in msg or (field == "Samples" and "field Data" in msg), msg


def test_tradb_duplicate_trai(tmp_path):
    p = _tradb(tmp_path / "t.tradb")
    _set(p, "UPDATE tr_data SET TRAI = 1")
    with pytest.raises(FormatError, match="table tr_data, field TRAI: 1 appears in 2 rows"):
        aio.read_tradb(p)


def test_trfdb_non_integer_ctp(tmp_path, shared_data):
    import shutil

    p = tmp_path / "f.trfdb"
    shutil.copyfile(shared_data / "vallen-steel-plate" / "sample.trfdb", p)
    assert aio.read_trfdb(p)["counts_to_peak"].notna().all()
    _set(p, "UPDATE trf_data SET CTP = 2.5 WHERE TRAI = 1")
    with pytest.raises(FormatError, match=r"table trf_data, row TRAI=1, field CTP: 2\.5"):
        aio.read_trfdb(p)


def test_a_view_that_never_ends_is_stopped(tmp_path):
    # the views vallenae reads are SQL stored in the file: a recursive CTE runs without end
    p = _pridb(tmp_path / "v.pridb")
    con = sqlite3.connect(p)
    sql = con.execute("SELECT sql FROM sqlite_master WHERE name = 'view_ae_data'").fetchone()[0]
    head, rest = sql.split("SELECT", 1)
    i = rest.upper().index("FROM AE_DATA D")
    con.execute("DROP VIEW view_ae_data")
    con.execute(head + "WITH RECURSIVE r(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM r) SELECT"
                + rest[:i] + "FROM r, " + rest[i + 5:])
    con.commit()
    con.close()
    with pytest.raises(FormatError, match="interrupted"):
        aio.read_pridb(p)
