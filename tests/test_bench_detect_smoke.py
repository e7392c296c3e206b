"""benchmarks/bench_detect.py --smoke runs every table at tiny sizes (no figures are checked:
timings are never asserted; this only keeps the script working)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_bench_detect_smoke(tmp_path, capsys, monkeypatch):
    pytest.importorskip("obspy")
    pytest.importorskip("vallenae")
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    sys.modules.pop("bench_detect", None)
    import bench_detect

    out = tmp_path / "b.json"
    assert bench_detect.main(["--smoke", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["clock"] == "cpu"
    assert res["dense"]["cover"] > 0.5                     # a dense case: hits cover > 50 %
    for table in ("speed", "dense", "short", "streaming"):
        t = res[table]["times"]
        assert any(k.startswith("np.max") for k in t), table   # the read bound, same run
        assert all(v >= 0 for v in t.values())
    assert res["short"]["traces"] >= 100
    text = capsys.readouterr().out
    assert "2. dense" in text and "3. many short traces" in text
