"""Speed against error of the DEM's accuracy knobs (issue 8; run by hand, long).

    .venv/bin/python benchmarks/speed_error_dem.py --study safety      # n = 1000, ~3 min
    .venv/bin/python benchmarks/speed_error_dem.py --study cadence     # n = 1000, ~2 min
    .venv/bin/python benchmarks/speed_error_dem.py --study resolution --ns 1000 2000 4000 8000 16884
        # ~20 min on one thread; --velocity 0.05 for the paper speed (16,884 alone: ~16 min)
    .venv/bin/python benchmarks/speed_error_dem.py --study velocity    # n = 1000, ~3 min
    .venv/bin/python benchmarks/speed_error_dem.py --report            # tables from the JSONs
    .venv/bin/python benchmarks/speed_error_dem.py --smoke             # tiny: does it still run?

Each run is the paper's Longmaxi shale scene (``dem.longmaxi_shale``: 50 x 100 mm, Table 1
micro-properties, bedding joints), with the nine PVBM sensors and MTM on, loaded to a 30 %
post-peak drop. To fit a working day on 2 cores the platens move at ``--velocity`` (default
0.15 m/s, 3x the paper's 0.05 m/s, as the engine's own reduced test; the platen-speed
dependence itself is in ``tests/test_stability_dem.py`` / ``benchmarks/stability_long.py``).

Studies (one knob at a time, the rest at the defaults):

* ``safety``: time-step safety factor 0.2, 0.4, 0.6, 0.8 (default), 1.0 of the engine's
  stability estimate; reference 0.2;
* ``cadence``: sensor sampling every 1 (paper), 2, 5, 10, 20 steps; reference 1;
* ``resolution``: particle count of the same specimen (radii scaled by sqrt(16884/n));
  reference the largest n run;
* ``velocity``: platen speed 0.05 (paper), 0.15, 0.5, 1.5 m/s (``--velocities``); reference the
  slowest.

Each run records wall time (``RunResult.wall_seconds``, single-threaded unless ``--threads``),
steps, UCS (peak platen stress), Young's modulus (``dem.young_modulus``, 40-60 % of peak), the
crack count at the peak, the total cracks, the MTM catalogue (events, median Mw, b-value of Mw
binned to 0.1 above Mc = the median bin) and the PVBM catalogue (``dem.pvbm.analyse`` with the
paper's preset: hits, median amplitude, b-value of whole-dB A_dB/20 above the median bin; the
magnitudes are stored too). Results are appended run
by run to ``--out`` (JSON lines), so a run killed by a timeout keeps what it finished.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import _machine  # noqa: E402  (benchmarks/, beside this script)

ROOT = Path(__file__).resolve().parents[1]
OUT = Path("/tmp/speed_error_dem.jsonl")


def machine() -> dict:
    import hashlib

    code = hashlib.sha256(b"".join(p.read_bytes() for p in sorted((ROOT / "dem").rglob("*.py"))))
    return _machine.machine(dem_sha256=code.hexdigest()[:12])


def b_median_mc(m: np.ndarray, dm: float) -> tuple[float, int]:
    """Tinti-Mulargia b above Mc = the median bin: a rule that does not jump between runs
    (maximum curvature moves by a bin or two on a few hundred events and b with it)."""
    from aekit.stats import bvalue

    m = np.asarray(m, float)
    m = np.round(m[np.isfinite(m)] / dm) * dm
    if m.size < 20:
        return math.nan, 0
    mc = float(np.median(m))
    r = bvalue(m, delta_m=dm, mc=mc)
    return float(r.b[0]), int(r.n[0])


def one_run(n: int, safety: float = 0.8, every: int = 1, velocity: float = 0.15,
            threads: int = 1, seed: int = 1) -> dict:
    import dem
    from dem import pvbm

    sc = dem.longmaxi_shale(n_particles=n, seed=seed, sensors=True, mtm=True)
    sc.loading.velocity = velocity
    sc.timestep.safety = safety
    sc.sensors.every = every
    sc.record.history_every = 20
    t0 = time.perf_counter()
    sim = dem.Simulation(sc, threads=threads)
    t_init = time.perf_counter() - t0
    res = sim.run(progress=False)
    h = res.history
    s = h["stress"].to_numpy()
    k = int(np.argmax(s))
    out = {"n": n, "safety": safety, "every": every, "velocity": velocity, "threads": threads,
           "seed": seed, "init_s": t_init, "wall_s": res.wall_seconds, "steps": res.steps,
           "dt": res.dt, "dt_crit": sim.dt_crit, "stop": res.stop_reason,
           "ucs_mpa": res.peak_stress / 1e6, "strain_at_peak": float(h["strain"].iloc[k]),
           "cracks_at_peak": int(h["cracks"].iloc[k]), "cracks_total": int(len(res.cracks))}
    try:
        out["young_gpa"] = dem.young_modulus(h) / 1e9
    except Exception as exc:                                     # noqa: BLE001 - reported
        out["young_gpa"] = math.nan
        out["young_error"] = str(exc)
    ev = res.events
    out["mtm_events"] = 0 if ev is None else int(len(ev))
    out["mtm_median_mw"] = float(np.median(ev["mw"])) if ev is not None and len(ev) else math.nan
    mw = np.asarray(ev["mw"], float) if ev is not None else np.zeros(0)
    out["mtm_mw"] = [round(float(v), 4) for v in mw]
    out["mtm_b"], out["mtm_b_n"] = b_median_mc(mw, 0.1)
    t1 = time.perf_counter()
    masses = {tr.stats.channel: float(tr.stats.mass) for tr in res.sensors}
    cat = pvbm.analyse(res.sensors, res.sensor_strain, particle_mass=masses)
    out["pvbm_s"] = time.perf_counter() - t1
    out["pvbm_hits"] = int(len(cat))
    out["pvbm_median_amp"] = float(np.median(cat["amplitude"])) if len(cat) else math.nan
    a_db = np.round(np.asarray(cat["amplitude_db"], float))          # whole dB, as hardware
    out["pvbm_db"] = [float(v) for v in a_db]
    out["pvbm_b"], out["pvbm_b_n"] = b_median_mc(a_db / 20.0, 0.05)
    out["load"] = os.getloadavg()
    out["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return out


METRICS = ("ucs_mpa", "young_gpa", "cracks_at_peak", "mtm_events", "mtm_median_mw", "mtm_b",
           "pvbm_hits", "pvbm_b")


def report(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    out = []
    for study, key in (("safety", "safety"), ("cadence", "every"), ("resolution", "n"),
                       ("velocity", "velocity")):
        sel = [r for r in rows if r.get("study") == study]
        if not sel:
            continue
        ref = min(sel, key=lambda r: r[key]) if study != "resolution" else \
            max(sel, key=lambda r: r[key])
        out.append(f"\n**{study}** (reference: {key} = {ref[key]}; errors relative to it)\n")
        out.append(f"| {key} | n | steps | wall [s] | speed-up | UCS [MPa] | E [GPa] | cracks "
                   "at peak | MTM events | MTM median Mw | MTM b | PVBM hits | PVBM b |")
        out.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in sorted(sel, key=lambda r: r[key]):
            cells = []
            for m in METRICS:
                v, v0 = r[m], ref[m]
                if isinstance(v, float) and math.isnan(v):
                    cells.append("n/a")
                    continue
                fmtv = f"{v:.3g}" if isinstance(v, float) else f"{v}"
                if m == "mtm_median_mw":           # a log scale: the difference, not a ratio
                    cells.append(fmtv if r is ref else f"{fmtv} ({v - v0:+.2f})")
                    continue
                rel = (v - v0) / v0 if v0 else math.nan
                cells.append(fmtv if r is ref else f"{fmtv} ({100 * rel:+.1f} %)")
            out.append(f"| {r[key]} | {r['n']} | {r['steps']} | {r['wall_s']:.1f} | "
                       f"{ref['wall_s'] / r['wall_s']:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def plot(path: Path, outdir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    outdir.mkdir(parents=True, exist_ok=True)
    made = []
    for study, key, label in (("safety", "safety", "time-step safety factor"),
                              ("cadence", "every", "sensor sampling [every k steps]"),
                              ("resolution", "n", "particles"),
                              ("velocity", "velocity", "platen velocity [m/s]")):
        sel = sorted([r for r in rows if r.get("study") == study], key=lambda r: r[key])
        if len(sel) < 2:
            continue
        ref = sel[0] if study != "resolution" else sel[-1]
        fig, ax1 = plt.subplots(figsize=(6, 3.6), dpi=100)
        xs = [r[key] for r in sel]
        off: list[str] = []
        for m, mk in zip(("ucs_mpa", "young_gpa", "cracks_at_peak", "mtm_b", "pvbm_hits",
                          "pvbm_b"), "os^dxv"):
            ys = [100 * (r[m] - ref[m]) / ref[m] if ref[m] else np.nan for r in sel]
            big = [f"{x:g}: {y:+.0f} %" for x, y in zip(xs, ys) if abs(y) > 100]
            if big:
                off.append(f"{m.replace('_', ' ')} off scale at " + ", ".join(big))
            ys = np.clip(ys, -100, 100)
            ax1.plot(xs, ys, mk + "-", label={"ucs_mpa": "UCS", "young_gpa": "Young's modulus",
                                              "cracks_at_peak": "cracks at peak",
                                              "mtm_b": "MTM b", "pvbm_hits": "PVBM hits",
                                              "pvbm_b": "PVBM b"}[m])
        ax1.axhline(0, color="grey", lw=0.5)
        if off:
            ax1.text(0.02, 0.02, "\n".join(off), transform=ax1.transAxes, fontsize=7)
        ax1.set_xlabel(label)
        ax1.set_ylabel(f"error vs {key} = {ref[key]} [%]")
        ax2 = ax1.twinx()
        ax2.plot(xs, [r["wall_s"] for r in sel], "k--", label="wall time")
        ax2.set_ylabel("wall time [s] (dashed)")
        ax2.set_ylim(bottom=0)
        if study in ("resolution", "velocity"):
            ax1.set_xscale("log")
        ax1.legend(fontsize=7, loc="best")
        title = f"n = {sel[0]['n']}" if study == "velocity" else f"v = {sel[0]['velocity']} m/s"
        ax1.set_title(f"DEM {study}: error and wall time ({title})", fontsize=10)
        fig.tight_layout()
        p = outdir / f"dem_{study}.png"
        fig.savefig(p)
        plt.close(fig)
        made.append(str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p))
    return made


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", choices=("safety", "cadence", "resolution", "velocity"))
    ap.add_argument("--ns", type=int, nargs="*", default=[1000, 2000, 4000, 8000])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--safeties", type=float, nargs="*", default=[1.0, 0.8, 0.6, 0.4, 0.2])
    ap.add_argument("--everies", type=int, nargs="*", default=[20, 10, 5, 2, 1])
    ap.add_argument("--velocity", type=float, default=0.15)
    ap.add_argument("--velocities", type=float, nargs="*", default=[1.5, 0.5, 0.15, 0.05])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--plot", action="store_true")
    ap.add_argument("--smoke", action="store_true",
                    help="two 300-disc runs (platens 0.5 m/s, safety 1.0 and 0.8), then the "
                         "report and the plots, all in a temporary folder: does it still run?")
    a = ap.parse_args(argv)
    if a.smoke:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "smoke.jsonl"
            for safety in (1.0, 0.8):
                r = one_run(n=300, safety=safety, velocity=0.5, threads=1)
                r["study"], r["machine"] = "safety", machine()
                with open(out, "a") as fh:
                    fh.write(json.dumps(r) + "\n")
            print(report(out))
            print(plot(out, Path(tmp) / "images"))
        return
    out = Path(a.out)
    if a.report or a.plot:
        if a.plot:
            print(plot(out, ROOT / "docs" / "images" / "accuracy"))
        print(report(out))
        return
    if a.study is None:
        ap.error("give --study or --report")
    print(json.dumps(machine()), flush=True)
    if a.study == "safety":
        grid = [dict(n=a.n, safety=s) for s in a.safeties]
    elif a.study == "cadence":
        grid = [dict(n=a.n, every=e) for e in a.everies]
    elif a.study == "velocity":
        grid = [dict(n=a.n, velocity=v) for v in a.velocities]
    else:
        grid = [dict(n=n) for n in a.ns]
    for g in grid:
        g.setdefault("velocity", a.velocity)
        r = one_run(threads=a.threads, **g)
        r["study"] = a.study
        r["machine"] = machine()
        with open(out, "a") as fh:
            fh.write(json.dumps(r) + "\n")
        print(json.dumps({k: r[k] for k in ("n", "safety", "every", "wall_s", "steps", "ucs_mpa",
                                             "young_gpa", "cracks_at_peak", "mtm_events",
                                             "mtm_b", "pvbm_hits", "pvbm_b")}), flush=True)


if __name__ == "__main__":
    main()
