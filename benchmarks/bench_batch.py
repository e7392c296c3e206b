"""Throughput of aekit.batch.detect and dem.sweep on a LocalCluster, run by hand (issue 16).

Two cases, each against a serial loop in this process measured in the same run:

* ``detect``: ``--files`` generated recordings of mixed formats (NumPy .npy, 2-channel float32
  WAV, Vallen tradb written by vallenae, cycling), ``--samples`` samples per channel at 2 MHz
  with AE bursts in noise; serial ``aekit.detect(aekit.read(f))`` file after file (and the same
  loop writing each catalogue to Parquet, as the batch does) against ``aekit.batch.detect``
  with 1 and 2 worker processes (files/s, samples/s). The hit counts of all variants must
  agree.
* ``sweep``: ``--runs`` small DEM runs (``--discs`` discs, ``--steps`` steps, seeds 1..runs)
  run one after the other in this process against ``dem.sweep`` with 1 and 2 workers (runs/s);
  the UCS of every run must agree.

Each LocalCluster is started once per worker count (start-up timed on its own) and warmed up
(numba caches loaded in each worker) before the timed batches; the serial loop is warmed up on
one file / one short run. Variants are repeated ``--repeats`` times, interleaved; medians are
reported. The machine may be shared: compare ratios from the same run only.

Usage::

    .venv/bin/python benchmarks/bench_batch.py                      # 200 files, 8 DEM runs
    .venv/bin/python benchmarks/bench_batch.py --smoke --json out.json   # seconds
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, os.fspath(HERE.parent / "tests"))     # batch_data: the seeded recordings

from _machine import machine  # noqa: E402
from batch_data import HINTS, write_recordings  # noqa: E402

OPTS = dict(hdt="100us", pdt="20us", hlt="200us")
THR = "40dB"


def _cluster(n: int):
    from distributed import Client, LocalCluster

    from aekit.batch import WORKER_ENV

    t0 = time.perf_counter()
    lc = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=dict(WORKER_ENV),
                      dashboard_address=":0", silence_logs=logging.ERROR)
    cl = Client(lc)
    return lc, cl, time.perf_counter() - t0


def serial_detect(files, out: Path | None = None) -> int:
    """The loop a user would write; with ``out``, each file's catalogue is also written."""
    import aekit

    n = 0
    for i, f in enumerate(files):
        cat = aekit.detect(aekit.read(f, **HINTS), THR, threads=1, **OPTS)
        if out is not None:
            cat.write(out / f"{i:05d}.parquet")
        n += len(cat)
    return n


def batch_detect(files, out: Path, cl) -> int:
    from aekit.batch import detect

    res = detect(files, THR, output=out, client=cl, progress=False, resume=False, **HINTS,
                 **OPTS)
    assert res.n_failed == 0, res.errors
    return res.n_hits


def case_detect(args, clusters, tmp: Path) -> dict:
    import aekit

    files = write_recordings(tmp / "recs", args.files, n_samples=args.samples, seed=0)
    samples = sum(len(tr) for f in files for tr in aekit.read(f, **HINTS))
    serial_detect(files[:3])                                    # JIT, imports
    for n, (_, cl, _) in clusters.items():
        batch_detect(files[:2 * n], tmp / f"warm{n}", cl)       # numba caches in each worker
    times: dict[str, list[float]] = {"serial": [], "serial + write": [],
                                     **{f"{n} workers": [] for n in clusters}}
    hits: dict[str, int] = {}
    for r in range(args.repeats):
        t0 = time.perf_counter()
        hits["serial"] = serial_detect(files)
        times["serial"].append(time.perf_counter() - t0)
        (tmp / f"serial-{r}").mkdir()
        t0 = time.perf_counter()
        hits["serial + write"] = serial_detect(files, tmp / f"serial-{r}")
        times["serial + write"].append(time.perf_counter() - t0)
        for n, (_, cl, _) in clusters.items():
            t0 = time.perf_counter()
            hits[f"{n} workers"] = batch_detect(files, tmp / f"out{n}-{r}", cl)
            times[f"{n} workers"].append(time.perf_counter() - t0)
    assert len(set(hits.values())) == 1, hits
    base = statistics.median(times["serial"])
    rows = []
    for k, ts in times.items():
        med = statistics.median(ts)
        rows.append({"variant": k, "median_s": med, "files_per_s": len(files) / med,
                     "samples_per_s": samples / med, "speedup": base / med, "runs": ts})
    return {"files": len(files), "samples": samples, "hits": hits["serial"], "rows": rows}


