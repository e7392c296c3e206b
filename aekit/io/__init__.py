"""Readers for lab recordings: :func:`read` dispatches by content, not by file name.

=====================  ===================================  ====================================
format name            recognised by                        ``read`` returns
=====================  ===================================  ====================================
``vallen-pridb``       SQLite header + table ``ae_data``    hits, :class:`~aekit.Catalogue`
``vallen-tradb``       SQLite header + table ``tr_data``    transients, :class:`~aekit.core.Stream`
``vallen-trfdb``       SQLite header + table ``trf_data``   frequency features, DataFrame
``mistras-dta``        AEwin message chain (LEN, ID, ...)   hits, :class:`~aekit.Catalogue`
``wav``                ``RIFF....WAVE`` / ``RF64``          Stream
``npy``                NumPy magic ``\\x93NUMPY``            Stream
``npz``                zip archive                          Stream
``catalogue``          Parquet ``PAR1`` / aekit CSV header  :class:`~aekit.Catalogue`
``csv``                UTF-8 text                           Stream
``obspy``              ObsPy's check of a safe format       Stream
=====================  ===================================  ====================================

Files that hold more than one kind of content have explicit readers: :func:`read_vallen` (pridb
+ tradb + trfdb -> :class:`VallenRecording`) and :func:`read_dta` (hits + waveforms + time-driven
data + setup -> :class:`DTARecording`). ``read`` returns their primary content, the hits.

Nothing in a file is ever executed or unpickled: NumPy files are read with
``allow_pickle=False`` and ObsPy formats only from the allow-list
:data:`~aekit.io.obspy_formats.SAFE_FORMATS` (miniSEED, SAC, SEG-Y, SU and ObsPy's ASCII
formats; not GSE2, whose C decoder crashes on damaged files), each recognised by its own
content check, never by ObsPy's auto-detection (which includes its PICKLE format). What a
compressed or indexed file expands to is bounded before it is allocated
(:mod:`aekit.io.limits`).

Units are converted here and nowhere else: lab waveforms are volts at the preamp input, hit
tables follow :data:`aekit.catalogue.COLUMNS` (SI, dB only where the name says).
"""

from __future__ import annotations

import inspect
import os
from typing import Any

from aekit.errors import FormatError, ParameterError
from aekit.io._common import check_file, sqlite_tables
from aekit.io.mistras import DTARecording, looks_like_dta, read_dta, read_dta_hits, \
    read_dta_settings
from aekit.io import limits
from aekit.io.obspy_formats import SAFE_FORMATS, check_mseed, read_obspy
from aekit.io.tabular import _is_text, read_csv, read_npy, read_npz
from aekit.io.vallen import VALLEN_TABLES, VallenRecording, read_pridb, read_tradb, read_trfdb, \
    read_vallen, read_vallen_settings
from aekit.io.wav import read_wav

__all__ = ["read", "detect_format", "FORMATS", "read_vallen", "read_pridb", "read_tradb",
           "read_trfdb", "read_vallen_settings", "VallenRecording", "read_dta", "read_dta_hits",
           "read_dta_settings", "DTARecording", "read_wav", "read_npy", "read_npz", "read_csv",
           "read_obspy", "SAFE_FORMATS", "check_mseed", "limits"]


def _read_catalogue(path, **kw):
    from aekit.catalogue import read_catalogue

    return read_catalogue(path, **kw)


#: format name -> reader used by :func:`read`.
FORMATS = {
    "vallen-pridb": read_pridb,
    "vallen-tradb": read_tradb,
    "vallen-trfdb": read_trfdb,
    "mistras-dta": read_dta_hits,
    "wav": read_wav,
    "npy": read_npy,
    "npz": read_npz,
    "catalogue": _read_catalogue,
    "csv": read_csv,
    "obspy": read_obspy,
}
#: Keyword arguments of :func:`read` that are hints for some formats only.
_HINTS = {"sampling_rate", "units", "starttime", "channels", "scale", "delimiter"}
_ALIASES = {"pridb": "vallen-pridb", "tradb": "vallen-tradb", "trfdb": "vallen-trfdb",
            "dta": "mistras-dta", "mistras": "mistras-dta", "wave": "wav", "txt": "csv",
            "parquet": "catalogue"}


