"""What a run returns: :class:`RunResult`, assembled from the recorders' pieces."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """What a run returns.

    Attributes
    ----------
    history : DataFrame
        ``step, time (s), strain, stress (Pa, mean of the platens), stress_top, stress_bottom,
        cracks`` every ``record.history_every`` steps.
    cracks : DataFrame
        One row per bond break: ``step, time, strain, x, y, mode (tensile/shear), i, j, fn, fs,
        moment`` (bond force/moment at break, N and N m per metre) and ``joint`` (True for a
        smooth-joint break).
    sensors : aekit.core.Stream or None
        Step-indexed velocity traces (m/s) of the monitoring points.
    sensor_strain : ndarray or None
        Axial strain at every sensor sample.
    events : DataFrame (Catalogue) or None
        MTM events (see :func:`dem.mtm.build_catalogue`).
    dt : float
        Time step (s).
    stop_reason : str
    snapshots : dict or None
        With ``record.snapshot_every``: ``step`` (k,), ``state`` (k, n, 5: x, y, vx, vy, spin)
        and ``intact_bonds`` (k,).
    records : dict
        Results of plug-in recorders by name (e.g. ``records["kinetic"]``, see
        :mod:`dem.recorders`), and what the run folder derived (``"pvbm_hits"``).
    """

    history: pd.DataFrame
    cracks: pd.DataFrame
    sensors: Any = None
    sensor_strain: npt.NDArray[np.float64] | None = None
    events: pd.DataFrame | None = None
    dt: float = 0.0
    steps: int = 0
    stop_reason: str = ""
    wall_seconds: float = 0.0
    info: dict = field(default_factory=dict)
    snapshots: dict | None = None
    records: dict = field(default_factory=dict)

    @property
    def peak_stress(self) -> float:
        """Peak axial stress (Pa) of the history (the UCS of a compression test)."""
        return float(self.history["stress"].max()) if len(self.history) else 0.0
