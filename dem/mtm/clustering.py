"""Crack clustering into MTM events: durations, the clustering rule, and event centroids.

One implementation of the rule: :class:`CrackClusterer` (streaming, what the DEM's MTM
recorder feeds one crack at a time); :func:`cluster_cracks` runs it over a whole crack list.
The slow, obviously correct reference the tests compare against is ``naive_cluster`` in
``tests/test_mtm.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from aekit.errors import ParameterError

__all__ = ["RULES", "shear_wave_speed", "event_duration", "crack_durations", "cluster_cracks",
           "CrackClusterer", "Joined", "ClosedEvent", "event_centroids"]

#: Clustering rules accepted by :func:`cluster_cracks` and :class:`CrackClusterer`.
RULES = ("shared-particle", "distance")

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


# ------------------------------------------------------------------------------------------------
# wave speed and event duration
# ------------------------------------------------------------------------------------------------
def shear_wave_speed(E: float | npt.ArrayLike, nu: float | npt.ArrayLike,
                     rho: float | npt.ArrayLike) -> float | FloatArray:
    r"""Shear-wave speed of an isotropic elastic solid, :math:`V_s = \sqrt{E / (2(1+\nu)\rho)}`.

    Parameters
    ----------
    E : float or array_like
        Young's modulus in Pa (the specimen's measured or calibrated macro modulus).
    nu : float or array_like
        Poisson's ratio, in (-1, 0.5).
    rho : float or array_like
        Bulk density in kg/m^3 (for a DEM specimen: particle density times (1 - porosity)).

    Returns
    -------
    float or ndarray
        ``V_s`` in m/s.

    Raises
    ------
    ParameterError
        If ``E`` or ``rho`` is not positive or ``nu`` is outside (-1, 0.5).

    Examples
    --------
    >>> shear_wave_speed(2.5, 0.25, 1.0)          # G = E / (2 (1 + nu)) = 1
    1.0
    >>> round(shear_wave_speed(27.59e9, 0.2, 3000.0))
    1958
    """
    E_a, nu_a, rho_a = (np.asarray(v, dtype=np.float64) for v in (E, nu, rho))
    if not np.all(np.isfinite(E_a) & (E_a > 0)):
        raise ParameterError("E", E, "Young's modulus must be a positive finite number of Pa")
    if not np.all((nu_a > -1.0) & (nu_a < 0.5)):
        raise ParameterError("nu", nu, "Poisson's ratio must lie in (-1, 0.5)")
    if not np.all(np.isfinite(rho_a) & (rho_a > 0)):
        raise ParameterError("rho", rho, "density must be a positive finite number of kg/m^3")
    vs = np.sqrt(E_a / (2.0 * (1.0 + nu_a) * rho_a))
    return float(vs) if vs.ndim == 0 else vs


def event_duration(d_max: float | npt.ArrayLike,
                   v_s: float | npt.ArrayLike) -> float | FloatArray:
    r"""Crack duration :math:`t_d = D_{max} / (0.5 V_s)`.

    The time a crack running at half the shear-wave speed needs to cross the larger of its two
    particles (the seed authors' patent, US 2023/0123452, step 104).

    Parameters
    ----------
    d_max : float or array_like
        Diameter of the larger of the crack's two particles, in m.
    v_s : float or array_like
        Shear-wave speed in m/s (:func:`shear_wave_speed`).

    Returns
    -------
    float or ndarray
        ``t_d`` in s.

    Raises
    ------
    ParameterError
        If a diameter or the speed is not positive.

    Examples
    --------
    >>> event_duration(0.7e-3, 2000.0)
    7e-07
    """
    d = np.asarray(d_max, dtype=np.float64)
    v = np.asarray(v_s, dtype=np.float64)
    if not np.all(np.isfinite(d) & (d > 0)):
        raise ParameterError("d_max", d_max, "particle diameters must be positive and finite (m)")
    if not np.all(np.isfinite(v) & (v > 0)):
        raise ParameterError("v_s", v_s, "the shear-wave speed must be positive and finite (m/s)")
    td = d / (0.5 * v)
    return float(td) if td.ndim == 0 else td


def crack_durations(r1: npt.ArrayLike, r2: npt.ArrayLike, v_s: float,
                    dt: float | None = None) -> FloatArray:
    """Per-crack duration ``t_d`` from the radii of the two particles of each crack.

    Parameters
    ----------
    r1, r2 : array_like
        Radii (m) of the two particles of each crack.
    v_s : float
        Shear-wave speed (m/s).
    dt : float, optional
        DEM time step (s). If given, the durations are returned in steps (float), to be used
        with step-valued crack times.

    Returns
    -------
    ndarray
        ``2 max(r1, r2) / (0.5 v_s)`` in s, or divided by ``dt``.

    Examples
    --------
    >>> crack_durations([0.35e-3, 0.21e-3], [0.28e-3, 0.21e-3], 2000.0, dt=3.5e-8)
    array([20., 12.])
    """
    d_max = 2.0 * np.maximum(np.asarray(r1, dtype=np.float64), np.asarray(r2, dtype=np.float64))
    td = np.atleast_1d(np.asarray(event_duration(d_max, v_s), dtype=np.float64))
    if dt is not None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ParameterError("dt", dt, "the time step must be positive and finite (s)")
        td = td / dt
    return td


def _check_rule(rule: str, distance: float | None) -> float:
    if rule not in RULES:
        raise ParameterError("rule", rule, f"must be one of {RULES}")
    if rule == "distance":
        if distance is None or not (math.isfinite(distance) and distance > 0):
            raise ParameterError(
                "distance", distance,
                "rule 'distance' needs a positive distance in m (the paper: one particle "
                "diameter)")
        return float(distance)
    return 0.0


def _as_ids(name: str, values: npt.ArrayLike) -> IntArray:
    a = np.asarray(values)
    if a.dtype.kind not in "iu":
        f = np.asarray(a, dtype=np.float64)  # pandas Int64 / float ids with integral values
        if not np.all(np.isfinite(f) & (f == np.round(f))):
            raise ParameterError(name, a.ravel()[:5].tolist(), "particle ids must be integers")
        a = f
    a = np.ascontiguousarray(a, dtype=np.int64).ravel()
    if a.size and a.min() < 0:
        raise ParameterError(name, a[:5].tolist(), "particle ids must be integers >= 0")
    return a


def cluster_cracks(step_or_time: npt.ArrayLike, p1: npt.ArrayLike, p2: npt.ArrayLike,
                   x: npt.ArrayLike, y: npt.ArrayLike, t_d: float | npt.ArrayLike,
                   rule: str = "shared-particle", distance: float | None = None) -> IntArray:
    """Cluster time-ordered cracks (bond breaks) into MTM events.

    Crack ``i`` joins an *active* event ``E`` when

    * ``rule="shared-particle"`` (default): one of its particles ``p1[i]``, ``p2[i]`` belongs to
      a crack of ``E`` (the patent's "affected contact of a trigger particle"), or
      ``rule="distance"``: its position lies within ``distance`` of the position of a crack
      of ``E`` (the paper's "within one particle diameter");
    * and ``time[i] - time(last crack of E) < t_d(E)``, where ``t_d(E)`` is the duration of the
      last crack that joined ``E`` (each joining crack renews it).

    A crack that qualifies for several active events merges them into one. A crack that qualifies
    for none starts a new event.

    Parameters
    ----------
    step_or_time : array_like
        Crack times (s) or DEM steps, non-decreasing.
    p1, p2 : array_like of int
        Ids (>= 0) of the two particles of each crack.
    x, y : array_like
        Crack positions (m), e.g. the contact point of the broken bond.
    t_d : float or array_like
        Duration of each crack (:func:`event_duration`), in the unit of ``step_or_time``.
    rule : {"shared-particle", "distance"}
        Spatial criterion, see above.
    distance : float, optional
        Spatial window (m) for ``rule="distance"``; required there, ignored otherwise.

    Returns
    -------
    ndarray of int64
        Event id of each crack, ``0 .. n_events - 1`` in order of each event's first crack.

    Raises
    ------
    ParameterError
        For arrays of unequal length, decreasing times, non-positive durations, negative
        particle ids, an unknown rule or a missing distance.

    See Also
    --------
    CrackClusterer : the same rule, one crack at a time (for the engine's step loop).

    Examples
    --------
    Cracks 0 and 1 share particle 7 and are 5 steps apart (t_d = 20): one event. Crack 2 shares
    particle 8 with crack 1 but comes 30 steps later: a new event.

    >>> cluster_cracks([0, 5, 35], [7, 8, 8], [3, 7, 9], [0, 0, 0], [0, 0, 0], 20.0)
    array([0, 0, 1])
    """
    t = np.ascontiguousarray(step_or_time, dtype=np.float64).ravel()
    n = t.shape[0]
    a1 = _as_ids("p1", p1)
    a2 = _as_ids("p2", p2)
    ax = np.ascontiguousarray(x, dtype=np.float64).ravel()
    ay = np.ascontiguousarray(y, dtype=np.float64).ravel()
    td = np.ascontiguousarray(np.broadcast_to(np.asarray(t_d, dtype=np.float64), (n,)))
    for name, arr in (("p1", a1), ("p2", a2), ("x", ax), ("y", ay)):
        if arr.shape[0] != n:
            raise ParameterError(name, f"length {arr.shape[0]}",
                                 f"must have one entry per crack ({n})")
    if not np.all(np.isfinite(t)):
        raise ParameterError("step_or_time", "non-finite values", "crack times must be finite")
    if n > 1 and np.any(np.diff(t) < 0):
        raise ParameterError("step_or_time", "decreasing",
                             "cracks must be given in time order (sort by time first)")
    if not np.all(np.isfinite(td) & (td > 0)):
        raise ParameterError("t_d", t_d, "crack durations must be positive and finite")
    clusterer = CrackClusterer(rule, distance)
    for i in range(n):
        clusterer.add(t[i], a1[i], a2[i], ax[i], ay[i], td[i])
    return clusterer.labels()


# ------------------------------------------------------------------------------------------------
# clustering: streaming form
# ------------------------------------------------------------------------------------------------
class Joined(NamedTuple):
    """What :meth:`CrackClusterer.add` did with a crack."""

    #: id of the event the crack now belongs to (stable while the event is active)
    event: int
    #: ids of active events merged into ``event`` by this crack (empty for most cracks)
    merged: tuple[int, ...]
    #: True when the crack started a new event
    new: bool


class ClosedEvent(NamedTuple):
    """An event that can take no more cracks (returned by :meth:`CrackClusterer.expire`)."""

    #: event id (as returned by :meth:`CrackClusterer.add`)
    event: int
    #: indices of its cracks, in the order they were added
    cracks: tuple[int, ...]
    #: time of the first and of the last crack
    t_first: float
    t_last: float


class _Event:
    __slots__ = ("cracks", "particles", "xs", "ys", "t_first", "t_last", "t_d")

    def __init__(self, t: float, t_d: float):
        self.cracks: list[int] = []
        self.particles: set[int] = set()
        self.xs: list[float] = []
        self.ys: list[float] = []
        self.t_first = t
        self.t_last = t
        self.t_d = t_d


class CrackClusterer:
    """Streaming crack clustering: the rule of :func:`cluster_cracks`, one crack at a time.

    The engine calls :meth:`add` for every bond break (in time order) and :meth:`expire` once per
    step (or whenever it wants to know which events are finished). :meth:`add` returns the event
    id the crack joined and the ids it merged, so that per-event accumulators (moment tensors)
    can be merged too. After the last crack, :meth:`close_all` returns the remaining events, and
    :meth:`labels` gives the same array as :func:`cluster_cracks` on the whole sequence.

    Parameters
    ----------
    rule : {"shared-particle", "distance"}
        Spatial criterion (see :func:`cluster_cracks`).
    distance : float, optional
        Spatial window (m) for ``rule="distance"``.

    Examples
    --------
    >>> c = CrackClusterer()
    >>> c.add(0, 7, 3, 0.0, 0.0, 20.0)
    Joined(event=0, merged=(), new=True)
    >>> c.add(5, 8, 7, 0.0, 0.0, 20.0)
    Joined(event=0, merged=(), new=False)
    >>> sorted(c.particles(0)), c.centroid(0)
    ([3, 7, 8], (0.0, 0.0))
    >>> c.expire(24)                      # 24 - 5 < 20: still active
    []
    >>> c.expire(25)
    [ClosedEvent(event=0, cracks=(0, 1), t_first=0.0, t_last=5.0)]
    >>> c.labels()
    array([0, 0])
    """

    def __init__(self, rule: str = "shared-particle", distance: float | None = None):
        self._dist = _check_rule(rule, distance)
        self.rule = rule
        self.distance = distance
        self._active: dict[int, _Event] = {}
        self._raw: list[int] = []  # event id of each crack at the time it was added
        self._alias: dict[int, int] = {}  # merged id -> surviving id
        self._next = 0
        self._t = -math.inf

    @property
    def n_cracks(self) -> int:
        """Number of cracks added so far."""
        return len(self._raw)

    @property
    def active(self) -> tuple[int, ...]:
        """Ids of the events not yet closed by :meth:`expire` (some may be past their t_d)."""
        return tuple(sorted(self._active))

    @property
    def next_expiry(self) -> float:
        """Earliest time at which :meth:`expire` will close an event (``inf`` if none is open).

        Lets the engine skip :meth:`expire` on steps where nothing can end.
        """
        return min((ev.t_last + ev.t_d for ev in self._active.values()), default=math.inf)

    def _get(self, event: int) -> _Event:
        try:
            return self._active[self._resolve(int(event))]
        except KeyError:
            raise ParameterError("event", event,
                                 "not an active event (closed or unknown)") from None

    def particles(self, event: int) -> frozenset[int]:
        """Source ("trigger") particles of an active event: those of all its cracks."""
        return frozenset(self._get(event).particles)

    def centroid(self, event: int) -> tuple[float, float]:
        """Current source position of an active event: the mean position of its cracks (m)."""
        ev = self._get(event)
        return float(np.mean(ev.xs)), float(np.mean(ev.ys))

    def cracks(self, event: int) -> tuple[int, ...]:
        """Indices (order of :meth:`add`) of the cracks of an active event."""
        return tuple(sorted(self._get(event).cracks))

    def _resolve(self, e: int) -> int:
        while e in self._alias:
            e = self._alias[e]
        return e

    def _qualifies(self, ev: _Event, t: float, p1: int, p2: int, x: float, y: float) -> bool:
        if not t - ev.t_last < ev.t_d:
            return False
        if self.rule == "shared-particle":
            return p1 in ev.particles or p2 in ev.particles
        d2 = self._dist * self._dist
        return any((x - xc) ** 2 + (y - yc) ** 2 <= d2 for xc, yc in zip(ev.xs, ev.ys))

    def add(self, time: float, p1: int, p2: int, x: float, y: float, t_d: float) -> Joined:
        """Add one crack; return the event it joined.

        Parameters
        ----------
        time : float
            Crack time or step (not earlier than the previous crack's).
        p1, p2 : int
            The two particle ids.
        x, y : float
            Crack position (m).
        t_d : float
            The crack's duration, in the unit of ``time``.

        Returns
        -------
        Joined
            ``(event, merged, new)``.

        Raises
        ------
        ParameterError
            If ``time`` is earlier than the previous crack's or ``t_d`` is not positive.
        """
        time = float(time)
        t_d = float(t_d)
        if time < self._t:
            raise ParameterError("time", time, f"cracks must come in time order (last {self._t})")
        if not (t_d > 0 and math.isfinite(t_d)):
            raise ParameterError("t_d", t_d, "crack duration must be positive and finite")
        self._t = time
        p1, p2 = int(p1), int(p2)
        cands = sorted(e for e, ev in self._active.items()
                       if self._qualifies(ev, time, p1, p2, x, y))
        if not cands:
            eid = self._next
            self._next += 1
            ev = _Event(time, t_d)
            self._active[eid] = ev
            merged: tuple[int, ...] = ()
        else:
            eid = cands[0]
            ev = self._active[eid]
            merged = tuple(cands[1:])
            for o in merged:
                other = self._active.pop(o)
                ev.cracks.extend(other.cracks)
                ev.particles |= other.particles
                ev.xs.extend(other.xs)
                ev.ys.extend(other.ys)
                ev.t_first = min(ev.t_first, other.t_first)
                self._alias[o] = eid
        ev.cracks.append(len(self._raw))
        ev.particles.update((p1, p2))
        ev.xs.append(float(x))
        ev.ys.append(float(y))
        ev.t_last = time
        ev.t_d = t_d
        self._raw.append(eid)
        return Joined(eid, merged, not cands)

    def _close(self, eids: Sequence[int]) -> list[ClosedEvent]:
        out = []
        for e in sorted(eids):
            ev = self._active.pop(e)
            out.append(ClosedEvent(e, tuple(sorted(ev.cracks)), ev.t_first, ev.t_last))
        return out

    def expire(self, now: float) -> list[ClosedEvent]:
        """Close and return the events that no crack at time ``now`` or later can join.

        Parameters
        ----------
        now : float
            Current time or step (same unit as the crack times).

        Returns
        -------
        list of ClosedEvent
            In order of event id; empty when nothing expired.
        """
        now = float(now)
        return self._close([e for e, ev in self._active.items() if not now - ev.t_last < ev.t_d])

    def close_all(self) -> list[ClosedEvent]:
        """Close every remaining event (end of the run)."""
        return self._close(list(self._active))

    def labels(self) -> IntArray:
        """Event id of every crack added so far, numbered as :func:`cluster_cracks` numbers them.

        Returns
        -------
        ndarray of int64
            ``0 .. n_events - 1`` in order of each event's first crack.
        """
        out = np.empty(len(self._raw), dtype=np.int64)
        newid: dict[int, int] = {}
        for i, e in enumerate(self._raw):
            r = self._resolve(e)
            out[i] = newid.setdefault(r, len(newid))
        return out


def event_centroids(event_id: npt.ArrayLike, x: npt.ArrayLike,
                    y: npt.ArrayLike) -> tuple[FloatArray, FloatArray, IntArray]:
    """Source position (geometric centre of its cracks) and crack count of each event.

    Parameters
    ----------
    event_id : array_like of int
        Event of each crack, ``0 .. n_events - 1`` (:func:`cluster_cracks`).
    x, y : array_like
        Crack positions (m).

    Returns
    -------
    cx, cy : ndarray
        Mean crack position of each event (m).
    n_cracks : ndarray of int64
        Number of cracks in each event.

    Examples
    --------
    >>> cx, cy, n = event_centroids([0, 0, 1], [0.0, 2.0, 5.0], [1.0, 3.0, 0.0])
    >>> cx, cy, n
    (array([1., 5.]), array([2., 0.]), array([2, 1]))
    """
    ev = np.asarray(event_id, dtype=np.int64)
    ax = np.asarray(x, dtype=np.float64)
    ay = np.asarray(y, dtype=np.float64)
    if ev.size and ev.min() < 0:
        raise ParameterError("event_id", ev.min(), "event ids must be >= 0")
    if not (ev.shape == ax.shape == ay.shape):
        raise ParameterError("x", ax.shape, f"x, y and event_id must have one shape {ev.shape}")
    n = np.bincount(ev).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = np.bincount(ev, weights=ax, minlength=n.size) / n
        cy = np.bincount(ev, weights=ay, minlength=n.size) / n
    return cx, cy, n
