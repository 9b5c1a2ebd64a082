"""The footstep plan of a walk, in the ground frame of its start (x forward, y left, z up, the
origin between the feet; yaw about z, radians inside, mm).

A walk of ``N`` steps moves the body's centre ``N`` times by ``(step_length, lateral)`` in its own
heading and turns it by ``turn`` each time. Footfall ``k`` (1…N) puts the swing foot beside the
new centre; a last footfall closes the feet side by side. The first footfall moves its foot one
step (half the stride of the steps that follow, the start half step) and so does the closing
one (the stop half step). The lead foot lifts first: by default the one on the side the walk goes
to (left for a left turn or a step to the left), else the left foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError


@dataclass(frozen=True)
class Footstep:
    """Foot ``side`` (``"r"``/``"l"``) placed with its sole centre at ``(x, y)`` mm, heading ``yaw``
    (rad), by footfall ``index`` (0 = where it starts)."""

    side: str
    x: float
    y: float
    yaw: float
    index: int

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


@dataclass(frozen=True)
class Plan:
    """``start``: the two feet before the walk; ``steps``: the footfalls in order (the last one
    closes the feet); ``centres``: ``(N + 1, 3)`` the body's centre (x, y, yaw) after each step."""

    start: dict[str, Footstep]
    steps: tuple[Footstep, ...]
    centres: np.ndarray
    separation_mm: float

    @property
    def distance_mm(self) -> float:
        """The commanded distance: the body's centre's path, step by step (what ``--distance``
        asks for; on a turning walk longer than the displacement)."""
        return float(np.hypot(*np.diff(self.centres[:, :2], axis=0).T).sum())

    @property
    def displacement_mm(self) -> float:
        """The body's centre, start to end, in a straight line."""
        return float(np.hypot(*self.centres[-1, :2]))


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def plan(
    steps: int,
    step_length_mm: float,
    lateral_mm: float = 0.0,
    turn_deg: float = 0.0,
    separation_mm: float = 77.0,
    lead: str = "auto",
) -> Plan:
    """The footsteps of ``steps`` steps (see the module's description)."""
    if steps < 1:
        raise UsageError(f"{steps}: a walk needs at least one step", where="--steps")
    if separation_mm <= 0:
        raise UsageError(f"{separation_mm}: the feet must be apart", where="--separation")
    if lead == "auto":
        toward_right = lateral_mm < 0 or (lateral_mm == 0 and turn_deg < 0)
        lead = "r" if toward_right else "l"
    if lead not in ("r", "l"):
        raise UsageError(f"{lead!r}: the lead foot is r, l or auto", where="--lead")
    half = separation_mm / 2.0
    side_y = {"l": half, "r": -half}
    start = {s: Footstep(s, 0.0, side_y[s], 0.0, 0) for s in ("r", "l")}
    turn = math.radians(turn_deg)
    centres = [np.zeros(3)]
    out: list[Footstep] = []
    side = lead
    for k in range(1, steps + 1):
        c = centres[-1]
        xy = c[:2] + _rot(c[2]) @ np.array([step_length_mm, lateral_mm])
        yaw = c[2] + turn
        centres.append(np.array([xy[0], xy[1], yaw]))
        p = xy + _rot(yaw) @ np.array([0.0, side_y[side]])
        out.append(Footstep(side, float(p[0]), float(p[1]), float(yaw), k))
        side = "r" if side == "l" else "l"
    c = centres[-1]
    p = c[:2] + _rot(c[2]) @ np.array([0.0, side_y[side]])
    out.append(Footstep(side, float(p[0]), float(p[1]), float(c[2]), steps + 1))
    return Plan(start, tuple(out), np.array(centres), separation_mm)


#: the most steps one walk takes (``walk --steps``)
MAX_STEPS = 1000


def steps_for_distance(distance_mm: float, step_length_mm: float) -> tuple[int, float]:
    """``(N, L)``: the fewest steps of at most ``step_length_mm`` that cover ``distance_mm``, and
    the step length that makes them exact."""
    if not math.isfinite(distance_mm) or distance_mm <= 0:
        raise UsageError(f"{distance_mm}: the distance must be a positive number of mm", where="--distance")
    if step_length_mm <= 0:
        raise UsageError(f"{step_length_mm}: --distance needs a positive --step-length", where="--step-length")
    n = max(1, math.ceil(distance_mm / step_length_mm - 1e-9))
    if n > MAX_STEPS:
        raise UsageError(
            f"{distance_mm:g} mm takes {n} steps of {step_length_mm:g} mm; a walk is {MAX_STEPS} steps at most "
            f"({MAX_STEPS * step_length_mm:g} mm at this step length)",
            where="--distance",
        )
    return n, distance_mm / n


__all__ = ["Footstep", "Plan", "plan", "steps_for_distance"]
