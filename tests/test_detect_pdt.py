"""PDT semantics against the AEwin hardware: every DTA recording registered in
aekit/data/registry.toml, its hits' AMP / RISE / COUN against detection on their waveforms with the
file's own threshold, PDT, HDT and HLT.

The rule (docs/theory_detect.md, "PDT"): each new peak restarts the PDT timer; once PDT passes
without a larger value the *peak* is frozen, and it defines the rise time and counts to peak. AMP
is the largest |x| of the whole hit whatever the PDT.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import aekit
import aekit.io as aio
from aekit.cli import main
from aekit.datasets import fetch
from aekit.hits import detect


def _dta_datasets():
    reg = tomllib.loads((Path(aekit.__file__).parent / "data" / "registry.toml").read_text())
    return [(name, f["name"]) for name, e in reg.items() if e.get("reader") == "dta"
            for f in e["files"] if f["name"].upper().endswith(".DTA")]


@pytest.fixture
def local_data(shared_data, monkeypatch):
    monkeypatch.setenv("AEKIT_DATA", str(shared_data))
    return shared_data


@pytest.mark.parametrize("dataset,fname", _dta_datasets())
def test_hardware_amp_rise_counts_with_pdt(local_data, dataset, fname):
    """Tolerances: AEwin stores AMP as whole dB (truncated) and RISE in whole us (truncated), so
    AMP == floor(ours) and 0 <= ours - RISE <= 1 us + one sample; COUN within 3 (the hardware
    counts on its own clock, the waveform is sampled at 10 MHz)."""
    rec = aio.read_dta(fetch(dataset) / fname)
    linked = [tr for tr in rec.waveforms if tr.stats.hit_index is not None]
    assert len(linked) == len(rec.hits) > 0
    n_pdt_matters = 0
    for tr in linked:
        hw = rec.hits.iloc[tr.stats.hit_index]
        s = rec.settings["channels"][tr.stats.channel]
        assert s["pdt"] > 0                       # the recordings do use a PDT
        kw = dict(hdt=s["hdt"], pdt=s["pdt"], hlt=s["hlt"], spectra=False)
        cat = detect(tr, f"{s['threshold_db']:g}dB", **kw)
        c = cat.iloc[0]
        assert int(c.step) - tr.stats.start_index in (tr.stats.pretrigger, tr.stats.pretrigger + 1)
        assert math.floor(float(c.amplitude_db)) == int(hw.amplitude_db)
        clock = 1e-6 + 1 / tr.stats.sampling_rate + 1e-12
        assert 0 <= float(c.rise_time) - float(hw.rise_time) <= clock
        assert abs(int(c.counts) - int(hw.counts)) <= 3
        # the amplitude is the maximum of the hit, never below the PDT peak's value
        first = int(c.step) - tr.stats.start_index
        last = first + int(round(float(c.duration) * tr.stats.sampling_rate))
        seg = np.abs(tr.data[first:last + 1])
        assert float(c.amplitude) == seg.max()
        peak = first + int(round(float(c.rise_time) * tr.stats.sampling_rate))
        n_pdt_matters += seg.max() > abs(tr.data[peak])
    # In this recording the PDT peak is the maximum for every hit, so it cannot tell the rules
    # apart; the 4-channel Micro-SHM file (PDT 200 us) could: 24 of 136 AMP values were
    # the record maximum where a frozen peak is lower (docs/theory_detect.md).
    assert n_pdt_matters == 0


def test_settings_from_file_equal_explicit_options(local_data, tmp_path):
    dta = fetch("mistras-dta") / "210527-CH1-15.DTA"
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["detect", str(dta), "--settings-from-file", "-o", str(a), "--quiet"]) == 0
    assert main(["detect", str(dta), "--threshold", "25dB", "--pdt", "100us", "--hdt", "200us",
                 "--hlt", "200us", "-o", str(b), "--quiet"]) == 0
    ca, cb = aio.read(a), aio.read(b)
    assert len(ca) == len(cb) >= 8
    assert ca.step.tolist() == cb.step.tolist()
    np.testing.assert_array_equal(ca.amplitude, cb.amplitude)
    # an override on the command line wins over the file
    c = tmp_path / "c.csv"
    assert main(["detect", str(dta), "--settings-from-file", "--threshold", "35dB",
                 "-o", str(c), "--quiet"]) == 0
    assert len(aio.read(c)) < len(ca)
