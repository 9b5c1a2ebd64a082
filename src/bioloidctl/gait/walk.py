"""A walk from a footstep plan: the timeline, the ZMP reference, the centre of mass by preview
control, the swing feet, the pelvis, and the whole body by the closed-form leg IK, every sample
checked against the joint limits, the AX-12A's speed and the support polygon.

Frames: the ground frame of the start (x forward, y left, z up, origin between the feet). The
pelvis and soles use the report's axes (x left, y up, z forward), so their upright orientation in
the ground frame is :data:`R_ALIGN`. The pelvis orientation is yaw ψ about z, then pitch θ about
its own y (left; + leans forward), then roll φ about its own x (forward): ``Rz(ψ) Ry(θ) Rx(φ)``.

Timeline (``T`` the period of one step, ``d`` the double-support ratio): a hold of ``hold_s``
with the ZMP between the feet, a start shift of ``shift × T`` moving it onto the first
stance foot (cosine profile), then for every footfall a single support of ``(1 − d) T`` (the
swing foot's travel on :func:`~.swing.ramped` — a cycloid with ``swing_ramp = ½`` — and its
lift a cosine arch of ``foot_lift``) and a double support of ``d T`` (the ZMP moving
linearly to the foot that landed). The ZMP's target on a stance foot is its sole's centre moved
``zmp_inset`` toward the body's middle: a smaller sideways sway, which in simulation is what
keeps the walk from rocking over (docs/walk.md); after the closing footfall the ZMP returns between the feet
over ``shift × T`` and the walk holds ``settle`` seconds. The CoM follows from the ZMP by cart-table
preview control at the height of the walk's nominal pose; the pelvis is then moved (three
fixed-point passes) so that the whole-body CoM of the mass model follows that CoM.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..ax12 import position_from_deg
from ..errors import BioloidError, JointLimitError, UsageError
from ..kinematics.balance import margins_batch, zmp_cart_table
from ..kinematics.compiled import physical
from ..kinematics.ik import leg_ik
from ..kinematics.legs import LEG_IDS
from ..kinematics.solve import leg_solve
from ..model import pose as posemod
from ..model.robot import Robot
from . import footsteps as fsmod
from .preview import PreviewController
from .swing import lift, ramped, smoothstep

#: the upright pelvis/sole axes (x left, y up, z forward) in the ground frame (x fwd, y left, z up)
R_ALIGN = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
HOLD_S = 0.5
#: the AX-12A's no-load speed at 12 V: 59 rpm
NO_LOAD_DEG_S = 59.0 * 6.0
#: the fastest joint move a walk may command: ROBOTIS' own forward walk (page 32 of the official
#: Premium type A file, played as the CM-510 plays it) commands its knees at 413°/s, 117 % of the
#: no-load speed, and lets the servos lag; a walk refused beyond that would reject ROBOTIS' own
MAX_SPEED_DEG_S = 413.0
#: the preview controller's weight on the jerk's increment, against 1 on the ZMP error (Kajita et
#: al. used 1e-6): the tuned walks' double supports move the ZMP from foot to foot in 30–60 ms,
#: and at 1e-6 the CoM's acceleration could not follow them (the default walk's ZMP 25 mm off its
#: reference after its start); at 1e-9 every tuned walk tracks its reference within 10 mm
#: (docs/walk.md)
JERK_WEIGHT = 1e-9
#: the knobs a footfall of a plan may set for itself (``generate``'s ``per_step``, ``gait.blend``'s
#: plans mixing directions), and of those the ones that change smoothly over the samples
PROFILE_KNOBS = ("pelvis_height_mm", "hip_pitch_deg", "ankle_pitch_deg", "arm_swing", "pelvis_yaw")
_FOOTFALL = ("double_support", "foot_lift_mm", "swing_ramp", "zmp_inset_mm", "shift")
STEP_KNOBS = ("period_s", *_FOOTFALL, *PROFILE_KNOBS)
#: a jump between samples beyond this is a switch of IK branch
BRANCH_JUMP_DEG = 25.0
ARM_IDS = {"r": (1, 3, 5), "l": (2, 4, 6)}
HIP_PITCH = {"r": 11, "l": 12}


class WalkError(BioloidError):
    """A walk that cannot be generated (reach, limits, speed, balance); names the step and why."""


class WalkLimitError(WalkError, JointLimitError):
    """A walk whose samples pass a joint's limit: refused as every limit refusal is (exit 2)."""