def _scenes(args):
    from dem.sweep import grid_scenes

    return grid_scenes({"preset_args": {"n_particles": args.discs},
                        "set": {"loading.velocity": 1.0, "loading.max_steps": args.steps},
                        "grid": {"seed": list(range(1, args.runs + 1))}})


def case_sweep(args, clusters, tmp: Path) -> dict:
    import dem
    from dem.sweep import run_one

    scenes = _scenes(args)
    warm = next(iter(scenes.values()))
    run_one(warm, tmp / "warm-serial")
    for n, (_, cl, _) in clusters.items():                      # compile/load in each worker
        dem.sweep(dict(list(scenes.items())[:n]), tmp / f"warm-sweep{n}", client=cl,
                  progress=False)
    times: dict[str, list[float]] = {"serial": [], **{f"{n} workers": [] for n in clusters}}
    ucs: dict[str, list[float]] = {}
    for r in range(args.repeats):
        t0 = time.perf_counter()
        ucs["serial"] = [run_one(sc, tmp / f"serial-{r}" / name)["ucs_Pa"]
                         for name, sc in scenes.items()]
        times["serial"].append(time.perf_counter() - t0)
        for n, (_, cl, _) in clusters.items():
            t0 = time.perf_counter()
            table = dem.sweep(scenes, tmp / f"sweep{n}-{r}", client=cl, progress=False)
            times[f"{n} workers"].append(time.perf_counter() - t0)
            assert (table["status"] == "done").all(), table
            ucs[f"{n} workers"] = table["ucs_Pa"].tolist()
    assert all(v == ucs["serial"] for v in ucs.values()), ucs
    base = statistics.median(times["serial"])
    rows = [{"variant": k, "median_s": statistics.median(ts),
             "runs_per_s": len(scenes) / statistics.median(ts),
             "speedup": base / statistics.median(ts), "runs": ts} for k, ts in times.items()]
    return {"runs": len(scenes), "discs": args.discs, "steps": args.steps, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--files", type=int, default=200)
    ap.add_argument("--samples", type=int, default=200_000, help="samples per channel and file")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--discs", type=int, default=300)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--case", choices=("detect", "sweep", "all"), default="all")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, one repeat (seconds)")
    ap.add_argument("--json", default=None, help="write the results here")
    args = ap.parse_args(argv)
    if args.smoke:
        args.files, args.samples, args.runs, args.discs, args.steps, args.repeats = \
            6, 20_000, 2, 150, 300, 1
    info = machine(command=" ".join(["benchmarks/bench_batch.py", *(argv or sys.argv[1:])]))
    clusters = {}
    out: dict = {"machine": info}
    try:
        for n in args.workers:
            clusters[n] = _cluster(n)
        out["cluster_start_s"] = {n: c[2] for n, c in clusters.items()}
        with tempfile.TemporaryDirectory(prefix="aekit-bench-batch-") as tmp:
            if args.case in ("detect", "all"):
                out["detect"] = case_detect(args, clusters, Path(tmp))
            if args.case in ("sweep", "all"):
                out["sweep"] = case_sweep(args, clusters, Path(tmp))
    finally:
        for lc, cl, _ in clusters.values():
            cl.close()
            lc.close()
    print(json.dumps(info))
    print(f"cluster start-up (s): {out['cluster_start_s']}")
    if "detect" in out:
        d = out["detect"]
        print(f"detect: {d['files']} files, {d['samples']:.3g} samples, {d['hits']} hits")
        for r in d["rows"]:
            print(f"  {r['variant']:>14}: {r['median_s']:7.2f} s  {r['files_per_s']:7.1f} files/s"
                  f"  {r['samples_per_s'] / 1e6:7.1f} Msamples/s  x{r['speedup']:.2f}")
    if "sweep" in out:
        s = out["sweep"]
        print(f"sweep: {s['runs']} runs of {s['discs']} discs, {s['steps']} steps")
        for r in s["rows"]:
            print(f"  {r['variant']:>14}: {r['median_s']:7.2f} s  {r['runs_per_s']:6.2f} runs/s"
                  f"  x{r['speedup']:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
