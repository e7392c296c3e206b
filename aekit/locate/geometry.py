"""Sensor arrays, specimen outlines and velocity models (SI units: m, m/s).

* :class:`SensorArray`: channel names and positions (2D or 3D), with an optional
  :class:`Outline`; from a small TOML file (:meth:`SensorArray.from_toml`), from traces that carry
  ``stats.position`` (DEM sensor traces, :meth:`SensorArray.from_stream`) or from a mapping.
* :class:`Outline`: a box (2D plate, DEM specimen, prism) or a cylinder (lab core, axis z).
* :class:`Velocity`: homogeneous isotropic speed, or an elliptical transversely isotropic one
  (speed ``v`` along the bedding, ``v_normal`` across it), with travel times and their gradient.

Sensor positions in file formats: Vallen's pridb holds no sensor coordinates (its
``acq_setup`` XML has acquisition settings only; positions live in the VisualAE project), AEwin
DTA files read by aekit neither, so lab arrays come from TOML. DEM sensor traces carry their
positions (``stats.position``).

The TOML file (lengths in ``units``, default m)::

    units = "mm"
    [outline]              # optional: kind = "box" with lower/upper, or "cylinder"
    kind = "box"
    lower = [0, 0]
    upper = [300, 300]
    [sensors]              # channel = [x, y] or [x, y, z]
    1 = [0, 0]
    2 = [300, 0]
    [velocity]             # optional: v (m/s), and v_normal + normal for bedding
    v = 5000

Examples
--------
>>> arr = SensorArray.from_mapping({"1": (0, 0), "2": (0.3, 0), "3": (0.3, 0.3)})
>>> arr.dim, arr.names, round(arr.aperture, 4)
(2, ('1', '2', '3'), 0.4243)
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aekit.errors import FormatError, ParameterError

__all__ = ["Outline", "SensorArray", "Velocity", "read_setup"]

FloatArray = npt.NDArray[np.float64]

_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6}


@dataclass(frozen=True)
class Outline:
    """The specimen's shape, for grid bounds, the ``outside`` flag and figures.

    Parameters
    ----------
    kind : {"box", "cylinder"}
        ``"box"``: ``lower <= p <= upper`` per axis (2D or 3D). ``"cylinder"``: 3D, axis along
        z, ``|p_xy - centre| <= radius`` and ``lower[0] <= z <= upper[0]``.
    lower, upper : tuple of float
        Box corners (m); for a cylinder ``(z_min,)`` and ``(z_max,)``.
    centre : (float, float)
        Cylinder axis position (m).
    radius : float
        Cylinder radius (m).

    Examples
    --------
    >>> o = Outline("box", (0.0, 0.0), (0.05, 0.1))
    >>> o.contains(np.array([[0.01, 0.02], [0.06, 0.02]])).tolist()
    [True, False]
    >>> c = Outline.cylinder((0.0, 0.0), 0.025, 0.0, 0.1)
    >>> c.contains(np.array([[0.02, 0.0, 0.05], [0.02, 0.02, 0.05]])).tolist()
    [True, False]
    """

    kind: str
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("box", "cylinder"):
            raise ParameterError("outline.kind", self.kind, "must be 'box' or 'cylinder'")
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lo.shape != hi.shape or lo.ndim != 1 or not np.all(np.isfinite(lo)) or \
                not np.all(hi > lo):
            raise ParameterError("outline", (self.lower, self.upper),
                                 "need finite lower < upper corners of equal length")
        if self.kind == "box" and lo.size not in (2, 3):
            raise ParameterError("outline.lower", self.lower, "a box is 2D or 3D")
        if self.kind == "cylinder" and (lo.size != 1 or not self.radius > 0):
            raise ParameterError("outline", (self.lower, self.radius),
                                 "a cylinder needs a z range (one value each) and a radius > 0")

    @classmethod
    def box(cls, lower: Sequence[float], upper: Sequence[float]) -> Outline:
        """A 2D rectangle or 3D box (m)."""
        return cls("box", tuple(float(v) for v in lower), tuple(float(v) for v in upper))

    @classmethod
    def cylinder(cls, centre: Sequence[float], radius: float, z_min: float,
                 z_max: float) -> Outline:
        """A cylinder with its axis along z (m)."""
        return cls("cylinder", (float(z_min),), (float(z_max),),
                   (float(centre[0]), float(centre[1])), float(radius))

    @property
    def dim(self) -> int:
        """2 or 3."""
        return 3 if self.kind == "cylinder" else len(self.lower)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Bounding box corners (m)."""
        if self.kind == "box":
            return np.asarray(self.lower, float), np.asarray(self.upper, float)
        cx, cy = self.centre
        r = self.radius
        return (np.array([cx - r, cy - r, self.lower[0]]),
                np.array([cx + r, cy + r, self.upper[0]]))

    def contains(self, points: npt.ArrayLike, tol: float = 0.0) -> npt.NDArray[np.bool_]:
        """Whether each point (rows, m) lies inside, within ``tol`` (m)."""
        p = np.atleast_2d(np.asarray(points, float))
        if p.shape[1] != self.dim:
            raise ParameterError("points", p.shape, f"need {self.dim} coordinates per point")
        if self.kind == "box":
            lo, hi = self.bounds()
            return np.all((p >= lo - tol) & (p <= hi + tol), axis=1)
        r = np.hypot(p[:, 0] - self.centre[0], p[:, 1] - self.centre[1])
        return (r <= self.radius + tol) & (p[:, 2] >= self.lower[0] - tol) & \
            (p[:, 2] <= self.upper[0] + tol)

    def xy_polygon(self) -> FloatArray:
        """The outline in the x-y plane as a closed polygon (for figures), m."""
        if self.kind == "cylinder":
            a = np.linspace(0, 2 * np.pi, 121)
            return np.c_[self.centre[0] + self.radius * np.cos(a),
                         self.centre[1] + self.radius * np.sin(a)]
        (x0, y0), (x1, y1) = self.lower[:2], self.upper[:2]
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])


