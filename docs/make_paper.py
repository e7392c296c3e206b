"""The paper's Table 2 and AE claims beside this engine's run: regenerates docs/paper.md's table.

Runs ``dem.longmaxi_shale(calibrated=True, sensors=True, mtm=True)`` (or reads an existing run
folder with ``--folder`` and no ``--run``) and prints a markdown table: UCS, E, peak strain,
cracks, MTM events, MTM energy and b pre-peak / at the peak, sensor d hits, energy and b, the
PVBM/MTM energy ratio. Stages as in issue 17: pre-peak = pre-peak samples with 0.70-0.95 x the
peak stress; at peak = 0.97-1.03 x the peak strain; b by least squares on 0.05 magnitude bins.

Usage::

    .venv/bin/python docs/make_paper.py --particles 2000 --run --folder /tmp/paper2000
    .venv/bin/python docs/make_paper.py --folder /tmp/paper2000     # table only
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the paper's numbers (seed paper: Table 2 simulated column and the results section)
PAPER = {"ucs_MPa": 173.12, "young_GPa": 27.59, "peak_strain_pct": 0.65, "cracks_at_peak": 278,
         "mtm_events": 734, "mtm_energy_pre_J": 0.0687, "mtm_energy_peak_J": 2.5105,
         "mtm_b_pre": 1.06, "mtm_b_peak": 0.83, "d_hits_pre": 24, "d_hits_peak": 89,
         "d_energy_pre_J": 0.0034, "d_energy_peak_J": 1.0625, "d_b_pre": 2.50, "d_b_peak": 0.37}


def _stages(cat: pd.DataFrame, hist: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    s, e = hist["stress"].to_numpy(), hist["strain"].to_numpy()
    k = int(np.argmax(s))
    peak, e_pk = s[k], e[k]
    ev_e = cat["strain"].to_numpy()
    ev_s = np.interp(ev_e, e[: k + 1], s[: k + 1])
    pre = cat[(ev_e <= e_pk) & (ev_s >= 0.70 * peak) & (ev_s <= 0.95 * peak)]
    at = cat[(ev_e >= 0.97 * e_pk) & (ev_e <= 1.03 * e_pk)]
    return pre, at


def _b(cat: pd.DataFrame) -> float:
    from aekit import bvalue
    if len(cat) < 5:
        return float("nan")
    cat = cat.copy()
    cat["magnitude"] = np.round(cat["magnitude"].to_numpy() / 0.05) * 0.05   # 0.05 bins
    try:
        return float(bvalue(cat, method="lsq", delta_m=0.05)["b"].iloc[0])
    except Exception:  # noqa: BLE001 - a stage too small for a fit reads as "n/a"
        return float("nan")


def measure(folder: Path, sensor: str = "d") -> dict:
    """Our numbers from a run folder written by :func:`dem.run_to_folder`."""
    from aekit.catalogue import read_catalogue

    summ = json.loads((folder / "summary.json").read_text())
    hist = pd.read_csv(folder / "history.csv")
    k = int(np.argmax(hist["stress"].to_numpy()))
    mtm = read_catalogue(folder / "mtm_events.parquet")
    pv = read_catalogue(folder / "pvbm_hits.parquet")
    d = pv[pv["channel"] == sensor]
    mpre, mat = _stages(mtm, hist)
    dpre, dat = _stages(d, hist)
    return {"ucs_MPa": summ["peak_stress_Pa"] / 1e6, "young_GPa": summ["young_modulus_Pa"] / 1e9,
            "peak_strain_pct": float(hist["strain"].iloc[k]) * 100,
            "cracks_at_peak": int(hist["cracks"].iloc[k]), "mtm_events": int(len(mtm)),
            "mtm_energy_pre_J": float(mpre["energy"].sum()),
            "mtm_energy_peak_J": float(mat["energy"].sum()),
            "mtm_events_pre": int(len(mpre)), "mtm_events_peak": int(len(mat)),
            "mtm_b_pre": _b(mpre), "mtm_b_peak": _b(mat),
            "d_hits_pre": int(len(dpre)), "d_hits_peak": int(len(dat)),
            "d_energy_pre_J": float(dpre["energy"].sum()),
            "d_energy_peak_J": float(dat["energy"].sum()),
            "d_b_pre": _b(dpre), "d_b_peak": _b(dat),
            "n_particles": int(summ["n_particles"]), "steps": int(summ["steps"]),
            "wall_s": float(summ["wall_seconds"]),
            "pvbm_over_mtm_energy": float(d["energy"].sum() / mtm["energy"].sum())}


def table(ours: dict) -> str:
    rows = ["| quantity | paper (PFC2D) | ours | difference |", "|---|---:|---:|---:|"]
    for key, ref in PAPER.items():
        v = ours[key]
        diff = (f"{(v / ref - 1) * 100:+.1f} %" if np.isfinite(v) and ref else "n/a")
        rows.append(f"| {key} | {ref:g} | {v:.4g} | {diff} |")
    rows.append(f"| pvbm_over_mtm_energy (sensor d / all MTM) | ~0.05 | "
                f"{ours['pvbm_over_mtm_energy']:.3g} | |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--run", action="store_true", help="run the scene into --folder first")
    ap.add_argument("--folder", required=True)
    ap.add_argument("--threads", type=int, default=None)
    a = ap.parse_args(argv)
    folder = Path(a.folder)
    if a.run:
        import dem
        sc = dem.longmaxi_shale(n_particles=a.particles, seed=a.seed, sensors=True, mtm=True,
                                calibrated=True)
        dem.run_to_folder(sc, folder, progress=True, threads=a.threads, force=True)
    ours = measure(folder)
    print(json.dumps(ours, indent=1))
    print(table(ours))
    return 0


if __name__ == "__main__":
    sys.exit(main())
