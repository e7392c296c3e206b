"""Hit features from the detector's per-hit sums, and the unit parsing used by the detector.

The definitions (see ``docs/theory_detect.md``) follow vallenae 0.14.0 / OpenAE where those
define a feature and AEwin otherwise. With ``f`` the first crossing, ``l`` the last crossing,
``p`` the peak (PDT rule), ``n = l - f + 1`` samples, ``dt`` the sample interval and ``x`` the
calibrated samples of the hit ``x[f..l]``:

=====================  ============================================================  ==========
column                 definition                                                    unit
=====================  ============================================================  ==========
amplitude              ``|x[p]|``                                                    trace units
amplitude_db           ``20 log10(amplitude / ref) - gain_db``                       dB
rise_time              ``(p - f) * dt``                                              s
duration               ``(l - f) * dt``                                              s
counts                 samples ``i`` in ``[f, l]`` with ``x[i] >= thr > x[i-1]``      -
counts_to_peak         the same for ``i <= p``                                       -
energy                 ``sum(x**2) * dt * energy_scale`` (V: 1e14, i.e. eu)          attrs
signal_strength        ``sum(|x|) * dt``                                             units x s
rms                    ``sqrt(sum(x**2) / n)``                                       trace units
asl                    ``20 log10(mean(|x|) / ref) - gain_db``                       dB
frequency_avg          ``counts / duration`` (NaN for a one-sample hit)              Hz
frequency_peak         bin of the largest ``|X|``                                    Hz
frequency_centroid     ``sum(f_k |X_k|) / sum(|X_k|)`` (or ``|X_k|**2`` weights)     Hz
magnitude              ``amplitude_db / 20``                                         -
=====================  ============================================================  ==========

``X`` is the real FFT of ``x[f..l]`` with no window (rectangular) and zero padding to the next
power of two of ``n`` (bin spacing ``fs / nfft``). ``ref`` is 1 uV for volt traces (dB(AE) at the
preamp input once ``gain_db`` is subtracted) and 1 trace unit otherwise, unless given.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from aekit.errors import ParameterError
from aekit.hits import _kernels as K

#: numpy's FFT takes an output array from numpy 2.0 on
_RFFT_OUT = np.lib.NumpyVersion(np.__version__) >= "2.0.0"

__all__ = ["parse_time", "parse_threshold", "spectral_features", "spectral_rows", "next_pow2",
           "EU"]

#: Largest count of samples a timing parameter may have (the kernel counts in int64).
MAX_SAMPLES = float(1 << 62)

#: One Vallen energy unit in V^2 s (energy in eu = sum(x^2) * dt * 1e14).
EU = 1e-14

_NUM = r"([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9}
_SAMPLE_UNITS = ("step", "steps", "sample", "samples")
_PREFIX = {"": 1.0, "p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "k": 1e3}


def parse_time(value: Any, name: str, sampling_rate: float, *,
               allow_none: bool = False) -> tuple[float | None, int | None]:
    """A timing parameter as ``(seconds, samples)``.

    Parameters
    ----------
    value : float, str or None
        Seconds as a number, or a string with a unit: ``"200us"``, ``"0.8 ms"``, ``"1e-3 s"``,
        ``"20 samples"``, ``"20steps"``. A string without a unit is seconds.
    name : str
        Parameter name for error messages.
    sampling_rate : float
        Samples (steps) per second.
    allow_none : bool
        Whether ``None`` (parameter off) is accepted.

    Returns
    -------
    seconds, samples : float, int
        Seconds are rounded to the nearest whole sample; ``seconds`` is then ``samples / fs``.

    Examples
    --------
    >>> parse_time("200us", "pdt", 1e6)
    (0.0002, 200)
    >>> parse_time("20 steps", "hdt", 1e8)
    (2e-07, 20)
    >>> parse_time(2.5e-4, "hdt", 5e6)
    (0.00025, 1250)
    """
    if value is None:
        if allow_none:
            return None, None
        raise ParameterError(name, value, "is required (seconds, or a string like '200us')")
    samples: int | None = None
    if isinstance(value, str):
        m = re.fullmatch(r"\s*" + _NUM + r"\s*([A-Za-zµμ]*)\s*", value)
        if not m:
            raise ParameterError(name, value, "not a time; use e.g. '200us', '0.8ms', '20 samples'")
        num, unit = float(m.group(1)), m.group(2)
        if unit.lower() in _SAMPLE_UNITS:
            if not num.is_integer():
                raise ParameterError(name, value, "a number of samples/steps must be an integer")
            samples = int(num)
        elif unit == "" or unit in _TIME_UNITS:
            seconds = num * _TIME_UNITS.get(unit, 1.0)
        else:
            raise ParameterError(name, value, f"unknown unit {unit!r} (s, ms, us, ns, samples, "
                                              "steps)")
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        seconds = float(value)
    else:
        raise ParameterError(name, value, "must be seconds (a number) or a string like '200us'")
    if samples is None:
        if not math.isfinite(seconds):
            raise ParameterError(name, value, "must be finite")
        if seconds < 0:
            raise ParameterError(name, value, "must not be negative")
        n = seconds * sampling_rate
        if not n < MAX_SAMPLES:
            raise ParameterError(name, value, f"is {n:.3g} samples at {sampling_rate:g} Hz; at "
                                              f"most {MAX_SAMPLES:.3g} samples can be counted")
        samples = int(math.floor(n + 0.5))
    if samples < 0:
        raise ParameterError(name, value, "must not be negative")
    if samples >= MAX_SAMPLES:
        raise ParameterError(name, value, f"at most {MAX_SAMPLES:.3g} samples can be counted")
    return samples / sampling_rate, samples


def to_float(name: str, value: Any) -> float:
    """``float(value)``, or :class:`ParameterError` naming ``name`` if it is not a real number.

    >>> to_float("calib", "3e-6")
    3e-06
    """
    if isinstance(value, bool):
        raise ParameterError(name, value, "must be a number, not a bool")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(name, value, "must be a real number") from None


def to_int(name: str, value: Any) -> int:
    """An integer index/count, or :class:`ParameterError` naming ``name``.

    >>> to_int("start_index", 12.0)
    12
    """
    if isinstance(value, bool):
        raise ParameterError(name, value, "must be an integer, not a bool")
    if isinstance(value, (int, np.integer)):
        return int(value)
    v = to_float(name, value)
    if not (math.isfinite(v) and v.is_integer()):
        raise ParameterError(name, value, "must be a whole number")
    return int(v)


def db_reference_for(units: str, db_reference: float | None) -> float:
    """The amplitude that is 0 dB (before gain): 1 uV for volt traces, else 1 trace unit."""
    if db_reference is None:
        return 1e-6 if units == "V" else 1.0
    ref = to_float("db_reference", db_reference)
    if not (ref > 0 and math.isfinite(ref)):
        raise ParameterError("db_reference", db_reference, "must be a positive amplitude")
    return ref


def parse_threshold(value: Any, *, units: str, gain_db: float = 0.0,
                    db_reference: float | None = None) -> float:
    """A threshold in the trace's calibrated units.

    Parameters
    ----------
    value : float or str
        A number in trace units; ``"45dB"`` (dB re ``db_reference`` at the preamp input, so the
        trace threshold is ``ref * 10**((dB + gain_db)/20)``); or a number with a unit that is the
        trace unit with an optional SI prefix (``"100uV"``, ``"2 mm/s"``); a bare number string
        is in trace units.
    units : str
        The trace units (``"V"``, ``"m/s"``, ...).
    gain_db : float
        Preamp gain in dB (``stats.gain_db``).
    db_reference : float, optional
        0 dB amplitude; default 1e-6 for volts, else 1.

    Examples
    --------
    >>> round(parse_threshold("40dB", units="V"), 9)
    0.0001
    >>> round(parse_threshold("40 dB", units="V", gain_db=34), 7)
    0.0050119
    >>> parse_threshold("100uV", units="V")
    0.0001
    >>> parse_threshold("0.05", units="m/s")
    0.05
    """
    if isinstance(value, str):
        m = re.fullmatch(r"\s*" + _NUM + r"\s*(\S*)\s*", value)
        if not m:
            raise ParameterError("threshold", value, "not a threshold; use e.g. '45dB', '100uV', "
                                                     "'0.05'")
        num, unit = float(m.group(1)), m.group(2)
        if unit.lower() in ("db", "dbae", "db(ae)"):
            if units != "V" and db_reference is None:
                raise ParameterError(
                    "threshold", value,
                    f"a dB threshold needs volts (the trace's units are {units or 'not set'!r}): "
                    "set units='V' (CLI: --units V) or give db_reference")
            ref = db_reference_for(units, db_reference)
            try:
                thr = ref * 10.0 ** ((num + to_float("gain_db", gain_db)) / 20.0)
            except OverflowError:
                raise ParameterError("threshold", value, "is beyond any representable "
                                                         "level") from None
        elif unit == "":
            thr = num
        else:
            factor = None
            if units:
                for p, f in _PREFIX.items():
                    if unit == p + units:
                        factor = f
                        break
            if factor is None:
                raise ParameterError("threshold", value,
                                     f"unit {unit!r} does not match the trace units "
                                     f"{units or '(none)'!r}")
            thr = num * factor
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        thr = float(value)
    else:
        raise ParameterError("threshold", value, "must be a number or a string like '45dB'")
    if not (thr > 0 and math.isfinite(thr)):
        raise ParameterError("threshold", value, "must be a positive, finite level")
    return thr


def next_pow2(n: int) -> int:
    """Smallest power of two >= n (n >= 1).

    >>> [next_pow2(k) for k in (1, 2, 3, 1000, 1024)]
    [1, 2, 4, 1024, 1024]
    """
    return 1 << max(int(n) - 1, 0).bit_length()


def spectral_features(w: np.ndarray, sampling_rate: float,
                      centroid: str = "magnitude") -> tuple[float, float]:
    """Peak and centroid frequency (Hz) of a hit waveform.

    Real FFT of ``w - mean(w)`` with no window, zero-padded to :func:`next_pow2` of its length.
    The mean is removed first because an AE sensor does not pass DC: a DC offset would otherwise
    spread over the bins through the zero padding (a constant above threshold had a centroid of
    tens of kHz). The peak is the first bin of the largest magnitude; the centroid weights bin
    frequencies by ``|X|`` (``centroid="magnitude"``) or ``|X|**2`` (``"power"``, as OpenAE).
    NaN for a constant ``w`` (nothing but DC).

    Examples
    --------
    >>> import numpy as np
    >>> fs = 1e6
    >>> w = np.sin(2 * np.pi * 125e3 * np.arange(64) / fs)
    >>> fp, fc = spectral_features(w, fs)
    >>> fp
    125000.0
    >>> spectral_features(np.full(100, 0.3), fs)   # pure DC: no AE spectrum
    (nan, nan)
    """
    w = np.asarray(w, dtype=np.float64)
    if not w.size or w.max() - w.min() <= 64 * np.finfo(np.float64).eps * np.abs(w).max():
        return math.nan, math.nan       # nothing but DC (a constant, up to rounding)
    w = w - w.sum() / w.size
    nfft = next_pow2(w.size)
    rows = np.zeros((1, nfft))
    rows[0, :w.size] = w
    fp, fc = spectral_rows(rows, sampling_rate, centroid)
    return float(fp[0]), float(fc[0])


def spectral_rows(rows: np.ndarray, sampling_rate: float, centroid: str = "magnitude",
                  work: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`spectral_features` of each row of a ``(k, nfft)`` array of zero-padded waveforms.

    Every step works row by row (one FFT per row, reductions along the row), so a row gives the
    same bits whatever other rows share the call: the detector's features do not depend on how
    the hits were grouped. ``work``: an optional complex128 buffer of at least
    ``k * (nfft // 2 + 1)`` elements for the spectra, reused from call to call (a fresh array
    of megabytes per call costs its page faults again each time).
    """
    if centroid == "power":
        power = True
    elif centroid == "magnitude":
        power = False
    else:
        raise ParameterError("centroid", centroid, "must be 'magnitude' or 'power'")
    nfft = rows.shape[1]
    nb = nfft // 2 + 1
    if work is not None and _RFFT_OUT and work.size >= rows.shape[0] * nb:
        spec = np.fft.rfft(rows, axis=1, out=work[:rows.shape[0] * nb].reshape(rows.shape[0], nb))
    else:
        spec = np.fft.rfft(rows, axis=1)
    fp = np.empty(rows.shape[0])
    fc = np.empty(rows.shape[0])
    # per row: magnitudes, first maximum and weighted sums, in a kernel
    K.peak_centroid(spec, sampling_rate / nfft, power, fp, fc, np.empty(spec.shape[1]))
    return fp, fc