@dataclass(frozen=True)
class WalkParams:
    """The knobs of a walk (mm, degrees, seconds). ``separation_mm`` ``None``: the init pose's.
    The defaults of the step and its timing, the lift, the pelvis, the lean, the ZMP inset, the
    arm swing, the ankle trim and the pelvis's turn are a tuning run's best (``walk tune``; :data:`TUNED_BY`)."""

    steps: int = 8
    step_length_mm: float = 59.0
    lateral_mm: float = 0.0
    turn_deg: float = 0.0
    period_s: float = 0.31
    double_support: float = 0.108
    foot_lift_mm: float = 18.5567
    pelvis_height_mm: float = 194.3096
    hip_pitch_deg: float = 3.001
    torso_roll_deg: float = 0.0
    ankle_pitch_deg: float = 1.194
    ankle_roll_deg: float = 0.0
    arm_swing: float = 0.3317
    zmp_inset_mm: float = 4.1795
    separation_mm: float | None = None
    lead: str = "auto"
    rate_hz: float = 100.0
    preview_s: float = 1.0
    settle_s: float = 1.0
    #: the swing foot's travel: share of the swing spent speeding up (and slowing down), ½ a cycloid
    swing_ramp: float = 0.4297
    #: the hold before the start shift (s), the ZMP between the feet
    hold_s: float = 0.04
    #: the start and stop shifts of the ZMP onto the first stance foot and back (× the period)
    shift: float = 0.3336
    #: the pelvis turns with the stride: its yaw follows this share of the angle of the line
    #: between the feet (the swing hip goes forward with its foot), 0: the pelvis faces the feet
    pelvis_yaw: float = 0.6


#: the command whose best candidate the defaults are (docs/walk.md: what it measured); the legs'
#: compliance level it chose, 4, is the pages' default (``gait.report.LEG_COMPLIANCE``)
TUNED_BY = (
    "bioloidctl walk tune --sampler cmaes --start examples/walk/starts/forward-s16-yaw.json --trials 80 --steps 20 "
    "--randomize 4 --seed 17 --confirm 100 --min-stood 0.9"
)

#: a parameters file's keys: every :class:`WalkParams` field, and the legs' compliance level of the
#: pages written (``walk --compliance``)
PARAM_KEYS = (*(f.name for f in dataclasses.fields(WalkParams)), "compliance")
#: the tuned directions' parameters files, package data (``gait.blend`` blends them)
TUNED_DIRECTIONS = ("forward", "backward", "left", "right", "turn")
TUNED_DIR = __import__("pathlib").Path(__file__).with_name("data")


