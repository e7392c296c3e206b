"""Every benchmark script still runs (issue 11): each one's ``--smoke`` mode, in a subprocess.

The smoke modes run every case of a script at a tiny size and write nothing into the project
(temporary folders only). They time nothing worth quoting: they keep the scripts from rotting
between the hand-run measurements in docs/performance.md. A script whose own consistency check
fails (e.g. b-values against tests/naive_bvalue.py, crack counts of the recording variants) exits
non-zero, so that fails here too.

``benchmarks/bench_detect.py`` is not listed: it has no smoke mode yet (its ``--quick`` still
times 1e7 samples); its owner adds one.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ["bench_bvalue.py", "bench_dem.py", "pvbm_sensors.py", "speed_error_bvalue.py",
           "speed_error_dem.py", "speed_error_detect.py", "stability_long.py"]


def test_every_benchmark_script_is_listed():
    found = {p.name for p in (ROOT / "benchmarks").glob("*.py") if not p.name.startswith("_")}
    assert found - {"bench_detect.py"} == set(SCRIPTS)


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_smoke(script, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "AEKIT_CACHE": str(tmp_path / "cache"),
           "MPLBACKEND": "Agg"}
    before = {p for p in ROOT.rglob("*") if ".git" not in p.parts and "__pycache__" not in
              p.parts and ".pytest_cache" not in p.parts}
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--smoke"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, (res.stdout[-3000:], res.stderr[-3000:])
    assert res.stdout.strip()
    after = {p for p in ROOT.rglob("*") if ".git" not in p.parts and "__pycache__" not in
             p.parts and ".pytest_cache" not in p.parts}
    assert after == before, sorted(map(str, after - before))  # nothing written into the project
