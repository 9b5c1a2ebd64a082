"""Play a page (and its linked pages): the schedule of key frames and the motion between them.

Timing and shape are ROBOTIS' player's (:mod:`bioloidctl.motion.timing`: 1/128 s ticks, moves of
``time × speed / 32`` ticks, pauses of ``pause × 32 / speed``, ``accel`` ramps, joints that keep
their direction into the next step without stopping, the first step from the present pose,
undriven ids left alone). :func:`schedule` gives the steps on that time line and :func:`sample`
the per-tick goal positions at any rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ax12 import deg_from_position
from . import timing
from .mtn import Motion, Page
from .pages import link_chain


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


class Schedule(list):
    """The :class:`Segment` list of :func:`schedule`, which also remembers what it plays (so
    :func:`sample` replays the player tick by tick)."""

    pages: list[Page]
    start: np.ndarray | None
    driven: np.ndarray | None
    cut: int  # ticks dropped at the front (a cold start's first move)
    played: timing.Played


def schedule(
    pages: list[Page],
    start: np.ndarray | None = None,
    lead_in: bool = False,
    enable=None,
    section_ticks: bool = False,
) -> Schedule:
    """The steps of ``pages`` (each repeated ``repeat`` times) on ROBOTIS' player's time line.
    The first move starts from ``start`` (26 positions, the present pose), or from the first
    key frame itself: that move then takes no time, or with ``lead_in`` its full time holding
    the key frame (so the timeline lasts what ``motion info`` says). ``enable`` (26 flags, the
    file's enable row): ids not enabled are never driven and keep their start value."""
    driven = None if enable is None else np.asarray(enable, dtype=bool)
    first = None
    for p in pages:
        if p.steps:
            first = np.asarray(p.steps[0].positions, dtype=np.float64)
            break
    begin = first if start is None else np.asarray(start, dtype=np.float64)
    played = timing.play(pages, begin, driven, section_ticks)
    cut = 0
    if start is None and not lead_in and played.steps:
        cut = played.steps[0].move
    segs = Schedule()
    n_steps = len(played.steps)
    for j, sp in enumerate(played.steps):
        t0 = max(0, sp.tick0 - cut) if j else 0
        move = sp.move - (cut if j == 0 else 0)
        if section_ticks:
            move += 3
            if sp.pause:
                move += 1
        nxt_t0 = (played.steps[j + 1].tick0 - cut) if j + 1 < n_steps else len(played.times) - 1 - cut
        pause_s = max(0.0, timing.seconds(nxt_t0 - t0 - move))
        segs.append(
            Segment(
                sp.page,
                sp.step,
                timing.seconds(t0),
                timing.seconds(move),
                pause_s,
                sp.start.astype(np.float64),
                sp.end.astype(np.float64),
                timing.seconds(sp.accel),
            )
        )
    segs.pages, segs.start, segs.driven, segs.cut, segs.played = list(pages), start, driven, cut, played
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
    if isinstance(segs, Schedule):
        return _sample_played(segs, rate_hz)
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


def _sample_played(segs: Schedule, rate_hz: float):
    """The player's per-tick goals resampled at ``rate_hz`` (linear between ticks)."""
    pl = segs.played
    times_t = pl.times[segs.cut :] - pl.times[segs.cut]
    pos_t = pl.pos[segs.cut :]
    total = float(times_t[-1]) if len(times_t) else 0.0
    times = np.arange(0.0, total + 1e-9, 1.0 / rate_hz)
    if len(times) == 0 or times[-1] < total - 1e-9:
        times = np.append(times, total)
    pos = np.empty((len(times), pos_t.shape[1]))
    for i in range(pos_t.shape[1]):
        pos[:, i] = np.interp(times, times_t, pos_t[:, i])
    k = np.clip(np.searchsorted(times_t, times + 1e-12, side="right") - 1, 0, len(times_t) - 1)
    # a sample belongs to the step whose move it is in (row 0, the start, to the first step)
    page = pl.page[segs.cut :][np.minimum(k + 1, len(times_t) - 1)]
    step = pl.step[segs.cut :][np.minimum(k + 1, len(times_t) - 1)]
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
