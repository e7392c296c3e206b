"""Former home of the simulation object, kept so that ``from dem.engine import ...`` works.

The parts now live in their own modules (see docs/architecture.md): :mod:`dem.stepper`
(:class:`Simulation`), :mod:`dem.result` (:class:`RunResult`), :mod:`dem.properties`
(:func:`estimate_vs`, :func:`young_modulus`), :mod:`dem.state`, :mod:`dem.recorders`,
:mod:`dem.checkpoint`.

Examples
--------
>>> from dem.engine import Simulation
>>> Simulation.__module__
'dem.stepper'
"""

from __future__ import annotations

from dem.properties import estimate_vs, young_modulus
from dem.result import RunResult
from dem.stepper import Simulation

__all__ = ["Simulation", "RunResult", "estimate_vs", "young_modulus"]
