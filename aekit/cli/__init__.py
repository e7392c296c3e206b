"""The ``aekit`` command line: thin subcommands over the public API.

Every subcommand lives in its own module ``aekit.cli.<name>`` with a ``register(subparsers)``
function. Errors that aekit raises on purpose (:class:`aekit.errors.AEKitError`) are printed as one
line on stderr and the process exits with status 2; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aekit.errors import AEKitError

# Order as shown in ``aekit --help``. A module that is missing (a partial install) is skipped.
SUBCOMMANDS = ("demo", "info", "detect", "bvalue", "simulate", "calibrate", "compare", "locate")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    from aekit import __version__

    parser = argparse.ArgumentParser(
        prog="aekit",
        description="Acoustic emission of brittle rock: lab recordings and DEM simulations, "
                    "one pipeline.")
    parser.add_argument("--version", action="version", version=f"aekit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"aekit.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"aekit.cli.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``aekit`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except AEKitError as exc:
        print(f"aekit {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"aekit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
