"""Helpers shared by the readers: file checks, error wrapping, trace construction."""

from __future__ import annotations

import contextlib
import math
import os
import struct
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from aekit.core import Trace
from aekit.errors import AEKitError, FormatError

__all__ = ["check_file", "reading", "make_trace", "sqlite_tables", "UV"]

#: The dB(AE) reference: 1 uV at the preamp input.
UV = 1e-6


def check_file(path: str | os.PathLike, what: str) -> Path:
    """Return ``path`` as a Path; FormatError if it is missing, not a file, or empty."""
    p = Path(path)
    if not p.exists():
        raise FormatError(p, f"no such file (expected a {what})")
    if not p.is_file():
        raise FormatError(p, f"not a regular file (expected a {what})")
    if p.stat().st_size == 0:
        raise FormatError(p, f"empty file (expected a {what})")
    return p


@contextlib.contextmanager
def reading(path: str | os.PathLike, what: str,
            errors: type[BaseException] | tuple[type[BaseException], ...] = Exception,
            ) -> Iterator[None]:
    """Turn any library exception raised while reading ``path`` into one :class:`FormatError`.

    The third-party readers raise whatever their parsers hit on bad bytes (struct.error,
    sqlite3.DatabaseError, KeyError, ValueError, soundfile errors, ...); the caller gets a single
    error type that names the file and says what it was read as. ``errors`` narrows what is
    converted (for aekit's own parsers, so that a bug there is not reported as a bad file).
    """
    try:
        yield
    except AEKitError:
        raise
    except MemoryError as exc:
        raise FormatError(path, f"not a readable {what}: implausible sizes in the file") from exc
    except errors as exc:  # the contract is: bad bytes -> FormatError
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        detail = f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__
        raise FormatError(path, f"not a readable {what} ({detail})") from exc


def sqlite_tables(path: Path) -> set[str] | None:
    """Tables of an SQLite file after checking its header; None if it is not SQLite at all.

    Raises FormatError when the header says SQLite but the file is shorter than the page count in
    the header (a truncated copy), which SQLite itself would only notice on some queries.
    """
    import sqlite3

    with open(path, "rb") as fh:
        head = fh.read(100)
    if not head.startswith(b"SQLite format 3\x00"):
        return None
    if len(head) < 100:
        raise FormatError(path, "truncated SQLite file (header shorter than 100 bytes)")
    (page_size,) = struct.unpack(">H", head[16:18])
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise FormatError(path, f"corrupted SQLite header (page size {page_size})")
    change, n_pages = struct.unpack(">II", head[24:32])
    (valid_for,) = struct.unpack(">I", head[92:96])
    size = path.stat().st_size
    if size % page_size:
        raise FormatError(path, f"truncated SQLite file ({size} bytes is not a whole number of "
                                f"{page_size}-byte pages)")
    if valid_for == change and n_pages and size < n_pages * page_size:
        raise FormatError(path, f"truncated SQLite file ({size} bytes, header says "
                                f"{n_pages} pages of {page_size} bytes)")
    with reading(path, "SQLite database"):
        con = sqlite3.connect(f"file:{path.resolve().as_posix()}?mode=ro", uri=True)
        try:
            rows = con.execute("SELECT name FROM sqlite_master WHERE type IN ('table','view')")
            return {r[0] for r in rows.fetchall()}
        finally:
            con.close()


def make_trace(data: np.ndarray, *, sampling_rate: float, trigger_time: float,
               pretrigger: int, channel: str, units: str, source_file: str | os.PathLike | None,
               gain_db: float = 0.0, extra: Mapping[str, Any] | None = None,
               time_base: float | None = None) -> Trace:
    """A lab :class:`~aekit.core.Trace` whose sample ``pretrigger`` falls at ``trigger_time``.

    The sample counter is the acquisition clock at ``sampling_rate`` counted from the start of
    the test: ``start_index`` is the integer sample of the first sample and ``origin_time`` the
    remainder (``|origin_time| <= delta / 2``), so ``times("absolute")`` is exact.

    The split is computed in exact rational arithmetic, never as a float difference. With
    ``time_base`` (ticks per second of the clock the file stores times on: Vallen's
    ``TimeBase``, AEwin's 4 MHz RTOT), ``trigger_time`` is first taken back to its integer tick
    count ``round(trigger_time * time_base)`` (exact: the readers compute the time as ticks /
    time base). A record that starts on a sample of the sampling clock then gets
    ``origin_time == 0.0`` exactly, so the records of a gap-free (continuous-mode) recording
    share one origin and :meth:`aekit.core.Stream.merge` joins them into one exact trace.

    Examples
    --------
    >>> tr = make_trace(np.zeros(4), sampling_rate=5e5, trigger_time=0.07, pretrigger=0,
    ...                 channel="1", units="V", source_file=None, time_base=1e7)
    >>> tr.stats.start_index, tr.stats.origin_time
    (35000, 0.0)
    """
    from fractions import Fraction

    fs = float(sampling_rate)
    if not (fs > 0 and math.isfinite(fs)):
        raise FormatError(source_file, f"sampling rate {sampling_rate!r} is not a positive number")
    t = float(trigger_time)
    if not math.isfinite(t):
        raise FormatError(source_file, f"record time {trigger_time!r} is not a finite number")
    if time_base is not None:
        tb = float(time_base)
        if not (tb > 0 and math.isfinite(tb)):
            raise FormatError(source_file, f"time base {time_base!r} is not a positive number")
        exact = Fraction(round(t * tb)) / Fraction(tb)
    else:
        exact = Fraction(t)
    samples = exact * Fraction(fs)          # trigger time in samples, exactly
    k = math.floor(samples + Fraction(1, 2))
    origin = float(exact - Fraction(k) / Fraction(fs))
    fields: dict[str, Any] = dict(
        sampling_rate=fs, start_index=k - int(pretrigger), origin_time=origin, channel=str(channel),
        units=units, axis="time", gain_db=float(gain_db), pretrigger=int(pretrigger),
        source_file=None if source_file is None else os.fspath(source_file),
    )
    fields.update(extra or {})
    return Trace(np.asarray(data, dtype=np.float64), **fields)
