"""``aekit.locate``: pick arrivals, associate hits into events, locate them (2D/3D).

The pipeline of :func:`locate`:

1. optionally re-pick each hit's arrival on its waveform (:func:`pick_hits`: AIC, Hinkley or
   interpolated threshold crossing) into the ``arrival`` column;
2. associate hits of different channels within the travel window (:func:`associate`);
3. per event: grid search over the specimen, then Geiger's method, with the covariance and the
   error ellipse (:mod:`aekit.locate.solver`); events outside the outline are flagged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from aekit.catalogue import Catalogue, make_catalogue
from aekit.errors import ParameterError
from aekit.locate.associate import associate, default_window
from aekit.locate.geometry import SensorArray, Velocity
from aekit.locate.pickers import PICKERS, pick
from aekit.locate.solver import TravelTimeGrid, solve_event

__all__ = ["locate", "pick_hits", "fit_velocity", "fit_ti_velocity", "EVENT_COLUMNS"]

#: Columns of a located-event catalogue (``z`` and ``sigma_z`` only in 3D).
EVENT_COLUMNS = ("time", "x", "y", "z", "residual", "n_picks", "sigma_x", "sigma_y", "sigma_z",
                 "sigma_t", "ellipse_major", "ellipse_minor", "ellipse_angle", "outside", "event",
                 "channels", "converged", "first_arrival")


def _velocity(velocity: Any) -> Velocity:
    if isinstance(velocity, Velocity):
        return velocity
    if isinstance(velocity, (int, float, np.floating)) and not isinstance(velocity, bool):
        return Velocity(float(velocity))
    raise ParameterError("velocity", velocity, "give a speed in m/s or an aekit.locate.Velocity")


def _trace_index(stream: Any) -> dict[str, tuple[list[float], list[Any]]]:
    """Channel -> (start times, traces) sorted by start: continuous traces or hit records."""
    out: dict[str, list[tuple[float, Any]]] = {}
    for tr in stream:
        out.setdefault(str(tr.stats.channel), []).append((float(tr.stats.starttime), tr))
    return {ch: ([t for t, _ in sorted(v, key=lambda p: p[0])],
                 [tr for _, tr in sorted(v, key=lambda p: p[0])]) for ch, v in out.items()}


def _trace_at(index: dict, channel: str, time: float) -> Any:
    """The trace of ``channel`` that holds ``time`` (the latest one starting before it)."""
    import bisect

    if channel not in index:
        raise ParameterError("waveforms", channel, "no trace for this channel")
    starts, traces = index[channel]
    k = bisect.bisect_right(starts, time) - 1
    if k < 0:
        return None
    tr = traces[k]
    return tr if time <= float(tr.stats.endtime) else None


def pick_hits(hits: pd.DataFrame, waveforms: Any = None, method: str = "aic", *,
              pre: int = 200, post: int = 100, threshold: float | None = None,
              alpha: float = 5.0) -> Catalogue:
    """Re-pick the arrival of every hit on its waveform; add an ``arrival`` column (s).

    Parameters
    ----------
    hits : Catalogue
        With ``channel`` and ``time`` (the detector's first threshold crossing), and a
        ``waveform`` column (``detect(..., keep_waveforms=True)``) when ``waveforms`` is None.
    waveforms : Stream or sequence of Trace, optional
        Continuous traces (e.g. DEM sensor traces) or one record per hit (a Vallen tradb): for
        each hit the trace of its channel that holds its time; the window is taken around the
        threshold crossing. Hits without such a trace keep a NaN arrival.
    method : {"aic", "hinkley", "threshold"}
    pre, post : int
        Samples before and after the threshold crossing in the picking window. The window
        should hold noise before the onset and no earlier hit.
    threshold : float, optional
        For ``method="threshold"`` (trace units); default: the detector's threshold from the
        catalogue settings.
    alpha : float
        Hinkley trend divisor.

    Returns
    -------
    Catalogue
        A copy of ``hits`` with ``arrival`` (NaN where the window has no onset).
    """
    if method not in PICKERS:
        raise ParameterError("picker", method, f"must be one of {PICKERS}")
    for name, v in (("pre", pre), ("post", post)):
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise ParameterError(name, v, "must be a whole number of samples >= 1")
    pre, post = int(pre), int(post)
    if method == "threshold" and threshold is None:
        threshold = (getattr(hits, "attrs", {}).get("settings") or {}).get("threshold")
        if threshold is None:
            raise ParameterError("threshold", None, "the threshold picker needs a level")
    traces = _trace_index(waveforms) if waveforms is not None else None
    if traces is None and "waveform" not in hits.columns:
        raise ParameterError("waveforms", None,
                             "give traces, or hits detected with keep_waveforms=True")
    arrival = np.full(len(hits), np.nan)
    times = hits["time"].to_numpy(dtype=np.float64)
    chans = hits["channel"].astype(str).to_numpy()
    for k in range(len(hits)):
        if traces is not None:
            tr = _trace_at(traces, chans[k], times[k])
            if tr is None:
                continue
            s = tr.stats
            i_cross = int(round((times[k] - s.origin_time) / s.delta)) - int(s.start_index)
            data = tr.data
        else:
            tr = hits["waveform"].iloc[k]
            if tr is None:
                continue
            s = tr.stats
            i_cross = int(s.pretrigger)
            data = tr.data
        i0 = max(i_cross - pre, 0)
        i1 = min(i_cross + post, len(data))
        if i1 - i0 < 8 or i_cross < 0 or i_cross >= len(data):
            continue
        x = np.asarray(data[i0:i1], dtype=np.float64) * float(s.calib)
        p = pick(x, method, threshold=threshold, alpha=alpha)
        if math.isfinite(p):
            arrival[k] = s.origin_time + (int(s.start_index) + i0 + p) * s.delta
    out = hits.copy()
    out["arrival"] = arrival
    out.attrs = {**hits.attrs}
    st = dict(out.attrs.get("settings") or {})
    st["picker"] = {"method": method, "pre_samples": pre, "post_samples": post,
                    "threshold": threshold, "alpha": alpha if method == "hinkley" else None}
    out.attrs["settings"] = st
    return out if isinstance(out, Catalogue) else Catalogue(out)


def locate(hits: pd.DataFrame, sensors: SensorArray | Mapping[str, Sequence[float]],
           velocity: float | Velocity, *, method: str = "geiger", window: float | None = None,
           min_hits: int | None = None, pick_error: float | None = None,
           grid_step: float | None = None, picker: str | None = None,
           waveforms: Any = None, pick_pre: int = 200, pick_post: int = 100,
           confidence: float | None = None, outside_tol: float = 0.0,
           return_hits: bool = False, progress: bool = False
           ) -> Catalogue | tuple[Catalogue, Catalogue]:
    """Locate AE events from hit arrival times at a sensor array (2D or 3D).

    Parameters
    ----------
    hits : Catalogue
        Hits with ``channel`` and ``time`` (s), or ``arrival`` (picked) which is used if present.
        Channels without a sensor position are ignored (counted in the settings).
    sensors : SensorArray or mapping channel -> (x, y[, z]) in m
        With an outline, events outside it are flagged and the grid spans it.
    velocity : float or Velocity
        m/s, or a :class:`Velocity` (transversely isotropic for bedding).
    method : {"geiger", "grid"}
        Geiger's least squares from the best grid node, or the grid node alone.
    window : float, optional
        Association window (s); default ``aperture / v_min + 2 pick_error``.
    min_hits : int, optional
        Fewest channels per event: default dim + 2 (one more than the unknowns, so that every
        event has a residual and an error estimate of its own).
    pick_error : float, optional
        Standard error of the arrival times (s); scales the covariance. Default: estimated per
        event from its residuals.
    grid_step : float, optional
        Grid node spacing (m); default 1/50 (2D) or 1/25 (3D) of the specimen size.
    picker : {"aic", "hinkley", "threshold"}, optional
        Re-pick arrivals first (:func:`pick_hits`) on ``waveforms`` or the hits' kept waveforms.
    waveforms : Stream, optional
        Continuous traces for ``picker``.
    pick_pre, pick_post : int
        Picking window (samples) around each threshold crossing.
    confidence : float, optional
        Probability content of the error ellipse; default the standard (1-sigma) ellipse.
    outside_tol : float
        Distance (m) beyond the outline still counted as inside.
    return_hits : bool
        Also return the hits with their ``event`` ids (unassociated ones kept, ``<NA>``).
    progress : bool
        tqdm progress bar over events.

    Returns
    -------
    Catalogue or (Catalogue, Catalogue)
        One row per event (:data:`EVENT_COLUMNS`): ``time`` = origin time (s), ``x, y (, z)``
        (m), ``residual`` (RMS, s), ``sigma_*``, the ellipse, ``outside``, ``event`` id,
        ``channels`` (comma-separated), ``converged``, ``first_arrival`` (s). The source and
        units of ``hits``; ``settings["location"]`` holds the parameters.

    Examples
    --------
    Four sensors on a 100 mm square, one source at (30, 40) mm, v = 5 km/s:

    >>> import numpy as np
    >>> from aekit.catalogue import make_catalogue
    >>> pos = {"1": (0, 0), "2": (0.1, 0), "3": (0.1, 0.1), "4": (0, 0.1)}
    >>> d = np.hypot([0.03, 0.07, 0.07, 0.03], [0.04, 0.04, 0.06, 0.06])
    >>> hits = make_catalogue({"time": 1e-3 + d / 5000, "channel": list(pos)},
    ...                       source="detected")
    >>> ev = locate(hits, pos, 5000.0, min_hits=4)
    >>> round(float(ev.x[0]) * 1e3, 6), round(float(ev.y[0]) * 1e3, 6), bool(ev.outside[0])
    (30.0, 40.0, False)
    """
    arr = sensors if isinstance(sensors, SensorArray) else SensorArray.from_mapping(sensors)
    vel = _velocity(velocity)
    if method not in ("geiger", "grid"):
        raise ParameterError("method", method, "must be 'geiger' or 'grid'")
    if pick_error is not None and not (math.isfinite(pick_error) and pick_error > 0):
        raise ParameterError("pick_error", pick_error, "must be a positive time (s)")
    if "channel" not in hits.columns:
        raise ParameterError("hits", list(hits.columns), "need a 'channel' column")
    if picker is not None:
        hits = pick_hits(hits, waveforms, picker, pre=pick_pre, post=pick_post)
    tcol = "arrival" if "arrival" in hits.columns else "time"
    if tcol not in hits.columns:
        raise ParameterError("hits", list(hits.columns), "need a 'time' or 'arrival' column")
    known = hits["channel"].astype(str).isin(arr.names).to_numpy()
    n_unknown = int((~known).sum())
    use = hits[known] if n_unknown else hits
    if min_hits is None:
        min_hits = arr.dim + 2
    if window is None:
        window = default_window(arr.aperture, vel.v_min, pick_error or 0.0)
    assoc = associate(use, window, min_hits=min_hits, time_column=tcol)
    grid = TravelTimeGrid(arr, vel, grid_step)
    ev_ids = assoc["event"].to_numpy(dtype=np.float64, na_value=np.nan)
    t_all = assoc[tcol].to_numpy(dtype=np.float64)
    ch_all = assoc["channel"].astype(str).to_numpy()
    ids = np.unique(ev_ids[np.isfinite(ev_ids)]).astype(np.int64)
    rows: list[dict[str, Any]] = []
    it: Any = ids
    if progress:
        from tqdm import tqdm

        it = tqdm(ids, desc="locate", unit="ev", leave=False)
    for e in it:
        sel = np.flatnonzero(ev_ids == e)
        cols = arr.index(ch_all[sel])
        sol = solve_event(t_all[sel], cols, arr, vel, grid, method=method, pick_error=pick_error)
        maj, mnr, ang = sol.ellipse(confidence)
        sd = np.sqrt(np.clip(np.diag(sol.cov), 0, None))
        row = {"time": sol.t0, "x": sol.position[0], "y": sol.position[1],
               "residual": sol.residual, "n_picks": sol.n, "sigma_x": sd[0], "sigma_y": sd[1],
               "sigma_t": sd[arr.dim], "ellipse_major": maj, "ellipse_minor": mnr,
               "ellipse_angle": ang, "event": int(e), "channels": ",".join(ch_all[sel]),
               "converged": sol.converged, "first_arrival": float(t_all[sel].min())}
        if arr.dim == 3:
            row["z"] = sol.position[2]
            row["sigma_z"] = sd[2]
        rows.append(row)
    cols_out = [c for c in EVENT_COLUMNS if arr.dim == 3 or c not in ("z", "sigma_z")]
    df = pd.DataFrame(rows, columns=cols_out)
    pos = df[["x", "y", "z"][:arr.dim]].to_numpy(dtype=np.float64)
    if arr.outline is not None and len(df):
        df["outside"] = ~arr.outline.contains(pos, tol=outside_tol)
    else:
        df["outside"] = False
    df["converged"] = df["converged"].astype(bool)
    src = getattr(hits, "attrs", {}).get("source") or "detected"
    settings = {"location": {
        "method": method, "velocity": {"v": vel.v, "v_normal": vel.v_normal,
                                       "normal": vel.normal},
        "dim": arr.dim, "sensors": dict(zip(arr.names, arr.positions.tolist())),
        "outline": None if arr.outline is None else arr.outline.__dict__.copy(),
        "window_s": float(window), "min_hits": int(min_hits), "pick_error_s": pick_error,
        "time_column": tcol, "grid_step_m": grid.step, "confidence": confidence,
        "n_hits": int(len(hits)), "n_hits_no_sensor": n_unknown,
        "n_unassociated": int((~np.isfinite(ev_ids)).sum()),
        "picker": (assoc.attrs.get("settings") or {}).get("picker"),
        "time": "origin time of the event (s)"}}
    events = make_catalogue(df, source=src, units=dict(getattr(hits, "attrs", {}).get("units")
                                                       or {}),
                            settings=settings, files=getattr(hits, "attrs", {}).get("files"))
    if return_hits:
        return events, assoc
    return events


def fit_velocity(sources: npt.ArrayLike, picks: Sequence[Mapping[str, float]],
                 sensors: SensorArray | Mapping[str, Sequence[float]]) -> tuple[float, float]:
    """Homogeneous wave speed from known sources (pencil-lead breaks, prescribed DEM breaks).

    Solves ``t_ij = t0_j + |s_i - x_j| / v`` for ``1/v`` and one origin time per source by
    linear least squares (sources of unknown origin time, as a pencil-lead break).

    Parameters
    ----------
    sources : array_like, shape (k, dim)
        Known source positions (m).
    picks : sequence of mappings channel -> arrival time (s), one per source
    sensors : SensorArray or mapping

    Returns
    -------
    v, std : float
        Speed (m/s) and its standard error (m/s; NaN without redundancy).

    Examples
    --------
    >>> pos = {"1": (0, 0), "2": (0.1, 0), "3": (0, 0.1)}
    >>> t = {"1": 2e-6, "2": 2e-6 + 0.1 / 4000, "3": 2e-6 + 0.1 / 4000}
    >>> round(fit_velocity([(0, 0)], [t], pos)[0], 6)
    4000.0
    """
    arr = sensors if isinstance(sensors, SensorArray) else SensorArray.from_mapping(sensors)
    src = np.atleast_2d(np.asarray(sources, float))
    if src.shape[1] != arr.dim or src.shape[0] != len(picks):
        raise ParameterError("sources", src.shape,
                             f"need one {arr.dim}D position per entry of picks ({len(picks)})")
    rows, rhs = [], []
    k = src.shape[0]
    for j, pk in enumerate(picks):
        idx = arr.index(list(pk))
        d = np.linalg.norm(arr.positions[idx] - src[j], axis=1)
        for dist, t in zip(d, pk.values()):
            r = np.zeros(1 + k)
            r[0] = dist
            r[1 + j] = 1.0
            rows.append(r)
            rhs.append(float(t))
    A, b = np.array(rows), np.array(rhs)
    if A.shape[0] < A.shape[1] or np.linalg.matrix_rank(A) < A.shape[1]:
        raise ParameterError("picks", A.shape[0],
                             "too few arrivals (or all at one distance) to fit a speed")
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    slow = float(coef[0])
    if not slow > 0:
        raise ParameterError("picks", slow, "the arrivals do not grow with distance")
    dof = A.shape[0] - A.shape[1]
    std = math.nan
    if dof > 0:
        s2 = float(((A @ coef - b) ** 2).sum()) / dof
        cov = s2 * np.linalg.inv(A.T @ A)
        std = math.sqrt(cov[0, 0]) / slow ** 2
    return 1.0 / slow, std


def fit_ti_velocity(sources: npt.ArrayLike, picks: Sequence[Mapping[str, float]],
                    sensors: SensorArray | Mapping[str, Sequence[float]],
                    normal: Sequence[float] | None = None
                    ) -> tuple[Velocity, float, float]:
    """Transversely isotropic (elliptical) speeds from known sources, e.g. pencil-lead breaks.

    Fits ``(t_ij - t0_j)^2 = d_par^2 / v^2 + d_n^2 / v_normal^2`` (:class:`Velocity`) for the
    speed along the bedding ``v``, across it ``v_normal`` and one origin time per source, by
    nonlinear least squares on the arrival times from the isotropic fit
    (:func:`fit_velocity`) as the start.

    Parameters
    ----------
    sources, picks, sensors
        As :func:`fit_velocity`; the sources should send rays both along and across the bedding.
    normal : sequence of float, optional
        Bedding normal (default: the last axis).

    Returns
    -------
    velocity : Velocity
    std_v, std_v_normal : float
        Standard errors (m/s; NaN without redundancy).

    Examples
    --------
    >>> import numpy as np
    >>> pos = {"1": (0, 0), "2": (0.1, 0), "3": (0, 0.1), "4": (0.1, 0.1)}
    >>> true = Velocity(5000.0, v_normal=3000.0)
    >>> src = [(0.02, 0.03), (0.07, 0.06)]
    >>> arr = SensorArray.from_mapping(pos)
    >>> picks = [dict(zip(arr.names, 1e-3 + true.times(np.array(s), arr.positions))) for s in src]
    >>> vel, _, _ = fit_ti_velocity(src, picks, arr)
    >>> round(vel.v), round(vel.v_normal)
    (5000, 3000)
    """
    from scipy.optimize import least_squares

    arr = sensors if isinstance(sensors, SensorArray) else SensorArray.from_mapping(sensors)
    v0, _ = fit_velocity(sources, picks, arr)
    src = np.atleast_2d(np.asarray(sources, float))
    k = src.shape[0]
    idx = [arr.index(list(pk)) for pk in picks]
    tt = [np.array(list(pk.values()), float) for pk in picks]
    if sum(t.size for t in tt) < 2 + k:
        raise ParameterError("picks", sum(t.size for t in tt), "too few arrivals for a TI fit")
    nrm = Velocity(1.0, 1.0, None if normal is None else tuple(normal))._n(arr.dim)
    t0s = [float(np.min(t) - np.min(np.linalg.norm(arr.positions[i] - s, axis=1)) / v0)
           for t, i, s in zip(tt, idx, src)]
    scale = max(float(np.max(np.concatenate(tt)) - np.min(np.concatenate(tt))), 1e-12)

    def resid(p):
        vel = Velocity(float(p[0]), float(p[1]), tuple(nrm))
        out = [t - p[2 + j] - vel.times(src[j], arr.positions[i])
               for j, (t, i) in enumerate(zip(tt, idx))]
        return np.concatenate(out) / scale

    p0 = np.array([v0, v0, *t0s])
    lo = np.r_[1e-3 * v0, 1e-3 * v0, np.full(k, -np.inf)]
    hi = np.r_[1e3 * v0, 1e3 * v0, np.full(k, np.inf)]
    sol = least_squares(resid, p0, bounds=(lo, hi), x_scale=np.r_[v0, v0, np.full(k, scale)])
    if not sol.success:
        raise ParameterError("picks", sol.message, "the TI fit did not converge")
    n = sol.fun.size
    dof = n - p0.size
    sv = svn = math.nan
    if dof > 0:
        J = sol.jac * scale
        s2 = float(((sol.fun * scale) ** 2).sum()) / dof
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
            sv, svn = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
        except np.linalg.LinAlgError:
            pass
    return Velocity(float(sol.x[0]), float(sol.x[1]), tuple(float(c) for c in nrm)), sv, svn
