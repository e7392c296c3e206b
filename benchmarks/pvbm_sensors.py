"""PVBM robustness across the nine sensors a-i (the paper's figures 7-9), on a reduced specimen.

Runs the paper's test (``dem.longmaxi_shale``) with the nine PVBM sensors and MTM, then draws
cumulative PVBM hits of every sensor and the MTM events against strain, with the stress-strain
curve, and tabulates per-sensor statistics: hit count, onset strain, median hit strain, the
Kolmogorov-Smirnov distance of each sensor's hit-strain distribution to the pooled one.

Run by hand (about 2-3 minutes at 4,000 discs on this machine):

    .venv/bin/python benchmarks/pvbm_sensors.py --particles 4000 --out docs/images/pvbm_sensors
    .venv/bin/python benchmarks/pvbm_sensors.py --smoke    # tiny, into a temporary folder

Writes ``pvbm_sensors.png`` beside ``pvbm_sensors.csv`` (the per-sensor table) and
``pvbm_sensors_curves.csv`` (the curves drawn).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from _machine import machine  # noqa: E402  (benchmarks/, beside this script)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--particles", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="default docs/images/pvbm_sensors (smoke: a "
                    "temporary folder)")
    ap.add_argument("--smoke", action="store_true",
                    help="300 discs, platens at 0.5 m/s: does the script still run?")
    args = ap.parse_args()
    if args.smoke:
        args.particles = 300

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aekit.compare import ks_distance
    from aekit.utils import atomic_write
    from dem.presets import longmaxi_shale
    from dem.runfolder import run_to_folder

    keep = tempfile.TemporaryDirectory() if args.smoke and args.out is None else None
    out = Path(keep.name if keep else (args.out or "docs/images/pvbm_sensors"))
    out.mkdir(parents=True, exist_ok=True)
    scene = longmaxi_shale(n_particles=args.particles, seed=args.seed, sensors=True, mtm=True)
    if args.smoke:
        scene.loading.velocity = 0.5
    with tempfile.TemporaryDirectory() as tmp:
        run = run_to_folder(scene, Path(tmp) / "run", progress=not args.smoke)
    res, hits = run.result, run.pvbm_hits
    hist, ev = res.history, res.events
    eps_peak = float(hist.strain.iloc[int(np.argmax(hist.stress.to_numpy()))])
    pooled = hits.strain.to_numpy(float)
    rows, curves = [], []
    grid = np.linspace(0.0, float(hist.strain.max()), 400)
    for ch in "abcdefghi":
        s = np.sort(hits[hits.channel == ch].strain.to_numpy(float))
        rows.append({"sensor": ch, "hits": len(s),
                     "onset_strain": float(s[0]) if len(s) else np.nan,
                     "median_strain": float(np.median(s)) if len(s) else np.nan,
                     "median_over_peak": float(np.median(s)) / eps_peak if len(s) else np.nan,
                     "ks_to_pooled": float(ks_distance(s, pooled)) if len(s) else np.nan})
        curves.append(pd.DataFrame({"series": ch, "strain": grid,
                                    "cumulative": np.searchsorted(s, grid, side="right")}))
    es = np.sort(ev.strain.to_numpy(float))
    rows.append({"sensor": "MTM events", "hits": len(es), "onset_strain": float(es[0]),
                 "median_strain": float(np.median(es)),
                 "median_over_peak": float(np.median(es)) / eps_peak,
                 "ks_to_pooled": float(ks_distance(es, pooled))})
    curves.append(pd.DataFrame({"series": "mtm", "strain": grid,
                                "cumulative": np.searchsorted(es, grid, side="right")}))
    table = pd.DataFrame(rows)
    with atomic_write(out / "pvbm_sensors.csv") as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    with atomic_write(out / "pvbm_sensors_curves.csv") as tmp:
        pd.concat(curves).to_csv(tmp, index=False, float_format="%.6g")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    ax = axes[0]
    cmap = plt.get_cmap("viridis")
    for k, ch in enumerate("abcdefghi"):
        c = curves[k]
        ax.plot(c.strain * 100, c.cumulative, color=cmap(k / 8), lw=1.2, label=f"sensor {ch}")
    ax.set_xlabel("axial strain [%]")
    ax.set_ylabel("cumulative PVBM hits [-]")
    ax.set_title(f"PVBM hits, nine sensors ({run.n_particles} discs)")
    ax2 = ax.twinx()
    ax2.plot(hist.strain * 100, hist.stress / 1e6, color="0.3", ls="--", lw=1, label="stress")
    ax2.set_ylabel("axial stress [MPa]", color="0.3")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax = axes[1]
    norm = [c.cumulative / max(c.cumulative.iloc[-1], 1) for c in curves]
    for k, ch in enumerate("abcdefghi"):
        ax.plot(grid * 100, norm[k], color=cmap(k / 8), lw=1.0, alpha=0.8)
    ax.plot(grid * 100, norm[-1], color="tab:red", lw=2.0, label="MTM events")
    ax.axvline(eps_peak * 100, color="k", ls=":", lw=1, label="peak stress")
    ax.set_xlabel("axial strain [%]")
    ax.set_ylabel("normalised cumulative count [-]")
    ax.set_title("sensors a-i (thin) against MTM (red)")
    ax.legend(loc="upper left", fontsize=8)
    with atomic_write(out / "pvbm_sensors.png") as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    info = {"machine": machine(), "particles": run.n_particles, "steps": int(res.steps),
            "wall_s": res.wall_seconds, "peak_strain": eps_peak,
            "ucs_MPa": res.peak_stress / 1e6}
    print(table.to_string(index=False))
    print(json.dumps(info))
    if keep is not None:
        keep.cleanup()


if __name__ == "__main__":
    main()
