"""dem: a numba 2D bonded-particle DEM (PFC2D-like linear + parallel bond + smooth joint).

The public API:

* :mod:`dem.scene`: the :class:`Scene` dataclasses;
* :func:`dem.packing.generate_specimen` and :class:`dem.packing.ParticleSet`;
* :class:`dem.stepper.Simulation` (``run``, ``advance``, ``save``/``load``) and
  :class:`dem.result.RunResult`;
* :func:`dem.runfolder.run_to_folder`, a run into a folder (what ``aekit simulate`` writes);
* :func:`dem.presets.longmaxi_shale`, the source paper's test.

The data flow and the parts: docs/architecture.md.

Examples
--------
>>> import dem
>>> sc = dem.longmaxi_shale(n_particles=2000)
>>> sc.specimen.n_particles
2000
"""

from dem.calibrate import calibrate
from dem.packing import ParticleSet, generate_specimen
from dem.presets import longmaxi_shale, paper_sensors
from dem.properties import estimate_vs, young_modulus
from dem.result import RunResult
from dem.runfolder import RunFolder, run_to_folder
from dem.stepper import Simulation
from dem.scene import (JointSet, Loading, Material, Recording, Scene, Sensor, Sensors, Specimen,
                       TimeStep)
from dem.sweep import sweep  # noqa: F401  (batch runs on dask; issue 16)

__all__ = ["Scene", "Specimen", "Material", "JointSet", "Loading", "Sensor", "Sensors",
           "Recording", "TimeStep", "ParticleSet", "generate_specimen", "Simulation",
           "RunResult", "estimate_vs", "young_modulus", "longmaxi_shale", "paper_sensors",
           "run_to_folder", "RunFolder", "calibrate"]
