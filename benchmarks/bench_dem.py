"""Speed of the numba DEM engine (particle-steps per second), run by hand.

Cases (``--case``):

* ``full``: the paper's specimen (16,884 discs, Table 1, bedding joints) with 1 and 2 threads;
* ``scaling``: 1k, 4k, 16.9k and 64k discs of the same 50 x 100 mm specimen (cost per
  particle-step must stay flat: O(N));
* ``tradeoff`` (issue 8): the reduced paper test run to 30 % post-peak at time-step safety factors
  0.2-1.0 (``--safety``) and at several resolutions (``--sizes``): wall time against UCS, Young's
  modulus and crack count at the peak, relative to the finest setting;
* ``recording``: plain vs +PVBM sensors (9) vs +MTM vs both, on a 4,000-disc specimen with bond
  strengths scaled by ``--strength-scale`` so that bonds break all the time (MTM bookkeeping
  only costs when cracks happen); the crack counts of all variants must agree (recording must not
  change the physics).

Every variant is timed ``--repeats`` times, interleaved, after an untimed warm-up (JIT compile,
first neighbour list); medians are reported. The machine is shared, so compare ratios measured
in the same run. Writes a JSON summary with ``--json``.

Usage::

    .venv/bin/python benchmarks/bench_dem.py --case full --steps 2000 --repeats 3
    .venv/bin/python benchmarks/bench_dem.py --case scaling
    .venv/bin/python benchmarks/bench_dem.py --case recording --steps 3000
    .venv/bin/python benchmarks/bench_dem.py --case tradeoff --sizes 1000 2000 --velocity 0.15
    .venv/bin/python benchmarks/bench_dem.py --smoke   # every case, tiny: does it still run?
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from dem.engine import Simulation
from dem.presets import longmaxi_shale
from _machine import machine  # noqa: E402  (benchmarks/, beside this script)



CPU: dict[int, list[float]] = {}


def time_steps(sim: Simulation, steps: int) -> float:
    """Wall seconds of ``steps`` steps; the process CPU seconds go to ``CPU[id(sim)]``.

    On a shared machine the CPU time is the steadier measure of the work done (it leaves out
    the time the process waited for a core); with one thread it is the kernel's own time."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    sim.advance(steps)
    CPU.setdefault(id(sim), []).append(time.process_time() - c0)
    return time.perf_counter() - t0


def case_full(steps: int, repeats: int, n: int | None = None) -> list[dict]:
    out = []
    kw = {} if n is None else {"n_particles": n}
    sims = {th: Simulation(longmaxi_shale(**kw), threads=th) for th in (1, 2)}
    for sim in sims.values():
        sim.advance(50)
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for th, sim in sims.items():
            times[th].append(time_steps(sim, steps))
    for th, ts in times.items():
        sim = sims[th]
        med = statistics.median(ts)
        out.append({"case": "full", "threads": th, "particles": sim.n, "pairs": int(sim.pi.size),
                    "bonds": sim.n_bonds0, "dt": sim.dt, "steps": steps,
                    "seconds": ts, "ms_per_step": 1e3 * med / steps,
                    "particle_steps_per_s": sim.n * steps / med,
                    "best_particle_steps_per_s": sim.n * steps / min(ts),
                    "particle_steps_per_cpu_s": sim.n * steps / statistics.median(CPU[id(sim)])})
    return out


def case_scaling(repeats: int, sizes=(1000, 4000, 16884, 64000),
                 steps_override: int | None = None) -> list[dict]:
    out = []
    for th in (1, 2):
        for n in sizes:
            t0 = time.perf_counter()
            sim = Simulation(longmaxi_shale(n_particles=n), threads=th)
            setup = time.perf_counter() - t0
            steps = steps_override or max(200, int(3e7 / n))
            sim.advance(20)
            ts = [time_steps(sim, steps) for _ in range(repeats)]
            med = statistics.median(ts)
            out.append({"case": "scaling", "threads": th, "particles": n, "steps": steps,
                        "setup_s": setup, "seconds": ts,
                        "ns_per_particle_step": 1e9 * med / (n * steps),
                        "cpu_ns_per_particle_step": 1e9 * statistics.median(CPU[id(sim)])
                        / (n * steps),
                        "particle_steps_per_s": n * steps / med})
    return out


