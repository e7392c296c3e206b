"""Figures, the report folder, the ``aekit compare`` command line and the user-guide page."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aekit.catalogue import make_catalogue, read_catalogue
from aekit.cli import main
from aekit.compare import compare

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide_compare.md"


def _history():
    t = np.linspace(0.0, 60.0, 121)
    stress = np.where(t <= 50, 3e6 * t, 150e6 - 5e6 * (t - 50))
    return pd.DataFrame({"time": t, "strain": 1e-4 * t, "stress": stress})


def _cats():
    rng = np.random.default_rng(11)

    def one(n, source, unit, scale):
        t = np.sort(rng.uniform(5.0, 55.0, n))
        db = np.round(20 * (2 + rng.exponential(1 / np.log(10), n)))
        return make_catalogue({"time": t, "amplitude_db": db,
                               "energy": scale * 10 ** (1.5 * (db / 20 - 2))},
                              source=source, units={"energy": unit})

    return {"lab": one(300, "lab-hardware", "eu", 1.0), "pvbm": one(150, "pvbm", "J", 1e-6),
            "mtm": one(120, "mtm", "J", 2e-5)}


@pytest.fixture(scope="module")
def comp():
    h = _history()
    return compare(_cats(), curves={"lab": h, "pvbm": h, "mtm": h}, x="strain")


def test_figures_have_labels_with_units_and_legends(comp):
    figs = comp.figures
    assert set(figs) == {"hits", "energy", "bvalue", "cumulative"}
    unit = re.compile(r"\[[^\]]+\]")
    for name, fig in figs.items():
        axes = fig.get_axes()
        main_axes = [ax for ax in axes if ax.get_ylabel() and "stress" not in ax.get_ylabel()]
        stress_axes = [ax for ax in axes if "stress" in ax.get_ylabel()]
        assert main_axes, name
        for ax in main_axes:
            assert unit.search(ax.get_ylabel()), (name, ax.get_ylabel())
            assert ax.get_legend() is not None, (name, ax.get_title())
            assert ax.get_title(loc="left")
        assert any(ax.get_xlabel() == "axial strain [%]" for ax in axes), name
        assert all(ax.get_ylabel() == "axial stress [MPa]" for ax in stress_axes)
        # one stress range on every panel
        assert len({ax.get_ylim() for ax in stress_axes}) == 1, name
        if name in ("hits", "bvalue"):  # one panel per catalogue, each with stress
            assert len(main_axes) == 3 and len(stress_axes) == 3
            assert len({ax.get_ylim() for ax in main_axes}) == 1, name  # shared y-range
    # energy: one panel per unit; PVBM (kinetic) and MTM (radiated), both J, on one axis
    energy_axes = [ax for ax in figs["energy"].get_axes() if "energy" in ax.get_ylabel()]
    assert [ax.get_ylabel() for ax in energy_axes] == [
        "cumulative energy [eu]", "cumulative energy [J]"]
    assert all(ax.get_yscale() == "log" for ax in energy_axes)
    labels = [t.get_text() for t in energy_axes[1].get_legend().get_texts()]
    assert "pvbm: kinetic energy" in labels and "mtm: radiated energy" in labels
    assert "never divided" in energy_axes[1].get_title(loc="left")
    # the bars are the histogram of the data table: heights sum to the number of rows
    hits_ax = [ax for ax in figs["hits"].get_axes() if ax.get_ylabel() == "hits per bin [-]"][0]
    (bars,) = hits_ax.containers
    assert sum(p.get_height() for p in bars) == comp.metrics.loc["lab", "n_total"] == 300
    # the bin width is stated: 50 bins over 0..0.6 % strain (the curve runs to t = 60 s)
    assert "bin width 0.012 %" in figs["hits"]._suptitle.get_text()


def test_cumulative_figure_spans_the_whole_loading_with_stress(comp):
    fig = comp.figures["cumulative"]
    hits_ax = fig.get_axes()[0]
    lo, hi = hits_ax.get_xlim()
    # from the start of loading (0) to the end of the curve (0.6 % strain), not the first hit
    assert lo <= 0.0 and hi >= 0.6 and min(comp.positions["lab"]) * 100 > 0.05
    stress = [ax for ax in fig.get_axes() if ax.get_ylabel() == "axial stress [MPa]"]
    assert len(stress) == 2
    (line,) = stress[0].get_lines()  # the three catalogues share one curve: drawn once
    np.testing.assert_allclose(line.get_ydata(), _history().stress / 1e6)
    np.testing.assert_allclose(line.get_xdata(), _history().strain * 100)


def test_bvalue_points_sit_at_their_windows_midpoint(comp):
    """x_first / x_last are the strain of the first / last row of each window, found here
    from the window's row positions in the time-sorted catalogue."""
    for name in comp.names:
        b = comp.bvalues[name]
        cat = comp.catalogues[name].sort_values("time", kind="stable")
        s = cat["strain"].to_numpy()
        np.testing.assert_allclose(b["x_first"], s[b["start"]], rtol=1e-12)
        np.testing.assert_allclose(b["x_last"], s[b["stop"] - 1], rtol=1e-12)
        np.testing.assert_allclose(b["x"], (b["x_first"] + b["x_last"]) / 2, rtol=1e-12)
    win = comp.data["bvalue"].query("series == 'window'")
    assert len(win) == sum(len(b) for b in comp.bvalues.values())
    ax = [a for a in comp.figures["bvalue"].get_axes() if a.get_ylabel() == "b-value [-]"][0]
    assert any("midpoint" in t.get_text() for t in ax.get_legend().get_texts())


