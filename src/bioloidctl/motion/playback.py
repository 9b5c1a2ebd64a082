"""Play a page (and its linked pages): the schedule of key frames and the motion between them.

Interpolation model (the CM-510's exact profile is not published): each step moves every joint
from the previous key frame to this one in ``time / speed_rate`` seconds with a trapezoidal
velocity profile whose acceleration and deceleration ramps last ``inertial_force × 8 ms`` (capped
at half the move), then holds for ``pause / speed_rate``. This is how the open-source
DARWIN-OP "Action" module, which plays the same page format, uses its acceleration parameter;
RoboPlus additionally blends consecutive moves in the same direction, which is not modelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ax12 import deg_from_position
from .check import link_chain
from .mtn import Motion, Page

RAMP_UNIT_S = 0.008


@dataclass(frozen=True)
class Segment:
    page: int
    step: int  # 1-based
    t0: float  # start of the move
    move_s: float
    pause_s: float
    start: np.ndarray  # (26,) positions
    end: np.ndarray  # (26,)
    ramp_s: float

    @property
    def t_end(self) -> float:
        return self.t0 + self.move_s + self.pause_s


def sequence(m: Motion, page: int, follow: bool = True) -> tuple[list[Page], bool]:
    """The pages played from ``page``: its ``next`` chain once (when ``follow``), and whether
    the chain loops back (it would then play until stopped)."""
    if not follow:
        return [m.page(page)], False
    chain, loops = link_chain(m, page)
    return [m.page(p) for p in chain], loops


def sequence_loops(m: Motion, page: int, loops: int = 1, take_exit: bool = True) -> list[Page]:
    """The pages played from ``page`` as the controller plays them when asked to stop after
    ``loops`` rounds of a looping chain: the chain up to its loop, the loop ``loops`` times,
    then (``take_exit``) the exit page of the last page played and its own chain (once). A chain
    that does not loop is played once and ends where its links end."""
    if loops < 1:
        raise ValueError("loops must be at least 1")
    chain, looping = link_chain(m, page)
    if not looping:
        return [m.page(p) for p in chain]
    back = m.page(chain[-1]).next
    head, loop = chain[: chain.index(back)], chain[chain.index(back) :]
    played = head + loop * loops
    if take_exit:
        ex = m.page(played[-1]).exit
        numbers = {pg.number for pg in m.pages}
        if ex and ex in numbers:
            tail, _ = link_chain(m, ex)
            played += tail
    return [m.page(p) for p in played]


def schedule(pages: list[Page], start: np.ndarray | None = None, lead_in: bool = False) -> list[Segment]:
    """Key-frame segments of ``pages`` (each repeated ``repeat`` times). The first move starts from
    ``start`` (26 positions), or from the first step itself: its move then takes no time, or with
    ``lead_in`` its full time holding that key frame (so the timeline lasts what ``motion info``
    says a page lasts: repeat × Σ(time + pause) / speed rate)."""
    segs: list[Segment] = []
    t = 0.0
    prev = None if start is None else np.asarray(start, dtype=np.float64)
    for p in pages:
        rate = p.speed_rate if p.speed_rate > 0 else 1.0
        ramp = p.inertial_force * RAMP_UNIT_S / rate
        for _ in range(max(1, p.repeat)):
            for k, s in enumerate(p.steps, 1):
                end = np.asarray(s.positions, dtype=np.float64)
                move = s.time_s / rate
                if prev is None:
                    prev, move = end, (move if lead_in else 0.0)
                segs.append(Segment(p.number, k, t, move, s.pause_s / rate, prev, end, min(ramp, move / 2)))
                t += move + s.pause_s / rate
                prev = end
    return segs


def profile(u: np.ndarray, T: float, a: float) -> np.ndarray:
    """Fraction of the move done at times ``u`` ∈ [0, T] for a trapezoid with ramps ``a``."""
    if T <= 0:
        return np.ones_like(u)
    u = np.clip(u, 0.0, T)
    if a <= 0:
        return u / T
    v = 1.0 / (T - a)
    return np.where(
        u < a, 0.5 * v * u * u / a, np.where(u > T - a, 1.0 - 0.5 * v * (T - u) ** 2 / a, v * (u - a / 2.0))
    )


def _profile_v(u: np.ndarray, T: np.ndarray, a: np.ndarray) -> np.ndarray:
    """:func:`profile` with a move time ``T`` and ramp ``a`` per sample."""
    out = np.ones_like(u)
    move = T > 0
    if not move.any():
        return out
    Tm, am = T[move], a[move]
    um = np.clip(u[move], 0.0, Tm)
    lin = am <= 0
    v = 1.0 / np.where(lin, 1.0, Tm - am)
    aa = np.where(lin, 1.0, am)
    tail = np.where(um > Tm - am, 1.0 - 0.5 * v * (Tm - um) ** 2 / aa, v * (um - am / 2.0))
    ramp = np.where(um < am, 0.5 * v * um * um / aa, tail)
    out[move] = np.where(lin, um / Tm, ramp)
    return out


def sample(segs: list[Segment], rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions at ``rate_hz``: times ``(K,)``, positions ``(K, 26)`` (AX-12 units, fractional),
    page ``(K,)`` and step ``(K,)`` of each sample."""
    if not segs:
        return np.zeros(0), np.zeros((0, 26)), np.zeros(0, int), np.zeros(0, int)
    total = segs[-1].t_end
    times = np.arange(0.0, total + 1e-9, 1.0 / rate_hz)
    if times[-1] < total - 1e-9:
        times = np.append(times, total)
    starts = np.array([s.t0 for s in segs])
    idx = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(segs) - 1)
    # every segment's parameters gathered per sample: O(samples + segments), not their product
    T = np.array([s.move_s for s in segs])[idx]
    a = np.array([s.ramp_s for s in segs])[idx]
    t0 = starts[idx]
    start = np.array([s.start for s in segs])
    end = np.array([s.end for s in segs])
    f = _profile_v(times - t0, T, a)
    pos = start[idx] + f[:, None] * (end[idx] - start[idx])
    page = np.array([s.page for s in segs])[idx]
    step = np.array([s.step for s in segs])[idx]
    return times, pos, page, step


