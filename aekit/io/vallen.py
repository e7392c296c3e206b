"""Vallen AMSY-6 / WaveLine databases (``.pridb``, ``.tradb``, ``.trfdb``) via ``vallenae``.

* ``.pridb`` (primary database): hits with the hardware's features -> :class:`~aekit.Catalogue`
  (``source="lab-hardware"``), acquisition setup XML -> ``attrs["settings"]``.
* ``.tradb`` (transient database): one :class:`~aekit.core.Trace` per transient in a
  :class:`~aekit.core.Stream`, in volts at the preamp input, linked to its hit by ``trai``.
* ``.trfdb`` (transient features from VisualTR): a DataFrame indexed by ``trai`` in SI units.

Units (converted here and nowhere else): time s, amplitude V and dB(AE) re 1 uV at the preamp
input, rise time and duration s, energy in Vallen's energy unit eu (1 eu = 1e-14 V^2 s, EN 1330-9),
signal strength V s (the file stores nVs), counts, and ``rms`` in V, which in a Vallen hit is the
RMS of the **noise before the hit** (the background level), not the RMS over the hit.
Vallen amplitudes and waveforms are already referred to the preamp input: the traces' ``gain_db``
(the gain still contained in the samples) is therefore 0, and the preamp gain of the setup
(``CalcGain``) is kept as ``stats.preamp_gain_db`` for information.
"""

from __future__ import annotations

import math
import os
import sqlite3
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue, make_catalogue
from aekit.core import Stream
from aekit.errors import FormatError, ParameterError
from aekit.io._common import UV, check_file, make_trace, reading, sqlite_tables
from aekit.io.limits import DEFLATE_MAX_RATIO, check_decoded_size, max_decoded_bytes

__all__ = ["read_pridb", "read_tradb", "read_trfdb", "read_vallen", "read_vallen_settings",
           "last_record_time", "VallenRecording", "VALLEN_TABLES"]

#: Table that identifies each Vallen database kind (the ``<prefix>_data`` table).
VALLEN_TABLES = {"pridb": "ae_data", "tradb": "tr_data", "trfdb": "trf_data"}


@dataclass
class VallenRecording:
    """Everything of one Vallen acquisition: hits, transients, frequency features, setup.

    Attributes
    ----------
    hits : Catalogue
        Hardware hits (from the pridb), with the trfdb features merged in where given.
    waveforms : Stream or None
        Transients (from the tradb), one trace per TRAI.
    features : DataFrame or None
        trfdb features per TRAI (SI units).
    settings : dict
        Decoded acquisition setup (also in ``hits.attrs["settings"]``).
    """

    hits: Catalogue
    waveforms: Stream | None = None
    features: pd.DataFrame | None = None
    settings: dict[str, Any] = field(default_factory=dict)


# -- opening ---------------------------------------------------------------------------------
def _open(path: Path, kind: str):
    """Open a Vallen database with vallenae, read-only, whatever the file is called.

    vallenae checks the extension; aekit dispatches by content, so a correctly built file with
    another name is opened through the same classes without that check.
    """
    import vallenae.io as vio
    from vallenae.io._database import Database

    tables = sqlite_tables(path)
    if tables is None:
        raise FormatError(path, f"not a Vallen {kind} (no SQLite header)")
    need = VALLEN_TABLES[kind]
    if need not in tables:
        found = next((k for k, t in VALLEN_TABLES.items() if t in tables), None)
        hint = f"; it looks like a Vallen {found}" if found else ""
        raise FormatError(path, f"not a Vallen {kind}: SQLite file without table {need!r}{hint}")
    cls = {"pridb": vio.PriDatabase, "tradb": vio.TraDatabase, "trfdb": vio.TrfDatabase}[kind]
    prefix = {"pridb": "ae", "tradb": "tr", "trfdb": "trf"}[kind]
    with reading(path, f"Vallen {kind}"):
        if path.suffix.lower() == f".{kind}":
            db = cls(str(path), mode="ro")
        else:
            db = cls.__new__(cls)
            Database.__init__(db, str(path), mode="ro", table_prefix=prefix,
                              required_file_ext=None)
            if kind in ("pridb", "tradb"):
                db._timebase = db.globalinfo()["TimeBase"]
            if kind == "tradb":
                db._data_format = 0
    _limit_sql_work(path, db.connection())
    try:
        _validate(path, db)
    except BaseException:
        db.close()
        raise
    return db


