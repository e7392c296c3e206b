"""Put one catalogue on the comparison axis: strain from the curve, the peak, the axis values.

:func:`align` returns an :class:`Aligned` catalogue: its rows sorted by axis position ``x``
(strain or time, optionally normalised by its value at the peak stress), with strain
interpolated from the load curve where the catalogue lacks it and ``magnitude`` from
``amplitude_db / 20`` where that is missing, and the energy with its unit and kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue, default_energy_kind, make_catalogue
from aekit.errors import ParameterError

__all__ = ["Aligned", "align", "energy_note"]


@dataclass
class Aligned:
    """One catalogue on the comparison axis (rows sorted by axis position)."""

    name: str
    cat: Catalogue                  # the input rows (sorted) with strain/magnitude filled in
    x: np.ndarray                   # axis position of each row
    basis: str                      # "strain" or "time": what x is (normalised or not)
    peak_from: str                  # "curve" or "end"
    peak_time: float
    peak_strain: float
    peak_stress: float
    peak_x: float
    peak_basis: float               # value of the basis quantity at the peak
    energy: np.ndarray | None
    energy_unit: str | None
    energy_kind: str | None
    curve: pd.DataFrame | None      # with an added column "x"
    b: pd.DataFrame | None = None   # window table with an added column "x"
    b_note: str = ""


def energy_note(a: Aligned, b: Aligned) -> str:
    """Why the energies of two catalogues cannot be divided ("" where they can).

    Only energies of the same kind (``attrs['energy_kind']``: electrical, kinetic, radiated...)
    and the same stated unit are divided.
    """
    if a.energy is None or b.energy is None:
        return "no energy column"
    if a.energy_unit is None or b.energy_unit is None:
        return "energy unit not stated"
    if a.energy_unit != b.energy_unit:
        return f"not comparable: {a.energy_unit} vs {b.energy_unit}"
    if a.energy_kind is None or b.energy_kind is None:
        return "energy kind not stated"
    if a.energy_kind != b.energy_kind:
        return f"not comparable: {a.energy_kind} vs {b.energy_kind} energy"
    return ""


def _as_catalogue(name: str, cat: Any) -> Catalogue:
    if not isinstance(cat, pd.DataFrame):
        raise ParameterError(f"catalogues[{name!r}]", type(cat).__name__,
                             "must be a Catalogue (or DataFrame) of hits/events")
    if not isinstance(cat, Catalogue):
        cat = make_catalogue(cat, source="detected")
    if "time" not in cat.columns:
        raise ParameterError(f"catalogues[{name!r}]", list(cat.columns)[:8],
                             "needs a 'time' column [s]")
    if len(cat) == 0:
        raise ParameterError(f"catalogues[{name!r}]", "0 rows", "an empty catalogue cannot be "
                                                                "compared")
    return cat.copy()


def _fill_strain_and_magnitude(cat: Catalogue, time: np.ndarray,
                               curve: pd.DataFrame | None) -> np.ndarray | None:
    """Strain from the column, its missing values from the curve; magnitude from A_dB / 20."""
    strain = None
    if "strain" in cat.columns:
        strain = pd.to_numeric(cat["strain"], errors="coerce").to_numpy(np.float64)
    if curve is not None and "strain" in curve.columns:
        interp = np.interp(time, curve["time"].to_numpy(), curve["strain"].to_numpy())
        strain = interp if strain is None else np.where(np.isfinite(strain), strain, interp)
    if strain is not None and not np.any(np.isfinite(strain)):
        strain = None
    if strain is not None:
        cat["strain"] = strain
    if "amplitude_db" in cat.columns:
        from_db = pd.to_numeric(cat["amplitude_db"], errors="coerce") / 20.0
        if "magnitude" not in cat.columns:
            cat["magnitude"] = from_db
        else:
            cat["magnitude"] = pd.to_numeric(cat["magnitude"], errors="coerce").fillna(from_db)
    return strain


def _basis(name: str, x: str, strain: np.ndarray | None) -> str:
    """What the axis measures for this catalogue: ``"strain"`` or ``"time"``."""
    if x == "time":
        return "time"
    if x == "strain":
        if strain is None:
            raise ParameterError(f"catalogues[{name!r}]", "no strain",
                                 "x='strain' needs a 'strain' column or a curve with strain for "
                                 "every catalogue; use x='time' or x='normalised'")
        basis = "strain"
    else:  # normalised: strain where every row has it, else time
        basis = "strain" if strain is not None and np.all(np.isfinite(strain)) else "time"
    if basis == "strain" and not np.all(np.isfinite(strain)):
        raise ParameterError(f"catalogues[{name!r}].strain",
                             f"{int((~np.isfinite(strain)).sum())} non-finite value(s)",
                             "give a curve with strain to fill them, or use x='time'")
    return basis


def _peak(curve: pd.DataFrame | None, basis: str, time: np.ndarray,
          strain: np.ndarray | None) -> tuple[dict[str, Any], np.ndarray | None]:
    """Peak time/strain/stress and the basis value there; the curve on the basis axis."""
    base = strain if basis == "strain" else time
    if curve is None:
        j = int(np.argmax(base))
        return {"peak_time": float(time[j]),
                "peak_strain": float(strain[j]) if strain is not None else float("nan"),
                "peak_stress": float("nan"), "peak_basis": float(base[j]),
                "peak_from": "end"}, None
    i = int(np.argmax(curve["stress"].to_numpy()))
    peak_time = float(curve["time"].iloc[i])
    peak_strain = float(curve["strain"].iloc[i]) if "strain" in curve.columns else float("nan")
    if basis == "strain" and "strain" not in curve.columns:
        # the catalogue has strain but the curve does not: the strain at the peak time
        order = np.argsort(time, kind="stable")
        peak_strain = float(np.interp(peak_time, time[order], strain[order]))
        curve_base = np.interp(curve["time"].to_numpy(), time[order], strain[order])
    else:
        curve_base = curve[basis].to_numpy()
    return {"peak_time": peak_time, "peak_strain": peak_strain,
            "peak_stress": float(curve["stress"].iloc[i]),
            "peak_basis": peak_strain if basis == "strain" else peak_time,
            "peak_from": "curve"}, curve_base


def _energy(name: str, cat: Catalogue) -> np.ndarray | None:
    if "energy" not in cat.columns:
        return None
    energy = pd.to_numeric(cat["energy"], errors="coerce").to_numpy(np.float64)
    if np.any(energy[np.isfinite(energy)] < 0):
        raise ParameterError(f"catalogues[{name!r}].energy", "negative values",
                             "energies must be >= 0")
    return energy if np.any(np.isfinite(energy)) else None


def align(name: str, cat: Any, curve: pd.DataFrame | None, x: str) -> Aligned:
    """Put catalogue ``cat`` (with its checked load curve or None) on axis ``x``."""
    cat = _as_catalogue(name, cat)
    time = pd.to_numeric(cat["time"], errors="coerce").to_numpy(np.float64)
    if not np.all(np.isfinite(time)):
        raise ParameterError(f"catalogues[{name!r}].time",
                             f"{int((~np.isfinite(time)).sum())} non-finite value(s)",
                             "every row needs a finite time")
    strain = _fill_strain_and_magnitude(cat, time, curve)
    basis = _basis(name, x, strain)
    peak, curve_x = _peak(curve, basis, time, strain)
    peak_basis = peak["peak_basis"]
    if not (math.isfinite(peak_basis) and peak_basis > 0):
        raise ParameterError(f"catalogues[{name!r}]", f"peak {basis} {peak_basis!r}",
                             f"the peak (or end) {basis} must be > 0: the axis origin is the "
                             "start of loading")
    base = strain if basis == "strain" else time
    if x == "normalised":
        xs, peak_x = base / peak_basis, 1.0
        curve_x = None if curve_x is None else curve_x / peak_basis
    else:
        xs, peak_x = base, peak_basis
    order = np.argsort(xs, kind="stable")
    cat = cat.iloc[order].reset_index(drop=True)
    energy = _energy(name, cat)
    cv = None
    if curve is not None:
        cv = curve.copy()
        cv["x"] = curve_x
    unit = cat.attrs.get("units", {}).get("energy")
    kind = cat.attrs.get("energy_kind") if "energy_kind" in cat.attrs else \
        default_energy_kind(str(cat.attrs.get("source")), cat.attrs.get("units"))
    return Aligned(name=name, cat=cat, x=xs[order], basis=basis, peak_x=peak_x,
                   energy=energy, energy_unit=str(unit) if unit and energy is not None else None,
                   energy_kind=kind if energy is not None else None, curve=cv, **peak)
