"""``aekit calibrate``: find the DEM micro-property factors that give a target UCS and E.

A thin layer over :func:`dem.calibrate.calibrate`: the scene options are those of
``aekit simulate`` (preset, ``--particles``, ``--seed``, ``--config``, ``--set``...), the
targets are given in MPa (UCS) and GPa (E), and the output folder receives ``trials.csv`` and
``trials.parquet`` (one row per run), ``calibration.json`` (factors, Jacobian, the calibrated
scene) and ``convergence.png``.

Examples
--------
``aekit calibrate --particles 2000 --ucs 173.12 --young 27.59 -o cal/`` calibrates the
Longmaxi shale preset at 2,000 discs to the paper's simulated UCS and E. The ``dem`` package
is imported only when the command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aekit.cli._options import guard_output
from aekit.errors import ParameterError

__all__ = ["register", "run"]

_OUTPUTS = ("trials.csv", "trials.parquet", "calibration.json", "convergence.png")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``calibrate`` subcommand to an argparse ``subparsers`` object."""
    from aekit.cli.simulate import PRESETS

    p = subparsers.add_parser(
        "calibrate", help="calibrate the DEM moduli and strengths to a target UCS and E",
        description="Scale the preset's moduli and strengths until a run gives the target "
                    "uniaxial compressive strength and Young's modulus (scaling structure "
                    "first, then a Broyden iteration); every run is recorded.")
    p.add_argument("--ucs", type=float, required=True, help="target UCS in MPa")
    p.add_argument("--young", type=float, required=True, help="target Young's modulus in GPa")
    p.add_argument("--tol", type=float, default=0.02, help="relative tolerance (default 0.02)")
    p.add_argument("--max-runs", type=int, default=8, help="at most this many runs (default 8)")
    p.add_argument("--start", type=float, nargs=2, default=(1.0, 1.0),
                   metavar=("MODULI", "STRENGTHS"),
                   help="factors of the first run (default 1 1: the preset as it is)")
    p.add_argument("--preset", choices=PRESETS, default=None, help="default longmaxi-shale")
    p.add_argument("--particles", type=int, default=None, help="number of discs (paper 16884)")
    p.add_argument("--seed", type=int, default=None, help="packing seed (default 1)")
    p.add_argument("--config", default=None, help="TOML scene file on top of the preset")
    p.add_argument("--set", action="append", default=None, metavar="NAME=VALUE",
                   help="override one scene field (repeatable)")
    p.add_argument("--velocity", type=float, default=None, help="platen speed in m/s (each)")
    p.add_argument("--no-joints", action="store_true", default=None,
                   help="no smooth-joint bedding planes")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default all)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--force", action="store_true", help="replace an earlier calibration's files")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Execute ``aekit calibrate``; returns the exit status."""
    from aekit.cli.simulate import scene_from_args
    from dem.calibrate import calibrate

    for name in ("ucs", "young"):
        v = getattr(args, name)
        if not v > 0:
            raise ParameterError(name, v, "the target must be positive")
    out = Path(args.output)
    guard_output([out / n for n in _OUTPUTS], args.force)
    ns = argparse.Namespace(**vars(args))
    ns.sensors, ns.mtm, ns.max_strain = None, None, None
    scene = scene_from_args(ns)
    cal = calibrate(scene, {"ucs": args.ucs * 1e6, "young": args.young * 1e9}, tol=args.tol,
                    start=tuple(args.start), max_runs=args.max_runs,
                    threads=args.threads, progress=not args.quiet,
                    folder=out)
    b = cal.best
    print(f"{'converged' if cal.converged else 'NOT converged'} in {len(cal.trials)} runs "
          f"({cal.info['wall_s_total']:.0f} s): moduli x{cal.factors['moduli']:.4f}, "
          f"strengths x{cal.factors['strengths']:.4f} -> UCS {b.ucs / 1e6:.2f} MPa, "
          f"E {b.young / 1e9:.2f} GPa -> {out}")
    return 0 if cal.converged else 1
