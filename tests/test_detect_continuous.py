"""Continuous-mode Vallen data: exact record clocks, one merged trace, and `aekit detect` on the
file equal to detection on the merged trace (issue 14).

The tradb is written with vallenae's own writer, as a Vallen continuous-mode recording is stored:
gap-free 5,000-sample records at 500 kHz, one every 10 ms (as the bearing example of vallenae).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import aekit.io as aio
from aekit.catalogue import read_catalogue
from aekit.cli import main
from aekit.core import Stream
from aekit.errors import ParameterError
from aekit.hits import detect

FS = 500_000
NREC = 40
LEN = 5000
TIMEBASE = 10_000_000        # vallenae's TraDatabase.create


def _signal(seed=0):
    """Integer counts of 1 uV: noise plus decaying bursts, several across record boundaries."""
    rng = np.random.default_rng(seed)
    n = NREC * LEN
    x = rng.normal(0, 20, n)
    t = np.arange(1500)
    burst = np.exp(-t / 300) * np.sin(2 * np.pi * t / 7.3)
    starts = list(rng.integers(0, n - 1500, 25)) + [k * LEN - 40 for k in (3, 11, 17, 29)]
    for s in starts:
        x[s:s + 1500] += rng.uniform(300, 3000) * burst
    return np.round(x).astype(np.int16)


def _write_tradb(path, counts, gap_after=None):
    import vallenae

    db = vallenae.io.TraDatabase(str(path), mode="rwc")
    con = db.connection()
    con.execute("INSERT INTO tr_params VALUES (1, 1, 1, 1.0, 0.001)")   # TR_mV 0.001: 1 uV
    con.commit()
    shift = 0
    for k in range(NREC):
        if gap_after is not None and k == gap_after + 1:
            shift = 1000                                    # samples missing after that record
        ticks = (k * LEN + shift) * (TIMEBASE // FS)
        # the writer stores int(time * TimeBase): a quarter tick above keeps the exact tick
        db.write(vallenae.io.TraRecord(
            time=(ticks + 0.25) / TIMEBASE, channel=1, param_id=1, pretrigger=0,
            threshold=1e-4, samplerate=FS, samples=LEN, trai=k + 1,
            data=(counts[k * LEN:(k + 1) * LEN] * 1e-6).astype(np.float32)))
    db.close()


@pytest.fixture
def continuous(tmp_path):
    counts = _signal()
    p = tmp_path / "cont.tradb"
    _write_tradb(p, counts)
    return p, counts


def test_records_have_exact_clocks_and_merge_into_one_trace(continuous):
    p, counts = continuous
    st = aio.read_tradb(p)
    assert len(st) == NREC
    # one origin, integer start indices: no 1e-17 s residues
    assert {tr.stats.origin_time for tr in st} == {0.0}
    assert [tr.stats.start_index for tr in st] == [k * LEN for k in range(NREC)]
    assert st.is_contiguous()
    merged = st.merge()
    assert len(merged) == 1
    tr = merged[0]
    assert tr.stats.npts == NREC * LEN and tr.stats.start_index == 0
    assert tr.stats.origin_time == 0.0 and tr.stats.records == NREC
    # vallenae decodes counts x TR_mV in float32: the merged samples are the records' samples
    np.testing.assert_array_equal(tr.data, np.concatenate([r.data for r in st]))
    np.testing.assert_allclose(tr.data, counts * 1e-6, rtol=1e-6)
    # every record's first sample time is the merged trace's time of that index, bit for bit
    for k, rec in enumerate(st):
        assert rec.stats.starttime == tr.stats.origin_time + (k * LEN) * tr.stats.delta


def test_cli_detect_merges_and_equals_the_merged_trace(continuous, tmp_path, capsys):
    p, _ = continuous
    out = tmp_path / "hits.parquet"
    kw = dict(hdt="400us", hlt="200us", pdt="100us")
    rc = main(["detect", str(p), "--threshold", "46dB", "--hdt", kw["hdt"], "--hlt", kw["hlt"],
               "--pdt", kw["pdt"], "-o", str(out)])
    assert rc == 0
    err = capsys.readouterr().err
    assert f"{NREC} records merged into 1 contiguous trace" in err
    cli = read_catalogue(out)
    merged = aio.read_tradb(p).merge()
    api = detect(merged, "46dB", **kw)
    assert len(cli) == len(api) > 20
    pd.testing.assert_frame_equal(pd.DataFrame(cli), pd.DataFrame(api), check_dtype=False)
    # record by record the bursts across boundaries split into more hits
    per_record = detect(aio.read_tradb(p), "46dB", **kw)
    assert len(per_record) > len(api)


def test_gap_is_not_merged_and_info_says_so(tmp_path, capsys):
    counts = _signal(1)
    p = tmp_path / "gap.tradb"
    _write_tradb(p, counts, gap_after=19)
    st = aio.read_tradb(p)
    assert not st.is_contiguous()
    runs = st.merge(split=True)
    assert [tr.stats.npts for tr in runs] == [20 * LEN, 20 * LEN]
    assert runs[1].stats.start_index == 20 * LEN + 1000
    with pytest.raises(ParameterError, match="gap of 1000 samples"):
        st.merge()
    assert main(["info", str(p)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("continuous"))
    assert "no" in line


def test_info_says_continuous(continuous, capsys):
    p, _ = continuous
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("continuous"))
    assert "yes" in line
    assert main(["info", "--json", str(p)]) == 0
    assert '"continuous": true' in capsys.readouterr().out


def test_make_trace_clock_is_exact_whatever_the_float_rounding_of_the_time():
    """Record times as a reader may compute them (ticks * 1e-7: 137 of the bearing example's 490
    record times are then off the 500 kHz grid by 3.5e-18 to 6.9e-18 s as floats). With the time
    base the split into start index and origin is exact: origin 0.0 for every record."""
    from aekit.io._common import make_trace

    ticks = [k * LEN * (TIMEBASE // FS) for k in range(490)]
    times = [t * 1e-7 for t in ticks]
    float_residue = [t - round(t * FS) / FS for t in times]
    assert sum(r != 0.0 for r in float_residue) == 137         # what the float split gave
    traces = [make_trace(np.zeros(LEN), sampling_rate=FS, trigger_time=t, pretrigger=0,
                         channel="1", units="V", source_file=None, time_base=TIMEBASE)
              for t in times]
    assert {tr.stats.origin_time for tr in traces} == {0.0}
    assert [tr.stats.start_index for tr in traces] == [k * LEN for k in range(490)]
    assert len(Stream(traces).merge()) == 1
    # a record that is really off the sample grid (one 0.1 us tick) keeps that offset
    off = make_trace(np.zeros(4), sampling_rate=FS, trigger_time=(ticks[3] + 1) * 1e-7,
                     pretrigger=0, channel="1", units="V", source_file=None, time_base=TIMEBASE)
    assert off.stats.start_index == 3 * LEN and off.stats.origin_time == pytest.approx(1e-7)
