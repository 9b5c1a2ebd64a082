"""Pose commands with safety: check every joint against its limits before a byte is sent."""

from __future__ import annotations

from ..ax12 import POSITION_MAX, POSITION_MIN, deg_from_position, position_from_deg
from ..errors import JointLimitError
from .bus import Bus


def checked_goals(
    q_deg: dict[int, float], limits_deg: dict[int, tuple[float, float]], force: bool = False
) -> dict[int, int]:
    """``{id: degrees}`` → ``{id: AX-12 goal position}``.

    Raises :class:`JointLimitError` naming every joint beyond its limit (unless ``force``) and for
    any position outside 0…1023 (always: the servo cannot reach it).
    """
    goals: dict[int, int] = {}
    bad: list[str] = []
    for mid, deg in q_deg.items():
        pos = int(position_from_deg(deg))
        if not POSITION_MIN <= pos <= POSITION_MAX:
            raise JointLimitError(f"id {mid}: {deg:.3f}° is position {pos}, outside the AX-12 range 0…1023")
        lo, hi = limits_deg.get(mid, (-150.0, 150.0))
        actual = float(deg_from_position(pos))
        if actual < lo - 1e-9 or actual > hi + 1e-9:
            limit = lo if actual < lo else hi
            bad.append(f"id {mid} at {actual:.3f}° (limit {limit:g}°, by {abs(actual - limit):.3f}°)")
        goals[mid] = pos
    if bad and not force:
        raise JointLimitError(
            f"pose outside the joint limits, nothing sent: {'; '.join(bad)} (use --force to send anyway)"
        )
    return goals


def send_pose(bus: Bus, goals: dict[int, int], speed: int | None = None) -> int:
    """One SYNC_WRITE of the goal positions (and moving speed); returns the bytes sent."""
    if speed is None:
        return bus.sync_write("goal_position", goals)
    return bus.sync_write_goal_speed({i: (p, speed) for i, p in goals.items()})
