"""Benchmark: b-value series over a long AE hit catalogue (window of 100 hits, step 1).

Times :func:`aekit.stats.bvalue` for every estimator over ``--n`` synthetic hits (whole-dB
amplitudes, GR with b = 1 on the A_dB/20 scale) and, in the same run, the per-window loop of
SeismoStats' ``ClassicBValueEstimator`` (``calculate`` + ``.std``, as in its
``plot_b_series_constant_nm``) on the first ``--sub`` windows, extrapolated to all windows. The
first windows of both are compared (they must agree to 1e-10).

Run by hand::

    .venv/bin/python benchmarks/bench_bvalue.py            # 1e6 hits, window 100, step 1
    .venv/bin/python benchmarks/bench_bvalue.py --n 100000 --repeat 3
    .venv/bin/python benchmarks/bench_bvalue.py --smoke    # tiny: does it still run?
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
import warnings

import numpy as np
import pandas as pd

from _machine import cpu_model as _cpu  # noqa: E402  (benchmarks/, beside this script)



def _catalogue(n: int, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    a_db = 45.0 + rng.geometric(1 - 10 ** (-0.05), n) - 1
    return pd.DataFrame({"time": np.cumsum(rng.exponential(1e-3, n)), "amplitude_db": a_db})


def _median_time(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="number of hits")
    ap.add_argument("--window", type=int, default=100)
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sub", type=int, default=2000, help="windows timed for SeismoStats")
    ap.add_argument("--smoke", action="store_true",
                    help="3,000 hits, one repeat, 20 SeismoStats windows: does the script run?")
    args = ap.parse_args(argv)
    if args.smoke:
        args.n, args.repeat, args.sub = 3000, 1, 20

    from aekit.stats import bvalue

    cat = _catalogue(args.n)
    opts = {"censored": {"saturation_db": 100.0}}
    # compile / load the numba cache outside the timings
    t0 = time.perf_counter()
    for meth in ("mle", "bpositive", "lsq", "ib", "censored"):
        bvalue(cat.iloc[:1000], meth, window=args.window, stride=args.step, **opts.get(meth, {}))
    bvalue(cat.iloc[:1000], window=args.window, mc="maxc", mc_per_window=True)
    warm = time.perf_counter() - t0

    rows = []
    results = {}
    for meth in ("mle", "bpositive", "lsq", "ib", "censored"):
        t, res = _median_time(lambda m=meth: bvalue(cat, m, window=args.window, stride=args.step,
                                                    **opts.get(m, {})), args.repeat)
        results[meth] = res
        rows.append((f"aekit bvalue method={meth}", t, len(res)))

    t, res = _median_time(lambda: bvalue(cat, "mle", window=args.window, stride=args.step,
                                         mc="maxc", mc_per_window=True), args.repeat)
    rows.append(("aekit bvalue method=mle, mc='maxc' per window", t, len(res)))

    baseline = None
    try:
        from seismostats.analysis import ClassicBValueEstimator
    except ImportError:
        ClassicBValueEstimator = None
    if ClassicBValueEstimator is not None:
        m = cat.amplitude_db.to_numpy() / 20
        mc = 2.25
        est = ClassicBValueEstimator()
        nsub = min(args.sub, len(results["mle"]))
        b_ss = np.empty(nsub)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            for i in range(nsub):
                s = i * args.step
                est.calculate(m[s:s + args.window], mc=mc, delta_m=0.05)
                b_ss[i] = est.b_value
                _ = est.std
            per = (time.perf_counter() - t0) / nsub
        ours = results["mle"].b.to_numpy()[:nsub]
        ok = np.allclose(ours, b_ss, rtol=1e-10, atol=0)
        baseline = (per, per * len(results["mle"]), ok)

    print(f"# bench_bvalue: {args.n} hits, window {args.window}, step {args.step}, "
          f"median of {args.repeat}")
    print(f"# machine: {_cpu()}, {platform.python_version()}, numpy {np.__version__}; "
          f"date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"# warm-up (numba cache load/compile) {warm:.2f} s")
    print("| what | windows | time [s] | per window [us] |")
    print("|---|---:|---:|---:|")
    for name, t, nw in rows:
        print(f"| {name} | {nw} | {t:.3f} | {t / nw * 1e6:.3f} |")
    if baseline is not None:
        per, total, ok = baseline
        nw = len(results["mle"])
        print(f"| SeismoStats ClassicBValueEstimator loop ({args.sub} windows timed, "
              f"extrapolated) | {nw} | {total:.1f} | {per * 1e6:.1f} |")
        mle_t = rows[0][1]
        print(f"# ratio SeismoStats loop / aekit mle: {total / mle_t:.0f}x; "
              f"first {args.sub} windows agree to 1e-10: {ok}")
        if not ok:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
