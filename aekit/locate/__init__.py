"""AE source location: arrival pickers, event association, 2D/3D location with uncertainty.

- :func:`locate`: hits (a :class:`~aekit.catalogue.Catalogue`) + a :class:`SensorArray` + a wave
  speed -> located events with ``x, y (, z)``, residual, standard errors and error ellipse;
- :func:`pick_hits` and the pickers :func:`pick_aic`, :func:`pick_hinkley`,
  :func:`pick_threshold` (sub-sample);
- :func:`associate`: hits -> events by travel window;
- :class:`SensorArray` (TOML, mapping, traces with positions), :class:`Outline`,
  :class:`Velocity` (isotropic or transversely isotropic), :func:`read_setup`;
- :func:`fit_velocity` (homogeneous) and :func:`fit_ti_velocity` (bedding) from known sources;
- :func:`plot_locations`: located events on the specimen outline (with MTM centroids);
- :mod:`aekit.locate.pvbm`: the DEM side (PVBM sensor layouts, P-wave speed).

Method and accuracy: ``docs/location.md``.
"""

from aekit.locate.api import EVENT_COLUMNS, fit_ti_velocity, fit_velocity, locate, pick_hits
from aekit.locate.associate import associate, default_window
from aekit.locate.geometry import Outline, SensorArray, Velocity, read_setup
from aekit.locate.pickers import PICKERS, aic, pick, pick_aic, pick_hinkley, pick_threshold
from aekit.locate.plot import plot_locations
from aekit.locate.solver import Solution, TravelTimeGrid, solve_event

__all__ = ["locate", "pick_hits", "fit_velocity", "fit_ti_velocity", "EVENT_COLUMNS", "associate", "default_window",
           "Outline", "SensorArray", "Velocity", "read_setup", "PICKERS", "pick", "pick_aic",
           "pick_hinkley", "pick_threshold", "aic", "plot_locations", "Solution",
           "TravelTimeGrid", "solve_event"]
