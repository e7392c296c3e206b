"""Issue 13: no code runs from a data file, no process dies on a lying header, no memory bomb.

Each test builds the hostile file itself and checks the refusal (FormatError naming the file) and
that nothing else happened (no file created, no huge allocation: the limit is set far below what
the file claims, so an allocation would have to come before the check to pass).
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np
import obspy
import pytest

import aekit
import aekit.io as aio
from aekit.errors import FormatError, ParameterError
from aekit.io import limits


# -- 1. never unpickle -----------------------------------------------------------------------
class _Payload:
    """Unpickling this runs ``touch <target>`` (through os.system)."""

    def __init__(self, target: Path):
        self.target = target

    def __reduce__(self):
        return (os.system, (f"touch {self.target}",))


def _pickle_file(path: Path, target: Path) -> Path:
    # the first bytes name obspy.core.stream, which is what ObsPy's PICKLE check looks for
    path.write_bytes(pickle.dumps({"obspy.core.stream": _Payload(target)}, protocol=2))
    return path


def test_the_payload_is_live(tmp_path):
    # the file really would create the target if unpickled (so the tests below can fail)
    target = tmp_path / "pwned"
    pickle.loads(_pickle_file(tmp_path / "x.pkl", target).read_bytes())
    assert target.exists()


@pytest.mark.parametrize("fmt", [None, "PICKLE", "pickle"])
def test_read_refuses_a_pickle_and_runs_nothing(tmp_path, fmt):
    target = tmp_path / "pwned"
    p = _pickle_file(tmp_path / "stream.pkl", target)
    err = ParameterError if fmt else FormatError
    with pytest.raises(err) as exc:
        aekit.read(p, format=fmt)
    assert fmt is not None or str(p) in str(exc.value)
    assert not target.exists()


def test_read_obspy_refuses_a_pickle(tmp_path):
    target = tmp_path / "pwned"
    p = _pickle_file(tmp_path / "stream.mseed", target)
    with pytest.raises(FormatError):
        aio.read_obspy(p)
    with pytest.raises(FormatError):
        aio.read_obspy(p, format="MSEED")  # the MSEED check refuses it: no fallback
    assert not target.exists()


def test_cli_info_and_detect_on_a_pickle_run_nothing(tmp_path):
    target = tmp_path / "pwned"
    p = _pickle_file(tmp_path / "rec.bin", target)
    env = dict(os.environ, PYTHONPATH=str(Path(aekit.__file__).parents[1]))
    for args in (["info", str(p)], ["detect", str(p), "-o", str(tmp_path / "c.csv"),
                                    "--threshold", "100uV", "--hdt", "200us"]):
        r = subprocess.run([sys.executable, "-m", "aekit", *args], capture_output=True,
                           text=True, env=env, timeout=300)
        assert r.returncode in (1, 2), (args, r.stderr)  # info exits 1 on an unreadable file
        assert "Traceback" not in r.stderr and "usage:" not in r.stderr, r.stderr
        assert str(p) in r.stderr or str(p) in r.stdout
        assert not target.exists()


@pytest.mark.parametrize("fmt", ["SAC", "MSEED", "SEGY", "SU"])
def test_safe_formats_still_read(tmp_path, fmt):
    data = np.arange(200, dtype=np.int32 if fmt in ("MSEED", "GSE2") else np.float32)
    tr = obspy.Trace(data, header={"sampling_rate": 100.0})
    p = tmp_path / f"x.{fmt.lower()}"
    tr.write(str(p), format=fmt, **({"data_encoding": 5} if fmt in ("SEGY", "SU") else {}))
    st = aekit.read(p)
    assert st[0].stats.obspy_format == fmt
    np.testing.assert_allclose(st[0].data, data)


def test_gse2_is_refused_with_the_reason(tmp_path):
    # ObsPy's CM6 decoder segfaults on damaged GSE2 (fuzz harness, seed 1 case 140)
    p = tmp_path / "x.gse2"
    obspy.Trace(np.arange(200, dtype=np.int32), header={"sampling_rate": 100.0}).write(
        str(p), format="GSE2")
    with pytest.raises(FormatError, match="GSE2 file, which aekit does not read"):
        aekit.read(p)
    with pytest.raises(ParameterError, match="crashes"):
        aekit.read(p, format="GSE2")


# -- 2. miniSEED headers checked before libmseed ----------------------------------------------
def _mseed(tmp_path: Path, encoding: str, n: int = 3000, reclen: int = 4096) -> Path:
    dtype = {"FLOAT64": np.float64, "FLOAT32": np.float32, "INT16": np.int16}.get(encoding,
                                                                                 np.int32)
    p = tmp_path / f"{encoding}.mseed"
    obspy.Trace(np.arange(n).astype(dtype), header={"sampling_rate": 1e6}).write(
        str(p), format="MSEED", encoding=encoding, reclen=reclen)
    return p


@pytest.mark.parametrize("encoding", ["INT16", "INT32", "FLOAT32", "FLOAT64", "STEIM1",
                                      "STEIM2"])
def test_mseed_sample_count_larger_than_the_record(tmp_path, encoding):
    # a 4 KiB record claiming 65,535 samples: ObsPy's C reader dies with SIGBUS on it (exit
    # 135); run in a child so that a regression shows as a failure, not a dead test session
    p = _mseed(tmp_path, encoding)
    b = bytearray(p.read_bytes()[:4096])
    b[30:32] = struct.pack(">H", 65535)
    p.write_bytes(bytes(b))
    code = ("import sys, aekit\n"
            "from aekit.errors import FormatError\n"
            "try:\n    aekit.read(sys.argv[1])\n"
            "except FormatError as e:\n    print('FE', e); sys.exit(3)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(aekit.__file__).parents[1]))
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 3, (r.returncode, r.stderr[-500:])
    assert "65535 samples" in r.stdout


def test_mseed_cut_inside_a_record(tmp_path):
    p = _mseed(tmp_path, "INT32", n=5000, reclen=512)
    whole = p.read_bytes()
    assert aio.check_mseed(p) == 5000
    for cut in (len(whole) - 100, 512 + 47, 512 + 300):
        p.write_bytes(whole[:cut])
        with pytest.raises(FormatError, match="cut inside record"):
            aekit.read(p)


def test_mseed_without_blockette_1000(tmp_path):
    p = _mseed(tmp_path, "INT32", n=100, reclen=512)
    b = bytearray(p.read_bytes())
    b[46:48] = b"\x00\x00"  # no blockette chain
    p.write_bytes(bytes(b))
    with pytest.raises(FormatError, match="blockette 1000"):
        aekit.read(p)


def test_mseed_total_bounded_by_the_limit(tmp_path):
    p = _mseed(tmp_path, "INT32", n=5000, reclen=512)
    with limits.decoded_bytes_limit(8 * 4999):
        with pytest.raises(FormatError, match="over the limit"):
            aekit.read(p)
    with limits.decoded_bytes_limit(8 * 5000):
        assert aekit.read(p)[0].stats.npts == 5000


# -- 3. memory bombs --------------------------------------------------------------------------
def test_limit_from_the_environment(monkeypatch):
    monkeypatch.setenv(limits.ENV_VAR, "3M")
    assert limits.max_decoded_bytes() == 3 << 20
    with limits.decoded_bytes_limit(1000):
        assert limits.max_decoded_bytes() == 1000
    monkeypatch.setenv(limits.ENV_VAR, "lots")
    with pytest.raises(ParameterError, match=limits.ENV_VAR):
        limits.max_decoded_bytes()


def _npz_bomb(path: Path, n: int) -> Path:
    """An .npz whose one member, n float64 zeros, deflates about 1000x."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        with z.open("a.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
            chunk = bytes(1 << 20)
            for _ in range(8 * n // len(chunk)):
                fh.write(chunk)
    return path


def test_npz_bomb_refused_before_allocation(tmp_path):
    n = 8 << 20  # 64 MiB of zeros in about 64 kB
    p = _npz_bomb(tmp_path / "bomb.npz", n)
    assert p.stat().st_size < (8 * n) / 500
    with limits.decoded_bytes_limit("16M"):
        with pytest.raises(FormatError, match="over the limit") as exc:
            aio.read_npz(p, sampling_rate=1.0)
    assert str(p) in str(exc.value) and "'a'" in str(exc.value)


def test_npz_member_claiming_more_than_deflate_can_hold(tmp_path):
    # a stored (uncompressed) member whose .npy header claims 10x the bytes it has
    p = tmp_path / "lie.npz"
    with zipfile.ZipFile(p, "w") as z:
        with z.open("a.npy", "w") as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (10_000,)})
            fh.write(bytes(8000))
    with pytest.raises(FormatError, match="a"):
        aio.read_npz(p, sampling_rate=1.0)


