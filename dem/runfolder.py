"""Run a scene into a folder: the files ``aekit simulate`` (and ``aekit demo``) write.

Files (all written atomically):

* ``scene.json`` (the scene), ``summary.json`` (steps, dt, UCS, E, counts, wall time);
* ``history.csv`` or ``history.parquet`` (step, time, strain, stress, stress_top,
  stress_bottom, cracks);
* ``cracks.parquet`` (one row per bond break);
* ``stress_strain.png``;
* ``checkpoint.npz`` (resume with ``resume=``; written every ``checkpoint_every`` seconds or
  ``checkpoint_every_steps`` steps and at the end);
* ``manifest.json``: the run id, each file's run and checksum, ``status`` running/finished
  (:mod:`dem.manifest`);
* with sensors: ``sensors.npz`` (one velocity channel per sensor, ``sampling_rate = 1/(dt
  every)``, units m/s: ``aekit.read`` reads it back as a Stream), ``sensor_strain.npy`` (strain at
  every sample) and ``pvbm_hits.parquet`` (the PVBM catalogue of :func:`dem.pvbm.analyse`);
* with MTM: ``mtm_events.parquet`` (the MTM catalogue);
* with ``record.snapshot_every``: ``snapshots.npz`` (step, state (k, n, 5), intact_bonds);
* plug-in recorders' files (e.g. ``kinetic.csv``).

A folder that holds another run's files is refused unless ``force=True``; a run killed at any
moment leaves either a checkpoint that ``resume`` continues to the same (bit-identical) result
or a manifest that says ``"running"``.

Examples
--------
>>> import json, tempfile, pathlib
>>> from dem.presets import longmaxi_shale
>>> sc = longmaxi_shale(n_particles=150)
>>> sc.loading.velocity = 1.0
>>> run = run_to_folder(sc, pathlib.Path(tempfile.mkdtemp()) / "run", progress=False)
>>> run.result.stop_reason, sorted(p.name for p in run.folder.iterdir())[:3]
('post_peak_drop', ['checkpoint.npz', 'cracks.parquet', 'history.csv'])
>>> json.loads((run.folder / 'manifest.json').read_text())['status']
'finished'
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aekit.errors import ParameterError
from aekit.utils import atomic_write
from dem import checkpoint as _ckpt
from dem.manifest import Manifest, claim_folder, read_manifest, remove_stale_temps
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


def _start(scene: Scene | None, out: Path, resume, threads, force: bool):
    """The simulation and the manifest of the run that will write into ``out``."""
    if resume is not None:
        rp = Path(resume)
        if rp.is_dir():
            rp = rp / "checkpoint.npz"
        if not rp.exists():
            raise ParameterError("resume", str(rp),
                                 "no checkpoint to resume (the run stopped before its first "
                                 "checkpoint; its manifest says 'running'): start it again "
                                 "with force")
        meta = _ckpt.read_meta(rp)
        run_id = meta.get("run_id")
        # a checkpoint saved by Simulation.save into a folder with no manifest (no run id) is
        # that folder's own run: resuming it there claims nothing from another run
        own = run_id is None and read_manifest(out) is None and out.is_dir() \
            and rp.resolve().parent == out.resolve()
        if not own:
            claim_folder(out, run_id, force)
        sim = Simulation.load(rp, threads=threads)
        if scene is not None and scene.to_dict() != sim.scene.to_dict():
            raise ParameterError("scene", scene.name or "given",
                                 "a resumed run continues its checkpoint's scene; give no "
                                 "other scene (or start a new run)")
        man = Manifest.open(out, run_id) if run_id else Manifest.create(out)
        sim.run_id = man.run_id
        return sim, man
    if scene is None:
        raise ParameterError("scene", None, "give a scene or a checkpoint to resume")
    claim_folder(out, None, force)
    scene.validate()
    man = Manifest.create(out)
    sim = Simulation(scene, threads=threads)
    sim.run_id = man.run_id
    return sim, man


def _write_history(hist, out: Path, history_format: str) -> str:
    name = f"history.{history_format}"
    with atomic_write(out / name) as tmp:
        if history_format == "csv":
            hist.to_csv(tmp, index=False, float_format="%.10g")
        else:
            hist.to_parquet(tmp, index=False)
    return name


def run_to_folder(scene: Scene | None, folder: str | Path, *, progress: bool = True,
                  threads: int | None = None, max_steps: int | None = None,
                  resume: str | Path | None = None, history_format: str = "csv",
                  checkpoint_every: float | None = 30.0,
                  checkpoint_every_steps: int | None = None, force: bool = False) -> RunFolder:
    """Run ``scene`` (or resume a checkpoint) and write the run folder.

    Parameters
    ----------
    scene : Scene or None
        What to run (None, or the checkpoint's own scene, when ``resume`` is given).
    folder : path
        Output folder (created).
    progress : bool
        tqdm progress bar.
    threads : int, optional
        numba threads.
    max_steps : int, optional
        Stop after this many further steps.
    resume : path, optional
        Checkpoint (or run folder holding ``checkpoint.npz``) to continue from.
    history_format : {"csv", "parquet"}
    checkpoint_every : float or None
        Checkpoint cadence in seconds of wall time (default 30 s; None: none).
    checkpoint_every_steps : int, optional
        Checkpoint cadence in steps (with ``checkpoint_every``: whichever comes first).
    force : bool
        Start even if the folder holds another run's files (they are removed first).

    Returns
    -------
    RunFolder

    Raises
    ------
    ParameterError
        For a folder holding another run, a scene given together with ``resume``, bad options.
    FormatError
        For an unreadable checkpoint.
    """
    if history_format not in ("csv", "parquet"):
        raise ParameterError("history_format", history_format, "must be 'csv' or 'parquet'")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ParameterError("output", str(out), "must be a folder (or not exist yet)")
    out.mkdir(parents=True, exist_ok=True)
    sim, man = _start(scene, out, resume, threads, force)
    remove_stale_temps(out)
    scene = sim.scene
    with atomic_write(out / "scene.json") as tmp:
        tmp.write_text(json.dumps(scene.to_dict(), indent=1, sort_keys=True))
    man.add("scene.json")
    if sim.stop_reason:  # the checkpoint of a run that had finished: only the outputs are due
        res = sim.result()
    else:
        from dem.runloop import run_loop
        res = run_loop(sim, max_steps=max_steps, progress=progress,
                       checkpoint=out / "checkpoint.npz", every_s=checkpoint_every,
                       every_steps=checkpoint_every_steps, chunk=500,
                       on_checkpoint=lambda p: man.checkpoint(sim.step))
    return _write_outputs(sim, res, out, man, history_format)


def _write_outputs(sim, res: RunResult, out: Path, man: Manifest,
                   history_format: str) -> RunFolder:
    hist = res.history
    names = [_write_history(hist, out, history_format)]
    plot_stress_strain(hist, out / "stress_strain.png",
                       f"{sim.scene.name}, {sim.n} discs, dt = {res.dt:.3g} s")
    names.append("stress_strain.png")
    try:
        e_mod: float | None = young_modulus(hist)
    except ParameterError:
        e_mod = None
    summary = {"steps": res.steps, "dt": res.dt, "stop_reason": res.stop_reason,
               "peak_stress_Pa": res.peak_stress, "young_modulus_Pa": e_mod,
               "n_cracks": int(len(res.cracks)), "wall_seconds": res.wall_seconds,
               "n_particles": sim.n, "n_bonds": sim.n_bonds0}
    for r in sim.recorders:
        if r.name != "history":
            names += r.write(res, out)
    hits = res.records.get("pvbm_hits")
    if hits is not None:
        summary["pvbm_hits"] = int(len(hits))
    if res.events is not None:
        summary["mtm_events"] = int(len(res.events))
    with atomic_write(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    names.append("summary.json")
    man.add(*names, write=False)
    man.finish()
    return RunFolder(out, res, hits, sim.n, e_mod, summary)
