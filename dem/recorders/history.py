"""History recorder: step, time, strain, stress (mean, top, bottom platen) and the crack count.

Always attached; one row every ``scene.record.history_every`` steps and at the step a stop rule
fires (``RunResult.history``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from dem._kernels.record import INHIST, NHIST
from dem._kernels.state import HistoryBuf
from dem.recorders.base import Recorder

__all__ = ["History"]


class History(Recorder):
    """The stress-strain history (Pa, -) of the platens."""

    name = "history"
    slot = "history"

    def __init__(self, every: int):
        self.every = 0  # kernel cadence, not a Python-side one
        self.history_every = int(every)
        self.parts: list[np.ndarray] = []

    def buffer(self, sim, nsteps: int) -> HistoryBuf:
        sim.state.clock.ris[INHIST] = 0
        return HistoryBuf(np.zeros((nsteps // self.history_every + 2, NHIST)),
                          self.history_every)

    def collect(self, sim, buf: HistoryBuf) -> None:
        nh = int(sim.state.clock.ris[INHIST])
        if nh:
            self.parts.append(buf.hist[:nh].copy())

    def rows(self) -> np.ndarray:
        return np.concatenate(self.parts) if self.parts else np.zeros((0, NHIST))

    def state(self, sim):
        return {"rows": self.rows()}, {}

    def restore(self, sim, arrays, meta) -> None:
        h = np.array(arrays["rows"])
        self.parts = [h] if h.shape[0] else []

    def result(self, sim) -> dict:
        h = self.rows()
        return {"history": pd.DataFrame({
            "step": h[:, 0].astype(np.int64), "time": h[:, 1], "strain": h[:, 2],
            "stress": h[:, 3], "stress_top": h[:, 4], "stress_bottom": h[:, 5],
            "cracks": h[:, 6].astype(np.int64)})}
