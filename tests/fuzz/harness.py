"""Seeded fuzzing of every aekit reader: mutate, truncate and inflate valid files, read them.

Every case is one hostile file (a valid seed file of some format, damaged by one or more seeded
mutations) read by :func:`aekit.read` and by the format's own reader(s); the result is then
used (``repr``, ``to_csv``, sums) so that a value that breaks later counts too. Each case runs
in a worker process under a supervisor that enforces the contract of issue 13:

* only :class:`aekit.errors.AEKitError` subclasses escape (anything else: ``escaped``);
* no case takes over ``TIME_LIMIT_S`` (10 s of CPU time of the worker, so that a loaded shared
  machine does not turn slow cases into failures; a case that has not answered after
  ``HANG_LIMIT_S`` of wall time is killed), nor over ``MEMORY_LIMIT_MB`` (1 GB) above the
  worker's resting size (peak RSS per case, from ``/proc/self/status`` after resetting the
  peak; ``memory``);
* no process dies (a worker killed by a signal: ``died``).

Outcomes that keep the contract are ``ok`` (read without error) and ``refused`` (an AEKitError).
The worker runs with ``AEKIT_MAX_DECODED_BYTES=256M`` (:mod:`aekit.io.limits`), so that a bomb
that a reader fails to bound shows up as ``memory`` (or ``escaped`` MemoryError: the worker also
has an address-space limit) rather than passing for a plausible large file.

Seeds are written by :func:`make_seeds` (synthetic files of every format, plus the real Vallen
and AEwin files of ``../shared/data`` where present). A case is fully determined by
``(seed, index)``: :func:`make_case` rebuilds its bytes, so a failure is reproduced with
``python benchmarks/fuzz_readers.py --seed S --only I --keep DIR``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import multiprocessing as mp
import os
import random
import shutil
import sqlite3
import struct
import time
import traceback
import zipfile
import zlib
from collections import Counter
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

TIME_LIMIT_S = 10.0
HANG_LIMIT_S = 120.0
MEMORY_LIMIT_MB = 1024.0
#: Decoded-bytes limit the worker runs with (aekit.io.limits).
WORKER_DECODED_LIMIT = "256M"
#: Address-space limit of a worker above its resting size (a runaway allocation then raises
#: MemoryError in the worker instead of swapping the shared machine).
WORKER_AS_HEADROOM = 3 << 30
OUTCOMES = ("ok", "refused", "escaped", "timeout", "memory", "died")
GOOD = ("ok", "refused")

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = ROOT.parent / "shared" / "data"


# -- seeds ------------------------------------------------------------------------------------
_XML = """<?xml version="1.0" encoding="UTF-8"?>
<Vallen_XML><AcquisitionSetup>
 <TR Enabled="True" Clock="1E-6"/><AE TrueEnergy="True" Clock="1E-7"/>
 <AEChannels>
  <AEChannel Channel="2"><AE Enabled="True" DDT="400" PDT="0" Thr="34" CalcGain="40" RAT="5"/>
   <TR PreTrigger="128" PostDuration="50"/></AEChannel>
 </AEChannels></AcquisitionSetup></Vallen_XML>"""


def _synthetic_vallen(folder: Path) -> dict[str, Path]:
    import vallenae

    pri = folder / "syn.pridb"
    db = vallenae.io.PriDatabase(str(pri), mode="rwc")
    con = db.connection()
    con.execute('INSERT INTO ae_params (ID, SetupID, Chan, "ADC_µV", ADC_TE, ADC_SS) '
                "VALUES (1, 1, 2, 0.5, 1e-4, 1e-3)")
    con.execute("INSERT INTO acq_setup (ID, Data) VALUES (1, ?)", (zlib.compress(_XML.encode()),))
    con.commit()
    for k in range(6):
        db.write_hit(vallenae.io.HitRecord(
            time=0.5 + 0.25 * k, channel=2, param_id=1, amplitude=1e-3 * (k + 1),
            duration=1e-3 * (k + 1), energy=1e3 * (k + 1), rms=2e-6, threshold=50e-6,
            rise_time=1e-5, signal_strength=4e3, counts=10 + k, trai=k + 1))
    db.close()
    tra = folder / "syn.tradb"
    db = vallenae.io.TraDatabase(str(tra), mode="rwc")
    con = db.connection()
    con.execute('INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
                "VALUES (1, 1, 2, 0.5, 0.001)")
    con.commit()
    rng = np.random.default_rng(1)
    for k in range(3):
        x = np.round(rng.normal(0, 20, 256)) * 0.5e-6
        db.write(vallenae.io.TraRecord(time=0.5 + 0.25 * k, channel=2, param_id=1, pretrigger=16,
                                       threshold=50e-6, samplerate=1_000_000, samples=x.size,
                                       data=x, trai=k + 1))
    db.close()
    return {"pridb": pri, "tradb": tra}


def make_seeds(folder: str | os.PathLike) -> dict[str, Path]:
    """Write one valid file of every supported format into ``folder``: name -> path."""
    import obspy
    from scipy.io import wavfile

    import aekit

    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    seeds: dict[str, Path] = {}
    for kind, p in _synthetic_vallen(d).items():
        seeds[f"{kind}-syn"] = p
    real = {"pridb": "vallen-steel-plate/sample.pridb", "tradb": "vallen-steel-plate/sample.tradb",
            "trfdb": "vallen-steel-plate/sample.trfdb", "dta": "mistras-dta/210527-CH1-15.DTA"}
    for kind, rel in real.items():
        src = SHARED_DATA / rel
        if src.is_file():
            dst = d / f"real.{kind}"
            shutil.copyfile(src, dst)
            seeds[f"{kind}-real"] = dst
    rng = np.random.default_rng(2)
    x = (rng.normal(0, 1000, (2000, 2))).astype(np.int16)
    wavfile.write(d / "a.wav", 1_000_000, x)
    seeds["wav"] = d / "a.wav"
    wavfile.write(d / "f.wav", 500_000, (x[:, 0] / 3e4).astype(np.float32))
    seeds["wav-float"] = d / "f.wav"
    np.save(d / "a.npy", x.astype(np.float64) * 1e-6)
    seeds["npy"] = d / "a.npy"
    np.save(d / "i.npy", x[:, 0])
    seeds["npy-int16"] = d / "i.npy"
    np.savez(d / "a.npz", ch1=x[:, 0] * 1e-6, ch2=x[:, 1].astype(np.float32),
             sampling_rate=1e6, units="V")
    seeds["npz"] = d / "a.npz"
    np.savez_compressed(d / "c.npz", a=x * 1.0, sampling_rate=2e6)
    seeds["npz-deflate"] = d / "c.npz"
    t = np.arange(300) * 1e-6
    (d / "a.csv").write_text("time,ch1,ch2\n" + "".join(
        f"{ti:.7g},{a:.6g},{b:.6g}\n" for ti, a, b in zip(t, x[:300, 0] * 1e-6, x[:300, 1] * 1e-6)))
    seeds["csv"] = d / "a.csv"
    cat = aekit.make_catalogue({
        "time": np.sort(rng.uniform(0, 10, 200)), "channel": ["1"] * 200,
        "amplitude_db": np.round(rng.exponential(8, 200) + 40),
        "amplitude": 10 ** (np.round(rng.exponential(8, 200) + 40) / 20) * 1e-6,
        "counts": rng.integers(1, 50, 200)}, source="detected", units={"amplitude": "V"})
    seeds["parquet"] = cat.write(d / "cat.parquet")
    seeds["catalogue-csv"] = cat.write(d / "cat.csv")
    otr = obspy.Trace(x[:, 0].astype(np.int32), header={"sampling_rate": 100.0,
                                                        "station": "AE", "channel": "HHZ"})
    for fmt, kw in (("MSEED", {"reclen": 512, "encoding": "STEIM2"}), ("SAC", {}),
                    ("SEGY", {"data_encoding": 5}), ("GSE2", {})):
        tr = otr.copy()
        if fmt == "SEGY":
            tr.data = tr.data.astype(np.float32)
        p = d / f"a.{fmt.lower()}"
        tr.write(str(p), format=fmt, **kw)
        seeds[fmt.lower()] = p
    p = d / "f64.mseed"
    tr = otr.copy()
    tr.data = tr.data.astype(np.float64)
    tr.write(str(p), format="MSEED", reclen=4096, encoding="FLOAT64")
    seeds["mseed-f64"] = p
    return seeds


# -- mutations --------------------------------------------------------------------------------
_INTS = [0, 1, 2, 7, 8, 0x7F, 0x80, 0xFF, 0x100, 0x7FFF, 0x8000, 0xFFFF, 0x10000, 0x7FFFFFFF,
         0x80000000, 0xFFFFFFFF, 2**63 - 1, 2**64 - 1]
_SQL_VALUES: list = [None, 0, -1, 1.5, -2.5, "x", "", "1e999", b"\x00\xff", float("inf"),
                     float("-inf"), float("nan"), 1e-300, 1e300, 2**63 - 1, -(2**63), 2**31,
                     65535, 1e-9]


def _pos(rng: random.Random, n: int) -> int:
    """An offset, biased to the first bytes where headers live."""
    if n <= 1:
        return 0
    return rng.randrange(min(n, 512)) if rng.random() < 0.6 else rng.randrange(n)


def _m_flip(rng, b: bytearray) -> str:
    for _ in range(rng.randint(1, 8)):
        i = _pos(rng, len(b))
        b[i] ^= 1 << rng.randrange(8)
    return "flip"


def _m_bytes(rng, b: bytearray) -> str:
    for _ in range(rng.randint(1, 6)):
        b[_pos(rng, len(b))] = rng.choice([0, 0xFF, 0x7F, 0x80, rng.randrange(256)])
    return "bytes"


def _m_int(rng, b: bytearray) -> str:
    width = rng.choice([2, 4, 8])
    if len(b) < width:
        return _m_bytes(rng, b)
    i = _pos(rng, len(b) - width + 1)
    v = rng.choice(_INTS) % (1 << (8 * width))
    b[i:i + width] = v.to_bytes(width, rng.choice(["little", "big"]))
    return f"int{width}"


def _m_truncate(rng, b: bytearray) -> str:
    n = len(b)
    cut = rng.choice([rng.randrange(1, max(2, min(n, 64))), rng.randrange(1, max(2, n)),
                      n - rng.randrange(1, max(2, min(n, 600)))])
    del b[max(cut, 1):]
    return "truncate"


def _m_inflate(rng, b: bytearray) -> str:
    if not b:
        return "inflate"
    i = rng.randrange(len(b))
    chunk = bytes(b[i:i + rng.randint(1, 512)])
    reps = rng.choice([2, 16, 256, 4096])
    reps = min(reps, max(1, (4 << 20) // max(len(chunk), 1)))
    b[i:i] = chunk * reps
    return "inflate"


def _m_delete(rng, b: bytearray) -> str:
    if len(b) > 2:
        i = rng.randrange(len(b) - 1)
        del b[i:i + rng.randint(1, min(4096, len(b) - i))]
    return "delete"


def _m_append(rng, b: bytearray) -> str:
    kind = rng.randrange(3)
    if kind == 0:
        b += bytes(rng.randint(1, 5000))
    elif kind == 1:
        b += bytes(rng.randrange(256) for _ in range(rng.randint(1, 300)))
    else:
        b += bytes(b[:rng.randint(1, 4096)])
    return "append"


def _m_text(rng, b: bytearray) -> str:
    tokens = [b"nan", b"inf", b"-inf", b"1e999", b"", b"x", b",", b"\n", b";", b"\t", b"#",
              b"\xff\xfe", b"\xc3(", b"\x00", b"9" * 400, b",,,,", b'"', b"1e-320", b"-0"]
    for _ in range(rng.randint(1, 5)):
        i = rng.randrange(len(b) + 1)
        b[i:i] = rng.choice(tokens)
    return "text"


BYTE_MUTATORS: list[Callable] = [_m_flip, _m_bytes, _m_int, _m_int, _m_truncate, _m_inflate,
                                 _m_delete, _m_append]


def _sql_mutate(rng: random.Random, path: Path) -> str:
    """UPDATE one field of one row of a Vallen table to an odd value (or duplicate a row)."""
    con = sqlite3.connect(path)
    try:
        tables = [r[0] for r in con.execute(
            "SELECT name FROM sqlite_master WHERE type='table' AND name NOT LIKE 'sqlite%'")]
        tables = [t for t in tables if con.execute(f'SELECT COUNT(*) FROM "{t}"').fetchone()[0]]
        if not tables:
            return "sql-none"
        t = rng.choice(tables)
        cols = [r[1] for r in con.execute(f'PRAGMA table_info("{t}")')]
        if t.endswith("_data") and rng.random() < 0.15:
            rowid = rng.choice([r[0] for r in con.execute(f'SELECT rowid FROM "{t}"')])
            keep = [c for c in cols if c not in ("SetID", "ID")]
            names = ",".join(f'"{c}"' for c in keep)
            try:
                con.execute(f'INSERT INTO "{t}" ({names}) SELECT {names} FROM "{t}" '
                            "WHERE rowid=?", (rowid,))
                con.commit()
            except sqlite3.DatabaseError:
                return f"sql-dup-rejected:{t}"
            return f"sql-dup:{t}"
        c = rng.choice(cols)
        v = rng.choice(_SQL_VALUES)
        if t == "acq_setup" and c == "Data" and rng.random() < 0.3:
            v = zlib.compress(b"<a>" + b" " * (300 << 20) + b"</a>", 9)
        rowid = rng.choice([r[0] for r in con.execute(f'SELECT rowid FROM "{t}"')])
        try:
            con.execute(f'UPDATE "{t}" SET "{c}"=? WHERE rowid=?',
                        (v if not (isinstance(v, float) and math.isnan(v)) else None, rowid))
            con.commit()
        except sqlite3.DatabaseError:
            return f"sql-rejected:{t}.{c}"
        return f"sql:{t}.{c}={v!r:.20}"
    finally:
        con.close()


def _npz_bomb(rng: random.Random, path: Path) -> str:
    n = rng.choice([1 << 26, 1 << 28, 1 << 40])
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        with z.open("a.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
            for _ in range(min(8 * n, 64 << 20) // (1 << 20)):
                fh.write(bytes(1 << 20))
        z.writestr("sampling_rate.npy", _npy_bytes(np.float64(1e6)))
    return f"npz-bomb:{n}"


def _npy_bytes(a) -> bytes:
    bio = io.BytesIO()
    np.save(bio, a)
    return bio.getvalue()


def _parquet_bomb(rng: random.Random, path: Path) -> str:
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = rng.choice([40_000_000, 100_000_000])
    col = pa.array(np.zeros(1 << 20))
    t = pa.Table.from_batches([pa.RecordBatch.from_arrays([col, col], ["time", "magnitude"])]
                              * (n >> 20))
    pq.write_table(t, path, compression="zstd", row_group_size=1 << 24)
    return f"parquet-bomb:{n}"


def _parquet_bad_utf8(rng: random.Random, path: Path) -> str:
    import pyarrow as pa
    import pyarrow.parquet as pq

    good = pa.array(["1", "2", "3"], type=pa.string())
    bufs = good.buffers()
    data = bytearray(bufs[2].to_pybytes())
    data[rng.randrange(len(data))] = 0xFF
    bad = pa.StringArray.from_buffers(3, bufs[1], pa.py_buffer(bytes(data)))
    pq.write_table(pa.table({"time": [0.0, 1.0, 2.0], "magnitude": [2.0, 2.5, 3.0],
                             "channel": bad}), path)
    return "parquet-bad-utf8"


STRUCTURAL = {"npz": [_npz_bomb], "npz-deflate": [_npz_bomb],
              "parquet": [_parquet_bomb, _parquet_bad_utf8]}


@dataclasses.dataclass
class Case:
    index: int
    seed_name: str
    path: Path
    ops: list[str]


def make_case(seeds: dict[str, Path], seed: int, index: int, folder: Path) -> Case:
    """Case ``index`` of campaign ``seed``: one hostile file written into ``folder``."""
    h = hashlib.sha256(f"{seed}:{index}".encode()).digest()
    rng = random.Random(int.from_bytes(h[:8], "little"))
    names = sorted(seeds)
    name = names[rng.randrange(len(names))]
    src = seeds[name]
    dst = folder / f"case{index}{src.suffix}"
    ops: list[str] = []
    r = rng.random()
    if name in STRUCTURAL and r < 0.04:
        ops.append(rng.choice(STRUCTURAL[name])(rng, dst))
        return Case(index, name, dst, ops)
    shutil.copyfile(src, dst)
    if src.suffix in (".pridb", ".tradb", ".trfdb") and r < 0.5:
        for _ in range(rng.choice([1, 1, 2, 3])):
            ops.append(_sql_mutate(rng, dst))
        if rng.random() < 0.8:
            return Case(index, name, dst, ops)
    b = bytearray(dst.read_bytes())
    text = src.suffix in (".csv", ".gse2")
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        op = _m_text if text and rng.random() < 0.5 else rng.choice(BYTE_MUTATORS)
        ops.append(op(rng, b))
    if not b:
        b = bytearray(b"\x00")
    dst.write_bytes(bytes(b))
    return Case(index, name, dst, ops)


# -- what a case runs -------------------------------------------------------------------------
def _use(obj) -> None:
    """Use a result as a caller would: print it, sum its numbers, write it as text."""
    import pandas as pd

    from aekit.core import Stream

    repr(obj)
    if isinstance(obj, Stream):
        for tr in obj:
            repr(tr), repr(tr.stats)
            float(np.sum(tr.data[:100_000], dtype=np.float64))
    elif isinstance(obj, pd.DataFrame):
        obj.to_csv()
        str(obj.attrs)
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if v is not None and not isinstance(v, (dict, str)):
                _use(v)


def _targets(seed_name: str) -> list[tuple[str, Callable]]:
    import aekit
    import aekit.io as aio
    from aekit.catalogue import read_catalogue

    if seed_name == "__raise__":  # for the harness's own test
        return [("raise", lambda p: 1 / 0)]
    if seed_name == "__die__":
        return [("die", lambda p: os.kill(os.getpid(), 11))]
    out: list[tuple[str, Callable]] = [("read", lambda p: aekit.read(p, sampling_rate=1e6))]
    kind = seed_name.split("-")[0]
    if kind == "pridb":
        out += [("read_vallen_settings", aio.read_vallen_settings), ("read_vallen",
                                                                      aio.read_vallen)]
    elif kind == "tradb":
        out += [("read_tradb", aio.read_tradb)]
    elif kind == "trfdb":
        out += [("read_trfdb", aio.read_trfdb)]
    elif kind == "dta":
        out += [("read_dta", aio.read_dta), ("read_dta_settings", aio.read_dta_settings)]
    elif kind in ("parquet", "catalogue"):
        out += [("read_catalogue", read_catalogue)]
    elif kind in ("mseed", "sac", "segy", "gse2"):
        out += [("read_obspy", aio.read_obspy)]
    return out


def _peak_reset() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def _rss_mb(field: str) -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def run_one(path: str, seed_name: str) -> dict:
    """Run every target of a case in this process; outcome of the worst one."""
    from aekit.errors import AEKitError

    base = _rss_mb("VmRSS")
    _peak_reset()
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = {"outcome": "ok", "error": "", "where": ""}
    refused = []
    for name, fn in _targets(seed_name):
        try:
            _use(fn(path))
        except AEKitError as exc:
            refused.append(f"{name}: {type(exc).__name__}")
        except BaseException as exc:  # noqa: BLE001 - the point is to see everything
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            tb = traceback.extract_tb(exc.__traceback__)
            frames = [f for f in tb if "/aekit/" in f.filename] or tb
            where = f"{frames[-1].filename.split('/aekit/')[-1]}:{frames[-1].lineno}" \
                if frames else "?"
            res = {"outcome": "memory" if isinstance(exc, MemoryError) else "escaped",
                   "error": f"{name}: {type(exc).__name__}: {str(exc)[:300]}", "where": where}
            break
    if res["outcome"] == "ok" and refused:
        res["outcome"] = "refused"
        res["error"] = "; ".join(refused)
    res["wall_s"] = time.perf_counter() - t0
    res["seconds"] = time.process_time() - c0
    res["peak_mb"] = max(_rss_mb("VmHWM") - base, 0.0)
    if res["outcome"] in GOOD and res["peak_mb"] > MEMORY_LIMIT_MB:
        res["outcome"] = "memory"
    if res["outcome"] in GOOD and res["seconds"] > TIME_LIMIT_S:
        res["outcome"] = "timeout"
        res["error"] = f"{res['seconds']:.1f} s of CPU time"
    return res


def _worker(conn) -> None:
    import resource
    import warnings

    os.environ["AEKIT_MAX_DECODED_BYTES"] = WORKER_DECODED_LIMIT
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    warnings.simplefilter("ignore")
    import aekit  # noqa: F401 - import before measuring the resting size
    import aekit.io  # noqa: F401
    import obspy  # noqa: F401
    import pandas  # noqa: F401
    import vallenae  # noqa: F401

    try:
        vm = _rss_mb("VmSize") * (1 << 20)
        resource.setrlimit(resource.RLIMIT_AS, (int(vm + WORKER_AS_HEADROOM),) * 2)
    except (ValueError, OSError):
        pass
    conn.send("ready")
    while True:
        msg = conn.recv()
        if msg is None:
            return
        conn.send(run_one(*msg))


class Supervisor:
    """Runs cases in a worker process; restarts it after a timeout or a death."""

    def __init__(self):
        self._ctx = mp.get_context("spawn")
        self._proc = None
        self._conn = None

    def _start(self) -> None:
        a, b = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_worker, args=(b,), daemon=True)
        self._proc.start()
        b.close()
        self._conn = a
        if not a.poll(300) or a.recv() != "ready":
            raise RuntimeError("fuzz worker did not start")

    def run(self, case: Case) -> dict:
        if self._proc is None or not self._proc.is_alive():
            self._start()
        t0 = time.perf_counter()
        self._conn.send((os.fspath(case.path), case.seed_name))
        try:
            ready = self._conn.poll(HANG_LIMIT_S)
            if ready:
                return self._conn.recv()
        except (EOFError, OSError):
            ready = False
        self._proc.join(2.0)  # a worker that died closes the pipe: let it be reaped
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(10)
            out = {"outcome": "timeout", "error": f"no answer after {HANG_LIMIT_S:.0f} s: killed"}
        else:
            code = self._proc.exitcode
            out = {"outcome": "died", "error": f"worker exit code {code}"}
        self._proc = None
        out.update(where="", seconds=time.perf_counter() - t0, peak_mb=float("nan"))
        return out

    def close(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            try:
                self._conn.send(None)
                self._proc.join(10)
            except OSError:
                pass
            if self._proc.is_alive():
                self._proc.kill()
        self._proc = None


@dataclasses.dataclass
class Report:
    seed: int
    cases: int
    outcomes: Counter
    by_seed: dict[str, Counter]
    failures: list[dict]
    seconds: float
    max_case_s: float
    max_peak_mb: float
    heaviest: list = dataclasses.field(default_factory=list)

    def summary(self) -> str:
        lines = [f"seed {self.seed}: {self.cases} cases in {self.seconds:.0f} s; "
                 + ", ".join(f"{k} {self.outcomes.get(k, 0)}" for k in OUTCOMES),
                 f"slowest case {self.max_case_s:.2f} s of CPU, largest peak RSS "
                 f"{self.max_peak_mb:.0f} MB above the worker's resting size"]
        for mb, sec, i, name, ops in self.heaviest:
            lines.append(f"  heavy case {i} [{name}]: {mb:.0f} MB, {sec:.2f} s CPU, ops={ops}")
        for name in sorted(self.by_seed):
            c = self.by_seed[name]
            lines.append(f"  {name:16s} " + " ".join(f"{k}={c[k]}" for k in OUTCOMES if c[k]))
        for f in self.failures[:50]:
            lines.append(f"  FAIL case {f['index']} [{f['seed_name']}] {f['outcome']} "
                         f"{f['where']} {f['error'][:200]} ops={f['ops']}")
        return "\n".join(lines)


def campaign(n_cases: int, seed: int = 0, *, work: str | os.PathLike | None = None,
             seeds: dict[str, Path] | None = None, only: Iterable[int] | None = None,
             keep: bool = False, progress: bool = False, log=None) -> Report:
    """Run ``n_cases`` cases of campaign ``seed`` (or just the indices in ``only``)."""
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="aekit-fuzz-", dir=work))
    try:
        if seeds is None:
            seeds = make_seeds(tmp / "seeds")
        cases_dir = tmp / "cases"
        cases_dir.mkdir()
        sup = Supervisor()
        outcomes: Counter = Counter()
        by_seed: dict[str, Counter] = {}
        failures: list[dict] = []
        t0 = time.perf_counter()
        max_s = max_mb = 0.0
        heavy: list = []
        indices = list(only) if only is not None else range(n_cases)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(indices), desc="fuzz", unit="case")
        try:
            for i in indices:
                case = make_case(seeds, seed, i, cases_dir)
                res = sup.run(case)
                outcomes[res["outcome"]] += 1
                by_seed.setdefault(case.seed_name, Counter())[res["outcome"]] += 1
                max_s = max(max_s, res.get("seconds", 0.0))
                if res.get("peak_mb") == res.get("peak_mb"):
                    max_mb = max(max_mb, res["peak_mb"])
                    heavy.append((res["peak_mb"], res.get("seconds", 0.0), i, case.seed_name,
                                  case.ops))
                    heavy = sorted(heavy, reverse=True)[:5]
                if log is not None and (i + 1) % 250 == 0:
                    print(f"{time.strftime('%H:%M:%S')} {i + 1} cases: "
                          + ", ".join(f"{k} {outcomes[k]}" for k in OUTCOMES), file=log,
                          flush=True)
                if res["outcome"] not in GOOD:
                    failures.append(dict(res, index=i, seed_name=case.seed_name, ops=case.ops))
                    if log is not None:
                        print(f"FAIL case {i} [{case.seed_name}] {res['outcome']} "
                              f"{res.get('where', '')} {res['error'][:300]} ops={case.ops}",
                              file=log, flush=True)
                    if keep:
                        continue
                case.path.unlink(missing_ok=True)
                if bar is not None:
                    bar.update(1)
        finally:
            sup.close()
            if bar is not None:
                bar.close()
        return Report(seed, len(indices), outcomes, by_seed, failures,
                      time.perf_counter() - t0, max_s, max_mb, heavy)
    finally:
        if not keep:
            shutil.rmtree(tmp, ignore_errors=True)
