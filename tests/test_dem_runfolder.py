"""Run folders: manifest, refusal to mix runs, temp clean-up, resume, config, SIGKILL safety."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aekit.cli import main
from aekit.errors import ParameterError
from dem.presets import longmaxi_shale
from dem.runfolder import run_to_folder

ROOT = Path(__file__).resolve().parents[1]


def _quick(n=150, v=1.0):
    sc = longmaxi_shale(n_particles=n)
    sc.loading.velocity = v
    return sc


def _same_run(a: Path, b: Path) -> None:
    """The result files of two run folders are equal (bit for bit where they are arrays)."""
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()
    for name in ("cracks.parquet", "mtm_events.parquet", "pvbm_hits.parquet"):
        if (a / name).exists() or (b / name).exists():
            pd.testing.assert_frame_equal(pd.read_parquet(a / name), pd.read_parquet(b / name),
                                          check_exact=True)
    if (a / "sensors.npz").exists():
        za, zb = np.load(a / "sensors.npz"), np.load(b / "sensors.npz")
        assert za.files == zb.files
        for k in za.files:
            assert za[k].tobytes() == zb[k].tobytes(), k
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    sa.pop("wall_seconds")
    sb.pop("wall_seconds")
    assert sa == sb


def test_manifest_lists_every_file_and_status(tmp_path):
    run = run_to_folder(_quick(), tmp_path / "r", progress=False)
    m = json.loads((run.folder / "manifest.json").read_text())
    assert m["status"] == "finished" and m["checkpoint_step"] == run.result.steps
    on_disk = {p.name for p in run.folder.iterdir()} - {"manifest.json"}
    assert set(m["files"]) == on_disk
    import hashlib
    for name, entry in m["files"].items():
        assert entry["run_id"] == m["run_id"]
        assert entry["sha256"] == hashlib.sha256((run.folder / name).read_bytes()).hexdigest()
    from dem.checkpoint import read_meta
    assert read_meta(run.folder / "checkpoint.npz")["run_id"] == m["run_id"]


def test_another_runs_folder_is_refused_unless_forced(tmp_path):
    out = tmp_path / "r"
    first = run_to_folder(_quick(), out, progress=False)
    rid = json.loads((out / "manifest.json").read_text())["run_id"]
    with pytest.raises(ParameterError, match="holds files of run"):
        run_to_folder(_quick(), out, progress=False)
    second = run_to_folder(_quick(), out, progress=False, force=True)
    m = json.loads((out / "manifest.json").read_text())
    assert m["run_id"] != rid and m["status"] == "finished"
    assert second.result.steps == first.result.steps
    # run files without a manifest (an older aekit, or a half-copied folder) count as foreign
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "history.csv").write_text("step\n")
    rc = main(["simulate", "--particles", "150", "--velocity", "1", "--quiet", "-o", str(bare)])
    assert rc == 2


def test_stale_temp_files_are_removed_on_resume(tmp_path):
    out = tmp_path / "r"
    run_to_folder(_quick(), out, progress=False, max_steps=300)
    stale = out / ".history.csv.k3j_9xq2.tmp"
    stale.write_bytes(b"\0" * 1000)
    keep = out / "notes.txt"  # not ours: never touched
    keep.write_text("mine")
    run_to_folder(None, out, progress=False, resume=out / "checkpoint.npz", max_steps=100)
    assert not stale.exists() and keep.read_text() == "mine"


def test_resume_refuses_scene_flags(tmp_path, capsys):
    out = tmp_path / "r"
    run_to_folder(_quick(), out, progress=False, max_steps=200)
    for flags in (["--particles", "300"], ["--velocity", "0.2"], ["--mtm"],
                  ["--set", "material.pb_ten=1e8"]):
        rc = main(["simulate", "--resume", str(out), "--quiet", *flags])
        assert rc == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and flags[0] in err[0], err
    with pytest.raises(ParameterError, match="checkpoint's scene"):
        run_to_folder(_quick(n=200), out, progress=False, resume=out)


@pytest.mark.parametrize("v", ["0", "-0.1", "nan", "inf"])
def test_velocity_must_be_positive(tmp_path, capsys, v):
    rc = main(["simulate", "--particles", "150", f"--velocity={v}", "--quiet", "-o",
               str(tmp_path / "r")])
    assert rc == 2
    assert "velocity" in capsys.readouterr().err
    assert not (tmp_path / "r" / "manifest.json").exists()


def test_every_run_is_capped_near_its_stop_rule():
    from dem.runloop import stop_rule
    from dem.stepper import Simulation
    sc = _quick()
    sc.loading.post_peak_drop = None
    sc.loading.max_strain = 0.002
    sim = Simulation(sc)
    stop, capped = stop_rule(sim, None)
    res = sim.run(progress=False)
    assert capped and res.stop_reason == "max_strain"
    # the platens close 2 v dt per step: the strain rule needs about max_strain h0 / (2 v dt)
    need = 0.002 * sim.wst[3] / (2 * sc.loading.velocity * sim.dt)
    assert abs(res.steps - need) <= 2
    assert res.steps < stop[0] <= 2 * need + 1001


def test_progress_counts_towards_the_stop_rule():
    from dem.runloop import progress_fraction, stop_rule
    from dem.stepper import Simulation
    sc = _quick()
    sim = Simulation(sc)
    stop, _ = stop_rule(sim, None)
    sim.advance(401)  # the last history row is then the last step (step 400)
    strain = float(sim.result().history["strain"].iloc[-1])
    assert progress_fraction(sim, stop, 0) == pytest.approx(strain / sc.loading.max_strain)
    res = sim.run(progress=False)
    assert res.stop_reason == "post_peak_drop"
    h = res.history
    drop = 1 - h["stress"].iloc[-1] / h["stress"].max()
    assert progress_fraction(sim, stop, 0) == pytest.approx(min(1.0, drop / 0.3))


def test_config_file_and_set_overrides(tmp_path, capsys):
    cfg = tmp_path / "scene.toml"
    cfg.write_text('name = "weak shale"\n[material]\npb_ten = 120e6\npb_coh = 100e6\n'
                   '[loading]\nvelocity = 1.0\n[record.recorders.kinetic]\nevery = 100\n')
    out = tmp_path / "r"
    rc = main(["simulate", "--particles", "150", "--config", str(cfg), "--set",
               "material.pb_coh=90e6", "--set", "record.history_every=20", "--quiet",
               "-o", str(out)])
    assert rc == 0
    sc = json.loads((out / "scene.json").read_text())
    assert sc["name"] == "weak shale"
    assert sc["material"]["pb_ten"] == 120e6 and sc["material"]["pb_coh"] == 90e6
    assert sc["loading"]["velocity"] == 1.0 and sc["record"]["history_every"] == 20
    assert sc["material"]["emod"] == 22e9  # untouched fields keep the preset's values
    ek = pd.read_csv(out / "kinetic.csv")
    assert ek["step"].iloc[0] == 0 and (np.diff(ek["step"]) == 100).all()
    for bad, word in ((["--set", "material.pb_tension=1"], "pb_tension"),
                      (["--set", "loading.velocity=fast"], "velocity"),
                      (["--set", "specimen.seed=1.5"], "seed")):
        rc = main(["simulate", "--particles", "150", *bad, "--quiet", "-o",
                   str(tmp_path / "bad")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and word in err[0], err
    cfg.write_text("[material\n")
    rc = main(["simulate", "--config", str(cfg), "--quiet", "-o", str(tmp_path / "bad")])
    assert rc == 2 and "scene.toml" in capsys.readouterr().err


def test_checkpoint_cadence_option(tmp_path):
    from dem.checkpoint import read_meta
    out = tmp_path / "r"
    seen = []
    import dem.manifest as man
    orig = man.Manifest.checkpoint

    def spy(self, step):
        seen.append(step)
        return orig(self, step)

    man.Manifest.checkpoint = spy
    try:
        rc = main(["simulate", "--particles", "150", "--velocity", "1", "--checkpoint-every",
                   "1000", "--quiet", "-o", str(out)])
    finally:
        man.Manifest.checkpoint = orig
    assert rc == 0
    steps = json.loads((out / "summary.json").read_text())["steps"]
    # every 1000 steps, checked at the 500-step chunk boundaries, then the final one
    assert seen[:-1] == list(range(1000, steps, 1000))[: len(seen) - 1]
    assert seen[-1] == steps == read_meta(out / "checkpoint.npz")["step"]
    with pytest.raises(ParameterError, match="checkpoint-every"):
        from aekit.cli.simulate import parse_cadence
        parse_cadence("soon")


def _cli(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "aekit", "simulate", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **kw)


def _manifest(folder: Path) -> dict | None:
    try:
        return json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


@pytest.mark.slow
def test_sigkill_at_any_moment_resumes_bit_identically_or_is_marked(tmp_path):
    args = ["--particles", "400", "--seed", "3", "--velocity", "0.3", "--sensors", "paper",
            "--mtm", "--checkpoint-every", "1000", "--quiet"]
    ref = tmp_path / "ref"
    assert main(["simulate", *args, "-o", str(ref)]) == 0
    total = json.loads((ref / "summary.json").read_text())["steps"]

    def when_started(m):
        return m is not None

    def when_checkpointed(m):
        return m is not None and (m.get("checkpoint_step") or 0) >= 3000

    def when_late(m):
        return m is not None and (m.get("checkpoint_step") or 0) >= total - 2000

    def when_writing(m):  # the outputs are being written (a short window: may be missed)
        return m is not None and "history.csv" in m.get("files", {})

    outcomes = []
    for k, moment in enumerate((when_started, when_checkpointed, when_late, when_writing)):
        out = tmp_path / f"kill{k}"
        proc = _cli([*args, "-o", str(out)])
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 120:
            if moment(_manifest(out)):
                break
            time.sleep(0.005)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait(60)
        m = _manifest(out)
        assert m is not None
        if m["status"] == "finished":  # the run beat the kill: it must be complete
            _same_run(ref, out)
            outcomes.append("finished")
            continue
        assert m["status"] == "running"  # clearly marked unfinished
        if not (out / "checkpoint.npz").exists():
            rc = main(["simulate", "--resume", str(out), "--quiet"])
            assert rc == 2  # nothing to resume: said in one line, the folder stays unfinished
            assert _manifest(out)["status"] == "running"
            outcomes.append("unfinished")
            continue
        rc = main(["simulate", "--resume", str(out), "--quiet"])
        assert rc == 0
        assert _manifest(out)["status"] == "finished"
        assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
        _same_run(ref, out)
        outcomes.append("resumed")
    print("kill outcomes:", outcomes)
    assert "resumed" in outcomes, outcomes


def test_progress_bar_ends_at_100_percent_and_says_when_it_compiles(monkeypatch, capsys):
    import types

    import dem.runloop as rl
    from dem.stepper import Simulation
    sim = Simulation(_quick())
    sim.run(progress=True)
    err = capsys.readouterr().err
    assert "100%" in err.rsplit("\r", 1)[-1]  # the last state of the bar
    # before numba has a compiled (or cached) kernel, the bar says so
    monkeypatch.setattr(rl.K, "thread_main", types.SimpleNamespace(signatures=[]))
    bar = rl._Bar(True)
    assert bar.bar.desc.startswith("compiling the DEM kernels (first use, about ")
    bar.close()
    # a kernel not compiled in this process but in numba's disk cache loads in a second: silent
    index = {"sig": "file"}
    fake_file = types.SimpleNamespace(_load_index=lambda: index)
    monkeypatch.setattr(rl.K, "thread_main", types.SimpleNamespace(
        signatures=[], _cache=types.SimpleNamespace(_cache_file=fake_file)))
    assert not rl.kernels_cold()
    index.clear()  # numba drops the index of a changed source file
    assert rl.kernels_cold()
