"""``aekit sweep``: a grid of DEM runs (parameters and seeds over a preset) on dask.distributed.

Examples
--------
``aekit sweep grid.toml -o sweep/ --workers 4`` runs every combination of the grid (see
:mod:`dem.sweep` for the format) in ``sweep/<run>/``, four runs at a time with one numba thread
each, and writes ``sweep/summary.parquet`` and ``summary.csv`` (UCS, E, peak strain, cracks, MTM
events, PVBM hits, wall time per run). Running it again skips the finished runs.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "sweep", help="run a grid of DEM simulations (dask.distributed)",
        description="Every combination of a TOML/JSON grid of preset arguments and scene fields "
                    "(seeds, micro-parameters, sizes), one run folder each, resumable, with a "
                    "summary table across runs.")
    p.add_argument("grid", metavar="GRID", help="grid file (.toml or .json)")
    p.add_argument("-o", "--output", required=True, help="sweep folder")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes, one numba thread each (default: cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--strict", action="store_true", help="stop at the first failed run")
    p.add_argument("--list", action="store_true", help="list the runs of the grid and stop")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``aekit sweep``; returns the exit status (1 if some run failed)."""
    from dem.sweep import grid_scenes, load_grid, sweep

    scenes = grid_scenes(load_grid(args.grid))
    if args.list:
        for name, sc in scenes.items():
            print(f"{name}  {sc.name}")
        return 0
    table = sweep(scenes, args.output, workers=args.workers, scheduler=args.scheduler,
                  strict=args.strict, progress=not args.quiet)
    failed = int((table["status"] == "failed").sum())
    if not args.quiet:
        cols = ["run", "status", "ucs_Pa", "young_modulus_Pa", "peak_strain", "n_cracks",
                "wall_seconds"]
        print(table[cols].to_string(index=False), file=sys.stderr)
        print(f"{len(table)} run(s), {failed} failed -> {args.output}/summary.parquet",
              file=sys.stderr)
    return 1 if failed else 0
