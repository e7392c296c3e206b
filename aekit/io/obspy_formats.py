"""Seismological waveform formats read through ObsPy, from an explicit allow-list.

aekit never lets ObsPy guess a format: ObsPy's auto-detection includes its ``PICKLE`` format,
which unpickles (runs code from) any file whose first bytes name ``obspy.core.stream``, and its
``read`` unpacks tar/zip/gzip archives without a size bound. GSE1/GSE2 are refused too
(:data:`REFUSED_FORMATS`): ObsPy's CM6 decoder is C code that a damaged file crashes with
SIGSEGV (found by the fuzz harness, ``benchmarks/fuzz_readers.py``). Instead each format of
:data:`SAFE_FORMATS` is recognised by ObsPy's own per-format content check (``_is_mseed``,
``_is_sac``, ...) and read by that format's reader alone; anything else is refused with
:class:`~aekit.errors.FormatError`.

miniSEED records are checked against the file before ObsPy's C library (libmseed) sees them:
every record must lie inside the file, name its length and encoding (blockette 1000) and claim
no more samples than its data area can hold. libmseed trusts the sample count of a record and
reads past the end of the memory-mapped file (the process dies with SIGBUS) when it lies; a file
cut inside a record is likewise refused, not returned as a partial trace.

ObsPy stores no physical unit; pass ``units`` if you know it. Start times come from ObsPy's
clock (``UTCDateTime``, ns resolution) as seconds since 1970; the aekit sample counter starts at 0
for each trace.
"""

from __future__ import annotations

import importlib
import mmap
import os
import struct
import warnings
from pathlib import Path

from aekit.core import Stream, Trace
from aekit.errors import FormatError, ParameterError
from aekit.io._common import check_file, reading
from aekit.io.limits import check_decoded_size

__all__ = ["read_obspy", "detect_obspy_format", "check_mseed", "SAFE_FORMATS",
           "REFUSED_FORMATS"]

#: Formats aekit reads through ObsPy: name -> (module, content check, reader), in the order they
#: are tried. Binary formats first; the text ones are tried only for text files.
SAFE_FORMATS: dict[str, tuple[str, str, str]] = {
    "MSEED": ("obspy.io.mseed.core", "_is_mseed", "_read_mseed"),
    "SAC": ("obspy.io.sac.core", "_is_sac", "_read_sac"),
    "SEGY": ("obspy.io.segy.core", "_is_segy", "_read_segy"),
    "SU": ("obspy.io.segy.core", "_is_su", "_read_su"),
    "SACXY": ("obspy.io.sac.core", "_is_sacXY", "_read_sac_xy"),
    "TSPAIR": ("obspy.io.ascii.core", "_is_tspair", "_read_tspair"),
    "SLIST": ("obspy.io.ascii.core", "_is_slist", "_read_slist"),
}

# miniSEED data encodings (blockette 1000) -> bytes per sample (0: Steim compression)
#: ObsPy formats refused even when recognised, and why.
REFUSED_FORMATS = {
    "PICKLE": "a Python pickle: loading it would run code from the file",
    "GSE2": "ObsPy's GSE2 (CM6) decoder is C code that crashes the process on damaged data",
    "GSE1": "ObsPy's GSE1 decoder is C code that crashes the process on damaged data",
}

_MSEED_WIDTH = {0: 1, 1: 2, 3: 4, 4: 4, 5: 8, 10: 0, 11: 0}
_STEIM_MAX_PER_FRAME = {10: 15 * 4, 11: 15 * 7}  # 15 data words of 4 (Steim1) or 7 (Steim2)


def _func(fmt: str, which: int):
    mod, is_fmt, read_fmt = SAFE_FORMATS[fmt]
    return getattr(importlib.import_module(mod), (is_fmt, read_fmt)[which - 1])


def detect_obspy_format(path: str | os.PathLike) -> str | None:
    """The :data:`SAFE_FORMATS` name of ``path`` by content, or None when none matches.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, obspy
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.dat"
    >>> obspy.Trace(np.arange(4.0)).write(str(p), format="SAC")
    >>> detect_obspy_format(p)
    'SAC'
    """
    p = os.fspath(path)
    for fmt in SAFE_FORMATS:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if _func(fmt, 1)(p):
                    return fmt
        except Exception:  # noqa: BLE001 - a checker that trips on bad bytes means "not this"
            continue
    return None