def test_a_catalogue_without_a_curve_gets_no_stage_shading():
    cats = _cats()
    h = _history()
    comp = compare(cats, curves={"pvbm": h, "mtm": h}, x="normalised", bvalue=False)
    fig = comp.figures["hits"]
    panels = [ax for ax in fig.get_axes() if ax.get_ylabel() == "hits per bin [-]"]
    legend = {ax.get_title(loc="left").split(" ")[0]: [t.get_text() for t in
                                                       ax.get_legend().get_texts()]
              for ax in panels}
    assert "peak stage" not in legend["lab"] and "peak stage" in legend["pvbm"]
    assert any(t.startswith("end of record") for t in legend["lab"])


def test_figure_data_are_what_the_metrics_say(comp):
    hits = comp.data["hits"].query("series == 'hits'")
    for name in comp.names:
        h = hits[hits.catalogue == name]
        assert h["y"].sum() == comp.metrics.loc[name, "n_total"]
        # independent histogram of the positions on the saved edges
        edges = np.r_[h["x"].to_numpy(), h["x_right"].to_numpy()[-1]]
        np.testing.assert_array_equal(np.histogram(comp.positions[name], edges)[0], h["y"])
        e = comp.data["energy"].query("catalogue == @name and series == 'cum_energy'")
        assert e["y"].iloc[-1] == pytest.approx(comp.metrics.loc[name, "energy_total"],
                                                rel=1e-12)


def test_save_writes_pngs_beside_their_data_and_a_report(comp, tmp_path):
    report = comp.save(tmp_path / "out")
    folder = report.parent
    assert report.name == "report.md"
    for name in ("hits", "energy", "bvalue", "cumulative"):
        png = folder / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        table = pd.read_csv(folder / f"{name}.csv")
        np.testing.assert_allclose(table["y"].to_numpy(), comp.data[name]["y"].to_numpy(),
                                   rtol=1e-9, equal_nan=True)
    metrics = pd.read_csv(folder / "metrics.csv", index_col="catalogue")
    assert metrics.loc["pvbm", "n_pre_peak"] == comp.metrics.loc["pvbm", "n_pre_peak"]
    assert metrics.loc["mtm", "energy_total"] == pytest.approx(
        comp.metrics.loc["mtm", "energy_total"], rel=1e-9)
    pairs = pd.read_csv(folder / "pairs.csv", index_col="pair")
    # PVBM (kinetic) and MTM (radiated) energies are both in J, but never divided
    assert np.isnan(pairs.loc["pvbm/mtm", "energy_ratio"])
    assert pairs.loc["pvbm/mtm", "energy_note"] == "not comparable: kinetic vs radiated energy"
    text = report.read_text()
    for name in ("hits", "energy", "bvalue", "cumulative"):
        assert f"![{name}]({name}.png)" in text and f"({name}.csv)" in text
    assert "| metric | unit | lab | pvbm | mtm |" in text
    assert "not comparable: eu vs J" in text
    assert not list(folder.glob(".*.tmp")), "temporary files left behind"


