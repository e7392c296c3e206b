"""Generate docs/api.md, the API reference, from the docstrings of the public objects.

Run: ``.venv/bin/python docs/make_api.py`` (tests/test_docs.py checks that the file is current).
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

# (section title, module, names); names None = the module's __all__
SECTIONS = [
    ("Top level", "aekit", ["read", "detect", "HitDetector", "bvalue", "compare", "locate"]),
    ("Core types", "aekit.core", ["Trace", "Stats", "Stream"]),
    ("Catalogue", "aekit.catalogue", ["Catalogue", "make_catalogue", "read_catalogue", "COLUMNS"]),
    ("Readers", "aekit.io", None),
    ("Datasets", "aekit.datasets", ["names", "fetch", "load", "verify", "cache_dir"]),
    ("Hit detection", "aekit.hits", None),
    ("b-value statistics", "aekit.stats", None),
    ("Comparison", "aekit.compare", ["compare", "Comparison", "read_curve", "ks_distance",
                                     "spearman_on_grid", "stage_masks", "onset", "last_drop"]),
    ("Batch detection on dask", "aekit.batch", None),
    ("Source location", "aekit.locate", None),
    ("Source location: DEM sensors", "aekit.locate.pvbm", None),
    ("Errors", "aekit.errors", None),
    ("DEM", "dem", None),
    ("DEM: PVBM", "dem.pvbm", None),
    ("DEM: MTM", "dem.mtm", None),
    ("DEM: calibration", "dem.calibrate", None),
]


def _doc(obj) -> str:
    return inspect.cleandoc(obj.__doc__ or "(no docstring)")


def _signature(name: str, obj) -> str:
    try:
        return f"{name}{inspect.signature(obj)}"
    except (TypeError, ValueError):
        return name


def render() -> str:
    out = ["# API reference", "",
           "Generated from the docstrings by `docs/make_api.py`; do not edit by hand.", ""]
    for title, modname, names in SECTIONS:
        mod = importlib.import_module(modname)
        mod = sys.modules[modname]
        names = list(names if names is not None else getattr(mod, "__all__", []))
        out += [f"## {title} (`{modname}`)", ""]
        for name in names:
            obj = getattr(mod, name)
            if inspect.ismodule(obj):
                continue
            if inspect.isclass(obj) or callable(obj):
                out += [f"### `{modname}.{name}`", "", "```text", _signature(name, obj), "",
                        _doc(obj), "```", ""]
                if inspect.isclass(obj):
                    for mname, member in vars(obj).items():
                        if mname.startswith("_") or not (inspect.isfunction(member)
                                                         or isinstance(member, property)):
                            continue
                        target = member.fget if isinstance(member, property) else member
                        if not target.__doc__:
                            continue
                        sig = mname if isinstance(member, property) else _signature(mname, member)
                        first = inspect.cleandoc(target.__doc__).split("\n\n")[0]
                        out += [f"- `{sig}`: {' '.join(first.split())}"]
                    out.append("")
            else:
                out += [f"### `{modname}.{name}`", "", f"Constant of type `{type(obj).__name__}`.",
                        ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    path = Path(__file__).with_name("api.md")
    path.write_text(render())
    print(f"wrote {path}")