#: SQLite virtual-machine instructions a read may spend: a fixed allowance plus this many per
#: byte of the file. The views that vallenae reads (``view_ae_data``, ...) are SQL stored in the
#: file: a crafted view (a recursive CTE) would otherwise run without end.
SQL_STEPS_BASE = 20_000_000
SQL_STEPS_PER_BYTE = 200


def _limit_sql_work(path: Path, con: sqlite3.Connection) -> None:
    budget = SQL_STEPS_BASE + SQL_STEPS_PER_BYTE * path.stat().st_size
    every = 100_000
    spent = [0]

    def tick() -> int:
        spent[0] += every
        return 1 if spent[0] > budget else 0  # non-zero aborts the statement

    con.set_progress_handler(tick, every)


# -- validation of the raw tables ------------------------------------------------------------
# SQL conditions a field must meet (``{f}`` is the quoted field); a NULL passes unless the rule
# says "required". SQLite keeps whatever type a value was written with (text in an INT column,
# 1.5 as a key, inf), and vallenae passes it on: to math.log10, to int(), to Int64 casts.
_NUM = "typeof({f}) IN ('integer', 'real') AND abs({f}) <= 1.7976931348623157e308"
_INT = ("(typeof({f}) = 'integer' OR (typeof({f}) = 'real' AND {f} = round({f}))) "
        "AND abs({f}) < 4611686018427387904")
_RULES = {
    "number": (_NUM, "is not a finite number"),
    "positive": (f"({_NUM}) AND {{f}} > 0", "is not a positive finite number"),
    "integer": (_INT, "is not an integer (below 2**62)"),
    "count": (f"({_INT}) AND {{f}} >= 0", "is not a non-negative integer (below 2**62)"),
}
# parameter rows that some record uses (a file may hold a zero row for an unused channel 0)
_USED_AE = ("ID IN (SELECT ParamID FROM ae_data WHERE Thr IS NOT NULL OR Amp IS NOT NULL OR "
            "RMS IS NOT NULL OR Eny IS NOT NULL)")
