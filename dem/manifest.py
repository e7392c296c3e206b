"""The run folder's manifest: which run each file belongs to, and whether the run finished.

``manifest.json`` (written atomically, first thing in a new folder and after every change):

* ``run_id``: a random id of the run (also stored in its checkpoints);
* ``status``: ``"running"`` until every output is written, then ``"finished"``; a folder left
  by a killed run says ``"running"`` (unfinished: resume it, or start again with ``force``);
* ``checkpoint_step``: the step of the last checkpoint (null before the first one);
* ``files``: ``name -> {"run_id", "sha256"}`` for every file the run wrote, so a file that
  does not match is recognisably not this run's.

A folder that holds files of another run (another ``run_id``, or run files without a
manifest) is refused unless ``force`` is given, which first removes those files. Temp files
that a killed run left (``.<name>.<random>.tmp`` of :func:`aekit.utils.atomic_write`) are
removed when a run starts or resumes in the folder.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> m = Manifest.create(d)
>>> (d / "a.txt").write_text("x") and m.add("a.txt")
>>> m.finish(); read_manifest(d)["status"], sorted(read_manifest(d)["files"])
('finished', ['a.txt'])
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import uuid
from pathlib import Path
from typing import Any

from aekit.errors import FormatError, ParameterError
from aekit.utils import atomic_write, sha256_file

__all__ = ["Manifest", "read_manifest", "claim_folder", "remove_stale_temps", "RUN_FILES",
           "MANIFEST"]

MANIFEST = "manifest.json"
#: files a run folder may hold (plug-in recorders add their own, listed in the manifest)
RUN_FILES = ("scene.json", "summary.json", "history.csv", "history.parquet", "cracks.parquet",
             "stress_strain.png", "checkpoint.npz", "sensors.npz", "sensor_strain.npy",
             "pvbm_hits.parquet", "mtm_events.parquet", "snapshots.npz", "kinetic.csv", MANIFEST)
_TEMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")


def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The manifest of a run folder, or None when there is none."""
    p = Path(folder) / MANIFEST
    if not p.exists():
        return None
    try:
        m = json.loads(p.read_text())
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise FormatError(p, f"unreadable run manifest ({exc})") from None
    if not isinstance(m, dict) or not isinstance(m.get("run_id"), str):
        raise FormatError(p, "not a run manifest (no run_id)")
    return m


def remove_stale_temps(folder: str | Path) -> list[str]:
    """Delete the atomic-write temp files a killed run left in ``folder``; return their names."""
    gone = []
    for p in Path(folder).iterdir():
        if p.is_file() and _TEMP.match(p.name):
            p.unlink(missing_ok=True)
            gone.append(p.name)
    return sorted(gone)


def claim_folder(folder: Path, run_id: str | None, force: bool) -> None:
    """Refuse (ParameterError) a folder that holds another run's files, unless ``force``.

    ``run_id`` is the id of the run that will write here (None: a new run, so any run file is
    another run's). With ``force`` the other run's files are deleted.
    """
    m = read_manifest(folder)
    theirs = [p.name for p in folder.iterdir() if p.name in RUN_FILES]
    if m is not None:
        theirs = sorted(set(theirs) | {n for n in m.get("files", {}) if (folder / n).exists()})
    if not theirs or (m is not None and run_id is not None and m["run_id"] == run_id):
        return
    if not force:
        who = f"run {m['run_id']} ({m.get('status')})" if m is not None else "another run"
        raise ParameterError("output", str(folder),
                             f"holds files of {who}: {', '.join(theirs[:4])}"
                             f"{'...' if len(theirs) > 4 else ''}; resume it, choose another "
                             "folder, or force a new run (removes them)")
    for name in theirs:
        (folder / name).unlink(missing_ok=True)


class Manifest:
    """The manifest of one run in one folder (see the module docstring)."""

    def __init__(self, folder: Path, data: dict[str, Any]):
        self.folder = folder
        self.data = data

    @classmethod
    def create(cls, folder: str | Path, run_id: str | None = None) -> Manifest:
        """Start the manifest of a new run (``status = "running"``)."""
        now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        m = cls(Path(folder), {"run_id": run_id or uuid.uuid4().hex, "status": "running",
                               "created": now, "checkpoint_step": None, "files": {}})
        m.write()
        return m

    @classmethod
    def open(cls, folder: str | Path, run_id: str) -> Manifest:
        """Continue the manifest of run ``run_id`` in ``folder`` (a fresh one if there is none)."""
        folder = Path(folder)
        m = read_manifest(folder)
        if m is None or m["run_id"] != run_id:
            return cls.create(folder, run_id)
        out = cls(folder, m)
        out.data["status"] = "running"
        out.write()
        return out

    @property
    def run_id(self) -> str:
        return self.data["run_id"]

    def write(self) -> None:
        with atomic_write(self.folder / MANIFEST) as tmp:
            tmp.write_text(json.dumps(self.data, indent=1, sort_keys=True))

    def add(self, *names: str, write: bool = True) -> None:
        """Record files (already written) as this run's."""
        for n in names:
            self.data["files"][n] = {"run_id": self.run_id, "sha256": sha256_file(self.folder / n)}
        if write:
            self.write()

    def checkpoint(self, step: int) -> None:
        """A checkpoint of ``step`` was written."""
        self.data["checkpoint_step"] = int(step)
        self.add("checkpoint.npz")

    def finish(self) -> None:
        """Every output is written: mark the run finished."""
        self.data["status"] = "finished"
        self.data["finished"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self.write()
