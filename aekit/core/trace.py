"""Trace and Stats: one sampled channel, lab waveform or DEM velocity history.

The time axis is an integer sample (or DEM step) counter plus a float64 origin, so the time of a
sample is ``origin_time + (start_index + i) * delta`` computed from integers: no drift at MHz rates
and no rounding to microseconds (ObsPy's ``UTCDateTime`` compares at 1 us by default, which makes
neighbouring samples of a 5 MHz record equal; it is used only at the ObsPy boundary).
"""

from __future__ import annotations

import copy as _copy
import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from aekit.errors import ParameterError

__all__ = ["Stats", "Trace", "AXES"]

AXES = ("time", "step")

# Fields with a fixed meaning; everything else a user sets is kept as a free extra key.
_DEFAULTS: dict[str, Any] = {
    "channel": "",
    "units": "",
    "axis": "time",
    "calib": 1.0,
    "gain_db": 0.0,
    "position": None,
    "direction": None,
    "source_file": None,
    "pretrigger": 0,
}
_LINKED = ("sampling_rate", "delta", "start_index", "origin_time", "starttime", "npts", "endtime")
#: Largest |start_index| (a sample/step counter must fit int64 with room for the samples).
MAX_INDEX = 2**62


def _real(name: str, value: Any, reason: str) -> float:
    """``value`` as a float, or ParameterError (never a bare TypeError/ValueError/OverflowError)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise ParameterError(name, value, reason)
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(name, value, reason) from None
    return x


def _finite(name: str, value: Any, reason: str = "must be a finite number") -> float:
    x = _real(name, value, reason)
    if not math.isfinite(x):
        raise ParameterError(name, value, reason)
    return x


def _integer(name: str, value: Any, reason: str, lo: int = -MAX_INDEX, hi: int = MAX_INDEX) -> int:
    """``value`` as an int in ``[lo, hi]``: ints, numpy ints and integral floats."""
    if isinstance(value, (bool, np.bool_)) or isinstance(value, (str, bytes)) or value is None:
        raise ParameterError(name, value, reason)
    if isinstance(value, (int, np.integer)):
        n = int(value)
    else:
        x = _real(name, value, reason)
        if not (math.isfinite(x) and x.is_integer()):
            raise ParameterError(name, value, reason)
        n = int(x)
    if not lo <= n <= hi:
        raise ParameterError(name, value, f"{reason} (between {lo} and {hi})")
    return n


class Stats(Mapping):
    """Metadata of a :class:`Trace`, with linked fields kept consistent.

    ``sampling_rate`` and ``delta`` are two views of one number; ``starttime`` is
    ``origin_time + start_index * delta``; ``npts`` comes from the data and ``endtime`` is the time
    of the last sample. Any other keyword becomes a free extra field, reachable both as an
    attribute and as a key.

    Parameters
    ----------
    sampling_rate, delta : float, optional
        Samples per second, or seconds per sample (the DEM time step for ``axis="step"``).
        Give at most one. Default 1 Hz.
    start_index : int, optional
        Index of the first sample on the recording's sample/step counter. Default 0.
    origin_time : float, optional
        Time in seconds of index 0 of that counter. Default 0.
    starttime : float, optional
        Time of the first sample; sets ``origin_time`` so that the relation above holds.
    **fields
        ``channel``, ``units``, ``axis`` ("time" or "step"), ``calib`` (units per raw count),
        ``gain_db`` (gain in dB still contained in the samples: the signal at the preamp input
        is ``data * calib / 10**(gain_db / 20)``; 0 for readers that already refer their volts
        to the preamp input, which keep the hardware's gain in ``preamp_gain_db``),
        ``position`` (x, y, z in m), ``direction`` (unit vector), ``source_file``,
        ``pretrigger`` (samples), and free extra keys.

    Examples
    --------
    >>> s = Stats(sampling_rate=5e6, start_index=10, channel="1")
    >>> s.delta
    2e-07
    >>> s.delta = 1e-6
    >>> s.sampling_rate
    1000000.0
    >>> s.starttime
    1e-05
    """

    def __init__(self, header: Mapping[str, Any] | None = None, **fields: Any):
        object.__setattr__(self, "_d", dict(_DEFAULTS))
        object.__setattr__(self, "_npts", 0)
        self._d.update(delta=1.0, start_index=0, origin_time=0.0)
        items = dict(header or {})
        items.update(fields)
        if "sampling_rate" in items and "delta" in items:
            sr = _finite("sampling_rate", items["sampling_rate"], "must be a finite rate in Hz")
            dt = _finite("delta", items["delta"], "must be a finite number of seconds")
            if not math.isclose(sr * dt, 1.0, rel_tol=1e-12):
                raise ParameterError("delta", dt, f"inconsistent with sampling_rate {sr}")
            items.pop("delta")
        starttime = items.pop("starttime", None)
        items.pop("endtime", None)
        npts = items.pop("npts", None)
        for key in ("sampling_rate", "delta", "start_index", "origin_time"):
            if key in items:
                setattr(self, key, items.pop(key))
        for key, value in items.items():
            setattr(self, key, value)
        if starttime is not None:
            self.starttime = starttime
        if npts is not None:
            object.__setattr__(self, "_npts", _integer("npts", npts, "must be a sample count",
                                                       0, MAX_INDEX))

    # -- linked fields -------------------------------------------------------------------------
    @property
    def delta(self) -> float:
        """Sample interval in s (the DEM time step for ``axis="step"``)."""
        return self._d["delta"]

    @delta.setter
    def delta(self, value: float) -> None:
        value = _real("delta", value, "must be a positive finite number of seconds")
        if not (value > 0 and math.isfinite(value) and math.isfinite(1.0 / value)):
            raise ParameterError("delta", value, "must be a positive finite number of seconds")
        self._d["delta"] = value

    @property
    def sampling_rate(self) -> float:
        """Samples per second (``1 / delta``)."""
        return 1.0 / self._d["delta"]

    @sampling_rate.setter
    def sampling_rate(self, value: float) -> None:
        value = _real("sampling_rate", value, "must be a positive finite rate in Hz")
        if not (value > 0 and math.isfinite(value) and math.isfinite(1.0 / value)):
            raise ParameterError("sampling_rate", value, "must be a positive finite rate in Hz")
        self._d["delta"] = 1.0 / value

    @property
    def start_index(self) -> int:
        """Index of the first sample on the recording's sample/step counter."""
        return self._d["start_index"]

    @start_index.setter
    def start_index(self, value: int) -> None:
        self._d["start_index"] = _integer("start_index", value,
                                          "must be an integer sample/step index")

    @property
    def origin_time(self) -> float:
        """Time in s of index 0 of the sample/step counter."""
        return self._d["origin_time"]

    @origin_time.setter
    def origin_time(self, value: float) -> None:
        self._d["origin_time"] = _finite("origin_time", value, "must be a finite time in s")

    @property
    def starttime(self) -> float:
        """Time of the first sample, ``origin_time + start_index * delta`` (s)."""
        return self.origin_time + self.start_index * self.delta

    @starttime.setter
    def starttime(self, value: float) -> None:
        t = _finite("starttime", value, "must be a finite time in s")
        origin = t - self.start_index * self.delta
        if not math.isfinite(origin):
            raise ParameterError("starttime", value, f"start_index {self.start_index} x delta "
                                 f"{self.delta:g} s is not a finite time")
        self.origin_time = origin

    @property
    def npts(self) -> int:
        """Number of samples (from the data)."""
        return self._npts

    @property
    def endtime(self) -> float:
        """Time of the last sample (s); equals ``starttime`` for an empty trace."""
        return self.origin_time + (self.start_index + max(self._npts - 1, 0)) * self.delta

    @property
    def end_index(self) -> int:
        """Index one past the last sample on the sample/step counter."""
        return self.start_index + self._npts

    # -- plain fields --------------------------------------------------------------------------
    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        try:
            return self._d[name]
        except KeyError:
            raise AttributeError(f"Stats has no field {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LINKED or name == "end_index":
            if name in ("npts", "endtime", "end_index"):
                raise AttributeError(f"{name} is derived from the data and cannot be set")
            getattr(type(self), name).__set__(self, value)
            return
        if name == "axis" and value not in AXES:
            raise ParameterError("axis", value, f"must be one of {AXES}")
        if name == "calib":
            value = _finite("calib", value, "must be a finite, non-zero factor")
            if value == 0:
                raise ParameterError("calib", value, "must be a finite, non-zero factor")
        if name == "gain_db":
            value = _finite("gain_db", value, "must be a finite gain in dB")
        if name == "pretrigger":
            value = _integer("pretrigger", value, "must be a whole number of samples")
        if name in ("position", "direction") and value is not None:
            try:
                items = list(value)
            except TypeError:
                raise ParameterError(name, value, "must be a sequence of numbers (m)") from None
            value = tuple(_finite(name, v, "must be finite numbers") for v in items)
        if name == "channel":
            value = str(value)
        self._d[name] = value

    __setitem__ = __setattr__

    def __getitem__(self, key: str) -> Any:
        if key in _LINKED or key == "end_index":
            return getattr(self, key)
        return self._d[key]

    def __iter__(self) -> Iterator[str]:
        yield "sampling_rate"
        yield "delta"
        yield "start_index"
        yield "origin_time"
        yield "starttime"
        yield "endtime"
        yield "npts"
        for k in self._d:
            if k not in ("delta", "start_index", "origin_time"):
                yield k

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, key: object) -> bool:
        return key in _LINKED or key in self._d

    def __repr__(self) -> str:
        width = max(len(k) for k in self)
        return "\n".join(f"{k:>{width}}: {self[k]!r}" for k in self)

    def __deepcopy__(self, memo: dict) -> Stats:
        new = Stats()
        object.__setattr__(new, "_d", _copy.deepcopy(self._d, memo))
        object.__setattr__(new, "_npts", self._npts)
        return new

    def copy(self) -> Stats:
        """Deep copy."""
        return _copy.deepcopy(self)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the stored fields (linked fields as delta/start_index/origin_time)."""
        return _copy.deepcopy(self._d)


class Trace:
    """One channel of samples with its metadata.

    Parameters
    ----------
    data : array_like
        1-D samples. float32/float64 in ``stats.units``, or raw integer ADC counts with
        ``stats.calib`` the size of one count in ``stats.units``.
    header : mapping, optional
        Initial :class:`Stats` fields.
    **fields
        More :class:`Stats` fields (override ``header``).

    Examples
    --------
    >>> import numpy as np
    >>> tr = Trace(np.arange(5.0), sampling_rate=1e6, channel="ch1", units="V")
    >>> tr.stats.npts, tr.stats.endtime
    (5, 4e-06)
    >>> tr.times()
    array([0.e+00, 1.e-06, 2.e-06, 3.e-06, 4.e-06])
    >>> tr.slice(1e-6, 3e-6).data
    array([1., 2., 3.])
    >>> dem = Trace(np.zeros(3), delta=3e-8, axis="step", start_index=1000, units="m/s")
    >>> dem.times("index")
    array([1000, 1001, 1002])
    """

    def __init__(self, data: Any = (), header: Mapping[str, Any] | None = None, **fields: Any):
        self.stats = header.copy() if isinstance(header, Stats) else Stats(header, **fields)
        if isinstance(header, Stats):
            for k, v in fields.items():
                setattr(self.stats, k, v)
        self.data = data

    # -- data ----------------------------------------------------------------------------------
    @property
    def data(self) -> np.ndarray:
        """The samples (1-D numpy array)."""
        return self._data

    @data.setter
    def data(self, value: Any) -> None:
        arr = np.asarray(value)
        if arr.ndim == 0 and arr.size == 1 and not isinstance(value, np.ndarray):
            arr = arr.reshape(1)
        if arr.ndim != 1:
            raise ParameterError("data", f"array of shape {arr.shape}", "a Trace holds 1-D data")
        if arr.dtype.kind not in "iuf":
            if arr.size == 0:
                arr = arr.astype(np.float64)
            else:
                raise ParameterError("data", f"dtype {arr.dtype}", "samples must be integer or float")
        self._data = arr
        object.__setattr__(self.stats, "_npts", int(arr.size))

    def __len__(self) -> int:
        return int(self._data.size)

    def __repr__(self) -> str:
        s = self.stats
        if s.axis == "step":
            span = f"steps {s.start_index}..{s.end_index - 1} (dt {s.delta:.4g} s)"
        else:
            span = f"{s.starttime:.9g} s - {s.endtime:.9g} s | {s.sampling_rate:.6g} Hz"
        return f"Trace {s.channel or '?'} | {span}, {s.npts} samples [{s.units or '-'}]"

    def scaled(self) -> np.ndarray:
        """Samples in ``stats.units`` as float64 (``data * calib``; a copy for integer data)."""
        if self._data.dtype.kind == "f" and self.stats.calib == 1.0:
            return self._data.astype(np.float64, copy=False)
        return self._data.astype(np.float64) * self.stats.calib

    def copy(self) -> Trace:
        """Deep copy of data and metadata."""
        return Trace(self._data.copy(), self.stats.copy())

    # -- axis ----------------------------------------------------------------------------------
    def times(self, kind: str = "relative") -> np.ndarray:
        """Sample positions on the axis.

        Parameters
        ----------
        kind : {"relative", "absolute", "index"}
            Seconds from the first sample, seconds from ``origin_time`` plus origin (absolute), or
            integer sample/step indices.
        """
        idx = np.arange(self.stats.start_index, self.stats.end_index, dtype=np.int64)
        if kind == "index":
            return idx
        if kind == "relative":
            return (idx - self.stats.start_index) * self.stats.delta
        if kind == "absolute":
            return self.stats.origin_time + idx * self.stats.delta
        raise ParameterError("kind", kind, "must be 'relative', 'absolute' or 'index'")

    def _to_offset(self, value: float | int | None, by: str, default: int, rounding: str) -> int:
        if value is None:
            return default
        if by == "index":
            idx = _integer("start/end", value, "indices must be integers with by='index'")
            return idx - self.stats.start_index
        if by == "time":
            t = _real("start/end", value, "must be a time in s")
            if math.isnan(t):
                raise ParameterError("start/end", value, "must be a time in s, not NaN")
            pos = (t - self.stats.origin_time) / self.stats.delta - self.stats.start_index
            if not math.isfinite(pos):
                return -MAX_INDEX if pos < 0 else MAX_INDEX
            # tolerate round-off of a time that was computed from an index
            near = round(pos)
            if abs(pos - near) < 1e-6:
                return int(near)
            return int(math.ceil(pos) if rounding == "ceil" else math.floor(pos))
        raise ParameterError("by", by, "must be 'time' or 'index'")

    def slice(self, start: float | int | None = None, end: float | int | None = None,
              by: str = "time") -> Trace:
        """New trace with the samples in ``[start, end]`` (inclusive; a view of the data).

        Parameters
        ----------
        start, end : float or int, optional
            Absolute times in s (``by="time"``) or sample/step indices (``by="index"``).
        by : {"time", "index"}
        """
        n = self.stats.npts
        i0 = max(self._to_offset(start, by, 0, "ceil"), 0)
        i1 = min(self._to_offset(end, by, n - 1, "floor"), n - 1)
        stats = self.stats.copy()
        if i1 < i0:
            stats.start_index = self.stats.start_index + min(i0, n)
            return Trace(self._data[:0], stats)
        stats.start_index = self.stats.start_index + i0
        return Trace(self._data[i0:i1 + 1], stats)

    def trim(self, start: float | int | None = None, end: float | int | None = None,
             by: str = "time") -> Trace:
        """Like :meth:`slice` but in place; returns ``self`` for chaining."""
        sl = self.slice(start, end, by)
        self.stats = sl.stats
        self.data = sl.data
        return self

    # -- processing ----------------------------------------------------------------------------
    def detrend(self, type: str = "linear") -> Trace:
        """Remove the mean (``"demean"``/``"constant"``) or a least-squares line (``"linear"``).

        Works in place on float64 samples (integer data are converted with ``calib``).
        """
        x = self.scaled().copy()
        if x.size:
            if type in ("demean", "constant"):
                x -= x.mean()
            elif type == "linear":
                t = np.arange(x.size, dtype=np.float64)
                t -= t.mean()
                denom = float(np.dot(t, t))
                slope = float(np.dot(t, x - x.mean())) / denom if denom > 0 else 0.0
                x -= x.mean() + slope * t
            else:
                raise ParameterError("type", type, "must be 'linear', 'demean' or 'constant'")
        self.stats.calib = 1.0
        self.data = x
        return self

    def filter(self, type: str, *, freq: float | None = None, freqmin: float | None = None,
               freqmax: float | None = None, corners: int = 4, zerophase: bool = True) -> Trace:
        """Butterworth filter in place (second-order sections, scipy.signal).

        Parameters
        ----------
        type : {"bandpass", "highpass", "lowpass"}
        freq : float
            Corner frequency in Hz for high/lowpass.
        freqmin, freqmax : float
            Corners in Hz for bandpass.
        corners : int
            Filter order.
        zerophase : bool
            Filter forwards and backwards (``sosfiltfilt``), doubling the order and removing the
            phase shift.

        Examples
        --------
        >>> import numpy as np
        >>> fs = 1e6
        >>> t = np.arange(20000) / fs
        >>> tr = Trace(np.sin(2e3 * np.pi * t) + np.sin(4e5 * np.pi * t), sampling_rate=fs)
        >>> out = tr.filter("highpass", freq=5e4).data
        >>> bool(np.allclose(out[5000:15000], np.sin(4e5 * np.pi * t)[5000:15000], atol=1e-3))
        True
        """
        from scipy import signal

        nyq = 0.5 * self.stats.sampling_rate
        if type == "bandpass":
            if freqmin is None or freqmax is None:
                raise ParameterError("freqmin/freqmax", (freqmin, freqmax), "bandpass needs both")
            if not 0 < freqmin < freqmax < nyq:
                raise ParameterError("freqmin/freqmax", (freqmin, freqmax),
                                     f"need 0 < freqmin < freqmax < Nyquist ({nyq:g} Hz)")
            wn: Any = (freqmin / nyq, freqmax / nyq)
        elif type in ("highpass", "lowpass"):
            if freq is None or not 0 < freq < nyq:
                raise ParameterError("freq", freq, f"need 0 < freq < Nyquist ({nyq:g} Hz)")
            wn = freq / nyq
        else:
            raise ParameterError("type", type, "must be 'bandpass', 'highpass' or 'lowpass'")
        sos = signal.butter(int(corners), wn, btype=type[:-4] if type != "bandpass" else "bandpass",
                            output="sos")
        x = self.scaled()
        y = signal.sosfiltfilt(sos, x) if zerophase else signal.sosfilt(sos, x)
        self.stats.calib = 1.0
        self.data = y
        return self

    def max(self) -> float:
        """Sample of largest absolute value, signed, in ``stats.units``."""
        if not len(self):
            raise ParameterError("data", "empty trace", "max() of an empty trace")
        x = self._data.astype(np.int64) if self._data.dtype.kind in "iu" else self._data
        i = int(np.argmax(np.abs(x)))  # int16 abs(-32768) would overflow
        return float(self._data[i]) * self.stats.calib

    # -- ObsPy boundary ------------------------------------------------------------------------
    def to_obspy(self):
        """An ``obspy.Trace`` (float64 in ``stats.units``; ObsPy's clock holds the start time).

        The aekit fields that ObsPy has no slot for travel in ``stats.aekit``.
        """
        import obspy

        st = self.stats
        head = {
            "sampling_rate": st.sampling_rate,
            "starttime": obspy.UTCDateTime(st.starttime, precision=9),
            "channel": st.channel[:3] if len(st.channel) <= 3 else "",
            "station": "" if len(st.channel) <= 3 else st.channel[:5],
        }
        tr = obspy.Trace(self.scaled().copy(), header=head)
        tr.stats.aekit = {k: v for k, v in st.to_dict().items()}
        return tr

    @classmethod
    def from_obspy(cls, tr) -> Trace:
        """Build from an ``obspy.Trace`` (reverses :meth:`to_obspy`)."""
        extra = dict(tr.stats.get("aekit", {}) or {})
        start = float(tr.stats.starttime.timestamp)
        delta = float(tr.stats.delta)
        if extra:
            fields = dict(extra)
            fields.pop("delta", None)
            fields["calib"] = 1.0  # to_obspy wrote data * calib: the samples are in units now
            out = cls(np.asarray(tr.data), **fields, delta=delta)
            # ObsPy's clock has ns resolution: restore the exact origin when it agrees with it
            if abs(out.stats.starttime - start) > 1e-9:
                out.stats.starttime = start
            return out
        channel = tr.id if tr.stats.network or tr.stats.station else tr.stats.channel
        calib = float(tr.stats.get("calib", 1.0) or 1.0)  # ObsPy: units = data * calib
        return cls(np.asarray(tr.data), delta=delta, starttime=start, channel=channel,
                   calib=calib)

    # -- plotting ------------------------------------------------------------------------------
    def plot(self, ax=None, **kwargs):
        """Plot the samples against time (µs/ms/s chosen by span) or step; returns the Axes."""
        from aekit.plot.traces import plot_trace

        return plot_trace(self, ax=ax, **kwargs)
