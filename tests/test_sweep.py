"""dem.sweep on a real LocalCluster (2 worker processes) against serial runs in this process.

The independent answer is ``dem.run_to_folder`` run here, one scene after the other: every run
of the sweep must give the same history, cracks and summary numbers, also when a worker process
is killed mid-sweep, and a re-run must leave finished runs untouched.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import dem
from aekit.cli import main
from aekit.errors import ParameterError
from dem.sweep import DONE_FILE, SUMMARY_COLUMNS, grid_scenes, load_grid

GRID = {"preset_args": {"n_particles": 150},
        "set": {"loading.velocity": 1.0, "loading.max_steps": 900},
        "grid": {"seed": [1, 2], "material.pb_ten": [150e6, 190e6]}}


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    from aekit.batch.cluster import WORKER_ENV

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, env=dict(WORKER_ENV),
                                  silence_logs=50) as lc, distributed.Client(lc) as cl:
        yield cl


def _run_to_folder():
    fn = getattr(dem, "run_to_folder", None)
    if fn is None:
        from dem.runfolder import run_to_folder as fn
    return fn


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """Each scene of GRID run here, one after the other: name -> (folder, history, summary)."""
    root = tmp_path_factory.mktemp("serial")
    out = {}
    for name, sc in grid_scenes(GRID).items():
        rf = _run_to_folder()(sc, root / name, progress=False, threads=1)
        out[name] = (root / name, rf.result.history, rf.summary)
    return out


def check_run(folder: Path, want_folder: Path, row) -> None:
    """The run folder equals the serial one (history, cracks) and the row its summary."""
    got_h = pd.read_csv(folder / "history.csv")
    want_h = pd.read_csv(want_folder / "history.csv")
    pd.testing.assert_frame_equal(got_h, want_h, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "cracks.parquet"),
                                  pd.read_parquet(want_folder / "cracks.parquet"),
                                  check_exact=True)
    want = json.loads((want_folder / "summary.json").read_text())
    assert row["ucs_Pa"] == want["peak_stress_Pa"]
    assert row["young_modulus_Pa"] == want["young_modulus_Pa"]
    assert row["n_cracks"] == want["n_cracks"] and row["steps"] == want["steps"]
    i = int(want_h["stress"].to_numpy().argmax())
    assert row["peak_strain"] == pytest.approx(want_h["strain"].iloc[i], rel=1e-9)


def test_grid_scenes_and_errors(tmp_path):
    scenes = grid_scenes(GRID)
    assert len(scenes) == 4
    seeds = [(s.specimen.seed, s.material.pb_ten, s.loading.max_steps) for s in scenes.values()]
    assert seeds == [(1, 150e6, 900), (1, 190e6, 900), (2, 150e6, 900), (2, 190e6, 900)]
    assert len(set(scenes)) == 4 and all(n.startswith("run") for n in scenes)
    p = tmp_path / "g.toml"
    p.write_text('[preset_args]\nn_particles = 150\n[grid]\nseed = [1, 2]\n'
                 '"joints.0.ten" = [2e7]\n')
    sc = grid_scenes(load_grid(p))
    assert [s.joints[0].ten for s in sc.values()] == [2e7, 2e7]
    with pytest.raises(ParameterError, match="material.nope"):
        grid_scenes({"grid": {"material.nope": [1]}})
    with pytest.raises(ParameterError, match="grid.seed"):
        grid_scenes({"grid": {"seed": 3}})
    with pytest.raises(ParameterError, match="preset"):
        grid_scenes({"preset": "granite"})


def test_sweep_equals_serial_runs_and_resumes(client, serial, tmp_path):
    scenes = grid_scenes(GRID)
    table = dem.sweep(scenes, tmp_path / "sw", client=client, progress=False)
    assert list(table.columns[:len(SUMMARY_COLUMNS)]) == list(SUMMARY_COLUMNS)
    assert (table["status"] == "done").all()
    assert table["seed"].tolist() == [1, 1, 2, 2]
    for _, row in table.iterrows():
        check_run(tmp_path / "sw" / row["run"], serial[row["run"]][0], row)
    back = pd.read_parquet(tmp_path / "sw" / "summary.parquet")
    assert back["ucs_Pa"].tolist() == table["ucs_Pa"].tolist()
    # a second call skips every finished run and leaves its files alone
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "sw").rglob("history.csv")}
    again = dem.sweep(scenes, tmp_path / "sw", client=client, progress=False)
    assert (again["status"] == "skipped").all()
    assert again["ucs_Pa"].tolist() == table["ucs_Pa"].tolist()
    assert {p: p.stat().st_mtime_ns for p in stamp} == stamp


def test_killed_worker_keeps_finished_runs(client, serial, tmp_path):
    scenes = grid_scenes(GRID)
    root = tmp_path / "sw"
    box: dict = {}

    def run():
        try:
            box["table"] = dem.sweep(scenes, root, client=client, progress=False)
        except BaseException as exc:  # noqa: BLE001
            box["exc"] = exc

    pids = client.run(os.getpid)
    th = threading.Thread(target=run)
    th.start()
    t0 = time.monotonic()
    while not list(root.glob(f"*/{DONE_FILE}")):
        assert time.monotonic() - t0 < 240, "no run finished"
        time.sleep(0.01)
    n_done = len(list(root.glob(f"*/{DONE_FILE}")))
    os.kill(next(iter(pids.values())), signal.SIGKILL)
    th.join(600)
    assert "exc" not in box, box.get("exc")
    assert n_done < len(scenes)
    table = box["table"]
    assert (table["status"] == "done").all(), table[["run", "status", "error"]]
    for _, row in table.iterrows():
        check_run(root / row["run"], serial[row["run"]][0], row)
    client.wait_for_workers(2, timeout=60)


def test_interrupted_run_resumes_from_its_checkpoint(client, serial, tmp_path):
    """A run stopped midway (as a periodic or Ctrl-C checkpoint leaves it) is continued."""
    scenes = grid_scenes(GRID)
    name, sc = next(iter(scenes.items()))
    folder = tmp_path / "sw" / name
    folder.mkdir(parents=True)
    sim = dem.Simulation(sc, threads=1)
    sim.run(max_steps=300, progress=False)
    sim.stop_reason = ""             # what a checkpoint written inside run() holds
    sim.save(folder / "checkpoint.npz")
    assert dem.Simulation.load(folder / "checkpoint.npz").step == 300
    table = dem.sweep({name: sc}, tmp_path / "sw", client=client, progress=False)
    assert table["status"].tolist() == ["done"]
    check_run(folder, serial[name][0], table.iloc[0])


def test_sweep_cli(tmp_path, serial):
    grid = tmp_path / "grid.json"
    g = {**GRID, "grid": {"seed": [2], "material.pb_ten": [150e6]}}
    grid.write_text(json.dumps(g))
    rc = main(["sweep", str(grid), "-o", str(tmp_path / "sw"), "--workers", "1", "--quiet"])
    assert rc == 0
    table = pd.read_csv(tmp_path / "sw" / "summary.csv")
    same = list(serial)[2]                 # seed 2, pb_ten 150 MPa (another run name: the
    check_run(tmp_path / "sw" / table["run"].iloc[0], serial[same][0], table.iloc[0])  # tag)
    assert main(["sweep", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "x")]) == 2
    assert np.isfinite(table["wall_seconds"]).all()
