"""Checkpoints: one ``.npz`` (no pickle) that asks each part of a run for its state.

Layout: ``meta`` (JSON: version, scene, time step, counters, each recorder's metadata),
``state.<group>.<field>`` for every array of the mechanical state (:mod:`dem.state`), and
``rec.<recorder>.<key>`` for each recorder's arrays (:meth:`Recorder.state`). Loading rebuilds
the same groups and asks each recorder to :meth:`~dem.recorders.base.Recorder.restore` its
part, so a resumed run continues bit-identically. Written atomically.

Examples
--------
>>> import tempfile, pathlib
>>> from dem.presets import longmaxi_shale
>>> from dem.stepper import Simulation
>>> sim = Simulation(longmaxi_shale(n_particles=150))
>>> sim.advance(20)
>>> back = load(save(sim, pathlib.Path(tempfile.mkdtemp()) / "ck.npz"))
>>> back.step, bool((back.state.particles.ps == sim.state.particles.ps).all())
(20, True)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aekit.errors import FormatError
from aekit.utils import atomic_write
from dem._kernels.state import Blocks, Clock, Contacts, Laws, Particles, Walls
from dem.scene import Scene
from dem.state import State

__all__ = ["save", "load", "VERSION", "read_meta"]

#: checkpoint format version (1: the engine.py layout before the parts redesign; 2: before the
#: particles' input order, ``state.particles.order``, issue 15; 3: before the per-pair law
#: constants and force slots ``state.contacts.pk/gslot/gbuf`` and the smooth joints' installed
#: side ``cs[:, 5]``, issue 15; 4: before the pair forces were kept only in the force slots,
#: no ``contacts.pf``; none readable: the format is an exact snapshot of the state)
VERSION = 5
_GROUPS = {"particles": Particles, "contacts": Contacts, "walls": Walls, "blocks": Blocks,
           "laws": Laws, "clock": Clock}


def save(sim, path: str | Path, extra_meta: dict | None = None) -> Path:
    """Write the checkpoint of ``sim`` to ``path`` (atomically); returns the path."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    for g in _GROUPS:
        group = getattr(sim.state, g)
        for f in group._fields:
            arrays[f"state.{g}.{f}"] = getattr(group, f)
    recs = {}
    for r in sim.recorders:
        arrs, meta = r.state(sim)
        recs[r.name] = meta
        for k, v in arrs.items():
            arrays[f"rec.{r.name}.{k}"] = v
    meta = {"version": VERSION, "scene": sim.scene.to_dict(), "dt": sim.dt,
            "dt_crit": sim.dt_crit, "skin": sim.state.skin, "n_bonds0": sim.state.n_bonds0,
            "particles_info": sim.particles_info, "stop_reason": sim.stop_reason,
            "wall_seconds": sim.wall_seconds, "step": sim.step, "recorders": recs,
            "run_id": getattr(sim, "run_id", None),
            **(extra_meta or {})}
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
    return path


def read_meta(path: str | Path) -> dict:
    """The JSON metadata of a checkpoint (FormatError if it is not one of this version)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise FormatError(path, f"not a DEM checkpoint ({exc})") from None
    if not isinstance(meta, dict) or meta.get("version") != VERSION:
        v = meta.get("version") if isinstance(meta, dict) else None
        raise FormatError(path, f"checkpoint version {v} is not {VERSION}")
    return meta


def load(path: str | Path, threads: int | None = None, cls=None):
    """Resume a :class:`~dem.stepper.Simulation` from :func:`save`'s file.

    Raises
    ------
    FormatError
        If the file is not a readable checkpoint of this version.
    """
    if cls is None:
        from dem.stepper import Simulation as cls
    meta = read_meta(path)
    try:
        z = np.load(path, allow_pickle=False)
        arrays = {k: np.array(z[k]) for k in z.files if k != "meta"}
        z.close()
        scene = Scene.from_dict(meta["scene"])
        groups = {g: T(*(arrays[f"state.{g}.{f}"] for f in T._fields))
                  for g, T in _GROUPS.items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise FormatError(path, f"damaged DEM checkpoint ({exc})") from None
    sim = cls(scene, threads=threads, _restore=True)
    sim.state = State(skin=meta["skin"], n_bonds0=meta["n_bonds0"], **groups)
    sim.dt, sim.dt_crit = meta["dt"], meta["dt_crit"]
    sim.particles_info = meta["particles_info"]
    sim.stop_reason = meta["stop_reason"]
    sim.wall_seconds = meta["wall_seconds"]
    sim.run_id = meta.get("run_id")
    for r in sim.recorders:
        pre = f"rec.{r.name}."
        part = {k[len(pre):]: v for k, v in arrays.items() if k.startswith(pre)}
        try:
            r.restore(sim, part, meta["recorders"][r.name])
        except KeyError as exc:
            raise FormatError(path, f"checkpoint lacks the {r.name} recorder's {exc}") from None
    return sim