def _mseed_order(head: bytes) -> str | None:
    """Byte order of a fixed header, from the plausibility of its year and day (as libmseed)."""
    for order in (">", "<"):
        year, day = struct.unpack(order + "HH", head[20:24])
        if 1900 <= year <= 2100 and 1 <= day <= 366:
            return order
    return None


def check_mseed(path: str | os.PathLike) -> int:
    """Check every miniSEED record of ``path`` against the file; return the total sample count.

    Raises
    ------
    FormatError
        A record that does not lie wholly inside the file (a cut file), has no blockette 1000,
        an unknown encoding or record length, or claims more samples than it can hold; or a
        total that exceeds :func:`aekit.io.limits.max_decoded_bytes` as float64.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, obspy
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.mseed"
    >>> obspy.Trace(np.arange(1000, dtype="int32")).write(str(p), format="MSEED", reclen=512)
    >>> check_mseed(p)
    1000
    >>> p.write_bytes(p.read_bytes()[:700])
    700
    >>> check_mseed(p)
    Traceback (most recent call last):
    ...
    aekit.errors.FormatError: ...: miniSEED cut inside record 2 (at byte 512: 188 of its 512 bytes present)
    """
    p = Path(path)
    size = p.stat().st_size
    total = 0
    with open(p, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        pos, rec = 0, 0
        while pos < size:
            rec += 1
            where = f"miniSEED record {rec} (at byte {pos})"
            if size - pos < 48:
                raise FormatError(p, f"miniSEED cut inside record {rec} (at byte {pos}: "
                                     f"{size - pos} bytes, less than a 48-byte header)")
            head = mm[pos:pos + 48]
            if not (all(c in b"0123456789 " for c in head[:6]) and head[6:7] in
                    (b"D", b"R", b"Q", b"M")):
                raise FormatError(p, f"{where}: not a miniSEED data record header")
            order = _mseed_order(head)
            if order is None:
                raise FormatError(p, f"{where}: implausible start time (year/day) in the header")
            nsamp, = struct.unpack(order + "H", head[30:32])
            nblk = head[39]
            data_off, blk_off = struct.unpack(order + "HH", head[44:48])
            b1000 = None
            seen = 0
            while blk_off and seen < max(nblk, 1) + 8:
                seen += 1
                if blk_off < 48 or pos + blk_off + 4 > size:
                    raise FormatError(p, f"{where}: blockette offset {blk_off} outside the file")
                btype, nxt = struct.unpack(order + "HH", mm[pos + blk_off:pos + blk_off + 4])
                if btype == 1000:
                    if pos + blk_off + 8 > size:
                        raise FormatError(p, f"{where}: blockette 1000 cut by the end of file")
                    b1000 = mm[pos + blk_off + 4:pos + blk_off + 8]
                    break
                if nxt and nxt <= blk_off:
                    raise FormatError(p, f"{where}: blockette chain loops (offset {nxt})")
                blk_off = nxt
            if b1000 is None:
                raise FormatError(p, f"{where}: no blockette 1000 (record length and encoding "
                                     "unknown)")
            enc, exp = b1000[0], b1000[2]
            if not 7 <= exp <= 20:
                raise FormatError(p, f"{where}: record length 2**{exp} bytes is not a miniSEED "
                                     "record length (128 B to 1 MiB)")
            reclen = 1 << exp
            if pos + reclen > size:
                raise FormatError(p, f"miniSEED cut inside record {rec} (at byte {pos}: "
                                     f"{size - pos} of its {reclen} bytes present)")
            if enc not in _MSEED_WIDTH:
                raise FormatError(p, f"{where}: data encoding {enc} is not one aekit reads "
                                     "(ASCII, INT16, INT32, FLOAT32, FLOAT64, STEIM1, STEIM2)")
            if nsamp:
                if not 48 <= data_off < reclen:
                    raise FormatError(p, f"{where}: data offset {data_off} outside the "
                                         f"{reclen}-byte record")
                room = reclen - data_off
                width = _MSEED_WIDTH[enc]
                most = room // width if width else (room // 64) * _STEIM_MAX_PER_FRAME[enc]
                if nsamp > most:
                    raise FormatError(p, f"{where}: header claims {nsamp} samples, the "
                                         f"{room}-byte data area holds at most {most}")
            total += nsamp
            pos += reclen
    check_decoded_size(p, 8.0 * total, f"miniSEED data ({total} samples)")
    return total


def read_obspy(path: str | os.PathLike, *, format: str | None = None, units: str = "",
               **kwargs) -> Stream:
    """Read a waveform file of one of :data:`SAFE_FORMATS` through that format's ObsPy reader.

    Parameters
    ----------
    path : path-like
    format : str, optional
        A name of :data:`SAFE_FORMATS` (``"MSEED"``, ``"SAC"``, ...); recognised by content if
        not given. ObsPy's other formats (``PICKLE`` above all) are refused.
    units : str
        Units of the samples.
    **kwargs
        Passed to the format's ObsPy reader.

    Raises
    ------
    FormatError
        Not one of the safe formats, or a file that the checks or the reader refuse.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, obspy
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.sac"
    >>> obspy.Trace(np.arange(4.0), header={"sampling_rate": 1e6}).write(str(p), format="SAC")
    >>> st = read_obspy(p, units="V")
    >>> st[0].data.tolist(), st[0].stats.sampling_rate, st[0].stats.units
    ([0.0, 1.0, 2.0, 3.0], 1000000.0, 'V')
    """
    p = check_file(path, "waveform file")
    if format is None:
        fmt = detect_obspy_format(p)
        if fmt is None:
            refused = _refused_kind(p)
            if refused:
                raise FormatError(p, f"a {refused} file, which aekit does not read: "
                                     f"{REFUSED_FORMATS[refused]}")
            raise FormatError(p, "unrecognised file format: not a Vallen database, AEwin DTA, "
                                 "WAV, NumPy, CSV, nor one of the ObsPy formats aekit reads "
                                 f"({', '.join(SAFE_FORMATS)})")
    else:
        fmt = str(format).upper()
        if fmt in REFUSED_FORMATS:
            raise ParameterError("format", format, f"not read by aekit: {REFUSED_FORMATS[fmt]}")
        if fmt not in SAFE_FORMATS:
            raise ParameterError("format", format, "aekit reads these ObsPy formats only: "
                                 f"{', '.join(SAFE_FORMATS)}")
        if not _accepts(p, fmt):
            raise FormatError(p, f"not a {fmt} file (ObsPy's {fmt} check refuses it)")
    if fmt == "MSEED":
        check_mseed(p)
    with reading(p, f"{fmt} waveform file"), warnings.catch_warnings():
        warnings.simplefilter("error", _mseed_warning())
        ost = _func(fmt, 2)(os.fspath(p), **kwargs)
    traces = []
    for otr in ost:
        try:
            tr = Trace.from_obspy(otr)
        except ParameterError as exc:  # a header field out of range (sampling rate 0, ...)
            raise FormatError(p, f"{fmt} trace {otr.id}: {exc}") from None
        tr.stats.units = units
        tr.stats.source_file = os.fspath(p)
        tr.stats.obspy_id = otr.id
        tr.stats.obspy_format = fmt
        if tr.data.dtype.kind not in "f":
            tr.data = tr.data.astype("float64")
        traces.append(tr)
    if not traces:
        raise FormatError(p, f"ObsPy read no traces from the {fmt} file")
    return Stream(traces)


def _refused_kind(path: Path) -> str | None:
    """Which of :data:`REFUSED_FORMATS` the file looks like, by its first bytes only (ObsPy's
    own ``_is_pickle`` unpickles the file to decide; it is never called)."""
    with open(path, "rb") as fh:
        head = fh.read(256)
    if head[:1] == b"\x80" and b"obspy" in head:
        return "PICKLE"
    text = head.lstrip().upper()
    if text.startswith((b"BEGIN GSE2", b"WID2", b"DATA_TYPE")):
        return "GSE2"
    if text.startswith((b"WID1", b"BEGIN GSE1")):
        return "GSE1"
    return None


def _accepts(path: Path, fmt: str) -> bool:
    """Whether ObsPy's content check of ``fmt`` accepts ``path``."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return bool(_func(fmt, 1)(os.fspath(path)))
    except Exception:  # noqa: BLE001
        return False


def _mseed_warning() -> type[Warning]:
    from obspy.io.mseed import InternalMSEEDWarning

    return InternalMSEEDWarning
