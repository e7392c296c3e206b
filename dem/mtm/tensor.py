"""Moment tensors and what follows from them: M0, Mw (Hanks-Kanamori), energy, R ratio, type.

``Mw`` comes from :func:`aekit.stats.magnitude_from_moment`, the one home of the
Hanks-Kanamori formula; :func:`moment_magnitude` adds the DEM's decision for ``M0 = 0``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from aekit.errors import ParameterError
from aekit.stats.magnitudes import magnitude_from_moment

__all__ = ["moment_tensor", "principal_moments", "scalar_moment", "moment_magnitude",
           "energy_from_mw", "r_ratio", "source_type", "event_peak", "update_peaks"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _sym(M: FloatArray) -> FloatArray:
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def moment_tensor(dF: npt.ArrayLike, lever: npt.ArrayLike, event: npt.ArrayLike | None = None,
                  n_events: int | None = None) -> FloatArray:
    r"""Moment tensor :math:`M_{ij} = \tfrac12 \sum_c (\Delta F_i R_j + \Delta F_j R_i)`.

    Hazzard & Young (2002) / the seed patent: the sum runs over the contacts of the event's
    source particles, ``dF`` is each contact's force change since the event began and ``lever``
    the vector from the event centre to the contact point.

    Sign convention (seismology's equivalent body forces): ``dF`` is the change of the force the
    source region exerts *on its surroundings* at each contact, i.e. minus the change of the
    force on the source particles. Then an opening (tensile) crack, whose particles push their
    neighbours outwards, has a positive trace and a positive R ratio. With the force *on* the
    source particles every tensor changes sign (M0 is unchanged, but tensile and implosive
    swap).

    Parameters
    ----------
    dF : array_like, shape (..., n_contacts, d)
        Contact force changes (N; per metre of thickness in 2D).
    lever : array_like, same shape as ``dF``
        Lever arms ``x_contact - x_event`` (m).
    event : array_like of int, shape (n_contacts,), optional
        For flat contact lists (``dF`` of shape (n_contacts, d)): the event of each contact.
        The result then has one tensor per event.
    n_events : int, optional
        Number of events when ``event`` is given (default ``max(event) + 1``).

    Returns
    -------
    ndarray, shape (..., d, d) or (n_events, d, d)
        Symmetric moment tensors (N m).

    Examples
    --------
    A shear couple: forces +-f along x at y = +-h, so ``M_xy = M_yx = f h`` after symmetrising.

    >>> dF = [[1.0, 0.0], [-1.0, 0.0]]
    >>> lever = [[0.0, 0.5], [0.0, -0.5]]
    >>> moment_tensor(dF, lever)
    array([[0. , 0.5],
           [0.5, 0. ]])
    """
    f = np.asarray(dF, dtype=np.float64)
    r = np.asarray(lever, dtype=np.float64)
    if f.shape != r.shape or f.ndim < 2:
        raise ParameterError("lever", r.shape,
                             f"must have the shape of dF {f.shape}, (..., n_contacts, d)")
    if event is None:
        M = np.einsum("...ci,...cj->...ij", f, r)
        return _sym(M)
    ev = np.asarray(event, dtype=np.int64)
    if f.ndim != 2 or ev.shape != f.shape[:1]:
        raise ParameterError("event", ev.shape, "needs flat dF, lever (n_contacts, d) and "
                             "one event id per contact")
    if ev.size and ev.min() < 0:
        raise ParameterError("event", int(ev.min()), "event ids must be >= 0")
    n_ev = int(n_events) if n_events is not None else (int(ev.max()) + 1 if ev.size else 0)
    d = f.shape[1]
    M = np.zeros((n_ev, d, d))
    np.add.at(M, ev, f[:, :, None] * r[:, None, :])
    return _sym(M)


def principal_moments(M: npt.ArrayLike) -> FloatArray:
    """Eigenvalues of the symmetric part of moment tensors, ascending (always real).

    Parameters
    ----------
    M : array_like, shape (..., d, d)
        Moment tensors (N m). A non-symmetric tensor is replaced by its symmetric part.

    Returns
    -------
    ndarray, shape (..., d)
        Principal moments (N m), ascending.

    Examples
    --------
    >>> principal_moments([[1.0, 2.0], [2.0, 1.0]])
    array([-1.,  3.])
    """
    A = np.asarray(M, dtype=np.float64)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ParameterError("M", A.shape, "moment tensors must have shape (..., d, d)")
    return np.linalg.eigvalsh(_sym(A))


def scalar_moment(M: npt.ArrayLike) -> float | FloatArray:
    r"""Scalar moment :math:`M_0 = \sqrt{\sum_j m_j^2 / 2}` from the principal moments.

    Parameters
    ----------
    M : array_like, shape (..., d, d)
        Moment tensors (N m); the symmetric part is used.

    Returns
    -------
    float or ndarray
        ``M0`` (N m).

    Examples
    --------
    >>> float(scalar_moment([[2.0, 0.0], [0.0, 2.0]]))      # isotropic (m, m): M0 = m
    2.0
    """
    m = principal_moments(M)
    m0 = np.sqrt(np.sum(m * m, axis=-1) / 2.0)
    return float(m0) if m0.ndim == 0 else m0


def moment_magnitude(m0: float | npt.ArrayLike) -> float | FloatArray:
    r"""Moment magnitude :math:`M_w = \tfrac23 \log_{10} M_0 - 6` (Hanks & Kanamori, M0 in N m).

    The formula is :func:`aekit.stats.magnitude_from_moment` (its one home). The DEM adds one
    decision of its own: ``M0 = 0`` gives ``Mw = -inf`` instead of an error. A DEM event has a
    zero moment when no contact force of its source particles changed while it was active (a
    crack between two particles with no other contact); it is a real event with a crack count,
    so it stays in the catalogue, and ``-inf`` puts it below every magnitude of completeness.
    For a measured (lab) moment, zero is bad input, hence the error there.

    Parameters
    ----------
    m0 : float or array_like
        Scalar moment (N m), >= 0 (0 gives ``-inf``).

    Returns
    -------
    float or ndarray

    Raises
    ------
    ParameterError
        For a negative or non-finite moment.

    Examples
    --------
    >>> float(moment_magnitude(1.0))
    -6.0
    >>> moment_magnitude([0.0, 1e9])
    array([-inf,   0.])
    """
    a = np.asarray(m0, dtype=np.float64)
    if not np.all(np.isfinite(a) & (a >= 0)):
        raise ParameterError("m0", m0, "scalar moments must be finite and >= 0 (N m)")
    flat = a.reshape(-1)
    mw = np.full(flat.shape, -np.inf)
    pos = flat > 0
    mw[pos] = magnitude_from_moment(flat[pos])
    mw = mw.reshape(a.shape)
    return float(mw) if mw.ndim == 0 else mw


def energy_from_mw(mw: float | npt.ArrayLike) -> float | FloatArray:
    r"""Radiated energy from the magnitude, :math:`\log_{10} E = 1.5 M_w + 4.8` (E in J).

    Parameters
    ----------
    mw : float or array_like
        Moment magnitude.

    Returns
    -------
    float or ndarray
        Energy in J.

    Examples
    --------
    >>> float(energy_from_mw(-6.0)) == 10 ** -4.2
    True
    """
    a = np.asarray(mw, dtype=np.float64)
    e = 10.0 ** (1.5 * a + 4.8)
    return float(e) if e.ndim == 0 else e


def r_ratio(M: npt.ArrayLike) -> float | FloatArray:
    r"""Feignier & Young (1992) R ratio of moment tensors.

    .. math:: R = 100\,\frac{\operatorname{tr} M}{|\operatorname{tr} M|
              + \sum_i |m_i - \operatorname{tr} M / n|}

    with ``n`` the dimension (2 in 2D). +100 is a pure expansion, 0 a pure double couple, -100 a
    pure implosion. A zero tensor gives NaN.

    Parameters
    ----------
    M : array_like, shape (..., d, d)
        Moment tensors.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> float(r_ratio([[1.0, 0.0], [0.0, -1.0]]))
    0.0
    >>> float(r_ratio([[-3.0, 0.0], [0.0, -3.0]]))
    -100.0
    """
    m = principal_moments(M)
    n = m.shape[-1]
    tr = np.sum(m, axis=-1)
    den = np.abs(tr) + np.sum(np.abs(m - tr[..., None] / n), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        R = np.where(den > 0, 100.0 * tr / np.where(den > 0, den, 1.0), np.nan)
    return float(R) if R.ndim == 0 else R


def source_type(M: npt.ArrayLike, thresholds: tuple[float, float] = (-30.0, 30.0)
                ) -> str | npt.NDArray[np.object_]:
    """Source type from the R ratio: ``"implosive"`` / ``"shear"`` / ``"tensile"``.

    ``R < lo`` is implosive, ``lo <= R <= hi`` shear, ``R > hi`` tensile. A zero tensor (R
    undefined) gives ``"undefined"``.

    Parameters
    ----------
    M : array_like, shape (..., d, d)
        Moment tensors.
    thresholds : (float, float)
        ``(lo, hi)``. The default +-30 is the commonly quoted split; the Zhao et al. (2021)
        PFC scripts use ``(-45, 46)``.

    Returns
    -------
    str or ndarray of str (object)

    Examples
    --------
    >>> source_type([[1.0, 0.0], [0.0, 1.0]])
    'tensile'
    >>> source_type([[[0.0, 1.0], [1.0, 0.0]], [[-1.0, 0.0], [0.0, -1.0]]])
    array(['shear', 'implosive'], dtype=object)
    """
    lo, hi = (float(v) for v in thresholds)
    if not (lo <= hi):
        raise ParameterError("thresholds", thresholds, "need lo <= hi")
    R = np.asarray(r_ratio(M))
    out = np.where(R < lo, "implosive", np.where(R > hi, "tensile", "shear")).astype(object)
    out[np.isnan(R)] = "undefined"
    return str(out[()]) if out.ndim == 0 else out


# ------------------------------------------------------------------------------------------------
# peak of M0 during an event
# ------------------------------------------------------------------------------------------------
def event_peak(steps: npt.ArrayLike, tensors: npt.ArrayLike) -> tuple[int, FloatArray, float]:
    """The step of maximum scalar moment in one event's M(t) series, and the tensor there.

    The event takes this step as its time (the patent: "the value of the maximum scalar moment
    ... is used as the actual value, and the time generating the value is the occurrence
    time"). On ties the earliest step wins.

    Parameters
    ----------
    steps : array_like of int, shape (n,)
        Steps at which the tensor was evaluated.
    tensors : array_like, shape (n, d, d)
        The event's moment tensor at those steps.

    Returns
    -------
    step : int
    M : ndarray, shape (d, d)
        Symmetrised tensor at that step.
    m0 : float

    Examples
    --------
    >>> M = [[[0, 1], [1, 0]], [[0, 3], [3, 0]], [[0, 2], [2, 0]]]
    >>> step, M_peak, m0 = event_peak([10, 11, 12], M)
    >>> step, m0
    (11, 3.0)
    """
    s = np.asarray(steps)
    T = np.asarray(tensors, dtype=np.float64)
    if T.ndim != 3 or s.shape != T.shape[:1] or s.size == 0:
        raise ParameterError("tensors", T.shape, "need a non-empty (n, d, d) series, one per step")
    m0 = np.atleast_1d(scalar_moment(T))
    k = int(np.argmax(m0))
    return int(s[k]), _sym(T[k]), float(m0[k])


def update_peaks(peak_m0: FloatArray, peak_step: IntArray, peak_M: FloatArray,
                 M_now: npt.ArrayLike, step: int,
                 rows: npt.ArrayLike | None = None) -> npt.NDArray[np.bool_]:
    """Keep, per event, the tensor and step of maximum M0 seen so far (in place).

    The engine calls this every step with the current tensors of its active events; the result
    equals :func:`event_peak` over the whole series (earliest step on ties).

    Parameters
    ----------
    peak_m0 : ndarray, shape (n_events,)
        Best M0 so far (start with ``-inf``); updated in place.
    peak_step : ndarray of int, shape (n_events,)
        Step of that M0; updated in place.
    peak_M : ndarray, shape (n_events, d, d)
        Tensor at that step; updated in place.
    M_now : array_like, shape (k, d, d)
        Current tensors of the events in ``rows``.
    step : int
        Current step.
    rows : array_like of int, shape (k,), optional
        Which events ``M_now`` belongs to (default: all, in order).

    Returns
    -------
    ndarray of bool, shape (k,)
        Which of the given events got a new peak.

    Examples
    --------
    >>> m0 = np.full(1, -np.inf); st = np.zeros(1, np.int64); PM = np.zeros((1, 2, 2))
    >>> for k, a in enumerate([1.0, 3.0, 2.0]):
    ...     _ = update_peaks(m0, st, PM, [[[0, a], [a, 0]]], 10 + k)
    >>> m0, st
    (array([3.]), array([11]))
    """
    Mn = _sym(np.asarray(M_now, dtype=np.float64))
    idx = np.arange(peak_m0.shape[0]) if rows is None else np.asarray(rows, dtype=np.int64)
    if Mn.shape[0] != idx.shape[0]:
        raise ParameterError("M_now", Mn.shape, f"need one tensor per row ({idx.shape[0]})")
    m0 = np.atleast_1d(scalar_moment(Mn)) if Mn.shape[0] else np.zeros(0)
    better = m0 > peak_m0[idx]
    sel = idx[better]
    peak_m0[sel] = m0[better]
    peak_step[sel] = int(step)
    peak_M[sel] = Mn[better]
    return better
