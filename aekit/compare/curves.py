"""Load curves (stress-strain histories) for a comparison: reading, units, validation.

A load curve is a table with ``time`` [s], ``stress`` [Pa, compression positive] and optionally
``strain`` [-]. A lab load curve comes as CSV with the units in its header; a DEM run folder
writes ``history.csv`` / ``history.parquet`` in SI with further columns (``stress_top``,
``stress_bottom``, ``cracks``...) that are not units but other quantities.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import FormatError, ParameterError

__all__ = ["read_curve", "UNIT_SCALE"]

#: Known units of the curve columns, lower case, as factor to SI.
UNIT_SCALE: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "min": 60.0, "h": 3600.0},
    "stress": {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "gpa": 1e9},
    "strain": {"-": 1.0, "": 1.0, "%": 1e-2, "permille": 1e-3, "‰": 1e-3,
               "microstrain": 1e-6, "ue": 1e-6, "µε": 1e-6},
}


def split_header(col: str) -> tuple[str, str | None]:
    """Quantity and unit of a column header.

    ``"stress [MPa]"`` / ``"stress (MPa)"`` -> ``("stress", "mpa")``: a bracketed unit is always a
    unit (an unknown one is an error later). ``"stress_MPa"`` -> ``("stress", "mpa")`` only when
    the suffix is a known unit of that quantity: ``"stress_top"`` is another quantity (the
    stress on the top platen in a DEM history) and comes back unchanged, ``("stress_top", None)``.

    Examples
    --------
    >>> split_header("stress [MPa]"), split_header("strain_%"), split_header("stress_top")
    (('stress', 'mpa'), ('strain', '%'), ('stress_top', None))
    """
    s = col.strip()
    m = re.fullmatch(r"(\w+?)\s*[\[(]\s*([^\])]*)\s*[\])]", s)
    if m:
        return m.group(1).lower(), m.group(2).strip().lower()
    m = re.fullmatch(r"(time|strain|stress)_(\S+)", s, flags=re.IGNORECASE)
    if m and m.group(2).lower() in UNIT_SCALE[m.group(1).lower()]:
        return m.group(1).lower(), m.group(2).lower()
    return s.lower(), None


def check_curve(curve: Any, name: str) -> pd.DataFrame:
    """Validate a stress-strain history; returns a float64 copy sorted by time."""
    if not isinstance(curve, pd.DataFrame):
        raise ParameterError(f"curves[{name!r}]", type(curve).__name__,
                             "a curve is a DataFrame with columns time [s], stress [Pa] and "
                             "optionally strain [-]")
    missing = [c for c in ("time", "stress") if c not in curve.columns]
    if missing:
        raise ParameterError(f"curves[{name!r}]", list(curve.columns),
                             f"missing column(s) {missing}; need time [s], stress [Pa] "
                             "(and optionally strain [-])")
    cols = [c for c in ("time", "strain", "stress") if c in curve.columns]
    out = pd.DataFrame({c: pd.to_numeric(curve[c], errors="coerce").astype(np.float64)
                        for c in cols})
    if len(out) < 2:
        raise ParameterError(f"curves[{name!r}]", f"{len(out)} row(s)", "need at least 2 rows")
    for c in cols:
        bad = int((~np.isfinite(out[c].to_numpy())).sum())
        if bad:
            raise ParameterError(f"curves[{name!r}].{c}", f"{bad} non-finite value(s)",
                                 "every row of a curve needs finite numbers")
    return out.sort_values("time", kind="stable").reset_index(drop=True)


def _read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            return pd.read_parquet(path)
        return pd.read_csv(path, comment="#")
    except Exception as exc:  # pandas/pyarrow raise many kinds on bad files
        raise FormatError(path, f"not a readable load curve ({type(exc).__name__}: {exc})") \
            from None


def read_curve(path: str | os.PathLike) -> pd.DataFrame:
    """Read a load curve (stress-strain history) from a CSV or Parquet file.

    Parameters
    ----------
    path : str or os.PathLike
        CSV with a header row (or Parquet) naming the columns ``time``, ``stress`` and
        optionally ``strain``. A unit may follow a name in brackets or after an underscore
        (``stress [MPa]``, ``time (ms)``, ``strain_%``); without one, SI is assumed (s, Pa,
        strain as a fraction). Other columns (a DEM history's ``stress_top``, ``cracks``...) are
        ignored. Lines of a CSV starting with ``#`` are comments.

    Returns
    -------
    pandas.DataFrame
        Columns ``time`` [s], ``stress`` [Pa] and, where given, ``strain`` [-], sorted by time.

    Raises
    ------
    FormatError
        The file is missing, unreadable, lacks a column, has an unknown bracketed unit or two
        columns for one quantity.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "load.csv"
    >>> _ = p.write_text("time [s],stress [MPa],strain [%]\\n0,0,0\\n10,150,0.5\\n")
    >>> read_curve(p)
       time       stress  strain
    0   0.0          0.0   0.000
    1  10.0  150000000.0   0.005
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such load-curve file")
    raw = _read_table(path)
    out: dict[str, np.ndarray] = {}
    source: dict[str, str] = {}
    for col in raw.columns:
        key, unit = split_header(str(col))
        if key not in UNIT_SCALE:
            continue
        scales = UNIT_SCALE[key]
        scale = 1.0 if unit is None else scales.get(unit)
        if scale is None:
            raise FormatError(path, f"column {col!r}: unknown unit {unit!r} "
                                    f"(known: {', '.join(k for k in scales if k)})")
        if key in out:
            raise FormatError(path, f"columns {source[key]!r} and {col!r} are both {key}; "
                                    "keep one")
        vals = pd.to_numeric(raw[col], errors="coerce").to_numpy(np.float64)
        if not np.all(np.isfinite(vals)):
            raise FormatError(path, f"column {col!r} has empty or non-numeric values")
        out[key] = vals * scale
        source[key] = str(col)
    missing = [c for c in ("time", "stress") if c not in out]
    if missing:
        raise FormatError(path, f"load curve needs columns time and stress; missing {missing} "
                                f"(found {list(raw.columns)})")
    if len(out["time"]) < 2:
        raise FormatError(path, "load curve needs at least 2 rows")
    df = pd.DataFrame({c: out[c] for c in ("time", "stress", "strain") if c in out})
    return df.sort_values("time", kind="stable").reset_index(drop=True)
