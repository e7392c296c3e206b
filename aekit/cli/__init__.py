"""The ``aekit`` command line: thin subcommands over the public API.

Every subcommand lives in its own module ``aekit.cli.<name>`` with a ``register(subparsers)``
function. Errors that aekit raises on purpose (:class:`aekit.errors.AEKitError`) are printed as one
line on stderr and the process exits with status 2; Ctrl-C exits with 130.

The ``-o/--output`` of every subcommand is checked before any work is done
(:func:`aekit.utils.check_writable`): an output in a read-only folder, under a parent that is a
file, or of the wrong kind (a folder where a file is expected) ends at once with one line and
status 2. Missing folders above the output are created, and the command says so on stderr
(``note: creating folder ...``) before it starts.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aekit.errors import AEKitError
from aekit.utils import check_writable

# Order as shown in ``aekit --help``. A module that is missing (a partial install) is skipped.
SUBCOMMANDS = ("demo", "info", "detect", "bvalue", "simulate", "calibrate", "compare", "locate",
               "batch", "sweep")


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
        _check_output(parser, args)
        return int(args.func(args) or 0)
    except AEKitError as exc:
        print(f"aekit {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"aekit {args.command}: interrupted", file=sys.stderr)
        return 130


def _output_is_folder(parser: argparse.ArgumentParser, command: str) -> bool:
    """Whether the subcommand's ``-o/--output`` names a folder (its help or metavar says so)."""
    def find(p: argparse.ArgumentParser) -> bool | None:
        for a in p._actions:
            if a.dest == "output":
                text = f"{a.metavar or ''} {a.help or ''}".lower()
                return "folder" in text or "directory" in text
            if isinstance(a, argparse._SubParsersAction):  # e.g. ``aekit batch detect``
                for sub in a.choices.values():
                    found = find(sub)
                    if found is not None:
                        return found
        return None

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            return bool(find(action.choices[command]))
    return False


def _check_output(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    out = getattr(args, "output", None)
    if not out or str(out) == "-":
        return
    for folder in check_writable(out, folder=_output_is_folder(parser, args.command)):
        print(f"aekit {args.command}: note: creating folder {folder}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
