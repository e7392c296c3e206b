"""CI mode of the reader fuzz harness (issue 13): a few hundred seeded cases over every format.

The long mode (10,000+ cases) is ``python benchmarks/fuzz_readers.py --cases 10000``; its counts
are in docs/accuracy.md. A failure here prints the case index: reproduce it with
``python benchmarks/fuzz_readers.py --seed 20261216 --only <index> --keep /tmp/fuzz``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

CI_CASES = 200
CI_SEED = 20261216


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return harness.make_seeds(tmp_path_factory.mktemp("fuzz-seeds"))


def test_every_seed_reads(seeds):
    # the unmutated files are valid: a harness that only ever saw refusals would prove nothing
    for name, path in sorted(seeds.items()):
        res = harness.run_one(str(path), name)
        if name == "gse2":  # refused on purpose (ObsPy's C decoder crashes on damaged GSE2)
            assert res["outcome"] == "refused", res
        else:
            assert res["outcome"] == "ok", (name, res)


def test_harness_sees_escapes_and_deaths(tmp_path):
    # the supervisor itself: a raw exception is "escaped", a killed worker is "died"
    sup = harness.Supervisor()
    try:
        p = tmp_path / "x.npy"
        p.write_bytes(b"\x93NUMPY")
        ok = sup.run(harness.Case(0, "npy", p, []))
        assert ok["outcome"] == "refused", ok
        bad = sup.run(harness.Case(1, "__raise__", p, []))
        assert bad["outcome"] == "escaped" and "ZeroDivisionError" in bad["error"], bad
        dead = sup.run(harness.Case(2, "__die__", p, []))
        assert dead["outcome"] == "died" and "-11" in dead["error"], dead
        again = sup.run(harness.Case(3, "npy", p, []))  # a fresh worker after the death
        assert again["outcome"] == "refused"
    finally:
        sup.close()


def test_fuzz_ci(seeds, tmp_path):
    rep = harness.campaign(CI_CASES, CI_SEED, work=tmp_path, seeds=seeds)
    assert sum(rep.outcomes.values()) == CI_CASES
    assert rep.outcomes["ok"] > 0 and rep.outcomes["refused"] > 0
    assert not rep.failures, rep.summary()
