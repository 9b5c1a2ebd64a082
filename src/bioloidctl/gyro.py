"""The GS-12 gyro on the CM-510's ADC and the kit's balance, as pure numpy (issue 38).

A base-layer module (it imports only :mod:`bioloidctl.errors`): the simulation (``sim``) reads
the sensor through :func:`counts` and runs a balance (:class:`Balance`) at its interval; the
tuner (``gait``) searches a balance's gains; the CLI loads one (``--gyro stock|off|FILE``).

**The sensor** (:class:`Sensor`; the sources are ``docs/simulation.md``'s table and
``../shared/docs/gyro.md``): two rate axes, X on the CM-510's port 3, Y on port 4, read by its
10-bit ADC. At rest a reading is about 250 counts; ±300 °/s spans 45…455 counts (the GS-12
e-manual), so a count is 300/205 ≈ 1.46 °/s. X measures the trunk's front/back rate ("fb"), Y its
left/right rate ("rl"); counts rise as the trunk pitches backward (X) and as its left side rises
(Y): the signs with which the stock task's offsets oppose the rate (:data:`STOCK`), as the
tutorial says they do. A reading (:func:`counts`): the rate through the scale, plus the noise,
held in the output's span (45…455: ±300 °/s), rounded to whole counts, held in the ADC's 0…1023.

**The calibration** (:func:`calibrate`): the task averages 10 readings 0.128 s apart at start
(the robot standing still) into each axis' centre; a centre outside 230–270 means "no gyro" and
the balance stays off.

**The balance** (:class:`Balance`): every ``interval_s`` the task reads both axes, takes each
reading less its centre (``g``, counts), optionally low-passes it (``filter_alpha``), and turns it
into *terms* — ``round(g · gain)`` position units, the task's integer division truncating toward
zero — and each joint's offset is a term times a whole factor (:func:`offsets`). The CM-510's
player adds a joint's offset to its goal while a page plays. The stock task (:data:`STOCK`, as an
open re-implementation of the CM-510 firmware states it, ``teguhedip/bioloidccontrol`` ``adc.c``):
knee = 4·g_fb/54, ankle pitch = 3 × knee (ids 13, 15; −1× on 14, 16), hip roll = 4·g_rl/40 (ids 9,
10), ankle roll = −2 × hip roll (ids 17, 18). DARwIn-OP's and OP3's rate feedback has the same
shape: a gain per joint on the filtered rate (``examples/gyro/op3-like.json``).

**The file** (``--gyro FILE``; :func:`loads`, :func:`dumps`): JSON, ``format`` ``bioloidctl-gyro``,
``version`` 1, ``name``, ``source``, ``interval_s``, ``filter_alpha``, ``rounding``
(``truncate`` or ``nearest``), ``terms`` ``{name: {axis: fb|rl, gain: number or "p/q"}}``,
``joints`` ``{id: {term, times}}``, and optionally ``sensor`` and ``calibration`` (overrides of
:class:`Sensor`'s and the calibration's values). A ``walk tune`` parameters file holding a
``gyro`` object is read as that object.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from fractions import Fraction
from typing import Any

import numpy as np

from .errors import BioloidError, UsageError
from .fileio import unique_keys

FORMAT = "bioloidctl-gyro"
VERSION = 1
#: the two axes a balance reads: front/back (X, port 3) and left/right (Y, port 4)
AXES = ("fb", "rl")
#: one AX-12 position unit (degrees), what an offset counts in
UNIT_DEG = 300.0 / 1024.0
#: the ids the stock task (and any balance a file describes) may offset: the legs' hip rolls,
#: knees, ankle pitches and ankle rolls (an offset elsewhere is not the task's shape)
BALANCE_IDS = (9, 10, 13, 14, 15, 16, 17, 18)
ROUNDINGS = ("truncate", "nearest")
#: the shortest interval a simulated callback may have: the physics' step (s)
MIN_INTERVAL_S = 0.004


@dataclass(frozen=True)
class Sensor:
    """The GS-12 as the CM-510 reads it (``docs/simulation.md``, *The GS-12*): ``centre_counts``
    (the reading at rest), ``deg_s_per_count`` (the scale), ``range_deg_s`` (the rate beyond which
    the output is held), ``adc_max`` (the ADC's top count), ``noise_counts`` (σ of the reading's
    noise, counts), ``scale_spread`` (the scale's spread a randomised run draws, a share),
    ``fb_sign`` and ``rl_sign`` (how the counts follow the trunk's rate about its left and front
    axes: X = centre + fb_sign·ω_left/scale, Y = centre + rl_sign·ω_front/scale)."""

    centre_counts: float = 250.0
    deg_s_per_count: float = 300.0 / 205.0
    range_deg_s: float = 300.0
    adc_max: int = 1023
    noise_counts: float = 1.0
    scale_spread: float = 0.01
    fb_sign: int = -1
    rl_sign: int = 1


@dataclass(frozen=True)
class Calibration:
    """The task's start-up calibration: ``readings`` readings ``spacing_s`` apart, averaged (whole
    counts, the remainder dropped); a centre outside ``accept`` means no gyro."""

    readings: int = 10
    spacing_s: float = 0.128
    accept: tuple[float, float] = (230.0, 270.0)


@dataclass(frozen=True)
class Term:
    """A value the task computes: ``round(g_axis · num / den)`` position units."""

    name: str
    axis: str
    num: float
    den: float = 1.0

    @property
    def gain(self) -> float:
        return self.num / self.den

    def gain_text(self) -> str | float:
        if float(self.num).is_integer() and float(self.den).is_integer() and self.den != 1:
            return f"{int(self.num)}/{int(self.den)}"
        return self.gain


@dataclass(frozen=True)
class Joint:
    """A joint's offset: ``times`` × the term ``term`` (position units)."""

    id: int
    term: str
    times: float


