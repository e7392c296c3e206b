"""Speed of the numba DEM engine (particle-steps per second), run by hand.

Cases (``--case``):

* ``full``: the paper's specimen (16,884 discs, Table 1, bedding joints) with 1 and 2 threads;
* ``scaling``: 1k, 4k, 16.9k and 64k discs of the same 50 x 100 mm specimen (cost per
  particle-step must stay flat: O(N));
* ``tradeoff`` (issue 8): the reduced paper test run to 30 % post-peak at time-step safety factors
  0.2-1.0 (``--safety``) and at several resolutions (``--sizes``): wall time against UCS, Young's
  modulus and crack count at the peak, relative to the finest setting;
* ``order`` (issue 15): our packing vs the same discs shuffled vs the peers' file
  (/work/shared/peers/make_specimen.py, random order; ``--peers-file``), each kept in the
  run's spatial order (the default) and, for comparison, in the input order;
* ``busy`` (issue 15): 1 thread, 2 threads and ``threads="auto"`` while the benchmark runs 0, 1
  and 2 competing busy processes of its own (``--loads``);
* ``paper``: the paper specimen with its recorders on (9 PVBM sensors + MTM), 1, 2 and auto;
* ``regions``: the cost of the parallel structure alone (empty work): two ``prange`` regions
  per step, as the step was, against one region per call with the kernel's claimed blocks;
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
    .venv/bin/python benchmarks/bench_dem.py --case order --peers-file specimen2d.txt
    .venv/bin/python benchmarks/bench_dem.py --case busy --particles 16884 --steps 400
    .venv/bin/python benchmarks/bench_dem.py --case paper --steps 1000
    .venv/bin/python benchmarks/bench_dem.py --case regions --repeats 7
    .venv/bin/python benchmarks/bench_dem.py --smoke   # every case, tiny: does it still run?
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import time

import numpy as np

from dem.engine import Simulation
from dem.packing import ParticleSet, generate_specimen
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


def _rate_row(case: str, sim: Simulation, steps: int, ts: list[float], **extra) -> dict:
    med = statistics.median(ts)
    return {"case": case, **extra, "particles": sim.n, "steps": steps, "seconds": ts,
            "particle_steps_per_s": sim.n * steps / med,
            "particle_steps_per_cpu_s": sim.n * steps / statistics.median(CPU[id(sim)])}


def _interleaved(sims: dict, steps: int, repeats: int, warm: int = 20) -> dict:
    for sim in sims.values():
        sim.advance(warm)
    times = {k: [] for k in sims}
    for _ in range(repeats):
        for k, sim in sims.items():
            times[k].append(time_steps(sim, steps))
    return times


def read_peers_file(path: str, bond_gap: float = 1e-3) -> ParticleSet:
    """The peers' specimen (``x y r`` in mm, one disc a line), bonds at gaps below
    ``bond_gap * min(r1, r2)`` (their contacts are exactly tangent), in the file's order."""
    from scipy.spatial import cKDTree
    a = np.loadtxt(path) * 1e-3
    x, y, r = a[:, 0], a[:, 1], a[:, 2]
    pairs = cKDTree(a[:, :2]).query_pairs(2.0 * r.max() * 1.01, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.hypot(x[j] - x[i], y[j] - y[i]) - r[i] - r[j]
    sel = gap < bond_gap * np.minimum(r[i], r[j])
    return ParticleSet(x, y, r, pairs[sel])


def case_order(steps: int, repeats: int, n: int, peers_file: str | None,
               threads: int) -> list[dict]:
    sc = longmaxi_shale(n_particles=n)
    own = generate_specimen(sc.specimen)
    perm = np.random.default_rng(0).permutation(own.n)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(own.n)
    shuf = ParticleSet(own.x[perm], own.y[perm], own.r[perm], inv[own.bonds])
    inputs = {"own packing": own, "shuffled": shuf}
    if peers_file and os.path.exists(peers_file):
        inputs["peers file"] = read_peers_file(peers_file)
    sims = {}
    for name, p in inputs.items():
        for sort in (True, False):
            if name == "own packing" and not sort:
                continue  # already in the spatial order
            old = Simulation.sort_min_particles
            Simulation.sort_min_particles = 0 if sort else 10 ** 12
            try:
                sims[(name, sort)] = Simulation(sc, particles=p, threads=threads)
            finally:
                Simulation.sort_min_particles = old
    times = _interleaved(sims, steps, repeats)
    out = [_rate_row("order", sims[k], steps, ts, input=k[0], spatial_order=k[1],
                     threads=threads, pairs=int(sims[k].pi.size), bonds=sims[k].n_bonds0)
           for k, ts in times.items()]
    base = out[0]["particle_steps_per_s"]
    for r in out:
        r["ratio_to_own"] = r["particle_steps_per_s"] / base
    return out


def _burn(stop) -> None:  # a competing CPU load: one busy process
    x = 0
    while not stop.is_set():
        for _ in range(100000):
            x += 1


def case_busy(steps: int, repeats: int, n: int, loads=(0, 1, 2)) -> list[dict]:
    sc = longmaxi_shale(n_particles=n)
    sims = {th: Simulation(sc, threads=th) for th in (1, 2, "auto")}
    for sim in sims.values():
        sim.parallel_min_particles = 0
    out = []
    ctx = mp.get_context("spawn")
    for load in loads:
        stop = ctx.Event()
        procs = [ctx.Process(target=_burn, args=(stop,), daemon=True) for _ in range(load)]
        for p in procs:
            p.start()
        try:
            time.sleep(0.5 if load else 0.0)
            CPU.clear()
            times = _interleaved(sims, steps, repeats, warm=20)
        finally:
            stop.set()
            for p in procs:
                p.join(5)
        base = statistics.median(times[1])
        for th, ts in times.items():
            auto = sims[th].auto_threads
            out.append(_rate_row("busy", sims[th], steps, ts, threads=th, competing_procs=load,
                                 ratio_to_1_thread=base / statistics.median(ts),
                                 load_avg=os.getloadavg()[0],
                                 auto_costs_ms_per_step=None if auto is None else
                                 {k: 1e3 * v for k, v in auto.cost.items()}))
    return out


def case_paper(steps: int, repeats: int, n: int | None = None) -> list[dict]:
    kw = {} if n is None else {"n_particles": n}
    sc = longmaxi_shale(sensors=True, mtm=True, **kw)
    sims = {th: Simulation(sc, threads=th) for th in (1, 2, "auto")}
    times = _interleaved(sims, steps, repeats, warm=50)
    return [_rate_row("paper+recorders", sims[th], steps, ts, threads=th) for th, ts in
            times.items()]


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


def case_regions(repeats: int, steps: int = 2000) -> list[dict]:
    """What a parallel region costs by itself (issue 15): ``steps`` pairs of empty ``prange``
    regions (the step's former structure: two per step) on 1 and 2 threads, against one region
    per call whose two threads hand out the same blocks with the kernel's own claim counters
    and waits (dem._kernels.integrate, the present structure). Microseconds per step."""
    from aekit._numba import max_threads, pnjit, prange, set_threads
    from dem._kernels import integrate as K
    from dem._kernels.sync import atomic_add, atomic_cas, atomic_store, wait_at_least

    @pnjit
    def two_regions(nsteps, a):
        for _ in range(nsteps):
            for b in prange(a.shape[0]):
                a[b] += 1.0
            for b in prange(a.shape[0]):
                a[b] *= 0.5
        return a[0]

    @pnjit
    def one_region(nthr, nsteps, a, sync):
        nb = a.shape[0]
        for t in prange(nthr):
            back = (t % 2) == 1
            for s in range(nsteps):
                for w, d in ((K._SA, K._DA), (K._SB, K._DB)):
                    while True:
                        b = K._claim(sync, w, s, nb, back)
                        if b < 0:
                            break
                        a[b] += 1.0
                        atomic_add(sync, d, 1)
                    wait_at_least(sync, d, (s + 1) * nb, K.SPINS)
                if atomic_cas(sync, K._SC, s, s + 1):
                    atomic_store(sync, K._DC, s + 1)
                else:
                    wait_at_least(sync, K._DC, s + 1, K.SPINS)
        return a[0]

    a = np.zeros(64)
    out = []
    for th in sorted({1, min(2, max_threads())}):
        set_threads(th)
        two_regions(5, a)
        one_region(th, 5, a, K.new_sync())
        for name, fn in (("two prange regions per step", lambda: two_regions(steps, a)),
                         ("one region per call, claimed blocks",
                          lambda: one_region(th, steps, a, K.new_sync()))):
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t0)
            out.append({"case": "regions", "variant": name, "threads": th, "seconds": ts,
                        "us_per_step_median": 1e6 * statistics.median(ts) / steps,
                        "us_per_step_min": 1e6 * min(ts) / steps,
                        "us_per_step_max": 1e6 * max(ts) / steps})
    set_threads(None)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=("full", "scaling", "recording", "tradeoff", "order",
                                       "busy", "paper", "regions", "all"), default="all")
    ap.add_argument("--peers-file", default="/work/shared/peers/specimen2d.txt",
                    help="the peers' specimen (x y r in mm) for --case order")
    ap.add_argument("--loads", type=int, nargs="+", default=[0, 1, 2],
                    help="competing busy processes for --case busy")
    ap.add_argument("--safety", type=float, nargs="+", default=[0.2, 0.4, 0.6, 0.8, 1.0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000])
    ap.add_argument("--velocity", type=float, default=0.05, help="platen speed, tradeoff case")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--particles", type=int, default=None,
                    help="size for --case recording (default 4000), order and busy (16884)")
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
        res["results"] += case_order(20, 1, 300, None, 1)
        res["results"] += case_busy(20, 1, 300, loads=(0, 1))
        res["results"] += case_paper(10, 1, n=300)
        res["results"] += case_regions(1, steps=20)
    if not a.smoke and a.case in ("full", "all"):
        res["results"] += case_full(a.steps, a.repeats)
    if not a.smoke and a.case in ("scaling", "all"):
        res["results"] += case_scaling(a.repeats)
    if not a.smoke and a.case in ("recording", "all"):
        res["results"] += case_recording(a.steps, a.repeats, a.particles or 4000,
                                         a.strength_scale, a.threads)
    if not a.smoke and a.case == "order":
        res["results"] += case_order(a.steps, a.repeats, a.particles or 16884, a.peers_file,
                                     a.threads)
    if not a.smoke and a.case == "busy":
        res["results"] += case_busy(a.steps, a.repeats, a.particles or 16884, tuple(a.loads))
    if not a.smoke and a.case == "paper":
        res["results"] += case_paper(a.steps, a.repeats, a.particles)
    if not a.smoke and a.case == "regions":
        res["results"] += case_regions(a.repeats)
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
