"""Robot descriptions: dataclasses, the ``.rbt`` reader/writer, the built-in Premium type A model."""

from __future__ import annotations

import json
import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

from ..errors import ModelError
from . import mass, rbt
from .robot import FrameDef, Mirror, Motor, Name, Part, Robot

__all__ = [
    "BUILTIN_NAME",
    "FrameDef",
    "Mirror",
    "Motor",
    "Name",
    "Part",
    "Robot",
    "builtin",
    "builtin_path",
    "load",
    "load_limits",
    "mass",
    "rbt",
]

BUILTIN_NAME = "premium_humanoid_a"


def builtin_path() -> Path:
    """Path of the packaged ``premium_humanoid_a.rbt``."""
    return Path(str(resources.files(__package__).joinpath("data", f"{BUILTIN_NAME}.rbt")))


@lru_cache(maxsize=1)
def builtin() -> Robot:
    """The built-in Premium type A model (read once from package data)."""
    return rbt.read(builtin_path())


def load(
    path: str | os.PathLike[str] | None = None,
    limits: str | os.PathLike[str] | None = None,
    masses: str | os.PathLike[str] | None = None,
    warn=None,
) -> Robot:
    """A model from an ``.rbt`` (the built-in one when ``path`` is ``None`` or ``"builtin"``),
    with its limits overridden from a limits file when ``limits`` is given, and its link masses
    from a masses file when ``masses`` is given (:func:`bioloidctl.model.mass.with_masses`)."""
    robot = builtin() if path is None or str(path) in ("builtin", BUILTIN_NAME) else rbt.read(path, warn)
    if limits is not None:
        robot = robot.with_limits(load_limits(limits))
    if masses is not None:
        robot = mass.with_masses(robot, mass.load_masses(masses), where=str(masses))
    return robot


def load_limits(path: str | os.PathLike[str]) -> dict[int, tuple[float, float]]:
    """Read a limits file: JSON ``{"15": [-23, 99], …}`` (optionally under a ``"limits"`` key;
    a value may also be ``{"min_deg": …, "max_deg": …}``). Degrees."""
    where = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError("no such limits file", where=where) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"not valid JSON: {exc}", where=where) from None
    if isinstance(data, dict) and isinstance(data.get("limits"), dict):
        data = data["limits"]
    if not isinstance(data, dict):
        raise ModelError('expected an object {"id": [min_deg, max_deg], …}', where=where)
    out: dict[int, tuple[float, float]] = {}
    for key, val in data.items():
        try:
            mid = int(key)
        except ValueError:
            raise ModelError(f"key {key!r} is not a motor id", where=where) from None
        if isinstance(val, dict):
            val = [val.get("min_deg"), val.get("max_deg")]
        if not (isinstance(val, list) and len(val) == 2 and all(isinstance(v, (int, float)) for v in val)):
            raise ModelError(f"id {mid}: expected [min_deg, max_deg], got {val!r}", where=where)
        lo, hi = float(val[0]), float(val[1])
        if lo > hi:
            raise ModelError(f"id {mid}: min {lo} > max {hi}", where=where)
        out[mid] = (lo, hi)
    return out