_USED_TR = "ID IN (SELECT ParamID FROM tr_data)"
#: table -> key field, [(field, rule, required, SQL restriction of the rows or "")]
_TABLE_RULES: dict[str, tuple[str, list[tuple[str, str, bool, str]]]] = {
    "ae_params": ("ID", [("ID", "integer", True, ""),
                         ("ADC_µV", "positive", True, _USED_AE),
                         ("ADC_TE", "positive", False, _USED_AE),
                         ("ADC_SS", "positive", False, _USED_AE)]),
    "ae_data": ("SetID", [
        ("SetType", "integer", True, ""), ("Time", "integer", True, ""),
        ("Chan", "count", True, "SetType = 2"), ("Chan", "count", False, ""),
        ("ParamID", "integer", True, "SetType = 2"), ("Thr", "positive", False, ""),
        ("Amp", "number", False, ""), ("RiseT", "number", False, ""),
        ("Dur", "number", False, ""), ("Eny", "number", False, ""), ("SS", "number", False, ""),
        ("RMS", "number", False, ""), ("Counts", "count", False, ""),
        ("TRAI", "count", False, "")]),
    "tr_params": ("ID", [("ID", "integer", True, ""),
                         ("ADC_µV", "positive", False, _USED_TR),
                         ("TR_mV", "positive", True, _USED_TR)]),
    "tr_data": ("SetID", [
        ("Time", "integer", True, ""), ("TRAI", "count", True, ""), ("Chan", "count", True, ""),
        ("ParamID", "integer", True, ""), ("Pretrigger", "count", False, ""),
        ("Thr", "number", False, ""), ("SampleRate", "count", True, ""),
        ("Samples", "count", True, ""), ("DataFormat", "count", True, "")]),
    "trf_data": ("TRAI", [("TRAI", "count", True, ""), ("CTP", "count", False, "")]),
}
#: Largest setup XML accepted (bytes, decompressed): a real AMSY-6 setup is a few hundred kB.
MAX_SETUP_XML_BYTES = 64 << 20
#: Highest sample rate accepted in a tradb (Hz): 1 GHz is far above any AE transient recorder.
MAX_SAMPLE_RATE = 1e9


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _shown(value: Any) -> str:
    if isinstance(value, bytes):
        return f"a {len(value)}-byte blob"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_tables(path: Path, con: sqlite3.Connection, tables: set[str]) -> None:
    """FormatError naming file, table, row and field for the first value that breaks a rule of
    :data:`_TABLE_RULES` (plus: unique TRAI per hit and per transient, ParamIDs that exist, a
    plausible TimeBase, sample rates and counts that fit the blob and the limits)."""
    for table, (key, rules) in _TABLE_RULES.items():
        if table not in tables:
            continue
        cols = {r[1] for r in con.execute(f"PRAGMA table_info({_q(table)})")}
        for field_, rule, required, where in rules:
            if field_ not in cols:
                if required and not where:
                    raise FormatError(path, f"table {table}: no field {field_}")
                continue
            f = _q(field_)
            cond, says = _RULES[rule]
            ok = cond.format(f=f)
            if not required:
                ok = f"{f} IS NULL OR ({ok})"
            restrict = f"({where}) AND " if where else ""
            row = con.execute(f"SELECT {_q(key)}, {f} FROM {_q(table)} "
                              f"WHERE {restrict}NOT ({ok}) LIMIT 1").fetchone()
            if row is not None:
                what = "missing (NULL)" if row[1] is None else f"{_shown(row[1])} {says}"
                raise FormatError(path, f"table {table}, row {key}={_shown(row[0])}, field "
                                        f"{field_}: {what}")
    dup_sql = {"ae_data": "SELECT TRAI, COUNT(*) FROM ae_data WHERE SetType = 2 AND TRAI > 0 "
                          "GROUP BY TRAI HAVING COUNT(*) > 1 LIMIT 1",
               "tr_data": "SELECT TRAI, COUNT(*) FROM tr_data GROUP BY TRAI "
                          "HAVING COUNT(*) > 1 LIMIT 1"}
    for table, sql in dup_sql.items():
        if table in tables:
            row = con.execute(sql).fetchone()
            if row is not None:
                raise FormatError(path, f"table {table}, field TRAI: {row[0]} appears in "
                                        f"{row[1]} rows (a TRAI names one transient)")
    for data, params in (("ae_data", "ae_params"), ("tr_data", "tr_params")):
        if data in tables and params in tables:
            row = con.execute(f"SELECT d.SetID, d.ParamID FROM {data} d LEFT JOIN {params} p "
                              f"ON p.ID = d.ParamID WHERE d.ParamID IS NOT NULL AND p.ID IS NULL "
                              + ("AND d.SetType = 2 " if data == "ae_data" else "")
                              + "LIMIT 1").fetchone()
            if row is not None:
                raise FormatError(path, f"table {data}, row SetID={row[0]}, field ParamID: "
                                        f"{row[1]} is not an ID of table {params}")
    if "tr_data" in tables:
        row = con.execute("SELECT SetID, SampleRate FROM tr_data WHERE SampleRate < 1 OR "
                          "SampleRate > ? LIMIT 1", (MAX_SAMPLE_RATE,)).fetchone()
        if row is not None:
            raise FormatError(path, f"table tr_data, row SetID={row[0]}, field SampleRate: "
                                    f"{row[1]} Hz is outside 1 Hz .. {MAX_SAMPLE_RATE:g} Hz")
        row = con.execute("SELECT SetID, Pretrigger, Samples FROM tr_data WHERE Pretrigger > "
                          "Samples LIMIT 1").fetchone()
        if row is not None:
            raise FormatError(path, f"table tr_data, row SetID={row[0]}, field Pretrigger: "
                                    f"{row[1]} samples, more than the {row[2]} of the transient")
        row = con.execute("SELECT SetID, DataFormat FROM tr_data WHERE DataFormat NOT IN (0, 2) "
                          "LIMIT 1").fetchone()
        if row is not None:
            raise FormatError(path, f"table tr_data, row SetID={row[0]}, field DataFormat: "
                                    f"{_shown(row[1])} is not 0 (raw) or 2 (FLAC)")
        row = con.execute("SELECT SetID, Samples, length(Data) FROM tr_data WHERE DataFormat = 0 "
                          "AND length(Data) != 2 * Samples LIMIT 1").fetchone()
        if row is not None:
            raise FormatError(path, f"table tr_data, row SetID={row[0]}, field Data: "
                                    f"{row[2]} bytes, field Samples says {row[1]} int16 samples")
        for set_id, samples, head in con.execute(
                "SELECT SetID, Samples, substr(Data, 1, 26) FROM tr_data WHERE DataFormat = 2"):
            if not (isinstance(head, bytes) and len(head) == 26 and head[:4] == b"fLaC"):
                raise FormatError(path, f"table tr_data, row SetID={set_id}, field Data: not a "
                                        "FLAC stream (DataFormat 2)")
            total = int.from_bytes(head[21:26], "big") & ((1 << 36) - 1)
            channels = ((head[20] >> 1) & 0x7) + 1
            if total != samples or channels != 1:
                raise FormatError(path, f"table tr_data, row SetID={set_id}, field Data: the "
                                        f"FLAC stream holds {total} samples in {channels} "
                                        f"channel(s), field Samples says {samples} in 1")
        (total,) = con.execute("SELECT TOTAL(Samples) FROM tr_data").fetchone()
        check_decoded_size(path, 12.0 * total, f"table tr_data ({total:.0f} samples)")


