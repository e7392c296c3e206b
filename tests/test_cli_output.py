"""Issue 13: an output that cannot be written is found before the work, in one line (exit 2);
atomic_write names its temporary files and removes those of killed writers."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import aekit
from aekit.cli import main
from aekit.errors import OutputError
from aekit.utils import atomic_write, check_writable, clean_stale_temp_files


@pytest.fixture()
def rec(tmp_path):
    """A hit catalogue (aekit bvalue's input)."""
    rng = np.random.default_rng(0)
    cat = aekit.make_catalogue({"time": np.arange(200.0), "channel": ["1"] * 200,
                                "magnitude": np.round(2 + rng.exponential(0.43, 200), 1)},
                               source="detected")
    return cat.write(tmp_path / "cat.csv")


def _run(rec, out, capsys):
    code = main(["bvalue", str(rec), "--quiet", "-o", str(out)])
    return code, capsys.readouterr().err


def test_parent_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    # the input does not even exist: the output is checked before anything is read
    code, err = _run(tmp_path / "missing.csv", blocker / "b.csv", capsys)
    assert code == 2
    assert err.count("\n") == 1 and "is a file, not a folder" in err and "Traceback" not in err


def test_output_that_is_a_folder(rec, tmp_path, capsys):
    (tmp_path / "d.csv").mkdir()
    code, err = _run(rec, tmp_path / "d.csv", capsys)
    assert code == 2 and "is a folder, not a file" in err


def test_folder_output_that_is_a_file(tmp_path, capsys):
    (tmp_path / "run").write_text("x")
    code = main(["demo", "-o", str(tmp_path / "run")])  # refused before the demo runs
    err = capsys.readouterr().err
    assert code == 2 and "exists and is not a folder" in err, err


def test_read_only_folder(rec, tmp_path, capsys):
    if os.geteuid() == 0:
        # root ignores permission bits (CI runs as root); sysfs refuses new files even to root
        code, err = _run(rec, Path("/sys") / "b.csv", capsys)
        assert code == 2 and "not writable" in err
        return
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, err = _run(rec, ro / "b.csv", capsys)
    finally:
        ro.chmod(0o755)
    assert code == 2 and "not writable" in err


def test_read_only_file_system_probe(tmp_path, monkeypatch):
    # root ignores permission bits, so simulate EROFS where the probe file is created
    import tempfile

    def refuse(*a, **k):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(OutputError, match="Read-only file system"):
        check_writable(tmp_path / "x.csv")
    with pytest.raises(OutputError, match="Read-only file system"):
        with atomic_write(tmp_path / "x.csv"):
            pass


def test_missing_folder_is_created_and_said(rec, tmp_path, capsys):
    out = tmp_path / "a" / "b" / "b.csv"
    code, err = _run(rec, out, capsys)
    assert code == 0, err
    assert f"note: creating folder {tmp_path / 'a'}\n" in err
    assert f"note: creating folder {tmp_path / 'a' / 'b'}\n" in err
    assert out.is_file()


def test_atomic_write_parent_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        with atomic_write(tmp_path / "f" / "g" / "out.txt"):
            pass


def test_temp_file_name_and_stale_cleanup(tmp_path):
    seen = []
    with atomic_write(tmp_path / "out.csv") as tmp:
        seen.append(tmp.name)
        tmp.write_text("x")
    assert seen[0].startswith(f".out.csv.aekit-{os.getpid()}-") and seen[0].endswith(".tmp")
    # a writer killed with SIGKILL mid-write leaves its temporary file
    code = ("import sys, os, signal\n"
            "from aekit.utils import atomic_write\n"
            "with atomic_write(sys.argv[1]) as t:\n"
            "    t.write_text('half')\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(aekit.__file__).parents[1]))
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "big.npz")], env=env,
                       timeout=120)
    assert r.returncode == -9
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".big.npz.aekit-")]
    assert len(left) == 1
    # a live writer's file is kept (our own pid, and a live process that started before it)
    live = tmp_path / f".other.aekit-{os.getppid()}-x.tmp"
    live.write_text("in progress")
    with atomic_write(tmp_path / "next.csv") as tmp:
        tmp.write_text("y")
    assert not left[0].exists()  # removed by the next write in that folder
    assert live.exists()
    # a file older than the process that now has its pid: the pid was reused
    old = tmp_path / f".reused.aekit-{os.getppid()}-y.tmp"
    old.write_text("z")
    os.utime(old, (time.time() - 10 * 365 * 86400,) * 2)
    assert old in clean_stale_temp_files(tmp_path)