def test_npz_normal_members_read(tmp_path):
    p = tmp_path / "ok.npz"
    np.savez_compressed(p, a=np.arange(1000.0), b=np.ones((10, 2), np.float32))
    st = aio.read_npz(p, sampling_rate=1.0)
    assert [t.stats.channel for t in st] == ["a", "b:0", "b:1"]
    np.testing.assert_array_equal(st[0].data, np.arange(1000.0))


def _setup_pridb(tmp_path: Path, blob: bytes) -> Path:
    import vallenae

    p = tmp_path / "setup.pridb"
    vallenae.io.PriDatabase(str(p), mode="rwc").close()
    import sqlite3

    con = sqlite3.connect(p)
    con.execute("INSERT INTO acq_setup (ID, Data) VALUES (?, ?)", (999, blob))
    con.commit()
    con.close()
    return p


def test_vallen_setup_zlib_bomb(tmp_path):
    xml = b"<a>" + b" " * (200 << 20) + b"</a>"  # 200 MiB of XML in about 200 kB
    p = _setup_pridb(tmp_path, zlib.compress(xml, 9))
    with limits.decoded_bytes_limit("16M"):
        with pytest.raises(FormatError, match="over the limit"):
            aio.read_vallen_settings(p)


def test_vallen_setup_small_xml_still_decodes(tmp_path):
    xml = (b'<Setup><AcquisitionSetup><TR Clock="0.1"/><AE Clock="1"/>'
           b'</AcquisitionSetup></Setup>')
    p = _setup_pridb(tmp_path, zlib.compress(xml))
    assert aio.read_vallen_settings(p)["transient_sampling_rate"] == pytest.approx(10.0)


