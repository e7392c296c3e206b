"""aekit: acoustic emission of brittle rock, from lab recordings and DEM simulations alike.

The public API is small:

- :func:`read` lab files (Vallen pridb/tradb, AEwin DTA, WAV, NumPy, CSV, ObsPy formats) into a
  :class:`Stream` of :class:`Trace` objects or a :class:`Catalogue` of hits;
- :func:`detect` hits (AEwin-like threshold/PDT/HDT/HLT detector) in any Trace or Stream, lab
  waveform or DEM velocity history, with :class:`HitDetector` for streaming input;
- :func:`bvalue` (Gutenberg-Richter statistics, sliding windows);
- :func:`compare` catalogues side by side.

Heavy submodules are imported on first use, so ``import aekit`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

from aekit.catalogue import Catalogue, make_catalogue, read_catalogue
from aekit.compare import compare  # eager: the function shadows its module's name
from aekit.core import Stats, Stream, Trace
from aekit.errors import AEKitError, FormatError, ParameterError
from aekit.locate import locate  # eager: the function shadows its package's name

__version__ = "0.1.0"

_LAZY = {
    "read": ("aekit.io", "read"),
    "detect": ("aekit.hits", "detect"),
    "HitDetector": ("aekit.hits", "HitDetector"),
    "bvalue": ("aekit.stats", "bvalue"),
    "datasets": ("aekit.datasets", None),
}

__all__ = ["Trace", "Stats", "Stream", "Catalogue", "make_catalogue", "read_catalogue",
           "AEKitError", "FormatError", "ParameterError", "compare", "locate", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        mod = importlib.import_module(module)
        value = mod if attr is None else getattr(mod, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'aekit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
