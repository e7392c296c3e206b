"""Stage 2 of the DEM location check: locate PVBM events, score them against the MTM events.

Reads the run folder of ``benchmarks/locate_dem_run.py`` and, for each sensor set, detection
threshold and picker:

1. detrends every velocity component (``dem.pvbm.detrend_quasistatic``, running median of 401
   steps, as the PVBM preset) and combines x and y into ``|v|`` per point
   (:func:`aekit.locate.pvbm.combine_components`);
2. detects hits (``aekit.hits.detect``, the PVBM preset's HDT 20 / HLT 20 / max 40 steps) at the
   threshold; optionally re-picks each arrival with AIC (100 steps before the crossing, 30 after);
3. locates with :func:`aekit.locate.locate` (grid + Geiger, min 4 sensors, speed
   :func:`aekit.locate.pvbm.p_wave_speed` of the scene);
4. matches each located event to the MTM event nearest in time (within aperture / v) and
   measures the distance to its centroid, and to the nearest crack (in space) that broke within
   that time of the origin.

The baseline row "specimen centre" scores the centre of the specimen as if it were every
event's location: a location is only informative where it beats it.

Run by hand after stage 1 (under a minute per run folder):

    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem.py run_locate [run_locate_s04] \
        --out docs/images/location
    PYTHONPATH=$PWD .venv/bin/python benchmarks/locate_dem.py --smoke   # both stages, tiny

Writes ``location_errors.csv`` (the table), ``located_events.png`` (nine sensors, AIC, the
paper's threshold ... see --figure-*), ``error_cdf.png``, and prints the Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

PAPER = tuple("abcdefghi")
SETS = {
    "4 (paper corners a c g i)": ("a", "c", "g", "i"),
    "9 (paper a-i)": PAPER,
    "8 (ring, every other)": tuple(f"r{k:02d}" for k in range(0, 16, 2)),
    "16 (ring)": tuple(f"r{k:02d}" for k in range(16)),
    "25 (paper + ring)": PAPER + tuple(f"r{k:02d}" for k in range(16)),
}


def load_run(folder: Path):
    from aekit.core import Stream, Trace
    from dem.pvbm import detrend_quasistatic

    from aekit.locate.pvbm import combine_components

    meta = json.loads((folder / "run.json").read_text())
    z = np.load(folder / "sensors.npz", allow_pickle=False)
    lay = pd.read_csv(folder / "layout.csv")
    dt, every, start = float(z["dt"]), int(z["step_every"]), int(z["start_index"])
    st = Stream()
    for r in lay.itertuples():
        tr = Trace(np.asarray(z[r.name], np.float64), delta=dt * every, axis="step",
                   start_index=start, units="m/s", channel=r.name,
                   position=(r.x, r.y, 0.0), direction=(r.dx, r.dy, 0.0))
        st.append(detrend_quasistatic(tr, "median", window=max(3, 401 // every)))
    mag = combine_components(st)
    mtm = pd.read_parquet(folder / "mtm_events.parquet")
    cracks = pd.read_parquet(folder / "cracks.parquet")
    return meta, mag, mtm, cracks


#: Quality filter for the "good" columns: inside the specimen, converged, standard ellipse
#: semi-major axis at most this (m).
GOOD_ELLIPSE = 5e-3


def score(ev: pd.DataFrame, mtm: pd.DataFrame, cracks: pd.DataFrame, tol: float) -> pd.DataFrame:
    """Per located event: matched MTM event, distance to its centroid and to the nearest crack."""
    out = []
    mt = mtm["time"].to_numpy(float)
    mxy = mtm[["x", "y"]].to_numpy(float)
    ct = cracks["time"].to_numpy(float)
    cxy = cracks[["x", "y"]].to_numpy(float)
    for r in ev.itertuples():
        k = int(np.argmin(np.abs(mt - r.time))) if mt.size else -1
        ok = k >= 0 and abs(mt[k] - r.time) <= tol
        d_c = float(np.hypot(*(mxy[k] - (r.x, r.y)))) if ok else np.nan
        near = np.abs(ct - r.time) <= tol
        d_k = float(np.hypot(*(cxy[near] - (r.x, r.y)).T).min()) if near.any() else np.nan
        good = (not bool(r.outside)) and bool(r.converged) and \
            bool(np.isfinite(r.ellipse_major)) and r.ellipse_major <= GOOD_ELLIPSE
        out.append({"matched": ok, "err_centroid": d_c, "err_crack": d_k,
                    "outside": bool(r.outside), "good": good})
    return pd.DataFrame(out, columns=["matched", "err_centroid", "err_crack", "outside", "good"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", help="run folders of locate_dem_run.py")
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.01, 0.02, 0.05])
    ap.add_argument("--out", default="docs/images/location")
    ap.add_argument("--smoke", action="store_true",
                    help="stage 1 at its smoke size (locate_dem_run.SMOKE) and this stage on it, "
                         "all in a temporary folder: does the script still run? "
                         "(tests/test_benchmarks_smoke.py)")
    args = ap.parse_args()
    if args.smoke:
        from locate_dem_run import SMOKE, write_run

        with tempfile.TemporaryDirectory() as tmp:
            write_run(Path(tmp) / "run", threads=1, progress=False, **SMOKE)
            analyse([Path(tmp) / "run"], args.thresholds, Path(tmp) / "out")
            print("wrote", ", ".join(sorted(p.name for p in (Path(tmp) / "out").iterdir())))
    elif not args.runs:
        ap.error("give at least one run folder of locate_dem_run.py (or --smoke)")
    else:
        analyse([Path(r) for r in args.runs], args.thresholds, Path(args.out))


def analyse(runs: list[Path], thresholds: list[float], out: Path) -> None:
    """Score every run folder in ``runs``; write the table and figures into ``out``, print."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import dem
    from aekit.hits import detect
    from aekit.locate import Outline, SensorArray, locate, pick_hits, plot_locations
    from aekit.locate.pvbm import p_wave_speed
    from aekit.utils import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    rows, curves = [], {}
    fig_done = False
    for folder in runs:
        meta, mag, mtm, cracks = load_run(folder)
        scene = dem.Scene.from_dict(meta["scene"])
        w, h = meta["width"], meta["height"]
        vp = p_wave_speed(scene)
        full = SensorArray.from_stream(mag, outline=Outline.box((0, 0), (w, h)))
        tol = full.aperture / vp
        label_run = f"n={meta['particles']}, safety {meta['safety']} (dt {meta['dt']:.3g} s)"
        # baseline: the specimen centre for every MTM event
        d0 = np.hypot(mtm.x - w / 2, mtm.y - h / 2).to_numpy() * 1e3
        rows.append({"run": label_run, "sensors": "specimen centre (baseline)", "threshold": "",
                     "picker": "", "located": len(mtm), "matched": len(mtm),
                     "median_centroid_mm": np.median(d0), "p90_centroid_mm": np.percentile(d0, 90),
                     "median_crack_mm": np.nan, "p90_crack_mm": np.nan, "outside": 0,
                     "good": len(mtm), "median_good_mm": np.median(d0),
                     "p90_good_mm": np.percentile(d0, 90)})
        for thr in thresholds:
            hits = detect(mag, thr, hdt="20 samples", hlt="20 samples",
                          max_duration="40 samples", units="m/s", spectra=False, threads=1)
            aic_hits = pick_hits(hits, mag, "aic", pre=100, post=30) if len(hits) else hits
            for picker, hh in (("threshold", hits), ("AIC", aic_hits)):
                for name, chans in SETS.items():
                    arr = full.subset(chans)
                    sel = hh[hh["channel"].astype(str).isin(chans)]
                    if len(sel) == 0:
                        ev = pd.DataFrame(columns=["time", "x", "y", "outside", "converged",
                                                   "ellipse_major"])
                    else:
                        ev = locate(sel, arr, vp, min_hits=4)
                    sc = score(ev, mtm, cracks, tol)
                    m = sc[sc.matched]
                    ec = m.err_centroid.to_numpy() * 1e3
                    ek = m.err_crack.dropna().to_numpy() * 1e3
                    eg = m[m.good].err_centroid.to_numpy() * 1e3
                    rows.append({
                        "run": label_run, "sensors": name, "threshold": thr, "picker": picker,
                        "located": len(ev), "matched": int(sc.matched.sum()),
                        "median_centroid_mm": np.median(ec) if ec.size else np.nan,
                        "p90_centroid_mm": np.percentile(ec, 90) if ec.size else np.nan,
                        "median_crack_mm": np.median(ek) if ek.size else np.nan,
                        "p90_crack_mm": np.percentile(ek, 90) if ek.size else np.nan,
                        "outside": int(sc.outside.sum()), "good": int(eg.size),
                        "median_good_mm": np.median(eg) if eg.size else np.nan,
                        "p90_good_mm": np.percentile(eg, 90) if eg.size else np.nan})
                    key = (label_run, name, thr, picker)
                    curves[key] = np.sort(ec)
                    if (not fig_done and name == "9 (paper a-i)" and picker == "AIC"
                            and thr == 0.01 and len(ev)):
                        plot_locations(ev, arr, out / "located_events.png", mtm=mtm,
                                       max_ellipse=0.02,
                                       title=f"{label_run}\nnine PVBM sensors, |v| >= {thr} m/s,"
                                             f" AIC: {len(ev)} located, {len(mtm)} MTM events")
                        ev_w = pd.DataFrame(ev).drop(columns=["channels"])
                        with atomic_write(out / "located_events.csv") as tmp:
                            ev_w.to_csv(tmp, index=False, float_format="%.6g")
                        fig_done = True
    df = pd.DataFrame(rows)
    with atomic_write(out / "location_errors.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.4g")
    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    for key, e in curves.items():
        run, name, thr, picker = key
        if picker != "AIC" or thr != 0.01 or e.size == 0:
            continue
        ax.step(e, np.arange(1, e.size + 1) / e.size, where="post",
                label=f"{name}; {run.split(' (')[0]}")
    ax.set(xlabel="error against the MTM centroid (mm)", ylabel="fraction of matched events",
           xscale="log")
    ax.legend(fontsize=7)
    with atomic_write(out / "error_cdf.png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    print(json.dumps(machine()))
    print("| run | sensors | threshold (m/s) | picker | located | matched to MTM | median / p90 "
          "error to MTM centroid (mm) | median / p90 to nearest crack (mm) | outside | "
          "good (matched) | good: median / p90 to centroid (mm) |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        f = (lambda a, b: "-" if not np.isfinite(a) else f"{a:.1f} / {b:.1f}")
        print(f"| {r['run']} | {r['sensors']} | {r['threshold']} | {r['picker']} | "
              f"{r['located']} | {r['matched']} | {f(r['median_centroid_mm'], r['p90_centroid_mm'])}"
              f" | {f(r['median_crack_mm'], r['p90_crack_mm'])} | {r['outside']} | {r['good']} | "
              f"{f(r['median_good_mm'], r['p90_good_mm'])} |")


if __name__ == "__main__":
    main()
