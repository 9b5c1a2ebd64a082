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


DEFAULT_MOVE_S = 1.0


def move_speeds(present: dict[int, int], goals: dict[int, int], time_s: float) -> dict[int, int]:
    """Moving speeds (1…1023, 0.111 rpm a unit) that bring every servo from ``present`` to
    ``goals`` in ``time_s`` (the slowest a servo can go is 1: 0.111 rpm)."""
    out = {}
    for i, g in goals.items():
        deg = abs(g - present.get(i, g)) * 300.0 / 1024.0
        rpm = deg / max(time_s, 1e-6) / 6.0
        out[i] = int(min(1023, max(1, -(-rpm // 0.111))))  # round up: arrive in time, not later
    return out


def servo_states(bus: Bus, ids) -> dict[int, dict[str, int]]:
    """Per id: ``present_position``, ``torque_enable``, ``torque_limit`` and the status ``error``
    byte (one READ of 24…37 each)."""
    from . import protocol as P

    out = {}
    for i in ids:
        pkt = bus.transaction(i, P.READ, bytes((24, 14)), 14)
        b = pkt.params
        out[i] = {
            "torque_enable": b[0],
            "torque_limit": b[10] | (b[11] << 8),
            "present_position": b[12] | (b[13] << 8),
            "error": pkt.code,
        }
    return out


def readiness(states: dict[int, dict[str, int]]) -> tuple[list[int], dict[int, int]]:
    """``(ids with the torque off (or no torque left), {id: error byte} of those in an error state)``."""
    off = [i for i, s in states.items() if not s["torque_enable"] or s["torque_limit"] == 0]
    bad = {i: s["error"] for i, s in states.items() if s["error"]}
    return off, bad
