"""``aekit bvalue``: b-values of a hit catalogue, whole or in sliding windows.

Examples
--------
``aekit bvalue hits.parquet --method lsq --window 50`` prints the table of b-values (one row per
window of 50 hits) and, with ``-o b.csv``, writes it atomically.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from aekit.cli._options import (
    add_channel_option,
    add_force_option,
    forward_warnings,
    guard_output,
    select_channels,
)
from aekit.errors import ParameterError

__all__ = ["register", "run"]


def _mc(text: str) -> float | str | None:
    if text in ("maxc", "bstab", "ks"):
        return text
    if text in ("min", "none", "None"):
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid mc {text!r}: a magnitude, 'min', 'maxc', 'bstab' or 'ks'") from None


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``bvalue`` subcommand to an argparse ``subparsers`` object."""
    from aekit.stats.bvalue import METHODS, UNCERTAINTIES, WINDOW_BY

    p = subparsers.add_parser(
        "bvalue", help="Gutenberg-Richter b-values of a hit catalogue",
        description="b-values of a catalogue (Parquet or CSV with a 'magnitude' or "
                    "'amplitude_db' column), whole or in sliding windows. Magnitudes are "
                    "A_dB/20, so b is on that scale (b_dB = b/20).")
    p.add_argument("catalogue", help="hit/event catalogue (.parquet or .csv)")
    p.add_argument("--method", choices=METHODS, default="mle",
                   help="estimator (default mle: Tinti-Mulargia; lsq: the source paper's "
                        "least squares)")
    p.add_argument("--window", type=_number, default=None,
                   help="window: number of hits (--by hits) or width in time/step/strain; "
                        "default the whole catalogue")
    p.add_argument("--stride", "--step", dest="step", type=_number, default=None,
                   help="stride between windows (default 1 hit; the window width otherwise); --step is an alias")
    p.add_argument("--by", choices=WINDOW_BY, default="hits", help="window unit")
    p.add_argument("--mc", type=_mc, default=None,
                   help="completeness magnitude, or min (default), maxc, bstab, ks")
    p.add_argument("--mc-per-window", action="store_true",
                   help="estimate Mc in every window (with --mc min or maxc)")
    p.add_argument("--mc-correction", type=_number, default=0.2,
                   help="maxc correction added to the mode (default 0.2)")
    p.add_argument("--delta-m", type=_number, default=None,
                   help="magnitude bin width (0: continuous; default inferred, 0.05 for dB)")
    p.add_argument("--uncertainty", choices=UNCERTAINTIES, default=None,
                   help="b_std estimate (default depends on the method)")
    p.add_argument("--dmc", type=_number, default=None, help="b-positive difference threshold")
    p.add_argument("--mmax", type=_number, default=None, help="lsq: top of the fitted range")
    p.add_argument("--lsq-bins", choices=("all", "occupied"), default="all",
                   help="lsq: fit every bin up to mmax, or only occupied bins")
    p.add_argument("--fmd-bin", type=_number, default=None,
                   help="lsq: magnitude interval (required for continuous magnitudes)")
    p.add_argument("--saturation-db", type=_number, default=None,
                   help="censored: saturation amplitude in dB (e.g. 100)")
    p.add_argument("--alpha", type=_number, nargs=2, default=(1.0, 1.0),
                   metavar=("ALPHA1", "ALPHA2"), help="ib: alpha1 alpha2 (default 1 1)")
    p.add_argument("--unbiased", action="store_true", help="(n-1)/n small-sample correction")
    p.add_argument("--n-boot", type=int, default=200, help="bootstrap resamples")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    add_channel_option(p)
    p.add_argument("-o", "--output", default=None, help="write the table here (.csv or .parquet)")
    add_force_option(p)
    p.add_argument("--quiet", action="store_true", help="do not print the table")
    p.set_defaults(func=run)
    return p


def _read(path: Path) -> pd.DataFrame:
    from aekit.catalogue import read_catalogue

    return read_catalogue(path)


