"""A sampled joint trajectory as RoboPlus pages: key frames the controller's interpolation turns
back into the same trajectory.

The trajectory is resampled on the player's tick (1/128 s: a time byte at speed 32, which the
text file writes as 8 ms); key frames are chosen greedily, each as far
from the last as the straight line between them stays within ``tol_deg`` of every sample (and
the step time within RoboPlus' 0.072…2.04 s); their values are then the least-squares fit of the
straight lines to every tick (the ends kept), rounded to AX-12 units. The pages
play with ``inertial_force`` 0, which makes the controller's move between key frames a straight
line (``motion/timing.py``), 7 steps a page, linked by ``next``.
"""

from __future__ import annotations

import numpy as np

from ..ax12 import position_from_deg
from . import playback, timing
from .check import TIME_MAX_S, TIME_MIN_S
from .mtn import MAX_PAGES, MAX_STEPS, N_IDS, Motion, MotionError, Page, Step

#: the grid: one player tick, what a time byte lasts at speed rate 1
TICK_S = timing.TICK_S
BYTE_S = timing.BYTE_S


def keyframe_indices(q: np.ndarray, tol_deg: float, min_ticks: int, max_ticks: int) -> list[int]:
    """Indices into ``q (K, n)`` (one row per tick) of the key frames: 0, …, K − 1."""
    K = len(q)
    keys = [0]
    i = 0
    while i < K - 1:
        best = min(i + min_ticks, K - 1)
        j = best
        while j < min(i + max_ticks, K - 1):
            nxt = j + 1
            u = (np.arange(i, nxt + 1) - i) / (nxt - i)
            line = q[i] + u[:, None] * (q[nxt] - q[i])
            if np.abs(line - q[i : nxt + 1]).max() > tol_deg:
                break
            j = nxt
        keys.append(j)
        i = j
    if len(keys) > 2 and keys[-1] - keys[-2] < min_ticks:  # a tail shorter than a step may be
        if keys[-1] - min_ticks - keys[-3] >= min_ticks:
            keys[-2] = keys[-1] - min_ticks  # the key before it moved back: both steps long enough
        else:
            del keys[-2]  # merged: shorter than two minimum steps, so within the longest
    return keys


def _fit(q: np.ndarray, keys: list[int]) -> np.ndarray:
    """Key-frame values ``(len(keys), n)`` whose straight lines fit ``q (K, n)`` best (least
    squares over every tick; the end points kept), not just the samples at the keys.

    Each tick lies on one segment, so it weighs only the two key frames around it: the normal
    equations are tridiagonal (and positive definite), solved banded in O(K) — a dense
    least-squares over a long walk (15 000 ticks × 1 000 key frames) took seconds, uninterruptible."""
    from scipy.linalg import solveh_banded

    if len(keys) <= 2:
        return q[keys]
    K = len(q)
    knots = np.asarray(keys, dtype=np.float64)
    ticks = np.arange(K, dtype=np.float64)
    seg = np.clip(np.searchsorted(knots, ticks, side="right") - 1, 0, len(keys) - 2)
    u = (ticks - knots[seg]) / (knots[seg + 1] - knots[seg])
    w0, w1 = 1.0 - u, u  # tick k = w0 · key[seg] + w1 · key[seg + 1]
    m = len(keys)
    diag = np.bincount(seg, w0 * w0, m) + np.bincount(seg + 1, w1 * w1, m)
    off = np.bincount(seg, w0 * w1, m - 1)[: m - 1]  # (key j, key j + 1)
    rhs = np.zeros((m, q.shape[1]))
    np.add.at(rhs, seg, w0[:, None] * q)
    np.add.at(rhs, seg + 1, w1[:, None] * q)
    first, last = q[keys[0]], q[keys[-1]]  # kept: move them to the right-hand side
    rhs[1] -= off[0] * first
    rhs[-2] -= off[-1] * last
    inner = slice(1, m - 1)
    ab = np.zeros((2, m - 2))
    ab[0, 1:] = off[1 : m - 2]  # upper diagonal, banded storage
    ab[1] = diag[inner]
    mid = solveh_banded(ab, rhs[inner]) if m > 3 else rhs[inner] / diag[inner, None]
    return np.vstack([first, mid, last])


