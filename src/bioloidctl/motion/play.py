"""Play scheduled key frames on a bus: the first move from where the servos are, at the step's
time (never at full speed), each page's compliance, one SYNC_WRITE of goal and speed a step.
The bus is any :class:`bioloidctl.servo.bus.Bus` (passed in: this module does not import the
servo layer)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np

from . import playback


def present_positions(bus, ids: Iterable[int]) -> dict[int, int]:
    """``{id: present position}`` (one READ each)."""
    return {i: bus.read(i, "present_position") for i in ids}


def torque_off(bus, ids: Iterable[int]) -> list[int]:
    """The ids whose torque is off."""
    return [i for i in ids if bus.read(i, "torque_enable") == 0]


def start_row(present: dict[int, int], first: np.ndarray) -> np.ndarray:
    """A 26-position row: the present positions where known, else the first step's."""
    row = np.asarray(first, dtype=np.float64).copy()
    for i, v in present.items():
        if i < len(row):
            row[i] = v
    return row


def play(
    bus,
    segs: list,
    ids: list[int],
    slopes: dict[int, dict[int, int]] | None = None,
    on_step: Callable[[object], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> None:
    """Send ``segs`` (:func:`bioloidctl.motion.playback.schedule` started from the servos' present
    positions, so the first move takes its step's time) to ``ids``; ``slopes`` ``{page: {id:
    slope}}`` is written when a page starts. ``on_step(seg)`` after each step is sent."""
    t0 = clock()
    page = None
    for s in segs:
        if slopes is not None and s.page != page and s.page in slopes:
            by_slope: dict[int, list[int]] = {}
            for i, v in slopes[s.page].items():
                by_slope.setdefault(v, []).append(i)
            for v, group in by_slope.items():
                bus.compliance(group, slope=v)
        page = s.page
        speeds = playback.speeds_for(s, ids)
        bus.sync_write_goal_speed({i: (round(float(s.end[i])), speeds[i]) for i in ids})
        if on_step is not None:
            on_step(s)
        wait = t0 + s.t_end - clock()
        if wait > 0:
            sleep(wait)


__all__ = ["play", "present_positions", "start_row", "torque_off"]