def model_angles(motor_ids, pos: np.ndarray) -> np.ndarray:
    """``(K, 26)`` page positions → ``(K, n)`` degrees in the model's motor order (a motor id beyond
    the page's 26 columns reads column 0)."""
    cols = [i if i < pos.shape[1] else 0 for i in motor_ids]
    return deg_from_position(pos[:, cols])


def page_slopes(m: Motion, motor_ids, pages: np.ndarray) -> np.ndarray:
    """Compliance slopes ``(K, n)`` (position units, ``2 ** level``) of each sample's page
    ``pages (K,)`` for the model's motors (an id beyond the page's columns reads column 0)."""
    by_page = {}
    for p in np.unique(pages):
        c = m.page(int(p)).compliance
        by_page[int(p)] = [2.0 ** c[i if i < len(c) else 0] for i in motor_ids]
    return np.array([by_page[int(p)] for p in pages], dtype=np.float64).reshape(len(pages), len(motor_ids))


def speeds_for(seg: Segment, ids: list[int]) -> dict[int, int]:
    """AX-12 moving speeds so every joint arrives in the step's move time (1…1023; 0.111 rpm/unit)."""
    out = {}
    for i in ids:
        delta_deg = abs(seg.end[i] - seg.start[i]) * 300.0 / 1024.0
        if seg.move_s <= 0 or delta_deg == 0:
            out[i] = 1023 if seg.move_s <= 0 else 1
            continue
        rpm = delta_deg / seg.move_s / 6.0
        out[i] = int(min(1023, max(1, round(rpm / 0.111))))
    return out
