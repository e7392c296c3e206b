"""Moment-tensor AE events (MTM, Hazzard & Young) from the bond breaks of a DEM run.

The math behind the MTM catalogue: crack clustering into events, the moment tensor of an event,
its scalar moment, magnitude, radiated energy and source type, and the Catalogue of events. The
DEM engine records the cracks and accumulates the contact-force changes; everything here is a
pure function over numpy arrays (plus one small streaming class for the engine's step loop).
Modules: :mod:`dem.mtm.clustering`, :mod:`dem.mtm.tensor`, :mod:`dem.mtm.catalogue`.

Formulas, sources and the decisions taken are in ``docs/theory_mtm.md``. In short:

* a crack joins an *active* event when it shares a particle with one of the event's cracks
  (``rule="shared-particle"``, the default: the seed authors' patent) or lies within
  ``distance`` of one of them (``rule="distance"``: the paper's "within one particle diameter"),
  and comes less than the event's current duration ``t_d`` after the event's last crack;
  each joining crack renews ``t_d`` with its own ``D_max / (0.5 V_s)``;
* a crack that could join several active events merges them (single linkage);
* ``M_ij = sym(sum_c dF_i R_j)``, ``M0 = sqrt(sum m_k^2 / 2)``, ``Mw = 2/3 log10 M0 - 6``,
  ``log10 E = 1.5 Mw + 4.8``; the event takes the tensor and the time of its maximum ``M0``.

In 2D the DEM forces are per metre of thickness (PFC2D convention, ``t = 1 m``), so ``M0``, ``Mw``
and ``E`` describe a 1 m thick slab.

Examples
--------
>>> import numpy as np
>>> from dem import mtm
>>> M = np.array([[0.0, 1e3], [1e3, 0.0]])          # a shear couple of 1 kN m
>>> float(mtm.scalar_moment(M))
1000.0
>>> float(mtm.moment_magnitude(1e3))
-4.0
>>> round(float(mtm.energy_from_mw(-4.0)), 4)
0.0631
"""

from __future__ import annotations

from dem.mtm.catalogue import MTM_UNITS, build_catalogue
from dem.mtm.clustering import (RULES, ClosedEvent, CrackClusterer, Joined, cluster_cracks,
                                crack_durations, event_centroids, event_duration,
                                shear_wave_speed)
from dem.mtm.tensor import (energy_from_mw, event_peak, moment_magnitude, moment_tensor,
                            principal_moments, r_ratio, scalar_moment, source_type,
                            update_peaks)

__all__ = [
    "RULES",
    "MTM_UNITS",
    "shear_wave_speed",
    "event_duration",
    "crack_durations",
    "cluster_cracks",
    "CrackClusterer",
    "Joined",
    "ClosedEvent",
    "event_centroids",
    "moment_tensor",
    "principal_moments",
    "scalar_moment",
    "moment_magnitude",
    "energy_from_mw",
    "r_ratio",
    "source_type",
    "event_peak",
    "update_peaks",
    "build_catalogue",
]

