"""Bias and RMSE of every b-value estimator against sample size and binning, next to its cost
(issue 8; run by hand).

    .venv/bin/python benchmarks/speed_error_bvalue.py                  # ~30 s on 2 cores
    .venv/bin/python benchmarks/speed_error_bvalue.py --events 2e5 --no-plot   # quick
    .venv/bin/python benchmarks/speed_error_bvalue.py --smoke    # tiny: does it still run?

Synthetic Gutenberg-Richter samples with b = 1 above mc = 2.0: continuous magnitudes
``mc + Exp(b ln 10)`` (binning "continuous"), or continuous magnitudes from ``mc - dm/2`` rounded
to the grid of ``dm`` = 0.05 (whole dB on the A_dB/20 scale) or 0.1. For each N in
20 ... 10,000, ``R = min(--max-reps, --events / N)`` independent samples are laid end to end and
evaluated in one :func:`aekit.stats.bvalue` call with ``window=N, stride=N`` (the production
windowed path), so every estimator sees the same samples. Reported: bias = mean(b) - 1,
RMSE = sqrt(mean((b - 1)^2)) and its Monte-Carlo standard error, the fraction of NaN windows,
the cost per window in that call and the cost of one ``bvalue(sample)`` call on N events
(median of ``--calls``).

Estimators: mle (Tinti-Mulargia / Aki for continuous), aki, utsu, lsq (cumulative FMD; for
continuous magnitudes ``fmd_bin=0.1``), bpositive (default dmc), ib (alpha1 = alpha2 = 1) and
censored (saturation at mc + 2.0; applied to the same samples clipped there, 1 % of events).

Independent answers printed next to the Monte Carlo: for continuous magnitudes the MLE's exact
mean N/(N-1) b and variance b^2 N^2/((N-1)^2 (N-2)) (the MLE is b N / Gamma(N, 1)); for binned
magnitudes Aki's asymptotic value log10(e) (1 - q) / (dm q), q = exp(-b ln10 dm). The first
windows of mle/aki/utsu/bpositive are re-computed with ``tests/naive_bvalue.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from _machine import machine  # noqa: E402  (benchmarks/, beside this script)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

B_TRUE = 1.0
MC = 2.0
SAT = MC + 2.0
NS = (20, 50, 100, 200, 500, 1000, 2000, 5000, 10000)
BINNINGS = (0.0, 0.05, 0.1)
METHODS = ("mle", "aki", "utsu", "lsq", "bpositive", "ib", "censored")



def gr_sample(n: int, dm: float, rng: np.random.Generator, b: float = B_TRUE) -> np.ndarray:
    beta = b * math.log(10)
    if dm == 0:
        return MC + rng.exponential(1 / beta, n)
    x = MC - dm / 2 + rng.exponential(1 / beta, n)
    return np.round(x / dm) * dm


def kwargs_for(method: str, dm: float) -> dict:
    kw: dict = {"delta_m": dm, "mc": MC}
    if method == "lsq" and dm == 0:
        kw["fmd_bin"] = 0.1
    if method == "censored":
        kw["saturation"] = SAT
    if method == "ib":
        kw["mc"] = MC
    return kw


def theory(n: int, dm: float) -> dict:
    if dm == 0:
        mean = n / (n - 1) * B_TRUE
        var = B_TRUE ** 2 * n ** 2 / ((n - 1) ** 2 * (n - 2))
        return {"mle_bias": mean - B_TRUE, "mle_rmse": math.sqrt(var + (mean - B_TRUE) ** 2)}
    q = math.exp(-B_TRUE * math.log(10) * dm)
    return {"aki_asymptotic_bias": math.log10(math.e) * (1 - q) / (dm * q) - B_TRUE}


def check_against_naive(m: np.ndarray, n: int, dm: float, got: dict) -> float:
    """Largest relative difference to tests/naive_bvalue.py on the first 3 windows."""
    import naive_bvalue as nv

    worst = 0.0
    for w in range(3):
        s = m[w * n:(w + 1) * n]
        want = {"mle": nv.tm(s, MC, dm), "aki": nv.aki(s, MC, dm), "utsu": nv.utsu(s, MC, dm),
                "bpositive": nv.bpositive(s, MC, dm)[0]}
        for k, v in want.items():
            worst = max(worst, abs(got[k][w] - v) / abs(v))
    return worst


def run_bench(events: int, max_reps: int, calls: int, seed: int) -> dict:
    from aekit.stats import bvalue

    bvalue(gr_sample(200, 0.05, np.random.default_rng(0)), window=20, stride=20, delta_m=0.05,
           mc=MC)                                   # warm-up (numba cache)
    for meth in METHODS:
        for dm in BINNINGS:
            bvalue(gr_sample(200, dm, np.random.default_rng(0)), meth, window=50, stride=50,
                   **kwargs_for(meth, dm))
    rows = []
    worst_naive = 0.0
    for dm in BINNINGS:
        for n in NS:
            reps = int(max(min(max_reps, events // n), 20))
            rng = np.random.default_rng([seed, n, int(dm * 1000)])
            m = gr_sample(n * reps, dm, rng)
            m_clip = np.minimum(m, SAT)
            got = {}
            for meth in METHODS:
                data = m_clip if meth == "censored" else m
                kw = kwargs_for(meth, dm)
                t0 = time.perf_counter()
                r = bvalue(data, meth, window=n, stride=n, uncertainty="none", **kw)
                t_win = (time.perf_counter() - t0) / reps
                b = r.b.to_numpy()
                got[meth] = b
                ok = np.isfinite(b)
                err = b[ok] - B_TRUE
                rmse = float(np.sqrt(np.mean(err ** 2))) if ok.any() else math.nan
                # Monte-Carlo standard error of the RMSE (delta method)
                se_rmse = float(np.std(err ** 2) / (2 * rmse * math.sqrt(ok.sum()))) \
                    if ok.sum() > 1 else math.nan
                one = data[:n]
                ts = []
                for _ in range(calls):
                    t0 = time.perf_counter()
                    bvalue(one, meth, **kw)
                    ts.append(time.perf_counter() - t0)
                rows.append({"binning": dm, "n": n, "reps": reps, "method": meth,
                             "bias": float(np.mean(err)) if ok.any() else math.nan,
                             "bias_se": float(np.std(err) / math.sqrt(ok.sum()))
                             if ok.sum() > 1 else math.nan,
                             "rmse": rmse, "rmse_se": se_rmse,
                             "nan_fraction": float(1 - ok.mean()),
                             "us_per_window": t_win * 1e6,
                             "us_per_call": float(np.median(ts)) * 1e6, **theory(n, dm)})
            worst_naive = max(worst_naive, check_against_naive(m, n, dm, got))
            print(f"dm={dm} N={n} reps={reps} done", file=sys.stderr, flush=True)
    return {"rows": rows, "worst_rel_diff_vs_naive": worst_naive}


def tables(res: dict) -> str:
    out = []
    rows = res["rows"]
    for dm in BINNINGS:
        name = "continuous" if dm == 0 else f"dm = {dm}"
        out.append(f"\n**{name}** (b = 1; bias ± its Monte-Carlo standard error / RMSE, "
                   "in b units)\n")
        hdr = "| N | reps | " + " | ".join(f"{m} bias / RMSE" for m in METHODS) + " |"
        out.append(hdr)
        out.append("|---:|---:|" + "---|" * len(METHODS))
        for n in NS:
            sel = {r["method"]: r for r in rows if r["binning"] == dm and r["n"] == n}
            cells = []
            for m in METHODS:
                r = sel[m]
                nan = f" ({100 * r['nan_fraction']:.0f}% NaN)" if r["nan_fraction"] > 0 else ""
                cells.append(f"{r['bias']:+.3f}±{r['bias_se']:.3f} / {r['rmse']:.3f}{nan}")
            th = sel["mle"]
            extra = ""
            if dm == 0:
                extra = f" (theory mle: {th['mle_bias']:+.3f} / {th['mle_rmse']:.3f})"
            out.append(f"| {n}{extra} | {sel['mle']['reps']} | " + " | ".join(cells) + " |")
        if dm > 0:
            q = rows[[r["binning"] for r in rows].index(dm)]
            out.append(f"\nAki's asymptotic bias for dm = {dm}: {q['aki_asymptotic_bias']:+.4f}.")
    out.append("\n**Cost** (µs; per window in the windowed call / one `bvalue(sample)` call), "
               "dm = 0.05\n")
    out.append("| N | " + " | ".join(METHODS) + " |")
    out.append("|---:|" + "---:|" * len(METHODS))
    for n in NS:
        sel = {r["method"]: r for r in rows if r["binning"] == 0.05 and r["n"] == n}
        out.append(f"| {n} | " + " | ".join(f"{sel[m]['us_per_window']:.1f} / "
                                             f"{sel[m]['us_per_call']:.0f}" for m in METHODS)
                   + " |")
    return "\n".join(out)


def plot(res: dict, outdir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    rows = res["rows"]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), dpi=90, sharex=True)
    for j, dm in enumerate(BINNINGS):
        for meth in METHODS:
            sel = [r for r in rows if r["binning"] == dm and r["method"] == meth]
            ns = [r["n"] for r in sel]
            axes[0, j].plot(ns, [r["bias"] for r in sel], "o-", ms=3, label=meth)
            axes[1, j].plot(ns, [r["rmse"] for r in sel], "o-", ms=3, label=meth)
        if dm == 0:
            ns = np.array(NS, float)
            axes[0, j].plot(ns, 1 / (ns - 1), "k--", lw=1, label="mle theory")
            axes[1, j].plot(ns, [theory(int(n), 0)["mle_rmse"] for n in ns], "k--", lw=1,
                            label="mle theory")
        axes[0, j].axhline(0, color="grey", lw=0.5)
        axes[0, j].set_title("continuous" if dm == 0 else f"binned, dm = {dm}")
        axes[1, j].set_yscale("log")
        axes[1, j].set_xlabel("N (events per sample)")
        axes[0, j].set_ylim(-0.4, 0.4)
    for ax in axes.flat:
        ax.set_xscale("log")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("bias of b (true b = 1)")
    axes[1, 0].set_ylabel("RMSE of b")
    axes[1, 2].legend(fontsize=7, ncol=2)
    fig.suptitle("b-value estimators: bias and RMSE vs sample size (benchmarks/"
                 "speed_error_bvalue.py)", fontsize=10)
    fig.tight_layout()
    p1 = outdir / "bvalue_bias_rmse.png"
    fig.savefig(p1)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    for meth in METHODS:
        sel = [r for r in rows if r["binning"] == 0.05 and r["method"] == meth]
        ax.loglog([r["n"] for r in sel], [r["us_per_call"] for r in sel], "o-", ms=3,
                  label=f"{meth}: one call")
    sel = [r for r in rows if r["binning"] == 0.05 and r["method"] == "mle"]
    ax.loglog([r["n"] for r in sel], [r["us_per_window"] for r in sel], "k--",
              label="mle: per window of a windowed call")
    ax.set_xlabel("N (events)")
    ax.set_ylabel("cost [µs]")
    ax.set_title("b-value cost per estimate (dm = 0.05)", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p2 = outdir / "bvalue_cost.png"
    fig.savefig(p2)
    plt.close(fig)
    return [_rel(p1), _rel(p2)]


def _rel(p: Path) -> str:
    try:
        return str(p.relative_to(ROOT))
    except ValueError:  # --smoke writes to a temporary folder
        return str(p)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=float, default=1e6, help="events per (N, binning)")
    ap.add_argument("--max-reps", type=int, default=2000)
    ap.add_argument("--calls", type=int, default=15)
    ap.add_argument("--seed", type=int, default=8)
    ap.add_argument("--json", default="/tmp/speed_error_bvalue.json")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--smoke", action="store_true",
                    help="N = 20 and 50 only, 20 samples each, plots and JSON into a temporary "
                         "folder: does the script still run?")
    a = ap.parse_args(argv)
    global NS
    tmp = None
    if a.smoke:
        import tempfile

        NS = (20, 50)
        a.events, a.max_reps, a.calls = 1000, 20, 1
        tmp = tempfile.TemporaryDirectory()
        a.json = str(Path(tmp.name) / "speed_error_bvalue.json")
    info = machine()
    res = run_bench(int(a.events), a.max_reps, a.calls, a.seed)
    res["machine"] = info
    res["load_after"] = os.getloadavg()
    res["command"] = "benchmarks/speed_error_bvalue.py " + " ".join(argv or sys.argv[1:])
    if not a.no_plot:
        res["plots"] = plot(res, Path(tmp.name) if tmp else ROOT / "docs" / "images" / "accuracy")
    Path(a.json).write_text(json.dumps(res, indent=1))
    print(json.dumps(info))
    print(f"largest relative difference to tests/naive_bvalue.py: "
          f"{res['worst_rel_diff_vs_naive']:.1e}")
    print(tables(res))
    if tmp is not None:
        tmp.cleanup()
    if not res["worst_rel_diff_vs_naive"] < 1e-9:
        raise SystemExit("the estimators disagree with tests/naive_bvalue.py")


if __name__ == "__main__":
    main()