def _check_timebase(path: Path, db) -> None:
    tb = db.globalinfo().get("TimeBase")
    if isinstance(tb, bool) or not isinstance(tb, (int, float)) or not 0 < tb <= 1e15 \
            or not math.isfinite(tb):
        raise FormatError(path, f"table {db._table_prefix}_globalinfo, row Key='TimeBase', field "
                                f"Value: {_shown(tb)} is not a positive clock rate in Hz")


def _validate(path: Path, db) -> None:
    """Run the checks of :func:`_check_tables` on an open vallenae database."""
    con = db.connection()
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    with reading(path, "Vallen database", errors=(sqlite3.Error,)):
        _check_tables(path, con, tables)
        if db._table_prefix in ("ae", "tr"):
            _check_timebase(path, db)


# -- settings --------------------------------------------------------------------------------
def _num(value: str | None) -> float | None:
    if value is None:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) and abs(x) < 1e15 else None  # "inf", "1e999": not a setting


def _bool(value: str | None) -> bool | None:
    return None if value is None else value.strip().lower() == "true"


def _decode_setup_xml(path: Path) -> str | None:
    con = sqlite3.connect(f"file:{path.resolve().as_posix()}?mode=ro", uri=True)
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
        if "acq_setup" not in tables:
            return None
        con.text_factory = bytes
        row = con.execute("SELECT Data FROM acq_setup ORDER BY ID DESC LIMIT 1").fetchone()
    finally:
        con.close()
    if row is None or row[0] is None:
        return None
    blob = row[0]
    if isinstance(blob, str):
        blob = blob.encode("utf-8")
    if not isinstance(blob, bytes):
        raise FormatError(path, f"table acq_setup, field Data: a {type(blob).__name__}, not the "
                                "zlib-compressed setup XML")
    text = _inflate(path, blob, "table acq_setup, field Data (setup XML)")
    return text.decode("utf-8-sig", errors="strict")


def _inflate(path: Path, blob: bytes, what: str) -> bytes:
    """zlib-decompress ``blob`` without ever holding more than the limit (or deflate's ratio).

    Returns ``blob`` itself when it is not a zlib stream (some writers store the XML plain).
    """
    plausible = min(DEFLATE_MAX_RATIO * len(blob) + 1024, MAX_SETUP_XML_BYTES)
    bound = min(max_decoded_bytes(), plausible)
    d = zlib.decompressobj()
    parts, total, data = [], 0, blob
    try:
        while data and not d.eof:  # in chunks: never more than the bound in memory
            chunk = d.decompress(data, 1 << 22)
            data = d.unconsumed_tail
            total += len(chunk)
            if total > bound:
                check_decoded_size(path, total, what, plausible=plausible)
            parts.append(chunk)
    except zlib.error:
        if not parts:
            return blob
        raise FormatError(path, f"{what}: corrupted zlib stream") from None
    if not d.eof:
        raise FormatError(path, f"{what}: truncated zlib stream")
    return b"".join(parts)


