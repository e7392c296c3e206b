"""``aekit compare``: compare catalogues side by side and write a report folder.

Example::

    aekit compare lab.parquet pvbm.parquet mtm.parquet --names lab pvbm mtm \\
        --curve lab=load.csv --curve pvbm=history.csv --curve mtm=history.csv -o report/

writes ``report/report.md`` and the self-contained ``report/report.html`` with the figures (PNG,
each beside its CSV data), ``metrics.csv`` and ``pairs.csv`` (see :func:`aekit.compare.compare`).
A DEM run folder's ``history.csv`` is a curve as it is (``--curve pvbm=run/history.csv``); a
``pvbm_hits`` file holds all nine sensors, ``--sensor d`` keeps one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aekit.cli._options import (
    add_channel_option,
    add_figure_options,
    add_force_option,
    guard_output,
    select_channels,
)
from aekit.errors import ParameterError

__all__ = ["register", "run"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``compare`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "compare", help="compare AE catalogues side by side (figures, metrics, report)",
        description="Compare AE catalogues (lab hits, PVBM hits, MTM events) on a common strain "
                    "or time axis; write PNG figures with their CSV data, metrics.csv, "
                    "pairs.csv and report.md into a folder.")
    p.add_argument("catalogues", nargs="+", metavar="CATALOGUE",
                   help="catalogue files (.parquet or .csv written by aekit)")
    p.add_argument("--names", nargs="+", metavar="NAME",
                   help="one name per catalogue (default: the file names without suffix)")
    p.add_argument("--curve", action="append", default=[], metavar="NAME=FILE",
                   help="stress-strain history of catalogue NAME: CSV (or Parquet) with columns "
                        "time [s], stress [Pa] and optionally strain [-]; units may be given in "
                        "the header, e.g. 'stress [MPa]'. Repeat for several catalogues.")
    p.add_argument("--x", choices=("strain", "time", "normalised"), default="strain",
                   help="common axis (default strain; 'normalised': peak stress = 1)")
    p.add_argument("--reference", metavar="NAME", help="catalogue the *_to_ref metrics compare "
                                                       "against (default: the first)")
    p.add_argument("--bins", type=int, default=50, help="histogram bins (default 50)")
    p.add_argument("--window", type=int, default=50,
                   help="hits per b-value window (default 50)")
    p.add_argument("--step", type=int, default=None,
                   help="hits between b-value windows (default window // 5)")
    p.add_argument("--stage-fraction", type=float, default=0.7,
                   help="end of the pre-peak stage as a fraction of the peak position "
                        "(default 0.7)")
    p.add_argument("--post-peak", type=float, default=0.05,
                   help="post-peak part of the peak stage, fraction of the peak position "
                        "(default 0.05)")
    p.add_argument("--no-bvalue", action="store_true", help="skip the b-values")
    add_channel_option(p, per_catalogue=True)
    add_figure_options(p)
    p.add_argument("--no-html", action="store_true", help="skip report.html")
    p.add_argument("-o", "--output", required=True, metavar="FOLDER",
                   help="report folder (created if needed)")
    add_force_option(p)
    p.set_defaults(func=run)
    return p


#: Files of a report folder: an existing folder holding one of them is not overwritten
#: without --force.
REPORT_FILES = ("report.md", "report.html", "metrics.csv", "pairs.csv")


def _channel_filters(specs: list[str], names: list[str]) -> dict[str | None, list[str]]:
    """``--channel`` values -> {catalogue name or None (all): channels}."""
    out: dict[str | None, list[str]] = {}
    for spec in specs:
        name, sep, ch = spec.partition("=")
        key: str | None = name if sep else None
        if sep and name not in names:
            raise ParameterError("--channel", spec, f"no catalogue named {name!r} (names: "
                                                    f"{', '.join(names)})")
        out.setdefault(key, []).append(ch if sep else spec)
    return out


def _filtered(cat, name: str, filters: dict[str | None, list[str]], path: Path):
    if name in filters:
        return select_channels(cat, filters[name], f"{name} ({path})")
    if None in filters and "channel" in cat.columns:
        return select_channels(cat, filters[None], f"{name} ({path})")
    return cat


def run(args: argparse.Namespace) -> int:
    """Run ``aekit compare`` with parsed arguments; returns the exit status."""
    from aekit.catalogue import read_catalogue
    from aekit.compare import compare, read_curve

    files = [Path(f) for f in args.catalogues]
    names = list(args.names) if args.names else [f.stem for f in files]
    if len(names) != len(files):
        raise ParameterError("--names", names, f"give one name per catalogue ({len(files)} "
                                               f"file(s), {len(names)} name(s))")
    if len(set(names)) != len(names):
        raise ParameterError("--names", names, "names must be unique")
    curves = {}
    for spec in args.curve:
        name, sep, path = spec.partition("=")
        if not sep or not name or not path:
            raise ParameterError("--curve", spec, "expected NAME=FILE")
        if name not in names:
            raise ParameterError("--curve", spec, f"no catalogue named {name!r} (names: "
                                                  f"{', '.join(names)})")
        curves[name] = read_curve(Path(path))
    out = Path(args.output)
    guard_output([out / f for f in REPORT_FILES], args.force)
    filters = _channel_filters(args.channel, names)
    raw = {n: read_catalogue(f) for n, f in zip(names, files)}
    if None in filters and not any("channel" in c.columns for c in raw.values()):
        raise ParameterError("--channel", ",".join(filters[None]), "no catalogue has a "
                                                                   "channel column")
    cats = {}
    for n, f in zip(names, files):
        cat = _filtered(raw[n], n, filters, f)
        cat.attrs["files"] = [str(f), *[g for g in cat.files if g != str(f)]]  # for the report
        cats[n] = cat
    comp = compare(cats, curves=curves, x=args.x, reference=args.reference, bins=args.bins,
                   bvalue=not args.no_bvalue, bvalue_window=args.window,
                   bvalue_step=args.step, stage_fraction=args.stage_fraction,
                   post_peak=args.post_peak)
    report = comp.save(out, dpi=args.dpi, format=args.format, html=not args.no_html)
    m = comp.metrics
    for n in comp.names:
        unit = m.loc[n, "energy_unit"] or "-"
        kind = m.loc[n, "energy_kind"] or "unknown kind"
        print(f"{n}: {int(m.loc[n, 'n_total'])} rows, pre-peak {int(m.loc[n, 'n_pre_peak'])}, "
              f"peak stage {int(m.loc[n, 'n_peak_stage'])}, energy "
              f"{m.loc[n, 'energy_total']:.4g} {unit} ({kind})")
    print(f"report: {report}")
    if not args.no_html:
        print(f"html: {report.with_name('report.html')}")
    return 0
