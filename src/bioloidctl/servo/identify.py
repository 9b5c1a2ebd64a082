"""``servo identify``: the owner's AX-12A measured on a bench and its parameters fitted.

As Rhoban's BAM does for other Dynamixels (arXiv 2410.08650; its method, not its code): one servo
swings a rigid arm of known weight (:class:`~.bench.Arm`), free to swing ±90° about where it hangs;
it plays excitation trajectories (:data:`TRAJECTORIES`: a sin(t²) chirp, lift-and-drop with the
torque off, up-and-down, a sum of sines, steps) at several compliance slopes; goal and present
position are logged with timestamps at the bus's fastest rate (one SYNC_WRITE of the goal when it
changes and one READ of the present position a sample: AX servos have no SYNC_READ); then the
law of :mod:`bioloidctl.actuator` is fitted to the logs by CMA-ES (the ``cmaes`` package),
minimising the mean absolute position error of the simulated arm, on every log but one, and the
one held out says how well the result predicts a trajectory it was not fitted on.

Layers: :func:`plan` (what will move, and for how long), :func:`record` (the bus: every goal
through :func:`~.pose.checked_goals` and :func:`~.pose.send_pose`; Ctrl-C or a fault holds the
servo where it is and only then turns its torque off), :func:`dumps_logs`/:func:`loads_logs` (the
logs as JSON Lines of ``t, goal, position, slope, supply``), :func:`rollout` (the law on a batch of
parameter sets and every log at once, numpy at the firmware's 1 ms tick) and :func:`fit`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..actuator import (
    SPECS,
    SUPPLY_BOUNDS,
    UNIT_DEG,
    Actuator,
    duty,
    gravity,
    pendulum,
    validate,
)
from ..ax12 import POSITION_CENTER, deg_from_position
from ..errors import InputError, JointLimitError, ServoError, UsageError
from ..optional import require
from ..rounding import clean
from .bench import Arm
from .bus import Bus
from .pose import checked_goals, send_pose

# -- the trajectories ---------------------------------------------------------------------------
#: the excitation trajectories, in the order a run plays them (BAM's, scaled to the duration)
TRAJECTORIES = ("chirp", "lift_drop", "up_down", "sin_sin", "steps")
#: seconds a trajectory lasts by default (BAM's 6 s)
DURATION_S = 6.0
#: the arm's swing either side of where it hangs (the bench's ±90°)
AMPLITUDE_DEG = 90.0
#: the chirp's final angular frequency (rad/s): BAM's sin(t²) reaches 12 rad/s at 6 s
CHIRP_END_RAD_S = 12.0
#: before each trajectory the servo moves to its start in MOVE_S (a smooth cubic) and holds HOLD_S
MOVE_S = 1.0
HOLD_S = 0.5
DEFAULT_SLOPES = (4, 8, 16, 32)


def _cubic(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


#: lift_drop's phases (fractions of its duration): lift to −A, drop (torque off), hold where the
#: arm was caught, lift to +A, drop, hold
DROP_PHASES = (0.2, 0.2, 0.1, 0.2, 0.2, 0.1)


def trajectory(
    name: str, t, duration_s: float = DURATION_S, amplitude_deg: float = AMPLITUDE_DEG, caught: float | None = None
):
    """``(goal (…,) degrees from where the arm hangs, torque on (…,) bool)`` of trajectory
    ``name`` at times ``t`` (s from its start). ``chirp``: 0.65·A·sin(ω_end·t²/2D) (BAM's
    sin(t²) for D = 6 s); ``lift_drop``: a cubic to −A, the torque off (the arm swings), the arm
    caught where it is (``caught``: where it was, degrees from hanging; the servo holds it there),
    a cubic from there to +A, the torque off, caught again (:data:`DROP_PHASES`; BAM lifts and
    drops once and lets the arm come to rest, but where friction finally sticks a swinging arm
    is so sensitive to it that the error is a landscape of narrow valleys: caught, the servo's
    own loop brings the model back to the arm); ``up_down``: a cubic to +A at D/2, back to 0.8·A
    at D; ``sin_sin``: 0.6·A·sin(st) + 0.35·A·sin(5st)·sin(2st), s = 6/D (BAM's sum of sines);
    ``steps``: 0, A/2, A, A/2, 0 at D·(0, 1, 2.5, 4, 5)/6."""
    t = np.asarray(t, dtype=np.float64)
    D, A = float(duration_s), float(amplitude_deg)
    on = np.ones(t.shape, bool)
    if name == "chirp":
        g = 0.65 * A * np.sin(CHIRP_END_RAD_S * t * t / (2.0 * D))
    elif name == "lift_drop":
        e = np.cumsum(DROP_PHASES) * D
        c = 0.0 if caught is None else float(caught)
        g = np.select(
            [t < e[0], t < e[2], t < e[3], t < e[5]],
            [-A * _cubic(t / e[0]), np.full(t.shape, c), c + (A / 2 - c) * _cubic((t - e[2]) / (e[3] - e[2])), c],
            c,
        )
        on = ~(((t >= e[0]) & (t < e[1])) | ((t >= e[3]) & (t < e[4])))
    elif name == "up_down":
        g = np.where(t < D / 2, A * _cubic(t / (D / 2)), A - 0.2 * A * _cubic((t - D / 2) / (D / 2)))
    elif name == "sin_sin":
        s = 6.0 / D
        g = 0.6 * A * np.sin(s * t) + 0.35 * A * np.sin(5 * s * t) * np.sin(2 * s * t)
    elif name == "steps":
        edges = np.array([1.0, 2.5, 4.0, 5.0]) * D / 6.0
        levels = np.array([0.0, 0.5, 1.0, 0.5, 0.0]) * A
        g = levels[np.searchsorted(edges, t, "right")]
    else:
        raise UsageError(f"unknown trajectory {name!r}; use {', '.join(TRAJECTORIES)}", where="--trajectories")
    return g, on


@dataclass(frozen=True)
class Item:
    """One log of a run: trajectory ``name`` at compliance slope ``slope``."""

    name: str
    slope: int

    @property
    def label(self) -> str:
        return f"{self.name}@{self.slope}"


@dataclass(frozen=True)
class Plan:
    """What a live run moves: servo ``servo_id`` on ``arm``, every trajectory of ``items`` for
    ``duration_s`` each within ``amplitude_deg`` of where the arm hangs."""

    servo_id: int
    arm: Arm
    items: tuple[Item, ...]
    duration_s: float = DURATION_S
    amplitude_deg: float = AMPLITUDE_DEG

    @property
    def seconds(self) -> float:
        """How long the servo moves: each trajectory, the move to its start and the hold before
        it, and the return at the end."""
        return len(self.items) * (MOVE_S + HOLD_S + self.duration_s) + MOVE_S + HOLD_S

    def span_deg(self) -> tuple[float, float]:
        """The lowest and highest goal of the run (the servo's degrees)."""
        t = np.arange(0.0, self.duration_s + 1e-9, 0.001)
        lo, hi = 0.0, 0.0
        for name in {i.name for i in self.items}:
            g, _ = trajectory(name, t, self.duration_s, self.amplitude_deg)
            lo, hi = min(lo, float(g.min())), max(hi, float(g.max()))
        return lo + self.arm.down_deg, hi + self.arm.down_deg


def parse_slopes(text: str, where: str = "--slopes") -> tuple[int, ...]:
    """``"4,8,16,32"`` → compliance slope registers (each 1…254; the firmware uses 7 steps, 2…128)."""
    out = []
    for s in [x.strip() for x in str(text).split(",") if x.strip()]:
        try:
            v = int(s)
        except ValueError:
            raise UsageError(f"{s!r} is not a compliance slope (a whole number 1…254)", where=where) from None
        if not 1 <= v <= 254:
            raise UsageError(f"{v} is outside the compliance slope's 1…254", where=where)
        if v in out:
            raise UsageError(f"slope {v} is given twice", where=where)
        out.append(v)
    if not out:
        raise UsageError("give at least one compliance slope, e.g. 4,8,16,32", where=where)
    return tuple(out)


def parse_trajectories(text: str, where: str = "--trajectories") -> tuple[str, ...]:
    out = []
    for s in [x.strip() for x in str(text).split(",") if x.strip()]:
        if s not in TRAJECTORIES:
            raise UsageError(f"unknown trajectory {s!r}; use {', '.join(TRAJECTORIES)}", where=where)
        if s not in out:
            out.append(s)
    if not out:
        raise UsageError(f"give at least one trajectory of {', '.join(TRAJECTORIES)}", where=where)
    return tuple(out)


def plan(
    servo_id: int,
    arm: Arm,
    slopes: Sequence[int] = DEFAULT_SLOPES,
    trajectories: Sequence[str] = TRAJECTORIES,
    duration_s: float = DURATION_S,
    amplitude_deg: float = AMPLITUDE_DEG,
) -> Plan:
    """Every trajectory at every slope (slope by slope), checked: an id 0…253, a duration of
    1…60 s, an amplitude of 5…90°."""
    if not 0 <= int(servo_id) <= 253:
        raise UsageError(f"id {servo_id} is outside 0…253", where="--id")
    if not (math.isfinite(duration_s) and 1.0 <= duration_s <= 60.0):
        raise UsageError(f"{duration_s!r} must be seconds in [1, 60]", where="--duration")
    if not (math.isfinite(amplitude_deg) and 5.0 <= amplitude_deg <= 90.0):
        raise UsageError(
            f"{amplitude_deg!r} must be degrees in [5, 90] (the bench swings ±90°)", where="--amplitude-deg"
        )
    arm.check("the bench")
    items = tuple(Item(n, int(s)) for s in slopes for n in trajectories)
    if len(items) < 2:
        raise UsageError("a run needs at least two logs (one is held out): give more slopes or trajectories")
    return Plan(int(servo_id), arm, items, float(duration_s), float(amplitude_deg))


# -- the logs -----------------------------------------------------------------------------------
@dataclass
class Log:
    """One trajectory as recorded: ``name`` (``trajectory@slope``), the compliance ``slope``
    register, the ``supply_v``, and per sample ``t`` (s from the log's start: when the reading
    was taken), ``goal_deg`` (the goal in effect: written before the reading), ``position_deg``
    (the present position read) and ``torque`` (on or off), all ``(n,)``."""

    name: str
    slope: int
    supply_v: float
    t: np.ndarray
    goal_deg: np.ndarray
    position_deg: np.ndarray
    torque: np.ndarray

    @property
    def trajectory(self) -> str:
        return self.name.partition("@")[0]

    @property
    def rate_hz(self) -> float:
        n = len(self.t)
        return (n - 1) / float(self.t[-1] - self.t[0]) if n > 1 and self.t[-1] > self.t[0] else 0.0


def dumps_logs(logs: Sequence[Log]) -> str:
    """The logs as JSON Lines, a sample a line: ``log, t, goal, position, slope, supply, torque``
    (seconds, degrees, the slope register, volts)."""
    out = []
    for lg in logs:
        for t, g, p, on in zip(lg.t, lg.goal_deg, lg.position_deg, lg.torque):
            rec = {
                "log": lg.name,
                "t": round(float(t), 6),
                "goal": round(float(g), 4),
                "position": round(float(p), 4),
                "slope": int(lg.slope),
                "supply": round(float(lg.supply_v), 3),
                "torque": bool(on),
            }
            out.append(json.dumps(clean(rec), separators=(",", ":")))  # no -0.0 (the one number rule)
    return "\n".join(out) + ("\n" if out else "")


LOG_KEYS = ("t", "goal", "position", "slope", "supply", "torque", "log")


def loads_logs(text: str, where: str = "--log") -> list[Log]:
    """Logs from JSON Lines of ``t, goal, position, slope, supply`` (and optionally ``torque``,
    default true, and ``log``, a name): a line a sample; the samples of a log are consecutive, and
    a new log starts where ``log`` changes (without it: where ``t`` goes back or the slope or
    supply changes). One line naming the file and line for anything wrong."""
    rows: list[tuple[str | None, float, float, float, int, float, bool]] = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        at = f"{where}:{n}"
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"not JSON: {exc.msg}", where=at) from None
        if not isinstance(rec, dict):
            raise InputError("a line holds a JSON object {t, goal, position, slope, supply}", where=at)
        extra = sorted(set(rec) - set(LOG_KEYS))
        if extra:
            raise InputError(f"unknown key {extra[0]!r}; a line holds {', '.join(LOG_KEYS)}", where=at)
        missing = [k for k in ("t", "goal", "position", "slope", "supply") if k not in rec]
        if missing:
            raise InputError(f"no {missing[0]!r} (a line holds t, goal, position, slope, supply)", where=at)
        vals = {}
        for k in ("t", "goal", "position", "slope", "supply"):
            v = rec[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{k} {v!r} is not a number", where=at)
            vals[k] = float(v)
        for k in ("goal", "position"):
            if not -150.5 <= vals[k] <= 150.5:
                raise InputError(f"{k} {vals[k]:g}° is outside the servo's −150…150°", where=at)
        if vals["slope"] != int(vals["slope"]) or not 1 <= vals["slope"] <= 254:
            raise InputError(f"slope {vals['slope']:g} is not a compliance slope (1…254)", where=at)
        lo, hi = SUPPLY_BOUNDS
        if not lo <= vals["supply"] <= hi:
            raise InputError(f"supply {vals['supply']:g} V is outside the servo's {lo:g}…{hi:g} V", where=at)
        if vals["t"] < 0:
            raise InputError(f"t {vals['t']:g} s is negative", where=at)
        on = rec.get("torque", True)
        if not isinstance(on, bool):
            raise InputError(f"torque {on!r} must be true or false", where=at)
        name = rec.get("log")
        if name is not None and not isinstance(name, str):
            raise InputError(f"log {name!r} must be a name (text)", where=at)
        rows.append((name, vals["t"], vals["goal"], vals["position"], int(vals["slope"]), vals["supply"], on))
    logs: list[Log] = []
    cur: list = []
    names: set[str] = set()

    def close() -> None:
        if not cur:
            return
        name = cur[0][0] or f"log{len(logs) + 1}@{cur[0][4]}"
        if name in names:
            raise InputError(f"log {name!r} appears twice (its samples must be consecutive)", where=where)
        names.add(name)
        a = np.array([r[1:4] for r in cur], dtype=np.float64)
        if len(a) < 20:
            raise InputError(f"log {name!r} has {len(a)} samples: at least 20 are needed", where=where)
        if np.any(np.diff(a[:, 0]) < 0):
            raise InputError(f"log {name!r}: t goes back", where=where)
        t = a[:, 0] - a[0, 0]
        logs.append(Log(name, cur[0][4], cur[0][5], t, a[:, 1], a[:, 2], np.array([r[6] for r in cur], bool)))
        cur.clear()

    for r in rows:
        if cur:
            p = cur[-1]
            new = (r[0] != p[0]) if (r[0] is not None or p[0] is not None) else (r[1] < p[1] or r[4:6] != p[4:6])
            if new:
                close()
            elif r[4:6] != p[4:6]:
                raise InputError(f"log {r[0]!r}: the slope or supply changes within it", where=where)
        cur.append(r)
    close()
    if len(logs) < 2:
        raise InputError(f"{len(logs)} log(s): at least two are needed (one is held out)", where=where)
    return logs


def read_logs(path: str) -> list[Log]:
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except UnicodeDecodeError:
        raise InputError("not a text file", where=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read it: {exc.strerror or exc}", where=str(path)) from None
    return loads_logs(text, str(path))


# -- the bus ------------------------------------------------------------------------------------
@dataclass
class Prepared:
    """What :func:`prepare` read of the servo before anything moved."""

    supply_v: float
    torque_on: bool
    position: int
    margin: int
    punch: int
    torque_limit: int
    slopes: tuple[int, int]
    moving_speed: int
    angle_limits: tuple[int, int]


def prepare(bus: Bus, p: Plan, limits_deg: Mapping[int, tuple[float, float]]) -> Prepared:
    """Read servo ``p.servo_id``'s control table (one READ) and check, before anything moves,
    that the run can be done: no error bit, torque left, joint mode, every goal of the run within
    the model's joint limits (:func:`~.pose.checked_goals`) and the servo's angle limits, the
    servo where the arm should hang (within the run's span)."""
    from . import protocol as P

    sid = p.servo_id
    pkt = bus.transaction(sid, P.READ, bytes((0, 50)), 50)
    b = pkt.params

    def word(a: int) -> int:
        return b[a] | (b[a + 1] << 8)

    if pkt.code:
        raise ServoError(
            f"servo {sid}: {', '.join(P.error_messages(pkt.code))}: nothing moved (servo doctor says what to do)"
        )
    lo, hi = p.span_deg()
    try:  # the run's extremes
        checked_goals({sid: lo}, limits_deg)
        checked_goals({sid: hi}, limits_deg)
    except JointLimitError:
        j_lo, j_hi = limits_deg.get(sid, (-150.0, 150.0))
        raise JointLimitError(
            f"the run goes to {lo:.1f}…{hi:.1f}°, beyond id {sid}'s joint limits {j_lo:g}…{j_hi:g}°: nothing moved; "
            f"mount the arm to hang at a --down-deg that leaves ±{p.amplitude_deg:g}° within them, or lower "
            "--amplitude-deg"
        ) from None
    at = float(deg_from_position(word(36)))
    if not lo <= at <= hi:
        raise ServoError(
            f"servo {sid} is at {at:.1f}°, outside the run's {lo:.1f}…{hi:.1f}° about where the arm hangs "
            f"(--down-deg {p.arm.down_deg:g}): nothing moved; is the bench as described?"
        )
    cw, ccw = word(6), word(8)
    if cw == 0 and ccw == 0:
        raise ServoError(f"servo {sid} is in wheel mode (angle limits 0 and 0): it cannot hold a position")
    pos_lo, pos_hi = (round(v / UNIT_DEG) + POSITION_CENTER for v in (lo, hi))
    if pos_lo < cw or pos_hi > ccw:
        raise ServoError(
            f"servo {sid}'s angle limits ({cw}…{ccw}) do not admit the run's {pos_lo}…{pos_hi} "
            f"({lo:.1f}…{hi:.1f}°): nothing moved; mount the arm so that it hangs at --down-deg within them"
        )
    if word(34) == 0:
        raise ServoError(f"servo {sid} has torque limit 0 (a shutdown): nothing moved (servo doctor)")
    if b[26] != b[27]:
        raise ServoError(f"servo {sid}'s CW and CCW compliance margins differ ({b[26]}, {b[27]}): set them equal")
    return Prepared(
        supply_v=b[42] / 10.0,
        torque_on=bool(b[24]),
        position=word(36),
        margin=b[26],
        punch=word(48),
        torque_limit=word(34),
        slopes=(b[28], b[29]),
        moving_speed=word(32),
        angle_limits=(cw, ccw),
    )


def with_registers(base: Actuator, pre: Prepared, servo_id: int) -> Actuator:
    """``base`` with the servo's own compliance margin, punch and torque limit (the registers
    :func:`prepare` read; what the firmware's law uses during the run, so what the fit must): each
    that differs from ``base``'s marked ``measured``, read from the servo."""
    regs = {"margin": pre.margin, "punch": pre.punch, "torque_limit": pre.torque_limit}
    changed = {n: v for n, v in regs.items() if int(getattr(base, n)) != v}
    if not changed:
        return base
    src = f"servo {servo_id}'s register, read by servo identify before its run"
    kinds = tuple(k for k in base.kinds if k[0] not in changed) + tuple((n, "measured", src) for n in changed)
    return validate(replace(base.with_values(**changed), kinds=kinds))


class _Runner:
    """The servo during a run: every goal through :func:`~.pose.checked_goals` and
    :func:`~.pose.send_pose`, one READ of the present position a sample."""

    def __init__(self, bus: Bus, p: Plan, limits_deg, clock: Callable[[], float]) -> None:
        self.bus, self.p, self.sid, self.limits, self.clock = bus, p, p.servo_id, limits_deg, clock
        self.goal: int | None = None
        self.torque = False
        self.span = p.span_deg()

    def clamp(self, deg: float) -> float:
        """``deg`` within the run's span (a reading a unit beyond it, noise, is not a goal to send)."""
        return min(max(deg, self.span[0]), self.span[1])

    def send(self, deg: float, speed: int | None = None) -> None:
        goals = checked_goals({self.sid: deg}, self.limits)
        if goals[self.sid] != self.goal or speed is not None:
            send_pose(self.bus, goals, speed)
            self.goal = goals[self.sid]

    def set_torque(self, on: bool) -> None:
        self.bus.torque([self.sid], on)
        self.torque = on

    def read(self) -> tuple[float, int]:
        """``(when, present position)``: the middle of the READ."""
        t0 = self.clock()
        pos = self.bus.read(self.sid, "present_position")
        return 0.5 * (t0 + self.clock()), pos

    def hold_here(self) -> int:
        """Torque on where the servo is (its goal its present position first: no jump)."""
        _, pos = self.read()
        self.send(self.clamp(float(deg_from_position(pos))))
        if not self.torque:
            self.set_torque(True)
        return pos

    def move(self, to_deg: float, seconds: float, progress: Callable[[float], None] | None = None) -> None:
        """From the present position to ``to_deg`` along a cubic in ``seconds``, then hold there
        as long again as :data:`HOLD_S`."""
        _, pos = self.read()
        start = float(deg_from_position(pos))
        t0 = self.clock()
        while True:
            t = self.clock() - t0
            if t >= seconds + HOLD_S:
                break
            self.send(start + (to_deg - start) * float(_cubic(t / seconds)))
            self.read()
            if progress is not None:
                progress(t)

    def settle(self, timeout_s: float = 2.0) -> None:
        """Wait (reading) until the servo holds: the mean reading of the last 0.1 s within a unit
        of the 0.1 s before (the reading's noise dithers single readings by a unit or two)."""
        t0 = self.clock()
        seen: list[tuple[float, int]] = []
        while self.clock() - t0 < timeout_s:
            seen.append(self.read())
            now = seen[-1][0]
            if now - t0 < 0.2:
                continue
            last = [v for t, v in seen if t >= now - 0.1]
            before = [v for t, v in seen if now - 0.2 <= t < now - 0.1]
            if last and before and abs(sum(last) / len(last) - sum(before) / len(before)) <= 1.0:
                return


def record(
    bus: Bus,
    p: Plan,
    limits_deg: Mapping[int, tuple[float, float]],
    supply_v: float | None = None,
    progress: Callable[[float, float, str], None] | None = None,
    prepared: Prepared | None = None,
) -> list[Log]:
    """Play plan ``p`` on the servo and log it (a :class:`Log` per item). Only ``p.servo_id``
    moves; every goal is checked against ``limits_deg`` before it is sent; the moving speed is 0
    (no speed control: the law the model has) during the run and the compliance slopes, the
    moving speed and the torque are as before afterwards. ``supply_v``: what the logs say the
    supply was (default the servo's present voltage). ``progress(done_s, total_s, what)``.
    An interrupt or a fault: the servo holds where it is, its torque goes off once it holds,
    and the exception goes on."""
    clock = bus.clock.monotonic  # the bus's time (:mod:`.clock`: the wall's, or a virtual bench's)
    pre = prepared or prepare(bus, p, limits_deg)
    supply = pre.supply_v if supply_v is None else float(supply_v)
    run = _Runner(bus, p, limits_deg, clock)
    run.goal, run.torque = None, pre.torque_on
    down = p.arm.down_deg
    logs: list[Log] = []
    done = [0.0]

    def tick(what: str) -> Callable[[float], None]:
        def f(t: float) -> None:
            if progress is not None:
                progress(done[0] + t, p.seconds, what)

        return f

    try:
        run.send(float(deg_from_position(pre.position)), speed=0)  # no speed control, where it is
        if not pre.torque_on:
            run.set_torque(True)
        for item in p.items:
            bus.compliance([p.servo_id], slope=item.slope)
            if not run.torque:
                run.hold_here()
            run.move(down, MOVE_S, tick(f"to the start of {item.label}"))
            done[0] += MOVE_S + HOLD_S
            logs.append(_play(run, item, p, supply, tick(item.label)))
            done[0] += p.duration_s
        if not run.torque:
            run.hold_here()
        run.move(down, MOVE_S, tick("back to where the arm hangs"))
        run.settle()
    except BaseException:
        _stop(run)
        _restore(bus, p.servo_id, pre)
        raise
    _restore(bus, p.servo_id, pre)
    if not pre.torque_on:  # it holds where the arm hangs: off, as it was
        bus.torque([p.servo_id], False)
    return logs


def _play(run: _Runner, item: Item, p: Plan, supply: float, progress: Callable[[float], None]) -> Log:
    """One log: the trajectory's goals sent as they change, a READ a sample. While the torque is
    off the goal follows the arm (the position just read), so that the goal the servo uses
    ``latency_s`` after its torque comes back on is where the arm was, not a goal of before;
    the arm is caught where it is (``caught``)."""
    ts, goals, positions, torque = [], [], [], []
    down = p.arm.down_deg
    caught: float | None = None
    pos = None
    t0 = run.clock()
    while True:
        t = run.clock() - t0
        if t >= p.duration_s:
            break
        g, on = trajectory(item.name, t, p.duration_s, p.amplitude_deg, caught)
        on = bool(on)
        if on != run.torque:
            if on:
                caught = float(deg_from_position(run.hold_here())) - down
                g, _ = trajectory(item.name, t, p.duration_s, p.amplitude_deg, caught)
            else:
                run.set_torque(False)
        if on:
            run.send(float(g) + down)
        elif pos is not None:
            run.send(run.clamp(float(deg_from_position(pos))))
        when, pos = run.read()
        ts.append(when - t0)
        goals.append(float(deg_from_position(run.goal)) if run.goal is not None else float(deg_from_position(pos)))
        positions.append(float(deg_from_position(pos)))
        torque.append(run.torque)
        progress(t)
    return Log(item.label, item.slope, supply, np.array(ts), np.array(goals), np.array(positions), np.array(torque))


def _stop(run: _Runner) -> None:
    """The servo holds its present position; its torque goes off only once it holds. Best
    effort: a second interrupt or a fault here does not stop the stopping."""
    for _ in range(3):
        try:
            if run.torque:
                run.hold_here()
                run.settle()
                run.set_torque(False)
            return
        except KeyboardInterrupt:
            continue
        except Exception:  # the bus failed: nothing more can be done through it
            return


def _restore(bus: Bus, sid: int, pre: Prepared) -> None:
    """The compliance slopes and the moving speed as they were."""
    try:
        bus.sync_write("cw_compliance_slope", {sid: pre.slopes[0]})
        bus.sync_write("ccw_compliance_slope", {sid: pre.slopes[1]})
        bus.sync_write("moving_speed", {sid: pre.moving_speed})
    except Exception:  # restoring is best effort: the error that stopped the run is the one to report
        pass


# -- the fit ------------------------------------------------------------------------------------
#: what is fitted by default: the motor (kt, R), the rotor, the friction and the latency
DEFAULT_FIT = ("kt", "resistance_ohm", "armature_kgm2", "coulomb_nm", "viscous_nm_s", "latency_s")
#: the search range of each parameter that may be fitted, (low, high, log-scaled)
FIT_RANGES: dict[str, tuple[float, float, bool]] = {
    "kt": (0.5, 6.0, True),
    "resistance_ohm": (3.0, 80.0, True),
    "armature_kgm2": (1e-4, 1e-2, True),
    "coulomb_nm": (1e-3, 0.3, True),
    "viscous_nm_s": (1e-4, 0.05, True),
    "latency_s": (0.0, 0.08, False),
    "stribeck_nm": (0.0, 0.1, False),
    "stribeck_speed_deg_s": (0.5, 50.0, True),
    "backlash_deg": (0.0, 3.0, False),
    "slope_exponent": (0.3, 3.0, True),
    "noise_deg": (0.0, 1.0, False),
}
#: the drive kt/R's search range (N·m/V) when kt and R are both fitted (searched as kt/R and kt)
DRIVE_RANGE = (0.03, 0.5)
#: the duty table spans every error two positions can make (units), either way
_SPAN = 1100


def parse_fit(text: str, where: str = "--fit") -> tuple[str, ...]:
    out = []
    for s in [x.strip() for x in str(text).split(",") if x.strip()]:
        if s not in FIT_RANGES:
            raise UsageError(f"{s!r} cannot be fitted; these can: {', '.join(FIT_RANGES)}", where=where)
        if s not in out:
            out.append(s)
    if not out:
        raise UsageError(f"name the parameters to fit, e.g. {','.join(DEFAULT_FIT)}", where=where)
    return tuple(out)


@dataclass
class Data:
    """Logs on the firmware's tick grid, padded to a common length ``T`` (the arrays ``(T, L)``):
    the goal in effect (position units from the centre), the torque, the supply and slope of each
    log, its start ``q0`` (radians) and each sample's tick ``k`` and position (radians)."""

    logs: list[Log]
    dt: float
    T: int
    goal_u: np.ndarray
    torque: np.ndarray
    supply: np.ndarray
    slope: np.ndarray
    q0: np.ndarray
    sample_k: list[np.ndarray]
    sample_q: list[np.ndarray]


def tick_data(logs: Sequence[Log], dt: float = 0.001) -> Data:
    """The logs on a grid of ``dt`` from each one's start: the goal and torque in effect at a tick
    are those of the last sample at or before it (the first before any)."""
    T = max(math.ceil(float(lg.t[-1]) / dt) + 1 for lg in logs)
    L = len(logs)
    goal_u = np.zeros((T, L))
    torque = np.zeros((T, L), bool)
    tk = np.arange(T) * dt
    ks, qs = [], []
    for j, lg in enumerate(logs):
        i = np.clip(np.searchsorted(lg.t, tk + 1e-9, "right") - 1, 0, len(lg.t) - 1)
        goal_u[:, j] = np.rint(lg.goal_deg[i] / UNIT_DEG)
        torque[:, j] = lg.torque[i]
        ks.append(np.clip(np.floor(lg.t / dt + 1e-9).astype(np.int64), 0, T - 1))
        qs.append(np.radians(lg.position_deg))
    return Data(
        list(logs),
        dt,
        T,
        goal_u,
        torque,
        np.array([lg.supply_v for lg in logs]),
        np.array([lg.slope for lg in logs]),
        np.radians([lg.position_deg[0] for lg in logs]),
        ks,
        qs,
    )


def _lean(act: Actuator) -> bool:
    """Whether :func:`rollout`'s fast loop carries every feature ``act`` has (no backlash, a
    straight rise across the slope, braking inside the margin; the duty's registers shared)."""
    return (
        bool(np.all(np.asarray(act.backlash_deg) == 0))
        and bool(np.all(np.asarray(act.slope_exponent) == 1.0))
        and bool(np.all(np.asarray(act.brake)))
        and all(np.ndim(getattr(act, n)) == 0 for n in ("margin", "punch", "torque_limit", "tick_s"))
    )


def rollout(act: Actuator, data: Data, arm: Arm, noise: np.ndarray | None = None) -> np.ndarray:
    """The arm's angle (radians) at every tick of every log ``(T, B, L)`` for a batch of ``B``
    parameter sets (``act``'s numeric parameters scalars or arrays ``(B, 1)``), each log started
    at rest at its first reading. ``noise`` ``(T, L)``: standard normal draws, scaled by
    ``noise_deg``, added to the reading (the same draws for every parameter set: common random
    numbers). The law is :func:`bioloidctl.actuator.pendulum`'s, in a loop that tabulates the
    duty per slope (as :mod:`bioloidctl.sim` does) and writes into preallocated arrays; features
    it does not carry (backlash, a curved rise, coasting) go through
    :func:`~bioloidctl.actuator.pendulum` itself."""
    B = max(int(np.size(getattr(act, n))) for n in SPECS)
    if not _lean(act):
        return _rollout_pendulum(act, data, arm, noise, B)
    T, L, dt = data.T, len(data.logs), data.dt

    def col(v) -> np.ndarray:
        return np.asarray(v, dtype=np.float64).reshape(-1, 1) * np.ones((B, 1))

    unit = math.radians(UNIT_DEG)
    slopes = sorted(set(data.slope.tolist()))
    W = 2 * _SPAN + 1
    e = np.arange(-_SPAN, _SPAN + 1, dtype=np.float64)
    rows = [duty(e, act.margin, act.punch, s, act.torque_limit) for s in slopes] + [np.zeros(W)]
    table = np.concatenate(rows)
    row_of = np.array([slopes.index(s) for s in data.slope.tolist()])
    rowoff = np.where(data.torque, row_of[None, :], len(slopes)) * W + _SPAN  # (T, L)
    shift = np.ceil(col(act.latency_s)[:, 0] / dt - 1e-6).astype(np.int64)  # (B,)
    gi = np.clip(np.arange(T)[:, None] - shift[None, :], 0, T - 1)  # (T, B)
    gu = data.goal_u[gi] + rowoff[:, None, :]  # (T, B, L): the delayed goal, offset into the table
    kt, R = col(act.kt), col(act.resistance_ohm)
    g, emf = kt / R, kt * kt / R
    Ja = col(act.armature_kgm2)
    J = Ja + arm.inertia_kgm2
    gvdt = g * data.supply[None, :] * dt  # (B, L)
    b = col(act.viscous_nm_s)
    den_on = np.broadcast_to(J + dt * (b + emf), (B, L)).copy()
    den_off = np.broadcast_to(J + dt * b, (B, L)).copy()
    all_on = data.torque.all(axis=1)
    Fc = col(act.coulomb_nm) * dt
    Fs = col(act.stribeck_nm) * dt
    stribeck = bool(np.any(Fs != 0))
    ws = np.radians(col(act.stribeck_speed_deg_s))
    mgl_dt = arm.mgl_nm * dt
    down = math.radians(arm.down_deg)
    if noise is not None:
        zs = np.asarray(noise, dtype=np.float64)[:, None, :] * np.radians(col(act.noise_deg))[None]  # (T, B|1, L)
    q = np.broadcast_to(data.q0[None, :], (B, L)).copy()
    w = np.zeros((B, L))
    Q = np.empty((T, B, L))
    s = np.empty((B, L))
    idx = np.empty((B, L), np.intp)
    d = np.empty((B, L))
    tmp = np.empty((B, L))
    p = np.empty((B, L))
    slide = np.empty((B, L), bool)
    den = den_on
    dry = np.broadcast_to(Fc, (B, L))
    inv_unit = 1.0 / unit
    for k in range(T):
        if noise is not None:
            np.add(q, zs[k], out=s)
            s *= inv_unit
        else:
            np.multiply(q, inv_unit, out=s)
        np.rint(s, out=s)
        np.subtract(gu[k], s, out=s)
        np.copyto(idx, s, casting="unsafe")
        np.take(table, idx, out=d)
        d *= gvdt
        np.subtract(q, down, out=tmp)
        np.sin(tmp, out=tmp)
        tmp *= mgl_dt
        np.multiply(J, w, out=p)
        p += d
        p -= tmp
        if stribeck:
            np.divide(w, ws, out=tmp)
            np.square(tmp, out=tmp)
            np.negative(tmp, out=tmp)
            np.exp(tmp, out=tmp)
            tmp *= Fs
            tmp += Fc
            dry = tmp.copy()
        np.abs(p, out=s)
        np.greater(s, dry, out=slide)
        np.sign(p, out=tmp)
        tmp *= dry
        p -= tmp
        den = den_on if all_on[k] else np.where(data.torque[k][None, :], den_on, den_off)
        np.divide(p, den, out=w)
        w *= slide
        np.multiply(w, dt, out=tmp)
        q += tmp
        Q[k] = q
    return Q


def _rollout_pendulum(act: Actuator, data: Data, arm: Arm, noise, B: int) -> np.ndarray:
    """:func:`rollout` through :func:`bioloidctl.actuator.pendulum` (every feature, slower)."""
    vals = {}
    for n in SPECS:
        v = getattr(act, n)
        vals[n] = np.asarray(v, dtype=np.float64).reshape(-1, 1) if np.ndim(v) else v
    a = replace(act, **vals)
    L = len(data.logs)
    goal = np.degrees(data.goal_u * math.radians(UNIT_DEG))[:, None, :]
    on = data.torque[:, None, :]
    slope = data.slope[None, None, :] * np.ones((data.T, 1, 1))
    out = np.empty((data.T, B, L))
    for j, v in enumerate(sorted(set(data.supply.tolist()))):  # pendulum takes one supply
        cols = np.flatnonzero(data.supply == v)
        rng = None
        if noise is not None:
            rng = _FixedNormal(np.asarray(noise)[:, None, cols])
        run = pendulum(
            a,
            goal[:, :, cols],
            v,
            arm.inertia_kgm2,
            gravity(arm.mgl_nm, arm.down_deg),
            np.degrees(data.q0[cols]),
            on[:, :, cols],
            slope[:, :, cols],
            rng,
        )
        out[:, :, cols] = np.radians(np.broadcast_to(run.q_deg, (data.T, B, len(cols))))
        del j
    return out


class _FixedNormal:
    """A stand-in for a numpy Generator whose ``normal`` returns given draws (broadcast)."""

    def __init__(self, z: np.ndarray) -> None:
        self.z = z

    def normal(self, loc, scale, size):
        return loc + scale * np.broadcast_to(self.z, size)


def errors_deg(Q: np.ndarray, data: Data) -> np.ndarray:
    """Each parameter set's mean absolute position error on each log ``(B, L)`` (degrees): the
    simulated angle at each sample's tick against the position read."""
    B = Q.shape[1]
    out = np.empty((B, len(data.logs)))
    for j, (k, q) in enumerate(zip(data.sample_k, data.sample_q)):
        out[:, j] = np.degrees(np.abs(Q[k, :, j] - q[:, None]).mean(axis=0))
    return out


@dataclass
class Space:
    """The fitted parameters as a point of [0, 1]ⁿ (CMA-ES searches there): each log-scaled or
    linear within :data:`FIT_RANGES`; kt and R together as kt/R (:data:`DRIVE_RANGE`) and kt."""

    names: tuple[str, ...]
    dims: list[tuple[str, float, float, bool]] = field(default_factory=list)

    def __post_init__(self) -> None:
        both = "kt" in self.names and "resistance_ohm" in self.names
        for n in self.names:
            if both and n == "resistance_ohm":
                self.dims.append(("drive", DRIVE_RANGE[0], DRIVE_RANGE[1], True))
            else:
                lo, hi, log = FIT_RANGES[n]
                self.dims.append((n, lo, hi, log))

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Parameter values ``{name: (B,)}`` of points ``x`` ``(B, n)``."""
        x = np.clip(np.atleast_2d(x), 0.0, 1.0)
        out = {}
        for j, (n, lo, hi, log) in enumerate(self.dims):
            out[n] = np.exp(np.log(lo) + x[:, j] * (np.log(hi) - np.log(lo))) if log else lo + x[:, j] * (hi - lo)
        if "drive" in out:
            out["resistance_ohm"] = out["kt"] / out.pop("drive")
        return out

    def point(self, act: Actuator) -> np.ndarray:
        """``act``'s values as a point (clipped into the ranges)."""
        x = []
        for n, lo, hi, log in self.dims:
            v = float(act.kt / act.resistance_ohm) if n == "drive" else float(getattr(act, n))
            v = min(max(v, lo), hi)
            x.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if log else (v - lo) / (hi - lo))
        return np.array(x)


@dataclass
class FitResult:
    """What :func:`fit` found: the ``actuator`` (the base with the fitted values), the held-out
    log's name and error, the error on each log (degrees), the evaluations and generations it
    took, and the simulated angle at each log's samples (degrees, for the plot)."""

    actuator: Actuator
    fitted: tuple[str, ...]
    held_out: str
    held_out_mae_deg: float
    train_mae_deg: float
    mae_deg: dict[str, float]
    evaluations: int
    generations: int
    simulated_deg: dict[str, np.ndarray]
    start_mae_deg: float


def choose_held_out(logs: Sequence[Log], name: str | None = None) -> int:
    """The index of the log held out: ``name`` (``trajectory@slope``), else ``sin_sin`` at the
    middle slope of the run, else the last log."""
    names = [lg.name for lg in logs]
    if name:
        if name not in names:
            raise UsageError(f"no log {name!r}; the logs: {', '.join(names)}", where="--hold-out")
        return names.index(name)
    slopes = sorted({lg.slope for lg in logs})
    mid = slopes[len(slopes) // 2]
    for i, lg in enumerate(logs):
        if lg.trajectory == "sin_sin" and lg.slope == mid:
            return i
    return len(logs) - 1


def fitter():
    """The ``cmaes`` package (one line naming what to install when it is missing): checked before
    a live run, so that a bench run is not made for a fit that cannot follow."""
    return require("cmaes", "servo identify fits with CMA-ES: pip install cmaes (in bioloidctl[tune])")


def fit(
    logs: Sequence[Log],
    arm: Arm,
    base: Actuator,
    fit_names: Sequence[str] = DEFAULT_FIT,
    hold_out: str | None = None,
    budget: int = 3000,
    population: int = 16,
    seed: int = 0,
    progress: Callable[[int, int, float], None] | None = None,
    noise: bool = True,
) -> FitResult:
    """CMA-ES (the ``cmaes`` package) from ``base``'s values over ``fit_names`` (the others stay
    ``base``'s), on every log but the one held out (:func:`choose_held_out`), minimising the mean
    over logs of the mean absolute position error; at most ``budget`` evaluations of
    ``population`` at a time (a generation is one batched :func:`rollout`). ``noise``: the
    rollouts add the reading's noise (``noise_deg``, seeded draws shared by every candidate), so
    that the dither it makes around the dead band is in the model as it is on the servo.
    ``progress(evaluations, budget, best error)``."""
    cmaes = fitter()
    if not 2 <= population <= 256:
        raise UsageError(f"{population} must be a population of 2…256", where="--population")
    if not population <= budget <= 1_000_000:
        raise UsageError(f"{budget} must be a number of evaluations of {population}…1000000", where="--budget")
    names = tuple(fit_names)
    base = validate(base)
    ho = choose_held_out(logs, hold_out)
    train_i = [i for i in range(len(logs)) if i != ho]
    every = tick_data(list(logs), float(base.tick_s))
    data = tick_data([logs[i] for i in train_i], every.dt)
    # the reading's noise: one draw per tick and log, the same for every candidate and for the
    # final evaluation (so that the training error reported is the one minimised)
    z_all = np.random.default_rng(seed).standard_normal((every.T, len(logs))) if noise else None
    z = z_all[: data.T, train_i] if z_all is not None else None
    space = Space(names)

    def evaluate(x: np.ndarray) -> np.ndarray:
        vals = {n: v.reshape(-1, 1) for n, v in space.values(x).items()}
        return errors_deg(rollout(replace(base, **vals), data, arm, z), data).mean(axis=1)

    x0 = space.point(base)
    start = float(evaluate(x0[None])[0])
    opt = cmaes.CMA(mean=x0, sigma=0.2, bounds=np.array([[0.0, 1.0]] * len(x0)), seed=seed, population_size=population)
    best_x, best = x0, start
    evals, gens = 1, 0
    if progress is not None:
        progress(evals, budget, best)
    while evals + population <= budget:
        xs = np.array([opt.ask() for _ in range(population)])
        f = evaluate(xs)
        opt.tell(list(zip(xs, f.tolist())))
        evals += population
        gens += 1
        i = int(np.argmin(f))
        if f[i] < best:
            best, best_x = float(f[i]), xs[i]
        if progress is not None:
            progress(evals, budget, best)
        if opt.should_stop():
            break
    vals = {n: float(v[0]) for n, v in space.values(best_x[None]).items()}
    act = validate(base.with_values(**vals))
    # every log with the result (the held-out one included), with the fit's noise draws
    Q = rollout(act, every, arm, z_all)
    mae = errors_deg(Q, every)[0]
    sim = {lg.name: np.degrees(Q[k, 0, j]) for j, (lg, k) in enumerate(zip(logs, every.sample_k))}
    per = {lg.name: float(m) for lg, m in zip(logs, mae)}
    train_mae = float(np.mean([m for i, m in enumerate(mae) if i != ho]))
    return FitResult(act, names, logs[ho].name, float(mae[ho]), train_mae, per, evals, gens, sim, start)


def identified(
    act: Actuator, names: Sequence[str], servo_id: int | None, arm: Arm, held_out: str, mae: float, when: str
) -> Actuator:
    """``act`` with the fitted parameters marked ``identified`` and their source said (what
    bench, which run, the held-out error)."""
    who = f"id {servo_id}" if servo_id is not None else "logs"
    src = (
        f"servo identify {when}: {who} on a {arm.arm_mm:g} mm arm with {arm.mass_g:g} g, CMA-ES on the "
        f"position logs; held-out {held_out} error {mae:.3f}°"
    )
    kinds = tuple(k for k in act.kinds if k[0] not in names) + tuple((n, "identified", src) for n in names)
    return replace(act, kinds=kinds)


def report(res: FitResult, logs: Sequence[Log], arm: Arm, base: Actuator, output: str | None = None) -> dict[str, Any]:
    """What ``servo identify`` prints: the fitted parameters (and the values the fit started
    from), what they imply at the logs' supply (stall torque, no-load speed, stiffness at slope
    32), the held-out and training errors, each log's error and sample rate, the bench."""
    supply = float(np.median([lg.supply_v for lg in logs]))
    a = res.actuator
    return {
        "output": output,
        "supply_v": supply,
        "fitted": {
            n: {"value": float(getattr(a, n)), "start": float(getattr(base, n)), "unit": SPECS[n].unit}
            for n in res.fitted
        },
        "stall_torque_nm": a.stall_torque_nm(supply),
        "no_load_speed_deg_s": a.no_load_speed_deg_s(supply),
        "stiffness_nm_rad": a.stiffness_nm_rad(32, supply),
        "held_out": {"log": res.held_out, "mae_deg": res.held_out_mae_deg},
        "train_mae_deg": res.train_mae_deg,
        "start_mae_deg": res.start_mae_deg,
        "evaluations": res.evaluations,
        "generations": res.generations,
        "logs": [
            {"log": lg.name, "samples": len(lg.t), "rate_hz": lg.rate_hz, "mae_deg": res.mae_deg[lg.name]}
            for lg in logs
        ],
        "bench": arm.summary(),
    }


__all__ = [
    "AMPLITUDE_DEG",
    "DEFAULT_FIT",
    "DEFAULT_SLOPES",
    "DURATION_S",
    "FIT_RANGES",
    "TRAJECTORIES",
    "Data",
    "FitResult",
    "Item",
    "Log",
    "Plan",
    "Prepared",
    "Space",
    "choose_held_out",
    "dumps_logs",
    "errors_deg",
    "fit",
    "fitter",
    "identified",
    "loads_logs",
    "parse_fit",
    "parse_slopes",
    "parse_trajectories",
    "plan",
    "prepare",
    "read_logs",
    "record",
    "report",
    "rollout",
    "tick_data",
    "with_registers",
]
