"""A balanced kick: the centre of mass moved over the stance foot, the kicking foot lifted, drawn
back, swung forward, brought back and set down, the CoM returned between the feet.

The kick is a timeline of named phases fed to the walk's whole-body machinery
(:func:`bioloidctl.gait.walk.whole_body`): the ZMP reference moves onto the stance sole's centre
(``zmp_inset_mm`` toward the middle) in ``shift_s`` and stays there while the foot is off the
ground, the CoM follows it by the same cart-table preview control, and the pelvis is moved until
the whole-body CoM of the mass model (the swinging leg included) is where the controller wants
it. The swinging foot stays parallel to the ground at its own side, lifted ``lift_mm``; every
sample is checked as a walk's is (joint limits, the AX-12A's speed, the ZMP inside the stance
sole). Frames and units are the walk's: the ground frame of the start, x forward, y left, z up.

Phases (``step`` of each sample; :data:`PHASES`): hold, shift, lift, draw back, kick, hold out,
return, set down, shift back, settle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import UsageError
from ..model.robot import Robot
from . import footsteps as fsmod
from .swing import smoothstep
from .walk import HOLD_S, Walk, WalkParams, _Body, _Timeline, check_ranges, whole_body

#: the phases of a kick, in order (the ``step`` index of each sample names one)
PHASES = (
    "the hold",
    "the shift onto the stance foot",
    "the lift",
    "the draw back",
    "the kick",
    "the hold out",
    "the return",
    "the set down",
    "the shift back",
    "the settle",
)
#: the kick's stance: the tuned walk's pelvis height, lean and ankle trim of session 11, with
#: which the kick was made and checked in simulation (docs/walk.md); the walk's defaults have
#: been re-tuned since, the kick keeps these
KICK_STANCE = {"pelvis_height_mm": 191.4992, "hip_pitch_deg": 3.5588, "ankle_pitch_deg": 2.935}


@dataclass(frozen=True)
class KickParams:
    """The knobs of a kick (mm, degrees, seconds): ``foot`` kicks (``"r"`` or ``"l"``), reaching
    ``reach_mm`` ahead of the stance foot in ``kick_s`` from ``back_mm`` behind it, ``lift_mm``
    off the ground. Pelvis, lean and ankle trim default to :data:`KICK_STANCE`."""

    foot: str = "r"
    reach_mm: float = 45.0
    back_mm: float = 25.0
    lift_mm: float = 20.0
    kick_s: float = 0.3
    shift_s: float = 1.0
    lift_s: float = 0.5
    zmp_inset_mm: float = 0.0
    pelvis_height_mm: float = KICK_STANCE["pelvis_height_mm"]
    hip_pitch_deg: float = KICK_STANCE["hip_pitch_deg"]
    ankle_pitch_deg: float = KICK_STANCE["ankle_pitch_deg"]
    ankle_roll_deg: float = 0.0
    separation_mm: float | None = None
    rate_hz: float = 100.0
    preview_s: float = 1.0
    settle_s: float = 1.0


def check(k: KickParams) -> None:
    """Each knob finite and in its range, or a usage error naming its option."""
    if k.foot not in ("r", "l"):
        raise UsageError(f"{k.foot!r}: the kicking foot is r or l", where="--foot")
    checks = [
        ("--reach", k.reach_mm, 0.0, 80.0),
        ("--back", k.back_mm, 0.0, 60.0),
        ("--lift", k.lift_mm, 5.0, 60.0),
        ("--kick-time", k.kick_s, 0.1, 3.0),
        ("--shift-time", k.shift_s, 0.3, 5.0),
        ("--lift-time", k.lift_s, 0.2, 3.0),
        ("--zmp-inset", k.zmp_inset_mm, -15.0, 15.0),
        ("--pelvis-height", k.pelvis_height_mm, 80.0, 260.0),
        ("--hip-pitch", k.hip_pitch_deg, -30.0, 30.0),
        ("--ankle-pitch", k.ankle_pitch_deg, -15.0, 15.0),
        ("--ankle-roll", k.ankle_roll_deg, -15.0, 15.0),
        ("--rate", k.rate_hz, 10.0, 1000.0),
        ("--preview", k.preview_s, 0.1, 3.0),
        ("--settle", k.settle_s, 0.0, 10.0),
    ]
    check_ranges(checks, k.separation_mm)


def _walk_params(k: KickParams) -> WalkParams:
    """The walk knobs the whole-body machinery reads (pelvis, lean, trims, rate, preview)."""
    return WalkParams(
        steps=1,
        step_length_mm=0.0,
        period_s=k.kick_s,
        foot_lift_mm=k.lift_mm,
        pelvis_height_mm=k.pelvis_height_mm,
        hip_pitch_deg=k.hip_pitch_deg,
        ankle_pitch_deg=k.ankle_pitch_deg,
        ankle_roll_deg=k.ankle_roll_deg,
        arm_swing=0.0,
        pelvis_yaw=0.0,  # the pelvis faces the feet: the kick is not a stride
        zmp_inset_mm=k.zmp_inset_mm,
        separation_mm=k.separation_mm,
        rate_hz=k.rate_hz,
        preview_s=k.preview_s,
        settle_s=k.settle_s,
    )


def timeline(k: KickParams, separation_mm: float) -> tuple[_Timeline, fsmod.Plan]:
    """The kick's feet, ZMP reference, support and phase per sample; the plan of its one footfall
    (the kicking foot set down where it was)."""
    swing = k.foot
    stance = "l" if swing == "r" else "r"
    half = separation_mm / 2.0
    y = {"l": half, "r": -half}
    toward = 1.0 if stance == "r" else -1.0  # toward the body's middle
    z_stance = np.array([0.0, y[stance] + toward * k.zmp_inset_mm])
    # (phase, seconds) in order
    durs = [
        HOLD_S,
        k.shift_s,
        k.lift_s,
        0.4 + k.back_mm / 200.0,  # the draw back: unhurried
        k.kick_s,
        0.15,
        0.4 + k.reach_mm / 200.0,
        k.lift_s,
        k.shift_s,
        k.settle_s,
    ]
    edges = np.concatenate([[0.0], np.cumsum(durs)])
    K = round(edges[-1] * k.rate_hz) + 1
    t = np.arange(K) / k.rate_hz
    phase = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(PHASES) - 1)

    def s_of(i: int) -> np.ndarray:  # the smooth 0 → 1 of phase i at every sample (0 before, 1 after)
        return smoothstep((t - edges[i]) / (edges[i + 1] - edges[i]))

    feet = {s: np.tile([0.0, y[s], 0.0, 0.0], (K, 1)) for s in ("r", "l")}
    f = feet[swing]
    up = s_of(2) - s_of(7)  # lifted in phase 2, set down in phase 7
    f[:, 2] = k.lift_mm * up
    # x: 0 → −back (phase 3) → +reach (phase 4, the kick) → 0 (phase 6)
    f[:, 0] = -k.back_mm * s_of(3) + (k.reach_mm + k.back_mm) * s_of(4) - k.reach_mm * s_of(6)
    mid = np.zeros(2)
    zmp = mid + (s_of(1) - s_of(8))[:, None] * (z_stance - mid)
    support = np.full(K, "both", dtype="<U4")
    support[(phase >= 2) & (phase <= 7)] = stance
    start = {s: fsmod.Footstep(s, 0.0, y[s], 0.0, 0) for s in ("r", "l")}
    plan = fsmod.Plan(start, (fsmod.Footstep(swing, 0.0, y[swing], 0.0, 1),), np.zeros((2, 3)), separation_mm)
    knobs = f"reach {k.reach_mm:g} mm, back {k.back_mm:g} mm, lift {k.lift_mm:g} mm"
    tl = _Timeline(
        t,
        feet,
        zmp,
        support,
        phase.astype(np.int64),
        labels=PHASES,
        knobs=knobs,
        slower="lengthen --kick-time or shorten --reach/--back",
        smaller="lengthen --shift-time or --kick-time",
    )
    return tl, plan


def generate(robot: Robot, k: KickParams) -> Walk:
    """The kick of ``k`` for ``robot``, checked as a walk is → a :class:`~bioloidctl.gait.walk.Walk`
    of kind ``"kick"`` (its samples, pages and files are a walk's) with the kick's summary."""
    check(k)
    p = _walk_params(k)
    body = _Body(robot, p)
    sep = k.separation_mm
    if sep is None:
        W = body.tree.relative(["r_foot", "l_foot"], np.radians(body.init)[None], "pelvis")
        sep = float(abs(W["l_foot"][1][0, 0, 3] - W["r_foot"][1][0, 0, 3]))
    tl, plan = timeline(k, sep)
    w = whole_body(body, p, plan, tl, kind="kick")
    w.summary = summary(w, k)
    return w


def summary(w: Walk, k: KickParams) -> dict[str, Any]:
    """The kick's numbers: the reach and draw back the soles reached (FK), the swing foot's top
    speed, the CoM's largest distance from the stance sole's centre on one foot, the ZMP's margin."""
    swing, stance = k.foot, ("l" if k.foot == "r" else "r")
    x = w.feet[swing][:, 0, 3] - w.feet[stance][:, 0, 3]
    v = np.abs(np.diff(w.feet[swing][:, 0, 3])) * w.params.rate_hz
    one = w.support == stance
    c_st = w.feet[stance][:, :2, 3]
    off = np.linalg.norm(w.com[:, :2] - c_st, axis=1)
    speed = np.abs(np.diff(w.q_deg, axis=0)).max(axis=0) * w.params.rate_hz
    j = int(np.argmax(speed))
    err = np.linalg.norm(w.zmp[:, :2] - w.zmp_ref, axis=1)
    return {
        "foot": swing,
        "reach_mm": float(x.max()),
        "back_mm": float(-x.min()),
        "lift_mm": float((w.feet[swing][:, 2, 3] - w.feet[swing][0, 2, 3]).max()),
        "kick_s": k.kick_s,
        "swing_speed_mm_s": float(v.max()),
        "single_support_s": float(one.sum() / w.params.rate_hz),
        "com_from_stance_mm": float(off[one].max()),
        "zmp_min_margin_mm": float(np.nanmin(w.margin_mm)),
        "zmp_max_error_mm": float(err.max()),
        "max_joint_speed_deg_s": float(speed[j]),
        "max_joint_speed_id": int(w.robot.motor_ids[j]),
        "duration_s": float(w.t_s[-1]),
        "samples": len(w.t_s),
        "rate_hz": w.params.rate_hz,
    }


__all__ = ["PHASES", "KickParams", "check", "generate", "summary", "timeline"]
