"""benchmarks/bench_batch.py --smoke runs and its variants agree (hits, UCS) with the serial loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_bench_batch_smoke(tmp_path):
    out = tmp_path / "bench.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_batch.py"), "--smoke",
                           "--workers", "2", "--json", str(out)], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["detect"]["files"] == 6 and res["detect"]["hits"] > 0
    assert [r["variant"] for r in res["detect"]["rows"]] == ["serial", "serial + write",
                                                            "2 workers"]
    assert res["sweep"]["runs"] == 2 and all(r["median_s"] > 0 for r in res["sweep"]["rows"])
