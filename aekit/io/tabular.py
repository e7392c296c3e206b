"""NumPy ``.npy``/``.npz`` and CSV waveforms.

Layout, the same for all three: one channel per column (an array of shape ``(n_samples,
n_channels)``, or 1-D for one channel), with the sampling rate given as an argument (for ``.npz``
it may also be stored as a scalar member ``sampling_rate``). Pickled objects are never loaded
(``allow_pickle=False``). A ``.npy`` is memory-mapped and
keeps its dtype (a 1 GiB int16 file costs no more than its pages in use); ``.npz`` members are
checked against their zip entries and :mod:`aekit.io.limits` before they are inflated.
"""

from __future__ import annotations

import csv
import io
import math
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.core import Stream, Trace
from aekit.errors import FormatError, ParameterError
from aekit.io._common import check_file, reading
from aekit.io.limits import DEFLATE_MAX_RATIO, check_decoded_size

__all__ = ["read_npy", "read_npz", "read_csv"]

#: npz members with a meaning other than "channel".
NPZ_RESERVED = ("sampling_rate", "starttime", "units", "axis", "start_index", "step_every")
#: CSV column names taken as the time axis.
TIME_COLUMNS = ("time", "t", "time_s", "times")


def _rate(sampling_rate: float | None, where: str) -> float:
    if sampling_rate is None:
        raise ParameterError("sampling_rate", None, f"{where} does not store a sampling rate; "
                                                    "pass sampling_rate=<Hz>")
    fs = float(sampling_rate)
    if not (fs > 0 and np.isfinite(fs)):
        raise ParameterError("sampling_rate", sampling_rate, "must be a positive rate in Hz")
    return fs


def _columns(arr: np.ndarray, path: Path, name: str) -> np.ndarray:
    if arr.dtype.names is not None:
        raise FormatError(path, f"{name}: a structured array (fields {list(arr.dtype.names)[:5]}) "
                                "is not a waveform; expected numbers, one column per channel")
    if arr.dtype.kind not in "iuf":
        raise FormatError(path, f"{name}: dtype {arr.dtype} is not numeric")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise FormatError(path, f"{name}: array of shape {arr.shape}; expected (n_samples,) or "
                                "(n_samples, n_channels)")
    if arr.shape[0] == 0:
        raise FormatError(path, f"{name}: no samples")
    return arr


def _traces(arr: np.ndarray, names: Sequence[str], fs: float, units: str, starttime: float,
            path: Path) -> list[Trace]:
    return [Trace(np.array(arr[:, j], dtype=np.float64), sampling_rate=fs, starttime=starttime,
                  channel=str(names[j]), units=units, source_file=os.fspath(path))
            for j in range(arr.shape[1])]


def read_npy(path: str | os.PathLike, *, sampling_rate: float | None = None, units: str = "",
             channels: Sequence[str] | None = None, starttime: float = 0.0) -> Stream:
    """Read a ``.npy`` array: 1-D (one channel) or ``(n_samples, n_channels)``.

    Parameters
    ----------
    path : path-like
    sampling_rate : float
        Samples per second (required: ``.npy`` stores none).
    units : str
        Units of the values (e.g. ``"V"``).
    channels : sequence of str, optional
        Channel ids; default ``"1"``, ``"2"``, ...
    starttime : float
        Time of the first sample in s.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.npy"
    >>> np.save(p, np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]))
    >>> st = read_npy(p, sampling_rate=1e6, units="V")
    >>> len(st), st[1].data.tolist(), st[0].stats.endtime
    (2, [1.0, 3.0, 5.0], 2e-06)
    """
    p = check_file(path, "NumPy .npy file")
    fs = _rate(sampling_rate, f"{p} (.npy)")
    with open(p, "rb") as fh:
        if fh.read(6) != b"\x93NUMPY":
            raise FormatError(p, "not a .npy file (no NumPy magic; an .npz archive?)")
    with reading(p, "NumPy .npy file"):
        arr = np.load(p, allow_pickle=False, mmap_mode="r")
    if not isinstance(arr, np.ndarray):
        raise FormatError(p, "not a .npy array (it is an archive; read it as .npz)")
    arr = _columns(arr, p, "array")
    names = [str(i + 1) for i in range(arr.shape[1])] if channels is None else list(channels)
    if len(names) != arr.shape[1]:
        raise ParameterError("channels", channels, f"the array has {arr.shape[1]} column(s)")
    return Stream([Trace(_native_column(arr, j), sampling_rate=fs, starttime=starttime,
                         channel=str(names[j]), units=units, source_file=os.fspath(p))
                   for j in range(arr.shape[1])])


def _native_column(arr: np.ndarray, j: int) -> np.ndarray:
    """Column ``j`` of a memory-mapped array: a view where it can be (a contiguous column in
    native byte order), else a copy in the same kind of number (native order; float16 ->
    float32). Never a float64 copy of the whole file."""
    col = arr[:, j]
    dt = col.dtype
    if dt.kind == "f" and dt.itemsize < 4:
        dt = np.dtype(np.float32)
    dt = dt.newbyteorder("=") if not dt.isnative else dt
    if dt == col.dtype and col.flags.c_contiguous:
        return np.asarray(col)
    return np.ascontiguousarray(col, dtype=dt)