def load_params(path) -> dict[str, Any]:
    """A walk parameters file (what ``walk tune`` writes; ``walk --params`` reads): a JSON object of
    :data:`PARAM_KEYS` (optionally under ``"params"``), or a folder holding one as ``params.json``
    (a ``walk tune -o DIR`` report folder), or the name of a tuned direction that is not a file
    here (:data:`TUNED_DIRECTIONS`: the package's own file). Each value is checked for its type here
    (finite numbers, an integer step count and compliance, ``lead`` r/l/auto) and for its range
    when the walk is made; an unknown key, a NaN or a string where a number goes is one line
    naming the file and the key (exit 2)."""
    import math
    import os
    from pathlib import Path

    from ..fileio import read_json

    where = str(path)
    if str(path) in TUNED_DIRECTIONS and not Path(path).exists():
        path = TUNED_DIR / f"{path}.json"
    if Path(path).is_dir():
        if not (Path(path) / "params.json").is_file():
            raise UsageError("is a folder without a params.json (walk tune -o DIR writes one)", where=where)
        path = Path(path) / "params.json"
        where = str(path)
    if not os.path.lexists(path):
        raise UsageError("no such parameters file", where=where)
    data = read_json(path, what="a parameters file", error=UsageError)
    if isinstance(data, dict) and isinstance(data.get("params"), dict):
        data = data["params"]
    if not isinstance(data, dict):
        raise UsageError('expected an object {"period_s": 0.3, …}', where=where)
    out: dict[str, Any] = {}
    for key, v in data.items():
        if key not in PARAM_KEYS:
            raise UsageError(f"unknown parameter {key!r}; known: {', '.join(PARAM_KEYS)}", where=where)
        if key == "lead":
            if v not in ("r", "l", "auto"):
                raise UsageError(f"lead {v!r} must be r, l or auto", where=where)
        elif key == "separation_mm" and v is None:
            pass
        elif key in ("steps", "compliance"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise UsageError(f"{key} {v!r} must be an integer", where=where)
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UsageError(f"{key} {v!r} must be a finite number", where=where)
        out[key] = v
    return out


@dataclass
class Walk:
    """The generated walk, per sample ``(K,)``: ``t_s``; ``q_deg (K, n)`` in the model's motor
    order; ``T_ground_pelvis (K, 4, 4)``; ``pelvis_pry_deg (K, 3)`` (pitch, roll, yaw);
    ``feet {side: (K, 4, 4)}`` (soles, from the angles' FK); ``com (K, 3)``; ``zmp (K, 3)``
    (cart-table ZMP of the whole-body CoM); ``zmp_ref (K, 2)``; ``com_ref (K, 2)``; ``support``
    (``"r"``, ``"l"``, ``"both"``); ``step`` (the footfall in progress, 0 before the first);
    ``margin_mm`` (the ZMP's margin to the support polygon). ``summary``: the numbers."""

    params: WalkParams
    plan: fsmod.Plan
    robot: Robot
    t_s: np.ndarray
    q_deg: np.ndarray
    T_ground_pelvis: np.ndarray
    pelvis_pry_deg: np.ndarray
    feet: dict[str, np.ndarray]
    com: np.ndarray
    zmp: np.ndarray
    zmp_ref: np.ndarray
    com_ref: np.ndarray
    support: np.ndarray
    step: np.ndarray
    margin_mm: np.ndarray
    polygons: list[np.ndarray]
    controller: PreviewController
    summary: dict[str, Any] = field(default_factory=dict)
    #: ``"walk"`` or ``"kick"`` (:mod:`bioloidctl.gait.kick`): the pages' name and the report's rows
    kind: str = "walk"
    #: the cart-table model's own ZMP ``(K, 2)`` (the preview controller's), beside the whole body's
    zmp_model: np.ndarray | None = None

    def records(self, digits: int = 4):
        """One JSON-ready record per sample (the ``walk --format jsonl`` contract keys)."""
        ids = self.robot.motor_ids
        pos = position_from_deg(self.q_deg)
        r = lambda a: np.round(a, digits).tolist()  # noqa: E731
        q = np.round(self.q_deg, digits)
        for k in range(len(self.t_s)):
            yield {
                "t_s": round(float(self.t_s[k]), 6),
                "angles_deg": {str(i): float(v) for i, v in zip(ids, q[k])},
                "positions": {str(i): int(v) for i, v in zip(ids, pos[k])},
                "pelvis_mm": r(self.T_ground_pelvis[k, :3, 3]),
                "pelvis_pry_deg": r(self.pelvis_pry_deg[k]),
                "r_foot_mm": r(self.feet["r"][k, :3, 3]),
                "l_foot_mm": r(self.feet["l"][k, :3, 3]),
                "com_mm": r(self.com[k]),
                "zmp_mm": r(self.zmp[k]),
                "zmp_ref_mm": r(np.append(self.zmp_ref[k], 0.0)),
                "support": str(self.support[k]),
                "step": int(self.step[k]),
            }


# -- helpers -------------------------------------------------------------------------------------
def _rz(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(np.shape(yaw) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _poses(x, y, z, R) -> np.ndarray:
    T = np.zeros(np.shape(x) + (4, 4))
    T[..., :3, :3] = R
    T[..., 0, 3], T[..., 1, 3], T[..., 2, 3], T[..., 3, 3] = x, y, z, 1.0
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _where(t: float, step: int, labels: tuple[str, ...] | None = None) -> str:
    if labels is not None:  # a timeline of named phases (a kick's)
        return f"{labels[step]} (t = {t:.2f} s)"
    return f"step {step} (t = {t:.2f} s)" if step else f"the start (t = {t:.2f} s)"


# -- the timeline --------------------------------------------------------------------------------
@dataclass
class _Timeline:
    t: np.ndarray
    feet: dict[str, np.ndarray]  # (K, 4): x, y, z, yaw
    zmp_ref: np.ndarray  # (K, 2)
    support: np.ndarray
    step: np.ndarray
    #: the name of each ``step`` value (a kick's phases), ``None``: footfalls numbered from 1
    labels: tuple[str, ...] | None = None
    #: what the errors name: the knobs that set the feet, the fix for a joint too fast, for a ZMP off the feet
    knobs: str = ""
    slower: str = "lengthen --period"
    smaller: str = "lengthen --period or shorten the step"

    #: knobs that change over the walk (a plan mixing directions): ``{knob: (K,)}``, see :func:`timeline`
    profiles: dict[str, np.ndarray] = field(default_factory=dict)

    def where(self, k: int) -> str:
        return _where(float(self.t[k]), int(self.step[k]), self.labels)

    def value(self, knob: str, p: WalkParams) -> np.ndarray:
        """``(K,)``: the knob at every sample, its profile or ``p``'s value throughout."""
        if knob in self.profiles:
            return self.profiles[knob]
        return np.full(len(self.t), float(getattr(p, knob)))


def timeline(plan: fsmod.Plan, p: WalkParams, per_step: dict[str, Any] | None = None) -> _Timeline:
    """Feet, ZMP reference, support and step per sample at ``p.rate_hz`` (each footfall in its
    own step time when the plan gives them, else ``p.period_s``). ``per_step``: knobs a footfall
    (:data:`STEP_KNOBS`, each ``(footfalls,)``) instead of ``p``'s: the double support, lift, swing
    ramp and ZMP inset of each footfall, the start's shift the first's and the stop's the last's,
    and the :data:`PROFILE_KNOBS` as profiles over the samples (``_Timeline.profiles``): each
    footfall's value at the middle of its single support, a smoothstep between them."""
    per_step = per_step or {}
    n_ff = len(plan.steps)
    ff = {k: np.asarray(per_step[k], float) if k in per_step else np.full(n_ff, getattr(p, k)) for k in _FOOTFALL}
    Ts = list(plan.periods) if plan.periods is not None else [p.period_s] * n_ff
    T0 = Ts[0] * ff["shift"][0]  # the start shift
    T1 = Ts[-1] * ff["shift"][-1]  # the stop shift
    total = p.hold_s + T0 + sum(Ts[:-1]) + Ts[-1] * (1.0 - ff["double_support"][-1]) + T1 + p.settle_s
    K = round(total * p.rate_hz) + 1
    t = np.arange(K) / p.rate_hz
    cur = {s: np.array([f.x, f.y, 0.0, f.yaw]) for s, f in plan.start.items()}
    middles = np.empty(n_ff)  # the middle of each footfall's single support (the profiles' keys)

    def zp(side: str, pose: np.ndarray, inset: float) -> np.ndarray:  # the ZMP target of a stance foot
        toward = 1.0 if side == "r" else -1.0  # toward the body's middle, in the foot's heading
        return pose[:2] + inset * toward * np.array([-math.sin(pose[3]), math.cos(pose[3])])

    feet = {s: np.tile(cur[s], (K, 1)) for s in ("r", "l")}
    zmp = np.zeros((K, 2))
    support = np.full(K, "both", dtype="<U4")
    step = np.zeros(K, dtype=np.int64)
    mid0 = (cur["r"][:2] + cur["l"][:2]) / 2.0
    first_stance = "r" if plan.steps[0].side == "l" else "l"
    zmp[:] = mid0
    t0 = p.hold_s
    sel = (t >= t0) & (t < t0 + T0)
    inset = ff["zmp_inset_mm"]
    zmp[sel] = mid0 + smoothstep((t[sel] - t0) / T0)[:, None] * (zp(first_stance, cur[first_stance], inset[0]) - mid0)
    t0 += T0
    for i, fs in enumerate(plan.steps):
        stance = "r" if fs.side == "l" else "l"
        last = i == n_ff - 1
        T = Ts[i]
        d = ff["double_support"][i]
        tss, tds = T * (1.0 - d), T * d
        middles[i] = t0 + tss / 2.0
        a, b = cur[fs.side].copy(), np.array([fs.x, fs.y, 0.0, fs.yaw])
        sel = (t >= t0) & (t < t0 + tss)
        s = (t[sel] - t0) / tss
        f = ramped(s, ff["swing_ramp"][i])[:, None]
        feet[fs.side][sel, 0:2] = a[:2] + f * (b[:2] - a[:2])
        feet[fs.side][sel, 3] = a[3] + f[:, 0] * (b[3] - a[3])
        feet[fs.side][sel, 2] = lift(s, ff["foot_lift_mm"][i])
        feet[fs.side][t >= t0 + tss] = b
        zs = zp(stance, cur[stance], inset[i])
        zmp[(t >= t0) & (t < t0 + tss)] = zs
        support[sel] = stance
        step[t >= t0] = i + 1
        cur[fs.side] = b
        t1 = t0 + tss
        if not last:
            sel = (t >= t1) & (t < t1 + tds)
            zb = zp(fs.side, b, inset[i + 1])  # the next footfall's stance
            zmp[sel] = zs + ((t[sel] - t1) / tds)[:, None] * (zb - zs)
            zmp[t >= t1 + tds] = zb
            t0 = t1 + tds
        else:
            mid = (cur["r"][:2] + cur["l"][:2]) / 2.0
            sel = (t >= t1) & (t < t1 + T1)
            zmp[sel] = zs + smoothstep((t[sel] - t1) / T1)[:, None] * (mid - zs)
            zmp[t >= t1 + T1] = mid
    knobs = f"step {p.step_length_mm:g} mm, lift {p.foot_lift_mm:g} mm"
    profiles = {k: _profile(t, middles, np.asarray(per_step[k], float)) for k in PROFILE_KNOBS if k in per_step}
    return _Timeline(t, feet, zmp, support, step, knobs=knobs, profiles=profiles)


def _profile(t: np.ndarray, keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``(K,)``: ``values[i]`` at time ``keys[i]`` (increasing), a smoothstep from each to the next,
    held before the first and after the last."""
    j = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 1)
    nxt = np.minimum(j + 1, len(keys) - 1)
    span = keys[nxt] - keys[j]
    f = np.where(span > 0, (t - keys[j]) / np.where(span > 0, span, 1.0), 0.0)
    f = smoothstep(np.clip(f, 0.0, 1.0))
    return values[j] + f * (values[nxt] - values[j])


# -- the whole body ------------------------------------------------------------------------------
class _Body:
    """The robot's legs and mass for the walk: leg IK in the pelvis, the CoM in the pelvis."""

    def __init__(self, robot: Robot, p: WalkParams) -> None:
        ids = robot.motor_ids
        need = set(LEG_IDS["r"] + LEG_IDS["l"]) | {1, 2}
        if not need <= set(ids):
            raise WalkError("walk needs the Premium type A's leg ids 7–18 and shoulders 1, 2")
        self.robot, self.ids = robot, ids
        phys = physical(robot)
        self.tree, self.mass = phys.tree, phys.mass
        self.lim = robot.limits_deg()
        self.init = posemod.named_pose(robot, "init")
        self.col = {i: ids.index(i) for i in ids}
        self.leg_cols = {s: [self.col[i] for i in LEG_IDS[s]] for s in ("r", "l")}
        self.trim = np.zeros(len(ids))  # the ankle roll trim; the pitch trim is a walk's profile (angles)
        self.trim[self.col[17]], self.trim[self.col[18]] = p.ankle_roll_deg, -p.ankle_roll_deg
        self.T_world_pelvis = self.tree.world_poses(["pelvis"], np.zeros(len(ids)))["pelvis"]
        self.arm_sign = self._arm_signs()

    def _arm_signs(self) -> dict[str, float]:
        """Per side: the sign that turns the other leg's forward swing into this arm's."""
        q0 = np.radians(self.init)
        out = {}
        fwd = {}
        for side, hip, frame in (("r", 11, "r_foot"), ("l", 12, "l_foot")):
            dq = np.zeros_like(q0)
            dq[self.col[hip]] = 1e-3
            a = self.tree.relative([frame], np.stack([q0, q0 + dq]), "pelvis")[frame][1][:, :3, 3]
            fwd[side] = math.copysign(1.0, a[1, 2] - a[0, 2])  # pelvis z is forward
        for side, sh, frame in (("r", 1, "r_hand"), ("l", 2, "l_hand")):
            dq = np.zeros_like(q0)
            dq[self.col[sh]] = 1e-3
            a = self.tree.relative([frame], np.stack([q0, q0 + dq]), "pelvis")[frame][1][:, :3, 3]
            other = "l" if side == "r" else "r"
            out[side] = math.copysign(1.0, a[1, 2] - a[0, 2]) * fwd[other]
        return out

    def angles(
        self,
        T_g_pel: np.ndarray,
        feet_T: dict[str, np.ndarray],
        tl: _Timeline,
        p: WalkParams,
        arm_swing: np.ndarray | None = None,
        ankle_pitch: np.ndarray | None = None,
    ) -> np.ndarray:
        """The joint angles ``(K, n)`` that put the soles at ``feet_T`` with the pelvis at
        ``T_g_pel``, the arms swinging ``arm_swing (K,)`` and the ankle pitch trim ``ankle_pitch
        (K,)`` (default: ``p``'s throughout)."""
        K = len(T_g_pel)
        arm = np.full(K, p.arm_swing) if arm_swing is None else arm_swing
        ankle = np.full(K, p.ankle_pitch_deg) if ankle_pitch is None else ankle_pitch
        q = np.tile(self.init, (K, 1))
        T_pel_g = _inv(T_g_pel)
        for s in ("r", "l"):
            Tf = T_pel_g @ feet_T[s]
            cols = self.leg_cols[s]
            sol, found, _ = leg_solve(Tf, s, "foot", self.lim[cols], self.init[cols])
            if not found.all():
                k = int(np.argmin(found))
                reach = float(leg_ik(Tf[k], s, "foot").reach_excess_mm)
                why = (
                    f"the {'right' if s == 'r' else 'left'} foot is {reach:.1f} mm beyond the leg's reach"
                    if reach > 0
                    else f"no solution of the {'right' if s == 'r' else 'left'} leg within the joint limits"
                )
                z = float(T_g_pel[k, 2, 3])
                raise WalkError(f"{tl.where(k)}: {why} (pelvis height {z:g} mm, {tl.knobs})")
            q[:, cols] = sol
        if arm.any():
            for side, other in (("r", "l"), ("l", "r")):
                c = self.col[HIP_PITCH[other]]
                q[:, self.col[1 if side == "r" else 2]] += arm * self.arm_sign[side] * (q[:, c] - self.init[c])
        q = q + self.trim
        q[:, self.col[15]] += ankle
        q[:, self.col[16]] -= ankle
        return q

    def com_ground(self, q: np.ndarray, T_g_pel: np.ndarray) -> np.ndarray:
        c_pel = self.mass.com(q, "pelvis")
        return np.einsum("kij,kj->ki", T_g_pel[:, :3, :3], c_pel) + T_g_pel[:, :3, 3]


def _pelvis_rotation(yaw: np.ndarray, pitch_deg: np.ndarray, p: WalkParams) -> np.ndarray:
    """``(K, 3, 3)``: the pelvis turned ``yaw`` (rad), leaning ``pitch_deg`` forward and
    ``p.torso_roll_deg``, in the ground frame."""
    c, s = np.cos(np.radians(pitch_deg)), np.sin(np.radians(pitch_deg))
    Ry = np.zeros(np.shape(pitch_deg) + (3, 3))
    Ry[..., 0, 0], Ry[..., 0, 2], Ry[..., 1, 1], Ry[..., 2, 0], Ry[..., 2, 2] = c, s, 1.0, -s, c
    return _rz(yaw) @ (Ry @ (_rx(math.radians(p.torso_roll_deg)) @ R_ALIGN))


def generate(robot: Robot, p: WalkParams, moves=None, per_step: dict[str, Any] | None = None) -> Walk:
    """Generate and check the walk of ``p`` for ``robot`` (see the module's description);
    ``moves`` (a list of :class:`~bioloidctl.gait.footsteps.Move`, a plan file's) replaces the
    walk's ``steps`` × (step length, lateral, turn) by its own steps and step times.
    ``per_step`` (with ``moves``): ``{knob: (len(moves),)}`` for knobs of :data:`STEP_KNOBS` that
    change from step to step (a plan mixing directions, ``gait.blend``): each step's own in place
    of ``p``'s (``period_s``: where the move gives none), each checked as ``p``'s are; the closing
    footfall takes the last step's."""
    _check_params(p)
    body = _Body(robot, p)
    sep = p.separation_mm
    if sep is None:
        W = body.tree.relative(["r_foot", "l_foot"], np.radians(body.init)[None], "pelvis")
        sep = float(abs(W["l_foot"][1][0, 0, 3] - W["r_foot"][1][0, 0, 3]))
    ff = None
    if per_step and moves is None:
        raise UsageError("knobs a step need a plan of steps", where="per_step")
    if moves is not None:
        ff = _per_footfall(p, per_step or {}, len(moves))
        arr = [(m.dx_mm, m.dy_mm, m.dtheta_deg) for m in moves]
        own = ff.pop("period_s", None)
        base = [p.period_s] * len(moves) if own is None else list(own[:-1])
        per = [base[i] if m.period_s is None else m.period_s for i, m in enumerate(moves)]
        varied = own is not None or any(m.period_s is not None for m in moves)
        plan = fsmod.plan_moves(arr, sep, p.lead, per if varied else None)
        p = dataclasses.replace(p, steps=len(moves))
    else:
        plan = fsmod.plan(p.steps, p.step_length_mm, p.lateral_mm, p.turn_deg, sep, p.lead)
    tl = timeline(plan, p, ff)
    w = whole_body(body, p, plan, tl)
    w.summary = _summary(w, w.zmp_model)
    return w


def _per_footfall(p: WalkParams, per_step: dict[str, Any], n: int) -> dict[str, np.ndarray]:
    """``per_step``'s knobs checked (known, ``n`` finite values each in the knob's range) and
    extended to the closing footfall (the last step's value): ``{knob: (n + 1,)}``."""
    out = {}
    ranges = {name: (lo, hi, opt) for opt, name, lo, hi in _RANGES}
    for k, v in per_step.items():
        if k not in STEP_KNOBS:
            raise UsageError(f"{k!r} is not a knob a step sets; those are {', '.join(STEP_KNOBS)}", where="per_step")
        a = np.asarray(v, dtype=np.float64).reshape(-1)
        if len(a) != n:
            raise UsageError(f"{k}: {len(a)} values for {n} steps", where="per_step")
        lo, hi, opt = ranges[k]
        check_ranges([(opt, float(x), lo, hi) for x in a])
        out[k] = np.append(a, a[-1])
    return out


def whole_body(body: _Body, p: WalkParams, plan: fsmod.Plan, tl: _Timeline, kind: str = "walk") -> Walk:
    """The whole body along a timeline: the CoM by preview control of its ZMP reference, the pelvis
    moved until the mass model's CoM follows it, the legs by IK, every sample checked (joint
    limits, IK branch, the AX-12A's speed, the ZMP inside the support polygon) → the
    :class:`Walk` without its summary."""
    K = len(tl.t)
    feet_T = {s: _poses(f[:, 0], f[:, 1], f[:, 2], _rz(f[:, 3]) @ R_ALIGN) for s, f in tl.feet.items()}
    yr, yl = tl.feet["r"][:, 3], tl.feet["l"][:, 3]
    yaw = np.arctan2(np.sin(yr) + np.sin(yl), np.cos(yr) + np.cos(yl))  # the mean heading of the feet
    gain = tl.value("pelvis_yaw", p)
    if gain.any():  # the hips turn with the stride: the line between them follows the feet's
        d = tl.feet["r"][:, :2] - tl.feet["l"][:, :2]
        fwd = np.cos(yaw) * d[:, 0] + np.sin(yaw) * d[:, 1]  # right foot ahead of the left, mm
        side = np.sin(yaw) * d[:, 0] - np.cos(yaw) * d[:, 1]  # right foot right of the left, mm
        yaw = yaw + gain * np.arctan2(fwd, side)
    pitch = tl.value("hip_pitch_deg", p)
    R_pel = _pelvis_rotation(yaw, pitch, p)
    z = tl.value("pelvis_height_mm", p)
    arm, ankle = tl.value("arm_swing", p), tl.value("ankle_pitch_deg", p)
    # the nominal pose: pelvis over the start feet → the CoM height and its offset from the pelvis
    T0 = _poses(np.zeros(1), np.zeros(1), z[:1], R_pel[:1])
    q0 = body.angles(T0, {s: feet_T[s][:1] for s in feet_T}, tl, p, arm[:1], ankle[:1])
    c0 = body.com_ground(q0, T0)[0]
    ctl = PreviewController(1.0 / p.rate_hz, float(c0[2]), p.preview_s, r=JERK_WEIGHT)
    states, zmp_model = ctl.run(tl.zmp_ref)  # warm-started, from rest where the ZMP error is least
    com_ref = states[:, 0, :]
    off = np.einsum("kji,j->ki", _rz(yaw)[:, :2, :2], c0[:2])  # the offset, turned with the heading
    pel_xy = com_ref - off
    for _ in range(3):
        T_g_pel = _poses(pel_xy[:, 0], pel_xy[:, 1], z, R_pel)
        q = body.angles(T_g_pel, feet_T, tl, p, arm, ankle)
        com = body.com_ground(q, T_g_pel)
        pel_xy = pel_xy + (com_ref - com[:, :2])
    T_g_pel = _poses(pel_xy[:, 0], pel_xy[:, 1], z, R_pel)
    q = body.angles(T_g_pel, feet_T, tl, p, arm, ankle)
    com = body.com_ground(q, T_g_pel)
    _check_angles(body, q, tl, p)
    # the soles as the angles put them (FK), the ZMP of the whole body, the support polygons
    rel = body.tree.relative(["r_foot", "l_foot"], np.radians(q), "pelvis")
    feet = {s: T_g_pel @ rel[f"{s}_foot"][1] for s in ("r", "l")}
    zmp = zmp_cart_table(tl.t, com)
    corners = _corners(body, feet)
    mask = np.zeros((K, 8), bool)
    mask[:, :4] = (tl.support != "l")[:, None]
    mask[:, 4:] = (tl.support != "r")[:, None]
    margin = np.empty(K)
    for sup, cols in (("r", slice(0, 4)), ("l", slice(4, 8)), ("both", slice(0, 8))):
        sel = tl.support == sup  # one foot's 4 corners, or both feet's 8
        if sel.any():
            pts = corners[sel][:, cols, :2]
            margin[sel] = margins_batch(pts, np.ones(pts.shape[:2], bool), zmp[sel, :2])
    bad = np.nonzero(margin < 0)[0]
    if len(bad):
        k = int(bad[0])
        raise WalkError(f"{tl.where(k)}: the ZMP leaves the support polygon by {-margin[k]:.1f} mm ({tl.smaller})")
    polys = [corners[k][mask[k]] for k in range(K)]
    pry = np.stack([pitch, np.full(K, p.torso_roll_deg), np.degrees(yaw)], axis=1)
    return Walk(
        p,
        plan,
        body.robot,
        tl.t,
        q,
        T_g_pel,
        pry,
        feet,
        com,
        zmp,
        tl.zmp_ref,
        com_ref,
        tl.support,
        tl.step,
        margin,
        polys,
        ctl,
        kind=kind,
        zmp_model=zmp_model,
    )


def _corners(body: _Body, feet: dict[str, np.ndarray]) -> np.ndarray:
    """Sole corners ``(K, 8, 3)`` in the ground frame (right p1…p4, left p1…p4)."""
    out = []
    q0 = np.radians(body.init)[None]
    for s in ("r", "l"):
        names = [f"{s}_foot_p{k}" for k in range(1, 5)]
        rel = body.tree.relative(names, q0, f"{s}_foot")
        for n in names:
            c = rel[n][1][0, :3, 3]
            out.append(np.einsum("kij,j->ki", feet[s][:, :3, :3], c) + feet[s][:, :3, 3])
    return np.stack(out, axis=1)


#: each knob's option, :class:`WalkParams` field and range
_RANGES = (
    ("--period", "period_s", 0.2, 5.0),
    ("--double-support", "double_support", 0.05, 0.9),
    ("--foot-lift", "foot_lift_mm", 0.0, 80.0),
    ("--pelvis-height", "pelvis_height_mm", 80.0, 260.0),
    ("--rate", "rate_hz", 10.0, 1000.0),
    ("--step-length", "step_length_mm", -80.0, 80.0),
    ("--lateral", "lateral_mm", -60.0, 60.0),
    ("--turn", "turn_deg", -45.0, 45.0),
    ("--hip-pitch", "hip_pitch_deg", -30.0, 30.0),
    ("--torso-roll", "torso_roll_deg", -15.0, 15.0),
    ("--ankle-pitch", "ankle_pitch_deg", -15.0, 15.0),
    ("--ankle-roll", "ankle_roll_deg", -15.0, 15.0),
    ("--arm-swing", "arm_swing", -3.0, 3.0),
    ("--zmp-inset", "zmp_inset_mm", 0.0, 25.0),
    ("--preview", "preview_s", 0.1, 3.0),
    ("--settle", "settle_s", 0.0, 10.0),
    ("--swing-ramp", "swing_ramp", 0.1, 0.5),
    ("--hold", "hold_s", 0.0, 10.0),
    ("--shift", "shift", 0.25, 4.0),
    ("--pelvis-yaw", "pelvis_yaw", -1.0, 1.0),
)


def _check_params(p: WalkParams) -> None:
    check_ranges([(opt, getattr(p, name), lo, hi) for opt, name, lo, hi in _RANGES], p.separation_mm)
    if not 1 <= p.steps <= fsmod.MAX_STEPS:
        raise UsageError(f"{p.steps} must be in 1…{fsmod.MAX_STEPS}", where="--steps")


def check_ranges(checks: list[tuple[str, Any, float, float]], separation_mm: float | None = None) -> None:
    """Each ``(option, value, low, high)`` a finite number in its range, and ``separation_mm``
    (the feet apart, ``None``: the init pose's) in [40, 200] mm, or a usage error naming the
    option: the knob checks of a walk and of a kick."""
    for name, v, lo, hi in checks:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            raise UsageError(f"{v} must be a number in [{lo:g}, {hi:g}]", where=name)
    if separation_mm is not None and not (math.isfinite(separation_mm) and 40 <= separation_mm <= 200):
        raise UsageError(f"{separation_mm} must be a number in [40, 200]", where="--separation")


def _check_angles(body: _Body, q: np.ndarray, tl: _Timeline, p: WalkParams) -> None:
    ids = body.ids
    lim = body.lim
    low = q < lim[:, 0] - 1e-6
    high = q > lim[:, 1] + 1e-6
    if (low | high).any():
        k, j = map(int, np.argwhere(low | high)[0])
        edge = lim[j, 0] if low[k, j] else lim[j, 1]
        raise WalkLimitError(
            f"{tl.where(k)}: id {ids[j]} at {q[k, j]:.2f}° is beyond its limit {edge:g}° by {abs(q[k, j] - edge):.2f}°"
        )
    dq = np.abs(np.diff(q, axis=0))
    if (dq > BRANCH_JUMP_DEG).any():
        k, j = map(int, np.argwhere(dq > BRANCH_JUMP_DEG)[0])
        raise WalkError(f"{tl.where(k + 1)}: id {ids[j]} jumps {dq[k, j]:.1f}° (an IK branch switch)")
    speed = dq * p.rate_hz
    if (speed > MAX_SPEED_DEG_S).any():
        k, j = map(int, np.argwhere(speed > MAX_SPEED_DEG_S)[0])
        raise WalkError(
            f"{tl.where(k + 1)}: id {ids[j]} needs {speed[k, j]:.1f}°/s, "
            f"{speed[k, j] - MAX_SPEED_DEG_S:.1f}°/s beyond {MAX_SPEED_DEG_S:.0f}°/s, the fastest ROBOTIS' "
            f"forward walk commands ({tl.slower})"
        )


def _summary(w: Walk, zmp_model: np.ndarray) -> dict[str, Any]:
    p = w.params
    err = np.linalg.norm(w.zmp[:, :2] - w.zmp_ref, axis=1)
    err_model = np.linalg.norm(zmp_model - w.zmp_ref, axis=1)
    speed = np.abs(np.diff(w.q_deg, axis=0)).max(axis=0) * p.rate_hz
    j = int(np.argmax(speed))
    slip = 0.0
    for s in ("r", "l"):
        on = w.support == s
        if not on.any():
            continue
        # the stance foot, from one sample of a single support to the next of the same
        idx = np.nonzero(on)[0]
        breaks = np.nonzero(np.diff(idx) > 1)[0]
        for seg in np.split(idx, breaks + 1):
            P = w.feet[s][seg, :3, 3]
            slip = max(slip, float(np.linalg.norm(P - P[0], axis=1).max()))
    travel = w.T_ground_pelvis[-1, :3, 3] - w.T_ground_pelvis[0, :3, 3]
    # the steady speed: N steps of one period each (or of the plan's own step times)
    walking_s = sum(w.plan.periods[:-1]) if w.plan.periods is not None else p.steps * p.period_s
    return {
        "steps": p.steps,
        "footfalls": len(w.plan.steps),
        "distance_mm": w.plan.distance_mm,
        "displacement_mm": w.plan.displacement_mm,
        "pelvis_travel_mm": travel[:2].tolist(),
        "duration_s": float(w.t_s[-1]),
        "speed_mm_s": w.plan.distance_mm / walking_s,
        "zmp_max_error_mm": float(err.max()),
        "zmp_model_max_error_mm": float(err_model.max()),
        "zmp_min_margin_mm": float(np.nanmin(w.margin_mm)),
        "com_height_mm": float(w.controller.zc),
        "max_joint_speed_deg_s": float(speed[j]),
        "max_joint_speed_id": int(w.robot.motor_ids[j]),
        "stance_slip_mm": slip,
        "spectral_radius": w.controller.spectral_radius,
        "samples": len(w.t_s),
        "rate_hz": p.rate_hz,
    }


def servo_summary(drive) -> dict[str, Any]:
    """What a walk's summary says of the servos it is meant for (``walk --actuator/--supply``):
    ``actuator``, ``supply_v`` and ``no_load_speed_deg_s`` (the fastest a servo turns unloaded on
    that supply; the legacy servo's 354°/s × supply/12 V), against which its fastest joint reads."""
    if drive.legacy:
        no_load = NO_LOAD_DEG_S * drive.supply_v / 12.0
    else:
        no_load = drive.actuator.no_load_speed_deg_s(drive.supply_v)
    return {**drive.summary(), "no_load_speed_deg_s": round(float(no_load), 1)}


__all__ = [
    "MAX_SPEED_DEG_S",
    "NO_LOAD_DEG_S",
    "Walk",
    "servo_summary",
    "WalkError",
    "WalkParams",
    "check_ranges",
    "generate",
    "timeline",
    "whole_body",
]
