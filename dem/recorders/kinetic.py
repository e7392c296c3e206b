"""Kinetic-energy recorder: the specimen's kinetic energy every N steps (the worked example).

The whole recorder is this file. A scene attaches it with
``scene.record.recorders = {"kinetic": {"every": 200}}`` (in a TOML config:
``[record.recorders.kinetic]`` / ``every = 200``); the run then has
``result.records["kinetic"]``, a DataFrame ``step, time (s), strain, translational,
rotational, kinetic (J)``, and the run folder ``kinetic.csv``. The paper's discussion of radiated
energy compares the kinetic energy released by the bond breaks with the MTM energies.

``E_k = 1/2 sum m |v|^2 + 1/2 sum I w^2`` over all particles, with the velocities the state
holds after a step, ``v(n+1/2)``; masses are per ``thickness`` of the specimen (J for a slab of
that thickness, J/m with the PFC2D convention ``t = 1 m``).

Examples
--------
>>> import numpy as np
>>> from dem.packing import ParticleSet
>>> from dem.scene import Scene, Loading, Material, TimeStep
>>> from dem.stepper import Simulation
>>> p = ParticleSet([0.0, 0.01], [0.0, 0.0], [1e-3, 1e-3], np.zeros((0, 2)))
>>> sc = Scene(material=Material(damping=0.0), loading=Loading(platens=False),
...            timestep=TimeStep(dt=1e-7))
>>> sc.record.recorders = {"kinetic": {"every": 5}}
>>> sim = Simulation(sc, particles=p)
>>> sim.velocities[:, 0] = [2.0, 0.0]          # one free disc at 2 m/s: E = m v^2 / 2 = 2 m
>>> _ = sim.run(max_steps=10, progress=False)
>>> ek = sim.result().records["kinetic"]
>>> ek["step"].tolist(), bool(np.allclose(ek["kinetic"], 2.0 * sim.pc[0, 1]))
([0, 5, 10], True)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from aekit.errors import ParameterError
from aekit.utils import atomic_write
from dem._kernels.record import RSTRAIN
from dem.recorders.base import Recorder

__all__ = ["KineticEnergy", "RECORDER"]


class KineticEnergy(Recorder):
    """Translational and rotational kinetic energy of all particles every ``every`` steps."""

    name = "kinetic"

    def __init__(self, every: int = 100):
        if not (isinstance(every, int) and every >= 1):
            raise ParameterError("record.recorders.kinetic.every", every,
                                 "must be an integer number of steps >= 1")
        self.every = every
        self.rows: list[tuple[float, ...]] = []

    @classmethod
    def from_options(cls, options: dict) -> KineticEnergy:
        unknown = set(options) - {"every"}
        if unknown:
            raise ParameterError("record.recorders.kinetic", sorted(unknown),
                                 "unknown option (known: every)")
        return cls(**options)

    def begin_run(self, sim) -> None:
        if sim.step == 0 and not self.rows:
            self.sample(sim)

    def sample(self, sim) -> None:
        ps, pc = sim.state.particles.ps, sim.state.particles.pc
        et = 0.5 * float((pc[:, 1] * (ps[:, 2] ** 2 + ps[:, 3] ** 2)).sum())
        er = 0.5 * float((pc[:, 2] * ps[:, 4] ** 2).sum())
        self.rows.append((sim.step, sim.step * sim.dt, float(sim.state.clock.rs[RSTRAIN]),
                          et, er, et + er))

    def _table(self) -> np.ndarray:
        return np.array(self.rows, dtype=np.float64).reshape(-1, 6)

    def state(self, sim):
        return {"rows": self._table()}, {}

    def restore(self, sim, arrays, meta) -> None:
        self.rows = [tuple(r) for r in np.array(arrays["rows"])]

    def result(self, sim) -> dict:
        a = self._table()
        return {"kinetic": pd.DataFrame({
            "step": a[:, 0].astype(np.int64), "time": a[:, 1], "strain": a[:, 2],
            "translational": a[:, 3], "rotational": a[:, 4], "kinetic": a[:, 5]})}

    def write(self, result, folder: Path) -> list[str]:
        with atomic_write(folder / "kinetic.csv") as tmp:
            result.records["kinetic"].to_csv(tmp, index=False, float_format="%.10g")
        return ["kinetic.csv"]


#: what :func:`dem.recorders.attach` instantiates for ``record.recorders["kinetic"]``
RECORDER = KineticEnergy
