"""The self-contained HTML report in a real browser (headless Chromium).

The report of a comparison opens from disk with no server: it loads, every embedded figure
decodes, nothing is fetched from anywhere (no script, style sheet or image file), no script
error, and its screenshot is not blank. The screenshot is kept as a test artefact in
``$AEKIT_TEST_ARTIFACTS`` (default ``build/test-artifacts/`` in the repository).
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import headless_chromium as hc
import numpy as np
import pandas as pd
import pytest

from aekit.catalogue import make_catalogue
from aekit.compare import compare

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = Path(os.environ.get("AEKIT_TEST_ARTIFACTS", ROOT / "build" / "test-artifacts"))

needs_chromium = pytest.mark.skipif(not hc.available(), reason=f"no Chromium at {hc.CHROMIUM} "
                                    "(.ci/run installs the Debian package 'chromium')")


def _comparison():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 60.0, 121)
    h = pd.DataFrame({"time": t, "strain": 1e-4 * t,
                      "stress": np.where(t <= 50, 3e6 * t, 150e6 - 5e6 * (t - 50))})

    def one(n, source, unit):
        tt = np.sort(rng.uniform(5.0, 58.0, n))
        db = np.round(20 * (2 + rng.exponential(1 / np.log(10), n)))
        return make_catalogue({"time": tt, "amplitude_db": db, "energy": 10 ** (db / 20 - 2)},
                              source=source, units={"energy": unit})

    cats = {"lab": one(300, "lab-hardware", "eu"), "pvbm": one(150, "pvbm", "J"),
            "mtm": one(120, "mtm", "J")}
    return compare(cats, curves={k: h for k in cats}, x="strain")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("html")
    _comparison().save(folder, dpi=80)
    return folder / "report.html"


def test_report_is_one_self_contained_file(report):
    text = report.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # four figures embedded as PNG, no reference to another file or host
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(pngs) == 4
    import base64

    assert all(base64.b64decode(p)[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert not re.search(r'(src|href)="(?!data:)', text)
    assert "<script" not in text
    # tables, settings, provenance and the meaning of every metric
    for heading in ("Inputs", "Metrics per catalogue", "Ratios and similarity", "Settings",
                    "Definitions", "Provenance"):
        assert f">{heading}" in text, heading
    assert "Kolmogorov-Smirnov distance" in text and "not comparable: kinetic vs radiated" in text


@needs_chromium
def test_report_loads_in_headless_chromium(report):
    check = hc.load_report(report)
    assert check["title"] == "AE catalogue comparison"
    assert check["images"] == 4 and check["broken"] == []
    assert check["external"] == [] and check["resources"] == []
    assert check["errors"] == []
    assert check["tables"] >= 4


@needs_chromium
def test_report_screenshot_is_not_blank(report):
    from matplotlib.image import imread

    shot = hc.screenshot(report, report.with_name("report_screenshot.png"), height=2400)
    img = imread(shot)[..., :3]
    assert img.shape[:2] == (2400, 1280)
    dark = img.mean(axis=2) < 0.5            # text, axes, curves
    coloured = img.std(axis=2) > 0.15        # the figures' coloured bars and lines
    assert dark.mean() > 0.01 and coloured.mean() > 0.002, (dark.mean(), coloured.mean())
    # the figures are drawn where the page says: the top half is not a white page
    assert img[:1200].std() > 0.1
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(shot, ARTIFACTS / "report_screenshot.png")
