"""Stage 1 of the DEM location check: one reduced Longmaxi run with dense PVBM sensors, cached.

Runs ``dem.longmaxi_shale(n_particles, sensors=False, mtm=True)`` with the sensor layout of
:func:`aekit.locate.pvbm.location_sensors` (the paper's nine points a-i plus a ring of ``--ring``
points, each recording both the x and the y velocity) and writes the records that
``benchmarks/locate_dem.py`` needs into ``--out``:

* ``sensors.npz``: one velocity channel per sensor and component (``"a/x"``, ``"r03/y"``...),
  with ``dt`` and ``step_every``; ``layout.csv``: name, component, x, y, dx, dy (m);
* ``mtm_events.parquet`` (the MTM catalogue), ``cracks.parquet``, ``history.csv``,
  ``run.json`` (dt, steps, v_s, wall time, machine).

Run by hand (about 1-4 minutes at 2,000 discs, depending on the load):

    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem_run.py --particles 2000 --out run_locate
    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem_run.py --smoke   # tiny, temp folder
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402


#: Smoke size (tests/test_benchmarks_smoke.py): a few hundred discs, a few hundred steps, the
#: platens fast enough that bonds break within them.
SMOKE = {"particles": 300, "velocity": 10.0, "max_steps": 400}


def write_run(out: Path, particles: int = 2000, seed: int = 1, ring: int = 16,
              safety: float = 0.8, threads: int | None = None, velocity: float | None = None,
              max_steps: int | None = None, progress: bool = True) -> dict:
    """Run the reduced Longmaxi scene and write the run folder ``out``; returns run.json's dict.

    ``velocity`` (platen speed, m/s) and ``max_steps`` override the preset (smoke mode only).
    """
    from aekit.locate.pvbm import location_sensors
    from aekit.utils import atomic_write
    from dem import Simulation, longmaxi_shale

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene = longmaxi_shale(n_particles=particles, seed=seed, sensors=False, mtm=True)
    scene.timestep.safety = safety
    if velocity is not None:
        scene.loading.velocity = velocity
    if max_steps is not None:
        scene.loading.max_steps = max_steps
    w, h = scene.specimen.width, scene.specimen.height
    scene.sensors = location_sensors(w, h, ring=ring)
    t0 = time.perf_counter()
    sim = Simulation(scene, threads=threads)
    res = sim.run(progress=progress)
    wall = time.perf_counter() - t0
    chans = {tr.stats.channel: np.asarray(tr.data, np.float64) for tr in res.sensors}
    s0 = res.sensors[0].stats
    with atomic_write(out / "sensors.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, dt=np.array(res.dt), step_every=np.array(int(s0.get("step_every", 1))),
                     start_index=np.array(int(s0.start_index)),
                     strain=np.asarray(res.sensor_strain, np.float64), **chans)
    rows = [{"name": p.name, "x": p.x, "y": p.y, "dx": p.dx, "dy": p.dy}
            for p in scene.sensors.points]
    with atomic_write(out / "layout.csv") as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False, float_format="%.10g")
    res.events.write(out / "mtm_events.parquet")
    cr = res.cracks.copy()
    cr["mode"] = cr["mode"].astype(str)
    with atomic_write(out / "cracks.parquet") as tmp:
        cr.to_parquet(tmp, index=False)
    with atomic_write(out / "history.csv") as tmp:
        res.history.to_csv(tmp, index=False, float_format="%.10g")
    meta = {"particles": particles, "seed": seed, "ring": ring,
            "safety": safety, "dt": res.dt, "steps": res.steps,
            "stop_reason": res.stop_reason, "vs": res.info.get("vs"),
            "n_cracks": int(len(res.cracks)), "n_events": int(len(res.events)),
            "wall_seconds": wall, "width": w, "height": h, "scene": scene.to_dict(),
            "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    with atomic_write(out / "run.json") as tmp:
        tmp.write_text(json.dumps(meta, indent=1, default=str))
    return meta


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--ring", type=int, default=16, help="ring sensors (0: the nine only)")
    ap.add_argument("--safety", type=float, default=0.8, help="time-step safety factor")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default="run_locate")
    ap.add_argument("--smoke", action="store_true",
                    help=f"{SMOKE['particles']} discs, platens at {SMOKE['velocity']} m/s, "
                         f"{SMOKE['max_steps']} steps, into a temporary folder: does the script "
                         "still run? (tests/test_benchmarks_smoke.py)")
    args = ap.parse_args()
    if args.smoke:
        with tempfile.TemporaryDirectory() as tmp:
            meta = write_run(Path(tmp) / "run", seed=args.seed, ring=args.ring,
                             safety=args.safety, threads=1, progress=False, **SMOKE)
            names = sorted(p.name for p in (Path(tmp) / "run").iterdir())
        print("wrote", ", ".join(names))
    else:
        meta = write_run(Path(args.out), args.particles, args.seed, args.ring, args.safety,
                         args.threads)
    print(json.dumps({k: meta[k] for k in ("dt", "steps", "n_cracks", "n_events",
                                          "wall_seconds")}))


if __name__ == "__main__":
    main()