def read_npz(path: str | os.PathLike, *, sampling_rate: float | None = None,
             units: str | None = None, starttime: float | None = None) -> Stream:
    """Read a ``.npz`` archive: every numeric member is a channel (named by the member).

    A 2-D member ``name`` of shape ``(n, k)`` gives channels ``name:0`` ... ``name:k-1``.
    Scalar members ``sampling_rate`` (Hz), ``starttime`` (s) and ``units`` (str) are used when
    the arguments are not given; ``axis`` ("time" or "step"), ``start_index`` (int) and
    ``step_every`` (DEM steps per sample) restore a step-indexed DEM sensor record as
    ``aekit simulate`` writes it.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.npz"
    >>> np.savez(p, a=np.ones(4), b=np.arange(4.0), sampling_rate=2e6, units="V")
    >>> st = read_npz(p)
    >>> [tr.stats.channel for tr in st], st[1].stats.delta, st[0].stats.units
    (['a', 'b'], 5e-07, 'V')
    """
    p = check_file(path, "NumPy .npz archive")
    if not zipfile.is_zipfile(p):
        raise FormatError(p, "not a .npz archive (no zip structure)")
    traces = []
    with reading(p, "NumPy .npz archive"):  # zipfile, zlib and numpy's header parser
        members = _npz_members(p)
    if not members:
        raise FormatError(p, "empty .npz archive")
    meta = {k: members.pop(k) for k in NPZ_RESERVED if k in members}

    def scalar(key: str, kind: type):
        a = np.asarray(meta[key])
        if a.size != 1 or (kind is str) != (a.dtype.kind in "US"):
            raise FormatError(p, f"member {key!r}: {a.dtype} of shape {a.shape}, not one "
                                 f"{'text' if kind is str else 'number'}")
        v = a.reshape(())[()]
        if kind is str:
            return str(v)
        if a.dtype.kind not in "iuf" or not np.isfinite(v):
            raise FormatError(p, f"member {key!r}: {v!r} is not a finite number")
        if kind is int:
            if float(v) != int(v) or abs(int(v)) > 2**62:
                raise FormatError(p, f"member {key!r}: {v!r} is not an integer below 2**62")
            return int(v)
        return float(v)

    if sampling_rate is None and "sampling_rate" in meta:
        sampling_rate = scalar("sampling_rate", float)
    if starttime is None:
        starttime = scalar("starttime", float) if "starttime" in meta else 0.0
    if units is None:
        units = scalar("units", str) if "units" in meta else ""
    if not members:
        raise FormatError(p, ".npz archive holds no channel arrays")
    checked = {name: _columns(arr, p, f"member {name!r}") for name, arr in members.items()}
    fs = _rate(sampling_rate, f"{p} (.npz)")
    for name, cols in checked.items():
        names = [name] if members[name].ndim == 1 else [f"{name}:{j}"
                                                        for j in range(cols.shape[1])]
        traces += _traces(cols, names, fs, units, starttime, p)
    axis = scalar("axis", str) if "axis" in meta else "time"
    if axis not in ("time", "step"):
        raise FormatError(p, f"member 'axis' is {axis!r}, not 'time' or 'step'")
    for tr in traces:
        tr.stats.axis = axis
        if "start_index" in meta:
            start = float(tr.stats.starttime)
            tr.stats.start_index = scalar("start_index", int)
            t0 = start if "starttime" in meta else tr.stats.start_index * tr.stats.delta
            if not np.isfinite(t0) or not np.isfinite(t0 - tr.stats.start_index * tr.stats.delta):
                raise FormatError(p, "members 'start_index' x 1/'sampling_rate' give no finite "
                                     "start time")
            tr.stats.starttime = t0
        if "step_every" in meta:
            tr.stats.step_every = scalar("step_every", int)
    return Stream(traces)


def _npz_members(p: Path) -> dict[str, np.ndarray]:
    """The arrays of an .npz, each checked against what its zip entry can hold and against the
    decoded-bytes limit *before* it is read (``np.load`` of a member allocates whatever its
    header claims and inflates without a bound)."""
    out: dict[str, np.ndarray] = {}
    total = 0
    with zipfile.ZipFile(p) as z:
        for info in z.infolist():
            if info.is_dir():
                continue
            if not info.filename.endswith(".npy"):
                raise FormatError(p, f"member {info.filename!r} is not a .npy array")
            name = info.filename[:-4]
            what = f"member {name!r}"
            stored = info.compress_type == zipfile.ZIP_STORED
            plausible = info.compress_size if stored else \
                DEFLATE_MAX_RATIO * info.compress_size + 1024
            check_decoded_size(p, info.file_size, f"{what} (zip entry)", plausible=plausible)
            with z.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version in ((2, 0), (3, 0)):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    raise FormatError(p, f"{what}: .npy format version {version}")
                if dtype.hasobject:
                    raise FormatError(p, f"{what}: Python objects (pickled): never loaded")
                nbytes = math.prod(shape) * dtype.itemsize
                check_decoded_size(p, nbytes, what, plausible=info.file_size)
                total = check_decoded_size(p, total + nbytes, f"the {len(out) + 1} members "
                                                               "read so far")
                buf = fh.read(nbytes)
            if len(buf) != nbytes:
                raise FormatError(p, f"{what}: {len(buf)} data bytes, the header says {nbytes}")
            arr = np.frombuffer(buf, dtype=dtype)
            out[name] = arr.reshape(shape, order="F" if fortran else "C")
    return out


