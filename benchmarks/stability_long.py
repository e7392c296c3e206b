"""Long versions of the stability hard cases (issue 8; run by hand, ~6-8 min on 2 cores).

    .venv/bin/python benchmarks/stability_long.py                 # everything
    .venv/bin/python benchmarks/stability_long.py --part detect   # or bvalue, dem
    .venv/bin/python benchmarks/stability_long.py --smoke         # tiny: does it still run?

The short CI versions are tests/test_stability_{detect,bvalue,dem}.py. Here:

detect
    A threshold at the noise level (Gaussian noise, threshold = 1 sigma, HDT 3 / max duration
    200 samples): the hit count of aekit against tests/naive_detect.py on a 1e6-sample prefix,
    then the peak RSS of a fresh subprocess streaming 1e7 and 1e8 samples chunk by chunk
    (``HitDetector.feed``, hits counted and dropped) and of ``detect`` on a 2e7-sample array
    (all hits kept). Continuous emission (a never-ending 150 kHz sine above threshold) streamed
    for 2e7 and 1e8 samples, with and without ``max_duration`` (the retained tail of an open
    hit grows without it, as documented).
bvalue
    1e7 binned GR hits, every estimator, whole catalogue, against closed forms on integer bin
    indices; 5e7 hits (mle, whole and 100-hit windows every 100) in a subprocess, peak RSS.
dem
    1e6 steps of an undamped, frictionless, unbreakable 40-disc cluster (safety 0.5) and 2e6
    at safety 0.25 (the same physical time): total-energy deviation; the ratio of platen to
    mid-specimen stress at platen velocities 1x, 3x, 10x, 30x, 100x the paper's (0.05 m/s) at
    0.1, 0.2 and 0.3 % axial strain (500 discs).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _machine import machine  # noqa: E402  (benchmarks/, beside this script)

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
sys.path.insert(0, str(ROOT / "tests"))



def child(code: str, *args) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON line; add its peak RSS.

    The peak is VmHWM from /proc/self/status (reset by exec), not ``ru_maxrss``, which Linux
    carries over from the parent across fork + exec."""
    helper = r"""
def _vm(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1]) / 1024
"""
    wrapped = helper + code + r"""
import json as _j
_r = None
with open("/proc/self/status") as _fh:
    for _line in _fh:
        if _line.startswith("VmHWM:"):
            _r = int(_line.split()[1]) / 1024
print(_j.dumps({**OUT, "peak_rss_mb": _r}))
"""
    p = subprocess.run([PY, "-c", wrapped, *map(str, args)], capture_output=True, text=True,
                       cwd=ROOT)
    if p.returncode:
        return {"error": p.stderr[-2000:]}
    return json.loads(p.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------- detect
_STORM = r"""
import sys, time, numpy as np
from aekit.hits import HitDetector, detect
detect(np.ones(1000), 0.5, hdt="3 samples", sampling_rate=1e6)      # load the kernels
base = _vm("VmRSS:")
mode, n = sys.argv[1], int(float(sys.argv[2]))
sigma, chunk = 1e-3, 1 << 20
rng = np.random.default_rng(1)
t0 = time.perf_counter()
if mode == "stream":
    det = HitDetector(sigma, sampling_rate=1e6, hdt="3 samples", max_duration="200 samples")
    hits = 0
    for i in range(0, n, chunk):
        hits += len(det.feed(sigma * rng.standard_normal(min(chunk, n - i))))
    hits += len(det.flush())
else:
    x = sigma * rng.standard_normal(n)
    hits = len(detect(x, sigma, hdt="3 samples", max_duration="200 samples", sampling_rate=1e6,
                      threads=1))
OUT = {"mode": mode, "n": n, "hits": hits, "seconds": time.perf_counter() - t0,
       "rss_after_import_mb": base}
"""

_CONT = r"""
import sys, time, numpy as np
from aekit.hits import HitDetector
HitDetector(0.5, sampling_rate=1e6, hdt="3 samples").feed(np.ones(1000))   # load the kernels
base = _vm("VmRSS:")
n, md = int(float(sys.argv[1])), sys.argv[2]
md = None if md == "none" else md
chunk = 1 << 20
det = HitDetector(0.5, sampling_rate=1e6, hdt="100 samples", max_duration=md)
t0 = time.perf_counter()
hits = 0
tail = 0
for i in range(0, n, chunk):
    k = np.arange(i, min(i + chunk, n))
    hits += len(det.feed(np.sin(2 * np.pi * 0.15 * k)))
    tail = max(tail, sum(a.size for _, a in det._pieces))
hits += len(det.flush())
OUT = {"n": n, "max_duration": md, "hits": hits, "max_tail_samples": tail,
       "seconds": time.perf_counter() - t0, "rss_after_import_mb": base}
"""


def part_detect(smoke: bool = False) -> dict:
    from naive_detect import naive_detect

    from aekit.hits import detect

    sigma = 1e-3
    x = sigma * np.random.default_rng(1).standard_normal(20_000 if smoke else 1_000_000)
    t0 = time.perf_counter()
    ref = naive_detect(x, sigma, fs=1e6, hdt=3, max_duration=200)
    t_naive = time.perf_counter() - t0
    got = detect(x, sigma, hdt="3 samples", max_duration="200 samples", sampling_rate=1e6)
    out = {"prefix_1e6": {"aekit_hits": len(got), "naive_hits": len(ref),
                          "steps_equal": bool(np.array_equal(got.step.to_numpy(),
                                                             [r["step"] for r in ref])),
                          "naive_seconds": t_naive}}
    out["storm"] = [child(_STORM, "stream", n) for n in ((3e6,) if smoke else (1e6, 1e7, 1e8))]
    out["storm"].append(child(_STORM, "whole", 1e5 if smoke else 2e7))
    out["continuous"] = [child(_CONT, n, md) for n in ((3e6,) if smoke else (2e7, 1e8))
                         for md in ("10000 samples", "none")]
    return out


# --------------------------------------------------------------------------------- bvalue
_BIG = r"""
import sys, time, math, numpy as np
from aekit.stats import bvalue
n = int(float(sys.argv[1]))
dm, mc = 0.05, 2.0
k = np.random.default_rng(2).geometric(1 - 10 ** (-dm), n) - 1
m = mc + k * dm
t0 = time.perf_counter()
b = float(bvalue(m, delta_m=dm, mc=mc).b[0])
t1 = time.perf_counter()
r = bvalue(m, window=100, stride=100, delta_m=dm, mc=mc, uncertainty="none")
t2 = time.perf_counter()
kb = k.sum(dtype=np.int64) / n
want = math.log1p(1 / kb) / (dm * math.log(10))
kw = k.reshape(-1, 100).sum(axis=1) / 100
ww = np.log1p(1 / kw) / (dm * math.log(10))
OUT = {"n": n, "b": b, "rel_err_whole": abs(b - want) / want, "whole_s": t1 - t0,
       "windows": len(r), "windows_s": t2 - t1,
       "max_rel_err_windows": float(np.nanmax(np.abs(r.b.to_numpy() - ww) / ww))}
"""


def part_bvalue(smoke: bool = False) -> dict:
    from aekit.stats import bvalue

    n, dm, mc = (100_000 if smoke else 10_000_000), 0.05, 2.0
    k = np.random.default_rng(3).geometric(1 - 10 ** (-dm), n) - 1
    m = mc + k * dm
    ln10 = math.log(10)
    d = np.diff(k)
    d = d[d >= 1]
    kk = round((3.0 - mc) / dm)
    kc = np.minimum(k, kk)
    ncum = np.cumsum(np.bincount(k)[::-1])[::-1]
    mu, sd = float(np.mean(m)), float(np.std(m))
    want = {
        "mle": math.log1p(1 / (k.sum() / n)) / (dm * ln10),
        "aki": math.log10(math.e) / (k.sum() / n * dm),
        "utsu": math.log10(math.e) / (k.sum() / n * dm + dm / 2),
        "bpositive": math.log1p(1 / (d.sum() / d.size - 1)) / (dm * ln10),
        "censored": math.log1p(int(np.sum(kc < kk)) / kc.sum()) / (dm * ln10),
        "lsq": -np.polyfit(mc + np.arange(ncum.size) * dm, np.log10(ncum), 1)[0],
        "ib": (math.log10(np.count_nonzero(m >= mu - sd - 1e-9 * dm))
               - math.log10(np.count_nonzero(m >= mu + sd - 1e-9 * dm))) / (2 * sd),
    }
    rows = []
    for meth, w in want.items():
        data = mc + kc * dm if meth == "censored" else m
        kw = {"saturation": 3.0} if meth == "censored" else {}
        t0 = time.perf_counter()
        b = float(bvalue(data, meth, delta_m=dm, mc=mc, **kw).b[0])
        rows.append({"method": meth, "b": b, "closed_form": w, "rel_err": abs(b - w) / w,
                     "seconds": time.perf_counter() - t0})
    return {"1e7": rows, "5e7": child(_BIG, 1e5 if smoke else 5e7)}


# --------------------------------------------------------------------------------- dem
def part_dem(smoke: bool = False) -> dict:
    from test_stability_dem import _load_to, tiny_cluster

    out: dict = {"energy": []}
    for safety, steps in (((0.5, 1000), (0.25, 2000)) if smoke
                          else ((0.5, 1_000_000), (0.25, 2_000_000))):
        sim = tiny_cluster()
        sim.dt = safety * sim.dt_crit
        sim.advance(1)
        e0 = sim.energy()["total"]
        tot = []
        t0 = time.perf_counter()
        for _ in range(100):
            sim.advance(steps // 100)
            tot.append(sim.energy()["total"])
        tot = np.array(tot)
        out["energy"].append({"safety": safety, "steps": steps, "discs": sim.n,
                              "seconds": time.perf_counter() - t0, "e0": e0,
                              "max_rel_dev": float(np.max(np.abs(tot - e0)) / e0),
                              "end_rel": float((tot[-1] - e0) / e0),
                              "rel_dev_at_10pct": float((tot[9] - e0) / e0),
                              "cracks": sim.n_cracks})
    out["platen"] = []
    for f in ((100,) if smoke else (1, 3, 10, 30, 100)):
        for eps in ((0.001,) if smoke else (0.001, 0.002, 0.003)):
            platen, mid, got = _load_to(f, strain=eps)
            out["platen"].append({"factor": f, "velocity": 0.05 * f, "strain": got,
                                  "platen_mpa": platen / 1e6, "mid_mpa": mid / 1e6,
                                  "ratio": platen / mid if mid else math.inf})
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("detect", "bvalue", "dem", "all"), default="all")
    ap.add_argument("--json", default="/tmp/stability_long.json")
    ap.add_argument("--smoke", action="store_true",
                    help="every part at a tiny size, no JSON written: does it still run?")
    a = ap.parse_args(argv)
    res = {"machine": machine()}
    parts = ("detect", "bvalue", "dem") if a.part == "all" else (a.part,)
    for p in parts:
        t0 = time.perf_counter()
        res[p] = {"detect": part_detect, "bvalue": part_bvalue, "dem": part_dem}[p](a.smoke)
        res[p]["wall_s"] = time.perf_counter() - t0
        print(json.dumps({p: res[p]}, indent=1), flush=True)
    res["load_after"] = os.getloadavg()
    if not a.smoke:
        Path(a.json).write_text(json.dumps(res, indent=1))
    text = json.dumps(res)
    if '"error"' in text or '"steps_equal": false' in text:
        raise SystemExit("a child process failed or aekit and naive_detect disagree (see above)")


if __name__ == "__main__":
    main()