def test_parquet_rows_checked_in_the_metadata(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = 20_000_000  # a constant column: run-length encoded into a few hundred kB
    t = pa.table({"time": pa.array(np.zeros(n)), "magnitude": pa.array(np.ones(n))})
    p = tmp_path / "many.parquet"
    pq.write_table(t, p, compression="zstd")
    assert p.stat().st_size < 5_000_000
    with limits.decoded_bytes_limit("32M"):
        with pytest.raises(FormatError, match="20000000 rows"):
            aekit.read(p)


def test_npy_is_memory_mapped_in_its_own_dtype(tmp_path):
    p = tmp_path / "x.npy"
    x = (np.arange(100_000) % 1000 - 500).astype(np.int16)
    np.save(p, x)
    st = aio.read_npy(p, sampling_rate=1e6, units="counts")
    d = st[0].data
    assert d.dtype == np.int16
    assert not d.flags.owndata and isinstance(d.base, np.memmap) or isinstance(d, np.memmap)
    np.testing.assert_array_equal(d, x)
    # a big-endian file is converted to the native order (numba kernels need it)
    np.save(p, x.astype(">f4"))
    d = aio.read_npy(p, sampling_rate=1e6)[0].data
    assert d.dtype == np.float32 and d.dtype.isnative
    np.testing.assert_array_equal(d, x)


def test_parquet_with_invalid_utf8_refused_at_read(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    good = pa.array(["1", "2", "3"], type=pa.string())
    bufs = good.buffers()
    bad = pa.StringArray.from_buffers(3, bufs[1], pa.py_buffer(b"1\xff3"))
    p = tmp_path / "bad.parquet"
    pq.write_table(pa.table({"time": [0.0, 1.0, 2.0], "magnitude": [2.0, 2.5, 3.0],
                             "channel": bad}), p)
    with pytest.raises(FormatError, match="UTF-8|utf8|utf-8"):
        aekit.read(p)
    # a valid one still reads (by content: the name does not matter)
    q = tmp_path / "good.bin"
    pq.write_table(pa.table({"time": [0.0, 1.0], "magnitude": [2.0, 2.5],
                             "channel": ["1", "2"]}), q)
    from aekit.catalogue import read_catalogue

    assert read_catalogue(q)["channel"].tolist() == ["1", "2"]


def test_vallen_readers_print_nothing(shared_data, capfd):
    d = shared_data / "vallen-steel-plate"
    aio.read_vallen(d / "sample.pridb", d / "sample.tradb", d / "sample.trfdb")
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # no progress bars from vallenae


@pytest.mark.parametrize("meta", [{"sampling_rate": np.array([1.0, 2.0])},
                                  {"sampling_rate": np.array("fast")},
                                  {"sampling_rate": np.array(np.inf)},
                                  {"start_index": np.array(2.0**80), "sampling_rate": 1.0},
                                  {"units": np.array(3.0), "sampling_rate": 1.0},
                                  {"axis": np.array(["a", "b"]), "sampling_rate": 1.0}])
def test_npz_metadata_members_checked(tmp_path, meta):
    p = tmp_path / "m.npz"
    np.savez(p, a=np.zeros(4), **meta)
    with pytest.raises(FormatError, match="member"):
        aio.read_npz(p)
