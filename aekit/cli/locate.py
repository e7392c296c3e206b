"""``aekit locate``: locate AE events from a hit catalogue and a sensor layout.

Examples
--------
``aekit locate hits.parquet --sensors plate.toml --velocity 5200 -o events.parquet --figure``
reads the hits (a catalogue written by ``aekit detect``, or a lab file with hits such as a Vallen
pridb), the sensor positions and outline from the TOML file (see
:mod:`aekit.locate.geometry`), associates hits into events, locates them and writes the event
catalogue atomically (``--figure``: a PNG beside it). ``--picker aic --waveforms rec.tradb``
re-picks arrivals on the waveforms first.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aekit.errors import FormatError, ParameterError

__all__ = ["register", "run"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``locate`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "locate", help="locate AE events (2D/3D) from hit arrival times",
        description="Associate hits of different channels into events and locate them "
                    "(grid search + Geiger least squares) with residual, standard errors and "
                    "an error ellipse; events outside the specimen outline are flagged.")
    p.add_argument("hits", metavar="HITS", help="hit catalogue (.parquet/.csv) or a lab file")
    p.add_argument("--sensors", default=None,
                   help="layout TOML ([sensors], optional [outline] and [velocity]); default: "
                        "the positions stored in the --waveforms traces")
    p.add_argument("--velocity", type=float, default=None,
                   help="wave speed in m/s (along the bedding with --v-normal)")
    p.add_argument("--v-normal", type=float, default=None,
                   help="speed across the bedding (m/s): transversely isotropic velocity")
    p.add_argument("--normal", type=float, nargs="+", default=None,
                   help="bedding normal (default: the last axis)")
    p.add_argument("--method", choices=("geiger", "grid"), default="geiger")
    p.add_argument("--window", default=None,
                   help="association window, e.g. 30us (default aperture / v_min)")
    p.add_argument("--min-hits", type=int, default=None,
                   help="channels per event (default dim + 2)")
    p.add_argument("--pick-error", default=None,
                   help="arrival-time standard error, e.g. 0.2us (default: from residuals)")
    p.add_argument("--grid-step", type=float, default=None, help="grid spacing in m")
    p.add_argument("--picker", choices=("aic", "hinkley", "threshold"), default=None,
                   help="re-pick arrivals on the waveforms")
    p.add_argument("--waveforms", default=None, help="waveform file for --picker")
    p.add_argument("--mtm", default=None, help="MTM event catalogue to draw in the figure")
    p.add_argument("--figure", action="store_true", help="write a PNG beside the output")
    p.add_argument("--hits-output", default=None,
                   help="also write the hits with their event ids (.parquet/.csv)")
    p.add_argument("--quiet", action="store_true", help="no summary line")
    p.add_argument("-o", "--output", required=True, help="event catalogue (.parquet or .csv)")
    p.set_defaults(func=run)
    return p


def _seconds(value: str | None, name: str) -> float | None:
    from aekit.hits.features import parse_time

    if value is None:
        return None
    # parse_time rounds to whole samples: use a 1 THz grid so that any physical time survives
    sec, _ = parse_time(value, name, 1e12)
    if not sec > 0:
        raise ParameterError(name, value, "must be a positive time")
    return sec


def run(args: argparse.Namespace) -> int:
    """Run ``aekit locate``; returns the exit status."""
    from aekit.catalogue import Catalogue, read_catalogue
    from aekit.core import Stream
    from aekit.io import read
    from aekit.locate import SensorArray, Velocity, locate, plot_locations, read_setup

    out = Path(args.output)
    for name, path in (("--output", out), ("--hits-output", args.hits_output)):
        if path is not None and Path(path).suffix.lower() not in (".parquet", ".pq", ".csv"):
            raise ParameterError(name, str(path), "must end in .parquet or .csv")
    src = Path(args.hits)
    if src.suffix.lower() in (".parquet", ".pq", ".csv"):
        hits = read_catalogue(src)
    else:
        hits = read(src)
        if not isinstance(hits, Catalogue):
            raise FormatError(src, f"holds {type(hits).__name__}, not hits")
    waves = None
    if args.waveforms is not None:
        waves = read(args.waveforms)
        if not isinstance(waves, Stream):
            raise FormatError(args.waveforms, "holds no waveforms")
    if args.picker is not None and waves is None and "waveform" not in hits.columns:
        raise ParameterError("--picker", args.picker, "needs --waveforms")
    vel_file = None
    if args.sensors is not None:
        arr, vel_file = read_setup(args.sensors)
    elif waves is not None:
        arr = SensorArray.from_stream(waves)
    else:
        raise ParameterError("--sensors", None, "give a layout TOML (or waveforms with positions)")
    if args.velocity is not None:
        vel = Velocity(args.velocity, args.v_normal,
                       None if args.normal is None else tuple(args.normal))
    elif vel_file is not None:
        vel = vel_file
    else:
        raise ParameterError("--velocity", None, "give a speed (m/s) here or in the TOML")
    events, assoc = locate(hits, arr, vel, method=args.method,
                           window=_seconds(args.window, "--window"), min_hits=args.min_hits,
                           pick_error=_seconds(args.pick_error, "--pick-error"),
                           grid_step=args.grid_step, picker=args.picker, waveforms=waves,
                           return_hits=True, progress=not args.quiet)
    events.write(out)
    if args.hits_output is not None:
        keep = [c for c in assoc.columns if c != "waveform"]
        assoc[keep].write(args.hits_output)
    if args.figure:
        mtm = read_catalogue(args.mtm) if args.mtm else None
        plot_locations(events, arr, out.with_suffix(".png"), mtm=mtm,
                       title=f"{len(events)} events, {arr.dim}D, v = {vel.v:g} m/s")
    if not args.quiet:
        n_out = int(events["outside"].sum()) if len(events) else 0
        print(f"aekit locate: {len(events)} events from {len(hits)} hits "
              f"({events.settings['location']['n_unassociated']} unassociated, {n_out} outside "
              f"the outline) -> {out}", file=sys.stderr)
    return 0