def read_vallen_settings(path: str | os.PathLike) -> dict[str, Any]:
    """Decode the acquisition setup of a pridb (table ``acq_setup``, zlib-compressed XML).

    Returns
    -------
    dict
        ``vendor``, ``software``, ``transient_sampling_rate`` (Hz, TR clock),
        ``feature_sampling_rate`` (Hz, AE clock), ``continuous_mode``, ``true_energy`` and
        ``channels``: channel id (str) -> ``threshold_db`` (dB(AE), the set value),
        ``threshold`` (V at the preamp input, 1 uV * 10**(dB/20); :func:`read_pridb` replaces it
        by the quantized value the hardware applied), ``ddt`` (s), ``rat`` (as stored; the file
        gives no unit), ``pdt`` (s; 0 = Vallen's peak is the maximum of the whole hit),
        ``gain_db`` (``CalcGain``), ``sampling_rate`` (Hz), ``pretrigger`` (samples),
        ``post_duration`` (samples), ``enabled``. Empty ``channels`` if the file has no setup.
    """
    p = check_file(path, "Vallen pridb")
    with reading(p, "Vallen acquisition setup"):
        xml = _decode_setup_xml(p)
        out: dict[str, Any] = {"vendor": "Vallen", "channels": {}}
        if xml is None:
            return out
        root = ET.fromstring(xml)
    app = root.find("./DocumentProperties/SaveInfo/ApplicationInfo")
    if app is not None:
        out["software"] = " ".join(t for t in (app.findtext("Title"), app.findtext("Version")) if t)
    acq = root.find("AcquisitionSetup")
    if acq is None:
        return out
    tr = acq.find("TR")
    ae = acq.find("AE")
    tr_clock = _num(tr.get("Clock")) if tr is not None else None
    ae_clock = _num(ae.get("Clock")) if ae is not None else None
    fs_tr = 1.0 / tr_clock if tr_clock else None
    out["transient_sampling_rate"] = fs_tr
    out["feature_sampling_rate"] = 1.0 / ae_clock if ae_clock else None
    out["true_energy"] = _bool(ae.get("TrueEnergy")) if ae is not None else None
    app_el = acq.find("Application")
    out["continuous_mode"] = _bool(app_el.get("ContinuousMode")) if app_el is not None else None
    for ch in acq.findall("./AEChannels/AEChannel"):
        cid = ch.get("Channel")
        a = ch.find("AE")
        t = ch.find("TR")
        get = (lambda el, k: el.get(k) if el is not None else None)
        thr_db = _num(get(a, "Thr"))
        if thr_db is not None and not -200 <= thr_db <= 300:
            raise FormatError(p, f"setup XML, channel {cid}, field Thr: {thr_db:g} dB(AE) is "
                                 "not a threshold")
        pre, post, maxdur = (_num(get(t, "PreTrigger")), _num(get(t, "PostDuration")),
                             _num(get(a, "MaxDur")))
        ddt, pdt = _num(get(a, "DDT")), _num(get(a, "PDT"))
        s = {
            "enabled": _bool(get(a, "Enabled")),
            "threshold_db": thr_db,
            "threshold": UV * 10 ** (thr_db / 20) if thr_db is not None else None,
            "ddt": ddt * 1e-6 if ddt is not None else None,
            "rat": _num(get(a, "RAT")),
            "pdt": pdt * 1e-6 if pdt is not None else None,
            "preamp_gain_db": _num(get(a, "CalcGain") or get(a, "PreampGain")),
            "sampling_rate": fs_tr,
            "pretrigger": int(pre) if pre is not None else None,
            "post_duration": int(post) if post is not None else None,
            "max_duration": maxdur * 1e-3 if maxdur is not None else None,
        }
        out["channels"][str(cid)] = {k: v for k, v in s.items() if v is not None}
    out["setup_xml"] = xml
    return out


