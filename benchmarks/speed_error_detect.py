"""Speed against feature error for the hit detector's fast paths (issue 8; run by hand).

    .venv/bin/python benchmarks/speed_error_detect.py                 # 1e7 samples (~20 s)
    .venv/bin/python benchmarks/speed_error_detect.py --n 2e6 --repeat 3 --no-plot   # quick
    .venv/bin/python benchmarks/speed_error_detect.py --smoke    # tiny: does it still run?

Signal: ``--n`` samples at 1 MHz, Gaussian noise of 10 uV rms and ``--bursts`` decaying bursts
(150 kHz, tau 300 us, peak 0.3-30 mV log-uniform); PDT 200 / HDT 800 / HLT 1000 us, 45 dB(AE).

The reference is ``detect`` on the float64 array, whole (one chunk), with spectra. Each variant:

* input dtype: float32 (the same signal rounded to float32) and int16 (the signal quantised with
  ``calib`` = 1.05 max|x| / 32767 V per count, and with a coarse 12-bit ADC: 16x that step);
* chunk size: 2^12 ... 2^22 samples (the streaming path; must be exact);
* spectra off (``spectra=False``: the per-hit FFT skipped; the detector has no spectrum-length
  or zero-padding option to approximate, so on/off is the only spectral choice);
* threads 1 and 2 (the block scan).

is timed (median of ``--repeat`` runs, interleaved with the reference so load changes hit all
alike) and compared with the reference hit by hit: hits are matched on the first-crossing
index; the table gives matched / missed / extra hits and, over the matched hits, the median and
99th percentile of the relative error of each feature. Results go to ``--json`` and, with
plots, to ``docs/images/accuracy/detect_*.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from _machine import machine  # noqa: E402  (benchmarks/, beside this script)

FS = 1e6
NOISE = 1e-5
PARAMS = dict(pdt="200us", hdt="800us", hlt="1000us")
THR = "45dB"
FEATURES = ("amplitude", "rise_time", "duration", "counts", "energy", "signal_strength", "rms",
            "frequency_peak", "frequency_centroid")
ROOT = Path(__file__).resolve().parents[1]



def make_signal(n: int, n_bursts: int, seed: int = 0) -> np.ndarray:
    """Sparse AE signal in V (float64)."""
    rng = np.random.default_rng(seed)
    x = NOISE * rng.standard_normal(n)
    t = np.arange(3000) / FS
    b = np.exp(-t / 3e-4) * np.sin(2 * np.pi * 150e3 * t)
    starts = np.sort(rng.choice(n - b.size, n_bursts, replace=False))
    for s in starts:
        x[s:s + b.size] += 10 ** rng.uniform(-3.5, -1.5) * b
    return x


def compare(ref, cat) -> dict:
    """Hit matching on the first crossing and relative feature errors of the matched hits."""
    rs, cs = ref.step.to_numpy(), cat.step.to_numpy()
    common, ir, ic = np.intersect1d(rs, cs, return_indices=True)
    out = {"hits": len(cat), "matched": int(common.size), "missed": int(rs.size - common.size),
           "extra": int(cs.size - common.size), "features": {}}
    for f in FEATURES:
        a = ref[f].to_numpy(dtype=float)[ir]
        b = cat[f].to_numpy(dtype=float)[ic]
        ok = np.isfinite(a) & (a != 0)
        if not ok.any() or np.all(np.isnan(b[ok])):
            out["features"][f] = {"median": None, "p99": None, "max": None}
            continue
        e = np.abs(b[ok] - a[ok]) / np.abs(a[ok])
        out["features"][f] = {"median": float(np.median(e)), "p99": float(np.quantile(e, 0.99)),
                              "max": float(e.max())}
    return out


def run_bench(n: int, n_bursts: int, repeat: int) -> dict:
    from aekit.core import Trace
    from aekit.hits import detect

    x = make_signal(n, n_bursts)
    calib16 = 1.05 * float(np.abs(x).max()) / 32767
    q16 = np.clip(np.round(x / calib16), -32768, 32767).astype(np.int16)
    calib12 = 16 * calib16
    q12 = np.clip(np.round(x / calib12), -2048, 2047).astype(np.int16)
    inputs = {
        "float64": Trace(x, sampling_rate=FS, units="V"),
        "float32": Trace(x.astype(np.float32), sampling_rate=FS, units="V"),
        "int16": Trace(q16, sampling_rate=FS, units="V", calib=calib16),
        "int16 (12-bit ADC)": Trace(q12, sampling_rate=FS, units="V", calib=calib12),
    }
    for tr in inputs.values():        # warm up: load the numba cache for every dtype
        detect(tr.slice(0, 0.05), THR, **PARAMS)

    def case(dtype="float64", chunk=None, spectra=True, threads=1):
        tr = inputs[dtype]
        return lambda: detect(tr, THR, **PARAMS, chunk_size=chunk or n, spectra=spectra,
                              threads=threads)

    cases = {"float64, whole (reference)": case()}
    for d in ("float32", "int16", "int16 (12-bit ADC)"):
        cases[f"{d}, whole"] = case(d)
    for k in (12, 14, 16, 18, 20, 22):
        cases[f"float64, chunk 2^{k}"] = case(chunk=1 << k)
    cases["float32, chunk 2^22"] = case("float32", 1 << 22)
    cases["float64, whole, no spectra"] = case(spectra=False)
    cases["float32, whole, no spectra"] = case("float32", spectra=False)
    cases["float64, whole, 2 threads"] = case(threads=2)
    cases["float32, whole, 2 threads"] = case("float32", threads=2)
    ref = cases["float64, whole (reference)"]()
    res = {"n": n, "bursts": n_bursts, "reference_hits": len(ref),
           "calib_int16": calib16, "calib_int12": calib12, "cases": {}}
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeat):
        for k, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    t_ref = float(np.median(times["float64, whole (reference)"]))
    for k, fn in cases.items():
        t = float(np.median(times[k]))
        cmp = compare(ref, fn())
        res["cases"][k] = {"seconds": t, "msps": n / t / 1e6, "speed_vs_ref": t_ref / t, **cmp}
    return res


def fmt(v) -> str:
    if v is None:
        return "n/a"
    if v == 0:
        return "0"
    return f"{v:.1e}"


def table(res: dict) -> str:
    lines = ["| variant | MS/s | speed / ref | hits | matched | missed | extra | amplitude "
             "med / p99 | energy med / p99 | duration med / p99 | counts med / p99 | "
             "f_peak med / p99 | f_centroid med / p99 |",
             "|---|---:|---:|---:|---:|---:|---:|---|---|---|---|---|---|"]
    for k, c in res["cases"].items():
        f = c["features"]

        def mp(name):
            return f"{fmt(f[name]['median'])} / {fmt(f[name]['p99'])}"

        lines.append(f"| {k} | {c['msps']:.0f} | {c['speed_vs_ref']:.2f} | {c['hits']} | "
                     f"{c['matched']} | {c['missed']} | {c['extra']} | {mp('amplitude')} | "
                     f"{mp('energy')} | {mp('duration')} | {mp('counts')} | "
                     f"{mp('frequency_peak')} | {mp('frequency_centroid')} |")
    return "\n".join(lines)


def plot(res: dict, outdir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    c = res["cases"]
    chunks = [k for k in c if "chunk 2^" in k and k.startswith("float64")]
    fig, ax = plt.subplots(figsize=(6, 3.4), dpi=100)
    xs = [int(k.split("^")[1]) for k in chunks]
    ax.plot(xs, [c[k]["msps"] for k in chunks], "o-", label="float64, chunked")
    ax.axhline(c["float64, whole (reference)"]["msps"], color="k", ls="--",
               label="float64, whole array")
    ax.axhline(c["float32, whole"]["msps"], color="C1", ls=":", label="float32, whole array")
    ax.set_xlabel("chunk size [log2 samples]")
    ax.set_ylabel("throughput [MS/s]")
    exact = all(c[k]["missed"] == 0 and c[k]["extra"] == 0 and
                all((v["max"] or 0) == 0 for v in c[k]["features"].values()) for k in chunks)
    ax.set_title(f"detect: throughput vs chunk size ({res['n']:.0e} samples)\n"
                 + ("features identical to the whole-array run for every chunk size" if exact
                    else "WARNING: some chunk size changed the features"), fontsize=9)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p1 = outdir / "detect_chunks.png"
    fig.savefig(p1)
    plt.close(fig)

    names = ["float64, whole (reference)", "float32, whole", "int16, whole",
             "int16 (12-bit ADC), whole", "float64, whole, no spectra",
             "float32, whole, 2 threads"]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    floor = 1e-17
    for k, mk in zip(names[1:4], "os^"):
        errs = [max(c[k]["features"][f]["p99"] or floor, floor) for f in
                ("amplitude", "energy", "duration", "counts", "frequency_centroid")]
        ax.semilogy(range(5), errs, mk + "-", label=f"{k} ({c[k]['msps']:.0f} MS/s)")
    ax.set_xticks(range(5), ["amplitude", "energy", "duration", "counts", "f centroid"])
    ax.set_ylabel("99th pct. relative error vs float64")
    ax.set_title(f"detect: feature error of quantised input ({c[names[0]]['msps']:.0f} MS/s "
                 "float64)\n(1e-17 = exact)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p2 = outdir / "detect_dtype_error.png"
    fig.savefig(p2)
    plt.close(fig)
    return [str(q.relative_to(ROOT)) if q.is_relative_to(ROOT) else str(q) for q in (p1, p2)]


def window_error(windows=(1024, 4096, 16384, 65536), dense_n=int(2.5e6)) -> dict:
    """Error of spectra on a bounded window (``spectrum_window``) against the exact FFT of the
    whole hit: the 4 real Vallen steel-plate hits (~100,000 samples each, 5 MHz) and the dense
    bearing-like signal of bench_detect.py (hits cut at 100 ms, 500 kHz)."""
    import aekit.io as aio
    from aekit.datasets import fetch
    from aekit.hits import detect
    from bench_detect import make_dense

    out: dict = {}
    try:
        st = aio.read_tradb(fetch("vallen-steel-plate") / "sample.tradb")
    except Exception as exc:                       # no data: say so, keep the dense part
        out["vallen"] = {"skipped": str(exc)}
        st = None
    sets = []
    if st is not None:
        sets.append(("vallen steel plate (4 hits, 5 MHz)", st,
                     dict(hdt="250us", hlt="2us"), "40dB"))
    from aekit.core import Trace

    x = make_dense(dense_n)
    sets.append((f"dense bearing-like ({dense_n:.3g} samples, 500 kHz)",
                 Trace(x, sampling_rate=5e5, units="V"),
                 dict(pdt="200us", hdt="800us", hlt="1000us", max_duration="100ms"), "50dB"))
    for name, data, kw, thr in sets:
        ref = detect(data, thr, **kw)
        rows = {}
        for w in windows:
            cat = detect(data, thr, spectrum_window=f"{w} samples", **kw)
            assert cat.step.tolist() == ref.step.tolist()
            long = (ref.duration * ref.attrs["settings"]["channels"][
                next(iter(ref.attrs["settings"]["channels"]))]["sampling_rate"] >= w).to_numpy()
            r = {}
            for c in ("frequency_peak", "frequency_centroid"):
                e = np.abs(cat[c].to_numpy(float) - ref[c].to_numpy(float)) / \
                    ref[c].to_numpy(float)
                e = e[long & np.isfinite(e)]
                r[c] = {"median": float(np.median(e)) if e.size else 0.0,
                        "p90": float(np.percentile(e, 90)) if e.size else 0.0,
                        "max": float(e.max()) if e.size else 0.0, "hits": int(e.size)}
            rows[w] = r
        out[name] = {"hits": len(ref), "windows": rows}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=float, default=1e7)
    ap.add_argument("--bursts", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default="/tmp/speed_error_detect.json")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--smoke", action="store_true",
                    help="2e5 samples, 40 bursts, one repeat, plots and JSON into a temporary "
                         "folder: does the script still run?")
    ap.add_argument("--spectrum-window", action="store_true",
                    help="only the error of spectra on a bounded window vs the exact FFT")
    a = ap.parse_args(argv)
    tmp = None
    if a.smoke:
        import tempfile

        a.n, a.bursts, a.repeat = 2e5, 40, 1
        tmp = tempfile.TemporaryDirectory()
        a.json = str(Path(tmp.name) / "speed_error_detect.json")
    info = machine()
    if a.spectrum_window:
        res = window_error()
        print(json.dumps(info))
        print(f"{'signal':44s} {'window':>7s} {'feature':>19s} {'hits':>5s} {'median':>9s} "
              f"{'p90':>9s} {'max':>9s}")
        for name, d in res.items():
            for w, r in d.get("windows", {}).items():
                for c, e in r.items():
                    print(f"{name:44s} {w:7d} {c:>19s} {e['hits']:5d} {e['median']:9.2e} "
                          f"{e['p90']:9.2e} {e['max']:9.2e}")
        Path(a.json).write_text(json.dumps({"machine": info, "window_error": res}, indent=1,
                                           default=str))
        return
    res = run_bench(int(a.n), a.bursts, a.repeat)
    res["machine"] = info
    res["load_after"] = os.getloadavg()
    res["command"] = "benchmarks/speed_error_detect.py " + " ".join(argv or sys.argv[1:])
    if not a.no_plot:
        res["plots"] = plot(res, Path(tmp.name) if tmp else ROOT / "docs" / "images" / "accuracy")
    Path(a.json).write_text(json.dumps(res, indent=1))
    print(json.dumps(info))
    print(f"{res['n']:.0e} samples, {res['reference_hits']} reference hits, int16 calib "
          f"{res['calib_int16']:.3g} V/count")
    print(table(res))
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
