"""``aekit bvalue`` command line and the frequency-magnitude plot."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import naive_bvalue as nv
from aekit.catalogue import make_catalogue
from aekit.cli import main
from aekit.plot.fmd import fmd_counts, plot_fmd
from aekit.stats import bvalue


@pytest.fixture()
def hits(tmp_path):
    rng = np.random.default_rng(4)
    n = 600
    a_db = 45.0 + rng.geometric(1 - 10 ** (-0.05), n) - 1
    cat = make_catalogue({"time": np.cumsum(rng.exponential(0.01, n)), "amplitude_db": a_db,
                          "channel": ["1"] * n}, source="lab-hardware")
    path = tmp_path / "hits.parquet"
    cat.write(path)
    return path, cat


def test_cli_lsq_windows_of_50(hits, tmp_path, capsys):
    path, cat = hits
    out = tmp_path / "b.csv"
    assert main(["bvalue", str(path), "--method", "lsq", "--window", "50", "--step", "25",
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "method=lsq" in printed and "delta_m=0.05" in printed
    table = pd.read_csv(out, keep_default_na=False, na_values=[""])
    m = cat.amplitude_db.to_numpy() / 20
    wins = nv.windows_by_hits(m, 2.25, 0.05, 50, 25)
    assert len(table) == len(wins)
    for w, (_, row) in zip(wins, table.iterrows()):
        assert row.b == pytest.approx(nv.lsq(m[w], 2.25, 0.05)[0], rel=1e-9)
        assert (row.start, row.stop) == (w[0], w[-1] + 1)
    api = bvalue(cat, method="lsq", window=50, stride=25)
    np.testing.assert_allclose(table.b.to_numpy(), api.b.to_numpy(), rtol=1e-15)


def test_cli_time_windows_and_mle(hits, tmp_path):
    path, cat = hits
    out = tmp_path / "b.parquet"
    assert main(["bvalue", str(path), "--window", "1.0", "--by", "time", "--mc", "2.3",
                 "-o", str(out), "--quiet"]) == 0
    table = pd.read_parquet(out)
    m = cat.amplitude_db.to_numpy() / 20
    for lo, rows in nv.windows_by_coord(cat.time.to_numpy(), 1.0, 1.0):
        row = table[np.isclose(table.time, lo + 0.5)].iloc[0]
        x = nv.complete(m[rows], 2.3, 0.05)
        if len(x) >= 2 and x.mean() > 2.3:
            assert row.b == pytest.approx(nv.tm(x, 2.3, 0.05), rel=1e-12)


def test_cli_errors_are_one_line_and_status_2(tmp_path, hits, capsys):
    assert main(["bvalue", str(tmp_path / "missing.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no such file" in err
    path, _ = hits
    assert main(["bvalue", str(path), "--delta-m", "0.03"]) == 2
    assert "not binned" in capsys.readouterr().err
    assert main(["bvalue", str(path), "--method", "censored"]) == 2
    assert "saturation" in capsys.readouterr().err


def test_fmd_counts_and_plot(hits, tmp_path):
    _, cat = hits
    m = cat.amplitude_db.to_numpy() / 20
    centres, counts, cum = fmd_counts(m, 0.05)
    for c, n, nc in zip(centres, counts, cum):
        assert n == np.sum(np.isclose(m, c)) and nc == np.sum(m >= c - 0.025)
    png = tmp_path / "fmd.png"
    fig = plot_fmd(cat, mc=2.3, path=png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = fig.axes[0]
    pts, _, fit = ax.lines[:3]
    np.testing.assert_allclose(pts.get_xdata(), centres)
    np.testing.assert_allclose(pts.get_ydata(), cum)
    r = fig.bvalue_table.iloc[0]
    assert r.b == pytest.approx(nv.tm(m, 2.3, 0.05), rel=1e-12)
    x = np.asarray(fit.get_xdata())
    np.testing.assert_allclose(fit.get_ydata(), 10 ** (r.a - r.b * x))
    assert x[0] == pytest.approx(2.3) and x[-1] == pytest.approx(m.max())
    # b-positive has no a-value: the line is anchored at N(>= mc)
    fig2 = plot_fmd(m, delta_m=0.05, method="bpositive")
    r2 = fig2.bvalue_table.iloc[0]
    line = fig2.axes[0].lines[2]
    assert line.get_ydata()[0] == pytest.approx(len(m))
    assert math.isnan(r2.a) and np.isfinite(r2.b)


def test_cli_mc_per_window(hits, tmp_path, capsys):
    path, cat = hits
    out = tmp_path / "b.csv"
    assert main(["bvalue", str(path), "--window", "100", "--step", "100", "--mc", "maxc",
                 "--mc-per-window", "--mc-correction", "0.05", "-o", str(out)]) == 0
    assert "mc=per window: maxc" in capsys.readouterr().out
    table = pd.read_csv(out)
    api = bvalue(cat, window=100, stride=100, mc="maxc", mc_per_window=True,
                 mc_options={"correction": 0.05})
    np.testing.assert_allclose(table.mc.to_numpy(), api.mc.to_numpy())
    np.testing.assert_allclose(table.b.to_numpy(), api.b.to_numpy(), rtol=1e-15)
    # a pure GR sample from 45 dB: the mode is the lowest bin, so Mc = 2.25 + 0.05
    assert (table.mc >= 2.3 - 1e-12).all() and (table.mc <= 2.5).all()


def test_cli_says_why_a_table_is_empty(hits, tmp_path, capsys):
    path, cat = hits
    assert main(["bvalue", str(path), "--window", str(len(cat) + 1), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    # one line, the reason: the window is longer than the catalogue (said by the library, so
    # the command does not add its own "empty table" line)
    assert len(err) == 1 and err[0].startswith("aekit bvalue: warning: "), err
    assert f"window of {len(cat) + 1} events is longer than the {len(cat)} events" in err[0]
    # a table with b-values gets no such line
    assert main(["bvalue", str(path), "--window", "100", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_cli_shows_the_library_warnings(hits, monkeypatch, capsys):
    """Whatever the estimator warns about (e.g. a small n) reaches the user, once, on stderr."""
    import warnings

    import aekit.stats

    real = aekit.stats.bvalue

    def warning_bvalue(*a, **k):
        warnings.warn("only 4 events: b is unreliable below 50", UserWarning)
        warnings.warn("only 4 events: b is unreliable below 50", UserWarning)
        return real(*a, **k)

    monkeypatch.setattr(aekit.stats, "bvalue", warning_bvalue)
    path, _ = hits
    assert main(["bvalue", str(path), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["aekit bvalue: warning: only 4 events: b is unreliable below 50"]


def test_cli_channel_filter_keeps_only_that_channel(tmp_path, capsys):
    rng = np.random.default_rng(9)
    n = 400
    a_db = 45.0 + rng.geometric(1 - 10 ** (-0.05), n) - 1
    ch = np.where(np.arange(n) % 4 == 0, "d", "a")
    cat = make_catalogue({"time": np.arange(n) * 0.01, "amplitude_db": a_db, "channel": ch},
                         source="pvbm")
    path = tmp_path / "pv.csv"
    cat.write(path)
    out = tmp_path / "b.csv"
    assert main(["bvalue", str(path), "--sensor", "d", "--delta-m", "0.05", "--quiet",
                 "-o", str(out)]) == 0
    table = pd.read_csv(out)
    m_d = a_db[ch == "d"] / 20
    assert int(table["n"].iloc[0]) == len(m_d) == 100
    # the default estimator (Tinti-Mulargia, mc = the smallest magnitude) on sensor d alone
    assert float(table["b"].iloc[0]) == pytest.approx(nv.tm(m_d, m_d.min(), 0.05), rel=1e-9)