# -- pridb -----------------------------------------------------------------------------------
def _hits_catalogue(path: Path, hits: pd.DataFrame, settings: dict[str, Any]) -> Catalogue:
    amp = hits["amplitude"].to_numpy(dtype=np.float64)
    with np.errstate(divide="ignore"):
        amp_db = 20.0 * np.log10(amp / UV)
    data = {
        "time": hits["time"].to_numpy(dtype=np.float64),
        "channel": hits["channel"].astype("Int64").astype(str).reset_index(drop=True),
        "amplitude": amp,
        "amplitude_db": amp_db,
        "rise_time": hits["rise_time"].to_numpy(dtype=np.float64, na_value=np.nan),
        "duration": hits["duration"].to_numpy(dtype=np.float64, na_value=np.nan),
        "counts": hits["counts"].astype("Int64").reset_index(drop=True),
        "energy": hits["energy"].to_numpy(dtype=np.float64, na_value=np.nan),
        "signal_strength": hits["signal_strength"].to_numpy(dtype=np.float64, na_value=np.nan)
        * 1e-9,
        "rms": hits["rms"].to_numpy(dtype=np.float64, na_value=np.nan),
        "magnitude": amp_db / 20.0,
        "trai": hits["trai"].astype("Int64").reset_index(drop=True),
        "threshold": hits["threshold"].to_numpy(dtype=np.float64, na_value=np.nan),
        "set_id": hits.index.to_numpy(dtype=np.int64),
    }
    units = {"amplitude": "V", "energy": "eu", "signal_strength": "V s", "rms": "V",
             "threshold": "V"}
    cat = make_catalogue(data, source="lab-hardware", units=units, settings=settings,
                         files=[os.fspath(path)])
    cat.attrs["notes"] = {
        "amplitude_db": "dB(AE) re 1 uV at the preamp input",
        "energy": "Vallen energy unit: 1 eu = 1e-14 V^2 s (EN 1330-9)",
        "rms": "RMS of the noise before the hit (Vallen hardware), not the RMS over the hit",
        "trai": "transient recorder index: the key of the hit's waveform in the tradb",
        "threshold": "threshold the hardware applied to this hit (V at the preamp input)",
    }
    return cat


def _with_columns(df: pd.DataFrame, cols: tuple[str, ...]) -> pd.DataFrame:
    """``df`` with any missing column of ``cols`` added as NaN (vallenae's empty frames have none)."""
    missing = [c for c in cols if c not in df.columns]
    if missing:
        df = df.copy()
        for c in missing:
            df[c] = pd.Series(np.nan, index=df.index, dtype="float64")
    return df


def read_pridb(path: str | os.PathLike) -> Catalogue:
    """Read the hits of a Vallen pridb as a :class:`~aekit.Catalogue`.

    Parameters
    ----------
    path : path-like
        The ``.pridb`` file (recognised by content; the name does not matter).

    Returns
    -------
    Catalogue
        One row per hit, ``source="lab-hardware"``; standard columns in SI units (see the module
        docstring) plus ``trai``, ``threshold`` (V) and ``set_id``. ``attrs["settings"]`` holds
        the decoded setup (:func:`read_vallen_settings`) with each channel's ``threshold`` set to
        the quantized value the hardware applied (from its hit/status records).

    Raises
    ------
    FormatError
        Missing, empty, truncated or corrupted file, or an SQLite file that is not a pridb.

    Examples
    --------
    >>> import tempfile, pathlib, vallenae
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "empty.pridb"
    >>> vallenae.io.PriDatabase(str(p), mode="rwc").close()
    >>> cat = read_pridb(p)
    >>> len(cat), cat.source
    (0, 'lab-hardware')
    """
    p = check_file(path, "Vallen pridb")
    db = _open(p, "pridb")
    try:
        with reading(p, "Vallen pridb"):
            hits = db.read_hits(show_progress=False)
            status = db.read_status(show_progress=False)
    finally:
        db.close()
    hit_cols = ("time", "channel", "amplitude", "rise_time", "duration", "counts", "energy",
                "signal_strength", "rms", "trai", "threshold")
    hits, status = _with_columns(hits, hit_cols), _with_columns(status, ("channel", "threshold"))
    settings = read_vallen_settings(p)
    # the threshold the hardware actually applied (ADC-quantized), per channel
    applied = pd.concat([hits[["channel", "threshold"]], status[["channel", "threshold"]]])
    applied = applied.dropna()
    for ch, thr in applied.groupby("channel")["threshold"].first().items():
        s = settings["channels"].setdefault(str(int(ch)), {})
        s["threshold"] = float(thr)
        s.setdefault("threshold_db", 20 * math.log10(float(thr) / UV))
    return _hits_catalogue(p, hits, settings)