def read_csv(path: str | os.PathLike, *, sampling_rate: float | None = None, units: str = "",
             delimiter: str | None = None, starttime: float | None = None) -> Stream:
    """Read a CSV/text table with one column per channel.

    A first row that is not numeric is the header (channel ids); otherwise channels are
    ``"1"``, ``"2"``, .... A column named ``time`` (or ``t``, ``time_s``) is the time axis: it
    gives the start time and, when ``sampling_rate`` is not given, the rate (it must then be
    uniform). Lines starting with ``#`` are comments.

    Parameters
    ----------
    path : path-like
    sampling_rate : float, optional
        Samples per second (required unless there is a time column).
    units : str
        Units of the values.
    delimiter : str, optional
        Column separator; sniffed from the first lines if not given (comma, semicolon, tab,
        spaces).
    starttime : float, optional
        Time of the first sample (s); default the time column's first value, else 0.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.csv"
    >>> _ = p.write_text("ch1,ch2\\n0.5,1\\n-0.5,2\\n")
    >>> st = read_csv(p, sampling_rate=1e6, units="V")
    >>> [tr.stats.channel for tr in st], st[0].data.tolist()
    (['ch1', 'ch2'], [0.5, -0.5])
    """
    p = check_file(path, "CSV file")
    with reading(p, "CSV text file", errors=(UnicodeError, ValueError)):
        with open(p, "rb") as fh:
            head = fh.read(65536)
        if b"\x00" in head:
            raise FormatError(p, "binary content (NUL bytes): not a CSV text file")
        text_head = head.decode("utf-8-sig", errors="strict") if len(head) < 65536 else \
            head.decode("utf-8-sig", errors="ignore")
    lines = [ln for ln in text_head.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise FormatError(p, "no data rows (only blank or comment lines)")
    if delimiter is None:
        try:
            delimiter = csv.Sniffer().sniff("\n".join(lines[:20]), delimiters=",;\t ").delimiter
        except csv.Error:
            delimiter = ","
    first = [c.strip() for c in (lines[0].split() if delimiter == " " else
                                 next(csv.reader([lines[0]], delimiter=delimiter)))]

    def _isnum(v: str) -> bool:
        try:
            float(v)
            return True
        except ValueError:
            return False

    header = 0 if not all(_isnum(c) for c in first if c) else None
    with reading(p, "CSV text file"):
        df = pd.read_csv(p, sep=r"\s+" if delimiter == " " else delimiter, header=header,
                         comment="#", skip_blank_lines=True, encoding="utf-8-sig",
                         engine="c" if delimiter != " " else "python")
    if df.shape[0] == 0 or df.shape[1] == 0:
        raise FormatError(p, "no data rows")
    if header is None:
        df.columns = [str(i + 1) for i in range(df.shape[1])]
    df.columns = [str(c).strip() for c in df.columns]
    bad = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    if bad:
        raise FormatError(p, f"column(s) {bad[:5]} are not numeric")
    tcol = next((c for c in df.columns if c.lower() in TIME_COLUMNS), None)
    t0 = 0.0
    if tcol is not None:
        t = df.pop(tcol).to_numpy(dtype=np.float64)
        t0 = float(t[0])
        if sampling_rate is None:
            if t.size < 2:
                raise ParameterError("sampling_rate", None, "one time value gives no rate")
            dt = np.diff(t)
            step = float(np.median(dt))
            if not step > 0 or np.max(np.abs(dt - step)) > 1e-6 * step + 1e-12 * abs(t).max():
                raise FormatError(p, f"time column {tcol!r} is not uniformly sampled; "
                                     "pass sampling_rate=<Hz>")
            sampling_rate = 1.0 / step
    if df.shape[1] == 0:
        raise FormatError(p, "no channel columns besides the time column")
    fs = _rate(sampling_rate, f"{p} (CSV)")
    arr = df.to_numpy(dtype=np.float64)
    return Stream(_traces(arr, list(df.columns), fs, units,
                          t0 if starttime is None else float(starttime), p))


def _is_text(head: bytes) -> bool:
    """Whether ``head`` looks like UTF-8 text (used by the format sniffer)."""
    if not head or b"\x00" in head:
        return False
    try:
        io.TextIOWrapper(io.BytesIO(head), encoding="utf-8").read()
    except UnicodeDecodeError as exc:
        # a multi-byte character cut at the end of the sample is fine
        return exc.start >= len(head) - 3
    return True
