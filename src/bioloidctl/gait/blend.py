"""The plain ``walk`` command's knobs: each step takes the tuned knobs of its direction.

A walk's knobs that suit walking forward do not suit walking sideways (with the forward
defaults, ``walk --steps 12 --step-length 0 --lateral 15`` reaches 82 % of its plan in
simulation). ``walk tune`` made one file a direction (``data/<direction>.json`` in this package:
``forward`` — the built-in defaults —, ``backward``, ``left``, ``right``, ``turn``); here each step
of a walk gets the knobs of its direction, blended where a step mixes directions:

* the step ``(dx, dy, dθ)`` (mm forward, mm left, degrees left) is measured against each
  direction's own tuned step, its *shares* — forward ``dx / 59``, backward ``−dx / 39.6``, left
  ``dy / 20.1``, right ``−dy / 22.5``, turn ``|dθ| / 17.1`` (negative parts count zero; a right
  turn takes the turn file's knobs, the walk being mirror-symmetric) —, and the directions'
  weights are the squared shares normalised to sum to 1: a pure sideways step is all ``left``,
  ``(35 mm, 0, 8°)`` is 62 % forward and 38 % turn, the default forward step with a 10° turn 75 %
  and 25 %. A step of zero (stepping in place) is ``forward``. The rule is continuous in the step
  everywhere but at zero, and the same for any step size in one direction.
* each tuned knob not given (by a flag or a parameters file) is the weighted mean of the
  directions' values (:data:`BLENDED`); the step knobs (``step_length_mm``, ``lateral_mm``,
  ``turn_deg``) are never blended: they are what the walk is asked to do.
* a step mixing directions asks the legs for each direction's motion at once: once its shares
  together (their Euclidean norm) pass one tuned step, its blended period is stretched by that
  norm over the largest share (:func:`stretch`; 1 for a step of one direction): the default
  forward step with a 10° turn (shares 1.0 and 0.58) steps every 0.35 s, where the blend alone
  (0.30 s) would drive a knee past 413°/s.
* a walk of one step repeated (``--steps``/``--distance``) has one set of knobs; a plan
  (``--plan``) has them per step: the step's time, double support, lift, swing ramp and ZMP inset
  per footfall, the pelvis height, lean, ankle trim, arm swing and pelvis turn changing smoothly
  from step to step (:func:`~bioloidctl.gait.walk.generate`'s ``per_step``), the start's hold and
  shift from the first step and the stop's shift from the last. The legs' compliance level (one
  for the walk's pages) is the steps' weighted mean, rounded (half up).

An explicit flag or a parameters file's key always wins over the blend. Why squared shares and
the norm: of the rules tried in simulation (docs/walk.md), linear weights with the shares' sum as
the stretch toppled the default forward step with a turn or a sideways step in 3–4 of 5 runs,
and without a stretch those were refused (a joint beyond 413°/s); squared weights with the norm
fell once in 85 runs of 17 commands, where the forward knobs alone fell once too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from ..errors import UsageError
from . import footsteps as fsmod
from . import walk as W
from .walk import PARAM_KEYS, Walk, WalkParams

#: the tuned directions, each a parameters file in ``data/`` (``walk tune``'s pick; its command inside)
DIRECTIONS = W.TUNED_DIRECTIONS
#: per direction: the step knob that moves the robot and the sign of its travel
STEP = {
    "forward": ("step_length_mm", 1.0),
    "backward": ("step_length_mm", -1.0),
    "left": ("lateral_mm", 1.0),
    "right": ("lateral_mm", -1.0),
    "turn": ("turn_deg", 1.0),
}
STEP_KEYS = ("step_length_mm", "lateral_mm", "turn_deg")
#: the knobs blended from the directions' files (the step knobs are the walk's own)
BLENDED = (
    "period_s",
    "double_support",
    "foot_lift_mm",
    "pelvis_height_mm",
    "hip_pitch_deg",
    "zmp_inset_mm",
    "arm_swing",
    "ankle_pitch_deg",
    "swing_ramp",
    "hold_s",
    "shift",
    "pelvis_yaw",
)
DATA = W.TUNED_DIR


def path(direction: str) -> Path:
    """The tuned parameters file of ``direction`` (one of :data:`DIRECTIONS`), in the package."""
    if direction not in DIRECTIONS:
        raise UsageError(f"{direction!r}: use {', '.join(DIRECTIONS)}", where="direction")
    return DATA / f"{direction}.json"


@cache
def _file(direction: str) -> str:
    return path(direction).read_text(encoding="utf-8")


def tuned(direction: str) -> dict[str, Any]:
    """The tuned file of ``direction``: ``params`` (the knobs) and what they measured (a copy)."""
    return json.loads(_file(direction))


#: tuned knobs standing in for some directions' files (``{direction: params}``): what ``walk
#: tune`` checks a candidate with, as the plain commands would walk it were it that direction's file
Files = Mapping[str, Mapping[str, Any]]


def knobs(direction: str, files: Files | None = None) -> dict[str, Any]:
    """The tuned knobs of ``direction``: every :data:`BLENDED` knob, its step and ``compliance``
    (a knob its file lacks: :class:`WalkParams`' default); ``files``: a direction's params there
    instead of its file's."""
    if files and direction in files:
        return dict(_knobs_of(files[direction]))
    return dict(_knobs(direction))


@cache
def _knobs(direction: str) -> tuple[tuple[str, Any], ...]:
    return _knobs_of(tuned(direction)["params"])


def _knobs_of(p: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    from .report import LEG_COMPLIANCE

    d = WalkParams()
    out = {k: p.get(k, getattr(d, k)) for k in (*BLENDED, *STEP_KEYS)}
    out["compliance"] = int(p.get("compliance", LEG_COMPLIANCE))
    return tuple(out.items())


def shares(dx_mm: float, dy_mm: float, dtheta_deg: float, files: Files | None = None) -> dict[str, float]:
    """How much of each direction's own tuned step a step of ``dx_mm`` forward, ``dy_mm`` left
    and ``dtheta_deg`` left is (≥ 0; 1: the tuned step; a right turn counts as a turn)."""
    out = {}
    for d in DIRECTIONS:
        key, sign = STEP[d]
        v = {"step_length_mm": dx_mm, "lateral_mm": dy_mm, "turn_deg": dtheta_deg}[key]
        own = abs(float(knobs(d, files)[key]))
        out[d] = (abs(v) if d == "turn" else max(sign * v, 0.0)) / own
    return out


def weights(dx_mm: float, dy_mm: float, dtheta_deg: float, files: Files | None = None) -> dict[str, float]:
    """Each direction's weight (summing to 1) for a step: its :func:`shares` squared, normalised
    (the module's rule); a step of zero: all ``forward``."""
    sq = {d: v * v for d, v in shares(dx_mm, dy_mm, dtheta_deg, files).items()}
    total = sum(sq.values())
    if not total > 0:
        return {"forward": 1.0}
    return {d: v / total for d, v in sq.items() if v > 0}


def stretch(dx_mm: float, dy_mm: float, dtheta_deg: float, files: Files | None = None) -> float:
    """The factor on a step's blended period: a step mixing directions asks the legs for each
    direction's motion at once, so once its shares together (their Euclidean norm) pass one tuned
    step it takes that much longer: ``max(1, ‖s‖) / max(1, max s)`` — 1 for a step of one
    direction, of any size, and for a mixed step within one tuned step; continuous."""
    s = list(shares(dx_mm, dy_mm, dtheta_deg, files).values())
    return max(1.0, math.hypot(*s)) / max(1.0, max(s))


def blended(w: dict[str, float], files: Files | None = None) -> dict[str, float]:
    """The :data:`BLENDED` knobs and ``compliance`` (not rounded) for direction weights ``w``."""
    out = dict.fromkeys((*BLENDED, "compliance"), 0.0)
    for d, wd in w.items():
        k = knobs(d, files)
        for key in out:
            out[key] += wd * float(k[key])
    return out


def _mix(
    dx_mm: float, dy_mm: float, dtheta_deg: float, files: Files | None = None
) -> tuple[dict[str, float], dict[str, float]]:
    """``(weights, knobs)`` of a step: the blend, its period stretched (:func:`stretch`)."""
    w = weights(dx_mm, dy_mm, dtheta_deg, files)
    mix = blended(w, files)
    mix["period_s"] *= stretch(dx_mm, dy_mm, dtheta_deg, files)
    return w, mix


@dataclass(frozen=True)
class Knobs:
    """A plain walk's knobs (:func:`resolve`): ``params`` (the walk's, a plan's first step's where
    they change), ``per_step`` (a plan's knobs a step, :func:`~bioloidctl.gait.walk.generate`'s;
    ``None`` for a walk of one step repeated), ``compliance`` (the legs' level of its pages),
    ``weights`` (the directions' mean weights over its steps) and ``given`` (the tuned knobs a
    flag or a parameters file set, which the blend left alone)."""

    params: WalkParams
    per_step: dict[str, tuple[float, ...]] | None
    compliance: int
    weights: dict[str, float]
    given: tuple[str, ...]


def merge(flags: dict[str, Any], file_values: dict[str, Any], distance: bool = False) -> dict[str, Any]:
    """What a plain walk is given: a parameters file's values (``walk --params``), and over them
    the flags given explicitly (a flag wins); with ``--distance`` the file's ``steps`` does not
    count (the distance sets the steps)."""
    out = {k: v for k, v in file_values.items() if not (distance and k == "steps")}
    out.update(flags)
    return out


def resolve(
    given: dict[str, Any],
    moves: list[fsmod.Move] | None = None,
    distance_mm: float | None = None,
    files: Files | None = None,
) -> Knobs:
    """The knobs of a plain walk: ``given`` (``walk``'s flags given and a parameters file's keys,
    :func:`merge`: :data:`~bioloidctl.gait.walk.PARAM_KEYS`) wins; each tuned knob not given is
    blended from the directions' files by the step's direction (``moves``: each plan step's own;
    else the walk's step, ``given``'s ``step_length_mm`` — default the forward one's —,
    ``lateral_mm``, ``turn_deg``), the period stretched for a step mixing directions
    (:func:`stretch`); the rest are :class:`WalkParams`' defaults. ``distance_mm``: the walk covers
    this in the fewest steps of at most the step length (``--distance``); ``files``: tuned knobs
    standing in for some directions' files (:data:`Files`)."""
    bad = [k for k in given if k not in PARAM_KEYS]
    if bad:
        raise UsageError(f"unknown parameter {bad[0]!r}; known: {', '.join(PARAM_KEYS)}")
    # each knob given within its range before any blending (an infinite step has no shares)
    W.check_ranges([(opt, given[name], lo, hi) for opt, name, lo, hi in W._RANGES if name in given])
    base = dict(given)
    d = WalkParams()
    if files and "forward" in files and "step_length_mm" not in base:  # the default step is the forward file's
        base["step_length_mm"] = float(knobs("forward", files)["step_length_mm"])
    if distance_mm is not None:
        step = base.get("step_length_mm", d.step_length_mm)
        base["steps"], base["step_length_mm"] = fsmod.steps_for_distance(distance_mm, abs(step) if step else 30.0)
    free = [k for k in BLENDED if k not in base]
    told = tuple(k for k in (*BLENDED, "compliance") if k in base)
    own = {k: v for k, v in base.items() if k != "compliance"}
    if moves is None:
        step = [base.get("step_length_mm", d.step_length_mm), base.get("lateral_mm", 0.0), base.get("turn_deg", 0.0)]
        w, mix = _mix(*step, files=files)
        compliance = int(base["compliance"]) if "compliance" in base else _level(mix["compliance"])
        return Knobs(WalkParams(**{**{k: mix[k] for k in free}, **own}), None, compliance, _rounded(w), told)
    ws, mixes = zip(*(_mix(m.dx_mm, m.dy_mm, m.dtheta_deg, files) for m in moves))
    per_step: dict[str, tuple[float, ...]] = {k: tuple(mx[k] for mx in mixes) for k in free if k != "hold_s"}
    if "period_s" in per_step:  # a step's own period_s wins over the blend
        own_t = [m.period_s for m in moves]
        per_step["period_s"] = tuple(mx["period_s"] if t is None else t for t, mx in zip(own_t, mixes))
    mean = {dd: sum(w.get(dd, 0.0) for w in ws) / len(ws) for dd in DIRECTIONS}
    level = sum(m["compliance"] for m in mixes) / len(mixes)
    compliance = int(base["compliance"]) if "compliance" in base else _level(level)
    params = WalkParams(**{**{k: mixes[0][k] for k in free}, **own})
    return Knobs(params, per_step or None, compliance, _rounded({k: v for k, v in mean.items() if v > 0}), told)


def _level(v: float) -> int:
    return math.floor(v + 0.5)  # half up: a walk half forward (4) and half sideways (3) takes 4


def _rounded(w: dict[str, float]) -> dict[str, float]:
    return {k: round(v, 4) for k, v in w.items()}


def generate(robot, knobs: Knobs, moves=None) -> Walk:
    """The walk of :func:`resolve`'s ``knobs`` (and a plan's ``moves``); its summary says where
    its knobs came from: ``blend`` (the directions' mean weights over its steps) and ``given``
    (the tuned knobs set by a flag or a parameters file)."""
    out = W.generate(robot, knobs.params, moves, knobs.per_step)
    out.summary["blend"] = dict(knobs.weights)
    out.summary["given"] = list(knobs.given)
    return out


__all__ = [
    "BLENDED",
    "DIRECTIONS",
    "STEP",
    "Knobs",
    "blended",
    "generate",
    "knobs",
    "merge",
    "path",
    "resolve",
    "shares",
    "stretch",
    "tuned",
    "weights",
]