def last_record_time(path: str | os.PathLike) -> float | None:
    """Time (s) of the last record of any kind (hit, status, parametric, marker) in a pridb."""
    p = check_file(path, "Vallen pridb")
    db = _open(p, "pridb")
    try:
        with reading(p, "Vallen pridb"):
            (t,) = db.connection().execute("SELECT MAX(Time) FROM ae_data").fetchone()
            base = db.globalinfo()["TimeBase"]
    finally:
        db.close()
    return None if t is None else float(t) / float(base)


# -- tradb -----------------------------------------------------------------------------------
def _gain_by_channel(settings: dict[str, Any] | None) -> dict[str, float]:
    if not settings:
        return {}
    return {ch: s["preamp_gain_db"] for ch, s in settings.get("channels", {}).items()
            if "preamp_gain_db" in s}


def read_tradb(path: str | os.PathLike, *, trai: int | list[int] | None = None,
               channel: int | str | list | None = None,
               settings: dict[str, Any] | None = None) -> Stream:
    """Read the transients of a Vallen tradb as a :class:`~aekit.core.Stream`.

    Parameters
    ----------
    path : path-like
        The ``.tradb`` file.
    trai : int or list of int, optional
        Read only these transient recorder indices.
    channel : int, str or list, optional
        Read only these channels.
    settings : dict, optional
        Setup from :func:`read_vallen_settings` of the matching pridb, to fill
        ``stats.preamp_gain_db`` (information only: the volts are at the preamp input already,
        so ``stats.gain_db`` is 0).

    Returns
    -------
    Stream
        One trace per transient, ordered by TRAI: float64 volts at the preamp input
        (``units="V"``, ``reference="preamp input"``), ``channel`` as str, ``pretrigger``
        (samples), free fields ``trai``, ``threshold`` (V) and ``trigger_time`` (s, the hit time:
        the time of sample ``pretrigger``). The sample counter runs on the transient clock from
        the start of the test.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, vallenae
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "one.tradb"
    >>> db = vallenae.io.TraDatabase(str(p), mode="rwc")
    >>> con = db.connection()
    >>> _ = con.execute("INSERT INTO tr_params VALUES (1, 1, 1, 1.0, 0.001)")
    >>> con.commit()
    >>> x = np.array([0, 1, -2, 3], dtype=np.float32) * 1e-6
    >>> _ = db.write(vallenae.io.TraRecord(time=1.0, channel=1, param_id=1, pretrigger=1,
    ...     threshold=1e-6, samplerate=1_000_000, samples=4, data=x, trai=7))
    >>> db.close()
    >>> st = read_tradb(p)
    >>> tr = st[0]
    >>> tr.stats.trai, tr.stats.channel, tr.stats.starttime, tr.data.tolist()
    (7, '1', 0.999999, [0.0, 1e-06, -2e-06, 3e-06])
    """
    p = check_file(path, "Vallen tradb")
    db = _open(p, "tradb")
    gains = _gain_by_channel(settings)
    if channel is not None:
        chans = channel if isinstance(channel, (list, tuple)) else [channel]
        try:
            channel = [int(c) for c in chans]
        except (TypeError, ValueError):
            raise ParameterError("channel", channel, "channels are integers (or their "
                                 "digits as text)") from None
    traces = []
    try:
        with reading(p, "Vallen tradb"):
            for rec in db.iread(trai=trai, channel=channel):
                if rec.samplerate is None or rec.samples is None or rec.data is None:
                    raise FormatError(p, f"transient TRAI {rec.trai} lacks sample rate or data")
                if len(rec.data) != rec.samples:
                    raise FormatError(p, f"transient TRAI {rec.trai}: {len(rec.data)} samples "
                                         f"decoded, header says {rec.samples}")
                ch = str(int(rec.channel))
                traces.append(make_trace(
                    rec.data, sampling_rate=rec.samplerate, trigger_time=rec.time,
                    pretrigger=int(rec.pretrigger or 0), channel=ch, units="V", source_file=p,
                    time_base=db._timebase, extra={"preamp_gain_db": gains.get(ch),
                           "trai": None if rec.trai is None else int(rec.trai),
                           "threshold": None if rec.threshold is None else float(rec.threshold),
                           "trigger_time": float(rec.time), "reference": "preamp input"}))
    finally:
        db.close()
    return Stream(traces)


