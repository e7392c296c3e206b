"""Event association: hits on different channels within one travel window form one event.

Rule (greedy, in time order): the earliest hit not yet in an event opens a window of length
``window``; the first hit of every other channel inside the window joins it (a second hit of a
channel already in the event stays free for a later event). If the event then has at least
``min_hits`` channels it is kept, else its first hit stays unassociated and the next free hit
opens a window. Every hit is kept in the returned table; ``event`` is ``<NA>`` for the
unassociated ones.

The natural window is the longest time a wave needs between two sensors, ``aperture / v_min``
(:func:`default_window`), plus the pick uncertainty.

Examples
--------
>>> import pandas as pd
>>> from aekit.catalogue import make_catalogue
>>> hits = make_catalogue({"time": [0.0, 1e-6, 3e-6, 1e-3, 1.001e-3],
...                        "channel": ["1", "2", "3", "1", "2"]}, source="detected")
>>> associate(hits, window=5e-6, min_hits=3)["event"].tolist()
[0, 0, 0, <NA>, <NA>]
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue
from aekit.errors import ParameterError

__all__ = ["associate", "default_window"]


def default_window(aperture: float, v_min: float, pick_error: float = 0.0) -> float:
    """``aperture / v_min + 2 pick_error`` (s): the longest sensor-to-sensor travel time.

    Examples
    --------
    >>> round(default_window(0.1, 4000.0) * 1e6, 3)
    25.0
    """
    if not (aperture > 0 and v_min > 0):
        raise ParameterError("window", (aperture, v_min), "needs a positive aperture and speed")
    return aperture / v_min + 2.0 * float(pick_error or 0.0)


def associate(hits: pd.DataFrame, window: float, *, min_hits: int = 3,
              time_column: str = "time") -> Catalogue:
    """Group hits into events; return the hits (time-sorted) with an ``event`` column.

    Parameters
    ----------
    hits : Catalogue or DataFrame
        Needs ``channel`` and ``time_column`` (s).
    window : float
        Longest arrival-time spread of one event (s), > 0.
    min_hits : int
        Fewest channels an event needs (>= 1).
    time_column : str
        Column of arrival times (``"time"``, or ``"arrival"`` after picking).

    Returns
    -------
    Catalogue
        The hits sorted by time (stable), ``event`` (Int64; ``<NA>`` = unassociated), the
        metadata of ``hits`` plus ``settings["association"]``.
    """
    for c in ("channel", time_column):
        if c not in hits.columns:
            raise ParameterError("hits", list(hits.columns), f"need a {c!r} column")
    if not (isinstance(window, (int, float, np.floating)) and math.isfinite(window) and
            window > 0):
        raise ParameterError("window", window, "must be a positive time (s)")
    if isinstance(min_hits, bool) or int(min_hits) != min_hits or min_hits < 1:
        raise ParameterError("min_hits", min_hits, "must be a whole number >= 1")
    t_all = hits[time_column].to_numpy(dtype=np.float64, na_value=np.nan)
    order = np.argsort(np.where(np.isfinite(t_all), t_all, np.inf), kind="stable")
    out = hits.iloc[order].copy()
    t = t_all[order]
    ch = pd.factorize(out["channel"].astype(str))[0]
    n = t.size
    ev = np.full(n, -1, dtype=np.int64)
    ok = np.isfinite(t)
    ends = np.searchsorted(t, t + window, side="right")
    k = 0
    for i in range(n):
        if ev[i] >= 0 or not ok[i]:
            continue
        members = [i]
        seen = {ch[i]}
        for j in range(i + 1, int(ends[i])):
            if ev[j] < 0 and ok[j] and ch[j] not in seen:
                members.append(j)
                seen.add(ch[j])
        if len(members) >= min_hits:
            ev[members] = k
            k += 1
    out["event"] = pd.array(np.where(ev >= 0, ev, 0), dtype="Int64")
    out.loc[ev < 0, "event"] = pd.NA
    out = out.reset_index(drop=True)
    cat = out if isinstance(out, Catalogue) else Catalogue(out)
    cat.attrs = {**getattr(hits, "attrs", {})}
    settings: dict[str, Any] = dict(cat.attrs.get("settings") or {})
    settings["association"] = {"window_s": float(window), "min_hits": int(min_hits),
                               "time_column": time_column, "n_events": int(k),
                               "n_unassociated": int((ev < 0).sum()),
                               "rule": "greedy in time; first hit per channel in the window"}
    cat.attrs["settings"] = settings
    return cat
