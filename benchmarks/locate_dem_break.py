"""One prescribed bond break, located from the nine PVBM sensors: error against damping, threshold.

The set-up of ``tests/test_locate_dem.py``: an unloaded 900-disc, 30 x 30 mm specimen (Longmaxi
micro-properties, no joints), the bond nearest to (11, 18) mm broken at step 0 by giving its two
discs opposite velocities of 100 m/s along their centre line, the paper's nine monitoring points
scaled to the specimen (x and y velocity, combined into |v|). For local damping 0, 0.1 and 0.7
(the paper's value) and a threshold of 1e-4 ... 1e-1 of the largest |v|, the first crossing at
each sensor is located (grid + Geiger) with the packing's estimated P-wave speed, and the
apparent speed is fitted from the known source and origin time (t0 = 0, the kick).

Run by hand (a few seconds per case):

    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem_break.py --out docs/images/location
    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem_break.py --smoke   # tiny, temp folder
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

W = H = 0.03


def run(damping: float, n_particles: int = 900, steps: int = 800):
    import dem
    from aekit.locate.pvbm import location_sensors

    spec = dem.Specimen(n_particles=n_particles, width=W, height=H, seed=3)
    scene = dem.Scene(specimen=spec, material=dem.Material(damping=damping),
                      loading=dem.Loading(platens=False, max_steps=steps),
                      sensors=location_sensors(W, H), record=dem.Recording(history_every=100))
    ps = dem.generate_specimen(spec)
    bi, bj = ps.bonds[:, 0], ps.bonds[:, 1]
    mid = 0.5 * np.c_[ps.x[bi] + ps.x[bj], ps.y[bi] + ps.y[bj]]
    b = int(np.argmin(np.hypot(mid[:, 0] - 0.011, mid[:, 1] - 0.018)))
    i, j = int(bi[b]), int(bj[b])
    n = np.array([ps.x[j] - ps.x[i], ps.y[j] - ps.y[i]])
    n /= np.linalg.norm(n)
    sim = dem.Simulation(scene, particles=ps, threads=1)
    sim.velocities[i] = -100.0 * n
    sim.velocities[j] = 100.0 * n
    return scene, sim.run(progress=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/images/location")
    ap.add_argument("--smoke", action="store_true",
                    help="every case at 300 discs and 300 steps, into a temporary folder: does "
                         "the script still run? (tests/test_benchmarks_smoke.py)")
    args = ap.parse_args()
    if args.smoke:
        with tempfile.TemporaryDirectory() as tmp:
            table(Path(tmp), n_particles=300, steps=300)
            print("wrote", ", ".join(sorted(p.name for p in Path(tmp).iterdir())))
    else:
        table(Path(args.out))


def table(out: Path, n_particles: int = 900, steps: int = 800) -> None:
    """Run every damping and threshold; write ``prescribed_break.csv`` into ``out``; print."""

    from aekit.catalogue import make_catalogue
    from aekit.locate import Outline, SensorArray, locate, pick_threshold
    from aekit.locate.pvbm import combine_components, p_wave_speed
    from aekit.utils import atomic_write

    rows = []
    for damping in (0.0, 0.1, 0.7):
        scene, res = run(damping, n_particles, steps)
        src = res.cracks[["x", "y"]].to_numpy()[0]
        st = combine_components(res.sensors)
        arr = SensorArray.from_stream(st, outline=Outline.box((0, 0), (W, H)))
        d = np.hypot(*(arr.positions - src).T)
        peak = max(float(np.abs(tr.data).max()) for tr in st)
        vp = p_wave_speed(scene)
        for frac in (1e-4, 1e-3, 1e-2, 1e-1):
            t = np.array([pick_threshold(tr.data, frac * peak) for tr in st]) * res.dt
            ok = np.isfinite(t)
            v_app = float(np.sum(d[ok] * t[ok]) / np.sum(t[ok] ** 2))   # through t0 = 0
            hits = make_catalogue({"time": t[ok], "channel": np.array(arr.names)[ok]},
                                  source="pvbm")
            ev = locate(hits, arr, vp, min_hits=4)
            err = math.hypot(ev.x[0] - src[0], ev.y[0] - src[1]) if len(ev) else math.nan
            rows.append({"damping": damping, "threshold_fraction": frac,
                         "sensors_picked": int(ok.sum()), "cracks": int(len(res.cracks)),
                         "apparent_speed": v_app, "v_p_estimate": vp, "error_mm": err * 1e3,
                         "ellipse_major_mm": float(ev.ellipse_major[0]) * 1e3 if len(ev) else
                         math.nan, "residual_us": float(ev.residual[0]) * 1e6 if len(ev) else
                         math.nan})
    df = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "prescribed_break.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.4g")
    print(json.dumps(machine()))
    print("| local damping | threshold (x peak abs v) | sensors | cracks in the run | apparent "
          "speed (m/s) | error (mm) | ellipse semi-major (mm) | RMS residual (us) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['damping']} | {r['threshold_fraction']:g} | {r['sensors_picked']} | "
              f"{r['cracks']} | {r['apparent_speed']:.0f} | {r['error_mm']:.2f} | "
              f"{r['ellipse_major_mm']:.2f} | {r['residual_us']:.2f} |")


if __name__ == "__main__":
    main()
