"""Recorders as plug-ins: attached only when asked, neutral to the others, checkpointed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aekit.errors import ParameterError
from dem.packing import ParticleSet
from dem.presets import longmaxi_shale
from dem.scene import Loading, Material, Scene, TimeStep
from dem.stepper import Simulation


def test_only_what_the_scene_asks_for_is_attached():
    sc = longmaxi_shale(n_particles=150)
    assert [r.name for r in Simulation(sc).recorders] == ["history", "cracks"]
    sc = longmaxi_shale(n_particles=150, sensors=True, mtm=True)
    sc.record.snapshot_every = 100
    sc.record.recorders = {"kinetic": {"every": 50}}
    assert [r.name for r in Simulation(sc).recorders] == ["history", "cracks", "sensors", "mtm",
                                                           "snapshots", "kinetic"]
    sc.record.recorders = {"no_such": {}}
    with pytest.raises(ParameterError, match="no_such"):
        sc.validate()
    sc.record.recorders = {"kinetic": {"every": 0}}
    with pytest.raises(ParameterError, match="every"):
        sc.validate()


def test_kinetic_energy_of_free_discs_is_half_m_v2():
    # two free discs (no contact, no damping, no platens) keep their speeds: E = sum m v^2 / 2
    # + I w^2 / 2, with m = rho pi r^2 t and I = m r^2 / 2 (independent of the DEM)
    r, rho = 1e-3, 3000.0
    p = ParticleSet([0.0, 0.01], [0.0, 0.0], [r, r], np.zeros((0, 2)))
    sc = Scene(material=Material(damping=0.0, density=rho), loading=Loading(platens=False),
               timestep=TimeStep(dt=1e-7))
    sc.record.recorders = {"kinetic": {"every": 7}}
    sim = Simulation(sc, particles=p)
    sim.velocities[:] = [[2.0, 1.0], [0.0, -3.0]]
    sim.spins[:] = [100.0, 0.0]
    res = sim.run(max_steps=30, progress=False)
    ek = res.records["kinetic"]
    m = rho * np.pi * r * r * 1.0
    inert = 0.5 * m * r * r
    assert ek["step"].tolist() == [0, 7, 14, 21, 28]
    np.testing.assert_allclose(ek["translational"], 0.5 * m * (5.0 + 9.0), rtol=1e-12)
    np.testing.assert_allclose(ek["rotational"], 0.5 * inert * 100.0 ** 2, rtol=1e-12)
    np.testing.assert_allclose(ek["kinetic"], ek["translational"] + ek["rotational"])


def _run(kinetic: bool, resume_at: int | None, tmp_path):
    sc = longmaxi_shale(n_particles=300, sensors=True, mtm=True, seed=4)
    sc.loading.velocity = 0.6
    if kinetic:
        sc.record.recorders = {"kinetic": {"every": 333}}
    sim = Simulation(sc)
    if resume_at is not None:
        sim.run(max_steps=resume_at, progress=False)
        sim = Simulation.load(sim.save(tmp_path / f"ck{kinetic}.npz"))
    return sim.run(progress=False)


def test_a_cadence_recorder_changes_nothing_else_and_resumes(tmp_path):
    plain = _run(False, None, tmp_path)
    with_ek = _run(True, None, tmp_path)
    resumed = _run(True, 1234, tmp_path)
    for res in (with_ek, resumed):
        pd.testing.assert_frame_equal(res.history, plain.history, check_exact=True)
        pd.testing.assert_frame_equal(res.cracks, plain.cracks, check_exact=True)
        pd.testing.assert_frame_equal(pd.DataFrame(res.events), pd.DataFrame(plain.events),
                                      check_exact=True)
        for a, b in zip(res.sensors, plain.sensors):
            assert a.data.tobytes() == b.data.tobytes()
    pd.testing.assert_frame_equal(resumed.records["kinetic"], with_ek.records["kinetic"],
                                  check_exact=True)
    ek = with_ek.records["kinetic"]
    assert (np.diff(ek["step"]) == 333).all() and (ek["kinetic"] >= 0).all()
    assert ek["kinetic"].max() > 0