def case_recording(steps: int, repeats: int, n: int, scale: float, threads: int) -> list[dict]:
    variants = {"plain": (False, False), "sensors": (True, False), "mtm": (False, True),
                "sensors+mtm": (True, True)}
    sims = {}
    for name, (sens, mtm) in variants.items():
        sc = longmaxi_shale(n_particles=n, sensors=sens, mtm=mtm)
        sc.material.pb_ten *= scale
        sc.material.pb_coh *= scale
        for j in sc.joints:
            j.ten *= scale
            j.coh *= scale
        sims[name] = Simulation(sc, threads=threads)
        sims[name].advance(20)
    times: dict[str, list[float]] = {k: [] for k in variants}
    cracks: dict[str, list[int]] = {k: [] for k in variants}
    for _ in range(repeats):
        for name, sim in sims.items():
            c0 = sim.n_cracks
            times[name].append(time_steps(sim, steps))
            cracks[name].append(sim.n_cracks - c0)
    base = statistics.median(times["plain"])
    cbase = statistics.median(CPU[id(sims["plain"])])
    out = []
    for name, ts in times.items():
        sim = sims[name]
        med = statistics.median(ts)
        cmed = statistics.median(CPU[id(sim)])
        ev = sim.result().events
        out.append({"case": "recording", "variant": name, "particles": sim.n, "steps": steps,
                    "threads": threads, "strength_scale": scale,
                    "seconds": ts, "ratio_to_plain": med / base,
                    "cpu_ratio_to_plain": cmed / cbase,
                    "particle_steps_per_s": sim.n * steps / med,
                    "cracks_per_repeat": cracks[name],
                    "mtm_events": None if ev is None else int(len(ev))})
    same = len({tuple(v) for v in cracks.values()}) == 1
    out.append({"case": "recording", "variant": "check", "identical_crack_counts": same})
    return out


def _ucs_run(n: int, safety: float, velocity: float, max_steps: int | None = None) -> dict:
    from dem.engine import young_modulus
    sc = longmaxi_shale(n_particles=n)
    sc.timestep.safety = safety
    sc.loading.velocity = velocity
    sc.record.history_every = 20
    sim = Simulation(sc, threads=1)
    t0 = time.perf_counter()
    res = sim.run(progress=False, max_steps=max_steps)
    wall = time.perf_counter() - t0
    h = res.history
    k = int(h["stress"].to_numpy().argmax())
    return {"particles": n, "safety": safety, "dt": res.dt, "steps": res.steps,
            "wall_s": wall, "ucs_Pa": res.peak_stress, "E_Pa": young_modulus(h),
            "cracks_at_peak": int(h["cracks"].iloc[k]), "strain_at_peak": float(h["strain"][k]),
            "cracks_total": int(len(res.cracks))}


def case_tradeoff(safeties, sizes, velocity: float, max_steps: int | None = None) -> list[dict]:
    out = []
    runs = [_ucs_run(sizes[0], s, velocity, max_steps) for s in safeties]
    ref = min(runs, key=lambda r: r["safety"])
    for r in runs:
        r.update(case="tradeoff-safety", ucs_err=r["ucs_Pa"] / ref["ucs_Pa"] - 1,
                 E_err=r["E_Pa"] / ref["E_Pa"] - 1,
                 cracks_err=r["cracks_at_peak"] / max(ref["cracks_at_peak"], 1) - 1)
        out.append(r)
    runs = [_ucs_run(n, 0.8, velocity, max_steps) for n in sizes]
    ref = max(runs, key=lambda r: r["particles"])
    for r in runs:
        r.update(case="tradeoff-resolution", ucs_err=r["ucs_Pa"] / ref["ucs_Pa"] - 1,
                 E_err=r["E_Pa"] / ref["E_Pa"] - 1)
        out.append(r)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=("full", "scaling", "recording", "tradeoff", "all"),
                    default="all")
    ap.add_argument("--safety", type=float, nargs="+", default=[0.2, 0.4, 0.6, 0.8, 1.0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000])
    ap.add_argument("--velocity", type=float, default=0.05, help="platen speed, tradeoff case")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--particles", type=int, default=4000, help="size for --case recording")
    ap.add_argument("--strength-scale", type=float, default=0.02)
    ap.add_argument("--threads", type=int, default=1, help="threads for --case recording")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--smoke", action="store_true",
                    help="every case at a tiny size (300 discs, a few dozen steps) to check that "
                         "the script runs (tests/test_benchmarks_smoke.py); no figures")
    a = ap.parse_args()
    res = {"machine": machine(), "results": []}
    if a.smoke:
        res["results"] += case_full(20, 1, n=300)
        res["results"] += case_scaling(1, sizes=(300, 600), steps_override=20)
        res["results"] += case_recording(30, 1, 300, a.strength_scale, 1)
        res["results"] += case_tradeoff([0.8, 1.0], [300], 0.15, max_steps=200)
    if not a.smoke and a.case in ("full", "all"):
        res["results"] += case_full(a.steps, a.repeats)
    if not a.smoke and a.case in ("scaling", "all"):
        res["results"] += case_scaling(a.repeats)
    if not a.smoke and a.case in ("recording", "all"):
        res["results"] += case_recording(a.steps, a.repeats, a.particles, a.strength_scale, a.threads)
    if not a.smoke and a.case == "tradeoff":
        res["results"] += case_tradeoff(a.safety, a.sizes, a.velocity)
    res["machine"]["load_avg_end"] = os.getloadavg()
    for r in res["results"]:
        shown = {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in r.items()
                 if k != "seconds"}
        print(json.dumps(shown))
    print(json.dumps(res["machine"]))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1, default=lambda o: o.tolist()
                      if isinstance(o, np.ndarray) else str(o))
    if any(r.get("identical_crack_counts") is False for r in res["results"]):
        raise SystemExit("recording changed the physics: crack counts differ between variants")


if __name__ == "__main__":
    main()
