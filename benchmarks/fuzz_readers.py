"""Fuzz every aekit reader (issue 13): seeded, mutating, truncating and inflating valid files.

Usage (from the project root)::

    python benchmarks/fuzz_readers.py --cases 10000 --seed 13          # the long mode
    python benchmarks/fuzz_readers.py --seed 13 --only 4711 --keep /tmp/f   # reproduce one case
    python benchmarks/fuzz_readers.py --cases 10000 --shard 0 2 &  # half of it, and the
    python benchmarks/fuzz_readers.py --cases 10000 --shard 1 2    # other half
    python benchmarks/fuzz_readers.py --smoke     # 20 cases into a temporary folder

Each case runs in a worker process under a supervisor (``tests/fuzz/harness.py``): only
``AEKitError`` may escape a reader, no case may take over 10 s or 1 GB, no process may die. The
CI mode is ``tests/fuzz/test_fuzz_readers.py`` (a few hundred cases). Prints the counts per
outcome and per seed format, and every failure with what reproduces it; ``--json`` also writes
them to a file. Exit status 1 if any case failed.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fuzz"))
sys.path.insert(0, str(ROOT))

import harness  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--only", type=int, nargs="*", help="run just these case indices")
    ap.add_argument("--shard", type=int, nargs=2, metavar=("K", "N"),
                    help="run only the cases i with i %% N == K (to spread a campaign over "
                         "processes; the shards' counts add up to the campaign's)")
    ap.add_argument("--keep", metavar="DIR", help="keep seeds and failing case files here")
    ap.add_argument("--json", metavar="FILE", help="write the report as JSON")
    ap.add_argument("--smoke", action="store_true",
                    help="20 cases (shard 0 of 2 of a 40-case campaign), --keep and --json into "
                         "a temporary folder: does the script still run? "
                         "(tests/test_benchmarks_smoke.py)")
    args = ap.parse_args(argv)
    if args.smoke:
        with tempfile.TemporaryDirectory() as tmp:
            args.cases, args.shard, args.only = 40, [0, 2], None
            args.keep, args.json = str(Path(tmp) / "keep"), str(Path(tmp) / "report.json")
            rc = run(args)
            rep = json.loads(Path(args.json).read_text())
            print(f"smoke: {sum(rep['outcomes'].values())} cases reported in {args.json}")
        return rc
    return run(args)


def run(args: argparse.Namespace) -> int:
    """The campaign that ``args`` (main's options) describe; prints the report, 1 if any failed."""
    if args.keep:
        Path(args.keep).mkdir(parents=True, exist_ok=True)
    only = args.only
    if args.shard:
        k, n = args.shard
        only = [i for i in range(args.cases) if i % n == k]
    rep = harness.campaign(args.cases, args.seed, work=args.keep, only=only,
                           keep=bool(args.keep), progress=sys.stderr.isatty(),
                           log=None if sys.stderr.isatty() else sys.stderr)
    print(f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, "
          f"{platform.node()}, {os.cpu_count()} CPUs, python {platform.python_version()}")
    print(rep.summary())
    if args.json:
        Path(args.json).write_text(json.dumps({
            "seed": rep.seed, "cases": rep.cases, "outcomes": dict(rep.outcomes),
            "by_seed": {k: dict(v) for k, v in rep.by_seed.items()},
            "failures": rep.failures, "seconds": rep.seconds, "max_case_s": rep.max_case_s,
            "max_peak_mb": rep.max_peak_mb}, indent=1, default=str))
    return 1 if rep.failures else 0


if __name__ == "__main__":
    sys.exit(main())
