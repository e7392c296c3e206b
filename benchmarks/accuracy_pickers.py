"""Arrival-time pickers on synthetic onsets: bias and spread (samples) against SNR.

Signal: white Gaussian noise (sigma = 1) plus a burst ``A sin(2 pi (t - t0) / P) exp(-(t - t0) /
tau)`` for ``t >= t0`` (period P = 20 samples, tau = 300 samples), amplitude SNR ``A / sigma``
from 0 to 40 dB, the onset ``t0`` uniform in [400, 401) samples of a 1,000-sample window
(sub-sample position random), 400 trials per SNR, seeded. Pickers: AIC (ObsPy ``aic_simple``
+ parabolic refinement, :func:`aekit.locate.pick_aic`), the same AIC minimum without refinement
(``k + 1``, the first sample after the minimum), Hinkley (alpha 5) and the interpolated threshold
crossing at 5 sigma of the noise. Bias = median(pick - t0); spread = robust standard deviation
(IQR / 1.349) and the 95th percentile of |pick - t0|.

Run by hand (well under a minute):

    PYTHONPATH=$PWD .venv/bin/python benchmarks/accuracy_pickers.py --out docs/images/accuracy
    PYTHONPATH=$PWD .venv/bin/python benchmarks/accuracy_pickers.py --smoke   # tiny, temp folder

Writes ``pickers.csv`` and ``pickers.png`` there and prints a Markdown table.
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


def burst(rng, n, t0, snr, period=20.0, tau=300.0):
    t = np.arange(n, dtype=float)
    d = np.clip(t - t0, 0, None)
    s = np.where(t >= t0, np.sin(2 * np.pi * d / period) * np.exp(-d / tau), 0.0)
    return snr * s + rng.normal(0.0, 1.0, n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--out", default="docs/images/accuracy")
    ap.add_argument("--smoke", action="store_true",
                    help="every SNR and picker at 20 trials, into a temporary folder: does the "
                         "script still run? (tests/test_benchmarks_smoke.py)")
    args = ap.parse_args()
    if args.smoke:
        args.trials = 20
        with tempfile.TemporaryDirectory() as tmp:
            table(args.trials, Path(tmp))
            print("wrote", ", ".join(sorted(p.name for p in Path(tmp).iterdir())))
    else:
        table(args.trials, Path(args.out))


def table(trials: int, out: Path) -> None:
    """Run ``trials`` onsets per SNR through every picker; write the CSV and PNG into ``out``."""

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aekit.locate import aic, pick_aic, pick_hinkley, pick_threshold
    from aekit.utils import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20261216)
    pickers = {
        "AIC + parabola": pick_aic,
        "AIC, integer (k+1)": lambda x: float(np.argmin(aic(x)) + 1),
        "Hinkley (alpha 5)": pick_hinkley,
        "threshold 5 sigma": lambda x: pick_threshold(x, 5.0),
    }
    rows = []
    for snr_db in (0, 6, 10, 20, 30, 40):
        snr = 10 ** (snr_db / 20)
        err = {k: [] for k in pickers}
        for _ in range(trials):
            t0 = 400.0 + rng.random()
            x = burst(rng, 1000, t0, snr)
            for k, f in pickers.items():
                err[k].append(f(x) - t0)
        for k, e in err.items():
            e = np.array(e, float)
            e = e[np.isfinite(e)]
            if e.size == 0:
                rows.append({"picker": k, "snr_db": snr_db, "bias": np.nan, "mean": np.nan,
                             "spread": np.nan, "p95_abs": np.nan, "n": 0})
                continue
            q1, q3 = np.percentile(e, [25, 75])
            rows.append({"picker": k, "snr_db": snr_db, "bias": float(np.median(e)),
                         "mean": float(e.mean()), "spread": float((q3 - q1) / 1.349),
                         "p95_abs": float(np.percentile(np.abs(e), 95)), "n": int(e.size)})
    df = pd.DataFrame(rows)
    with atomic_write(out / "pickers.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.4g")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for k, g in df.groupby("picker", sort=False):
        axes[0].plot(g.snr_db, g.bias, "o-", label=k)
        axes[1].semilogy(g.snr_db, g.spread.clip(lower=1e-3), "o-", label=k)
    axes[0].axhline(0, color="0.5", lw=0.8)
    axes[0].set(xlabel="SNR (dB, amplitude)", ylabel="bias: median(pick - onset) (samples)")
    axes[1].set(xlabel="SNR (dB, amplitude)", ylabel="spread: IQR / 1.349 (samples)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"pickers on synthetic onsets, {trials} trials per SNR", fontsize=10)
    with atomic_write(out / "pickers.png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    print(json.dumps(machine()))
    print("| picker | SNR (dB) | bias (samples) | spread (samples) | p95 abs error (samples) |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        if r["n"] == 0:
            print(f"| {r['picker']} | {r['snr_db']} | no pick | | |")
            continue
        picked = "" if r["n"] == trials else f" ({r['n']}/{trials} picked)"
        print(f"| {r['picker']} | {r['snr_db']} | {r['bias']:+.2f}{picked} | {r['spread']:.2f} | "
              f"{r['p95_abs']:.2f} |")


if __name__ == "__main__":
    main()
