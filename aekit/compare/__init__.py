"""Side-by-side comparison of AE catalogues: lab hits, PVBM hits, MTM events, any catalogue.

:func:`compare` puts every catalogue on one axis (strain, time, or either normalised to the peak
of the stress-strain curve), computes one table of metrics and draws the figures of the source
paper's comparison (its figures 4, 10 and 11-13): AE hits per bin, cumulative energy, sliding
b-values, each with the stress-strain curve on a twin axis, plus the normalised cumulative curves
that the similarity scores compare.

Definitions (all on the comparison axis ``x``; ``x_peak`` is the axis value at the peak stress of
the catalogue's curve, or, without a curve, at the catalogue's last row; ``u = x / x_peak``):

pre-peak stage
    rows with ``u < stage_fraction`` (default 0.7: 70 % of the peak strain or time).
peak stage
    rows with ``stage_fraction <= u <= 1 + post_peak`` (default ``post_peak = 0.05``: the peak
    and a short post-peak window of 5 % of the peak position).
post-peak
    rows after the peak stage.
onset
    ``x`` of the ``k``-th row in axis order, ``k = max(1, ceil(onset_fraction * n))`` (default
    1 %): where the cumulative count reaches ``onset_fraction`` of the total.
last b-value drop
    the last downswing of the sliding b-value series (in axis order) of at least ``b_drop``
    (default 0.2), found with a zig-zag filter: a downswing runs from a local maximum to the
    following local minimum and ends when b rises by ``b_drop`` again (or at the series' end).
similarity
    the normalised cumulative hit curve of a catalogue is the fraction of its rows at or before
    ``x`` (its empirical distribution function); the energy curve weights each row by its energy.
    ``spearman_*`` is the Spearman rank correlation of two such curves sampled on a common grid
    of ``grid`` points over the rows' joint ``x`` range; ``ks_*`` is the Kolmogorov-Smirnov
    distance, the largest absolute difference of the two distribution functions (exact, over all
    row positions). Identical catalogues give Spearman 1 and KS 0. Both curves only rise, so
    their ranks differ only where one is flat and the other rises: ``spearman_hits`` and
    ``spearman_energy`` are close to 1 for most pairs (and equal to each other when all energies
    are positive); the KS distances discriminate. ``spearman_rate_*`` correlates the per-bin hit
    counts (energies) of the ``bins`` common bins instead: the shape of the histograms.
energy ratios
    only between catalogues whose energy unit (``attrs['units']['energy']``) is stated and equal
    and whose energy kind (``attrs['energy_kind']``: electrical at the sensor, PVBM kinetic, MTM
    radiated; :data:`aekit.catalogue.ENERGY_KINDS`) is the same; otherwise the ratio is NaN and
    ``energy_note`` says why. Energies of different kinds are compared by the shape of their
    cumulative curves only (``ks_energy``, ``spearman_energy``), never divided.

The package's modules are its jobs: :mod:`~aekit.compare.curves` (load curves and their units),
:mod:`~aekit.compare.metrics` (pure functions over arrays), :mod:`~aekit.compare.stages`,
:mod:`~aekit.compare.align` (a catalogue on the axis), :mod:`~aekit.compare.bvalues` (b-value
glue), :mod:`~aekit.compare.core` (:func:`compare`), :mod:`~aekit.compare.figdata` (the tables the
figures are drawn from), :mod:`~aekit.compare.result` (:class:`Comparison`) and
:mod:`~aekit.compare.report` (Markdown and self-contained HTML).

Examples
--------
>>> import numpy as np
>>> from aekit.catalogue import make_catalogue
>>> t = np.linspace(0.0, 10.0, 200)
>>> a = make_catalogue({"time": t, "energy": np.ones(200)}, source="mtm", units={"energy": "J"})
>>> b = make_catalogue({"time": t, "energy": np.full(200, 0.05)}, source="mtm",
...                    units={"energy": "J"})
>>> comp = compare({"small": b, "mtm": a}, x="time", bvalue=False)
>>> round(float(comp.pairs.loc["small/mtm", "energy_ratio"]), 12)
0.05
>>> float(comp.pairs.loc["small/mtm", "ks_hits"])
0.0

PVBM (kinetic) and MTM (radiated) energies are both in J but of different kinds:

>>> p = make_catalogue({"time": t, "energy": np.full(200, 0.05)}, source="pvbm",
...                    units={"energy": "J"})
>>> comp = compare({"pvbm": p, "mtm": a}, x="time", bvalue=False)
>>> comp.pairs.loc["pvbm/mtm", "energy_note"], float(comp.pairs.loc["pvbm/mtm", "ks_energy"])
('not comparable: kinetic vs radiated energy', 0.0)
"""

from __future__ import annotations

from aekit.compare.bvalues import CONTINUOUS_FMD_BIN
from aekit.compare.core import X_AXES, compare
from aekit.compare.curves import read_curve
from aekit.compare.figdata import MAX_CURVE_POINTS
from aekit.compare.metrics import ks_distance, last_drop, onset, spearman_on_grid
from aekit.compare.result import FIGURE_FORMATS, METRIC_UNITS, Comparison
from aekit.compare.stages import stage_masks

__all__ = ["compare", "Comparison", "read_curve", "ks_distance", "spearman_on_grid",
           "last_drop", "onset", "stage_masks", "X_AXES", "METRIC_UNITS", "FIGURE_FORMATS",
           "CONTINUOUS_FMD_BIN", "MAX_CURVE_POINTS"]
