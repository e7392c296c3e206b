"""Snapshot recorder: x, y, vx, vy, spin of every particle and the intact-bond count.

Attached with ``scene.record.snapshot_every = n > 0``; one snapshot at step 0 and every n steps
(``RunResult.snapshots``, ``snapshots.npz``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aekit.utils import atomic_write
from dem.recorders.base import Recorder

__all__ = ["Snapshots"]


class Snapshots(Recorder):
    """Particle states every ``every`` steps."""

    name = "snapshots"

    def __init__(self, every: int):
        self.every = int(every)
        self.snaps: list[tuple[int, np.ndarray, int]] = []

    def begin_run(self, sim) -> None:
        if sim.step == 0 and not self.snaps:
            self.sample(sim)

    def sample(self, sim) -> None:
        self.snaps.append((sim.step, sim.state.particles.ps[:, 0:5].copy(), sim.n_intact_bonds))

    def state(self, sim):
        return {"step": np.array([s[0] for s in self.snaps], np.int64),
                "state": (np.stack([s[1] for s in self.snaps]) if self.snaps
                          else np.zeros((0, sim.n, 5))),
                "intact_bonds": np.array([s[2] for s in self.snaps], np.int64)}, {}

    def restore(self, sim, arrays, meta) -> None:
        self.snaps = [(int(a), np.array(b), int(c)) for a, b, c in
                      zip(arrays["step"], arrays["state"], arrays["intact_bonds"])]

    def result(self, sim) -> dict:
        if not self.snaps:
            return {"snapshots": None}
        return {"snapshots": self.state(sim)[0]}

    def write(self, result, folder: Path) -> list[str]:
        if result.snapshots is None:
            return []
        with atomic_write(folder / "snapshots.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **result.snapshots)
        return ["snapshots.npz"]
