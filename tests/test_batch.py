"""aekit.batch.detect on a real LocalCluster (2 worker processes) against a serial loop.

The independent answer is ``aekit.detect(aekit.read(path))`` file by file (and on the whole
trace for the split ones): the batch must give it bit for bit, also when a worker process is
killed mid-batch and when the batch is interrupted and resumed.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pandas as pd
import pytest

import aekit
from aekit.batch import detect as batch_detect
from aekit.batch import split_trace
from aekit.batch._kernels import next_seam
from aekit.catalogue import make_catalogue
from aekit.core import Trace
from aekit.errors import FormatError, ParameterError
from aekit.hits import HIT_COLUMNS
from batch_data import HINTS, signal as make_signal, write_recordings

OPTS = dict(hdt="100us", pdt="20us", hlt="200us")
THR = "40dB"


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    from aekit.batch.cluster import WORKER_ENV

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, env=dict(WORKER_ENV),
                                  silence_logs=50) as lc, distributed.Client(lc) as cl:
        yield cl


def serial(path, **opts):
    """The reference: one file, one process, the public API."""
    return aekit.detect(aekit.read(path, **HINTS), THR, **{**OPTS, **opts})


def assert_same_hits(got: pd.DataFrame, want: pd.DataFrame) -> None:
    assert len(got) == len(want)
    for c in HIT_COLUMNS:
        a, b = got[c].to_numpy(), want[c].to_numpy()
        assert str(got[c].dtype) == str(want[c].dtype), c
        if a.dtype.kind == "f":
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), c   # bit for bit
        else:
            assert (a == b).all(), c


# --- the seam rule, without a cluster ------------------------------------------------------------
def naive_seam(x, thr, b, q):
    """First s >= b with |x[s-q:s]| < thr (samples before 0 count as quiet)."""
    if b <= 0:
        return 0
    for s in range(b, x.size):
        if all(abs(x[i]) < thr for i in range(max(s - q, 0), s)):
            return s
    return x.size


def test_next_seam_against_naive():
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = (rng.random(int(rng.integers(1, 120))) < 0.15) * 1.0
        q = int(rng.integers(1, 12))
        b = int(rng.integers(-2, x.size + 3))
        want = naive_seam(x, 0.5, b, q) if b < x.size else x.size
        assert next_seam(x, 0.5, -0.5, b, q) == want


def pieces_catalogue(trace, split, **opts):
    """All pieces of one trace, concatenated (the seams partition the trace)."""
    n = int(np.ceil(len(trace) / split))
    cols = [split_trace(trace, THR, k, split, **opts)[0] for k in range(n)]
    return make_catalogue({c: np.concatenate([p[c] for p in cols]) for c in cols[0]},
                          source="detected")


@pytest.mark.parametrize("opts", [
    dict(hdt="100us", pdt="20us", hlt="200us"),
    dict(hdt="50us", hlt="300us", hlt_origin="last"),
    dict(hdt="100us", max_duration="150us"),        # cut hits restart without lockout
    dict(hdt="400us", hlt="0"),
])
@pytest.mark.parametrize("split", [997, 5000, 33_333])
def test_pieces_equal_whole_trace(opts, split):
    rng = np.random.default_rng(11)
    x = make_signal(200_000, rng, 40)
    tr = Trace(x, sampling_rate=2e6, units="V", start_index=12345, origin_time=0.25)
    want = aekit.detect(tr, THR, **opts)
    got = pieces_catalogue(tr, split, **opts)
    assert len(want) > 20
    assert_same_hits(got, pd.DataFrame(want))


def test_pieces_int16_calibrated_and_continuous():
    """Raw counts with calib, and a stretch with no quiet gap at all (one piece takes it)."""
    rng = np.random.default_rng(5)
    x = np.round(make_signal(100_000, rng, 30) / 1e-6).astype(np.int16)
    x[40_000:70_000] = np.where(np.arange(30_000) % 7 < 3, 400, -400)   # always loud
    tr = Trace(x, sampling_rate=2e6, units="V", calib=1e-6)
    want = aekit.detect(tr, THR, hdt="100us", max_duration="2ms")
    got = pieces_catalogue(tr, 4096, hdt="100us", max_duration="2ms")
    assert want["cut"].sum() > 5
    assert_same_hits(got, pd.DataFrame(want))


# --- the batch on the cluster --------------------------------------------------------------------
@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("recs")
    files = write_recordings(d, 9, n_samples=30_000, seed=1)
    long = d / "long.npy"
    np.save(long, make_signal(300_000, np.random.default_rng(2), 60))
    return d, [*files, long]


def test_batch_equals_serial_loop(client, recordings, tmp_path):
    d, files = recordings
    res = batch_detect(d, THR, output=tmp_path / "hits", client=client, progress=False,
                       split_samples=40_000, **HINTS, **OPTS)
    assert res.n_inputs == len(files) and res.n_detected == len(files) and res.n_failed == 0
    frames = []
    for f in sorted(files):                        # the catalogue follows the sorted inputs
        want = serial(f)
        part = aekit.read_catalogue(res.parts[os.fspath(f.resolve())])
        assert_same_hits(part, want)
        assert part.attrs["settings"] == want.attrs["settings"]
        assert part.attrs["units"] == want.attrs["units"]
        b = part.attrs["batch"]
        assert b["file"] == os.fspath(f.resolve())
        assert b["sha256"] == aekit.batch.sha256_file(f)
        assert (part["file"] == b["file"]).all()
        frames.append(pd.DataFrame(want))
    long_meta = aekit.read_catalogue(res.parts[os.fspath(files[-1].resolve())]).attrs["batch"]
    assert long_meta["pieces"] == 8                 # the long file really was split
    # the combined catalogue: aekit.read and dask.dataframe both read it, and the parts
    cat = aekit.read(tmp_path / "hits" / "catalogue.parquet")
    assert_same_hits(cat, pd.concat(frames, ignore_index=True))
    dd = pytest.importorskip("dask.dataframe")
    ddf = dd.read_parquet(tmp_path / "hits" / "catalogue.parquet").compute()
    assert np.array_equal(ddf["energy"].to_numpy(), cat["energy"].to_numpy())
    parts = dd.read_parquet(tmp_path / "hits" / "parts").compute()
    assert len(parts) == len(cat) and set(parts["file"]) == set(cat["file"])


def test_corrupt_file_goes_to_errors_table(client, tmp_path):
    d = tmp_path / "in"
    files = write_recordings(d, 3, n_samples=20_000, seed=4, formats=("npy", "wav"))
    (d / "broken.wav").write_bytes(b"RIFF\xff\xff\x00\x00WAVEfmt " + b"\x00" * 10)
    (d / "hits.pridb").write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    res = batch_detect(d, THR, output=tmp_path / "hits", client=client, progress=False,
                       **HINTS, **OPTS)
    assert res.n_detected == 3 and res.n_failed == 2
    err = pd.read_parquet(tmp_path / "hits" / "errors.parquet")
    assert sorted(os.path.basename(f) for f in err["file"]) == ["broken.wav", "hits.pridb"]
    assert set(err["error"]) == {"FormatError"}
    assert err["message"].str.contains("broken.wav|hits.pridb").all()
    cat = aekit.read(tmp_path / "hits" / "catalogue.parquet")
    assert_same_hits(cat, pd.concat([pd.DataFrame(serial(f)) for f in files], ignore_index=True))
    with pytest.raises(FormatError, match="strict"):
        batch_detect(d, THR, output=tmp_path / "strict", client=client, progress=False,
                     strict=True, resume=False, **HINTS, **OPTS)


def test_rerun_skips_current_parts(client, recordings, tmp_path):
    d, files = recordings
    small = files[:4]
    out = tmp_path / "hits"
    first = batch_detect(small, THR, output=out, client=client, progress=False, **HINTS, **OPTS)
    mtimes = {f: p.stat().st_mtime_ns for f, p in first.parts.items()}
    again = batch_detect(small, THR, output=out, client=client, progress=False, **HINTS, **OPTS)
    assert (again.n_skipped, again.n_detected) == (4, 0)
    assert {f: p.stat().st_mtime_ns for f, p in again.parts.items()} == mtimes
    # another setting: nothing is current
    other = batch_detect(small, THR, output=out, client=client, progress=False, **HINTS,
                         **{**OPTS, "hdt": "150us"})
    assert (other.n_skipped, other.n_detected) == (0, 4)
    assert_same_hits(aekit.read_catalogue(other.parts[os.fspath(small[0].resolve())]),
                     serial(small[0], hdt="150us"))


def test_changed_input_is_redone(client, tmp_path):
    d = tmp_path / "in"
    files = write_recordings(d, 2, n_samples=20_000, seed=6, formats=("npy",))
    out = tmp_path / "hits"
    batch_detect(d, THR, output=out, client=client, progress=False, **HINTS, **OPTS)
    np.save(files[1], make_signal(20_000, np.random.default_rng(99), 3))
    res = batch_detect(d, THR, output=out, client=client, progress=False, **HINTS, **OPTS)
    assert (res.n_skipped, res.n_detected) == (1, 1)
    assert_same_hits(aekit.read_catalogue(res.parts[os.fspath(files[1].resolve())]),
                     serial(files[1]))


def test_killed_worker_loses_and_duplicates_nothing(client, tmp_path):
    d = tmp_path / "in"
    files = write_recordings(d, 30, n_samples=150_000, seed=8, formats=("npy", "wav"))
    out = tmp_path / "hits"
    box: dict = {}

    def run():
        try:
            box["res"] = batch_detect(d, THR, output=out, client=client, progress=False,
                                      **HINTS, **OPTS)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
            box["exc"] = exc

    pids = client.run(os.getpid)
    th = threading.Thread(target=run)
    th.start()
    t0 = time.monotonic()
    while not (out / "parts").is_dir() or not any((out / "parts").glob("*.parquet")):
        assert time.monotonic() - t0 < 120, "no part written"
        time.sleep(0.005)
    done_at_kill = len(list((out / "parts").glob("*.parquet")))
    os.kill(next(iter(pids.values())), signal.SIGKILL)
    th.join(300)
    assert "exc" not in box, box.get("exc")
    assert done_at_kill < len(files)          # the kill happened mid-batch
    res = box["res"]
    assert res.n_detected == len(files) and res.n_failed == 0
    cat = aekit.read(out / "catalogue.parquet")
    assert_same_hits(cat, pd.concat([pd.DataFrame(serial(f)) for f in files], ignore_index=True))
    assert sorted(set(cat["file"])) == sorted(os.fspath(f.resolve()) for f in files)
    client.wait_for_workers(2, timeout=60)


def test_interrupted_batch_resumes(client, tmp_path):
    """Parts written before an interruption are kept; the re-run does only the rest."""
    d = tmp_path / "in"
    files = write_recordings(d, 6, n_samples=20_000, seed=9, formats=("npy", "wav"))
    out = tmp_path / "hits"
    first = batch_detect(files[:4], THR, output=out, client=client, progress=False,
                         **HINTS, **OPTS)
    (out / "catalogue.parquet").unlink()     # as if stopped before the end
    next(iter(first.parts.values())).with_suffix(".tmp").write_bytes(b"partial")
    res = batch_detect(d, THR, output=out, client=client, progress=False, **HINTS, **OPTS)
    assert (res.n_skipped, res.n_detected) == (4, 2)
    cat = aekit.read(out / "catalogue.parquet")
    assert_same_hits(cat, pd.concat([pd.DataFrame(serial(f)) for f in files], ignore_index=True))


def test_bad_arguments(tmp_path):
    with pytest.raises(ParameterError, match="inputs"):
        batch_detect(tmp_path / "nothing*.npy", THR, output=tmp_path / "o", hdt="1us")
    (tmp_path / "a.npy").write_bytes(b"x")
    with pytest.raises(ParameterError, match="hlt_origin"):
        batch_detect(tmp_path, THR, output=tmp_path / "o", hdt="1us", hlt_origin="x")
    with pytest.raises(ParameterError, match="workers"):
        batch_detect(tmp_path, THR, output=tmp_path / "o", hdt="1us", workers=0)


def test_batch_cli(tmp_path, capsys):
    from aekit.cli import main

    d = tmp_path / "in"
    files = write_recordings(d, 3, n_samples=20_000, seed=12, formats=("npy", "wav"))
    args = ["batch", "detect", str(d / "*"), "-o", str(tmp_path / "hits"), "--threshold", THR,
            "--hdt", OPTS["hdt"], "--pdt", OPTS["pdt"], "--hlt", OPTS["hlt"],
            "--sampling-rate", str(HINTS["sampling_rate"]), "--units", "V", "--workers", "1"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "3 file(s): 3 detected, 0 current, 0 failed" in err
    assert "dask dashboard: http" in err
    cat = aekit.read(tmp_path / "hits" / "catalogue.parquet")
    assert_same_hits(cat, pd.concat([pd.DataFrame(serial(f)) for f in files], ignore_index=True))
    assert main([*args, "--quiet"]) == 0            # all current: no cluster is even started
    (d / "zz.npy").write_bytes(b"\x93NUMPY garbage")
    assert main([*args, "--quiet"]) == 1             # one file failed, the others current
    assert len(pd.read_parquet(tmp_path / "hits" / "errors.parquet")) == 1
    assert main([*args[:-2], "--scheduler", "nonsense://nowhere", "--quiet"]) == 2
    assert "scheduler" in capsys.readouterr().err


def test_output_folder_is_never_an_input(tmp_path):
    part = tmp_path / "in" / "hits" / "parts" / "old.parquet"
    part.parent.mkdir(parents=True)
    part.write_bytes(b"PAR1")
    with pytest.raises(ParameterError, match="only the output"):
        batch_detect(str(tmp_path / "in" / "**"), THR, output=tmp_path / "in" / "hits",
                     hdt="100us")


def test_real_recordings(client, shared_data, monkeypatch, tmp_path):
    """A Vallen tradb and an AEwin DTA (its waveforms) of the built-in datasets, like the loop."""
    from aekit import datasets
    from aekit.io import read_dta

    monkeypatch.setenv("AEKIT_DATA", str(shared_data))        # the local mirror
    tra = datasets.fetch("vallen-steel-plate") / "sample.tradb"
    dta = next(datasets.fetch("mistras-dta").glob("*.DTA"))
    res = batch_detect([tra, dta], "30dB", output=tmp_path / "hits", client=client,
                       progress=False, hdt="800us", pdt="200us")
    assert res.n_failed == 0
    want = {tra: aekit.detect(aekit.read(tra), "30dB", hdt="800us", pdt="200us"),
            dta: aekit.detect(read_dta(dta).waveforms, "30dB", hdt="800us", pdt="200us")}
    assert len(want[tra]) > 0 and len(want[dta]) > 0     # the DTA peaks at 44 dB(AE)
    for f, w in want.items():
        assert_same_hits(aekit.read_catalogue(res.parts[os.fspath(f.resolve())]), w)