def _write(table: pd.DataFrame, path: Path) -> None:
    from aekit.utils import atomic_write

    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet", ".pq"):
        raise ParameterError("output", str(path), "write the table as .csv or .parquet")
    with atomic_write(path) as tmp:
        if suffix == ".csv":
            table.to_csv(tmp, index=False, float_format="%.17g")
        else:
            out = table.copy()
            out.attrs = {}
            out.to_parquet(tmp, index=False)


def _empty_reason(table: pd.DataFrame, cat: pd.DataFrame, window: float | None,
                  by: str) -> str:
    """Why the table has no b-value at all ("" when it has one)."""
    if len(table) and "b" in table.columns and table["b"].notna().any():
        return ""
    if not len(table):
        if window is not None and by == "hits":
            return (f"empty table: the catalogue has {len(cat)} row(s), fewer than one window "
                    f"of {window} hits")
        if window is not None and by in cat.columns and len(cat):
            span = pd.to_numeric(cat[by], errors="coerce")
            return (f"empty table: no window of {window:g} in {by} fits the catalogue's "
                    f"{by} range {span.min():.6g} to {span.max():.6g}")
        return f"empty table: the catalogue has {len(cat)} row(s)"
    reasons = sorted({str(r) for r in table.get("reason", pd.Series(dtype=str)) if str(r)})
    return "no window gave a b-value" + (f" ({'; '.join(reasons[:3])})" if reasons else "")


def run(args: argparse.Namespace) -> int:
    """Run ``aekit bvalue`` with parsed arguments; returns the exit status."""
    from aekit.stats import bvalue

    path = Path(args.catalogue)
    if args.output:
        guard_output([Path(args.output)], args.force)
    cat = select_channels(_read(path), args.channel, str(path))
    step = args.step
    if step is None:
        step = 1 if args.by == "hits" or args.window is None else args.window
    window = args.window
    if window is not None and args.by == "hits":
        if window != int(window):
            raise ParameterError("window", window, "a window of hits is an integer")
        window = int(window)
        if step != int(step):
            raise ParameterError("stride", step, "a stride of hits is an integer")
        step = int(step)
    shown: list[str] = []
    table = forward_warnings("bvalue", lambda: bvalue(
                   cat, method=args.method, window=window, stride=step, by=args.by, mc=args.mc,
                   delta_m=args.delta_m, uncertainty=args.uncertainty, dmc=args.dmc,
                   mmax=args.mmax, lsq_bins=args.lsq_bins, fmd_bin=args.fmd_bin,
                   saturation_db=args.saturation_db, alpha1=args.alpha[0],
                   alpha2=args.alpha[1], unbiased=args.unbiased, n_boot=args.n_boot,
                   seed=args.seed, mc_per_window=args.mc_per_window,
                   mc_options={"correction": args.mc_correction} if args.mc == "maxc" else None),
        shown)
    why = _empty_reason(table, cat, window, args.by)
    if why and not len(table) and any("window" in t for t in shown):
        why = ""  # the library has said why already (a window longer than the catalogue)
    if why:
        print(f"aekit bvalue: warning: {why}", file=sys.stderr)
    if not args.quiet:
        a = table.attrs
        mc_text = f"{a['mc']:.6g}" if isinstance(a["mc"], float) else str(a["mc"])
        chans = f" channels={','.join(cat.attrs['channels_selected'])}" \
            if cat.attrs.get("channels_selected") else ""
        print(f"# aekit bvalue {path.name}: method={a['method']} delta_m={a['delta_m']:g} "
              f"mc={mc_text} window={a['window']} by={a['by']} "
              f"uncertainty={a['uncertainty']} windows={len(table)} rows={len(cat)}{chans}")
        with pd.option_context("display.max_rows", 20, "display.width", 120):
            print(table.to_string(max_rows=20, float_format=lambda v: f"{v:.6g}"))
    if args.output:
        _write(table, Path(args.output))
        if not args.quiet:
            print(f"# written to {args.output}", file=sys.stderr)
    return 0