def to_pages(
    t_s: np.ndarray,
    q_deg: np.ndarray,
    motor_ids: list[int],
    name: str,
    tol_deg: float = 0.5,
    first_move_s: float = 1.0,
    compliance: int = 5,
) -> tuple[list[Page], dict[str, float]]:
    """Pages (numbered from 1) playing ``q_deg (K, n)`` at times ``t_s (K,)`` (model order, degrees),
    and how well: ``max_error_deg`` (the controller's replay against the trajectory at its own
    samples), ``keyframes``. The first step is reached in ``first_move_s`` from wherever the robot
    is (playback from that step ignores it)."""
    t = np.asarray(t_s, dtype=np.float64)
    q = np.asarray(q_deg, dtype=np.float64)
    grid = np.arange(0.0, t[-1] + 1e-9, TICK_S)
    qg = np.stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])], axis=1)
    min_ticks = round(TIME_MIN_S / BYTE_S)
    max_ticks = round(TIME_MAX_S / BYTE_S)
    keys = keyframe_indices(qg, tol_deg, min_ticks, max_ticks)
    if len(keys) > MAX_PAGES * MAX_STEPS:
        raise MotionError(f"the trajectory needs {len(keys)} key frames, more than 255 pages of 7 steps hold")
    pos = position_from_deg(_fit(qg, keys))
    steps = []
    for n, k in enumerate(keys):
        row = [512] * N_IDS
        for j, mid in enumerate(motor_ids):
            if mid < N_IDS:
                row[mid] = int(pos[n, j])
        ticks = round(first_move_s / TICK_S) if n == 0 else k - keys[n - 1]
        steps.append(Step(tuple(row), 0.0, round(min(ticks, 255) * BYTE_S, 3)))
    pages = []
    chunks = [steps[i : i + MAX_STEPS] for i in range(0, len(steps), MAX_STEPS)]
    for i, ch in enumerate(chunks):
        nxt = i + 2 if i + 1 < len(chunks) else 0
        pages.append(
            Page(
                number=i + 1,
                name=name if i == 0 else "",
                compliance=(compliance,) * N_IDS,
                next=nxt,
                exit=0,
                repeat=1,
                speed_rate=1.0,
                inertial_force=0,
                steps=tuple(ch),
            )
        )
    # the stated error: replay the pages as the controller does, against the trajectory
    segs = playback.schedule(pages)
    tr, pr, _, _ = playback.sample(segs, 1.0 / TICK_S)
    back = playback.model_angles(motor_ids, pr)
    m = min(len(tr), len(grid))
    err = float(np.abs(back[:m] - qg[:m]).max())
    return pages, {"max_error_deg": err, "keyframes": len(keys), "pages": len(pages), "tolerance_deg": tol_deg}


def renumbered(pages: list[Page], first: int) -> list[Page]:
    """``pages`` (numbered from 1, linked by ``next``) moved to start at page ``first``, their
    links moved with them."""
    if not 1 <= first or first + len(pages) - 1 > MAX_PAGES:
        raise MotionError(f"{len(pages)} page(s) from page {first} do not fit in pages 1…{MAX_PAGES}")
    shift = first - pages[0].number if pages else 0
    from dataclasses import replace

    return [
        replace(p, number=p.number + shift, next=p.next + shift if p.next else 0, exit=p.exit + shift if p.exit else 0)
        for p in pages
    ]


def motion_of(pages: list[Page], enable_ids: list[int]) -> Motion:
    """A RoboPlus v1.00 file of 255 pages holding ``pages`` at their numbers (the rest empty)."""
    enable = tuple(1 if i in set(enable_ids) else 0 for i in range(N_IDS))
    by = {p.number: p for p in pages}
    allp = [by.get(k, Page(number=k)) for k in range(1, MAX_PAGES + 1)]
    return Motion(version="1.00", enable=enable, pages=tuple(allp))


__all__ = ["BYTE_S", "TICK_S", "keyframe_indices", "motion_of", "renumbered", "to_pages"]
