"""Catalogue schema, metadata and Parquet/CSV round trips."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aekit.catalogue import COLUMNS, Catalogue, make_catalogue, read_catalogue
from aekit.errors import FormatError, ParameterError

SCHEMA = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "catalogue-schema.md"


def _sample() -> Catalogue:
    rng = np.random.default_rng(0)
    n = 7
    return make_catalogue(
        {
            "time": rng.uniform(0, 1, n),
            "step": np.arange(n) * 1000,
            "channel": [str(i % 3) for i in range(n)],
            "amplitude": rng.uniform(1e-4, 1e-2, n),
            "amplitude_db": rng.uniform(40, 80, n),
            "counts": rng.integers(1, 100, n),
            "energy": np.r_[rng.uniform(1, 1e6, n - 1), np.nan],
            "source_type": ["shear"] * n,
            "trai": np.arange(n),
        },
        source="lab-hardware",
        units={"amplitude": "V", "energy": "eu"},
        settings={"1": {"threshold": 1.0047e-4, "ddt": 2.5e-4}, "nan_value": float("nan")},
        files=["/data/sample.pridb"],
    )


def test_columns_match_the_reference_schema():
    if not SCHEMA.is_file():
        pytest.skip(f"schema reference absent at {SCHEMA}")
    names = re.findall(r"^\| `([a-z_0-9]+)`(?:, `([a-z_0-9]+)`)? \|", SCHEMA.read_text(), re.M)
    documented = [n for pair in names for n in pair if n]
    assert documented, "parsed no column from the schema"
    assert set(documented) <= set(COLUMNS)


def test_make_catalogue_orders_and_types():
    cat = _sample()
    assert list(cat.columns)[:3] == ["time", "step", "channel"]
    assert list(cat.columns)[-1] == "trai"
    assert str(cat["step"].dtype) == "Int64" and str(cat["channel"].dtype) == "string"
    assert cat.unit_of("energy") == "eu" and cat.unit_of("rise_time") == "s"
    with pytest.raises(ParameterError, match="source"):
        make_catalogue({}, source="lab")
    with pytest.raises(ParameterError, match="counts"):
        make_catalogue({"counts": [1.5]}, source="detected")


@pytest.mark.parametrize("ext", ["parquet", "csv"])
def test_round_trip_keeps_dtypes_values_and_metadata(tmp_path, ext):
    cat = _sample()
    path = cat.write(tmp_path / f"hits.{ext}")
    back = read_catalogue(path)
    assert isinstance(back, Catalogue)
    assert dict(back.dtypes) == dict(cat.dtypes)
    pd.testing.assert_frame_equal(pd.DataFrame(back), pd.DataFrame(cat), check_exact=True)
    assert back.source == "lab-hardware"
    assert back.units == {"amplitude": "V", "energy": "eu"}
    assert back.settings["1"] == {"threshold": 1.0047e-4, "ddt": 2.5e-4}
    assert np.isnan(back.settings["nan_value"])
    assert back.files == ["/data/sample.pridb"]
    assert back.energy_kind == "electrical"
    # no temp files left behind; a CSV has its metadata sidecar beside it
    expected = {f"hits.{ext}"} | ({"hits.csv.json"} if ext == "csv" else set())
    assert {p.name for p in tmp_path.iterdir()} == expected


def test_empty_catalogue_round_trip(tmp_path):
    cat = make_catalogue({c: pd.Series([], dtype=COLUMNS[c].dtype) for c in ("time", "step")},
                         source="mtm")
    back = read_catalogue(cat.write(tmp_path / "e.parquet"))
    assert len(back) == 0 and back.source == "mtm" and str(back["step"].dtype) == "Int64"


def test_bad_files_raise_format_error(tmp_path):
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"PAR1 definitely not parquet")
    with pytest.raises(FormatError, match="bad.parquet"):
        read_catalogue(bad)
    with pytest.raises(FormatError, match="no such file"):
        read_catalogue(tmp_path / "missing.csv")
    with pytest.raises(FormatError, match="unknown catalogue format"):
        (tmp_path / "x.txt").write_text("a")
        read_catalogue(tmp_path / "x.txt")


def test_failed_write_leaves_old_file(tmp_path, monkeypatch):
    cat = _sample()
    path = cat.write(tmp_path / "h.csv")
    before = path.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_csv", boom)
    with pytest.raises(RuntimeError):
        cat.write(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.csv", "h.csv.json"]


def test_csv_is_plain_for_other_tools(tmp_path):
    """pandas.read_csv / a spreadsheet see the columns and rows, nothing else."""
    import csv

    cat = _sample()
    path = cat.write(tmp_path / "hits.csv")
    text = path.read_text()
    assert not text.startswith("#") and text.splitlines()[0] == ",".join(cat.columns)
    plain = pd.read_csv(path)
    assert list(plain.columns) == list(cat.columns) and len(plain) == len(cat)
    np.testing.assert_array_equal(plain["time"].to_numpy(), cat["time"].to_numpy())
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == len(cat) + 1 and all(len(r) == len(cat.columns) for r in rows)


def test_legacy_csv_with_a_comment_line_still_reads(tmp_path):
    import json

    cat = _sample()
    path = tmp_path / "old.csv"
    meta = json.loads(cat._meta_json())
    with open(path, "w", newline="") as fh:
        fh.write("# aekit-catalogue " + json.dumps(meta) + "\n")
        pd.DataFrame(cat).to_csv(fh, index=False, float_format="%.17g")
    back = read_catalogue(path)
    pd.testing.assert_frame_equal(pd.DataFrame(back), pd.DataFrame(cat), check_exact=True)
    assert back.units == cat.units and back.source == "lab-hardware"


@pytest.mark.parametrize("source, units, kind", [
    ("lab-hardware", {"energy": "J"}, "electrical"),   # AEwin ABS-ENERGY, in J
    ("pvbm", {"energy": "J"}, "kinetic"),
    ("mtm", {"energy": "J"}, "radiated"),
    ("detected", {"amplitude": "V", "energy": "eu"}, "electrical"),
    ("detected", {"amplitude": "m/s"}, "signal"),
    ("detected", {}, None),
])
def test_every_catalogue_energy_has_a_kind(source, units, kind):
    from aekit.catalogue import ENERGY_KINDS

    cat = make_catalogue({"energy": [1.0]}, source=source, units=units)
    assert cat.energy_kind == kind and (kind is None or kind in ENERGY_KINDS)
    assert make_catalogue({}, source="detected", energy_kind="kinetic").energy_kind == "kinetic"
    with pytest.raises(ParameterError, match="energy_kind"):
        make_catalogue({}, source="mtm", energy_kind="thermal")


def test_object_columns_are_refused_not_mangled(tmp_path):
    cat = _sample()
    cat["waveform"] = [object() for _ in range(len(cat))]
    for ext in ("parquet", "csv"):
        with pytest.raises(ParameterError, match="waveform"):
            cat.write(tmp_path / f"w.{ext}")
    assert not list(tmp_path.iterdir())
