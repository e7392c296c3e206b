"""Material properties of a scene and of a run: the shear-wave speed estimate and E.

See :func:`estimate_vs` and :func:`young_modulus` (each with its example).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from aekit.errors import ParameterError
from dem.scene import Scene

__all__ = ["estimate_vs", "young_modulus"]


__all__ = ["Simulation", "RunResult", "estimate_vs", "young_modulus"]

_CKPT_VERSION = 1
_MODES = {1: "tensile", 2: "shear"}


def estimate_vs(scene: Scene, coordination: float = 4.0, solid_fraction: float = 0.82) -> float:
    """Shear-wave speed estimate (m/s) of a bonded disc packing from its micro-properties.

    The long-wavelength shear modulus of the hexagonal lattice (dem-mtm.md V5,
    ``mu = sqrt(3)/(4t) (kn + ks)`` with kn, ks the linear + bond stiffness of equal discs),
    scaled by ``coordination / 6`` for a random packing, over the bulk density
    ``rho * solid_fraction``.

    Examples
    --------
    >>> from dem.presets import longmaxi_shale
    >>> round(estimate_vs(longmaxi_shale(n_particles=1000)))
    2934
    """
    m = scene.material
    t = scene.specimen.thickness
    kn = m.emod * t + m.pb_rmul * m.pb_emod * t
    ks = m.emod * t / m.kratio + m.pb_rmul * m.pb_emod * t / m.pb_kratio
    mu = math.sqrt(3.0) / (4.0 * t) * (kn + ks) * coordination / 6.0
    return math.sqrt(mu / (m.density * solid_fraction))


def young_modulus(history: pd.DataFrame, lo: float = 0.4, hi: float = 0.6) -> float:
    """Young's modulus (Pa): slope of stress vs strain between ``lo`` and ``hi`` x peak, pre-peak.

    A least-squares line through the pre-peak history points with ``lo * peak <= stress <= hi *
    peak`` (default: the tangent modulus at 50 % of the peak, over 40-60 %).

    Examples
    --------
    >>> import pandas as pd
    >>> h = pd.DataFrame({"strain": [0, 1e-3, 2e-3, 3e-3, 4e-3],
    ...                   "stress": [0, 1e7, 2e7, 3e7, 1e7]})
    >>> round(young_modulus(h, 0.2, 1.0) / 1e9, 6)
    10.0
    """
    s = history["stress"].to_numpy()
    e = history["strain"].to_numpy()
    if s.size < 2:
        raise ParameterError("history", s.size, "need at least two history points")
    kp = int(np.argmax(s))
    s, e = s[: kp + 1], e[: kp + 1]
    peak = s[-1]
    sel = (s >= lo * peak) & (s <= hi * peak)
    if sel.sum() < 2:
        raise ParameterError("history", int(sel.sum()), "fewer than two points in the fit window")
    return float(np.polyfit(e[sel], s[sel], 1)[0])
