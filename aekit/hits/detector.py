"""Streaming AEwin-like hit detector: threshold, PDT, HDT, HLT and max duration.

Rules, in integer samples (``docs/theory_detect.md`` has the sources and the choices):

* A sample *crosses* when ``|x| >= threshold`` (symmetric, as vallenae's
  ``first_threshold_crossing``). Thresholds are compared in the raw units of the data
  (``threshold / calib``), exactly: no rounding of the samples.
* A hit starts at a crossing ``f`` when the detector is armed. A later crossing ``i`` belongs to
  the hit if ``i - last <= HDT`` (``last``: the hit's latest crossing); the hit ends at ``last``
  once ``HDT`` samples pass without a crossing.
* Max duration: a crossing with ``i - f > max_duration`` ends the hit (``cut`` is True) and starts
  the next hit at ``i`` at once (no lockout), as AEwin does on continuous signals. So
  ``duration <= max_duration`` always.
* PDT (AEwin): the *peak* is the first sample of largest ``|x|``, but a larger value at ``i``
  replaces the current peak ``p`` only if ``i - p <= PDT``: every new peak restarts the PDT
  timer, and once PDT passes without a larger value the peak is frozen. The PDT peak defines
  the rise time and counts to peak. The **amplitude is the largest ``|x|`` of the whole hit,
  whatever the PDT** (as the AEwin hardware reports AMP: ``docs/theory_detect.md``, section
  "PDT"). No PDT (``None``, Vallen): the peak is the maximum of the hit.
* HLT: after a hit that ended normally, no hit may start for HLT samples. ``hlt_origin="hdt"``
  (default; AEwin/jove1): counted from the end of the HDT window, so the next hit may start at
  ``last + HDT + HLT + 1``. ``hlt_origin="last"`` (r4w): counted from the last crossing, next
  start ``last + max(HDT, HLT) + 1``. Crossings inside the lockout are ignored.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import mmap
import os
import threading
import warnings
from typing import Any

import numpy as np

import pandas as pd

from aekit.catalogue import COLUMNS, Catalogue, default_energy_kind, make_catalogue
from aekit.errors import ParameterError
from aekit.hits import _kernels as K
from aekit.hits.features import (EU, db_reference_for, parse_threshold, parse_time,
                                 spectral_rows, to_float, to_int)

__all__ = ["HitDetector", "detect", "HIT_COLUMNS"]

#: Columns of a detected catalogue, in order (``cut``: ended by max duration).
HIT_COLUMNS = ("time", "step", "channel", "amplitude", "amplitude_db", "rise_time", "duration",
               "counts", "counts_to_peak", "energy", "signal_strength", "rms", "asl",
               "frequency_avg", "frequency_peak", "frequency_centroid", "magnitude", "cut",
               "saturated")

_BLOCK = 512            # samples per scan block
_OUT_CAP = 4096         # hits per kernel call before it returns to empty its buffer
_DEFAULT_CHUNK = 1 << 23
_SPECTRUM_BATCH = 1 << 16   # float64 elements per batched FFT call (512 KiB: the rows stay in L2)
_INT_KINDS = "i"
_DC_EPS = 64 * np.finfo(np.float64).eps   # AC below this fraction of the peak: pure DC

_pool_lock = threading.Lock()
_pool: cf.ThreadPoolExecutor | None = None


def _scan_pool() -> cf.ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = cf.ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 1),
                                          thread_name_prefix="aekit-scan")
        return _pool


def _n_threads(threads: int | None) -> int:
    if threads is None:
        return max(os.cpu_count() or 1, 1)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ParameterError("threads", threads, "must be a positive integer or None (all cores)")
    return int(threads)


class HitDetector:
    """AEwin-like hit detector that keeps its state between chunks of one channel.

    Feed consecutive chunks with :meth:`feed`, which returns the hits that are finished; call
    :meth:`flush` at the end for the hit still open. Any chunking gives the same hits, feature for
    feature, as the whole array at once.

    Parameters
    ----------
    threshold : float or str
        In calibrated trace units, or ``"45dB"`` (dB re ``db_reference`` at the preamp input,
        using ``gain_db``), or e.g. ``"100uV"``.
    sampling_rate : float
        Samples (or DEM steps) per second.
    hdt : float or str
        Hit definition time (Vallen: DDT): seconds, ``"800us"`` or ``"20 samples"``. > 0.
    pdt : float, str or None
        Peak definition time; ``None`` (default): the peak is the hit's maximum.
    hlt : float or str
        Hit lockout time (Vallen: RAT), default 0. See ``hlt_origin``.
    max_duration : float, str or None
        Longest hit; ``None``: unlimited. Must not be shorter than ``hdt``.
    hlt_origin : {"hdt", "last"}
        Whether HLT counts from the end of the HDT window (AEwin, default) or from the last
        crossing.
    units : str
        Trace units (``"V"``, ``"m/s"``); ``"V"`` makes dB and eu the defaults.
    calib : float
        Units per raw count (for integer ADC data; samples are used as ``x * calib``).
    gain_db : float
        Gain (dB) still contained in the samples (``stats.gain_db``): every feature is referred
        to the preamp input, i.e. amplitude, rms and signal strength are divided by
        ``10**(gain_db/20)``, energy by ``10**(gain_db/10)``, and amplitude_db/asl are dB at the
        input; a dB threshold is converted to the samples' level (``+ gain_db``).
    db_reference : float, optional
        The 0 dB amplitude, default 1e-6 for volts (dB(AE)), else 1 trace unit.
    energy_scale : float, optional
        Factor on ``sum(x^2) dt``: default 1e14 for volts (Vallen eu, 1 eu = 1e-14 V^2 s), else
        1; e.g. ``m / (2 * delta)`` for a DEM particle velocity gives the kinetic energy in J
        summed over the hit's steps (``sum(v^2) dt * m / (2 dt)``, the paper's PVBM energy, as
        :func:`dem.pvbm.analyse` gives it with ``PVBMPreset(energy="sum")``; its default energy
        is the kinetic energy delivered to the particle, see docs/theory_mtm.md §2.4).
    energy_unit : str, optional
        Unit string stored in ``attrs["units"]["energy"]`` (default "eu", or units^2 s [x scale]).
    channel : str
        Channel id for the ``channel`` column.
    start_index : int
        Index of the first fed sample on the recording's counter (``stats.start_index``).
    origin_time : float
        Time of index 0 (``stats.origin_time``), s.
    keep_waveforms : bool
        Keep each hit's samples (``pretrigger`` before the first crossing to the last crossing)
        as a :class:`aekit.core.Trace` in an object column ``waveform``.
    pretrigger : float or str
        Pretrigger of kept waveforms (default ``"256 samples"``, the AEwin default).
        The samples of the open hit are retained between chunks (for its spectrum and
        waveform), so without ``max_duration`` a signal that never falls below the threshold
        keeps growing that buffer; give ``max_duration`` for continuous signals.
    mask_nonfinite : bool
        ``False`` (default): a NaN or infinite sample raises :class:`ParameterError` naming the
        channel and sample index. ``True``: such samples count as 0 (never a crossing, nothing to
        the sums, 0 in spectra and waveforms); how many is in ``attrs["settings"]``.
    spectra : bool
        Compute frequency_peak / frequency_centroid (one FFT per hit, of the hit minus its mean);
        ``False`` leaves NaN.
    spectrum_window : float, str or None
        Spectra from at most this much of each hit, from its first crossing (``"1024 samples"``,
        ``"1ms"``); ``None`` (default): the whole hit. A bound keeps the cost per hit and the
        samples kept of an open hit bounded on dense signals, as AEwin's FFT features come from
        the fixed-length waveform record; with ``"1024 samples"`` or ``"4096 samples"``
        detection with all features stays within 4x ``np.max`` on one core on a dense signal of
        long hits (2.5x and 3.5x with 50,000-sample hits; not with many short hits, where each
        hit's FFT costs more than the bound: ``docs/performance.md``). The
        default stays the exact whole-hit spectrum: a window of ``W`` samples resolves only
        ``fs / W`` and sees only the start of the hit, so a narrow line that the whole hit
        resolves can drown in a broad band (33 % in peak frequency on a dense bearing-like
        signal at 1024-4096 samples; ``docs/accuracy.md`` §1.3-1.4 and its block "Hit detector
        spectra within 4x np.max" give the errors, on real Vallen and AEwin hits too).
    full_scale : float or None
        Largest magnitude the ADC can record, in the raw units of the samples (before ``calib``);
        a hit with a sample at or beyond it is flagged in the ``saturated`` column (clipped).
        Default: ``stats.full_scale`` for :meth:`for_trace`, else the dtype's limit for integer
        samples (32767 for int16) and none (never flagged) for floats. A threshold above it
        warns (no hit could be detected).
    centroid : {"magnitude", "power"}
        Weights of the frequency centroid.
    threads : int or None
        Threads for the block scan of each chunk (``None``: all cores).
    axis : str
        ``"time"`` or ``"step"`` (copied into kept waveforms).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.zeros(100); x[10] = 1.0; x[12] = -0.8; x[60] = 0.9
    >>> det = HitDetector(0.5, sampling_rate=1e6, hdt="5us", units="V")
    >>> a = det.feed(x[:55])            # the first hit is finished by sample 18
    >>> b = det.feed(x[55:])            # the second hit ends at sample 66
    >>> c = det.flush()                 # nothing left open
    >>> a.step.tolist(), b.step.tolist(), len(c)
    ([10], [60], 0)
    >>> float(a.duration.iloc[0]), int(a.counts.iloc[0])
    (2e-06, 1)
    """

    def __init__(self, threshold: float | str, *, sampling_rate: float,
                 hdt: float | str, pdt: float | str | None = None, hlt: float | str = 0.0,
                 max_duration: float | str | None = None, hlt_origin: str = "hdt",
                 units: str = "V", calib: float = 1.0, gain_db: float = 0.0,
                 db_reference: float | None = None, energy_scale: float | None = None,
                 energy_unit: str | None = None, channel: str = "0", start_index: int = 0,
                 origin_time: float = 0.0, keep_waveforms: bool = False,
                 pretrigger: float | str = "256 samples", mask_nonfinite: bool = False,
                 spectra: bool = True, centroid: str = "magnitude", threads: int | None = 1,
                 axis: str = "time", source_file: str | None = None,
                 spectrum_window: float | str | None = None, full_scale: float | None = None):
        fs = to_float("sampling_rate", sampling_rate)
        if not (fs > 0 and math.isfinite(fs)):
            raise ParameterError("sampling_rate", sampling_rate, "must be a positive rate in Hz")
        calib = to_float("calib", calib)
        if not (calib > 0 and math.isfinite(calib)):
            raise ParameterError("calib", calib, "must be a finite, positive factor (a negative "
                                                 "one would swap the polarity of the counts)")
        self.sampling_rate = fs
        self.delta = 1.0 / fs
        self.units = str(units or "")
        self.calib = calib
        self.gain_db = to_float("gain_db", gain_db)
        if not math.isfinite(self.gain_db):
            raise ParameterError("gain_db", gain_db, "must be finite")
        self.db_reference = db_reference_for(self.units, db_reference)
        self.threshold = parse_threshold(threshold, units=self.units, gain_db=self.gain_db,
                                         db_reference=db_reference)
        self.hdt_s, self.hdt = parse_time(hdt, "hdt", fs)
        if self.hdt < 1:
            raise ParameterError("hdt", hdt, f"must be at least one sample ({self.delta:g} s)")
        self.pdt_s, self.pdt = parse_time(pdt, "pdt", fs, allow_none=True)
        self.hlt_s, self.hlt = parse_time(hlt, "hlt", fs)
        self.max_duration_s, self.max_duration = parse_time(max_duration, "max_duration", fs,
                                                            allow_none=True)
        if self.max_duration is not None and self.hdt > self.max_duration:
            raise ParameterError("hdt", hdt, f"is longer than max_duration ({max_duration!r})")
        if hlt_origin not in ("hdt", "last"):
            raise ParameterError("hlt_origin", hlt_origin, "must be 'hdt' or 'last'")
        self.hlt_origin = hlt_origin
        self.pretrigger_s, self.pretrigger = parse_time(pretrigger, "pretrigger", fs)
        self.spectrum_window_s, self.spectrum_window = parse_time(
            spectrum_window, "spectrum_window", fs, allow_none=True)
        if self.spectrum_window is not None and self.spectrum_window < 1:
            raise ParameterError("spectrum_window", spectrum_window, "must be at least one sample")
        if full_scale is not None:
            full_scale = to_float("full_scale", full_scale)
            if not (full_scale > 0):
                raise ParameterError("full_scale", full_scale, "must be a positive level")
        self.full_scale = full_scale
        if full_scale is not None and math.isfinite(full_scale) and \
                self.threshold / calib > full_scale:
            warnings.warn(f"channel {channel!r}: threshold {self.threshold:g} {self.units} is "
                          f"above the full scale of the samples ({full_scale * calib:g} "
                          f"{self.units}); no hit can be detected", UserWarning, stacklevel=2)
        if centroid not in ("magnitude", "power"):
            raise ParameterError("centroid", centroid, "must be 'magnitude' or 'power'")
        self.centroid = centroid
        if energy_scale is None:
            self.energy_scale = 1.0 / EU if self.units == "V" else 1.0
            default_unit = "eu" if self.units == "V" else f"({self.units or 'unit'})^2 s"
        else:
            self.energy_scale = to_float("energy_scale", energy_scale)
            if not (self.energy_scale > 0 and math.isfinite(self.energy_scale)):
                raise ParameterError("energy_scale", energy_scale, "must be a positive factor")
            default_unit = f"{self.energy_scale:g} x ({self.units or 'unit'})^2 s"
        self.energy_unit = energy_unit or default_unit
        self.channel = str(channel)
        self.start_index = to_int("start_index", start_index)
        self.origin_time = to_float("origin_time", origin_time)
        if not math.isfinite(self.origin_time):
            raise ParameterError("origin_time", origin_time, "must be finite")
        self.keep_waveforms = bool(keep_waveforms)
        self.mask_nonfinite = bool(mask_nonfinite)
        self.spectra = bool(spectra)
        self.threads = _n_threads(threads)
        self.axis = axis
        self.source_file = source_file

        gap = (self.hdt + self.hlt + 1) if hlt_origin == "hdt" else (max(self.hdt, self.hlt) + 1)
        # in-hit units of at most HDT samples (so no gap inside a unit can end the hit), whole
        # groups of lanes where possible
        unit = min(_BLOCK, self.hdt)
        if unit > 2 * K.LANES:
            unit -= unit % K.LANES
        self._par = np.array([self.hdt, -1 if self.pdt is None else self.pdt, gap,
                              -1 if self.max_duration is None else self.max_duration,
                              1 if self.mask_nonfinite else 0, unit,
                              self.start_index % K.LANES], dtype=np.int64)
        self._st = np.zeros(K.ST_SIZE, dtype=np.int64)
        self._key_dtype: np.dtype | None = None    # the dtype of the keys in _st
        self._sf = np.zeros(K.SF_SIZE, dtype=np.float64)
        self._lanes = np.zeros((K.LANE_ROWS, K.LANES), dtype=np.float64)
        self._rows = np.zeros(0)          # spectrum rows, reused from call to call
        self._spec = np.zeros(0, dtype=np.complex128)   # their spectra, reused too
        self._scratch = np.zeros((3, K.LANES))
        # output buffers: np.empty (not zeros) so that a detector costs no page faults up front
        # (a Stream of many short traces builds one per trace)
        self._out_i = np.empty((_OUT_CAP, K.OI_SIZE), dtype=np.int64)
        self._out_f = np.empty((_OUT_CAP, K.OF_SIZE), dtype=np.float64)
        self._g = 0                       # samples consumed so far
        # retained raw samples of the open hit (and the pretrigger) as float64: global range
        # [_tb_start, _tb_start + _tb_len) at _tb[_tb_head:]; grown by doubling and compacted,
        # so keeping the tail costs amortised O(1) per sample whatever the chunk size
        self._tb = np.zeros(0, dtype=np.float64)
        self._tb_head = 0
        self._tb_len = 0
        self._tb_start = 0
        self._need_tail = self.spectra or self.keep_waveforms
        self._sat_cache: dict[np.dtype, float] = {}
        self._empty: dict[str, np.ndarray] | None = None
        self._broken = False
        self._flushed = False

    # -- construction from a trace --------------------------------------------------------------
    @classmethod
    def for_trace(cls, trace, threshold: float | str, **kwargs: Any) -> HitDetector:
        """A detector set up from a trace's stats (rate, units, calib, gain, channel, indices).

        Examples
        --------
        >>> import numpy as np
        >>> from aekit.core import Trace
        >>> tr = Trace(np.zeros(10, np.int16), sampling_rate=5e6, units="V", calib=3e-6,
        ...            gain_db=34, channel="2", start_index=500)
        >>> det = HitDetector.for_trace(tr, "40dB", hdt="250us")
        >>> det.channel, det.hdt, round(det.threshold, 6)
        ('2', 1250, 0.005012)
        """
        s = trace.stats
        opts = dict(sampling_rate=s.sampling_rate, units=s.units or "", calib=s.calib,
                    gain_db=s.gain_db, channel=s.channel, start_index=s.start_index,
                    origin_time=s.origin_time, axis=s.axis, source_file=s.get("source_file"))
        if s.get("full_scale") is not None:
            opts["full_scale"] = s.get("full_scale")
        opts.update(kwargs)
        return cls(threshold, **opts)

    # -- helpers ---------------------------------------------------------------------------------
    def _native(self, chunk: Any) -> np.ndarray:
        x = np.asarray(chunk)
        if x.ndim != 1:
            raise ParameterError("chunk", f"array of shape {x.shape}", "must be 1-D samples")
        if x.dtype.kind not in "fi" or x.dtype.itemsize not in (2, 4, 8) or \
                (x.dtype.kind == "f" and x.dtype.itemsize == 2):
            if x.dtype.kind not in "iufb":
                raise ParameterError("chunk", f"dtype {x.dtype}", "samples must be numbers")
            x = x.astype(np.float64)   # uncommon dtypes: this chunk only
        if not x.dtype.isnative:
            x = x.astype(x.dtype.newbyteorder("="))
        return np.ascontiguousarray(x)

    def _thresholds(self, dtype: np.dtype):
        thr = self.threshold / abs(self.calib)
        if dtype.kind == "f":
            t = np.dtype(dtype).type(thr)
            if float(t) < thr:
                t = np.nextafter(t, np.dtype(dtype).type(np.inf))
            return t, -t
        hi = math.ceil(thr)
        hi = min(hi, 1 << 62)
        return np.int64(hi), np.int64(-hi)

    def _scan(self, x: np.ndarray, hi) -> np.ndarray:
        nb = (x.size + _BLOCK - 1) // _BLOCK
        flags = np.empty(nb, dtype=np.uint8)
        if x.dtype == np.float32:
            xv, args, fn = x.view(np.uint32), (np.uint32(np.float32(hi).view(np.uint32)),), \
                K.scan_bits32
        elif x.dtype == np.float64:
            xv, args, fn = x.view(np.uint64), (np.uint64(np.float64(hi).view(np.uint64)),), \
                K.scan_bits64
        else:
            xv, args, fn = x, (np.int64(hi), np.int64(-hi)), K.scan_int
        nt = min(self.threads, max(nb // 256, 1))
        if nt <= 1:
            # one thread: the state machine flags each block when it needs the flag (outside a
            # hit only; inside one it reads the samples anyway), so dense data is read once
            flags.fill(2)
        else:
            edges = np.linspace(0, nb, nt + 1).astype(np.int64)
            futs = [_scan_pool().submit(fn, xv, *args, flags, _BLOCK, int(edges[k]),
                                        int(edges[k + 1])) for k in range(nt)]
            for f in futs:
                f.result()
        return flags

    def _gather(self, gs: int, ge: int, x: np.ndarray, g0: int) -> np.ndarray:
        """Calibrated float64 samples of global range [gs, ge) from the tail and the chunk."""
        out = np.zeros(ge - gs, dtype=np.float64)
        ts, tn = self._tb_start, self._tb_len
        a, b = max(gs, ts), min(ge, ts + tn)
        if a < b:
            h = self._tb_head + a - ts
            out[a - gs:b - gs] = self._tb[h:h + b - a]
        a, b = max(gs, g0), min(ge, g0 + x.size)
        if a < b:
            out[a - gs:b - gs] = x[a - g0:b - g0]
        if self.calib != 1.0:
            out *= self.calib
        if self.mask_nonfinite:
            out[~np.isfinite(out)] = 0.0
        return out

    def _update_tail(self, x: np.ndarray, g0: int) -> None:
        if not self._need_tail:
            return
        end = g0 + x.size
        in_hit = bool(self._st[K.ST_IN_HIT])
        first = int(self._st[K.ST_FIRST])
        keep = first if in_hit else end
        limit = end
        if self.keep_waveforms:
            keep -= self.pretrigger
        elif in_hit and self.spectrum_window is not None:
            limit = min(end, first + self.spectrum_window)   # only the spectral window is needed
        keep = max(keep, 0)
        # drop what is no longer needed from the front
        ts, tn = self._tb_start, self._tb_len
        if keep >= ts + tn:
            self._tb_head, self._tb_len, self._tb_start = 0, 0, keep
        elif keep > ts:
            self._tb_head += keep - ts
            self._tb_len -= keep - ts
            self._tb_start = keep
        a = max(keep, g0)
        if limit <= a:
            return
        if self._tb_len and self._tb_start + self._tb_len != a:
            self._tb_head, self._tb_len = 0, 0     # not adjacent (cannot happen): restart
        if not self._tb_len:
            self._tb_head, self._tb_start = 0, a
        need = limit - a
        cap = self._tb.size
        if self._tb_head + self._tb_len + need > cap:
            if self._tb_len + need <= cap // 2:        # compact in place
                self._tb[:self._tb_len] = self._tb[self._tb_head:self._tb_head + self._tb_len]
            else:                                      # grow by doubling
                new = np.empty(max(2 * cap, self._tb_len + need, 1024), dtype=np.float64)
                new[:self._tb_len] = self._tb[self._tb_head:self._tb_head + self._tb_len]
                self._tb = new
            self._tb_head = 0
        h = self._tb_head + self._tb_len
        self._tb[h:h + need] = x[a - g0:limit - g0]
        self._tb_len += need

    def _catalogue(self, cols: dict[str, np.ndarray]) -> Catalogue:
        return _fast_catalogue(cols, units=self._units(),
                               settings={"channels": {self.channel: self.settings()}},
                               files=[self.source_file] if self.source_file else None)

    # -- public ----------------------------------------------------------------------------------
    def feed(self, chunk: Any) -> Catalogue:
        """Process the next chunk of samples; return the hits finished in it (maybe none).

        Parameters
        ----------
        chunk : array_like
            1-D raw samples (float32/float64, or integer counts scaled by ``calib``), continuing
            the previous chunk. The dtype may differ from chunk to chunk.

        Returns
        -------
        Catalogue
            Hits whose end was decided in this chunk.
        """
        cols = self._feed_cols(chunk)
        if cols is None:
            return self._empty_catalogue()
        return self._catalogue(cols)

    def _empty_catalogue(self) -> Catalogue:
        """An empty catalogue of this detector: built once, then copied (building a Catalogue
        costs milliseconds, which small feeds that finish no hit should not pay)."""
        if self._empty is None:
            self._empty = self._columns(np.zeros((0, K.OI_SIZE), np.int64),
                                        np.zeros((0, K.OF_SIZE)), [])
        return self._catalogue(self._empty)

    def _feed_cols(self, chunk: Any) -> dict[str, np.ndarray] | None:
        if self._broken:
            raise ParameterError("HitDetector", "broken", "stopped by a bad sample; make a new one")
        if self._flushed:
            raise ParameterError("HitDetector", "flushed", "flush() was called; make a new one")
        x = self._native(chunk)
        if x.size == 0:
            return self._columns(np.zeros((0, K.OI_SIZE), np.int64), np.zeros((0, K.OF_SIZE)), [])
        g0 = self._g
        if self._key_dtype is None or x.dtype != self._key_dtype:   # (dtype == None is float64)
            if self._key_dtype is not None and self._st[K.ST_IN_HIT]:
                # the open hit's peak and maximum keys are the last chunk's dtype's: put them
                # on this one's scale, as lower bounds (the kernel compares |x| as float64
                # wherever a key says a sample may be larger)
                self._st[K.ST_PVK] = _key_below(float(self._sf[K.SF_PEAK]), x.dtype)
                self._st[K.ST_AMK] = _key_below(float(self._sf[K.SF_AMAX]), x.dtype)
            self._key_dtype = x.dtype
        hi, lo = self._thresholds(x.dtype)
        flags = self._scan(x, hi)
        sat = self._saturation(x.dtype)
        xk, isint, kmask, hik, infk = _keys(x, hi)
        ints, flts = [], []
        pos = 0
        while True:
            n_out, status, pos = K.process_chunk(x, xk, isint, kmask, hik, infk, flags, _BLOCK,
                                                 g0, pos, self._par, hi, lo, sat, self._st,
                                                 self._sf, self._lanes, self._out_i,
                                                 self._out_f)
            if n_out:
                ints.append(self._out_i[:n_out].copy())
                flts.append(self._out_f[:n_out].copy())
            if status == K.STATUS_DONE:
                break
            if status == K.STATUS_NONFINITE:
                self._broken = True
                raise ParameterError(
                    "data", float(x[pos]),
                    f"non-finite sample on channel {self.channel!r} at sample index "
                    f"{self.start_index + g0 + pos} (use mask_nonfinite=True to mask such "
                    "samples)")
        if not ints:
            self._g = g0 + x.size
            self._update_tail(x, g0)
            return None      # nothing finished: no columns to build (cheap small feeds)
        oi = np.concatenate(ints)
        of = np.concatenate(flts)
        waves, spec = self._waveforms(oi, x, g0)
        self._g = g0 + x.size
        self._update_tail(x, g0)
        return self._columns(oi, of, waves, spec)

    def _saturation(self, dtype: np.dtype) -> float:
        """Full scale in raw units for this dtype (``inf``: unknown, nothing is flagged)."""
        v = self._sat_cache.get(dtype)
        if v is None:
            if self.full_scale is not None:
                v = float(self.full_scale)
            elif dtype.kind == "i":
                info = np.iinfo(dtype)
                v = float(info.max)          # a clipped sample reads +max or -max-1
                if self.threshold / self.calib > -float(info.min):
                    warnings.warn(f"channel {self.channel!r}: threshold {self.threshold:g} "
                                  f"{self.units} is above the full scale of {dtype} samples "
                                  f"({v * self.calib:g} {self.units}); no hit can be detected",
                                  UserWarning, stacklevel=4)
            else:
                v = math.inf
            self._sat_cache[dtype] = v
        return v

    def flush(self) -> Catalogue:
        """End of the data: return the hit still open (if any) and close the detector."""
        cols = self._flush_cols()
        if cols is None:
            return self._empty_catalogue()
        return self._catalogue(cols)

    def _flush_cols(self) -> dict[str, np.ndarray] | None:
        if self._flushed:
            return None
        self._flushed = True
        st, sf = self._st, self._sf
        if not st[K.ST_IN_HIT]:
            self._tb, self._tb_len = np.zeros(0), 0
            return None
        oi = np.array([[st[K.ST_FIRST], st[K.ST_LAST], st[K.ST_PEAK], st[K.ST_COUNTS],
                        st[K.ST_CTP], 0, st[K.ST_SAT]]], dtype=np.int64)
        of = np.array([[sf[K.SF_PEAK], sf[K.SF_S2_LAST], sf[K.SF_S1_LAST], sf[K.SF_AMAX]]])
        st[K.ST_IN_HIT] = 0
        waves, spec = self._waveforms(oi, np.zeros(0), self._g)
        self._tb, self._tb_len, self._rows = np.zeros(0), 0, np.zeros(0)
        self._spec = np.zeros(0, dtype=np.complex128)
        return self._columns(oi, of, waves, spec)

    @property
    def n_masked(self) -> int:
        """Number of non-finite samples masked so far (``mask_nonfinite=True``)."""
        return int(self._st[K.ST_MASKED])

    @property
    def _pieces(self) -> list[tuple[int, np.ndarray]]:
        """The retained tail as ``[(global start, raw samples)]`` (one piece now; kept for
        benchmarks/stability_long.py, which measures its size)."""
        if not self._tb_len:
            return []
        return [(self._tb_start, self._tb[self._tb_head:self._tb_head + self._tb_len])]

    @property
    def samples_seen(self) -> int:
        """Number of samples fed so far."""
        return self._g

    def settings(self) -> dict[str, Any]:
        """The detector parameters, in seconds and in samples (stored in ``attrs``)."""
        return {
            "detector": "aekit.hits AEwin-like (threshold/PDT/HDT/HLT/max duration)",
            "threshold": self.threshold,
            "threshold_db": 20 * math.log10(self.threshold / self.db_reference) - self.gain_db,
            "threshold_raw": self.threshold / abs(self.calib),
            "units": self.units,
            "db_reference": self.db_reference,
            "gain_db": self.gain_db,
            "calib": self.calib,
            "sampling_rate": self.sampling_rate,
            "hdt_s": self.hdt_s, "hdt_samples": self.hdt,
            "pdt_s": self.pdt_s, "pdt_samples": self.pdt,
            "hlt_s": self.hlt_s, "hlt_samples": self.hlt,
            "hlt_origin": self.hlt_origin,
            "max_duration_s": self.max_duration_s, "max_duration_samples": self.max_duration,
            "pretrigger_s": self.pretrigger_s, "pretrigger_samples": self.pretrigger,
            "energy_scale": self.energy_scale,
            "counts": "positive crossings x[i] >= thr > x[i-1] within [first, last]",
            "spectrum": ("rfft of x - mean(x) over x[first..last]"
                         + ("" if self.spectrum_window is None else
                            f" (at most {self.spectrum_window} samples from first)")
                         + ", rectangular window, zero-padded to 2^k") if self.spectra else "off",
            "spectrum_window_samples": self.spectrum_window,
            "amplitude": "max |x| of the hit (PDT sets the peak of rise time and counts to "
                         "peak only)",
            "full_scale_raw": self.full_scale,
            "centroid": self.centroid,
            "mask_nonfinite": self.mask_nonfinite,
            "n_masked": self.n_masked,
        }

    # -- features --------------------------------------------------------------------------------
    def _waveforms(self, oi: np.ndarray, x: np.ndarray,
                   g0: int) -> tuple[list, tuple[np.ndarray, np.ndarray] | None]:
        """The kept waveforms (``keep_waveforms``) and the spectral features of the hits ``oi``,
        from the retained tail and the chunk ``x`` (global start ``g0``): called before the
        tail moves on."""
        if not self._need_tail or oi.shape[0] == 0:
            return [], None
        out = []
        if self.keep_waveforms:
            pre = self.pretrigger
            for f, l in zip(oi[:, K.OI_FIRST].tolist(), oi[:, K.OI_LAST].tolist()):
                gs = max(f - pre, 0)
                out.append((f - gs, self._gather(gs, l + 1, x, g0)))
        spec = self._spectra(oi, x, g0) if self.spectra else None
        return out, spec

    def _columns(self, oi: np.ndarray, of: np.ndarray, waves: list,
                 spec: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        n = oi.shape[0]
        dt = self.delta
        fs = self.sampling_rate
        ac = abs(self.calib)
        first = oi[:, K.OI_FIRST]
        last = oi[:, K.OI_LAST]
        npts = (last - first + 1).astype(np.float64)
        # every feature is referred to the preamp input: the gain still in the samples is taken
        # out of the linear features (amplitude, energy, signal strength, rms) and the dB ones
        g = ac * 10.0 ** (-self.gain_db / 20.0)
        amp = of[:, K.OF_AMAX] * g
        s2 = of[:, K.OF_S2] * (g * g)
        s1 = of[:, K.OF_S1] * g
        ref = self.db_reference
        with np.errstate(divide="ignore", invalid="ignore"):
            amp_db = 20.0 * np.log10(amp / ref)
            asl = 20.0 * np.log10(s1 / npts / ref)
            duration = (last - first) / fs
            counts = oi[:, K.OI_COUNTS]
            favg = np.where(duration > 0, counts / np.where(duration > 0, duration, 1.0), np.nan)
            rms = np.sqrt(s2 / npts)
        if spec is None:
            fpk = np.full(n, np.nan)
            fcg = np.full(n, np.nan)
        else:
            fpk, fcg = spec
        step = self.start_index + first
        cols: dict[str, Any] = {
            "time": self.origin_time + step * dt,
            "step": step,
            "channel": np.full(n, self.channel, dtype=object),
            "amplitude": amp,
            "amplitude_db": amp_db,
            "rise_time": (oi[:, K.OI_PEAK] - first) / fs,
            "duration": duration,
            "counts": counts,
            "counts_to_peak": oi[:, K.OI_CTP],
            "energy": s2 / fs * self.energy_scale,
            "signal_strength": s1 / fs,
            "rms": rms,
            "asl": asl,
            "frequency_avg": favg,
            "frequency_peak": fpk,
            "frequency_centroid": fcg,
            "magnitude": amp_db / 20.0,
            "cut": oi[:, K.OI_CUT].astype(bool),
            "saturated": oi[:, K.OI_SAT].astype(bool),
        }
        if self.keep_waveforms:
            from aekit.core import Trace

            traces = np.empty(n, dtype=object)
            for k, (off, w) in enumerate(waves):
                traces[k] = Trace(w, sampling_rate=self.sampling_rate, units=self.units,
                                  channel=self.channel, gain_db=self.gain_db, axis=self.axis,
                                  start_index=int(step[k]) - off, origin_time=self.origin_time,
                                  pretrigger=off, source_file=self.source_file)
            cols["waveform"] = traces
        return cols

    def _spectra(self, oi: np.ndarray, x: np.ndarray, g0: int) -> tuple[np.ndarray, np.ndarray]:
        """Peak/centroid frequency of each hit, FFTs batched by padded length.

        The rows are filled by one kernel straight from the retained tail and the chunk (raw
        units: frequencies do not depend on the scale), each row by itself, so a hit's result
        does not depend on which other hits share the call.
        """
        n = oi.shape[0]
        fpk = np.full(n, np.nan)
        fcg = np.full(n, np.nan)
        first = oi[:, K.OI_FIRST]
        lens = oi[:, K.OI_LAST] - first + 1
        if self.spectrum_window is not None:
            lens = np.minimum(lens, self.spectrum_window)
        # next_pow2 of every length at once: 2**bit_length(m - 1), the exponent of frexp (exact
        # for lengths below 2**53)
        nffts = np.left_shift(np.int64(1), np.frexp((lens - 1).astype(np.float64))[1]
                              .astype(np.int64))
        tb = self._tb[self._tb_head:self._tb_head + self._tb_len]
        for nfft in np.unique(nffts).tolist():
            idx = np.nonzero(nffts == nfft)[0]
            per = max(1, _SPECTRUM_BATCH // nfft)
            for b0 in range(0, idx.size, per):
                sel = idx[b0:b0 + per]
                if self._rows.size < sel.size * nfft:      # reused: no page faults per call
                    self._rows = np.empty(max(sel.size * nfft, 2 * self._rows.size))
                rows = self._rows[:sel.size * nfft].reshape(sel.size, nfft)
                dc = np.zeros(sel.size, dtype=np.bool_)
                # an AE sensor passes no DC: each hit's mean is removed before the FFT, and a
                # window that is nothing but DC (up to the rounding of its mean) has no spectrum
                K.fill_spectrum_rows(rows, x, g0, tb, self._tb_start, first[sel], lens[sel],
                                     _DC_EPS, dc, self._scratch)
                nb = sel.size * (nfft // 2 + 1)
                if self._spec.size < nb:
                    self._spec = np.empty(max(nb, 2 * self._spec.size), dtype=np.complex128)
                fp, fc = spectral_rows(rows, self.sampling_rate, self.centroid, self._spec)
                fp[dc] = np.nan
                fc[dc] = np.nan
                fpk[sel], fcg[sel] = fp, fc
        return fpk, fcg

    def _units(self) -> dict[str, str]:
        u = self.units or "unit"
        db = "dB(AE)" if self.units == "V" and self.db_reference == 1e-6 else \
            f"dB re {self.db_reference:g} {u}"
        return {"amplitude": u, "amplitude_db": db, "asl": db, "energy": self.energy_unit,
                "signal_strength": f"{u} s", "rms": u}



def _keys(x: np.ndarray, hi):
    """The magnitude-key view of a chunk and its constants (see ``_kernels.key_of``)."""
    if x.dtype == np.float32:
        return (x.view(np.int32), False, np.int32(0x7FFFFFFF),
                np.int32(np.float32(hi).view(np.int32)), np.int64(0x7F800000))
    if x.dtype == np.float64:
        return (x.view(np.int64), False, np.int64(0x7FFFFFFFFFFFFFFF),
                np.int64(np.float64(hi).view(np.int64)), np.int64(0x7FF0000000000000))
    return x, True, np.int64(-1), np.int64(hi), np.int64(1 << 62)


def _key_below(v: float, dtype: np.dtype) -> int:
    """The largest magnitude key of ``dtype`` whose value is at most ``v >= 0`` (see
    :func:`_keys`)."""
    if dtype == np.float32:
        f = np.float32(v)
        if float(f) > v:
            f = np.nextafter(f, np.float32(0))
        return int(np.array(f).view(np.int32)) & 0x7FFFFFFF
    if dtype == np.float64:
        return int(np.array(v).view(np.int64)) & 0x7FFFFFFFFFFFFFFF
    return int(math.floor(v))


# --- page release for memory-mapped input ------------------------------------------------------
def _find_mmap(arr: np.ndarray):
    """The ``mmap.mmap`` under ``arr`` if it is (a view of) a read-only or shared np.memmap."""
    b = arr
    for _ in range(32):
        if b is None:
            return None
        if isinstance(b, np.memmap):
            mm = getattr(b, "_mmap", None)
            if isinstance(mm, mmap.mmap) and getattr(b, "mode", "c") in ("r", "r+", "readonly",
                                                                            "readwrite"):
                return mm
            return None            # copy-on-write ('c'): dropping pages would lose edits
        b = getattr(b, "base", None)
    return None


def _release_pages(arr: np.ndarray, mm, i0: int, i1: int) -> None:
    """Drop the pages of ``arr[i0:i1]`` from this process (they are re-read if touched again)."""
    try:
        base = np.frombuffer(mm, dtype=np.uint8).ctypes.data
    except (TypeError, ValueError):
        return
    page = mmap.PAGESIZE
    a = arr.ctypes.data + i0 * arr.itemsize - base
    b = arr.ctypes.data + i1 * arr.itemsize - base
    a0 = (a // page) * page
    b0 = (b // page) * page
    if b0 > a0 and a0 >= 0:
        try:
            mm.madvise(mmap.MADV_DONTNEED, a0, b0 - a0)
        except (OSError, ValueError, AttributeError):
            pass


def _run_trace(det: HitDetector, data: np.ndarray, chunk_size: int, bar=None,
               stop: threading.Event | None = None) -> list[dict[str, np.ndarray]]:
    parts = []
    mm = _find_mmap(data)
    for i0 in range(0, data.size, chunk_size):
        if stop is not None and stop.is_set():
            return []
        i1 = min(i0 + chunk_size, data.size)
        cols = det._feed_cols(data[i0:i1])
        if cols is not None and cols["step"].size:
            parts.append(cols)
        if mm is not None:
            _release_pages(data, mm, i0, i1)
        if bar is not None:
            bar.update(i1 - i0)
    last = det._flush_cols()
    if last is not None and last["step"].size:
        parts.append(last)
    return parts


def _concat(parts: list[dict[str, np.ndarray]], settings: dict, units: dict, files: list[str],
            keep_waveforms: bool) -> Catalogue:
    if parts:
        cols = {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}
        if cols["time"].size > 1:      # several parts, or a batch of traces: time order
            order = np.lexsort((cols["channel"].astype(str), cols["time"]))
            if np.any(order != np.arange(order.size)):
                cols = {c: v[order] for c, v in cols.items()}
    else:
        cols = {c: np.zeros(0) for c in HIT_COLUMNS}
        for c in ("step", "counts", "counts_to_peak"):
            cols[c] = np.zeros(0, dtype=np.int64)
        cols["channel"] = np.zeros(0, dtype=object)
        cols["cut"] = np.zeros(0, dtype=bool)
        cols["saturated"] = np.zeros(0, dtype=bool)
        if keep_waveforms:
            cols["waveform"] = np.zeros(0, dtype=object)
    return _fast_catalogue(cols, units=units,
                           settings={"channels": settings, **_common(settings)}, files=files)


def _fast_catalogue(cols: dict[str, np.ndarray], *, units: dict, settings: dict,
                    files: list[str] | None) -> Catalogue:
    """``make_catalogue(cols, source="detected", ...)``, built in one DataFrame construction.

    The detector's columns already have their final dtypes except the nullable ``Int64`` and
    ``string`` ones, so each column is converted once and the frame built at once instead of
    column by column (which cost milliseconds per call: the fixed cost of a small ``detect``).
    ``tests/test_detect_hardening.py`` checks that the result equals :func:`make_catalogue`'s.
    """
    order = [c for c in COLUMNS if c in cols] + [c for c in cols if c not in COLUMNS]
    data = {}
    for c in order:
        v = cols[c]
        want = COLUMNS[c].dtype if c in COLUMNS else None
        if want is None or str(getattr(v, "dtype", "")) == want:
            data[c] = v
        elif want == "Int64":
            data[c] = pd.arrays.IntegerArray(np.asarray(v, dtype=np.int64),
                                             np.zeros(len(v), dtype=bool))
        else:
            data[c] = pd.array(v, dtype=want)
    cat = Catalogue(pd.DataFrame(data, copy=False))
    cat.attrs = {"source": "detected", "units": dict(units or {}),
                 "settings": dict(settings or {}), "files": [str(f) for f in (files or [])],
                 "energy_kind": default_energy_kind("detected", units)}
    return cat


def _common(settings: dict) -> dict:
    """Settings shared by all channels, lifted to the top level."""
    vals = list(settings.values())
    if not vals:
        return {}
    out = {}
    for k, v in vals[0].items():
        if k == "n_masked":
            continue
        if all(s.get(k) == v for s in vals[1:]):
            out[k] = v
    out["n_masked"] = sum(int(s.get("n_masked", 0)) for s in vals)
    return out


def detect(data: Any, threshold: float | str, *, hdt: float | str,
           pdt: float | str | None = None, hlt: float | str = 0.0,
           max_duration: float | str | None = None, hlt_origin: str = "hdt",
           energy_scale: float | None = None, energy_unit: str | None = None,
           db_reference: float | None = None, keep_waveforms: bool = False,
           pretrigger: float | str = "256 samples", mask_nonfinite: bool = False,
           spectra: bool = True, centroid: str = "magnitude", threads: int | None = None,
           sampling_rate: float | None = None, units: str = "V", channel: str = "0",
           calib: float = 1.0, gain_db: float = 0.0, chunk_size: int = _DEFAULT_CHUNK,
           progress: bool = False, spectrum_window: float | str | None = None,
           full_scale: float | None = None) -> Catalogue:
    """Detect AE hits (AEwin-like) in a Trace, a Stream or an array and compute their features.

    Parameters
    ----------
    data : Trace, Stream or array_like
        A Stream gives one catalogue with a ``channel`` column, channels in parallel. An array
        needs ``sampling_rate`` (and optionally ``units``, ``channel``, ``calib``, ``gain_db``).
        Integer data are used as raw counts times ``stats.calib``; nothing is converted to
        float64 as a whole (the kernel reads the native dtype in chunks). A ``np.memmap``
        is read chunk by chunk and its pages are released behind the detector.
    threshold : float or str
        Trace units, ``"45dB"`` (dB re 1 uV at the preamp input for volts, using
        ``stats.gain_db``) or ``"100uV"``. Per trace for a Stream (gains may differ).
    hdt, pdt, hlt, max_duration : float, str or None
        Timing parameters in seconds or as ``"800us"`` / ``"20 steps"`` (see
        :class:`HitDetector`).
    hlt_origin, energy_scale, energy_unit, db_reference, keep_waveforms, pretrigger,
    mask_nonfinite, spectra, centroid, spectrum_window, full_scale
        See :class:`HitDetector` (``full_scale`` in raw sample units; default per trace from
        ``stats.full_scale``, else the integer dtype's limit).
    threads : int or None
        Threads: channels in parallel for a Stream; blocks of each chunk scanned in parallel when
        there are fewer channels than threads. ``None``: all cores.
    sampling_rate, units, channel, calib, gain_db
        Only for array input.
    chunk_size : int
        Samples per chunk (memory use is bounded by about this many samples per channel).
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    Catalogue
        ``source="detected"``, one row per hit (columns :data:`HIT_COLUMNS`, plus ``waveform``
        with ``keep_waveforms``), sorted by time then channel; ``attrs["settings"]`` holds the
        parameters in seconds and samples.

    Examples
    --------
    >>> import numpy as np
    >>> fs = 1e6
    >>> t = np.arange(2000) / fs
    >>> x = np.where((t > 2e-4) & (t < 4e-4), 1e-3 * np.sin(2 * np.pi * 1e5 * t), 0.0)
    >>> cat = detect(x, "40dB", hdt="100us", sampling_rate=fs)    # 40 dB(AE) = 100 uV
    >>> len(cat), int(cat.step[0]), round(float(cat.amplitude_db[0]), 1)
    (1, 201, 59.6)
    >>> int(cat.counts[0]), round(float(cat.frequency_avg[0]) / 1e3)
    (20, 101)
    """
    from aekit.core import Stream, Trace

    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or \
            chunk_size < 1:
        raise ParameterError("chunk_size", chunk_size, "must be a positive number of samples")
    chunk_size = int(chunk_size)
    nthreads = _n_threads(threads)
    opts = dict(hdt=hdt, pdt=pdt, hlt=hlt, max_duration=max_duration, hlt_origin=hlt_origin,
                energy_scale=energy_scale, energy_unit=energy_unit, db_reference=db_reference,
                keep_waveforms=keep_waveforms, pretrigger=pretrigger,
                mask_nonfinite=mask_nonfinite, spectra=spectra, centroid=centroid,
                spectrum_window=spectrum_window)
    if full_scale is not None:
        opts["full_scale"] = full_scale
    if isinstance(data, Trace):
        traces = [data]
    elif isinstance(data, Stream):
        traces = list(data)
    elif isinstance(data, (list, tuple)) and data and all(isinstance(t, Trace) for t in data):
        traces = list(data)
    else:
        if sampling_rate is None:
            raise ParameterError("sampling_rate", None, "is required for array input")
        arr = data if isinstance(data, np.ndarray) else np.asarray(data)
        det = HitDetector(threshold, sampling_rate=sampling_rate, units=units, channel=channel,
                          calib=calib, gain_db=gain_db, threads=nthreads, **opts)
        parts = _run_trace(det, arr.reshape(-1) if arr.ndim == 0 else arr, chunk_size)
        return _concat(parts, {det.channel: det.settings()}, det._units(), [], keep_waveforms)

    per_thread = max(nthreads // max(len(traces), 1), 1)
    batched: list[tuple[HitDetector, list]] = []
    single = list(range(len(traces)))
    if not keep_waveforms and len(traces) > 1:
        batched, single = _batch_short_traces(traces, threshold, opts, chunk_size, nthreads)
    dets = [HitDetector.for_trace(traces[i], threshold, threads=per_thread, **opts)
            for i in single]
    straces = [traces[i] for i in single]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=sum(len(tr) for tr in traces), unit="sa", unit_scale=True,
                   desc="detect", leave=False)
    try:
        results = []
        for det, members in batched:
            results.append(_run_batch(det, members, chunk_size, bar))
        if len(straces) > 1 and nthreads > 1:
            lock = threading.Lock()

            class _Bar:
                def update(self, k):
                    if bar is not None:
                        with lock:
                            bar.update(k)

            stop = threading.Event()
            ex = cf.ThreadPoolExecutor(max_workers=min(nthreads, len(straces)),
                                       thread_name_prefix="aekit-detect")
            try:
                futs = [ex.submit(_run_trace, d, tr.data, chunk_size, _Bar(), stop)
                        for d, tr in zip(dets, straces)]
                results += [f.result() for f in futs]
            except BaseException:
                stop.set()             # Ctrl-C or an error: the workers stop at their next chunk
                raise
            finally:
                ex.shutdown(wait=True, cancel_futures=True)
        else:
            results += [_run_trace(d, tr.data, chunk_size, bar) for d, tr in zip(dets, straces)]
    finally:
        if bar is not None:
            bar.close()
    parts = [p for r in results for p in r]
    settings: dict[str, Any] = {}
    entries = [(d.channel, d) for d in dets]
    for det, members in batched:
        seen = set()
        for tr, _off in members:
            ch = tr.stats._d["channel"]
            if ch not in seen:     # one entry per channel of the batch
                seen.add(ch)
                entries.append((ch, det))
    done: dict[int, dict] = {}
    for ch, d in entries:
        key = ch
        k = 1
        while key in settings:       # several records of one channel
            k += 1
            key = f"{ch}#{k}"
        if id(d) in done:            # another channel of a batch: its masked count is counted once
            settings[key] = {**done[id(d)], "n_masked": 0}
        else:
            settings[key] = done[id(d)] = d.settings()
    all_dets = dets + [d for d, _ in batched]
    units = all_dets[0]._units() if all_dets else {}
    for d in all_dets[1:]:
        if d._units() != units:
            raise ParameterError(
                "data", f"channel {d.channel!r}",
                f"its feature units {d._units()} differ from channel {all_dets[0].channel!r}'s "
                f"{units}; one catalogue holds one set of units: detect them separately")
    files = sorted({str(f) for f in (tr.stats._d.get("source_file") for tr in traces) if f})
    return _concat(parts, settings, units, files, keep_waveforms)


#: Traces at most this long are batched (many short records cost what their samples cost).
_BATCH_MAX_TRACE = 1 << 16
#: Largest zero gap (samples) put between batched traces (HDT + HLT + 1).
_BATCH_MAX_GAP = 1 << 14


def _batch_short_traces(traces: list, threshold, opts: dict, chunk_size: int, nthreads: int):
    """Group short traces with identical detector settings into batches run by one detector.

    The traces of a batch are laid end to end with at least ``HDT + HLT + 1`` zero samples
    between them (each trace at an offset congruent to its ``start_index`` modulo
    ``_kernels.LANES``, so that its sums are added lane by lane exactly as when it is run
    alone):
    a zero never crosses the threshold, so every hit of a trace ends (HDT) and the lockout
    passes (HLT) inside the gap, and the next trace starts armed with no sample above the
    threshold before it, exactly as a fresh detector would. The hits are then mapped back to
    their trace (step, time, channel computed as for that trace). Returns ``(batches, rest)``:
    ``batches`` a list of ``(detector, [(trace, offset), ...])``, ``rest`` the indices of the
    traces run one by one (long ones, waveforms kept, odd dtypes).
    """
    groups: dict[tuple, list[int]] = {}
    # the fields straight from each Stats' dict (a Python loop over many traces: the attribute
    # protocol alone cost microseconds per trace)
    metas = [tr.stats._d for tr in traces]
    datas = [tr.data for tr in traces]
    for i, (d, x) in enumerate(zip(metas, datas)):
        if not isinstance(x, np.ndarray) or x.ndim != 1 or x.size > _BATCH_MAX_TRACE or \
                x.dtype.kind not in "fi" or not x.dtype.isnative or isinstance(x, np.memmap):
            continue
        key = (d["delta"], d.get("units") or "", d.get("calib"), d.get("gain_db"),
               d.get("full_scale"), d.get("axis"), x.dtype.str)
        groups.setdefault(key, []).append(i)
    batches = []
    batched: set[int] = set()
    lanes = K.LANES
    for idx in groups.values():
        if len(idx) < 2:
            continue
        tr0 = traces[idx[0]]
        det = HitDetector.for_trace(tr0, threshold, threads=nthreads, start_index=0,
                                    origin_time=0.0, **opts)
        gap = det.hdt + det.hlt + 1
        if gap > _BATCH_MAX_GAP:
            continue
        cur: list = []
        size = 0
        for i in idx:
            tr = traces[i]
            si = metas[i]["start_index"]
            m = datas[i].size
            # each trace starts at an offset congruent to its start_index modulo the lane
            # count, so that its sums are added lane by lane as when it is run alone (the
            # lanes follow the sample index on the recording's counter: _kernels.lane_sums)
            off = size + (si - size) % lanes
            if cur and off + m > chunk_size:
                batches.append((det, cur))
                det = HitDetector.for_trace(tr0, threshold, threads=nthreads, start_index=0,
                                            origin_time=0.0, **opts)
                cur, size = [], 0
                off = si % lanes
            cur.append((tr, off))
            size = off + m + gap
        batched.update(idx)
        if cur:
            batches.append((det, cur))
    rest = [i for i in range(len(traces)) if i not in batched]
    return batches, rest


def _run_batch(det: HitDetector, members: list, chunk_size: int, bar=None) -> list:
    """:func:`_run_trace` over traces laid end to end (see :func:`_batch_short_traces`)."""
    total = members[-1][1] + len(members[-1][0])
    x0 = members[0][0].data
    data = np.zeros(total, dtype=x0.dtype)
    metas = []
    for tr, off in members:
        x = tr.data
        data[off:off + x.size] = x
        metas.append(tr.stats._d)
    offs = np.array([off for _, off in members], dtype=np.int64)
    starts = np.array([d["start_index"] for d in metas], dtype=np.int64)
    origins = np.array([d["origin_time"] for d in metas], dtype=np.float64)
    chans = np.array([d["channel"] for d in metas], dtype=object)
    try:
        parts = _run_trace(det, data, max(chunk_size, total))
    except ParameterError as exc:
        # a non-finite sample: say where on its own trace
        k = None
        for j, (tr, off) in enumerate(members):
            bad = ~np.isfinite(tr.data) if tr.data.dtype.kind == "f" else np.zeros(0, bool)
            if bad.any():
                k = j
                break
        if k is None:
            raise
        tr = members[k][0]
        i = int(np.argmax(~np.isfinite(tr.data)))
        raise ParameterError("data", float(tr.data[i]),
                             f"non-finite sample on channel {tr.stats.channel!r} at sample index "
                             f"{tr.stats.start_index + i} (use mask_nonfinite=True to mask such "
                             "samples)") from exc
    if bar is not None:
        bar.update(sum(len(tr) for tr, _ in members))
    for p in parts:
        g = p["step"]                       # start_index 0: the index in the batch
        k = np.searchsorted(offs, g, side="right") - 1
        step = starts[k] + (g - offs[k])
        p["step"] = step
        p["time"] = origins[k] + step * det.delta
        p["channel"] = chans[k]
    return parts