# -- trfdb -----------------------------------------------------------------------------------
#: trfdb field -> (aekit column, factor to SI)
TRF_FIELDS = {
    "FFT_CoG": ("frequency_centroid", 1e3),
    "FFT_FoM": ("frequency_peak", 1e3),
    "PA": ("amplitude", 1e-3),
    "RT": ("rise_time", 1e-6),
    "Dur": ("duration", 1e-6),
    "CTP": ("counts_to_peak", 1),
    "FI": ("frequency_initiation", 1e3),
    "FR": ("frequency_reverberation", 1e3),
}


def read_trfdb(path: str | os.PathLike) -> pd.DataFrame:
    """Read a Vallen trfdb (VisualTR features per transient) in SI units.

    Known fields are renamed and scaled (kHz -> Hz, mV -> V, us -> s): ``FFT_CoG`` ->
    ``frequency_centroid``, ``FFT_FoM`` -> ``frequency_peak``, ``PA`` -> ``amplitude``, ``RT``
    -> ``rise_time``, ``Dur`` -> ``duration``, ``CTP`` -> ``counts_to_peak``, ``FI`` ->
    ``frequency_initiation``, ``FR`` -> ``frequency_reverberation``; others are kept as stored.

    Returns
    -------
    DataFrame
        Indexed by ``trai``.
    """
    p = check_file(path, "Vallen trfdb")
    db = _open(p, "trfdb")
    try:
        with reading(p, "Vallen trfdb"):
            df = db.read(show_progress=False)
    finally:
        db.close()
    out = pd.DataFrame(index=df.index.astype("int64"))
    out.index.name = "trai"
    for col in df.columns:
        name, factor = TRF_FIELDS.get(col, (col, 1))
        vals = pd.to_numeric(df[col], errors="coerce")
        out[name] = (vals * factor).astype("Int64") if name == "counts_to_peak" else vals * factor
    return out


# -- together --------------------------------------------------------------------------------
def read_vallen(pridb: str | os.PathLike | None = None, tradb: str | os.PathLike | None = None,
                trfdb: str | os.PathLike | None = None) -> VallenRecording:
    """Read the databases of one Vallen acquisition together.

    Parameters
    ----------
    pridb, tradb, trfdb : path-like, optional
        The files. If only ``pridb`` is given, a ``.tradb`` and ``.trfdb`` of the same stem next
        to it are used when present.

    Returns
    -------
    VallenRecording
        Hits (with the trfdb columns ``frequency_centroid``, ``frequency_peak`` and
        ``counts_to_peak`` merged in by TRAI), waveforms (gain from the pridb setup), features
        and settings.
    """
    if pridb is None:
        raise FormatError(None, "read_vallen needs the pridb (hits and setup)")
    pri = Path(pridb)
    if tradb is None and pri.with_suffix(".tradb").is_file():
        tradb = pri.with_suffix(".tradb")
    if trfdb is None and pri.with_suffix(".trfdb").is_file():
        trfdb = pri.with_suffix(".trfdb")
    hits = read_pridb(pri)
    settings = hits.attrs["settings"]
    waves = read_tradb(tradb, settings=settings) if tradb is not None else None
    feats = read_trfdb(trfdb) if trfdb is not None else None
    if feats is not None and len(hits):
        attrs = hits.attrs
        key = hits["trai"]
        for col in ("frequency_centroid", "frequency_peak", "counts_to_peak"):
            if col in feats:
                hits[col] = key.map(feats[col]).astype(
                    "Int64" if col == "counts_to_peak" else "float64").to_numpy()
        hits = make_catalogue(hits, source="lab-hardware", units=attrs["units"],
                              settings=attrs["settings"],
                              files=attrs["files"] + [os.fspath(trfdb)])
        hits.attrs["notes"] = attrs.get("notes", {})
    if waves is not None:
        hits.attrs["files"] = hits.attrs["files"] + [os.fspath(tradb)]
    return VallenRecording(hits=hits, waveforms=waves, features=feats, settings=settings)
