"""Poses of a model: joint vectors from angles, AX-12 positions or the init pose; limit checks.

A joint vector is ``(..., n)`` degrees in :attr:`Robot.motor_ids` order.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..ax12 import DEG_PER_UNIT, deg_from_position, position_from_deg
from ..errors import JointLimitError, UsageError
from .robot import POSITION_MAX, POSITION_MIN, Robot

__all__ = [
    "deg_from_position",
    "position_from_deg",
    "quantisation_deg",
    "from_angles",
    "from_positions",
    "with_values",
    "init_pose",
    "named_pose",
    "limit_violations",
    "check_limits",
    "from_record",
    "reference_pose",
    "mirrored",
    "Violation",
]


def quantisation_deg(deg: np.ndarray | float) -> np.ndarray:
    """What rounding to AX-12 units changes: ``deg_from_position(position_from_deg(deg)) − deg``."""
    return deg_from_position(position_from_deg(deg)) - np.asarray(deg, dtype=np.float64)


def _index(robot: Robot, motor_id: int, where: str) -> int:
    ids = robot.motor_ids
    try:
        return ids.index(int(motor_id))
    except ValueError:
        raise UsageError(
            f"id {motor_id} is not a motor of {robot.name!r} (ids: {ids[0]}…{ids[-1]})", where=where
        ) from None


def from_angles(robot: Robot, angles_deg: Mapping[int, float], where: str = "angles") -> np.ndarray:
    """``{id: degrees}`` → ``(n,)`` degrees; ids not given are 0."""
    q = np.zeros(len(robot.motor_ids))
    for mid, v in angles_deg.items():
        q[_index(robot, mid, where)] = float(v)
    return q


def from_positions(robot: Robot, positions: Mapping[int, float], where: str = "positions") -> np.ndarray:
    """``{id: AX-12 units}`` → ``(n,)`` degrees; ids not given are 512 (0°)."""
    q = np.zeros(len(robot.motor_ids))
    for mid, v in positions.items():
        if not POSITION_MIN <= float(v) <= POSITION_MAX:
            raise UsageError(f"position {v} of id {mid} is outside {POSITION_MIN}…{POSITION_MAX}", where=where)
        q[_index(robot, mid, where)] = float(deg_from_position(v))
    return q


#: an angle beyond this is not a joint angle (and would make the kinematics meaningless): every
#: pose input (--angles, batch records) refuses it
MAX_ABS_DEG = 360.0


def with_values(
    robot: Robot,
    q_deg: np.ndarray,
    angles_deg: Mapping[int, float] | None = None,
    positions: Mapping[int, float] | None = None,
) -> np.ndarray:
    """A copy of the pose ``q_deg`` ``(n,)`` with the ids of ``angles_deg`` (degrees) and
    ``positions`` (AX-12 units) set; an id may appear in only one of them."""
    a, p = dict(angles_deg or {}), dict(positions or {})
    both = sorted(set(a) & set(p))
    if both:
        raise UsageError(f"id {both[0]} is given by both --angles and --positions")
    q = np.array(q_deg, dtype=np.float64)
    for mid, v in a.items():
        i = _index(robot, mid, "--angles")
        if not abs(float(v)) <= MAX_ABS_DEG:  # (NaN too)
            raise UsageError(
                f"id {mid}: {float(v):g}° is not a joint angle (±{MAX_ABS_DEG:g}° at most)", where="--angles"
            )
        q[i] = float(v)
    if p:
        deg = from_positions(robot, p, "--positions")  # checks the range
        for mid in p:
            i = _index(robot, mid, "--positions")
            q[i] = deg[i]
    return q


def init_pose(robot: Robot) -> np.ndarray:
    """The model's ``init`` pose, ``(n,)`` degrees."""
    return np.array([float(deg_from_position(robot.motor(m).init)) for m in robot.motor_ids])


NAMED_POSES = ("init", "zero")


def named_pose(robot: Robot, name: str) -> np.ndarray:
    """``init`` (the model's init values) or ``zero`` (all joints 0°)."""
    if name == "init":
        return init_pose(robot)
    if name == "zero":
        return np.zeros(len(robot.motor_ids))
    raise UsageError(f"unknown pose {name!r}; known: {', '.join(NAMED_POSES)}", where="--pose")


@dataclass(frozen=True)
class Violation:
    """A joint beyond its limit: ``excess_deg`` > 0 is how far."""

    motor_id: int
    value_deg: float
    min_deg: float
    max_deg: float
    index: int = 0

    @property
    def limit_deg(self) -> float:
        return self.min_deg if self.value_deg < self.min_deg else self.max_deg

    @property
    def excess_deg(self) -> float:
        return abs(self.value_deg - self.limit_deg)

    def message(self) -> str:
        return (
            f"id {self.motor_id} at {self.value_deg:.3f}° is beyond its limit {self.limit_deg:g}° "
            f"(range {self.min_deg:g}…{self.max_deg:g}) by {self.excess_deg:.3f}°"
        )

    def as_dict(self) -> dict[str, float | int]:
        return {
            "id": self.motor_id,
            "value_deg": round(self.value_deg, 6),
            "limit_deg": self.limit_deg,
            "excess_deg": round(self.excess_deg, 6),
        }


