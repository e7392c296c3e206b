"""Crack recorder: one row per bond break (``RunResult.cracks``). Always attached.

Columns of the buffer (NCRACK = 13): step, time, strain, x, y (contact point), mode (1 tensile,
2 shear), i, j, fn, fs, moment (bond force and moment at break), kind (1: smooth joint), pair
index. The buffer holds one row per bond of the specimen, so it never grows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from aekit.utils import atomic_write
from dem._kernels.record import NCRACK
from dem._kernels.state import CrackBuf
from dem.recorders.base import Recorder

__all__ = ["Cracks", "MODES"]

MODES = {1: "tensile", 2: "shear"}


class Cracks(Recorder):
    """Bond breaks of a run."""

    name = "cracks"
    slot = "cracks"

    def __init__(self):
        self.cracks = np.zeros((1, NCRACK))
        self._buf = CrackBuf(self.cracks)

    def start(self, sim) -> None:
        self.cracks = np.zeros((max(1, int((sim.state.contacts.bonded != 0).sum())), NCRACK))
        self._buf = CrackBuf(self.cracks)

    def buffer(self, sim, nsteps: int) -> CrackBuf:
        return self._buf

    def state(self, sim):
        return {"rows": self.cracks}, {}

    def restore(self, sim, arrays, meta) -> None:
        self.cracks = np.array(arrays["rows"])
        self._buf = CrackBuf(self.cracks)

    def result(self, sim) -> dict:
        c = self.cracks[: sim.n_cracks]
        return {"cracks": pd.DataFrame({
            "step": c[:, 0].astype(np.int64), "time": c[:, 1], "strain": c[:, 2],
            "x": c[:, 3], "y": c[:, 4],
            "mode": pd.Categorical([MODES[int(v)] for v in c[:, 5]],
                                   categories=["tensile", "shear"]),
            "i": c[:, 6].astype(np.int64), "j": c[:, 7].astype(np.int64),
            "fn": c[:, 8], "fs": c[:, 9], "moment": c[:, 10], "joint": c[:, 11] != 0})}

    def write(self, result, folder: Path) -> list[str]:
        with atomic_write(folder / "cracks.parquet") as tmp:
            cr = result.cracks.copy()
            cr["mode"] = cr["mode"].astype(str)
            cr.to_parquet(tmp, index=False)
        return ["cracks.parquet"]
