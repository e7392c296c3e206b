"""The README's command-line path on files only: simulate -> detect -> bvalue -> compare.

Every step is the real ``aekit`` command reading what the step before wrote (CSV and Parquet);
the comparison's numbers are then recomputed here from those files with plain pandas/numpy/scipy
(``np.interp`` of the strain from the history, the stage counts, the energy sums, the onset, the
KS distance), and the b-value against the naive least-squares fit of ``tests/naive_bvalue.py``.
"""

from __future__ import annotations

import math

import naive_bvalue as nv
import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from aekit.cli import main

SENSOR = "d"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """``aekit simulate`` on a small, fast specimen (as tests/test_dem_cli.py runs it)."""
    out = tmp_path_factory.mktemp("pipeline") / "run"
    rc = main(["simulate", "--particles", "300", "--sensors", "paper", "--mtm",
               "--velocity", "0.5", "--quiet", "-o", str(out)])
    assert rc == 0
    return out


def _read_plain(path):
    """A catalogue file read by a tool that knows nothing of aekit."""
    return pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_simulate_detect_bvalue_compare_on_files(run, tmp_path, fmt, capsys):
    hits_file = tmp_path / f"hits.{fmt}"
    # PVBM detection on the sensor traces with the paper's settings (threshold 0.05 m/s,
    # HDT 20 steps, max duration 40 steps)
    assert main(["detect", str(run / "sensors.npz"), "--threshold", "0.05m/s", "--hdt", "20 steps",
                 "--max-duration", "40 steps", "--quiet", "-o", str(hits_file)]) == 0
    hits = _read_plain(hits_file)
    assert {"time", "channel", "amplitude_db", "energy"} <= set(hits.columns)
    d = hits[hits["channel"].astype(str) == SENSOR].sort_values("time", kind="stable")
    assert len(d) >= 10, "too few hits on the sensor for a comparison"

    # history as the run folder wrote it (CSV, with stress_top etc.) or converted to Parquet
    history = pd.read_csv(run / "history.csv")
    curve = run / "history.csv"
    if fmt == "parquet":
        curve = tmp_path / "history.parquet"
        history.to_parquet(curve)

    # b-value of the sensor's hits, whole catalogue, least squares on 0.05 magnitude bins
    mags = d["amplitude_db"].to_numpy(float) / 20
    mc = float(np.floor(mags.min() * 20) / 20)
    b_file = tmp_path / f"b.{fmt}"
    assert main(["bvalue", str(hits_file), "--sensor", SENSOR, "--method", "lsq",
                 "--delta-m", "0", "--fmd-bin", "0.05", "--mc", str(mc), "--quiet",
                 "-o", str(b_file)]) == 0
    b = _read_plain(b_file)
    assert len(b) == 1 and int(b["n"].iloc[0]) == len(d)
    assert float(b["b"].iloc[0]) == pytest.approx(nv.lsq(mags, mc, 0.0, fmd_bin=0.05)[0],
                                                  rel=1e-9)

    out = tmp_path / "report"
    argv = ["compare", str(hits_file), str(run / "mtm_events.parquet"), "--names", "pvbm",
            "mtm", "--sensor", f"pvbm={SENSOR}", "--curve", f"pvbm={curve}",
            "--curve", f"mtm={curve}", "--x", "strain", "--no-bvalue", "-o", str(out)]
    assert main(argv) == 0
    metrics = pd.read_csv(out / "metrics.csv", index_col="catalogue")
    pairs = pd.read_csv(out / "pairs.csv", index_col="pair")
    assert (out / "report.html").is_file()

    # independent: strain of each hit from the history, the peak from the history's stress
    t, e, s = history["time"].to_numpy(), history["strain"].to_numpy(), history["stress"]
    peak = float(e[int(np.argmax(s.to_numpy()))])
    x_pv = np.sort(np.interp(d["time"].to_numpy(float), t, e))
    mtm = pd.read_parquet(run / "mtm_events.parquet")
    x_mtm = np.sort(mtm["strain"].to_numpy(float))
    for name, x, energy in (("pvbm", x_pv, d["energy"]), ("mtm", x_mtm, mtm["energy"])):
        m = metrics.loc[name]
        assert m["n_total"] == len(x)
        assert m["peak_strain"] == pytest.approx(peak, rel=1e-9)
        assert m["peak_stress"] == pytest.approx(float(s.max()), rel=1e-9)
        assert m["n_pre_peak"] == int(np.sum(x < 0.7 * peak))
        assert m["n_peak_stage"] == int(np.sum((x >= 0.7 * peak) & (x <= 1.05 * peak)))
        assert m["n_post_peak"] == int(np.sum(x > 1.05 * peak))
        assert m["energy_total"] == pytest.approx(math.fsum(energy), rel=1e-9)
        k = max(1, math.ceil(0.01 * len(x)))
        assert m["onset_x"] == pytest.approx(x[k - 1], rel=1e-9)
    p = pairs.loc["pvbm/mtm"]
    assert p["hits_ratio"] == pytest.approx(len(x_pv) / len(x_mtm), rel=1e-9)
    assert p["ks_hits"] == pytest.approx(sps.ks_2samp(x_pv, x_mtm).statistic, abs=1e-9)
    # hits detected in velocity traces carry a trace-unit energy, MTM a radiated one: not divided
    assert math.isnan(p["energy_ratio"])
    assert "not comparable" in p["energy_note"]
    # the comparison's printout names the kinds
    printed = capsys.readouterr().out
    assert "(radiated)" in printed


def test_compare_and_bvalue_refuse_to_overwrite_without_force(run, tmp_path, capsys):
    hits = tmp_path / "hits.parquet"
    assert main(["detect", str(run / "sensors.npz"), "--threshold", "0.05m/s", "--hdt", "20 steps",
                 "--quiet", "-o", str(hits)]) == 0
    b = tmp_path / "b.csv"
    args = ["bvalue", str(hits), "--sensor", SENSOR, "--quiet", "-o", str(b)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0] and "b.csv" in err[0]
    assert main([*args, "--force"]) == 0
    out = tmp_path / "rep"
    cmp_args = ["compare", str(hits), "--sensor", SENSOR, "--x", "time", "--no-bvalue",
                "-o", str(out)]
    assert main(cmp_args) == 0
    assert main(cmp_args) == 2
    assert "--force" in capsys.readouterr().err
    assert main([*cmp_args, "--force"]) == 0
    # an unknown sensor is one line naming the sensors there are
    assert main(["bvalue", str(hits), "--sensor", "z", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "z" in err and "channels: " in err
