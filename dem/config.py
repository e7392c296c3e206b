"""Scenes from configuration: a TOML file and ``name=value`` overrides on top of a base scene.

A configuration is a (partial) scene in the shape of :meth:`Scene.to_dict`: tables
``[specimen]``, ``[material]``, ``[loading]``, ``[record]``, ``[timestep]``, ``[sensors]``, an
array ``[[joints]]`` and ``name``. Only what it names changes; tables merge field by field,
arrays (joints, sensor points) replace the whole list. ``--set material.pb_ten=150e6`` is the
same as a one-line file. Unknown names and values of the wrong type are refused with a
:class:`~aekit.errors.ParameterError` that names them.

Examples
--------
>>> from dem.presets import longmaxi_shale
>>> sc = apply_overrides(longmaxi_shale(n_particles=500),
...                      parse_settings(["material.pb_ten=150e6", "loading.velocity=0.1"]))
>>> sc.material.pb_ten, sc.loading.velocity, sc.specimen.n_particles
(150000000.0, 0.1, 500)
>>> apply_overrides(sc, {"material": {"pb_tension": 1.0}})
Traceback (most recent call last):
...
aekit.errors.ParameterError: ...material.pb_tension...
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from aekit.errors import FormatError, ParameterError
from dem.scene import (JointSet, Loading, Material, Recording, Scene, Sensor, Sensors, Specimen,
                       TimeStep)

__all__ = ["load_config", "parse_settings", "apply_overrides"]

_TABLES = {"specimen": Specimen, "material": Material, "loading": Loading, "record": Recording,
           "timestep": TimeStep, "sensors": Sensors}
_LISTS = {"joints": JointSet}


def load_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML scene configuration (FormatError naming the file on bad TOML)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise FormatError(path, f"cannot read the configuration ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(path, f"not valid TOML ({exc})") from None


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``["a.b=1", ...]`` -> ``{"a": {"b": 1}}``; values are TOML (bare words are strings)."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError("--set", item, "expected name=value, e.g. loading.velocity=0.1")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        node = out
        keys = name.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ParameterError("--set", item, f"{k} is set twice")
        node[keys[-1]] = value
    return out


def _coerce(where: str, old: Any, value: Any, ftype: str) -> Any:
    if isinstance(value, bool) or isinstance(old, bool) or "bool" == ftype:
        if not isinstance(value, bool):
            raise ParameterError(where, value, "must be true or false")
        return value
    if isinstance(value, (int, float)) and ("float" in ftype or "int" in ftype):
        if "int" in ftype and "float" not in ftype:
            if isinstance(value, float) and not value.is_integer():
                raise ParameterError(where, value, "must be an integer")
            return int(value)
        v = float(value)
        if not math.isfinite(v):
            raise ParameterError(where, value, "must be a finite number")
        return v
    if value is None or (isinstance(value, str) and value.lower() == "none"):
        if "None" in ftype:
            return None
        raise ParameterError(where, value, "cannot be empty")
    if isinstance(value, str) and "str" in ftype:
        return value
    if isinstance(value, dict) and "dict" in ftype:
        return value
    raise ParameterError(where, value, f"has the wrong type (expected {ftype})")


def _merge_dataclass(where: str, obj: Any, changes: Any) -> Any:
    if not isinstance(changes, dict):
        raise ParameterError(where, changes, "must be a table of fields")
    fields = {f.name: f for f in dataclasses.fields(obj)}
    new = {}
    for k, v in changes.items():
        if k not in fields:
            raise ParameterError(f"{where}.{k}", v,
                                 f"unknown field (known: {', '.join(sorted(fields))})")
        if k == "points":
            new[k] = _list(f"{where}.points", Sensor, v)
        else:
            new[k] = _coerce(f"{where}.{k}", getattr(obj, k), v, str(fields[k].type))
    return dataclasses.replace(obj, **new)


def _list(where: str, cls: type, items: Any) -> list:
    if not isinstance(items, list):
        raise ParameterError(where, items, "must be an array of tables")
    try:
        proto = cls() if cls is not Sensor else Sensor(x=0.0, y=0.0)
    except TypeError:  # pragma: no cover - every listed class has defaults
        proto = None
    return [_merge_dataclass(f"{where}[{i}]", proto, it) for i, it in enumerate(items)]


def apply_overrides(scene: Scene, changes: dict[str, Any]) -> Scene:
    """A copy of ``scene`` with ``changes`` (nested dict, :func:`load_config`) applied, validated.

    Raises
    ------
    ParameterError
        For an unknown table or field, a value of the wrong type, or a scene that does not
        validate.
    """
    sc = dataclasses.replace(scene)
    for k, v in changes.items():
        if k in _TABLES:
            base = getattr(sc, k)
            if base is None:
                base = _TABLES[k]()
            setattr(sc, k, _merge_dataclass(k, base, v))
        elif k in _LISTS:
            sc.joints = _list(k, _LISTS[k], v)
        elif k == "name":
            if not isinstance(v, str):
                raise ParameterError("name", v, "must be a string")
            sc.name = v
        else:
            raise ParameterError(k, v, "unknown scene table (known: specimen, material, "
                                       "joints, loading, sensors, record, timestep, name)")
    sc.validate()
    return sc
