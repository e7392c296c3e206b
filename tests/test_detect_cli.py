"""`aekit detect` end to end: files in, an atomic Parquet/CSV catalogue out, errors exit 2."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aekit.catalogue import read_catalogue
from aekit.cli import main
from aekit.hits import detect
from naive_detect import naive_detect


def _signal(seed=0, n=200_000):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n) * (rng.random(n) < 0.002) * 1e-3


def test_cli_npy_to_parquet_equals_api(tmp_path):
    x = _signal()
    src = tmp_path / "rec.npy"
    np.save(src, x)
    out = tmp_path / "hits.parquet"
    rc = main(["detect", str(src), "--sampling-rate", "1e6", "--units", "V",
               "--threshold", "54dB", "--pdt", "20us", "--hdt", "80us", "--hlt", "100us",
               "--max-duration", "10ms", "-o", str(out), "--quiet"])
    assert rc == 0
    cat = read_catalogue(out)
    thr = 1e-6 * 10 ** (54 / 20)
    ref = naive_detect(x, thr, fs=1e6, hdt=80, pdt=20, hlt=100, max_duration=10_000)
    assert len(cat) == len(ref) > 50
    assert cat.step.tolist() == [r["step"] for r in ref]
    np.testing.assert_allclose(cat.energy, [r["energy"] for r in ref], rtol=1e-12)
    assert cat.source == "detected"
    assert cat.settings["hdt_samples"] == 80 and cat.settings["max_duration_s"] == 0.01
    assert cat.files == [str(src)]
    api = detect(x, "54dB", pdt="20us", hdt="80us", hlt="100us", max_duration="10ms",
                 sampling_rate=1e6, channel="1")
    pd.testing.assert_frame_equal(pd.DataFrame(cat).drop(columns="channel"),
                                  pd.DataFrame(api).drop(columns="channel"), check_dtype=False)


def test_cli_csv_output_and_steps(tmp_path):
    x = _signal(1, 50_000)
    src = tmp_path / "v.npy"
    np.save(src, x)
    out = tmp_path / "hits.csv"
    assert main(["detect", str(src), "--sampling-rate", "5e7", "--units", "m/s",
                 "--threshold", "0.002m/s", "--hdt", "40 steps", "-o", str(out), "--quiet"]) == 0
    cat = read_catalogue(out)
    ref = naive_detect(x, 0.002, fs=5e7, hdt=40, ref=1.0, energy_scale=1.0)
    assert cat.step.tolist() == [r["step"] for r in ref]
    assert cat.units["amplitude"] == "m/s"


@pytest.mark.parametrize("extra", [
    ["--threshold=-3dBx", "--hdt", "10us"],
    ["--threshold", "45dB", "--hdt=-10us"],
    ["--threshold", "45dB", "--hdt", "800us", "--max-duration", "100us"],
])
def test_cli_bad_parameters_exit_2(tmp_path, extra, capsys):
    src = tmp_path / "rec.npy"
    np.save(src, _signal(2, 1000))
    out = tmp_path / "h.parquet"
    rc = main(["detect", str(src), "--sampling-rate", "1e6", "--units", "V", *extra,
               "-o", str(out), "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aekit detect: error:")
    assert not out.exists()


def test_cli_missing_file_and_hit_file(tmp_path, capsys, shared_data):
    rc = main(["detect", str(tmp_path / "nope.npy"), "--threshold", "45dB", "--hdt", "1ms",
               "-o", str(tmp_path / "h.parquet")])
    assert rc == 2
    rc = main(["detect", str(shared_data / "vallen-steel-plate" / "sample.pridb"),
               "--threshold", "45dB", "--hdt", "1ms", "-o", str(tmp_path / "h.parquet")])
    assert rc == 2
    assert "not waveforms" in capsys.readouterr().err


def test_cli_vallen_tradb(tmp_path, shared_data):
    out = tmp_path / "hits.parquet"
    rc = main(["detect", str(shared_data / "vallen-steel-plate" / "sample.tradb"),
               "--threshold", "100.46945uV", "--hdt", "250us", "--hlt", "2us", "-o", str(out),
               "--quiet"])
    assert rc == 0
    cat = read_catalogue(out)
    assert sorted(cat.channel) == ["1", "2", "3", "4"]
    assert cat.units["energy"] == "eu"


def test_cli_dta_detects_on_its_waveforms(tmp_path, shared_data):
    from aekit.io import read_dta

    dta = shared_data / "mistras-dta" / "210527-CH1-15.DTA"
    out = tmp_path / "dta.csv"
    rc = main(["detect", str(dta), "--threshold", "25dB", "--pdt", "100us", "--hdt", "200us",
               "--hlt", "200us", "-o", str(out), "--quiet"])
    assert rc == 0
    cat = read_catalogue(out)
    hw = read_dta(dta).hits
    for _, h in hw.iterrows():
        near = cat[(cat.channel == h.channel) & ((cat.time - h.time).abs() < 2e-7)]
        assert len(near) == 1, (h.channel, h.time)
        assert int(np.floor(near.amplitude_db.iloc[0])) == int(h.amplitude_db)
