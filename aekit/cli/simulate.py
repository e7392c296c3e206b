"""``aekit simulate``: run the bonded-particle DEM (package ``dem``) and write a run folder.

A thin layer over :func:`dem.run_to_folder`: the options build a scene (the preset, then
``--config scene.toml``, then ``--set name=value`` and the shortcut flags), and the library
writes the folder.

Examples
--------
``aekit simulate --preset longmaxi-shale --particles 4000 --sensors paper --mtm -o run/``
writes into ``run/``: ``history.csv`` (or ``.parquet``: step, time, strain, stress...),
``cracks.parquet`` (one row per bond break), ``stress_strain.png``, ``checkpoint.npz``,
``scene.json`` (the effective scene), ``summary.json``, ``manifest.json`` (run id, files,
running/finished); with ``--sensors``: ``sensors.npz`` (one velocity channel per sensor,
readable by ``aekit.read``), ``sensor_strain.npy`` and ``pvbm_hits.parquet``; with ``--mtm``:
``mtm_events.parquet`` (see :mod:`dem.runfolder`). ``--resume run/`` continues a killed or
interrupted run in its folder; ``--checkpoint-every 30s`` (default) or ``5000`` (steps) sets
the checkpoint cadence. The ``dem`` package is imported only when the command runs.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from aekit.errors import ParameterError

__all__ = ["register", "run", "scene_from_args", "parse_cadence"]

PRESETS = ("longmaxi-shale",)
#: options that define the scene, refused together with --resume (the checkpoint has one)
SCENE_OPTIONS = ("preset", "particles", "seed", "sensors", "mtm", "max_strain", "velocity",
                 "no_joints", "calibrated", "config", "set")


def parse_cadence(text: str) -> tuple[float | None, int | None]:
    """``"30s"``, ``"2min"`` -> (seconds, None); ``"5000"``, ``"5000steps"`` -> (None, steps).

    Examples
    --------
    >>> parse_cadence("30s"), parse_cadence("2min"), parse_cadence("5000")
    ((30.0, None), (120.0, None), (None, 5000))
    """
    t = str(text).strip().lower()
    for suffix, scale in (("min", 60.0), ("s", 1.0)):
        if t.endswith(suffix) and not t.endswith("steps"):
            try:
                v = float(t[: -len(suffix)]) * scale
            except ValueError:
                break
            if math.isfinite(v) and v > 0:
                return v, None
            break
    else:
        num = t[:-5] if t.endswith("steps") else t
        if num.isdigit() and int(num) > 0:
            return None, int(num)
    raise ParameterError("checkpoint-every", text,
                         "expected seconds ('30s', '2min') or a step count ('5000')")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``simulate`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "simulate", help="run the 2D bonded-particle DEM (uniaxial compression) into a folder",
        description="Run the numba 2D bonded-particle DEM on a preset scene (the source "
                    "paper's Longmaxi shale UCS test) and write histories, cracks, a "
                    "stress-strain figure, a checkpoint and, on request, PVBM sensor traces "
                    "and the MTM event catalogue.")
    p.add_argument("--preset", choices=PRESETS, default=None, help="default longmaxi-shale")
    p.add_argument("--particles", type=int, default=None, help="number of discs (paper 16884)")
    p.add_argument("--seed", type=int, default=None, help="packing seed (default 1)")
    p.add_argument("--sensors", choices=("none", "paper"), default=None,
                   help="PVBM monitoring points: the paper's nine a-i")
    p.add_argument("--mtm", action="store_true", default=None,
                   help="cluster cracks into MTM events")
    p.add_argument("--config", default=None,
                   help="TOML scene file: tables [material], [loading], ... on top of the preset")
    p.add_argument("--set", action="append", default=None, metavar="NAME=VALUE",
                   help="override one scene field, e.g. --set material.pb_ten=150e6 (repeatable)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after N (further) steps")
    p.add_argument("--max-strain", type=float, default=None, help="stop at this axial strain")
    p.add_argument("--velocity", type=float, default=None,
                   help="platen speed in m/s (each; paper 0.05; must be > 0)")
    p.add_argument("--no-joints", action="store_true", default=None,
                   help="no smooth-joint bedding planes")
    p.add_argument("--calibrated", action="store_true", default=None,
                   help="Table 1 recalibrated for this engine's packing (dem.presets.CALIBRATION: "
                        "the paper-size run within 1 %% of the paper's UCS and E)")
    p.add_argument("--threads", type=int, default=None,
                   help="numba threads (default: auto, the faster of one and all threads, "
                        "measured as the run goes)")
    p.add_argument("--resume", default=None,
                   help="continue from a checkpoint .npz or a run folder (no scene options)")
    p.add_argument("--checkpoint-every", default="30s",
                   help="checkpoint cadence: seconds ('30s', '2min') or steps ('5000')")
    p.add_argument("--force", action="store_true",
                   help="start a new run even in a folder holding another run's files "
                        "(removes them)")
    p.add_argument("--history-format", choices=("csv", "parquet"), default="csv")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", default=None,
                   help="run folder (with --resume: default the checkpoint's folder)")
    p.set_defaults(func=run)
    return p


def scene_from_args(args: argparse.Namespace):
    """The scene the options describe: preset, then --config, then --set and the shortcuts."""
    from dem.config import apply_overrides, load_config, parse_settings
    from dem.presets import longmaxi_shale

    particles = 16884 if args.particles is None else int(args.particles)
    if particles < 50:
        raise ParameterError("particles", particles, "need at least 50 discs")
    scene = longmaxi_shale(n_particles=particles, seed=1 if args.seed is None else args.seed,
                           sensors=args.sensors == "paper", mtm=bool(args.mtm),
                           joints=not args.no_joints,
                           calibrated=bool(getattr(args, "calibrated", None)))
    if getattr(args, "config", None):
        scene = apply_overrides(scene, load_config(args.config))
    changes = parse_settings(list(getattr(args, "set", None) or []))
    loading = changes.setdefault("loading", {})
    if not isinstance(loading, dict):
        raise ParameterError("--set", "loading", "must name a field, e.g. loading.velocity=0.1")
    if args.velocity is not None:
        loading["velocity"] = float(args.velocity)
    if args.max_strain is not None:
        loading["max_strain"] = float(args.max_strain)
    if not loading:
        del changes["loading"]
    return apply_overrides(scene, changes)


def run(args: argparse.Namespace) -> int:
    """Execute ``aekit simulate``; returns the exit status."""
    from dem.runfolder import run_to_folder

    every_s, every_steps = parse_cadence(getattr(args, "checkpoint_every", "30s"))
    scene = None
    output = args.output
    if args.resume:
        given = [f"--{k.replace('_', '-')}" for k in SCENE_OPTIONS
                 if getattr(args, k, None) not in (None, False, [])]
        if given:
            raise ParameterError("resume", args.resume,
                                 f"continues the checkpoint's scene; {', '.join(given)} cannot "
                                 "change it (start a new run instead)")
        if output is None:
            rp = Path(args.resume)
            output = rp if rp.is_dir() else rp.parent
    else:
        if output is None:
            raise ParameterError("output", None, "give the run folder with -o")
        scene = scene_from_args(args)
    run_ = run_to_folder(scene, Path(output), progress=not args.quiet,
                         threads=args.threads, max_steps=args.max_steps, resume=args.resume,
                         history_format=args.history_format, checkpoint_every=every_s,
                         checkpoint_every_steps=every_steps,
                         # a Namespace without "force" (aekit.demo before it calls dem directly)
                         # rewrites its own report folder, as it always did
                         force=bool(getattr(args, "force", True)))
    res = run_.result
    if not args.quiet:
        print(f"{res.steps} steps, peak {res.peak_stress / 1e6:.1f} MPa, "
              f"{len(res.cracks)} cracks ({res.stop_reason}) -> {run_.folder}")
    return 0
