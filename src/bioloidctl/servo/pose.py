"""Pose commands with safety: check every joint against its limits before a byte is sent."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..ax12 import POSITION_MAX, POSITION_MIN, deg_from_position, position_from_deg
from ..errors import JointLimitError, ServoError
from . import protocol as P
from .bus import Bus


def checked_goals(
    q_deg: dict[int, float],
    limits_deg: dict[int, tuple[float, float]],
    force: bool = False,
    warn: Callable[[str], None] | None = None,
) -> dict[int, int]:
    """``{id: degrees}`` → ``{id: AX-12 goal position}``.

    Raises :class:`JointLimitError` naming every joint beyond its limit (unless ``force``) and for
    any position outside 0…1023 (always: the servo cannot reach it). Each angle goes to its nearest
    unit (0.293°); an angle within its limit whose nearest unit lies beyond it (4° at a 4° limit is
    unit 526, 4.102°) takes the next unit inside (525, 3.809°): the position sent is always within
    the limit, and an angle asked within it is never refused for the rounding; ``warn`` is told of
    each such angle (the CLI's warning line).
    """
    goals: dict[int, int] = {}
    bad: list[str] = []
    for mid, deg in q_deg.items():
        pos = int(position_from_deg(deg))
        lo, hi = limits_deg.get(mid, (-150.0, 150.0))
        actual = float(deg_from_position(pos))
        within = lo - 1e-9 <= deg <= hi + 1e-9
        if within and not (lo - 1e-9 <= actual <= hi + 1e-9 and POSITION_MIN <= pos <= POSITION_MAX):
            # the nearest unit is beyond the limit (or past 1023: 149.9° at a 150° limit): the next inside
            inside = pos - 1 if (actual > hi or pos > POSITION_MAX) else pos + 1
            if POSITION_MIN <= inside <= POSITION_MAX and lo - 1e-9 <= float(deg_from_position(inside)) <= hi + 1e-9:
                if warn is not None:
                    past = (
                        "the AX-12's 0…1023"
                        if not POSITION_MIN <= pos <= POSITION_MAX
                        else f"its limit {hi if actual > hi else lo:g}°"
                    )
                    warn(
                        f"id {mid}: {deg:g}° sent as position {inside} ({float(deg_from_position(inside)):.3f}°): "
                        f"the nearest unit, {pos} ({actual:.3f}°), is beyond {past}"
                    )
                pos, actual = inside, float(deg_from_position(inside))
        if not POSITION_MIN <= pos <= POSITION_MAX:
            raise JointLimitError(f"id {mid}: {deg:.3f}° is position {pos}, outside the AX-12 range 0…1023")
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


def goals_within(bus: Bus, ids, why: str) -> dict[int, int]:
    """``{id: goal position}`` of the ids that answer, checked by the bus's guard
    (:meth:`~.bus.Bus.goals_within`, what :meth:`~.bus.Bus.torque` runs before a torque goes on)."""
    return bus.goals_within(ids, why)


def readiness(states: dict[int, dict[str, int]]) -> tuple[list[int], dict[int, int]]:
    """``(ids with the torque off (or no torque left), {id: error byte} of those in an error state)``."""
    off = [i for i, s in states.items() if not s["torque_enable"] or s["torque_limit"] == 0]
    bad = {i: s["error"] for i, s in states.items() if s["error"]}
    return off, bad


def safe_move(
    bus: Bus,
    goals: dict[int, int],
    time_s: float,
    speed: int | None,
    torque_on: bool,
    anyway: bool,
    warn: Callable[[str], None] = lambda _m: None,
) -> dict[str, Any]:
    """Send ``goals`` from where the servos are, in ``time_s`` (or at ``speed``), after checking
    each one's torque and error state; nothing is sent if any check fails (the bus's guard
    first: the goals within its joint limits)."""
    bus.guard.check_goals(goals, dry=True)
    states = servo_states(bus, goals)
    off, bad = readiness(states)
    if bad:
        names = "; ".join(f"id {i}: {', '.join(P.error_messages(e))}" for i, e in sorted(bad.items()))
        warn(f"servos in an error state: {names}")
        if not anyway:
            raise ServoError(
                f"servos in an error state ({names}): nothing sent; servo doctor says what to do, "
                "--anyway sends regardless"
            )
    if off:
        ids = ", ".join(map(str, off))
        shut = [i for i in off if states[i]["torque_limit"] == 0]
        if torque_on and not shut:
            warn(f"torque is off on ids {ids}: turning it on after their goals are set")
        elif not anyway:
            why = f" (ids {', '.join(map(str, shut))} have torque limit 0: a shutdown)" if shut else ""
            raise ServoError(
                f"torque is off on ids {ids}{why}: they would not move; nothing sent (--torque-on turns it on "
                "first, --anyway sends the goals regardless)"
            )
        else:
            warn(f"torque is off on ids {ids}: they will not move")
    present = {i: st["present_position"] for i, st in states.items()}
    speeds = {i: speed for i in goals} if speed is not None else move_speeds(present, goals, time_s)
    # the goals and speeds first, then the torque: a servo whose torque comes on drives to its
    # goal register at its moving speed, which must be these, not what another tool left there
    n = bus.sync_write_goal_speed({i: (g, speeds[i]) for i, g in goals.items()})
    if off and torque_on and not shut:
        bus.torque(off, True)
    return {
        "positions": {str(k): v for k, v in goals.items()},
        "speeds": {str(k): v for k, v in speeds.items()},
        "from": {str(k): v for k, v in present.items()},
        "time_s": None if speed is not None else time_s,
        "bytes": n,
        "torque_turned_on": off if (off and torque_on) else [],
    }
