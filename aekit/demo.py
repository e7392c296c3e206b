"""``aekit demo``: the main job on built-in defaults, end to end, into one report folder.

1. **Lab.** Load the built-in real recordings (Vallen AMSY-6 steel plate; MISTRAS AEwin DTA),
   detect hits in their waveforms with aekit's detector and the hardware's own settings, and put
   the result next to the hardware's hits and features (a table of differences).
2. **DEM.** Run a small uniaxial compression test with the source paper's preset (Longmaxi
   shale, Table 1), with the nine PVBM sensors and the MTM catalogue.
3. **Compare** the PVBM catalogue (sensor d by default), the MTM catalogue and the lab catalogue
   side by side (:func:`aekit.compare`).
4. Write everything into one folder and return a short summary.

The lab files are pencil-lead breaks on a steel plate and a handful of hits on an AEwin system,
not a rock compression test: they show that lab hits and DEM hits go through the same code, but
their strain axis is unknown, so the comparison uses time normalised to the end of each record.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import ParameterError
from aekit.utils import atomic_write

__all__ = ["run_demo", "lab_part", "DemoResult", "DEFAULT_PARTICLES"]

#: Specimen size of the default demo: the paper's 50 x 100 mm specimen with coarser discs, small
#: enough for about two minutes of DEM on two cores.
DEFAULT_PARTICLES = 2000

#: Packing seed of the demo specimen (that of ``aekit simulate``).
DEM_SEED = 1

_FEATURES = [  # (column, label, scale to display unit, display unit)
    ("amplitude", "amplitude", 1e3, "mV"),
    ("amplitude_db", "amplitude", 1.0, "dB(AE)"),
    ("rise_time", "rise time", 1e6, "us"),
    ("duration", "duration", 1e6, "us"),
    ("counts", "counts", 1.0, "-"),
    ("energy", "energy", 1.0, "eu"),
    ("signal_strength", "signal strength", 1e9, "nVs"),
]


@dataclass
class DemoResult:
    """What :func:`run_demo` made: the report folder, key numbers and the catalogues."""

    folder: Path
    summary: dict[str, Any] = field(default_factory=dict)
    catalogues: dict[str, Any] = field(default_factory=dict)

    def lines(self) -> list[str]:
        """The report path and the five-line summary printed by ``aekit demo``."""
        s = self.summary
        out = [f"report: {self.folder}"]
        lab = s.get("lab", {})
        out.append(
            f"lab: Vallen {lab.get('vallen_hits', 0)} hits re-detected, worst differences "
            f"amplitude {lab.get('vallen_max_amplitude_diff_pct', float('nan')):.2f} %, "
            f"energy {lab.get('vallen_max_energy_diff_pct', float('nan')):.3f} %; "
            f"DTA {lab.get('dta_hits', 0)} hits, AMP reproduced for "
            f"{lab.get('dta_amp_match', 0)}/{lab.get('dta_hits', 0)}")
        dem = s.get("dem")
        if dem:
            out.append(
                f"dem: {dem['n_particles']} discs, {dem['steps']} steps in {dem['wall_s']:.0f} s, "
                f"UCS {dem['ucs_MPa']:.1f} MPa, E {dem['young_GPa']:.1f} GPa, "
                f"{dem['cracks']} cracks ({dem['stop_reason']})")
            out.append(f"ae: PVBM sensor {dem['sensor']} {dem['pvbm_hits']} hits "
                       f"(all sensors {dem['pvbm_hits_all']}), MTM {dem['mtm_events']} events")
        else:
            out.append("dem: skipped")
            out.append("ae: -")
        cmp_ = s.get("compare", {})
        out.append("b-value: " + (cmp_.get("bvalues") or "-"))
        out.append("compare: " + (cmp_.get("headline") or "-"))
        return out


# -- 1. lab ----------------------------------------------------------------------------------
def _diff_table(hw: pd.DataFrame, det: pd.DataFrame, key: str, features) -> pd.DataFrame:
    """One row per hit and feature: hardware value, aekit value, difference (display units)."""
    rows = []
    for k, h in hw.iterrows():
        d = det.loc[k]
        for col, label, scale, unit in features:
            if col not in hw.columns or col not in det.columns:
                continue
            a, b = h[col], d[col]
            if pd.isna(a) or pd.isna(b):
                continue
            a, b = float(a) * scale, float(b) * scale
            rows.append({key: k, "channel": str(h["channel"]), "feature": label, "unit": unit,
                         "hardware": a, "aekit": b, "difference": b - a,
                         "difference_pct": 100.0 * (b - a) / a if a else np.nan})
    return pd.DataFrame(rows)


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_write(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g")


def _save_figure(fig, path: Path, dpi: int = 110) -> None:
    """Save a matplotlib Figure atomically (PNG, Agg canvas)."""
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)


def lab_part(folder: Path) -> tuple[Any, dict[str, Any]]:
    """Re-detect the built-in lab recordings; write tables and a figure into ``folder``.

    Returns the detected Vallen catalogue (the lab catalogue of the comparison) and a summary.
    """
    from aekit import datasets
    from aekit.hits import detect
    from aekit.io import read_dta, read_vallen

    folder.mkdir(parents=True, exist_ok=True)
    # Vallen: threshold, DDT (the HDT) and rearm time from the acquisition setup; no PDT.
    vdir = datasets.fetch("vallen-steel-plate")
    rec = read_vallen(vdir / "sample.pridb", tradb=vdir / "sample.tradb")
    parts = []
    for tr in rec.waveforms:
        ch = rec.settings["channels"][tr.stats.channel]
        parts.append(detect(tr, float(tr.stats.threshold), hdt=ch["ddt"], hlt="2us", pdt=None))
    detected = pd.concat(parts, ignore_index=True)
    first = detected.sort_values("time").groupby("channel", sort=False).head(1)
    first = first.set_index("channel")
    hw = rec.hits.copy()
    hw["key"] = hw["channel"].astype(str)
    hw = hw.set_index("key")
    first["channel"] = first.index
    vtab = _diff_table(hw, first, "hit", _FEATURES)
    _write_csv(vtab, folder / "vallen_hardware_vs_aekit.csv")
    rec.hits.write(folder / "vallen_hardware_hits.parquet")
    from aekit.catalogue import make_catalogue

    per_channel = {tr.stats.channel: part.settings for tr, part in zip(rec.waveforms, parts)}
    lab_cat = make_catalogue(detected, source="detected", units=parts[0].units,
                             settings={"channels": per_channel},
                             files=[str(vdir / "sample.tradb")])
    lab_cat.write(folder / "vallen_aekit_hits.parquet")
    from aekit.plot.traces import plot_hit_waveforms

    _save_figure(plot_hit_waveforms(
        list(rec.waveforms), first,
        "Vallen steel plate (pencil-lead breaks): every channel, its threshold and the first hit "
        "aekit detects"),
        folder / "vallen_waveform.png")

    # MISTRAS DTA: AEwin's PDT/HDT/HLT and threshold from the file's hardware setup.
    ddir = datasets.fetch("mistras-dta")
    dta = read_dta(ddir / "210527-CH1-15.DTA")
    drows = []
    for tr in dta.waveforms:
        s = dta.settings["channels"][tr.stats.channel]
        cat = detect(tr, f"{s['threshold_db']:g}dB", pdt=s["pdt"], hdt=s["hdt"], hlt=s["hlt"])
        h = dta.hits.iloc[tr.stats.hit_index]
        c = cat.iloc[0]
        drows.append({
            "hit": int(tr.stats.hit_index), "channel": tr.stats.channel,
            "AMP_hardware_dB": float(h.amplitude_db), "amplitude_aekit_dB": float(c.amplitude_db),
            "AMP_reproduced": int(np.floor(float(c.amplitude_db))) == int(h.amplitude_db),
            "rise_hardware_us": float(h.rise_time) * 1e6, "rise_aekit_us": float(c.rise_time) * 1e6,
            "duration_hardware_us": float(h.duration) * 1e6,
            "duration_aekit_us": float(c.duration) * 1e6,
            "counts_hardware": int(h.counts), "counts_aekit": int(c.counts)})
    dtab = pd.DataFrame(drows)
    _write_csv(dtab, folder / "mistras_hardware_vs_aekit.csv")

    def worst(feature: str) -> float:
        sel = vtab[vtab.feature == feature]
        return float(np.nanmax(np.abs(sel.difference_pct))) if len(sel) else float("nan")

    summary = {
        "vallen_hits": int(len(first)), "vallen_max_amplitude_diff_pct": worst("amplitude"),
        "vallen_max_energy_diff_pct": worst("energy"),
        "vallen_max_counts_diff_pct": worst("counts"),
        "dta_hits": int(len(dtab)), "dta_amp_match": int(dtab.AMP_reproduced.sum()),
    }
    return lab_cat, summary


# -- 2. DEM ----------------------------------------------------------------------------------
def dem_part(folder: Path, n_particles: int, sensor: str, progress: bool) -> tuple[dict, dict]:
    """Run the paper's test on a reduced specimen into ``folder`` (as ``aekit simulate`` does).

    The run folder is the one a user gets from ``aekit simulate --sensors paper --mtm``
    (the same library call, :func:`dem.runfolder.run_to_folder`); the catalogues are read back
    from it, so the demo shows exactly what is on disk.
    """
    from aekit.catalogue import read_catalogue

    from dem import longmaxi_shale, run_to_folder

    scene = longmaxi_shale(n_particles=int(n_particles), seed=DEM_SEED, sensors=True, mtm=True,
                           joints=True)
    run_to_folder(scene, folder, progress=progress, threads=None, max_steps=None, resume=None,
                  history_format="csv", force=True)  # the demo owns its folder (guarded above)
    run = json.loads((folder / "summary.json").read_text())
    history = pd.read_csv(folder / "history.csv")
    pvbm_all = read_catalogue(folder / "pvbm_hits.parquet")
    mtm = read_catalogue(folder / "mtm_events.parquet")
    pv = pvbm_all[pvbm_all["channel"] == sensor]
    if not len(pv):
        raise ParameterError("sensor", sensor, f"no PVBM hit on sensor {sensor!r}; "
                             f"sensors with hits: {sorted(set(pvbm_all['channel']))}")
    young = run.get("young_modulus_Pa")
    summary = {
        "n_particles": int(run["n_particles"]), "steps": int(run["steps"]),
        "wall_s": float(run["wall_seconds"]), "ucs_MPa": float(run["peak_stress_Pa"]) / 1e6,
        "young_GPa": float(young) / 1e9 if young else float("nan"),
        "cracks": int(run["n_cracks"]), "stop_reason": run["stop_reason"], "sensor": sensor,
        "pvbm_hits": int(len(pv)), "pvbm_hits_all": int(len(pvbm_all)),
        "mtm_events": int(len(mtm)),
    }
    return {"catalogues": {f"pvbm-{sensor}": pv, "mtm": mtm}, "history": history}, summary


# -- 3. compare and report -------------------------------------------------------------------
def run_demo(output: str | Path = "aekit-report", *, n_particles: int = DEFAULT_PARTICLES,
             sensor: str = "d", dem: bool = True, progress: bool = True,
             force: bool = False) -> DemoResult:
    """Run the whole demo into ``output``; see the module docstring.

    Parameters
    ----------
    output : path
        Report folder (created; files in it are replaced atomically).
    n_particles : int
        Discs of the DEM specimen (the paper: 16,884; ``aekit demo --full``).
    sensor : str
        PVBM sensor to compare (a-i; the paper analyses d).
    dem : bool
        Run the DEM part (``False``: lab part only).
    progress : bool
        Progress bars.
    force : bool
        Replace the report of an earlier demo in ``output`` (default: refuse).

    Returns
    -------
    DemoResult
        Also written: ``output/report.html`` (one self-contained file), ``README.md``,
        ``summary.json`` and the ``lab/``, ``dem/`` and ``compare/`` folders.
    """
    from aekit.compare import compare

    t_start = time.perf_counter()
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise ParameterError("output", str(folder), "must be a folder (or not exist yet)")
    if not force and any((folder / f).exists() for f in ("summary.json", "report.html")):
        raise ParameterError("output", str(folder), "holds an earlier demo report; give "
                                                    "--force (force=True) to replace it")
    folder.mkdir(parents=True, exist_ok=True)
    result = DemoResult(folder=folder.resolve())
    lab_cat, lab_summary = lab_part(folder / "lab")
    result.summary["lab"] = lab_summary
    result.catalogues["lab"] = lab_cat
    curves, history, comp = {}, None, None
    if dem:
        d, dem_summary = dem_part(folder / "dem", n_particles, sensor, progress)
        result.summary["dem"] = dem_summary
        result.catalogues.update(d["catalogues"])
        history = d["history"]
        curves = {name: history for name in d["catalogues"]}
    if len(result.catalogues) > 1:
        names = [n for n in result.catalogues if n != "lab"] + ["lab"]
        cats = {n: result.catalogues[n] for n in names}
        comp = compare(cats, curves=curves, x="normalised")
        comp.save(folder / "compare")
        result.summary["compare"] = _compare_summary(comp)
    if history is not None:
        from aekit.plot.compare import plot_stress_strain

        _save_figure(plot_stress_strain(history, f"DEM specimen ({n_particles} discs): axial "
                                                 "stress and cumulative cracks"),
                     folder / "compare" / "stress_strain.png")
    result.summary["settings"] = {"n_particles": int(n_particles), "seed": DEM_SEED,
                                  "sensor": sensor, "dem": bool(dem),
                                  "preset": "longmaxi-shale", "axis": "normalised"}
    result.summary["wall_s"] = time.perf_counter() - t_start
    with atomic_write(folder / "summary.json") as tmp:
        tmp.write_text(json.dumps(result.summary, indent=1, default=_json_default))
    with atomic_write(folder / "README.md") as tmp:
        tmp.write_text(_readme(result))
    from aekit.report import demo_html

    with atomic_write(folder / "report.html") as tmp:
        tmp.write_text(demo_html(result, comp, history), encoding="utf-8")
    return result


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    return str(o)


def _compare_summary(comp) -> dict[str, Any]:
    pairs = comp.pairs
    if "pair" not in pairs.columns:
        pairs = pairs.rename_axis("pair").reset_index()
    head = []
    for _, row in pairs.iterrows():
        ks = row.get("ks_hits")
        ratio = row.get("energy_ratio")
        bit = f"{row['pair']}: KS(hits) {ks:.2f}" if pd.notna(ks) else f"{row['pair']}"
        if pd.notna(ratio):
            bit += f", energy ratio {ratio:.3g}"
        head.append(bit)
    bits = []
    m = comp.metrics
    if "catalogue" not in m.columns:
        m = m.rename_axis("catalogue").reset_index()
    for _, row in m.iterrows():
        if pd.notna(row.get("b_min")):
            bits.append(f"{row['catalogue']} {row['b_min']:.2f}-{row['b_max']:.2f}")
        else:
            bits.append(f"{row['catalogue']} none ({row.get('b_note') or 'no window'})")
    return {"headline": "; ".join(head[:2]), "pairs": pairs.to_dict(orient="records"),
            "bvalues": "LSQ, 50-hit windows: " + ", ".join(bits)}


def _readme(result: DemoResult) -> str:
    lines = ["# aekit demo report", "", *[f"- {s}" for s in result.lines()], ""]
    lines += [
        "## Contents", "",
        "- `lab/`: the built-in Vallen and MISTRAS recordings re-detected by aekit: "
        "`vallen_hardware_vs_aekit.csv`, `mistras_hardware_vs_aekit.csv` (hardware vs aekit, "
        "feature by feature), `vallen_waveform.png`, the hit catalogues (Parquet).",
        "- `dem/`: the DEM run (history, cracks, stress-strain PNG, sensor traces, PVBM hits of "
        "all nine sensors, MTM events, checkpoint).",
        "- `compare/`: `report.md` and `report.html` with the side-by-side figures and metrics "
        "of the PVBM, MTM and lab catalogues, `stress_strain.png`.",
        "- `report.html`: everything above in one self-contained file (figures embedded; opens "
        "from disk in any browser).", "",
        "The lab recordings are pencil-lead breaks on a steel plate and hits of an AEwin "
        "system, not a rock compression test: they have no strain axis, so the comparison "
        "runs on time normalised to each record's end (DEM: to the peak stress).", ""]
    return "\n".join(lines)
