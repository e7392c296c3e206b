"""Options shared by several subcommands: channel filters, the overwrite guard, figure format.

Only argument handling lives here; the work is done by the library.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from aekit.errors import ParameterError

__all__ = ["add_channel_option", "add_force_option", "add_figure_options", "select_channels",
           "guard_output", "forward_warnings"]


def add_channel_option(p: argparse.ArgumentParser, per_catalogue: bool = False) -> None:
    """``--channel`` / ``--sensor``: keep only the rows of these channels (PVBM: sensors a-i)."""
    extra = (" Give NAME=CH to filter only catalogue NAME; a bare CH filters every catalogue "
             "that has a channel column." if per_catalogue else "")
    p.add_argument("--channel", "--sensor", dest="channel", action="append", default=[],
                   metavar="CH", help="keep only the hits of channel/sensor CH (repeat or "
                                      "comma-separate for several; e.g. --sensor d)." + extra)


def add_force_option(p: argparse.ArgumentParser) -> None:
    """``--force``: replace existing output."""
    p.add_argument("--force", action="store_true",
                   help="replace existing output (default: refuse to overwrite)")


def add_figure_options(p: argparse.ArgumentParser) -> None:
    """``--format`` and ``--dpi`` of the figures."""
    from aekit.compare import FIGURE_FORMATS

    p.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                   help="figure file format (default png; the HTML report embeds PNG)")
    p.add_argument("--dpi", type=int, default=110, help="figure resolution (default 110)")


def _split(values: Iterable[str]) -> list[str]:
    return [v.strip() for text in values for v in str(text).split(",") if v.strip()]


def select_channels(cat: Any, channels: Iterable[str], what: str) -> Any:
    """The rows of ``cat`` whose ``channel`` is one of ``channels`` (all rows if none given).

    Raises a ParameterError naming ``what`` when the catalogue has no channel column or no row
    of a requested channel.
    """
    wanted = _split(channels)
    if not wanted:
        return cat
    if "channel" not in cat.columns:
        raise ParameterError("--channel", ",".join(wanted), f"{what} has no channel column")
    have = sorted({str(c) for c in cat["channel"].dropna()})
    missing = [c for c in wanted if c not in have]
    if missing:
        raise ParameterError("--channel", ",".join(missing),
                             f"no hit of that channel in {what} (channels: {', '.join(have)})")
    out = cat[cat["channel"].astype(str).isin(wanted)].reset_index(drop=True)
    out.attrs = dict(cat.attrs)
    out.attrs["channels_selected"] = wanted
    return out


def guard_output(paths: Iterable[Path], force: bool, option: str = "--output") -> None:
    """Refuse to overwrite existing files unless ``force`` (ParameterError naming the first)."""
    if force:
        return
    existing = [p for p in paths if p.exists()]
    if existing:
        raise ParameterError(option, str(existing[0]),
                             f"{existing[0].name} exists; give --force to replace it (or "
                             "choose another output)")


def forward_warnings(command: str, func: Callable[[], Any],
                     shown: list[str] | None = None) -> Any:
    """Run ``func``; print every warning it emits as one line ``aekit CMD: warning: ...``.

    The texts printed are appended to ``shown`` when it is given (so that a command does not
    repeat a reason the library already gave)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = func()
    seen: set[str] = set()
    for w in caught:
        text = " ".join(str(w.message).split())
        if text not in seen:
            seen.add(text)
            print(f"aekit {command}: warning: {text}", file=sys.stderr)
            if shown is not None:
                shown.append(text)
    return result
