"""Sweeps of DEM runs (seeds, micro-parameters, sizes) on dask.distributed.

:func:`sweep` runs every scene in its own run folder ``FOLDER/<run>/`` (the files of
:func:`dem.run_to_folder`), one task per run, on a LocalCluster of single-threaded worker
processes by default or on any dask scheduler (:func:`aekit.batch.cluster`), and writes a summary
table across runs, ``FOLDER/summary.parquet`` and ``summary.csv`` (:data:`SUMMARY_COLUMNS` plus
one column per swept parameter).

A run folder is named after the run and a hash of its scene, so it belongs to one scene only.
A run is finished when ``sweep_done.json`` is in its folder (written atomically after
everything else): a re-run skips finished runs and reads their row from that file, resumes a run
from its ``checkpoint.npz`` where there is one, and starts the others afresh. Every worker runs
its simulation with one numba thread (:mod:`aekit.batch.cluster` says how threads and workers
are chosen).

A grid (:func:`load_grid`, :func:`grid_scenes`) is a TOML or JSON table::

    preset = "longmaxi_shale"          # the scene every run starts from
    [preset_args]                      # keyword arguments of the preset
    n_particles = 300
    [set]                              # fixed scene fields, as dotted paths
    "loading.velocity" = 1.0
    "loading.max_steps" = 3000
    [grid]                             # every combination of these
    seed = [1, 2]                      # a preset argument ...
    "material.pb_ten" = [150e6, 170e6] # ... or a dotted scene field ("joints.0.ten" too)

Examples
--------
>>> scenes = grid_scenes({"preset_args": {"n_particles": 200},
...                       "grid": {"seed": [1, 2], "material.pb_ten": [1.5e8, 1.7e8]}})
>>> len(scenes), next(iter(scenes))[:7]
(4, 'run000-')
>>> [(s.specimen.seed, s.material.pb_ten) for s in scenes.values()][:2]
[(1, 150000000.0), (1, 170000000.0)]
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from aekit.errors import ParameterError, SimulationError
from aekit.utils import atomic_write

__all__ = ["sweep", "grid_scenes", "load_grid", "run_one", "SUMMARY_COLUMNS", "DONE_FILE"]

#: Columns of the summary table (besides one column per swept parameter).
SUMMARY_COLUMNS = ("run", "status", "ucs_Pa", "young_modulus_Pa", "peak_strain", "n_cracks",
                   "mtm_events", "pvbm_hits", "wall_seconds", "steps", "stop_reason",
                   "n_particles", "folder", "error")
#: The file that marks a finished run.
DONE_FILE = "sweep_done.json"
_PRESETS = ("longmaxi_shale",)


# --- grids -------------------------------------------------------------------------------------
def load_grid(path: str | os.PathLike) -> dict:
    """Read a grid from a ``.toml`` or ``.json`` file (see the module docstring)."""
    import tomllib

    p = Path(path)
    if not p.is_file():
        raise ParameterError("grid", os.fspath(p), "no such file")
    try:
        if p.suffix.lower() == ".json":
            grid = json.loads(p.read_text())
        else:
            grid = tomllib.loads(p.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise ParameterError("grid", os.fspath(p), f"not valid TOML/JSON ({exc})") from None
    if not isinstance(grid, dict):
        raise ParameterError("grid", os.fspath(p), "must be a table of preset/set/grid")
    return grid


def _set_path(scene, path: str, value: Any) -> None:
    obj = scene
    parts = path.split(".")
    for name in parts[:-1]:
        if isinstance(obj, list):
            if not name.isdigit() or int(name) >= len(obj):
                raise ParameterError(path, value, f"no item {name} in the scene's list")
            obj = obj[int(name)]
        else:
            if obj is None or not hasattr(obj, name):
                raise ParameterError(path, value, f"the scene has no field {name!r} here")
            obj = getattr(obj, name)
    last = parts[-1]
    if obj is None or isinstance(obj, list) or not hasattr(obj, last):
        raise ParameterError(path, value, f"the scene has no field {last!r} here")
    setattr(obj, last, value)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _scene_hash(scene) -> str:
    return hashlib.sha256(scene.to_json().encode()).hexdigest()[:10]


def grid_scenes(grid: Mapping[str, Any]) -> dict[str, Any]:
    """The scenes of a grid, keyed by run name (``run000-<scene hash>``, in grid order).

    Each scene carries the swept values in ``scene.name`` (``"longmaxi-shale seed=1 ..."``) and
    the parameters are returned in the summary table by :func:`sweep`.
    """
    import dem

    unknown = set(grid) - {"preset", "preset_args", "set", "grid", "name"}
    if unknown:
        raise ParameterError("grid", sorted(unknown), "unknown keys (use preset, preset_args, "
                                                      "set, grid, name)")
    preset = grid.get("preset", "longmaxi_shale")
    if preset not in _PRESETS:
        raise ParameterError("preset", preset, f"must be one of {_PRESETS}")
    make = getattr(dem, preset)
    accepted = set(inspect.signature(make).parameters)
    base_args = dict(grid.get("preset_args") or {})
    fixed = dict(grid.get("set") or {})
    axes = dict(grid.get("grid") or {})
    for k in base_args:
        if k not in accepted:
            raise ParameterError(f"preset_args.{k}", base_args[k],
                                 f"not an argument of {preset} ({sorted(accepted)})")
    for k, v in axes.items():
        if not isinstance(v, list) or not v:
            raise ParameterError(f"grid.{k}", v, "must be a non-empty list of values")
        if "." not in k and k not in accepted:
            raise ParameterError(f"grid.{k}", v, f"neither an argument of {preset} nor a "
                                                 "dotted scene field (e.g. material.pb_ten)")
    keys = list(axes)
    out: dict[str, Any] = {}
    for i, combo in enumerate(itertools.product(*(axes[k] for k in keys))):
        point = dict(zip(keys, combo))
        args = {**base_args, **{k: v for k, v in point.items() if "." not in k}}
        scene = make(**args)
        for k, v in {**fixed, **{k: v for k, v in point.items() if "." in k}}.items():
            _set_path(scene, k, v)
        tag = " ".join(f"{k}={_fmt(v)}" for k, v in point.items())
        scene.name = f"{grid.get('name') or scene.name} {tag}".strip()
        scene.validate()
        scene._sweep_point = point  # type: ignore[attr-defined]
        out[f"run{i:03d}-{_scene_hash(scene)}"] = scene
    return out


# --- one run (worker side) ---------------------------------------------------------------------
def run_one(scene, folder: str | os.PathLike) -> dict:
    """Run one scene into ``folder`` with one numba thread; return its summary row.

    This is the only place that calls the simulator (``dem.run_to_folder``), so a change of
    that API is adapted here. A ``checkpoint.npz`` of an unfinished run (stopped by Ctrl-C or
    left by a periodic checkpoint) is resumed, with the steps it still has to do.
    """
    import dem

    from dem import run_to_folder

    folder = Path(folder)
    ck = folder / "checkpoint.npz"
    t0 = time.perf_counter()
    resume, max_steps = None, None
    if ck.is_file():
        sim = dem.Simulation.load(ck, threads=1)
        if not sim.stop_reason:  # a run stopped midway (Ctrl-C, periodic checkpoint): go on
            resume = ck
            ld = sim.scene.loading
            max_steps = None if ld.max_steps is None else max(int(ld.max_steps) - sim.step, 1)
        # else a finished run whose outputs are incomplete: run it again from the start
    if resume is not None:
        rf = run_to_folder(None, folder, progress=False, threads=1, resume=resume,
                           max_steps=max_steps)
    else:
        # the folder is this run's own (named by the scene's hash): whatever a killed worker
        # left there is replaced (force), where a user's run folder would be refused
        rf = run_to_folder(scene, folder, progress=False, threads=1, force=True)
    hist = rf.result.history
    s = rf.summary
    peak_strain = float(hist["strain"].iloc[int(hist["stress"].to_numpy().argmax())]) \
        if len(hist) else math.nan
    return {"ucs_Pa": float(s["peak_stress_Pa"]),
            "young_modulus_Pa": math.nan if s.get("young_modulus_Pa") is None
            else float(s["young_modulus_Pa"]),
            "peak_strain": peak_strain, "n_cracks": int(s["n_cracks"]),
            "mtm_events": s.get("mtm_events"), "pvbm_hits": s.get("pvbm_hits"),
            "wall_seconds": time.perf_counter() - t0, "steps": int(s["steps"]),
            "stop_reason": s["stop_reason"], "n_particles": int(s["n_particles"])}


def _task(name: str, scene_json: str, folder: str) -> dict:
    from dem.scene import Scene

    try:
        row = run_one(Scene.from_json(scene_json), folder)
        row.update(run=name, status="done", folder=folder, error=None,
                   scene_hash=hashlib.sha256(scene_json.encode()).hexdigest()[:10])
        with atomic_write(Path(folder) / DONE_FILE) as tmp:
            tmp.write_text(json.dumps(row, indent=1))
        return row
    except Exception as exc:  # noqa: BLE001 - recorded in the summary, the sweep goes on
        return {"run": name, "status": "failed", "folder": folder,
                "error": f"{type(exc).__name__}: {exc}"}


def _finished(folder: Path, scene_hash: str) -> dict | None:
    try:
        row = json.loads((folder / DONE_FILE).read_text())
    except (OSError, ValueError):
        return None
    return row if row.get("scene_hash") == scene_hash and row.get("status") == "done" else None


# --- the sweep (client side) -------------------------------------------------------------------
def sweep(scenes: Mapping[str, Any] | Sequence[Any], folder: str | os.PathLike,
          client: Any = None, *, workers: int | None = None, scheduler: str | None = None,
          strict: bool = False, progress: bool = True) -> pd.DataFrame:
    """Run many scenes in parallel, each in its own run folder; return the summary table.

    Parameters
    ----------
    scenes : mapping run name -> Scene, or sequence of Scene
        What to run (:func:`grid_scenes` makes them from a grid). A sequence is named
        ``run000-<hash>``, ... in order.
    folder : path
        The sweep folder: ``<folder>/<run>/`` per run, ``summary.parquet`` / ``summary.csv``.
        Workers must see it (same machine or a shared file system).
    client : distributed.Client, optional
        Run on this client; otherwise ``scheduler`` or a LocalCluster of ``workers`` processes.
    workers : int, optional
        LocalCluster worker processes (one numba thread each); default: the usable cores.
    scheduler : str, optional
        Address of a running dask scheduler.
    strict : bool
        Stop at the first failed run (raise :class:`~aekit.errors.SimulationError`).
    progress : bool
        Progress bar (runs done, failures, ETA) and the dashboard address.

    Returns
    -------
    DataFrame
        One row per run, :data:`SUMMARY_COLUMNS` plus the swept parameters; ``status`` is
        ``done`` (run now), ``skipped`` (finished before) or ``failed`` (with ``error``).
    """
    from distributed import as_completed

    from aekit.batch.cluster import Progress, cluster

    if isinstance(scenes, Mapping):
        named = dict(scenes)
    else:
        named = {f"run{i:03d}-{_scene_hash(s)}": s for i, s in enumerate(scenes)}
    if not named:
        raise ParameterError("scenes", [], "no scene to run")
    for name in named:
        if not name or "/" in name or name.startswith("."):
            raise ParameterError("scenes", name, "run names must be plain folder names")
    root = Path(folder)
    if root.exists() and not root.is_dir():
        raise ParameterError("folder", os.fspath(root), "must be a folder (or not exist yet)")
    root.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict] = {}
    todo = []
    for name, sc in named.items():
        js = sc.to_json()
        h = hashlib.sha256(js.encode()).hexdigest()[:10]
        row = _finished(root / name, h)
        if row is not None:
            rows[name] = {**row, "status": "skipped"}
        else:
            todo.append((name, js))
    bar = Progress(len(named), "sweep", enabled=progress)
    for _ in rows:
        bar.done(skipped=True)
    try:
        if todo:
            with cluster(client, workers=workers, scheduler=scheduler, n_tasks=len(todo),
                         quiet=not progress) as cl:
                futs = {}
                for name, js in todo:
                    (root / name).mkdir(exist_ok=True)
                    futs[cl.submit(_task, name, js, os.fspath(root / name), pure=False)] = name
                for fut in as_completed(list(futs)):
                    name = futs[fut]
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after retries
                        row = {"run": name, "status": "failed", "folder": os.fspath(root / name),
                               "error": f"{type(exc).__name__}: {exc}"}
                    rows[name] = row
                    bar.done(ok=row["status"] == "done")
                    if strict and row["status"] == "failed":
                        for g in futs:
                            g.cancel()
                        raise SimulationError(f"run {name} failed: {row['error']} (strict: "
                                              "sweep stopped)")
    finally:
        bar.close()
        table = _summary(named, rows)
        with atomic_write(root / "summary.parquet") as tmp:
            table.to_parquet(tmp, index=False)
        with atomic_write(root / "summary.csv") as tmp:
            table.to_csv(tmp, index=False, float_format="%.17g")
    return table


def _summary(named: Mapping[str, Any], rows: dict[str, dict]) -> pd.DataFrame:
    recs = []
    for name, sc in named.items():
        row = rows.get(name, {"run": name, "status": "not run"})
        point = getattr(sc, "_sweep_point", {}) or {}
        rec = {c: row.get(c) for c in SUMMARY_COLUMNS}
        rec["run"] = name
        rec.update(point)
        recs.append(rec)
    df = pd.DataFrame(recs)
    for c in ("ucs_Pa", "young_modulus_Pa", "peak_strain", "wall_seconds"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    for c in ("n_cracks", "mtm_events", "pvbm_hits", "steps", "n_particles"):
        df[c] = pd.array(pd.to_numeric(df[c], errors="coerce"), dtype="Int64")
    for c in ("run", "status", "stop_reason", "folder", "error"):
        df[c] = df[c].astype("string")
    return df
