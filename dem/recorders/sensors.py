"""PVBM sensor recorder: velocity traces of monitoring points (``RunResult.sensors``).

Attached when the scene has sensor points. Sensor s averages the velocities of the particles
within ``radius`` of its point (the nearest one for radius 0), weighted by radius, along its
direction, every ``every`` steps; the axial strain is kept at every sample. The result is an
:class:`aekit.core.Stream` of step-indexed traces (m/s); in the run folder ``sensors.npz``
(readable by ``aekit.read``), ``sensor_strain.npy`` and the PVBM hits (:func:`dem.pvbm.analyse`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aekit.utils import atomic_write
from dem._kernels.record import INSENS, ISTEP
from dem._kernels.state import SensorBuf
from dem.recorders.base import Recorder

__all__ = ["SensorRecorder", "idle_buffer"]


def idle_buffer() -> SensorBuf:
    """The kernel's sensor buffer of a scene without sensors (no sensor, nothing written)."""
    return SensorBuf(np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0),
                     np.zeros((0, 2)), np.zeros((0, 1)), np.zeros(1), 1)


class SensorRecorder(Recorder):
    """Monitoring points of ``scene.sensors``."""

    name = "sensors"
    slot = "sensors"

    def __init__(self, sensors):
        self.spec = sensors
        self.severy = int(sensors.every)
        self.parts: list[np.ndarray] = []
        self.strain_parts: list[np.ndarray] = []
        self.first = 0

    def start(self, sim) -> None:
        ps, pc = sim.state.particles.ps, sim.state.particles.pc
        x, y, r = ps[:, 0], ps[:, 1], pc[:, 0]
        ptr, part, w, dirs = [0], [], [], []
        for s in self.spec.points:
            d = np.hypot(x - s.x, y - s.y)
            idx = np.array([int(np.argmin(d))])
            if self.spec.radius > 0:
                near = np.nonzero(d <= self.spec.radius)[0]
                if near.size:
                    idx = near
            ww = r[idx] / r[idx].sum()
            part.extend(int(i) for i in idx)
            w.extend(float(v) for v in ww)
            ptr.append(len(part))
            nn = math.hypot(s.dx, s.dy)
            dirs.append((s.dx / nn, s.dy / nn))
        self.sptr = np.array(ptr, np.int64)
        self.spart = np.array(part, np.int64)
        self.sw = np.array(w, np.float64)
        self.sdir = np.array(dirs, np.float64)
        self.first = int(sim.state.clock.ris[ISTEP])

    @property
    def n_sensors(self) -> int:
        return int(self.sptr.shape[0] - 1)

    def buffer(self, sim, nsteps: int) -> SensorBuf:
        sim.state.clock.ris[INSENS] = 0
        ns = nsteps // self.severy + 2
        return SensorBuf(self.sptr, self.spart, self.sw, self.sdir,
                         np.zeros((self.n_sensors, ns)), np.zeros(ns), self.severy)

    def collect(self, sim, buf: SensorBuf) -> None:
        nsr = int(sim.state.clock.ris[INSENS])
        if nsr:
            self.parts.append(buf.sbuf[:, :nsr].copy())
            self.strain_parts.append(buf.sstrain[:nsr].copy())

    def data(self) -> tuple[np.ndarray, np.ndarray]:
        d = (np.concatenate(self.parts, axis=1) if self.parts
             else np.zeros((self.n_sensors, 0)))
        s = np.concatenate(self.strain_parts) if self.strain_parts else np.zeros(0)
        return d, s

    def state(self, sim):
        d, s = self.data()
        return ({"sptr": self.sptr, "spart": self.spart, "sw": self.sw, "sdir": self.sdir,
                 "data": d, "strain": s}, {"first": self.first})

    def restore(self, sim, arrays, meta) -> None:
        for k in ("sptr", "spart", "sw", "sdir"):
            setattr(self, k, np.array(arrays[k]))
        d, s = np.array(arrays["data"]), np.array(arrays["strain"])
        self.parts = [d] if d.shape[1] else []
        self.strain_parts = [s] if s.shape[0] else []
        self.first = int(meta["first"])

    def result(self, sim) -> dict:
        from aekit.core import Stream, Trace
        data, sstrain = self.data()
        st = Stream()
        pc = sim.state.particles.pc
        for s, pt in enumerate(self.spec.points):
            idx = self.spart[self.sptr[s]:self.sptr[s + 1]]
            st.append(Trace(np.ascontiguousarray(data[s]), delta=sim.dt * self.severy,
                            axis="step", start_index=-(-self.first // self.severy),
                            units="m/s", channel=pt.name or f"s{s}", position=(pt.x, pt.y, 0.0),
                            direction=tuple(self.sdir[s]) + (0.0,),
                            particles=[int(v) for v in idx], step_every=self.severy,
                            mass=float(pc[idx, 1].sum()), source="dem-pvbm"))
        return {"sensors": st, "sensor_strain": sstrain}

    def write(self, result, folder: Path) -> list[str]:
        chans = {tr.stats.channel: tr.data for tr in result.sensors}
        s0 = result.sensors[0].stats
        with atomic_write(folder / "sensors.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, sampling_rate=np.array(1.0 / s0.delta), units=np.array("m/s"),
                         axis=np.array("step"), start_index=np.array(s0.start_index),
                         step_every=np.array(int(s0.get("step_every", 1))), **chans)
        with atomic_write(folder / "sensor_strain.npy") as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, result.sensor_strain)
        from dem import pvbm
        masses = {tr.stats.channel: tr.stats.mass for tr in result.sensors}
        steps = (s0.start_index + np.arange(result.sensor_strain.size)) * s0.step_every
        strain = ((steps, result.sensor_strain) if result.sensor_strain.size > 1
                  else result.sensor_strain)
        hits = pvbm.analyse(result.sensors, strain, particle_mass=masses)
        hits.write(folder / "pvbm_hits.parquet")
        result.records["pvbm_hits"] = hits
        return ["sensors.npz", "sensor_strain.npy", "pvbm_hits.parquet"]
