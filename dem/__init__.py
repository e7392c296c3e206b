"""dem: a numba 2D bonded-particle DEM (PFC2D-like linear + parallel bond + smooth joint).

The public API:

* :mod:`dem.scene`: the :class:`Scene` dataclasses;
* :func:`dem.packing.generate_specimen` and :class:`dem.packing.ParticleSet`;
* :class:`dem.engine.Simulation` (``run``, ``advance``, ``save``/``load``) and
  :class:`dem.engine.RunResult`;
* :func:`dem.presets.longmaxi_shale`, the source paper's test.

Examples
--------
>>> import dem
>>> sc = dem.longmaxi_shale(n_particles=2000)
>>> sc.specimen.n_particles
2000
"""

from dem.engine import RunResult, Simulation, estimate_vs, young_modulus
from dem.packing import ParticleSet, generate_specimen
from dem.presets import longmaxi_shale, paper_sensors
from dem.scene import (JointSet, Loading, Material, Recording, Scene, Sensor, Sensors, Specimen,
                       TimeStep)
from dem.sweep import sweep  # noqa: F401  (batch runs on dask; issue 16)

__all__ = ["Scene", "Specimen", "Material", "JointSet", "Loading", "Sensor", "Sensors",
           "Recording", "TimeStep", "ParticleSet", "generate_specimen", "Simulation",
           "RunResult", "estimate_vs", "young_modulus", "longmaxi_shale", "paper_sensors"]
