"""Run a scene into a folder: the files ``aekit simulate`` (and ``aekit demo``) write.

Files (all written atomically):

* ``scene.json`` (the scene), ``summary.json`` (steps, dt, UCS, E, counts, wall time);
* ``history.csv`` or ``history.parquet`` (step, time, strain, stress, stress_top,
  stress_bottom, cracks);
* ``cracks.parquet`` (one row per bond break);
* ``stress_strain.png``;
* ``checkpoint.npz`` (resume with :meth:`dem.engine.Simulation.load`);
* with sensors: ``sensors.npz`` (one velocity channel per sensor, ``sampling_rate = 1/(dt
  every)``, units m/s: ``aekit.read`` reads it back as a Stream), ``sensor_strain.npy`` (strain at
  every sample) and ``pvbm_hits.parquet`` (the PVBM catalogue of :func:`dem.pvbm.analyse`);
* with MTM: ``mtm_events.parquet`` (the MTM catalogue);
* with ``record.snapshot_every``: ``snapshots.npz`` (step, state (k, n, 5), intact_bonds).

Examples
--------
>>> import tempfile, pathlib
>>> from dem.presets import longmaxi_shale
>>> sc = longmaxi_shale(n_particles=150)
>>> sc.loading.velocity = 1.0
>>> run = run_to_folder(sc, pathlib.Path(tempfile.mkdtemp()) / "run", progress=False)
>>> run.result.stop_reason, sorted(p.name for p in run.folder.iterdir())[:3]
('post_peak_drop', ['checkpoint.npz', 'cracks.parquet', 'history.csv'])
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aekit.errors import ParameterError
from aekit.utils import atomic_write
from dem.properties import young_modulus
from dem.result import RunResult
from dem.stepper import Simulation
from dem.scene import Scene

__all__ = ["RunFolder", "run_to_folder", "plot_stress_strain"]


@dataclass
class RunFolder:
    """What :func:`run_to_folder` wrote and returned."""

    folder: Path
    result: RunResult
    pvbm_hits: object | None
    n_particles: int
    young_modulus: float | None
    summary: dict = field(default_factory=dict)


def plot_stress_strain(history, path: str | Path, title: str = "") -> Path:
    """Stress (MPa) and cumulative cracks against strain (%), written as PNG atomically."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=120)
    ax.plot(history["strain"] * 100, history["stress"] / 1e6, color="k", lw=1.2)
    ax.set_xlabel("axial strain (%)")
    ax.set_ylabel("axial stress (MPa)")
    ax2 = ax.twinx()
    ax2.plot(history["strain"] * 100, history["cracks"], color="tab:red", lw=1.0)
    ax2.set_ylabel("cumulative cracks", color="tab:red")
    ax.set_title(title)
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def run_to_folder(scene: Scene | None, folder: str | Path, *, progress: bool = True,
                  threads: int | None = None, max_steps: int | None = None,
                  resume: str | Path | None = None, history_format: str = "csv") -> RunFolder:
    """Run ``scene`` (or resume a checkpoint) and write the run folder.

    Parameters
    ----------
    scene : Scene or None
        What to run (ignored, may be None, when ``resume`` is given).
    folder : path
        Output folder (created).
    progress : bool
        tqdm progress bar.
    threads : int, optional
        numba threads.
    max_steps : int, optional
        Stop after this many further steps.
    resume : path, optional
        Checkpoint to continue from.
    history_format : {"csv", "parquet"}

    Returns
    -------
    RunFolder
    """
    if history_format not in ("csv", "parquet"):
        raise ParameterError("history_format", history_format, "must be 'csv' or 'parquet'")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ParameterError("output", str(out), "must be a folder (or not exist yet)")
    out.mkdir(parents=True, exist_ok=True)
    if resume is not None:
        sim = Simulation.load(resume, threads=threads)
    elif scene is None:
        raise ParameterError("scene", None, "give a scene or a checkpoint to resume")
    else:
        sim = Simulation(scene, threads=threads)
    scene = sim.scene
    with atomic_write(out / "scene.json") as tmp:
        tmp.write_text(json.dumps(scene.to_dict(), indent=1, sort_keys=True))
    res = sim.run(max_steps=max_steps, progress=progress, checkpoint=out / "checkpoint.npz")
    hist = res.history
    if history_format == "csv":
        with atomic_write(out / "history.csv") as tmp:
            hist.to_csv(tmp, index=False, float_format="%.10g")
    else:
        with atomic_write(out / "history.parquet") as tmp:
            hist.to_parquet(tmp, index=False)
    with atomic_write(out / "cracks.parquet") as tmp:
        cr = res.cracks.copy()
        cr["mode"] = cr["mode"].astype(str)
        cr.to_parquet(tmp, index=False)
    plot_stress_strain(hist, out / "stress_strain.png",
                       f"{scene.name}, {sim.n} discs, dt = {res.dt:.3g} s")
    try:
        e_mod: float | None = young_modulus(hist)
    except ParameterError:
        e_mod = None
    summary = {"steps": res.steps, "dt": res.dt, "stop_reason": res.stop_reason,
               "peak_stress_Pa": res.peak_stress, "young_modulus_Pa": e_mod,
               "n_cracks": int(len(res.cracks)), "wall_seconds": res.wall_seconds,
               "n_particles": sim.n, "n_bonds": sim.n_bonds0}
    hits = None
    if res.sensors is not None:
        chans = {tr.stats.channel: tr.data for tr in res.sensors}
        with atomic_write(out / "sensors.npz") as tmp:
            with open(tmp, "wb") as fh:
                s0 = res.sensors[0].stats
                np.savez(fh, sampling_rate=np.array(1.0 / s0.delta), units=np.array("m/s"),
                         axis=np.array("step"), start_index=np.array(s0.start_index),
                         step_every=np.array(int(s0.get("step_every", 1))), **chans)
        with atomic_write(out / "sensor_strain.npy") as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, res.sensor_strain)
        from dem import pvbm
        masses = {tr.stats.channel: tr.stats.mass for tr in res.sensors}
        st0 = res.sensors[0].stats
        steps = (st0.start_index + np.arange(res.sensor_strain.size)) * st0.step_every
        strain = (steps, res.sensor_strain) if res.sensor_strain.size > 1 else res.sensor_strain
        hits = pvbm.analyse(res.sensors, strain, particle_mass=masses)
        hits.write(out / "pvbm_hits.parquet")
        summary["pvbm_hits"] = int(len(hits))
    if res.snapshots is not None:
        with atomic_write(out / "snapshots.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **res.snapshots)
    if res.events is not None:
        ev = res.events
        if hasattr(ev, "write"):
            ev.write(out / "mtm_events.parquet")
        else:
            with atomic_write(out / "mtm_events.parquet") as tmp:
                ev.to_parquet(tmp, index=False)
        summary["mtm_events"] = int(len(ev))
    with atomic_write(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    return RunFolder(out, res, hits, sim.n, e_mod, summary)