def limit_violations(robot: Robot, q_deg: np.ndarray, tol_deg: float = 1e-9) -> list[Violation]:
    """Every joint of ``q_deg`` (``(n,)`` or ``(N, n)``) outside the model's limits."""
    q = np.atleast_2d(np.asarray(q_deg, dtype=np.float64))
    lim = robot.limits_deg()
    bad = (q < lim[:, 0] - tol_deg) | (q > lim[:, 1] + tol_deg)
    out = []
    for i, j in zip(*np.nonzero(bad)):
        out.append(Violation(robot.motor_ids[j], float(q[i, j]), float(lim[j, 0]), float(lim[j, 1]), int(i)))
    return out


def check_limits(robot: Robot, q_deg: np.ndarray) -> None:
    """Raise :class:`JointLimitError` naming the first out-of-limit joint (and how many there are)."""
    v = limit_violations(robot, q_deg)
    if v:
        more = f" (and {len(v) - 1} more)" if len(v) > 1 else ""
        raise JointLimitError(v[0].message() + more)


def reference_pose(robot: Robot, given: str | Mapping[int, float], where: str = "seed") -> np.ndarray:
    """A reference pose (IK seed): a named pose, or ``{id: degrees}`` on top of the init pose."""
    if isinstance(given, str):
        return named_pose(robot, given)
    base = init_pose(robot)
    from_angles(robot, given, where)  # checks the ids
    ids = robot.motor_ids
    for mid, v in given.items():
        base[ids.index(mid)] = v
    return base


MIRRORS = ("r2l", "l2r", "swap")


def mirrored(robot: Robot, q_deg: np.ndarray, how: str) -> np.ndarray:
    """The pose ``(..., n)`` mirrored through the model's mirror pairs (θ_left = −θ_right, as the
    pairs are defined): ``r2l`` copies the right side onto the left, ``l2r`` the left onto the
    right, ``swap`` exchanges them. The result is not limit-checked (see :func:`check_limits`)."""
    if how not in MIRRORS:
        raise UsageError(f"unknown mirror {how!r}; use {', '.join(MIRRORS)}", where="mirror")
    pairs = robot.mirror.pairs()
    if not pairs:
        raise UsageError(f"the model {robot.name!r} has no mirror pairs", where="mirror")
    q = np.array(q_deg, dtype=np.float64, copy=True)
    src = np.asarray(q_deg, dtype=np.float64)
    for r, left in pairs:
        jr, jl = _index(robot, r, "mirror"), _index(robot, left, "mirror")
        if how in ("r2l", "swap"):
            q[..., jl] = -src[..., jr]
        if how in ("l2r", "swap"):
            q[..., jr] = -src[..., jl]
    return q


def from_record(robot: Robot, record: object, where: str) -> np.ndarray:
    """A pose record of a batch → ``(n,)`` degrees.

    Accepted: ``{"angles_deg": {"1": -45, …}}`` (ids not given = 0) or a list of n values;
    ``{"positions": {"1": 205, …}}`` (ids not given = 512) or a list; ``{"pose": "init"}``; both
    ``angles_deg`` and ``positions`` (as ``walk`` writes them) when they agree to half a unit.
    """
    if not isinstance(record, dict):
        raise UsageError("a pose line must be a JSON object", where=where)
    keys = [k for k in ("angles_deg", "positions", "pose") if k in record]
    if keys == ["angles_deg", "positions"]:  # a walk or servo record carries both: they must agree
        q = _record_values(robot, record, "angles_deg", where)
        p = _record_values(robot, record, "positions", where)
        if np.abs(q - p).max() > DEG_PER_UNIT * 0.5 + 1e-3:  # half a unit, and printed digits
            j = int(np.argmax(np.abs(q - p)))
            raise UsageError(
                f'"angles_deg" and "positions" disagree on id {robot.motor_ids[j]} ({q[j]:.3f}° vs {p[j]:.3f}°)',
                where=where,
            )
        return q
    if len(keys) != 1:
        raise UsageError('a pose line needs exactly one of "angles_deg", "positions", "pose"', where=where)
    key = keys[0]
    if key == "pose":
        val = record[key]
        if not isinstance(val, str):
            raise UsageError('"pose" must be a name such as "init"', where=where)
        try:
            return named_pose(robot, val)
        except UsageError as exc:  # the line is what is wrong, not an option
            raise UsageError(exc.message, where=where) from None
    return _record_values(robot, record, key, where)


def _record_values(robot: Robot, record: dict, key: str, where: str) -> np.ndarray:
    val = record[key]
    n = len(robot.motor_ids)
    if isinstance(val, list):
        if len(val) != n:
            raise UsageError(f'"{key}" has {len(val)} values, the model has {n} motors', where=where)
        val = {mid: v for mid, v in zip(robot.motor_ids, val)}
    if not isinstance(val, dict):
        raise UsageError(f'"{key}" must be an object {{"id": value}} or a list', where=where)
    parsed: dict[int, float] = {}
    for k, v in val.items():
        try:
            mid = int(k)
        except (TypeError, ValueError):
            raise UsageError(f'"{key}": {k!r} is not a motor id', where=where) from None
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
            raise UsageError(f'"{key}": the value of id {mid} is not a finite number', where=where)
        parsed[mid] = float(v)
    return from_angles(robot, parsed, where) if key == "angles_deg" else from_positions(robot, parsed, where)
