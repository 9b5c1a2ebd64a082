"""What ``bioloidctl sim`` runs: a pose held, or a page played (with its linked pages), as a job
that any engine (this process or Dask) can run, and the files a run can write."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SimulationError, SimulationLimitError
from ..fileio import StagedDir, write_atomic
from ..model import pose as posemod
from ..model.robot import Robot
from ..motion import playback
from ..motion.mtn import Motion
from ..rounding import clean
from .run import CONTROL_DT_S, SimResult
from .verdict import judge

#: a lying start settles this long before the motion starts (s)
SETTLE_S = 0.5


@dataclass(frozen=True)
class Job:
    """One simulation: ``target_deg (K, n)`` and ``slope (K, n)`` per controller tick, a
    ``start`` placement and a label (``file``, ``page``, ``name``, ``pages`` for a motion)."""

    target_deg: np.ndarray
    slope: np.ndarray
    start: str
    label: dict[str, Any]
    #: a motion's key frames ``(S, n)`` (degrees; ids the file does not enable at their start
    #: value): what the page commands, checked against the limits instead of every tick, since
    #: ROBOTIS' player may swing a joint past a key frame between two of them
    keys_deg: np.ndarray | None = None
    #: ``(K,)``: the ticks on which a page plays, when the controller's player writes the goals (a
    #: task's joint offsets reach the servos only then: :mod:`.balance`); ``None``: every tick
    playing: np.ndarray | None = None
    #: ``(K,)``: the page each tick plays (0 after the pages); ``None``: no page (a pose)
    page_of: np.ndarray | None = None


def start_for(name: str) -> str:
    """The placement a page's name implies: a get-up page starts lying on its front (``F``) or
    back (``B``); every other page starts standing."""
    key = name.lower().replace(" ", "").replace("-", "").replace("_", "")
    if "getup" in key:
        return "supine" if key.startswith("b") else "prone"
    return "stand"


#: page names that hold a file's ready pose, in the order they are preferred
READY_NAMES = ("walkready", "ready", "balance", "standup", "stand")


def ready_page(m: Motion) -> int | None:
    """The page of ``m`` whose name says it holds the ready pose ("Walk Ready", "Ready",
    "Balance", …; the first such name in :data:`READY_NAMES` order), or ``None``."""
    named = {}
    for p in m.pages:
        if p.steps and p.name.strip():
            key = p.name.lower().replace(" ", "").replace("_", "").replace("-", "")
            named.setdefault(key, p.number)
    for want in READY_NAMES:
        if want in named:
            return named[want]
    return None


def start_row(robot: Robot, m: Motion, how: str, where: str | None = None) -> tuple[np.ndarray | None, str]:
    """The 26 positions a page starts from and what they are: ``auto`` the file's ready page's
    last key frame (:func:`ready_page`), else the model's init pose; ``first`` none (the page
    starts in its own first key frame, cold); a page number (its last key frame); ``init`` or
    ``zero`` (the model's named pose)."""
    how = str(how).strip().lower()
    if how == "first":
        return None, "first"
    if how == "auto":
        k = ready_page(m)
        if k is not None:
            return np.asarray(m.page(k).steps[-1].positions, dtype=np.float64), f"page {k}"
        how = "init"
    if how.isdigit():
        k = int(how)
        if k not in {p.number for p in m.pages} or not m.page(k).steps:
            raise SimulationError(f"--from {k}: no page {k} with steps", where=where)
        return np.asarray(m.page(k).steps[-1].positions, dtype=np.float64), f"page {k}"
    if how in posemod.NAMED_POSES:
        from ..ax12 import position_from_deg

        q = posemod.named_pose(robot, how)
        row = np.full(26, 512.0)
        for j, mid in enumerate(robot.motor_ids):
            if mid < 26:
                row[mid] = float(position_from_deg(q[j]))
        return row, how
    raise SimulationError(f"--from {how!r}: use auto, first, a page number, init or zero", where=where)


def pose_job(robot: Robot, q_deg: np.ndarray, seconds: float, start: str = "stand") -> Job:
    """Hold pose ``q_deg`` (``(n,)``, degrees) for ``seconds``: as the gyro tutorial's balance
    page plays it (a page of that pose, looping: a task's offsets apply throughout)."""
    K = max(1, round(seconds / CONTROL_DT_S))
    q = np.tile(np.asarray(q_deg, dtype=np.float64), (K, 1))
    return Job(q, np.full_like(q, 32.0), start, {"seconds": seconds}, playing=np.ones(K, bool))


def motion_job(
    robot: Robot,
    m: Motion,
    page: int,
    loops: int = 1,
    take_exit: bool = True,
    hold_s: float = 1.0,
    start: str = "auto",
    source: str | None = None,
    from_: str = "auto",
) -> Job:
    """Play ``page`` of ``m`` and its linked pages (a loop ``loops`` times, then the exit page)
    with the controller's step interpolation, then hold the last pose ``hold_s``. The robot
    starts in the pose ``from_`` names (:func:`start_row`: by default the file's ready pose),
    standing, or lying for a get-up (as it lies after a fall from that pose), and the first step
    moves from there in its own time, as the firmware moves from the present pose. Ids the file
    does not enable are never driven: they hold the start pose."""
    m.page(page)  # "no page N" before anything else
    pages = playback.sequence_loops(m, page, loops, take_exit)
    if not any(p.steps for p in pages):
        raise SimulationError(f"page {page} has no steps", where=source)
    name = m.page(page).name
    placement = start_for(name) if start == "auto" else start
    begin, began = start_row(robot, m, from_, source)
    segs = playback.schedule(pages, start=begin, enable=m.enable)
    _, pos, pg, _ = playback.sample(segs, 1.0 / CONTROL_DT_S)
    q = playback.model_angles(robot.motor_ids, pos)
    slope = playback.page_slopes(m, robot.motor_ids, pg)
    extra = max(0, round(hold_s / CONTROL_DT_S))
    playing = np.concatenate([np.ones(len(q), bool), np.zeros(extra, bool)])  # the hold: the player has stopped
    page_of = np.concatenate([np.asarray(pg, dtype=np.int64), np.zeros(extra, np.int64)])
    if extra:
        q = np.vstack([q, np.tile(q[-1], (extra, 1))])
        slope = np.vstack([slope, np.tile(slope[-1], (extra, 1))])
    label = {"file": source, "page": page, "name": name, "pages": [p.number for p in pages], "from": began}
    keys = playback.model_angles(
        robot.motor_ids, np.array([st.positions for p in pages for st in p.steps], dtype=float)
    )
    off = [j for j, mid in enumerate(robot.motor_ids) if mid < len(m.enable) and not m.enable[mid]]
    keys[:, off] = q[0, off]
    return Job(q, slope, placement, label, keys, playing, page_of)


def interpolation_passes(robot: Robot, job: Job) -> tuple[int, float]:
    """``(ticks, largest excess °)`` where the played targets pass the limits though the job's
    key frames do not (the player's swing between key frames); ``(0, 0.0)`` when none do."""
    v = posemod.limit_violations(robot, job.target_deg)
    return len(v), max((x.excess_deg for x in v), default=0.0)


def check_limits(robot: Robot, job: Job) -> None:
    """Refuse a job whose poses pass the joint limits (one line naming the first, before
    simulating): the simulated joints would stop at them, which is not what the page says. A
    motion is judged by its start pose and key frames (what the file commands)."""
    if job.keys_deg is not None:
        v = posemod.limit_violations(robot, job.target_deg[:1])
        if not v:
            v = posemod.limit_violations(robot, job.keys_deg)
            if v:
                k = v[0]
                raise SimulationLimitError(
                    f"key frame {k.index + 1} of the pages played is out of limits: {k.message()}; "
                    "--force simulates it anyway"
                )
            return
    else:
        v = posemod.limit_violations(robot, job.target_deg)
    if v:
        t = v[0].index * CONTROL_DT_S
        when = "the start pose" if v[0].index == 0 else f"the pose at t = {t:.3f} s"
        more = f" ({len(v) - 1} more joint samples)" if len(v) > 1 else ""
        raise SimulationLimitError(f"{when} is out of limits: {v[0].message()}{more}; --force simulates it anyway")


def run(robot: Robot, job: Job, sm=None, force: bool = False, perturb=None, drive=None, balance=None) -> SimResult:
    """Run ``job`` on ``sm`` (or a model built for ``robot`` with the servos of ``drive``,
    :class:`~bioloidctl.actuator.Drive`). ``force``: simulate a start pose beyond the joint limits
    (the simulated joints then stop at their limits); ``perturb``: the physics of a randomised run
    (:mod:`.randomize`); ``balance``: the task's balance (:class:`~bioloidctl.gyro.Balance`, its
    offsets while the job's pages play; ``None``: none)."""
    from . import build
    from .run import simulate

    if not force:
        check_limits(robot, job)
    sm = sm if sm is not None else build(robot, drive)
    settle = SETTLE_S if job.start != "stand" else 0.0
    res = simulate(
        sm,
        job.target_deg,
        job.start,
        settle,
        slope=job.slope,
        perturb=perturb,
        balance=balance,
        playing=job.playing,
        page_of=job.page_of,
    )
    res.report = {**job.label, **res.report}
    res.report.update(judge(res.report))  # outcome and verdict: what the run means for the robot
    return res


def report_of(robot: Robot, job: Job, force: bool = False, perturb=None, drive=None, balance=None) -> dict[str, Any]:
    """The report alone (what an engine sends back)."""
    return run(robot, job, force=force, perturb=perturb, drive=drive, balance=balance).report


def randomized(
    robot: Robot,
    job: Job,
    runs: int,
    seed: int,
    push_mps: float,
    force: bool,
    mapper=None,
    drive=None,
    sm=None,
    balance=None,
) -> dict:
    """``runs`` runs of ``job`` under randomised physics (:func:`.randomize.draw`, seeded by
    ``seed``: the same seed, the same runs) with the servos of ``drive`` (or of ``sm``, a model
    already built) and the task's ``balance`` (each run draws the gyro's noise, its sensitivity
    within its spread and the callback's phase) → :func:`.randomize.spread` with the seed and the
    ranges. ``mapper(fn(i, _), plan)`` runs them (an engine); default: here, one after another."""
    from . import build
    from .randomize import draw, spread

    sm = sm if sm is not None else build(robot, drive)
    n_bodies = sm.model.nbody - 1
    duration = len(job.target_deg) * CONTROL_DT_S
    rng = np.random.default_rng(seed)
    perturbs = [draw(rng, n_bodies, push_mps, duration, sm.drive) for _ in range(runs)]
    if force is False:
        check_limits(robot, job)

    def one(i: int, _unused: int = 0) -> dict[str, Any]:
        try:
            rep = run(robot, job, sm, True, perturbs[i], balance=balance).report
        except SimulationError as exc:
            return {"error": str(exc)}
        out = {k: rep[k] for k in ("fell", "outcome", "travel_mm", "turn_deg", "max_tilt_deg", "supply_v", "lag_deg")}
        out["beyond_limits"] = rep.get("balance", {}).get("beyond_limits", {})
        return out

    plan = [(i, 0) for i in range(runs)]
    reports = list(mapper(one, plan)) if mapper is not None else [one(i) for i in range(runs)]
    out = spread(reports)
    out["seed"] = seed
    out["supply_drawn"] = not sm.drive.supply_fixed
    out["balance"] = "off" if balance is None else balance.name
    if balance is not None:  # the runs whose offsets took a goal beyond the joint limits, and the worst
        past = [r.get("beyond_limits") or {} for r in reports if "error" not in r]
        worst = [v["worst_deg"] for p in past for v in p.values()]
        out["beyond_limits_runs"] = sum(bool(p) for p in past)
        out["beyond_limits_worst_deg"] = max(worst) if worst else None
    if push_mps:
        out["push_mps"] = push_mps
    return out


# -- files --------------------------------------------------------------------------------------
def write_outputs(robot: Robot, res: SimResult, out_dir: str | os.PathLike[str], stem: str = "sim") -> list[str]:
    """``<stem>.json`` (the report), ``<stem>.jsonl`` (the trajectory), ``<stem>.png`` (tilt,
    pelvis height and ZMP margin over time) and ``<stem>.glb`` (what the physics did, root
    motion included) in ``out_dir``."""
    final = Path(out_dir)
    names = [f"{stem}.{ext}" for ext in ("json", "jsonl", "png", "glb")]
    with StagedDir(final) as d:  # the four files appear together, or none does
        paths = [d / n for n in names]
        # the numbers by the one rule (12 significant digits, no -0.0), as every command writes them
        write_atomic(paths[0], (json.dumps(clean(res.report), indent=1) + "\n").encode())
        write_atomic(paths[1], "".join(json.dumps(clean(r)) + "\n" for r in res.records()).encode())
        plot(res, paths[2])
        animation(robot, res, paths[3])
    return [str(final / n) for n in names]


def plot(res: SimResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = res.t_s
    ax[0].plot(t, res.tilt_deg, color="tab:red")
    ax[0].axhline(60.0, color="grey", lw=0.8, ls="--")
    ax[0].set_ylabel("torso tilt °")
    ax[1].plot(t, res.pelvis_mm[:, 2], color="tab:blue")
    ax[1].set_ylabel("pelvis height mm")
    ax[2].plot(t, res.zmp_margin_mm, color="tab:green", lw=0.8)
    ax[2].axhline(0.0, color="grey", lw=0.8)
    ax[2].set_ylabel("ZMP margin mm")
    ax[2].set_xlabel("time s")
    fa = res.report.get("fell_at_s")
    if res.report.get("fell") and fa is not None:
        for a in ax:
            a.axvline(fa, color="black", lw=1.0, ls=":")
    title = res.report.get("name") or "pose"
    fig.suptitle(
        f"simulation: {title} — {res.report.get('outcome') or ('fell' if res.report.get('fell') else 'stood')}"
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def animation(robot: Robot, res: SimResult, path: Path) -> None:
    from ..kinematics.compiled import physical
    from ..scene import compose as C
    from ..scene import gltf
    from ..scene.animate import joint_animation, with_root_motion

    tree = physical(robot).tree
    step = max(1, round(1 / 30 / CONTROL_DT_S))  # about 30 key frames a second
    k = np.arange(0, len(res.t_s), step)
    scene = C.compose(robot, tree, res.q_deg[0], markers=set())
    anim = joint_animation(scene, tree, str(res.report.get("name") or "simulation"), res.t_s[k], res.q_deg[k])
    T_g_w = res.T_world_torso[k] @ np.linalg.inv(tree.parts[0].T)
    gltf.write(scene, path, [with_root_motion(anim, scene, T_g_w)])


__all__ = [
    "Job",
    "READY_NAMES",
    "motion_job",
    "pose_job",
    "randomized",
    "ready_page",
    "report_of",
    "run",
    "start_for",
    "start_row",
    "write_outputs",
]
