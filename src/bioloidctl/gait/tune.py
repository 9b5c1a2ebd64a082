"""Tune the walk in simulation: each candidate is generated, written as RoboPlus pages, played in
MuJoCo as the controller plays them (``sim motion``'s path) and, when asked, replayed under
randomised physics; the search keeps the fastest candidate that stands in every run, keeps its ZMP
inside the feet and its servos within the AX-12A's continuous rating, and goes where it is meant
to go. The optimiser is Optuna's (TPE by default, seeded: the same seed, the same trials).

Speeds are measured, not commanded: the torso's travel in the walk's direction over the time the
pages play (the walk's settle and the hold after it excluded), the robot standing in the walk's
first pose when they start, as ROBOTIS' page 32 is measured from its Walk Ready pose
(:func:`page_speed`), so the two compare in the same simulator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import gyro as G
from ..errors import BioloidError, UsageError
from ..model.robot import Robot
from . import footsteps as fsmod
from .walk import MAX_SPEED_DEG_S, WalkError, WalkParams, generate

#: the directions a tune walks, and the step knob that sets where it goes
DIRECTIONS = ("forward", "backward", "left", "right", "turn")
#: the fastest joint a candidate may command by default (°/s): the generator's bound, what ROBOTIS'
#: page 32 commands (the AX-12A's no-load speed, :data:`~.walk.NO_LOAD_DEG_S`, 354°/s, is the
#: simulated servo's own limit: it lags a goal moving faster); ``walk tune --max-joint-speed``
#: sets a lower one. The room for the same walk with a turn or a sideways step is checked, not
#: assumed: a forward candidate must also generate :data:`VARIANTS` under the generator's bound
DEFAULT_JOINT_BOUND = MAX_SPEED_DEG_S
#: how far a candidate's measured progress may miss its plan (a share of it)
REACH_TOLERANCE = 0.10
#: the largest ZMP tracking error a candidate may have (mm): the whole body's cart-table ZMP
#: against the reference at every sample (the walk summary's ``zmp_max_error_mm``), what issue 36
#: holds every walk to (session 15's ``--min-stood 0.95`` pick tracked within 10.9 mm)
ZMP_TRACKING_MM = 10.0
#: seconds the simulation holds the last pose after the pages (not counted in a speed)
HOLD_S = 0.5
#: what a forward candidate (the defaults' search) must also generate, 4 steps each: the same
#: knobs with a sideways step or a turn instead (``walk --lateral 15 --step-length 0``,
#: ``walk --turn 10``), as a user asks of the defaults
VARIANTS = (
    {"lateral_mm": 15.0, "step_length_mm": 0.0},
    {"lateral_mm": -15.0, "step_length_mm": 0.0},
    {"turn_deg": 10.0},
    {"turn_deg": -10.0},
    {"turn_deg": 10.0, "step_length_mm": 0.0},
)
#: what a forward candidate must also walk in simulation, within :data:`REACH_TOLERANCE` of its
#: path: a plan of straight, turning and sideways steps (dx, dy mm, dθ °, the step's time or
#: ``None``; examples/walk/plan.jsonl)
PLAN_CHECK = (
    *[(35.0, 0.0, 0.0, None)] * 3,
    *[(35.0, 0.0, 8.0, None)] * 3,
    *[(35.0, 0.0, 0.0, None)] * 2,
    *[(20.0, 10.0, 0.0, None)] * 2,
    *[(35.0, 0.0, 0.0, 0.4)] * 2,
)
#: ``walk tune --sampler``: Optuna's TPE (a global search) or CMA-ES (from the first candidate);
#: CMA-ES's first step, a share of each knob's range
SAMPLERS = ("tpe", "cmaes")
CMAES_SIGMA = 0.1
#: ``walk tune --confirm``: how many of the fastest qualified candidates are confirmed, and the
#: the largest ``--seed``: Optuna's samplers seed numpy's legacy generator, which takes 0…2³²−1
MAX_SEED = 2**32 - 1
#: offset of the confirmation runs' seed from the search's (runs the search did not see)
CONFIRM_TOP = 10
CONFIRM_SEED = 100_000
#: of the confirmed candidates that stood in the most runs, the pick reaches its plan within this
#: share when one does: half of :data:`REACH_TOLERANCE`, so the pick is not one at its edge (room
#: for another machine's numerics; session 12's turn run picked a walk reaching 1.098)
CONFIRM_REACH = REACH_TOLERANCE / 2
#: the AX-12A's continuous rating (N·m): ROBOTIS advises loads of at most 1/5 of the stall torque
RATED_NM = 0.3
#: what ROBOTIS' own forward walk needs of its servos: page 32's hottest servo's RMS torque (N·m;
#: id 10, the left hip roll) over 10 loops and its exit, measured as :func:`evaluate` measures a
#: candidate (:func:`page_speed`'s ``rms_torque_nm``) on the built-in AX-12A at 11.1 V — the servo
#: and supply the defaults are tuned on. Recomputed by ``benchmarks/walk.py``
#: (``page32_rms_torque_nm``) and by a test that fails when the servo model changes it (the old
#: position servo at 12 V: 0.362; on the battery's 10–12.6 V: 0.378–0.405; docs/walk.md)
PAGE32_RMS_NM = 0.4003


def torque_bound(page_rms_nm: float, rated_nm: float = RATED_NM) -> float:
    """The servos' torque bound (N·m) held against each servo's RMS torque over a walk (a
    continuous rating is thermal): the rating, raised to what ROBOTIS' page 32 needs in the same
    simulator (``page_rms_nm``, its hottest servo's RMS torque) rounded up to the mN·m — a bound
    that rejects the robot's own walk is the model's error, so the tuner may load a servo as much
    as ROBOTIS' walk loads its hottest, and no more."""
    return max(float(rated_nm), math.ceil(float(page_rms_nm) * 1000.0 - 1e-9) / 1000.0)


#: the bound :func:`score` holds candidates to: :func:`torque_bound` of :data:`PAGE32_RMS_NM`
#: (0.401 N·m; it was 0.375, 0.3 × 1.25, set from page 32's 0.36 on the old position servo)
CONTINUOUS_NM = torque_bound(PAGE32_RMS_NM)


@dataclass(frozen=True)
class Knob:
    """One searched parameter: a :class:`WalkParams` field (or ``compliance``) and its range."""

    name: str
    low: float
    high: float
    integer: bool = False


#: the search space (mm, degrees, seconds); the step knob of each direction is added to it
SPACE = (
    Knob("period_s", 0.22, 0.6),
    Knob("double_support", 0.05, 0.35),
    Knob("foot_lift_mm", 10.0, 30.0),
    Knob("pelvis_height_mm", 178.0, 205.0),
    Knob("hip_pitch_deg", -4.0, 12.0),
    Knob("zmp_inset_mm", 4.0, 20.0),
    Knob("arm_swing", 0.0, 1.0),
    Knob("ankle_pitch_deg", -3.0, 3.0),
    Knob("compliance", 2, 5, integer=True),
    Knob("swing_ramp", 0.25, 0.5),
    Knob("hold_s", 0.0, 0.5),
    Knob("shift", 0.25, 1.2),
    Knob("pelvis_yaw", 0.0, 0.8),
)
#: ``walk tune --tune-gyro``: the stock balance's divisors and factors, searched with the walk's
#: knobs (whole numbers, as the task program holds them: :data:`bioloidctl.gyro.GAIN_KNOBS`)
GYRO_SPACE = tuple(Knob(name, lo, hi, integer=True) for name, (_, lo, hi) in G.GAIN_KNOBS.items())
#: per direction: the knob that moves the robot, its range, and which way its travel counts
STEP_KNOB = {
    "forward": (Knob("step_length_mm", 15.0, 60.0), "x", 1.0),
    "backward": (Knob("step_length_mm", -45.0, -10.0), "x", -1.0),
    "left": (Knob("lateral_mm", 8.0, 30.0), "y", 1.0),
    "right": (Knob("lateral_mm", -30.0, -8.0), "y", -1.0),
    "turn": (Knob("turn_deg", 4.0, 18.0), "turn", 1.0),
}


class TuneError(BioloidError):
    """A tuning run that cannot go on (no candidate walked, a bad option)."""


def balance_for(values: dict[str, Any], balance: G.Balance | None) -> G.Balance | None:
    """The balance a candidate runs: ``balance`` (``None``: none), with the gains of ``values``
    when it holds :data:`GYRO_SPACE`'s knobs (the stock shape, :func:`bioloidctl.gyro.stock_shape`)."""
    if any(k in values for k in G.GAIN_KNOBS):
        return G.stock_shape(values, G.STOCK if balance is None else balance)
    return balance


def _params(values: dict[str, Any], steps: int) -> tuple[WalkParams, int]:
    fields = {f.name for f in dataclasses.fields(WalkParams)}
    kw = {k: v for k, v in values.items() if k in fields}
    kw["steps"] = steps
    from .report import LEG_COMPLIANCE

    return WalkParams(**kw), int(values.get("compliance", LEG_COMPLIANCE))


def _candidate(values: dict[str, Any], direction: str, steps: int) -> tuple[WalkParams, int]:
    """A candidate's walk knobs and legs' compliance: a sideways walk or a turn in place does not
    also step forward."""
    still = {"step_length_mm": 0.0} if direction in ("left", "right", "turn") else {}
    return _params({**still, **values}, steps)


def walk_motion(robot: Robot, p: WalkParams, compliance: int, moves=None, per_step=None):
    """The walk of ``p`` (or of a plan's ``moves``, with ``per_step`` knobs: ``generate``'s) as a
    motion file (its pages from 1) and the walk: ``(Motion, Walk)``."""
    from ..motion import keyframes
    from .report import pages_of

    w = generate(robot, p, moves, per_step)
    pages, _ = pages_of(w, leg_compliance=compliance)
    return keyframes.motion_of(pages, list(robot.motor_ids)), w


def _turn_unwrapped(robot: Robot, res) -> float:
    """The torso's heading change over the run (degrees, + = left), unwrapped tick by tick (a
    turning walk may pass 180°)."""
    from ..kinematics.compiled import physical

    front = physical(robot).tree.parts[0].T[:3, :3].T @ np.array([1.0, 0.0, 0.0])
    f = res.T_world_torso[:, :3, :3] @ front
    return float(np.degrees(np.unwrap(np.arctan2(f[:, 1], f[:, 0]))[-1] - np.arctan2(f[0, 1], f[0, 0])))


def _progress(rep: dict[str, Any], axis: str) -> float:
    if axis == "turn":
        return float(rep["turn_deg"])
    return float(rep["travel_mm"][0 if axis == "x" else 1])


def evaluate(
    robot: Robot,
    values: dict[str, Any],
    direction: str = "forward",
    steps: int = 20,
    randomize: int = 0,
    seed: int = 0,
    mapper=None,
    max_joint_speed: float | None = None,
    drive=None,
    blend: bool = False,
    balance: G.Balance | None = None,
) -> dict[str, Any]:
    """Generate, write and simulate (with the servos of ``drive``, :class:`~bioloidctl.actuator.Drive`:
    default the built-in AX-12A on 11.1 V, and the task's ``balance``, :class:`~bioloidctl.gyro.Balance`,
    with the gains of ``values``' gyro knobs when it has them: :func:`balance_for`; default none)
    one candidate → a record (``blend``: the plain ``walk``
    command's, ``values`` the knobs it is given and the rest blended from the tuned directions,
    :func:`~bioloidctl.gait.blend.resolve`, without the forward search's checks of other walks):
    ``params`` (the :class:`WalkParams` values and ``compliance``), ``ok`` (it qualifies:
    :func:`feasible`), ``why`` when not (each check it failed, :func:`rejections`,
    ``; ``-separated), ``balance`` (the name of the balance that ran), ``simulated`` (generated and
    simulated), ``stood`` (the nominal run did not fall), ``stood_fraction`` (of the nominal and
    ``randomize`` randomised runs), ``speed_mm_s`` (or ``turn_deg_s``: measured progress over
    the pages' time), ``supply_v`` and ``lag_deg`` (the nominal run's), ``planned`` and ``reached``
    (progress commanded and measured, mm or °), ``reach`` (their ratio), ``drift`` (progress off
    the direction: mm sideways, or mm of travel for a turn), ``zmp_margin_p5_mm``,
    ``max_torque_nm``, ``rms_torque_nm``, ``overload_ids``, ``max_joint_speed_deg_s`` and its
    ``max_joint_speed_id``, ``zmp_max_error_mm`` (the generated walk's ZMP tracking error), and ``variant_error`` when a
    forward candidate's knobs do not also generate a sideways walk or a turn (:data:`VARIANTS`)
    or walk :data:`PLAN_CHECK` within :data:`REACH_TOLERANCE` (``plan_error_share``);
    ``joint_speed_bound_deg_s``: the fastest joint :func:`score` lets it command,
    ``max_joint_speed`` (default :data:`DEFAULT_JOINT_BOUND`, 413°/s)."""
    from ..errors import SimulationError
    from ..sim import jobs

    _, axis, sign = STEP_KNOB[direction]
    rec: dict[str, Any] = {"params": dict(values), "ok": False, "simulated": False, "stood": False}
    rec["stood_fraction"] = 0.0
    rec["joint_speed_bound_deg_s"] = round(joint_bound(max_joint_speed), 2)  # what score holds it to
    try:
        balance = balance_for(values, balance)
    except UsageError as exc:
        rec["why"] = f"no balance: {exc}"
        return rec
    rec["balance"] = "off" if balance is None else balance.name
    try:
        if blend:
            from . import blend as B

            still = {"step_length_mm": 0.0} if direction in ("left", "right", "turn") else {}
            k = B.resolve({**still, **values, "steps": steps})
            p, compliance, rec["blend"] = k.params, k.compliance, k.weights
        else:
            p, compliance = _candidate(values, direction, steps)
        m, w = walk_motion(robot, p, compliance)
    except (WalkError, UsageError, ValueError) as exc:
        rec["why"] = f"not generated: {exc}"
        return rec
    if direction == "forward" and not blend:  # the defaults' search: the same knobs must also walk sideways and turn
        _check_variants(robot, values, rec, drive, balance)
    planned = _planned(w, axis)
    try:
        job = _job(robot, m)
        res = jobs.run(robot, job, drive=drive, balance=balance)
    except SimulationError as exc:
        rec["why"] = f"not simulated: {exc}"
        return rec
    rep = res.report
    played = max(rep["sim_seconds"] - HOLD_S - p.settle_s, 1e-6)
    reached = _turn_unwrapped(robot, res) if axis == "turn" else _progress(rep, axis)
    rms = _rms_torque(res)
    over = [int(i) for i, v in zip(res.motor_ids, rms) if v > CONTINUOUS_NM]
    rec.update(
        simulated=True,
        stood=not rep["fell"] and rep.get("down_at_s") is None,
        planned=round(planned, 2),
        reached=round(reached, 2),
        reach=round(reached / planned, 4) if planned else None,
        drift=round(float(rep["travel_mm"][1] if axis == "x" else rep["travel_mm"][0]), 2)
        if axis != "turn"
        else round(float(np.hypot(*rep["travel_mm"])), 2),
        zmp_margin_p5_mm=rep.get("zmp_margin_p5_mm"),
        max_torque_nm=round(max(rep["max_torque_nm"].values()), 3),
        rms_torque_nm=round(float(rms.max()), 3),
        overload_ids=over,
        duration_s=round(played, 3),
        max_joint_speed_deg_s=round(float(w.summary["max_joint_speed_deg_s"]), 1),
        max_joint_speed_id=int(w.summary["max_joint_speed_id"]),
        zmp_max_error_mm=round(float(w.summary["zmp_max_error_mm"]), 2),
    )
    rec["turn_deg_s" if axis == "turn" else "speed_mm_s"] = round(sign * reached / played, 2)
    rec["supply_v"] = rep["supply_v"]
    rec["lag_deg"] = None if rep.get("lag_deg") is None else round(rep["lag_deg"], 3)
    stood = [rec["stood"]]
    if randomize:
        rz = jobs.randomized(robot, job, randomize, seed, 0.0, True, mapper, drive, balance=balance)
        rec["randomized"] = rz
        stood += [True] * round(rz["stood_fraction"] * rz["runs"]) + [False] * (
            rz["runs"] - round(rz["stood_fraction"] * rz["runs"])
        )
    rec["stood_fraction"] = round(sum(stood) / len(stood), 4)
    why = rejections(rec, direction)
    rec["ok"] = not why
    if why:
        rec["why"] = "; ".join(why)
    return rec


def _check_variants(robot: Robot, values: dict[str, Any], rec: dict[str, Any], drive=None, balance=None) -> None:
    """Into ``rec``: ``variant_error`` when the plain commands would not generate each of
    :data:`VARIANTS` or walk :data:`PLAN_CHECK` within :data:`REACH_TOLERANCE` were this candidate
    (``values``) the forward file: each walked as ``walk`` walks it, its knobs
    blended from the directions' files with this one as forward's
    (:func:`~bioloidctl.gait.blend.resolve`'s ``files``: a turn or a side-step takes some of the
    turn's or the sideways file's knobs and a longer period), and the plan's ``plan_error_share``
    when it was walked. The variants are generated (4 steps), the plan simulated; the variants that
    do not step forward (sideways, turning in place) are all their direction's file, so they check
    the other files with this one, not this one. (Before session 17 each was walked with this candidate's knobs alone,
    which no plain command does since the blend: a turn of the fastest forward walks then needed
    a hip beyond 413°/s.)"""
    from ..errors import SimulationError
    from . import blend as B

    files = {"forward": values}  # its step too (a knob it lacks: the defaults')
    for change in VARIANTS:
        try:
            k = B.resolve({**change, "steps": 4}, files=files)
            generate(robot, k.params)
        except (WalkError, UsageError) as exc:
            what = ", ".join(f"{k} {v:g}" for k, v in change.items())
            rec["variant_error"] = f"not generated with {what}: {exc}"
            return
    try:
        got = follow_plan(
            robot, {}, [fsmod.Move(*mv) for mv in PLAN_CHECK], True, drive=drive, balance=balance, files=files
        )
    except (WalkError, SimulationError) as exc:
        rec["variant_error"] = f"the plan check: {exc}"
        return
    rec["plan_error_share"] = got["error_share"]
    if got["fell"] or got["error_share"] > REACH_TOLERANCE:
        how = "fell" if got["fell"] else "off"
        rec["variant_error"] = f"the plan check: {how} by {got['error_share']:.1%} of its path"


def follow_plan(
    robot: Robot, values: dict[str, Any], moves, blend: bool = False, drive=None, balance=None, files=None
) -> dict[str, Any]:
    """Simulate (with the servos of ``drive`` and the task's ``balance``: :func:`balance_for`) the
    walk of a plan file's ``moves`` with the knobs ``values`` (a parameters file's; ``blend``: the
    knobs given to the plain ``walk --plan``, the rest blended step by step from the tuned
    directions, :func:`~bioloidctl.gait.blend.resolve`, with ``files`` standing in for some
    directions' files) → ``planned`` and ``reached`` (the body's
    end: x, y mm and heading °, start's ground frame), ``error_mm`` (between them), ``path_mm``
    (the plan's length), ``error_share`` (error over path) and ``fell``."""
    from ..sim import jobs

    per_step = None
    if blend:
        from . import blend as B

        k = B.resolve(dict(values), moves, files=files)
        p, per_step, compliance = k.params, k.per_step, k.compliance
    else:
        p, compliance = _params(values, len(moves))
    m, w = walk_motion(robot, p, compliance, moves, per_step)
    job = jobs.motion_job(robot, m, 1, hold_s=HOLD_S, start="stand", source="plan", from_="init")
    res = jobs.run(robot, job, drive=drive, balance=balance_for(values, balance))
    end = w.plan.centres[-1]
    got = (*res.report["travel_mm"], _turn_unwrapped(robot, res))
    err = float(np.hypot(got[0] - end[0], got[1] - end[1]))
    return {
        "planned": [round(float(end[0]), 1), round(float(end[1]), 1), round(float(np.degrees(end[2])), 1)],
        "reached": [round(float(v), 1) for v in got],
        "error_mm": round(err, 1),
        "path_mm": round(w.plan.distance_mm, 1),
        "error_share": round(err / max(w.plan.distance_mm, 1e-9), 4),
        "fell": res.report["fell"],
    }


def _planned(w, axis: str) -> float:
    """The walk's commanded progress: the body centre's end (x, y mm, or yaw °) in the start's
    ground frame."""
    end = w.plan.centres[-1]
    if axis == "turn":
        return float(np.degrees(end[2]))
    return float(end[0 if axis == "x" else 1])


def _simulated(rec: dict[str, Any]) -> bool:
    """The candidate was generated and simulated (a record of :func:`evaluate`; a record without
    ``simulated``, written by hand, counts as simulated when it says ``ok``)."""
    return bool(rec.get("simulated", rec.get("ok")))


def _penalties(rec: dict[str, Any], direction: str) -> list[tuple[str, float]]:
    """Each check a simulated candidate fails: what failed (a phrase for ``why``) and its
    penalty in :func:`score` (how far it missed, scaled)."""
    out: list[tuple[str, float]] = []
    frac = float(rec["stood_fraction"])
    if frac < 1.0:
        runs = 1 + int(rec.get("randomized", {}).get("runs", 0))
        fell = max(1, round((1.0 - frac) * runs))
        out.append((f"fell in {fell} of its {runs} runs", (1.0 - frac) * 200.0))
    over = rec.get("overload_ids") or []
    if over:
        ids = ", ".join(str(i) for i in over)
        what = f"id {ids} beyond" if len(over) == 1 else f"ids {ids} beyond"
        hot = f" (the hottest at {rec['rms_torque_nm']} N·m)" if rec.get("rms_torque_nm") is not None else ""
        out.append((f"{what} the servos' {CONTINUOUS_NM:g} N·m RMS bound{hot}", 20.0 * len(over)))
    reach = rec.get("reach")
    if reach is not None and not 1.0 - REACH_TOLERANCE <= reach <= 1.0 + REACH_TOLERANCE:
        out.append((f"reached {reach:.1%} of its plan (within {REACH_TOLERANCE:.0%} asked)", 100.0 * abs(1.0 - reach)))
    fast = rec.get("max_joint_speed_deg_s")
    bound = rec.get("joint_speed_bound_deg_s", DEFAULT_JOINT_BOUND)
    if fast is not None and fast > bound:  # beyond what the servos are meant to be asked
        who = f"id {rec['max_joint_speed_id']}" if rec.get("max_joint_speed_id") is not None else "a joint"
        out.append((f"commands {who} at {fast:g}°/s, beyond the {bound:g}°/s bound", (fast - bound) * 2.0))
    zmp = rec.get("zmp_max_error_mm")
    if zmp is not None and zmp > ZMP_TRACKING_MM:  # the pages do not follow the ZMP reference they were planned on
        out.append(
            (
                f"tracks its ZMP reference within {zmp:g} mm, beyond the {ZMP_TRACKING_MM:g} mm asked",
                (zmp - ZMP_TRACKING_MM) * 5.0,
            )
        )
    if rec.get("variant_error"):  # the same knobs do not walk sideways or turn
        out.append((f"its knobs do not walk every direction: {rec['variant_error']}", 50.0))
    prog = abs(float(rec.get("reached", 0.0)))
    if direction != "turn" and prog > 0 and abs(rec.get("drift", 0.0)) > 0.25 * prog:
        out.append(
            (
                f"drifted {abs(rec['drift']):g} mm off its direction, more than a quarter of its {prog:g} mm",
                50.0 * abs(rec["drift"]) / prog,
            )
        )
    return out


def score(rec: dict[str, Any], direction: str) -> float:
    """What the search maximises: the measured speed (mm/s; °/s for a turn) of a candidate that
    stood in every run, kept its servos within the continuous rating and reached its plan within
    :data:`REACH_TOLERANCE` without drifting more than a quarter of its progress sideways, kept its
    joints within its ``joint_speed_bound_deg_s`` (default: :data:`DEFAULT_JOINT_BOUND`), tracked its
    ZMP reference within :data:`ZMP_TRACKING_MM` (``zmp_max_error_mm``) and (forward)
    also generates sideways and turning (:data:`VARIANTS`) and walks :data:`PLAN_CHECK`; otherwise
    below zero, by how far it missed (so the search is led back toward walks that stand)."""
    if not _simulated(rec):
        return -1000.0
    speed = float(rec.get(_key(direction)) or 0.0)
    penalty = sum(v for _, v in _penalties(rec, direction))
    return speed - penalty if penalty == 0 else min(speed, 0.0) - penalty


def rejections(rec: dict[str, Any], direction: str) -> list[str]:
    """Why the tuner would not keep a candidate: each check it failed, in words (empty: it
    qualifies, :func:`feasible`) — not generated or not simulated (its ``why``), fell, a servo
    beyond the torque bound, off its plan, a joint too fast, the ZMP off its reference, the forward
    knobs' other walks, a drift, or a walk going the wrong way."""
    if not _simulated(rec):
        return [rec.get("why") or "not simulated"]
    out = [what for what, _ in _penalties(rec, direction)]
    speed = float(rec.get(_key(direction)) or 0.0)
    if not out and speed < 0:
        out.append(f"went the wrong way ({speed:g} {'°/s' if direction == 'turn' else 'mm/s'})")
    return out


def check_min_stood(min_stood: float | None, confirm: int) -> None:
    """``walk tune --min-stood``: ``None`` (the confirmation's sturdiest) or a share in (0, 1] of
    the ``confirm`` confirmation runs, which there must be."""
    if min_stood is None:
        return
    if not (math.isfinite(min_stood) and 0.0 < min_stood <= 1.0):
        raise UsageError(f"{min_stood} must be a share in (0, 1]", where="--min-stood")
    if not confirm:
        raise UsageError("a share of the confirmation runs needs --confirm N", where="--min-stood")


def joint_bound(max_joint_speed: float | None = None) -> float:
    """The fastest joint speed (°/s) a candidate may command: ``max_joint_speed`` (``walk tune
    --max-joint-speed``), at most the generator's 413°/s, which is the default (session 13's
    default was the AX-12A's no-load 354°/s: ``--max-joint-speed 354``)."""
    if max_joint_speed is None:
        return DEFAULT_JOINT_BOUND
    v = max_joint_speed
    if not (isinstance(v, (int, float)) and math.isfinite(v) and 100.0 <= v <= MAX_SPEED_DEG_S):
        raise UsageError(f"{v} must be in [100, {MAX_SPEED_DEG_S:g}] °/s", where="--max-joint-speed")
    return float(v)


def feasible(rec: dict[str, Any], direction: str) -> bool:
    """A candidate the tuner may keep: :func:`score` without a penalty (what :func:`evaluate`'s
    ``ok`` says; :func:`rejections` says why not)."""
    return _simulated(rec) and score(rec, direction) >= 0.0 and rec["stood_fraction"] == 1.0


def _space(direction: str, tune_gyro: bool = False) -> tuple[Knob, ...]:
    if direction not in DIRECTIONS:
        raise UsageError(f"--direction {direction!r}: use {', '.join(DIRECTIONS)}", where="--direction")
    return (STEP_KNOB[direction][0], *SPACE, *(GYRO_SPACE if tune_gyro else ()))


def require_extras(sampler: str = "tpe"):
    """Optuna (the ``tune`` extra; with ``sampler="cmaes"`` also the ``cmaes`` package) and MuJoCo
    (``sim``), or one line naming the extra to install. Returns the ``optuna`` module."""
    from ..optional import require
    from ..sim import require_mujoco

    optuna = require("optuna", "walk tune needs Optuna: pip install 'bioloidctl[tune]'")
    if sampler == "cmaes":
        require("cmaes", "walk tune --sampler cmaes needs the cmaes package: pip install 'bioloidctl[tune]'")
    require_mujoco()
    return optuna


def tune(
    robot: Robot,
    trials: int = 30,
    seed: int = 0,
    direction: str = "forward",
    steps: int = 12,
    randomize: int = 4,
    engine: Callable | None = None,
    storage: Any = None,
    progress: Callable[[int, dict[str, Any]], None] | None = None,
    start: dict[str, Any] | None = None,
    confirm: int = 0,
    confirm_top: int = CONFIRM_TOP,
    sampler: str = "tpe",
    max_joint_speed: float | None = None,
    min_stood: float | None = None,
    drive=None,
    balance: G.Balance | None = None,
    tune_gyro: bool = False,
) -> dict[str, Any]:
    """Search (on the servos of ``drive``, :class:`~bioloidctl.actuator.Drive`, the robot running
    the task's ``balance``, :class:`~bioloidctl.gyro.Balance`, or none) the walk's knobs
    (:data:`SPACE` and the direction's step; ``tune_gyro``: also the balance's gains,
    :data:`GYRO_SPACE`, from ``balance``'s or the stock ones: the stock task's shape) with Optuna's TPE sampler
    (seeded; ``sampler="cmaes"``: CMA-ES from the first candidate, :data:`CMAES_SIGMA` of each
    knob's range its first step, to refine a known walk): ``trials`` candidates, each
    :func:`evaluate`-d with ``randomize`` randomised runs,
    ``engine`` a :class:`~bioloidctl.engines.LocalSession` or
    :class:`~bioloidctl.engines.DaskSession` evaluating ``engine.width`` candidates at a time
    (Optuna's ask-and-tell in batches; default: here, one at a time), ``storage`` an Optuna
    storage (default: in memory, in this process: the study lives here and only the
    evaluations travel), ``start`` a first candidate to try (default: the built-in
    defaults). ``confirm`` > 0: the ``confirm_top`` fastest candidates that qualified are each
    replayed under ``confirm`` more randomised runs (seeds the search did not use) and the best is
    the fastest of those that stood in the most of them (a search keeps the candidates that got
    through its own few runs, some by luck); each gets ``confirmed`` ``{"runs", "stood_fraction",
    "seed"}``; ``min_stood`` (a share, :func:`check_min_stood`): of those that stood in at least
    that share of them instead, when any did (a sturdiness target, as issue #26 sets 90 %).
    ``max_joint_speed``: the fastest joint a candidate may command (:func:`joint_bound`).
    Returns ``{"best": record | None, "trials": [records], "direction", "seed", …}``."""
    if sampler not in SAMPLERS:
        raise UsageError(f"{sampler!r}: use {' or '.join(SAMPLERS)}", where="--sampler")
    bound = joint_bound(max_joint_speed)  # a bad bound is refused before the search
    check_min_stood(min_stood, confirm)
    if tune_gyro:
        gains = G.shape_of(G.STOCK if balance is None else balance)
        if gains is None:
            raise UsageError(
                f"{balance.name!r} is not the stock task's shape (knee and ankle pitch on the front/back rate, "
                "hip roll and ankle roll on the left/right rate, 4·g/divisor): --tune-gyro searches that shape",
                where="--tune-gyro",
            )
        balance = G.STOCK if balance is None else balance
    optuna = require_extras(sampler)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    from ..sim import prepare

    prepare(robot, drive)  # the body and its MJCF once, before the engine's workers fork
    knobs = _space(direction, tune_gyro)
    first = dict(start or {})
    defaults = WalkParams()
    from .report import LEG_COMPLIANCE

    base = {k.name: getattr(defaults, k.name, LEG_COMPLIANCE) for k in knobs}
    base["compliance"] = LEG_COMPLIANCE
    if tune_gyro:
        base |= gains
    knob0 = knobs[0]
    base[knob0.name] = min(max(base[knob0.name], knob0.low), knob0.high) if base[knob0.name] else knob0.low
    rng = {k.name: (k.low, k.high) for k in knobs}  # a start outside a knob's range: its nearest end
    base |= {k: type(base[k])(min(max(v, rng[k][0]), rng[k][1])) for k, v in first.items() if k in base}
    if sampler == "cmaes":
        import warnings

        with warnings.catch_warnings():  # x0 is deprecated in Optuna 4.9 (to go in 6.0) and still works
            warnings.simplefilter("ignore")
            chosen = optuna.samplers.CmaEsSampler(
                x0=dict(base), sigma0=CMAES_SIGMA, seed=seed, n_startup_trials=0, warn_independent_sampling=False
            )
    else:
        chosen = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(8, max(2, trials // 3)))
    study = optuna.create_study(direction="maximize", sampler=chosen, storage=storage)
    study.enqueue_trial(base)
    records: list[dict[str, Any]] = []
    width = engine.width if engine is not None else 1
    done = 0
    while done < trials:
        batch = [study.ask() for _ in range(min(width, trials - done))]
        cands = [_suggest(t, knobs) for t in batch]
        items = [(i, c) for i, c in enumerate(cands)]

        base_no = done

        def one(i: int, values: dict[str, Any], _seed=seed, _base=base_no) -> dict[str, Any]:
            return evaluate(
                robot, values, direction, steps, randomize, _seed + _base + i, None, bound, drive=drive, balance=balance
            )

        recs = engine.map(one, items) if engine is not None else [one(i, c) for i, c in items]
        for t, rec in zip(batch, recs):
            rec["trial"] = t.number
            rec["score"] = round(score(rec, direction), 3)
            study.tell(t, rec["score"])
            records.append(rec)
            done += 1
            if progress is not None:
                progress(done, rec)
    best = pick(robot, records, direction, steps, confirm, seed, confirm_top, engine, min_stood, drive, balance)
    key = _key(direction)
    first_rec = next((r for r in records if r["trial"] == 0), None)
    return {
        "direction": direction,
        "seed": seed,
        "trials": records,
        "steps": steps,
        "randomize": randomize,
        "best": best,
        "sampler": "optuna CMA-ES" if sampler == "cmaes" else "optuna TPE",
        "confirm": confirm,
        "min_stood": min_stood,
        "joint_speed_bound_deg_s": round(bound, 2),
        # did the search find better than its start (trial 0: the defaults, or --start)?
        "improved": best is not None and best["trial"] != 0,
        "start": None if first_rec is None else {k: first_rec.get(k) for k in ("trial", "ok", key, "why")},
        **_drive_summary(drive),
        "balance": balance,
        "tune_gyro": tune_gyro,
    }


def _drive_summary(drive) -> dict[str, Any]:
    from ..actuator import DEFAULT_DRIVE

    return (DEFAULT_DRIVE if drive is None else drive).summary()


def verdict(result: dict[str, Any], start_name: str = "the built-in defaults") -> str:
    """One sentence on what a tuning run found against its start (``start_name``: what trial 0
    was): nothing beat it, or which trial did and by how much, or that the start did not qualify
    and why; ``""`` when no candidate qualified (the run's error says so)."""
    best, start = result["best"], result.get("start") or {}
    if best is None:
        return ""
    key = _key(result["direction"])
    unit = "°/s" if result["direction"] == "turn" else "mm/s"
    n = len(result["trials"])
    if not result["improved"]:
        return f"nothing beat the start: trial 0 ({start_name}, {best.get(key)} {unit}) is the best of the {n} trials"
    if start.get("ok"):
        return (
            f"trial {best['trial']} beats the start ({start_name}): {best.get(key)} {unit} against "
            f"{start.get(key)} {unit}"
        )
    return (
        f"trial {best['trial']} is the best ({best.get(key)} {unit}); the start ({start_name}) did not qualify: "
        f"{start.get('why')}"
    )


def _job(robot: Robot, m):
    """A candidate's pages as the simulation plays them: standing in the walk's first pose, as page
    32 starts from Walk Ready (:func:`page_speed`), then holding :data:`HOLD_S`."""
    from ..sim import jobs

    return jobs.motion_job(robot, m, 1, hold_s=HOLD_S, start="stand", source="tune", from_="first")


def _confirm(
    robot, good, direction, steps, runs, seed, top, engine, min_stood=None, drive=None, balance=None
) -> dict[str, Any]:
    """The fastest of the ``top`` fastest ``good`` records that stands in the most of ``runs``
    randomised runs from ``seed`` (``min_stood``: in at least that share of them, when any does)
    and, of those, reaches its plan within :data:`CONFIRM_REACH` when any does (each record gets
    ``confirmed``)."""
    from ..sim import jobs

    key = _key(direction)
    ranked = sorted(good, key=lambda r: -r.get(key, 0.0))[:top]
    mapper = engine.mapper if engine is not None else None
    for r in ranked:
        p, compliance = _candidate(r["params"], direction, steps)
        m, _ = walk_motion(robot, p, compliance)
        bal = balance_for(r["params"], balance)
        rz = jobs.randomized(robot, _job(robot, m), runs, seed, 0.0, True, mapper, drive, balance=bal)
        r["confirmed"] = {"runs": rz["runs"], "stood_fraction": rz["stood_fraction"], "seed": seed}
    most = max(r["confirmed"]["stood_fraction"] for r in ranked)
    bar = most if min_stood is None else min(min_stood, most)
    sturdy = [r for r in ranked if r["confirmed"]["stood_fraction"] >= bar - 1e-12]
    close = [r for r in sturdy if r.get("reach") is not None and abs(r["reach"] - 1.0) <= CONFIRM_REACH]
    return (close or sturdy)[0]


def pick(
    robot: Robot,
    records: list[dict[str, Any]],
    direction: str,
    steps: int,
    confirm: int = 0,
    seed: int = 0,
    confirm_top: int = CONFIRM_TOP,
    engine=None,
    min_stood: float | None = None,
    drive=None,
    balance=None,
) -> dict[str, Any] | None:
    """The search's pick of ``records``: the fastest that qualifies (:func:`feasible`), or with
    ``confirm`` > 0 the one :func:`_confirm` keeps of them (its runs seeded from ``seed`` +
    :data:`CONFIRM_SEED`, on the servos of ``drive``, with the task's ``balance``); None when none
    qualifies (nothing is then confirmed)."""
    good = [r for r in records if feasible(r, direction)]
    key = _key(direction)
    best = max(good, key=lambda r: r.get(key, 0.0)) if good else None
    if confirm and good:
        best = _confirm(
            robot, good, direction, steps, confirm, seed + CONFIRM_SEED, confirm_top, engine, min_stood, drive, balance
        )
    return best


def _suggest(trial, knobs: tuple[Knob, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in knobs:
        if k.integer:
            out[k.name] = trial.suggest_int(k.name, int(k.low), int(k.high))
        else:
            out[k.name] = round(trial.suggest_float(k.name, k.low, k.high), 4)
    return out


def params_file(best: dict[str, Any], direction: str, balance: G.Balance | None = None) -> dict[str, Any]:
    """What ``walk tune -o params.json`` writes and ``walk --params`` reads: the best candidate's
    knobs under ``"params"``, with what it measured beside them, and (tuned with a balance,
    ``balance``) the balance it ran under ``"gyro"`` (a gyro file's object, its tuned gains
    included, with the lines to type into the task program: ``sim motion --gyro params.json``
    reads it back)."""
    key = "turn_deg_s" if direction == "turn" else "speed_mm_s"
    still = {"step_length_mm": 0.0} if direction in ("left", "right", "turn") else {}
    walk = {k: v for k, v in best["params"].items() if k not in G.GAIN_KNOBS}
    bal = balance_for(best["params"], balance)
    gyro = {} if bal is None else {"gyro": G.to_dict(bal)}
    return {
        "params": {**still, **walk},  # a sideways walk or a turn does not step forward
        "direction": direction,
        key: best.get(key),
        "stood_fraction": best.get("stood_fraction"),
        "reach": best.get("reach"),
        "trial": best.get("trial"),
        **({"confirmed": best["confirmed"]} if "confirmed" in best else {}),
        **gyro,
    }


def write_outputs(result: dict[str, Any], out, command: str | None = None) -> list[str]:
    """``-o params.json``: the best candidate (:func:`params_file`); ``-o DIR``: a report folder,
    all its files or none: ``params.json``, ``trials.jsonl`` (every candidate), ``report.md`` (the
    best candidates, the command) and ``trials.png`` (each trial's measured speed, the best so
    far, the feasible ones marked). Returns the paths written."""
    import json
    from pathlib import Path

    from ..fileio import StagedDir, write_atomic
    from ..records.plain import clean  # the numbers as the command prints them

    best, direction = result["best"], result["direction"]
    params = (json.dumps(clean(params_file(best, direction, result.get("balance"))), indent=1) + "\n").encode()
    out = Path(out)
    if out.suffix.lower() == ".json":
        write_atomic(out, params)
        return [str(out)]
    names = ["params.json", "trials.jsonl", "report.md", "trials.png"]
    with StagedDir(out) as d:
        write_atomic(d / names[0], params)
        write_atomic(d / names[1], "".join(json.dumps(clean(r)) + "\n" for r in result["trials"]).encode())
        write_atomic(d / names[2], _markdown(result, command).encode())
        _plot(result, d / names[3])
    return [str(out / n) for n in names]


def _key(direction: str) -> str:
    return "turn_deg_s" if direction == "turn" else "speed_mm_s"


def _markdown(result: dict[str, Any], command: str | None) -> str:
    direction = result["direction"]
    key, unit = _key(direction), ("°/s" if direction == "turn" else "mm/s")
    good = sorted((r for r in result["trials"] if feasible(r, direction)), key=lambda r: -r.get(key, 0.0))
    lines = [
        f"# walk tune: {direction}",
        "",
        f"{len(result['trials'])} trials (seed {result['seed']}, {result['steps']} steps each, "
        f"{result['randomize']} randomised runs a candidate), {len(good)} stood in every run.",
        "",
    ]
    if command:
        lines += ["    " + command, ""]
    if result["best"] is not None and result.get("start") is not None:
        lines += [verdict(result, "trial 0") + ".", ""]
    bal = result.get("balance")
    if bal is not None:
        lines += [
            f"Every run played with the balance {bal.name!r} (--gyro)"
            + (", its gains searched too (--tune-gyro: the gyro_ columns)." if result.get("tune_gyro") else ".")
            + " The robot runs it only if its task program holds it (params.json's gyro.task_program).",
            "",
        ]
    if result.get("confirm") and result["best"] is not None:
        c = result["best"].get("confirmed", {})
        lines += [
            f"The {sum('confirmed' in r for r in good)} fastest were each replayed under {result['confirm']} more "
            f"randomised runs (column confirmed); the best, trial {result['best']['trial']}, stood in "
            f"{c.get('stood_fraction')} of them"
            + (
                f" (the fastest standing in at least {result['min_stood']} of them, --min-stood)."
                if result.get("min_stood") is not None
                else " (the fastest of the sturdiest)."
            ),
            "",
        ]
    knobs = [k.name for k in _space(direction, bool(result.get("tune_gyro")))]
    lines += [
        f"| trial | {unit} | reach | stood | confirmed | " + " | ".join(knobs) + " |",
        "|---" * (5 + len(knobs)) + "|",
    ]
    for r in good[:10]:
        vals = " | ".join(f"{r['params'].get(k, '')}" for k in knobs)
        conf = r.get("confirmed", {}).get("stood_fraction", "")
        lines.append(f"| {r['trial']} | {r.get(key)} | {r.get('reach')} | {r['stood_fraction']} | {conf} | {vals} |")
    lines += ["", "![Speed per trial](trials.png)", ""]
    return "\n".join(lines)


def _plot(result: dict[str, Any], path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..fileio import write_atomic

    direction = result["direction"]
    key = _key(direction)
    recs = result["trials"]
    n = [r["trial"] for r in recs]
    v = [r.get(key) if r.get(key) is not None else np.nan for r in recs]
    ok = [feasible(r, direction) for r in recs]
    best, run = [], -np.inf
    for r, f in zip(recs, ok):
        if f:
            run = max(run, r.get(key, -np.inf))
        best.append(run if np.isfinite(run) else np.nan)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.scatter(
        [a for a, f in zip(n, ok) if not f],
        [b for b, f in zip(v, ok) if not f],
        c="0.6",
        s=14,
        label="fell, overloaded or off course",
    )
    ax.scatter(
        [a for a, f in zip(n, ok) if f],
        [b for b, f in zip(v, ok) if f],
        c="tab:green",
        s=18,
        label="stood in every run",
    )
    ax.plot(n, best, c="tab:green", lw=1.2, label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("°/s" if direction == "turn" else "measured speed, mm/s")
    ax.set_title(f"walk tune — {direction}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def _rms_torque(res) -> np.ndarray:
    """Each servo's RMS torque over a run (N·m, ``(n,)`` in ``res.motor_ids`` order): the
    continuous rating is thermal, so the RMS over the walk, not its peaks."""
    return np.sqrt(np.mean(np.square(res.torque_nm), axis=0))


def page_speed(robot: Robot, m, page: int = 32, loops: int = 10, drive=None, balance=None) -> dict[str, Any]:
    """ROBOTIS' walk on ``page`` of motion ``m`` (the official forward walk: 32) played ``loops``
    times then its exit, from the file's ready pose, on the servos of ``drive`` (the task's
    ``balance`` running, or none), measured as :func:`evaluate` measures a candidate:
    ``speed_mm_s`` (travel x over the pages' time), ``travel_mm``, ``fell``, ``supply_v``, and
    ``rms_torque_nm`` with its ``rms_torque_id`` (the hottest servo's RMS torque: what
    :func:`torque_bound` admits)."""
    from ..sim import jobs

    job = jobs.motion_job(robot, m, page, loops=loops, hold_s=HOLD_S, start="stand", source=str(m.source))
    res = jobs.run(robot, job, drive=drive, balance=balance)
    rep = res.report
    played = max(rep["sim_seconds"] - HOLD_S, 1e-6)
    rms = _rms_torque(res)
    hot = int(np.argmax(rms))
    return {
        "page": page,
        "loops": loops,
        "speed_mm_s": round(float(rep["travel_mm"][0]) / played, 2),
        "travel_mm": rep["travel_mm"],
        "fell": rep["fell"],
        "duration_s": round(played, 3),
        "supply_v": rep["supply_v"],
        "rms_torque_nm": round(float(rms[hot]), 4),
        "rms_torque_id": int(res.motor_ids[hot]),
    }


__all__ = [
    "DIRECTIONS",
    "GYRO_SPACE",
    "SPACE",
    "STEP_KNOB",
    "Knob",
    "TuneError",
    "balance_for",
    "check_min_stood",
    "evaluate",
    "feasible",
    "follow_plan",
    "joint_bound",
    "page_speed",
    "params_file",
    "pick",
    "rejections",
    "require_extras",
    "score",
    "torque_bound",
    "tune",
    "verdict",
    "walk_motion",
    "write_outputs",
]