@dataclass(frozen=True)
class Balance:
    """A rate-feedback balance as a task program runs it: its ``terms`` and ``joints``, the
    callback's ``interval_s``, the reading's low-pass ``filter_alpha`` (y ← y + α(g − y) each
    callback; 1: none), the terms' ``rounding``, the ``sensor`` and its ``calibration``;
    ``pages``: the page ranges ``((first, last), …)`` the task balances (its ``UseGyro`` true;
    on other pages it writes no offset), ``None`` every page."""

    name: str
    terms: tuple[Term, ...]
    joints: tuple[Joint, ...]
    interval_s: float = 0.010
    filter_alpha: float = 1.0
    rounding: str = "truncate"
    source: str = ""
    sensor: Sensor = field(default_factory=Sensor)
    calibration: Calibration = field(default_factory=Calibration)
    pages: tuple[tuple[int, int], ...] | None = None

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(j.id for j in self.joints)

    def balances(self, page) -> np.ndarray:
        """Whether the task balances on page(s) ``page`` (an array of page numbers)."""
        page = np.asarray(page)
        if self.pages is None:
            return np.ones(page.shape, bool)
        return np.logical_or.reduce([(page >= a) & (page <= b) for a, b in self.pages] + [np.zeros(page.shape, bool)])

    def matrix(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(axis index (T,), gain (T,) as num/den pairs (T, 2), times (J, T))``: the terms'
        axes and gains and each joint's factor per term."""
        names = [t.name for t in self.terms]
        axis = np.array([AXES.index(t.axis) for t in self.terms])
        gain = np.array([[t.num, t.den] for t in self.terms], dtype=np.float64)
        times = np.zeros((len(self.joints), len(self.terms)))
        for i, j in enumerate(self.joints):
            times[i, names.index(j.term)] = j.times
        return axis, gain, times


def _stock() -> Balance:
    src = (
        "the Premium's task program as an open re-implementation of the CM-510 firmware states it "
        "(teguhedip/bioloidccontrol, adc.c, adc_processSensorData: 'as per Robotis Task files'); the "
        "callback's interval is that firmware's gyro interval (GYRO_READ_INTERVAL 10 ms): ROBOTIS' is unpublished"
    )
    return Balance(
        "stock",
        (Term("knee", "fb", 4.0, 54.0), Term("hip_roll", "rl", 4.0, 40.0)),
        (
            Joint(13, "knee", 1),
            Joint(14, "knee", -1),
            Joint(15, "knee", 3),
            Joint(16, "knee", -3),
            Joint(9, "hip_roll", 1),
            Joint(10, "hip_roll", 1),
            Joint(17, "hip_roll", -2),
            Joint(18, "hip_roll", -2),
        ),
        source=src,
    )


#: the stock balance of the Premium's task (the module's docstring)
STOCK = _stock()


# -- the sensor -----------------------------------------------------------------------------------
def output_range(sensor: Sensor = Sensor()) -> tuple[float, float]:
    """The sensor's output span in counts: its reading at ∓``range_deg_s`` (45…455 for the
    GS-12: the e-manual's output table), where the output is held."""
    half = sensor.range_deg_s / sensor.deg_s_per_count
    return sensor.centre_counts - half, sensor.centre_counts + half


def rate_counts(rate_deg_s, sensor: Sensor = Sensor(), scale: float = 1.0) -> np.ndarray:
    """The two axes' ideal readings ``(..., 2)`` (counts, neither rounded nor held) for the
    trunk's rate ``rate_deg_s`` ``(..., 2)`` = (about its left axis, about its front axis) in
    °/s; ``scale`` multiplies the sensitivity (a randomised run's spread)."""
    r = np.asarray(rate_deg_s, dtype=np.float64)
    signs = np.array([sensor.fb_sign, sensor.rl_sign], dtype=np.float64)
    return sensor.centre_counts + signs * r * (scale / sensor.deg_s_per_count)


def counts(rate_deg_s, sensor: Sensor = Sensor(), noise=None, scale: float = 1.0) -> np.ndarray:
    """What the ADC reads, ``(..., 2)`` whole counts (X, Y), for the trunk's rate ``rate_deg_s``
    ``(..., 2)`` (°/s about its left and front axes, :func:`rate_counts`) with ``noise``
    ``(..., 2)`` counts added (``None``: none): held in the sensor's output span
    (:func:`output_range`), rounded to whole counts and held in the ADC's 0…``adc_max``."""
    v = rate_counts(rate_deg_s, sensor, scale)
    if noise is not None:
        v = v + noise
    lo, hi = output_range(sensor)
    return np.clip(np.rint(np.clip(v, lo, hi)), 0, sensor.adc_max).astype(np.int64)


def calibrate(readings, cal: Calibration = Calibration()) -> tuple[np.ndarray, bool]:
    """The task's centres from its start-up ``readings`` ``(N, 2)`` (whole counts): their mean with
    the remainder dropped, and whether both lie within ``cal.accept`` (else: no gyro)."""
    r = np.asarray(readings, dtype=np.int64)
    centre = np.sum(r, axis=0) // len(r)
    lo, hi = cal.accept
    return centre, bool(np.all((centre >= lo) & (centre <= hi)))


# -- the balance ----------------------------------------------------------------------------------
def term_values(g, balance: Balance) -> np.ndarray:
    """The terms ``(..., T)`` (position units, whole) of the readings less their centres ``g``
    ``(..., 2)`` (counts, fb and rl; filtered or not), rounded as ``balance.rounding`` says
    (``truncate``: toward zero, as the task's integer division)."""
    axis, gain, _ = balance.matrix()
    g = np.asarray(g, dtype=np.float64)
    v = g[..., axis] * gain[:, 0] / gain[:, 1]
    if balance.rounding == "truncate":
        return np.trunc(v)
    return np.rint(v)


def offsets(g, balance: Balance) -> np.ndarray:
    """Each joint's offset ``(..., J)`` (position units, ``balance.ids`` order) for the readings
    less their centres ``g`` ``(..., 2)``: a term times the joint's factor."""
    _, _, times = balance.matrix()
    return term_values(g, balance) @ times.T


def seconds_per_deg_s(balance: Balance) -> dict[int, float]:
    """Each joint's offset per body rate: degrees of offset per °/s (= seconds), the gain in
    physical terms (truncation aside)."""
    _, gain, times = balance.matrix()
    per_count = times @ (gain[:, 0] / gain[:, 1])  # units per count
    s = balance.sensor
    return {j.id: float(per_count[i] * UNIT_DEG / s.deg_s_per_count) for i, j in enumerate(balance.joints)}


# -- the stock shape with other gains (walk tune --tune-gyro) -------------------------------------
#: the knobs ``walk tune --tune-gyro`` searches: the stock task's divisors and factors, whole
#: numbers as the task holds them (knee = 4·g_fb/knee_div, ankle pitch = ankle_pitch_times × knee,
#: hip roll = 4·g_rl/hip_roll_div, ankle roll = −ankle_roll_times × hip roll), with the stock values
#: and the bounds searched (a third to three times the stock gains; the factors from none)
GAIN_KNOBS = {
    "gyro_knee_div": (54, 18, 162),
    "gyro_ankle_pitch_times": (3, 0, 6),
    "gyro_hip_roll_div": (40, 13, 120),
    "gyro_ankle_roll_times": (2, 0, 5),
}


def stock_shape(values: dict[str, Any], base: Balance = STOCK) -> Balance:
    """``base`` (the stock task's shape) with the divisors and factors of ``values``
    (:data:`GAIN_KNOBS`; those it leaves out keep ``base``'s)."""
    now = shape_of(base)
    if now is None:
        raise UsageError(f"{base.name!r} is not the stock task's shape (knee/ankle pitch, hip roll/ankle roll)")
    v = {**now, **{k: int(values[k]) for k in GAIN_KNOBS if k in values}}
    for k, (_, lo, hi) in GAIN_KNOBS.items():
        if not lo <= v[k] <= hi:
            raise UsageError(f"{v[k]} must be a whole number in {lo}…{hi}", where=k)
    a, r = v["gyro_ankle_pitch_times"], v["gyro_ankle_roll_times"]
    terms = (
        Term("knee", "fb", 4.0, float(v["gyro_knee_div"])),
        Term("hip_roll", "rl", 4.0, float(v["gyro_hip_roll_div"])),
    )
    joints = (
        Joint(13, "knee", 1),
        Joint(14, "knee", -1),
        Joint(15, "knee", a),
        Joint(16, "knee", -a),
        Joint(9, "hip_roll", 1),
        Joint(10, "hip_roll", 1),
        Joint(17, "hip_roll", -r),
        Joint(18, "hip_roll", -r),
    )
    same = v == shape_of(STOCK)
    name = "stock" if same and base.name == "stock" else f"{base.name}, tuned"
    return replace(base, name=name, terms=terms, joints=joints)


def shape_of(b: Balance) -> dict[str, int] | None:
    """The :data:`GAIN_KNOBS` of ``b`` when it has the stock task's shape (two terms 4·g/divisor,
    knee and ankle pitch on fb with the stock signs, hip roll and ankle roll on rl), else ``None``."""
    terms = {t.name: t for t in b.terms}
    if set(terms) != {"knee", "hip_roll"} or terms["knee"].axis != "fb" or terms["hip_roll"].axis != "rl":
        return None
    if terms["knee"].num != 4 or terms["hip_roll"].num != 4:
        return None
    if not (float(terms["knee"].den).is_integer() and float(terms["hip_roll"].den).is_integer()):
        return None
    js = {j.id: j for j in b.joints}
    if set(js) != set(BALANCE_IDS):
        return None
    a, r = js[15].times, -js[17].times
    want = {13: ("knee", 1), 14: ("knee", -1), 15: ("knee", a), 16: ("knee", -a)}
    want |= {9: ("hip_roll", 1), 10: ("hip_roll", 1), 17: ("hip_roll", -r), 18: ("hip_roll", -r)}
    if not (float(a).is_integer() and float(r).is_integer()):
        return None
    if any((js[i].term, js[i].times) != w for i, w in want.items()):
        return None
    return {
        "gyro_knee_div": int(terms["knee"].den),
        "gyro_ankle_pitch_times": int(a),
        "gyro_hip_roll_div": int(terms["hip_roll"].den),
        "gyro_ankle_roll_times": int(r),
    }


def task_lines(b: Balance) -> list[str]:
    """What a task program's callback computes for ``b``, in words an owner types (the stock
    task's variables): one line a term, then one a joint."""
    out = [f"{t.name} = g_{t.axis} × {t.gain_text()} ({b.rounding} to whole units)" for t in b.terms]
    for j in sorted(b.joints, key=lambda j: j.id):
        times = int(j.times) if float(j.times).is_integer() else j.times
        out.append(f"joint offset {j.id} = {times} × {j.term}")
    if b.pages is not None:
        spans = ", ".join(f"{a}–{z}" if a != z else str(a) for a, z in b.pages)
        out.append(f"UseGyro true on pages {spans}, false on the others")
    return out


# -- the file -------------------------------------------------------------------------------------
def _where(where: str | None, name: str) -> str:
    return f"{where}: {name}" if where else name


def _number(v: Any, what: str, where: str | None, lo: float, hi: float, whole: bool = False) -> float:
    if isinstance(v, int) and not isinstance(v, bool) and not lo <= v <= hi:  # (a huge int overflows a float)
        raise UsageError(f"{v!r} must be a number in [{lo:g}, {hi:g}]", where=_where(where, what))
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise UsageError(f"{v!r} must be a number in [{lo:g}, {hi:g}]", where=_where(where, what))
    if whole and float(v) != int(v):
        raise UsageError(f"{v!r} must be a whole number", where=_where(where, what))
    return float(v)


def _gain(v: Any, where: str) -> tuple[float, float]:
    """A term's gain (units a count): a number, or a fraction ``"p/q"`` kept as its two whole
    numbers (so that the task's integer division is exact), within ±100."""
    if isinstance(v, str):
        try:
            f = Fraction(v.replace(" ", ""))
        except (ValueError, ZeroDivisionError, OverflowError):
            raise UsageError(f"gain {v!r} must be a number or a fraction p/q", where=where) from None
        if abs(f) > 100:
            raise UsageError(f"gain {v!r} must be within ±100 units a count", where=where)
        num, _, den = v.replace(" ", "").partition("/")
        try:
            pair = (int(num), int(den or 1))
        except ValueError:
            pair = (0, 0)
        if pair[1] and max(abs(pair[0]), abs(pair[1])) <= 10**6:
            return float(pair[0]), float(pair[1])
        return float(f), 1.0
    return _number(v, "gain", where, -100.0, 100.0), 1.0


def _overrides(cls, obj: Any, where: str, bounds: dict[str, tuple[float, float, bool]]):
    if not isinstance(obj, dict):
        raise UsageError("must be an object", where=where)
    known = {f.name for f in fields(cls)}
    out: dict[str, Any] = {}
    for k, v in obj.items():
        if k not in known:
            raise UsageError(f"unknown key {k!r}; known: {', '.join(sorted(known))}", where=where)
        if k == "accept":
            if not (isinstance(v, list) and len(v) == 2):
                raise UsageError("accept must be [low, high] counts", where=_where(where, k))
            lo, hi = (_number(x, k, where, 0, 1023) for x in v)
            if lo > hi:
                raise UsageError(f"accept {v!r}: low above high", where=_where(where, k))
            out[k] = (lo, hi)
            continue
        lo, hi, whole = bounds[k]
        x = _number(v, k, where, lo, hi, whole)
        if k in ("fb_sign", "rl_sign"):
            if x not in (-1.0, 1.0):
                raise UsageError(f"{v!r} must be 1 or -1", where=_where(where, k))
        out[k] = int(x) if whole else x
    return replace(cls(), **out)


_SENSOR_BOUNDS = {
    "centre_counts": (0.0, 1023.0, False),
    "deg_s_per_count": (0.1, 10.0, False),
    "range_deg_s": (1.0, 5000.0, False),
    "adc_max": (1.0, 65535.0, True),
    "noise_counts": (0.0, 100.0, False),
    "scale_spread": (0.0, 0.5, False),
    "fb_sign": (-1.0, 1.0, True),
    "rl_sign": (-1.0, 1.0, True),
}
_CAL_BOUNDS = {"readings": (1.0, 1000.0, True), "spacing_s": (0.0, 10.0, False)}


def from_dict(obj: Any, where: str | None = None) -> Balance:
    """A :class:`Balance` from a gyro file's object (the module's docstring), or from a ``walk
    tune`` parameters file's ``gyro`` object; anything unknown, out of bounds or inconsistent is
    one :class:`~bioloidctl.errors.UsageError` naming the file and the key."""
    if isinstance(obj, dict) and "params" in obj and "format" not in obj:
        if not isinstance(obj.get("gyro"), dict):
            raise UsageError("a walk parameters file without a gyro entry (walk tune --gyro writes one)", where=where)
        obj = obj["gyro"]
    if not isinstance(obj, dict):
        raise UsageError("a gyro file holds a JSON object", where=where)
    known = {"format", "version", "name", "source", "interval_s", "filter_alpha", "rounding"}
    known |= {"terms", "joints", "sensor", "calibration", "pages", "task_program", "seconds_per_deg_s"}
    extra = sorted(set(obj) - known)
    if extra:
        raise UsageError(f"unknown key {extra[0]!r}; known: {', '.join(sorted(known))}", where=where)
    if obj.get("format", FORMAT) != FORMAT:
        raise UsageError(f"format {obj.get('format')!r} is not {FORMAT!r}", where=where)
    if obj.get("version", VERSION) != VERSION:
        raise UsageError(f"version {obj.get('version')!r}: this bioloidctl reads version {VERSION}", where=where)
    name = obj.get("name", where or "a gyro file")
    source = obj.get("source", "")
    if not isinstance(name, str) or not isinstance(source, str):
        raise UsageError("name and source must be text", where=where)
    interval = _number(obj.get("interval_s", 0.010), "interval_s", where, MIN_INTERVAL_S, 1.0)
    alpha = _number(obj.get("filter_alpha", 1.0), "filter_alpha", where, 1e-6, 1.0)
    rounding = obj.get("rounding", "truncate")
    if rounding not in ROUNDINGS:
        raise UsageError(f"rounding {rounding!r}; use {' or '.join(ROUNDINGS)}", where=_where(where, "rounding"))
    raw_terms = obj.get("terms")
    if not isinstance(raw_terms, dict) or not raw_terms:
        raise UsageError("terms must be an object {name: {axis, gain}}", where=_where(where, "terms"))
    terms = []
    for tname, t in raw_terms.items():
        w = _where(where, f"terms.{tname}")
        if not isinstance(t, dict) or set(t) - {"axis", "gain"} or "axis" not in t or "gain" not in t:
            raise UsageError("a term is {axis: fb|rl, gain: number or p/q}", where=w)
        if t["axis"] not in AXES:
            raise UsageError(f"axis {t['axis']!r}; use fb or rl", where=w)
        num, den = _gain(t["gain"], w)
        terms.append(Term(str(tname), t["axis"], num, den))
    raw_joints = obj.get("joints")
    if not isinstance(raw_joints, dict) or not raw_joints:
        raise UsageError("joints must be an object {id: {term, times}}", where=_where(where, "joints"))
    joints = []
    for jid, j in raw_joints.items():
        w = _where(where, f"joints.{jid}")
        try:
            i = int(jid)
        except ValueError:
            raise UsageError(f"{jid!r} is not a servo id", where=w) from None
        if i not in BALANCE_IDS:
            raise UsageError(
                f"id {i}: a balance offsets the legs' hip rolls, knees and ankles ({', '.join(map(str, BALANCE_IDS))})",
                where=w,
            )
        if not isinstance(j, dict) or set(j) - {"term", "times"} or "term" not in j:
            raise UsageError("a joint is {term, times}", where=w)
        if j["term"] not in raw_terms:
            raise UsageError(f"no term {j['term']!r}", where=w)
        joints.append(Joint(i, str(j["term"]), _number(j.get("times", 1), "times", w, -20, 20)))
    seen: dict[int, str] = {}
    for jid, jt in zip(raw_joints, joints):
        if jt.id in seen:
            raise UsageError(f"id {jt.id} given twice ({seen[jt.id]!r} and {jid!r})", where=_where(where, "joints"))
        seen[jt.id] = jid
    used = {j.term for j in joints}
    for t in terms:
        if t.name not in used:
            raise UsageError(f"no joint uses the term {t.name!r}", where=_where(where, f"terms.{t.name}"))
    _check_gains(terms, joints, where)
    sensor = _overrides(Sensor, obj.get("sensor", {}), _where(where, "sensor"), _SENSOR_BOUNDS)
    cal = _overrides(Calibration, obj.get("calibration", {}), _where(where, "calibration"), _CAL_BOUNDS)
    if cal.readings != int(cal.readings):
        raise UsageError("readings must be a whole number", where=_where(where, "calibration"))
    cal = replace(cal, readings=int(cal.readings))
    pages = _pages(obj.get("pages"), _where(where, "pages"))
    b = Balance(str(name), tuple(terms), tuple(joints), interval, alpha, rounding, source, sensor, cal, pages)
    _check_derived(obj, b, where)
    return b


def max_units_per_count() -> dict[int, float]:
    """Each balance id's largest offset a count (position units, ``|times × gain|``) that ``walk
    tune --tune-gyro`` may reach (:data:`GAIN_KNOBS`' bounds on the stock shape): what a gyro file
    may hold (ids 13/14 4/18, 15/16 6 × 4/18, 9/10 4/13, 17/18 5 × 4/13)."""
    knee = 4.0 / GAIN_KNOBS["gyro_knee_div"][1]
    roll = 4.0 / GAIN_KNOBS["gyro_hip_roll_div"][1]
    pitch_x, roll_x = GAIN_KNOBS["gyro_ankle_pitch_times"][2], GAIN_KNOBS["gyro_ankle_roll_times"][2]
    out = {13: knee, 14: knee, 15: pitch_x * knee, 16: pitch_x * knee, 9: roll, 10: roll}
    return out | {17: roll_x * roll, 18: roll_x * roll}


def _check_gains(terms: list[Term], joints: list[Joint], where: str | None) -> None:
    """Each joint's gain (``times`` × its term's, units a count) within what ``walk tune
    --tune-gyro`` may reach (:func:`max_units_per_count`)."""
    gains = {t.name: t.gain for t in terms}
    bound = max_units_per_count()
    for j in joints:
        g = j.times * gains[j.term]
        if not math.isfinite(g) or abs(g) > bound[j.id] + 1e-9:
            raise UsageError(
                f"id {j.id}'s gain {j.times:g} × {gains[j.term]:.6g} = {g:.6g} units a count is beyond "
                f"±{bound[j.id]:.4g} (the most walk tune --tune-gyro searches for it)",
                where=_where(where, f"joints.{j.id}"),
            )


def _check_derived(obj: dict[str, Any], b: Balance, where: str | None) -> None:
    """``task_program`` and ``seconds_per_deg_s``, when a file holds them, must say what its terms
    and joints do (:func:`task_lines`, :func:`seconds_per_deg_s`): a file that says one thing
    while its gains do another is refused (edit the gains, and drop or rewrite these two)."""
    if "task_program" in obj and obj["task_program"] != task_lines(b):
        want = task_lines(b)
        got = obj["task_program"]
        if not isinstance(got, list) or not all(isinstance(x, str) for x in got):
            raise UsageError("task_program must be a list of lines", where=_where(where, "task_program"))
        diff = next((i for i, (x, y) in enumerate(zip(got, want)) if x != y), min(len(got), len(want)))
        said = repr(got[diff]) if diff < len(got) else "nothing"
        raise UsageError(
            f"line {diff + 1} says {said} but the terms and joints make it {want[diff]!r}"
            if diff < len(want)
            else f"line {diff + 1} says {said}: the terms and joints make {len(want)} lines",
            where=_where(where, "task_program"),
        )
    if "seconds_per_deg_s" in obj:
        got = obj["seconds_per_deg_s"]
        want = {str(k): round(v, 5) for k, v in seconds_per_deg_s(b).items()}
        if not isinstance(got, dict) or set(got) != set(want):
            raise UsageError(f"must name the joints' ids ({', '.join(want)})", where=_where(where, "seconds_per_deg_s"))
        for k, v in want.items():
            x = got[k]
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not abs(x - v) <= 1e-5:
                raise UsageError(
                    f"id {k}: {x!r} but the terms and joints make {v}", where=_where(where, "seconds_per_deg_s")
                )


def _pages(v: Any, where: str) -> tuple[tuple[int, int], ...] | None:
    """``pages``: ``null`` (every page) or a list of page numbers and ``[first, last]`` ranges."""
    if v is None:
        return None
    if not isinstance(v, list):
        raise UsageError("pages must be a list of pages and [first, last] ranges", where=where)
    out = []
    for x in v:
        pair = x if isinstance(x, list) else [x, x]
        if len(pair) != 2 or any(isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 255 for n in pair):
            raise UsageError(f"{x!r} must be a page 0…255 or a range [first, last]", where=where)
        if pair[0] > pair[1]:
            raise UsageError(f"{x!r}: first above last", where=where)
        out.append((pair[0], pair[1]))
    return tuple(out)


def to_dict(b: Balance) -> dict[str, Any]:
    """The JSON object of ``b`` (what :func:`from_dict` reads back), with ``task_program`` (what
    to type: :func:`task_lines`) and ``seconds_per_deg_s`` (the gains in physical terms) beside."""
    s0, c0 = Sensor(), Calibration()
    sensor = {f.name: getattr(b.sensor, f.name) for f in fields(Sensor)}
    sensor = {k: v for k, v in sensor.items() if v != getattr(s0, k)}
    cal = {f.name: getattr(b.calibration, f.name) for f in fields(Calibration)}
    cal = {k: (list(v) if isinstance(v, tuple) else v) for k, v in cal.items() if v != getattr(c0, k)}
    out: dict[str, Any] = {"format": FORMAT, "version": VERSION, "name": b.name}
    if b.source:
        out["source"] = b.source
    out |= {"interval_s": b.interval_s, "filter_alpha": b.filter_alpha, "rounding": b.rounding}
    out["terms"] = {t.name: {"axis": t.axis, "gain": t.gain_text()} for t in b.terms}
    out["joints"] = {
        str(j.id): {"term": j.term, "times": int(j.times) if float(j.times).is_integer() else j.times} for j in b.joints
    }
    if sensor:
        out["sensor"] = sensor
    if cal:
        out["calibration"] = cal
    if b.pages is not None:
        out["pages"] = [[a, z] if a != z else a for a, z in b.pages]
    out["task_program"] = task_lines(b)
    out["seconds_per_deg_s"] = {str(k): round(v, 5) for k, v in seconds_per_deg_s(b).items()}
    return out


def dumps(b: Balance) -> str:
    return json.dumps(to_dict(b), indent=1, ensure_ascii=False) + "\n"


def loads(text: str, where: str | None = None) -> Balance:
    try:
        obj = json.loads(text, object_pairs_hook=unique_keys(UsageError, where))
    except json.JSONDecodeError as exc:
        raise UsageError(f"not JSON: {exc.msg} at line {exc.lineno}", where=where) from None
    except RecursionError:
        raise UsageError("not a gyro file: nested too deep", where=where) from None
    except ValueError:  # an integer too long to convert (Python's 4300-digit limit)
        raise UsageError("not a gyro file: a number too long to read", where=where) from None
    return from_dict(obj, where)


def load(path: str, read=None) -> Balance:
    """The gyro file at ``path`` (one line naming the file and what is wrong, if anything);
    ``read(path) -> bytes`` reads it (the CLI's: a regular file within a cap,
    :func:`bioloidctl.fileio.read_input`), else a plain read of at most :data:`MAX_FILE_BYTES`."""
    try:
        if read is not None:
            data = read(path)
        else:
            with open(path, "rb") as fh:
                data = fh.read(MAX_FILE_BYTES + 1)
            if len(data) > MAX_FILE_BYTES:
                raise UsageError(f"over the {MAX_FILE_BYTES}-byte limit of a gyro file", where=str(path))
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError("not a text file", where=str(path)) from None
    except IsADirectoryError:
        raise UsageError("is a folder, not a gyro file", where=str(path)) from None
    except OSError as exc:
        raise UsageError(f"cannot read it: {exc.strerror or exc}", where=str(path)) from None
    return loads(text, str(path))


#: the largest gyro file read (bytes): a balance is a few kB
MAX_FILE_BYTES = 1 << 20


def resolve(spec: str | None, where: str = "--gyro", allow_off: bool = True, read=None) -> Balance | None:
    """The balance ``--gyro SPEC`` names: ``off`` (none: the pages as they are; ``None``),
    ``stock`` (:data:`STOCK`) or a file (:func:`load`, read with ``read``)."""
    s = "off" if spec is None else str(spec).strip()
    if s.lower() == "off":
        if not allow_off:
            raise UsageError("use stock or a gyro file", where=where)
        return None
    if s.lower() == "stock":
        return STOCK
    import os

    if not s or not os.path.exists(s):
        raise UsageError(f"{s!r} is neither off, stock nor a gyro file", where=where)
    try:
        return load(s, read)
    except BioloidError as exc:
        raise UsageError(exc.message, where=f"{where} {exc.where or s}") from None


__all__ = [
    "AXES",
    "BALANCE_IDS",
    "FORMAT",
    "GAIN_KNOBS",
    "STOCK",
    "UNIT_DEG",
    "Balance",
    "Calibration",
    "Joint",
    "Sensor",
    "Term",
    "calibrate",
    "counts",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "max_units_per_count",
    "offsets",
    "output_range",
    "rate_counts",
    "resolve",
    "seconds_per_deg_s",
    "shape_of",
    "stock_shape",
    "task_lines",
    "term_values",
    "to_dict",
]
