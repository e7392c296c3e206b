"""``aekit batch detect``: hit detection over many recordings on dask.distributed.

Examples
--------
``aekit batch detect campaign/ -o hits/ --threshold 45dB --hdt 800us --workers 4`` detects every
file of ``campaign/`` (or a quoted glob, ``'campaign/*.tradb'``) on a LocalCluster of 4 worker
processes, one Parquet part per file in ``hits/parts/``, all hits in ``hits/catalogue.parquet``
and the files that failed in ``hits/errors.parquet``. ``--scheduler tcp://host:8786`` runs on
an existing dask cluster. Running it again skips the files whose part is current.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run_detect"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``batch`` subcommand (with ``batch detect``) to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "batch", help="batch work on dask.distributed (many files at once)",
        description="Batch work over many inputs on dask.distributed: a LocalCluster of "
                    "single-threaded worker processes by default, or --scheduler ADDRESS.")
    sub = p.add_subparsers(dest="batch_command", metavar="WHAT")
    d = sub.add_parser(
        "detect", help="detect hits in every file of a folder or glob",
        description="AEwin-like hit detection in many waveform files in parallel; one Parquet "
                    "part per input (with its path and sha256), one catalogue, an errors "
                    "table; a re-run skips inputs whose part is current.")
    d.add_argument("inputs", nargs="+", metavar="DIR/GLOB",
                   help="folder(s), file(s) or quoted glob pattern(s)")
    d.add_argument("-o", "--output", required=True, help="output folder")
    d.add_argument("--threshold", required=True, help="e.g. 45dB, 100uV, 0.05")
    d.add_argument("--hdt", required=True, help="hit definition time, e.g. 800us")
    d.add_argument("--pdt", default=None, help="peak definition time (default: none)")
    d.add_argument("--hlt", default="0", help="hit lockout time, default 0")
    d.add_argument("--max-duration", default=None, help="longest hit, e.g. 100ms")
    d.add_argument("--hlt-origin", choices=("hdt", "last"), default="hdt")
    d.add_argument("--energy-scale", type=float, default=None)
    d.add_argument("--energy-unit", default=None)
    d.add_argument("--mask-nonfinite", action="store_true")
    d.add_argument("--no-spectra", action="store_true")
    d.add_argument("--sampling-rate", type=float, default=None,
                   help="sampling rate in Hz, for formats that store none (.npy, .csv)")
    d.add_argument("--units", default=None, help="units of the samples, for .npy/.csv (e.g. V)")
    d.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes, one thread each (default: all cores)")
    d.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    d.add_argument("--split-samples", type=int, default=None,
                   help="cut traces longer than this into exact pieces (default 50e6 samples)")
    d.add_argument("--strict", action="store_true", help="stop at the first failing file")
    d.add_argument("--redo", action="store_true", help="redo every file, even current ones")
    d.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    d.set_defaults(func=run_detect)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    return p


def run_detect(args: argparse.Namespace) -> int:
    """Run ``aekit batch detect``; returns the exit status (1 if some file failed)."""
    from aekit.batch import DEFAULT_SPLIT, detect

    res = detect(args.inputs, args.threshold, output=args.output, hdt=args.hdt, pdt=args.pdt,
                 hlt=args.hlt, max_duration=args.max_duration, hlt_origin=args.hlt_origin,
                 energy_scale=args.energy_scale, energy_unit=args.energy_unit,
                 mask_nonfinite=args.mask_nonfinite, spectra=not args.no_spectra,
                 sampling_rate=args.sampling_rate, units=args.units, workers=args.workers,
                 scheduler=args.scheduler, strict=args.strict, resume=not args.redo,
                 split_samples=args.split_samples or DEFAULT_SPLIT, progress=not args.quiet)
    if not args.quiet:
        print(f"{res.n_inputs} file(s): {res.n_detected} detected, {res.n_skipped} current, "
              f"{res.n_failed} failed; {res.n_hits} new hits in {res.wall_seconds:.1f} s "
              f"-> {res.catalogue_path}", file=sys.stderr)
        if res.n_failed:
            print(f"failures: {res.output / 'errors.parquet'}", file=sys.stderr)
    return 1 if res.n_failed else 0
