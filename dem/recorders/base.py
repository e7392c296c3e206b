"""The recorder protocol: what a plug-in that records one quantity of a run implements.

A recorder is attached to a :class:`~dem.stepper.Simulation` only when the scene asks for it
(:func:`dem.recorders.attach`). It owns its buffers, its part of the checkpoint and its piece of
the result and of the run folder. Two kinds:

* *kernel* recorders (history, cracks, PVBM sensors, MTM events) fill a buffer group of
  :mod:`dem._kernels.state` inside the step kernel (``slot`` names the kernel argument,
  :meth:`Recorder.buffer` gives the group for the next kernel call, :meth:`Recorder.collect`
  takes what it wrote);
* *cadence* recorders (snapshots, kinetic energy) set ``every`` and read the state in Python at
  every multiple of ``every`` steps (:meth:`Recorder.sample`); the run loop ends a kernel call
  there. Kernel calls can end anywhere without changing any result, so a cadence recorder
  never changes what the others record.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """Base class: every hook is optional and does nothing by default.

    Attributes
    ----------
    name : str
        Key of the recorder in checkpoints, ``RunResult.records`` and the manifest.
    slot : str or None
        The kernel buffer this recorder fills (``"history"``, ``"cracks"``, ``"sensors"``,
        ``"mtm"``), None for a cadence recorder.
    every : int
        Cadence in steps of :meth:`sample` (0: never).
    """

    name: str = ""
    slot: str | None = None
    every: int = 0

    def start(self, sim) -> None:
        """Allocate buffers for a fresh run (the state is at step 0)."""

    def begin_run(self, sim) -> None:
        """Called at the start of every :meth:`Simulation.run` (e.g. an initial sample)."""

    def buffer(self, sim, nsteps: int):
        """Buffer group for a kernel call of at most ``nsteps`` steps (kernel recorders)."""
        raise NotImplementedError

    def collect(self, sim, buf) -> None:
        """Take what the kernel wrote into ``buf``."""

    def new_cracks(self, sim, first: int, last: int) -> None:
        """Cracks ``first .. last - 1`` of the crack record appeared in the last kernel call."""

    def after_kernel(self, sim) -> None:
        """After each kernel call (and its crack hooks), before a neighbour-list rebuild."""

    def rebuilt(self, sim, old_keys: np.ndarray) -> None:
        """The pair list was rebuilt; ``old_keys`` are the previous pair keys."""

    def sample(self, sim) -> None:
        """Cadence recorders: record at this step (a multiple of ``every``)."""

    def state(self, sim) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Checkpoint part: arrays and JSON-able metadata that :meth:`restore` takes back."""
        return {}, {}

    def restore(self, sim, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Resume from :meth:`state` (called after the mechanical state is restored)."""

    def result(self, sim) -> dict[str, Any]:
        """This recorder's piece of the :class:`~dem.result.RunResult` (field name -> value).

        Keys that are not ``RunResult`` fields go to ``RunResult.records``.
        """
        return {}

    def write(self, result, folder: Path) -> list[str]:
        """Write this recorder's files of a run folder (atomically); return their names."""
        return []