def detect_format(path: str | os.PathLike) -> str:
    """Name of the format of ``path`` (a key of :data:`FORMATS`), from the file's content.

    ``"obspy"`` means "none of aekit's own formats": :func:`read` then tries the ObsPy formats
    of :data:`SAFE_FORMATS` (each by its own content check) and refuses anything else.

    Raises
    ------
    FormatError
        Missing or empty file, a truncated SQLite file, or an SQLite database that is not a
        Vallen pridb/tradb/trfdb.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> np.save(d / "a.dat", np.zeros(3))      # the name does not matter
    >>> detect_format(d / "a.dat.npy")
    'npy'
    >>> _ = (d / "b.bin").write_text("1,2\\n3,4\\n")
    >>> detect_format(d / "b.bin")
    'csv'
    """
    p = check_file(path, "recording")
    with open(p, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"SQLite format 3\x00"):
        tables = sqlite_tables(p) or set()
        for kind, table in VALLEN_TABLES.items():
            if table in tables:
                return f"vallen-{kind}"
        raise FormatError(p, "an SQLite database but not a Vallen pridb/tradb/trfdb (no table "
                             "ae_data, tr_data or trf_data)")
    if head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] == b"WAVE":
        return "wav"
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        return "npz"
    if head.startswith(b"PAR1") or head.startswith(b"# aekit-catalogue "):
        return "catalogue"
    if p.with_name(p.name + ".json").is_file():  # a catalogue CSV beside its metadata sidecar
        return "catalogue"
    if _is_text(head):  # before the DTA check: DTA files always hold NUL bytes
        if head.lstrip().upper().startswith((b"TIMESERIES", b"GSE2", b"WID2", b"BEGIN GSE",
                                             b"DATA_TYPE")):
            return "obspy"  # ObsPy's ASCII formats
        return "csv"
    if looks_like_dta(head):
        return "mistras-dta"
    return "obspy"


def read(path: str | os.PathLike, format: str | None = None, **kwargs: Any):
    """Read a recording, whatever its format (detected from the content).

    Parameters
    ----------
    path : path-like
        The file.
    format : str, optional
        Skip detection: a key of :data:`FORMATS` (or ``pridb``, ``tradb``, ``trfdb``, ``dta``),
        or a name of :data:`SAFE_FORMATS` (``"MSEED"``, ``"SAC"``, ...), read through ObsPy
        (other ObsPy formats are refused: :class:`~aekit.errors.ParameterError`).
    **kwargs
        Passed to the reader (e.g. ``sampling_rate`` for npy/npz/CSV, ``scale``/``units`` for
        WAV, ``trai``/``channel`` for a tradb). When the format is detected, the hints
        ``sampling_rate``, ``units``, ``starttime``, ``channels``, ``scale`` and ``delimiter`` are
        passed only to readers that take them, so one call can read files of several kinds.

    Returns
    -------
    Stream, Catalogue or DataFrame
        Waveforms -> :class:`~aekit.core.Stream`; hit tables (Vallen pridb, AEwin DTA: its hits,
        see :func:`read_dta` for the rest) -> :class:`~aekit.Catalogue`; Vallen trfdb -> DataFrame.

    Raises
    ------
    FormatError
        Missing, empty, truncated, corrupted or unrecognised file, naming the file.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "rec.npy"
    >>> np.save(p, np.array([0.0, 2e-3, -1e-3]))
    >>> st = read(p, sampling_rate=5e6, units="V")
    >>> st[0].stats.sampling_rate, st[0].max()
    (5000000.0, 0.002)
    """
    p = check_file(path, "recording")
    if format is None:
        fmt = detect_format(p)
    else:
        fmt = _ALIASES.get(format.lower(), format.lower())
        if fmt not in FORMATS:
            return read_obspy(p, format=format.upper(), **kwargs)
    reader = FORMATS[fmt]
    if format is None:
        # hints that only some formats need (a rate for npy/CSV, units for WAV, ...) are dropped
        # for a detected format whose reader has no such parameter
        accepted = {n for n, prm in inspect.signature(reader).parameters.items()
                    if prm.kind in (prm.KEYWORD_ONLY, prm.POSITIONAL_OR_KEYWORD)}
        kwargs = {k: v for k, v in kwargs.items() if k in accepted or k not in _HINTS}
    try:
        return reader(p, **kwargs)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise ParameterError("kwargs", sorted(kwargs), f"not accepted by the {fmt} reader "
                                                           f"({exc})") from None
        raise