def _write_inputs(tmp_path):
    cats = _cats()
    for name, cat in cats.items():
        cat.write(tmp_path / f"{name}.parquet")
    h = _history()
    pd.DataFrame({"time [s]": h.time, "stress [MPa]": h.stress / 1e6,
                  "strain [%]": h.strain * 100}).to_csv(tmp_path / "load.csv", index=False)
    h.to_parquet(tmp_path / "history.parquet")
    return cats


def test_cli_writes_the_report_folder(tmp_path, capsys):
    cats = _write_inputs(tmp_path)
    out = tmp_path / "report"
    status = main(["compare", str(tmp_path / "lab.parquet"), str(tmp_path / "pvbm.parquet"),
                   str(tmp_path / "mtm.parquet"), "--names", "lab", "pvbm", "mtm",
                   "--curve", f"lab={tmp_path / 'load.csv'}",
                   "--curve", f"pvbm={tmp_path / 'history.parquet'}",
                   "--curve", f"mtm={tmp_path / 'history.parquet'}", "--x", "strain",
                   "--no-bvalue", "-o", str(out)])
    assert status == 0
    assert f"report: {out / 'report.md'}" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} >= {"report.md", "metrics.csv", "pairs.csv",
                                                "hits.png", "hits.csv", "energy.png"}
    metrics = pd.read_csv(out / "metrics.csv", index_col="catalogue")
    h = _history()
    api = compare({k: read_catalogue(tmp_path / f"{k}.parquet") for k in cats},
                  curves={k: h for k in cats}, bvalue=False).metrics
    for k in cats:
        assert metrics.loc[k, "n_total"] == len(cats[k])
        assert metrics.loc[k, "n_peak_stage"] == api.loc[k, "n_peak_stage"]
        assert metrics.loc[k, "peak_stress"] == pytest.approx(150e6)
    assert str(tmp_path / "lab.parquet") in (out / "report.md").read_text()


def test_cli_figure_format_dpi_and_a_run_folder_history(tmp_path, capsys):
    _write_inputs(tmp_path)
    h = _history()
    # a run folder's history.csv has more columns than the curve needs
    h.assign(stress_top=h.stress * 1.01, stress_bottom=h.stress * 0.99,
             cracks=np.arange(len(h))).to_csv(tmp_path / "history.csv", index=False)
    out = tmp_path / "svg"
    assert main(["compare", str(tmp_path / "pvbm.parquet"), str(tmp_path / "mtm.parquet"),
                 "--names", "pvbm", "mtm", "--curve", f"pvbm={tmp_path / 'history.csv'}",
                 "--curve", f"mtm={tmp_path / 'history.csv'}", "--no-bvalue",
                 "--format", "svg", "--dpi", "40", "-o", str(out)]) == 0
    svg = (out / "hits.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert not list(out.glob("*.png")) and "![hits](hits.svg)" in (out / "report.md").read_text()
    metrics = pd.read_csv(out / "metrics.csv", index_col="catalogue")
    assert metrics.loc["pvbm", "peak_stress"] == pytest.approx(150e6)
    # the HTML embeds PNGs at the chosen dpi: a 10 in wide figure is 400 px wide
    import base64
    import struct

    first = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"',
                      (out / "report.html").read_text()).group(1)
    width = struct.unpack(">I", base64.b64decode(first)[16:20])[0]
    assert width == 400


@pytest.mark.parametrize("args, fragment", [
    (["{d}/missing.parquet"], "missing.parquet"),
    (["{d}/lab.parquet", "--names", "a", "b"], "--names"),
    (["{d}/lab.parquet", "--curve", "lab"], "NAME=FILE"),
    (["{d}/lab.parquet", "--curve", "other={d}/load.csv"], "other"),
    (["{d}/lab.parquet", "--curve", "lab={d}/pvbm.parquet"], "stress"),
    (["{d}/lab.parquet", "--x", "strain"], "strain"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, args, fragment):
    _write_inputs(tmp_path)
    argv = ["compare", *[a.format(d=tmp_path) for a in args], "-o", str(tmp_path / "r")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aekit compare: error:")
    assert fragment in err[0]


def test_user_guide_code_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), flags=re.S)
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "guide"}
    for block in blocks:
        exec(compile(block, str(GUIDE), "exec"), namespace)
    assert (tmp_path / "report" / "report.md").is_file()
    assert (tmp_path / "cli-report" / "metrics.csv").is_file()
    # the printed tables come from the comparison the guide built
    assert "pvbm/mtm" in capsys.readouterr().out
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", GUIDE.read_text())
    assert images and all((GUIDE.parent / p).is_file() for p in images), images
