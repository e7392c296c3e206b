"""Location from PVBM sensors: one prescribed bond break in a small DEM specimen.

The break is prescribed through the public API only: in an unloaded, undamped 900-disc specimen
the two discs of the bond nearest to a chosen point get opposite velocities along their centre
line (100 m/s each) at step 0, which breaks that bond at once (the engine records it as crack 0,
at step 0); a few neighbours follow within about a disc diameter during the next steps. The nine
paper-layout monitoring points (x and y velocity each, combined into |v|) record the wave; the
first hit per sensor (threshold 1e-3 of the largest |v|, no noise in a DEM) is located with the
packing's estimated P-wave speed. Sensor spacing: 15 mm laterally, 6 mm axially.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem
from aekit.hits import detect
from aekit.locate import Outline, SensorArray, locate
from aekit.locate.pvbm import combine_components, location_sensors, p_wave_speed

W = H = 0.03
TARGET = (0.011, 0.018)


@pytest.fixture(scope="module")
def broken_bond():
    spec = dem.Specimen(n_particles=900, width=W, height=H, seed=3)
    scene = dem.Scene(specimen=spec, material=dem.Material(damping=0.0),
                      loading=dem.Loading(platens=False, max_steps=800),
                      sensors=location_sensors(W, H), record=dem.Recording(history_every=100))
    ps = dem.generate_specimen(spec)
    bi, bj = ps.bonds[:, 0], ps.bonds[:, 1]
    mid = 0.5 * np.c_[ps.x[bi] + ps.x[bj], ps.y[bi] + ps.y[bj]]
    b = int(np.argmin(np.hypot(mid[:, 0] - TARGET[0], mid[:, 1] - TARGET[1])))
    i, j = int(bi[b]), int(bj[b])
    n = np.array([ps.x[j] - ps.x[i], ps.y[j] - ps.y[i]])
    n /= np.linalg.norm(n)
    sim = dem.Simulation(scene, particles=ps, threads=1)
    sim.velocities[i] = -100.0 * n
    sim.velocities[j] = 100.0 * n
    res = sim.run(progress=False)
    return scene, res, mid[b]


def test_prescribed_break_is_located_near_its_position(broken_bond):
    scene, res, bond_mid = broken_bond
    first = res.cracks.iloc[0]
    assert int(first.step) == 0                                   # the prescribed break
    assert math.hypot(first.x - bond_mid[0], first.y - bond_mid[1]) < 1e-3
    src = np.array([first.x, first.y])
    st = combine_components(res.sensors)
    arr = SensorArray.from_stream(st, outline=Outline.box((0, 0), (W, H)))
    assert len(arr) == 9
    thr = 1e-3 * max(float(np.abs(tr.data).max()) for tr in st)
    hits = detect(st, thr, hdt="100 samples", units="m/s", spectra=False)
    hits = hits.drop_duplicates("channel")                        # first arrival per sensor
    assert len(hits) == 9
    ev = locate(hits, arr, p_wave_speed(scene), min_hits=9)
    assert len(ev) == 1 and not bool(ev.outside[0])
    err = math.hypot(ev.x[0] - src[0], ev.y[0] - src[1])
    # stated: within 3 mm = 0.2 x the 15 mm lateral sensor spacing (measured: about 1.9 mm)
    assert err < 0.2 * 0.015
    # the ellipse is of the size of the error (not a zero-width promise)
    assert 0.2e-3 < ev.ellipse_major[0] < 10e-3
    # the origin time is the kick (t = 0) to within a few steps of travel
    assert abs(ev.time[0]) < 20 * res.dt
