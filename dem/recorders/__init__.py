"""Recorders: plug-ins that record one quantity of a run, attached only when a scene asks.

=============  ================================  =======================================
recorder       attached when                     result / run-folder files
=============  ================================  =======================================
history        always                            ``history`` / history.csv
cracks         always                            ``cracks`` / cracks.parquet
sensors        ``scene.sensors`` has points      ``sensors``, ``sensor_strain`` /
                                                 sensors.npz, sensor_strain.npy,
                                                 pvbm_hits.parquet
mtm            ``scene.record.mtm``              ``events`` / mtm_events.parquet
snapshots      ``scene.record.snapshot_every``   ``snapshots`` / snapshots.npz
(plug-in)      ``scene.record.recorders[name]``  ``records[name]`` / its own files
=============  ================================  =======================================

A plug-in recorder is one module ``dem/recorders/<name>.py`` that defines ``RECORDER``, a
:class:`~dem.recorders.base.Recorder` subclass with a ``from_options(dict)`` class method
(:mod:`dem.recorders.kinetic` is the worked example).

Examples
--------
>>> from dem.presets import longmaxi_shale
>>> [r.name for r in attach(longmaxi_shale(n_particles=500, mtm=True))]
['history', 'cracks', 'mtm']
"""

from __future__ import annotations

import importlib
import re

from aekit.errors import ParameterError
from dem.recorders.base import Recorder
from dem.recorders.cracks import Cracks
from dem.recorders.events import MtmEvents
from dem.recorders.history import History
from dem.recorders.sensors import SensorRecorder
from dem.recorders.snapshots import Snapshots

__all__ = ["Recorder", "attach", "plugin"]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_BUILTIN = ("history", "cracks", "sensors", "mtm", "snapshots", "base", "events")


def plugin(name: str) -> type[Recorder]:
    """The recorder class of plug-in ``name`` (module ``dem.recorders.<name>``, ``RECORDER``)."""
    if not isinstance(name, str) or not _NAME.match(name) or name in _BUILTIN:
        raise ParameterError("record.recorders", name, "not a plug-in recorder name")
    try:
        mod = importlib.import_module(f"dem.recorders.{name}")
    except ModuleNotFoundError:
        raise ParameterError("record.recorders", name,
                             f"no recorder module dem/recorders/{name}.py") from None
    cls = getattr(mod, "RECORDER", None)
    if not (isinstance(cls, type) and issubclass(cls, Recorder)):
        raise ParameterError("record.recorders", name, "its module defines no RECORDER class")
    return cls


def attach(scene) -> list[Recorder]:
    """The recorders a scene asks for, in the order they run (kernel ones first)."""
    rec = scene.record
    out: list[Recorder] = [History(rec.history_every), Cracks()]
    if scene.sensors is not None and scene.sensors.points:
        out.append(SensorRecorder(scene.sensors))
    if rec.mtm:
        out.append(MtmEvents(rec))
    if rec.snapshot_every:
        out.append(Snapshots(rec.snapshot_every))
    for name, options in sorted((rec.recorders or {}).items()):
        out.append(plugin(name).from_options(dict(options or {})))
    return out