@dataclass(frozen=True, eq=False)
class SensorArray:
    """Sensor names (the catalogue's ``channel`` values) and positions (m).

    Parameters
    ----------
    names : tuple of str
    positions : ndarray, shape (n, 2) or (n, 3)
    outline : Outline, optional
        The specimen; without it the grid search spans the array's bounding box.
    """

    names: tuple[str, ...]
    positions: FloatArray
    outline: Outline | None = None
    _index: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        pos = np.array(self.positions, dtype=np.float64)
        names = tuple(str(n) for n in self.names)
        if pos.ndim != 2 or pos.shape[1] not in (2, 3) or pos.shape[0] != len(names):
            raise ParameterError("positions", pos.shape,
                                 f"need one (x, y) or (x, y, z) row per sensor ({len(names)})")
        if not np.all(np.isfinite(pos)):
            raise ParameterError("positions", "non-finite", "sensor positions must be finite")
        if len(set(names)) != len(names):
            raise ParameterError("names", names, "sensor names must be unique")
        if len(names) < 2:
            raise ParameterError("names", names, "an array needs at least two sensors")
        if self.outline is not None and self.outline.dim != pos.shape[1]:
            raise ParameterError("outline", self.outline.kind,
                                 f"is {self.outline.dim}D but the sensors are {pos.shape[1]}D")
        pos.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_index", {n: k for k, n in enumerate(names)})

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, sensors: Mapping[Any, Sequence[float]], *, scale: float = 1.0,
                     outline: Outline | None = None) -> SensorArray:
        """From ``{channel: (x, y[, z])}``; ``scale`` converts to m (e.g. 1e-3 for mm)."""
        names = [str(k) for k in sensors]
        rows = [tuple(float(v) * scale for v in p) for p in sensors.values()]
        if len({len(r) for r in rows}) > 1:
            raise ParameterError("sensors", sorted({len(r) for r in rows}),
                                 "all sensors need the same number of coordinates")
        return cls(tuple(names), np.array(rows, dtype=np.float64), outline)

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> SensorArray:
        """Read the TOML layout of the module docstring (``[sensors]``, optional ``[outline]``)."""
        return read_setup(path)[0]

    @classmethod
    def from_stream(cls, stream: Any, *, dim: int = 2, outline: Outline | None = None
                    ) -> SensorArray:
        """From traces with ``stats.position`` (DEM sensor traces); the channel is the name.

        Examples
        --------
        >>> from aekit.core import Trace
        >>> trs = [Trace(np.zeros(3), channel=c, position=(x, 0.05, 0.0))
        ...        for c, x in (("d", 0.0), ("f", 0.05))]
        >>> SensorArray.from_stream(trs).positions.tolist()
        [[0.0, 0.05], [0.05, 0.05]]
        """
        names, rows = [], []
        for tr in stream:
            pos = tr.stats.position
            if pos is None:
                raise ParameterError("stream", tr.stats.channel,
                                     "trace has no stats.position; give the layout as TOML")
            names.append(str(tr.stats.channel))
            rows.append(tuple(float(v) for v in tuple(pos)[:dim]))
        return cls(tuple(names), np.array(rows), outline)

    # -- views ----------------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """2 or 3."""
        return int(self.positions.shape[1])

    def __len__(self) -> int:
        return len(self.names)

    def __contains__(self, name: object) -> bool:
        return str(name) in self._index

    def index(self, names: Sequence[Any]) -> npt.NDArray[np.int64]:
        """Row of each channel name (ParameterError for an unknown one)."""
        try:
            return np.array([self._index[str(n)] for n in names], dtype=np.int64)
        except KeyError as exc:
            raise ParameterError("channel", exc.args[0],
                                 f"has no sensor position (array: {list(self.names)})") from None

    @property
    def aperture(self) -> float:
        """Largest sensor-to-sensor distance (m)."""
        d = self.positions[:, None, :] - self.positions[None, :, :]
        return float(np.sqrt((d * d).sum(-1)).max())

    @property
    def spacing(self) -> float:
        """Mean distance from each sensor to its nearest neighbour (m)."""
        d = self.positions[:, None, :] - self.positions[None, :, :]
        r = np.sqrt((d * d).sum(-1))
        np.fill_diagonal(r, np.inf)
        return float(r.min(axis=1).mean())

    def subset(self, names: Sequence[Any]) -> SensorArray:
        """The array restricted to some channels (same outline)."""
        idx = self.index(names)
        return SensorArray(tuple(self.names[k] for k in idx), self.positions[idx], self.outline)

    def grid_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Bounds of the grid search: the outline's box, else the array's (m)."""
        if self.outline is not None:
            return self.outline.bounds()
        return self.positions.min(axis=0), self.positions.max(axis=0)


@dataclass(frozen=True)
class Velocity:
    r"""Wave speed: homogeneous, isotropic or elliptically transversely isotropic (bedding).

    .. math::
        T(\mathbf d) = \sqrt{\frac{|\mathbf d|^2 - (\mathbf d\cdot\mathbf n)^2}{v^2}
                            + \frac{(\mathbf d\cdot\mathbf n)^2}{v_n^2}}

    with ``d`` the source-to-sensor vector and ``n`` the bedding normal: speed ``v`` along the
    bedding and ``v_normal`` across it, elliptical in between (Thomsen's epsilon = delta, the
    usual approximation for P waves in shale).

    Parameters
    ----------
    v : float
        Isotropic speed, or the speed along the bedding (m/s).
    v_normal : float, optional
        Speed across the bedding (m/s); ``None``: isotropic.
    normal : tuple of float, optional
        Bedding normal (normalised here); default the last axis: y in 2D (horizontal bedding
        planes, as the DEM's ``bedding_dip = 0``), z in 3D (bedding across a core's axis).

    Examples
    --------
    >>> Velocity(4000.0).times(np.zeros(2), np.array([[0.04, 0.0], [0.0, 0.02]])).round(9)
    array([1.e-05, 5.e-06])
    >>> Velocity(4000.0, v_normal=2000.0).times(np.zeros(2), np.array([[0.0, 0.02]])).round(9)
    array([1.e-05])
    """

    v: float
    v_normal: float | None = None
    normal: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("v", "v_normal"):
            val = getattr(self, name)
            if val is None and name == "v_normal":
                continue
            if not (isinstance(val, (int, float, np.floating)) and math.isfinite(val) and val > 0):
                raise ParameterError(f"velocity.{name}", val, "must be a positive speed (m/s)")
        if self.normal is not None:
            n = np.asarray(self.normal, float)
            if n.ndim != 1 or n.size not in (2, 3) or not np.linalg.norm(n) > 0:
                raise ParameterError("velocity.normal", self.normal,
                                     "must be a non-zero 2D or 3D vector")

    @property
    def isotropic(self) -> bool:
        """True without ``v_normal`` (or with ``v_normal == v``)."""
        return self.v_normal is None or self.v_normal == self.v

    @property
    def v_min(self) -> float:
        """Slowest speed (m/s), for association windows."""
        return min(self.v, self.v_normal or self.v)

    def _n(self, dim: int) -> FloatArray:
        if self.normal is None:
            n = np.zeros(dim)
            n[-1] = 1.0
            return n
        n = np.asarray(self.normal, float)
        if n.size != dim:
            raise ParameterError("velocity.normal", self.normal, f"need a {dim}D vector")
        return n / np.linalg.norm(n)

    def times(self, sources: npt.ArrayLike, sensors: npt.ArrayLike) -> FloatArray:
        """Travel times (s), shape ``sources.shape[:-1] + (n_sensors,)``."""
        s = np.asarray(sources, float)
        p = np.asarray(sensors, float)
        d = p - s[..., None, :]
        r2 = np.einsum("...i,...i->...", d, d)
        if self.isotropic:
            return np.sqrt(r2) / self.v
        dn = d @ self._n(p.shape[-1])
        return np.sqrt(r2 / self.v ** 2 + dn * dn * (1.0 / self.v_normal ** 2 - 1.0 / self.v ** 2))

    def gradient(self, source: npt.ArrayLike, sensors: npt.ArrayLike
                 ) -> tuple[FloatArray, FloatArray]:
        """Travel times (n,) and their gradient with respect to the source position (n, dim)."""
        s = np.asarray(source, float)
        p = np.asarray(sensors, float)
        d = p - s
        T = self.times(s, p)
        Ts = np.where(T > 0, T, np.inf)
        if self.isotropic:
            g = -d / (self.v ** 2 * Ts[:, None])
        else:
            n = self._n(p.shape[-1])
            dn = d @ n
            c = 1.0 / self.v_normal ** 2 - 1.0 / self.v ** 2
            g = -(d / self.v ** 2 + c * dn[:, None] * n[None, :]) / Ts[:, None]
        return T, g


def _read_toml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FormatError(path, "no such file")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(path, f"not valid TOML ({exc})") from None


def read_setup(path: str | os.PathLike) -> tuple[SensorArray, Velocity | None]:
    """Read a location setup TOML (module docstring): the sensor array and, if given, velocity.

    Raises
    ------
    FormatError
        Unreadable file, unknown units, missing or malformed ``[sensors]``.
    """
    path = Path(path)
    d = _read_toml(path)
    unit = d.get("units", "m")
    if unit not in _UNITS:
        raise FormatError(path, f"units = {unit!r}: use one of {sorted(_UNITS)}")
    scale = _UNITS[unit]
    sens = d.get("sensors")
    if not isinstance(sens, dict) or not sens:
        raise FormatError(path, "needs a [sensors] table of channel = [x, y(, z)]")
    for k, v in sens.items():
        if not (isinstance(v, list) and len(v) in (2, 3) and
                all(isinstance(c, (int, float)) for c in v)):
            raise FormatError(path, f"[sensors] {k} = {v!r}: need [x, y] or [x, y, z] numbers")
    outline = None
    o = d.get("outline")
    try:
        if isinstance(o, dict):
            kind = o.get("kind", "box")
            if kind == "box":
                outline = Outline.box([v * scale for v in o["lower"]],
                                      [v * scale for v in o["upper"]])
            elif kind == "cylinder":
                outline = Outline.cylinder([v * scale for v in o["centre"]], o["radius"] * scale,
                                           o["z"][0] * scale, o["z"][1] * scale)
            else:
                raise FormatError(path, f"[outline] kind = {kind!r}: use 'box' or 'cylinder'")
        arr = SensorArray.from_mapping(sens, scale=scale, outline=outline)
        vel = None
        v = d.get("velocity")
        if isinstance(v, (int, float)):
            vel = Velocity(float(v))
        elif isinstance(v, dict):
            vel = Velocity(float(v["v"]), None if "v_normal" not in v else float(v["v_normal"]),
                           None if "normal" not in v else tuple(v["normal"]))
    except KeyError as exc:
        raise FormatError(path, f"missing key {exc.args[0]!r} in [outline] or [velocity]") from None
    except ParameterError as exc:
        raise FormatError(path, str(exc)) from None
    return arr, vel
