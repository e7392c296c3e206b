"""The DEM-facing part of location: PVBM sensor layouts, P-wave speed, sensor traces -> array.

This is the one module of :mod:`aekit.locate` that knows the DEM (``dem``); it imports ``dem``
only inside functions (``aekit`` never imports ``dem`` at module level) and uses only its public
names (``dem.Sensor``, ``dem.Sensors``, ``dem.paper_sensors``, ``dem.Scene``).

* :func:`location_sensors`: the paper's nine monitoring points a-i plus an optional ring, each
  point recorded twice (x and y velocity), as a ``dem.Sensors`` for ``scene.sensors``;
* :func:`ring_points`: ``n`` points on an ellipse inside the specimen;
* :func:`p_wave_speed`: long-wavelength P-wave speed of a bonded disc packing;
* :func:`combine_components`: x and y traces of one point -> one velocity-magnitude trace, the
  input of the pickers (a P wave arrives along the source direction, unknown beforehand).

Examples
--------
>>> [(n, round(x * 1e3), round(y * 1e3)) for n, x, y in ring_points(0.05, 0.1, 4)]
[('r00', 48, 50), ('r01', 25, 95), ('r02', 2, 50), ('r03', 25, 5)]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from aekit.errors import ParameterError

__all__ = ["ring_points", "location_sensors", "p_wave_speed", "combine_components"]

#: Component suffixes of :func:`location_sensors` channel names (``"a/x"``, ``"r03/y"``).
COMPONENTS = ("x", "y")


def ring_points(width: float, height: float, n: int, *, margin: float = 0.05
                ) -> list[tuple[str, float, float]]:
    """``n`` points evenly spaced in angle on an ellipse inside the specimen ``[0, w] x [0, h]``.

    The ellipse is centred on the specimen with semi-axes ``(1/2 - margin) w`` and
    ``(1/2 - margin) h``; the first point is on the right (+x), then counter-clockwise.

    Parameters
    ----------
    width, height : float
        Specimen size (m).
    n : int
        Number of points (>= 3).
    margin : float
        Distance from the specimen edge as a fraction of its size (keeps points off the platens).

    Returns
    -------
    list of (name, x, y)
        Names ``r00, r01, ...``; positions in m.
    """
    if int(n) != n or n < 3:
        raise ParameterError("ring", n, "a ring needs at least 3 sensors")
    if not (width > 0 and height > 0):
        raise ParameterError("width/height", (width, height), "must be positive (m)")
    if not 0.0 <= margin < 0.5:
        raise ParameterError("margin", margin, "must be in [0, 0.5)")
    a, b = (0.5 - margin) * width, (0.5 - margin) * height
    out = []
    for k in range(int(n)):
        phi = 2.0 * math.pi * k / n
        out.append((f"r{k:02d}", 0.5 * width + a * math.cos(phi), 0.5 * height + b * math.sin(phi)))
    return out


def location_sensors(width: float = 0.05, height: float = 0.1, *, ring: int = 0,
                     paper: bool = True, radius: float = 0.0, every: int = 1) -> Any:
    """A ``dem.Sensors`` for location: the nine paper points and/or a ring, x and y each.

    Every point gets two engine sensors, ``"<point>/x"`` sensing (1, 0) and ``"<point>/y"``
    sensing (0, 1), so that :func:`combine_components` can form the velocity magnitude.

    Parameters
    ----------
    width, height : float
        Specimen size (m).
    ring : int
        Number of ring points (:func:`ring_points`); 0 for none.
    paper : bool
        Include the paper's nine points a-i (:func:`dem.paper_sensors`).
    radius, every : optional
        Passed to ``dem.Sensors`` (averaging radius in m, recording cadence in steps).

    Returns
    -------
    dem.Sensors

    Examples
    --------
    >>> s = location_sensors(ring=3)
    >>> len(s.points), s.points[0].name, s.points[1].name, s.points[-1].name
    (24, 'a/x', 'a/y', 'r02/y')
    """
    import dem

    pts: list[tuple[str, float, float]] = []
    if paper:
        pts += [(p.name, p.x, p.y) for p in dem.paper_sensors(width, height)]
    if ring:
        pts += ring_points(width, height, ring)
    if not pts:
        raise ParameterError("sensors", "none", "ask for the paper points or a ring")
    sensors = []
    for name, x, y in pts:
        sensors.append(dem.Sensor(x=x, y=y, dx=1.0, dy=0.0, name=f"{name}/x"))
        sensors.append(dem.Sensor(x=x, y=y, dx=0.0, dy=1.0, name=f"{name}/y"))
    return dem.Sensors(points=sensors, radius=radius, every=every)


def p_wave_speed(scene: Any, *, coordination: float | None = None,
                 solid_fraction: float = 0.82) -> float:
    r"""Long-wavelength P-wave speed (m/s) of the bonded disc packing of a ``dem.Scene``.

    For a 2D hexagonal lattice of normal and shear contact stiffness ``kn``, ``ks`` (per unit
    thickness, linear part plus parallel bond), :math:`\mu = \frac{\sqrt3}{4}(k_n + k_s)` and
    :math:`\lambda = \frac{\sqrt3}{4}(k_n - k_s)`, so the P-wave modulus is
    :math:`\lambda + 2\mu = \frac{\sqrt3}{4}(3k_n + k_s)`. As ``dem.estimate_vs`` does for the
    shear wave, the moduli are scaled by ``coordination / 6`` and divided by the bulk density
    ``rho * solid_fraction``; ``v_p = v_s \sqrt{(3 k_n + k_s) / (k_n + k_s)}``. An estimate for a
    random packing: fit the speed from known sources (:func:`aekit.locate.fit_velocity`) where
    accuracy matters.

    Parameters
    ----------
    scene : dem.Scene
    coordination : float, optional
        Mean bonds per disc (default 4, as ``dem.estimate_vs``).
    solid_fraction : float

    Examples
    --------
    >>> import dem
    >>> sc = dem.longmaxi_shale(n_particles=1000)
    >>> round(p_wave_speed(sc) / dem.estimate_vs(sc), 3)
    1.483
    """
    import dem

    m = scene.material
    vs = dem.estimate_vs(scene, coordination=4.0 if coordination is None else coordination,
                         solid_fraction=solid_fraction)
    kn = m.emod + m.pb_rmul * m.pb_emod
    ks = m.emod / m.kratio + m.pb_rmul * m.pb_emod / m.pb_kratio
    return float(vs * math.sqrt((3.0 * kn + ks) / (kn + ks)))


def combine_components(stream: Sequence[Any]) -> Any:
    """Pair ``"<point>/x"`` and ``"<point>/y"`` traces into one magnitude trace per point.

    Traces without a component suffix (e.g. the paper's single-component ``"d"``) are passed
    through as ``|v|``. The position is taken from the x trace's ``stats.position``.

    Parameters
    ----------
    stream : Stream or sequence of Trace
        Step-indexed velocity traces (m/s), as ``RunResult.sensors``.

    Returns
    -------
    aekit.core.Stream
        One trace per point, channel = point name, data = ``hypot(vx, vy)`` (m/s).

    Examples
    --------
    >>> import numpy as np
    >>> from aekit.core import Trace
    >>> tx = Trace(np.array([3.0, 0.0]), delta=1e-8, channel="a/x", position=(0.0, 0.07, 0.0))
    >>> ty = Trace(np.array([4.0, 1.0]), delta=1e-8, channel="a/y", position=(0.0, 0.07, 0.0))
    >>> st = combine_components([tx, ty])
    >>> st[0].stats.channel, st[0].data.tolist()
    ('a', [5.0, 1.0])
    """
    from aekit.core import Stream

    groups: dict[str, dict[str, Any]] = {}
    order: list[str] = []
    for tr in stream:
        ch = str(tr.stats.channel)
        site, _, comp = ch.rpartition("/")
        if not site or comp not in COMPONENTS:
            site, comp = ch, "m"
        if site not in groups:
            groups[site] = {}
            order.append(site)
        if comp in groups[site]:
            raise ParameterError("stream", ch, "two traces of the same point and component")
        groups[site][comp] = tr
    out = Stream()
    for site in order:
        g = groups[site]
        first = g.get("x") or g.get("y") or g["m"]
        parts = [np.asarray(g[c].data, np.float64) for c in ("x", "y", "m") if c in g]
        if any(p.shape != parts[0].shape for p in parts):
            raise ParameterError("stream", site, "its components differ in length")
        mag = np.sqrt(np.sum([p * p for p in parts], axis=0))
        tr = first.copy()
        tr.data = mag
        tr.stats.channel = site
        out.append(tr)
    return out
