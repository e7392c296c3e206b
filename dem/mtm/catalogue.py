"""The MTM event catalogue: one row per event, with units (:func:`build_catalogue`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from aekit.catalogue import Catalogue, make_catalogue
from aekit.errors import ParameterError
from dem.mtm.tensor import _sym, energy_from_mw, moment_magnitude, r_ratio, scalar_moment, source_type

__all__ = ["MTM_UNITS", "build_catalogue"]

#: Units of the MTM catalogue columns (SI; 2D forces are per metre of thickness).
MTM_UNITS: dict[str, str] = {
    "time": "s",
    "step": "-",
    "strain": "-",
    "x": "m",
    "y": "m",
    "m0": "N m",
    "mw": "-",
    "energy": "J",
    "magnitude": "-",
    "n_cracks": "-",
    "source_type": "-",
    "r_ratio": "-",
    "mxx": "N m",
    "mxy": "N m",
    "myy": "N m",
}



def build_catalogue(time: npt.ArrayLike, step: npt.ArrayLike, strain: npt.ArrayLike,
                    x: npt.ArrayLike, y: npt.ArrayLike, tensor: npt.ArrayLike,
                    n_cracks: npt.ArrayLike, *,
                    thresholds: tuple[float, float] = (-30.0, 30.0),
                    settings: Mapping[str, Any] | None = None,
                    files: Sequence[str] | None = None) -> Catalogue:
    """The MTM event catalogue (source ``"mtm"``), one row per event.

    Parameters
    ----------
    time : array_like
        Event time (s): the time of maximum M0.
    step : array_like of int
        DEM step of that instant.
    strain : array_like
        Axial strain at that instant.
    x, y : array_like
        Source position (m): the geometric centre of the event's cracks.
    tensor : array_like, shape (n, d, d)
        Moment tensor at the time of maximum M0 (N m).
    n_cracks : array_like of int
        Bond breaks in each event.
    thresholds : (float, float)
        R-ratio thresholds for :func:`source_type`.
    settings : mapping, optional
        Clustering rule and parameters, V_s, thickness, ... stored in the metadata.
    files : sequence of str, optional
        Input files (run folder), stored in the metadata.

    Returns
    -------
    Catalogue
        Columns ``time, step, strain, x, y, m0, mw, energy, magnitude (= mw), n_cracks,
        source_type`` plus ``r_ratio, mxx, mxy, myy``; metadata ``source="mtm"``, units, settings.

    Examples
    --------
    >>> cat = build_catalogue([1e-6], [30], [0.004], [0.01], [0.05],
    ...                       [[[0.0, 1e3], [1e3, 0.0]]], [2])
    >>> cat[["m0", "mw", "source_type"]].to_dict("records")
    [{'m0': 1000.0, 'mw': -4.0, 'source_type': 'shear'}]
    >>> cat.attrs["source"]
    'mtm'
    """
    T = np.asarray(tensor, dtype=np.float64)
    cols = {
        "time": np.asarray(time, dtype=np.float64).ravel(),
        "step": np.asarray(step).astype(np.int64).ravel(),
        "strain": np.asarray(strain, dtype=np.float64).ravel(),
        "x": np.asarray(x, dtype=np.float64).ravel(),
        "y": np.asarray(y, dtype=np.float64).ravel(),
        "n_cracks": np.asarray(n_cracks).astype(np.int64).ravel(),
    }
    n = cols["time"].shape[0]
    if T.shape[:1] != (n,) or T.ndim != 3 or T.shape[1] != T.shape[2]:
        raise ParameterError("tensor", T.shape, f"need one (d, d) tensor per event ({n})")
    for name, arr in cols.items():
        if arr.shape[0] != n:
            raise ParameterError(name, f"length {arr.shape[0]}", f"need one value per event ({n})")
    Ts = _sym(T)
    m0 = np.atleast_1d(scalar_moment(Ts)) if n else np.zeros(0)
    mw = np.atleast_1d(moment_magnitude(m0)) if n else np.zeros(0)
    energy = np.atleast_1d(energy_from_mw(mw)) if n else np.zeros(0)
    df = pd.DataFrame({
        "time": cols["time"], "step": cols["step"], "strain": cols["strain"],
        "x": cols["x"], "y": cols["y"], "m0": m0, "mw": mw, "energy": energy,
        "magnitude": mw, "n_cracks": cols["n_cracks"],
        "source_type": (source_type(Ts, thresholds) if n else np.zeros(0, dtype=object)),
        "r_ratio": np.atleast_1d(r_ratio(Ts)) if n else np.zeros(0),
        "mxx": Ts[:, 0, 0] if n else np.zeros(0),
        "mxy": Ts[:, 0, 1] if n else np.zeros(0),
        "myy": Ts[:, 1, 1] if n else np.zeros(0),
    })
    units = {k: v for k, v in MTM_UNITS.items()}
    meta = {"r_ratio_thresholds": [float(thresholds[0]), float(thresholds[1])]}
    meta.update(settings or {})
    return make_catalogue(df, source="mtm", units=units, settings=meta, files=list(files or []))
