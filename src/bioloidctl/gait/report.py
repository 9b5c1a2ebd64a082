"""A walk's files: the RoboPlus pages, the GLB animation with root motion, the samples, and the
report folder (plots of the ZMP against its reference inside the support polygons, the CoM and
the feet; the numbers)."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import StagedDir, write_atomic
from .walk import Walk

#: the walk pages' compliance level for the leg servos (4: slope 2**4 = 16), the one the tuning
#: run of the defaults chose (gait.walk.TUNED_BY); the arms keep the factory level 5 (docs/walk.md)
LEG_COMPLIANCE = 4
ARM_COMPLIANCE = 5


def walk_page_name(steps: int, step_length_mm: float) -> str:
    """The first page's name of a walk, within the 14 bytes a page holds: ``walk 20x58mm``
    (the step length to the millimetre; the name is a label, the parameters are in the report)."""
    for name in (f"walk {steps}x{step_length_mm:.0f}mm", f"walk {steps}x{step_length_mm:.0f}", f"walk {steps}"):
        if len(name.encode("ascii")) <= 14:
            return name
    return "walk"


def pages_of(w: Walk, tol_deg: float = 0.5, leg_compliance: int = LEG_COMPLIANCE, first_page: int = 1):
    """The walk as RoboPlus pages (numbered from ``first_page``, linked) and the replay's error."""
    from ..motion import keyframes

    p = w.params
    name = f"kick {w.plan.steps[0].side}" if w.kind == "kick" else walk_page_name(p.steps, p.step_length_mm)
    pages, info = keyframes.to_pages(w.t_s, w.q_deg, w.robot.motor_ids, name, tol_deg)
    comp = [ARM_COMPLIANCE] * 26
    for i in range(7, 19):
        comp[i] = leg_compliance
    from dataclasses import replace

    pages = [replace(pg, compliance=tuple(comp)) for pg in pages]
    if first_page != 1:
        pages = keyframes.renumbered(pages, first_page)
    info = {**info, "first_page": pages[0].number, "last_page": pages[-1].number}
    return pages, info


def write_mtn(
    w: Walk,
    path: str | os.PathLike[str],
    tol_deg: float = 0.5,
    leg_compliance: int = LEG_COMPLIANCE,
    first_page: int = 1,
):
    """The walk's pages as a text ``.mtn`` (or a CM-510 image when ``path`` ends in ``.bin``)."""
    from ..motion import keyframes, mtn

    pages, info = pages_of(w, tol_deg, leg_compliance, first_page)
    mtn.write(keyframes.motion_of(pages, w.robot.motor_ids), path)
    return info


def write_glb(w: Walk, path: str | os.PathLike[str], fps: float = 30.0) -> None:
    """The walk animated, the robot travelling over the ground (root motion from the pelvis)."""
    from ..kinematics.compiled import physical
    from ..scene import compose as C
    from ..scene import gltf
    from ..scene.animate import joint_animation, with_root_motion

    tree = physical(w.robot).tree
    step = max(1, round(w.params.rate_hz / fps))
    k = np.arange(0, len(w.t_s), step)
    scene = C.compose(w.robot, tree, w.q_deg[0], markers=set())
    anim = joint_animation(scene, tree, w.kind, w.t_s[k], w.q_deg[k])
    T_world_pelvis = tree.world_poses(["pelvis"], np.zeros(len(w.robot.motor_ids)))["pelvis"]
    T_g_world = w.T_ground_pelvis[k] @ np.linalg.inv(T_world_pelvis)
    gltf.write(scene, path, [with_root_motion(anim, scene, T_g_world)])


def write_report(w: Walk, out_dir: str | os.PathLike[str], tol_deg: float = 0.5) -> list[str]:
    """``report.json``, ``report.md``, ``zmp.png`` (top view), ``timeline.png``, ``walk.jsonl``,
    ``walk.mtn`` and ``walk.glb`` in ``out_dir`` (``kick.*`` for a kick)."""
    final = Path(out_dir)
    k = w.kind
    with StagedDir(final) as d:  # every file of the report appears together, or none does
        info = write_mtn(w, d / f"{k}.mtn", tol_deg)
        summary = {**w.summary, "mtn": info}
        write_atomic(d / f"{k}.jsonl", "".join(json.dumps(r) + "\n" for r in w.records()).encode())
        write_glb(w, d / f"{k}.glb")
        _top_view(w, d / "zmp.png")
        _timeline(w, d / "timeline.png")
        from ..records.plain import clean  # the numbers as the command prints them

        write_atomic(d / "report.json", (json.dumps(clean(summary), indent=1) + "\n").encode())
        write_atomic(d / "report.md", (_kick_markdown if k == "kick" else _markdown)(w, summary).encode())
    names = ("report.json", "report.md", "zmp.png", "timeline.png", f"{k}.jsonl", f"{k}.mtn", f"{k}.glb")
    return [str(final / n) for n in names]


def _markdown(w: Walk, s: dict[str, Any]) -> str:
    p = w.params
    rows = [
        ("steps (footfalls)", f"{s['steps']} ({s['footfalls']})"),
        ("commanded distance (path)", f"{s['distance_mm']:.1f} mm"),
        ("commanded displacement (straight)", f"{s['displacement_mm']:.1f} mm"),
        ("pelvis travel (x, y)", "{:.1f}, {:.1f} mm".format(*s["pelvis_travel_mm"])),
        ("speed", f"{s['speed_mm_s']:.1f} mm/s"),
        ("duration", f"{s['duration_s']:.2f} s"),
        (
            "largest ZMP error (whole body / cart-table model)",
            f"{s['zmp_max_error_mm']:.2f} / {s['zmp_model_max_error_mm']:.2f} mm",
        ),
        ("smallest ZMP margin to the support polygon", f"{s['zmp_min_margin_mm']:.1f} mm"),
        ("CoM height (preview model)", f"{s['com_height_mm']:.1f} mm"),
        ("fastest joint", f"id {s['max_joint_speed_id']}: {s['max_joint_speed_deg_s']:.0f} °/s ({_no_load(s)})"),
        ("stance foot drift", f"{s['stance_slip_mm']:.2e} mm"),
        ("preview closed loop spectral radius", f"{s['spectral_radius']:.4f}"),
        (
            "pages: key frames, replay error",
            f"{s['mtn']['pages']}: {s['mtn']['keyframes']}, {s['mtn']['max_error_deg']:.2f}°",
        ),
    ]
    head = (
        f"# Walk report\n\n{p.steps} steps of {p.step_length_mm:g} mm (lateral {p.lateral_mm:g} mm, turn "
        f"{p.turn_deg:g}°), period {p.period_s:g} s, double support {p.double_support:g}, foot lift "
        f"{p.foot_lift_mm:g} mm, pelvis {p.pelvis_height_mm:g} mm, hip pitch {p.hip_pitch_deg:g}°, "
        f"{p.rate_hz:g} Hz.\n\n"
    )
    body = "| | |\n|---|---|\n" + "".join(f"| {a} | {b} |\n" for a, b in rows)
    return head + body + "\n![ZMP and CoM over the feet](zmp.png)\n\n![Timeline](timeline.png)\n"


def _no_load(s: dict[str, Any]) -> str:
    """The AX-12A's no-load speed the fastest joint reads against: on the walk's supply when it says,
    and, when the joint is commanded faster, that the servo lags it (what the generator bounds is
    the fastest ROBOTIS' page 32 commands, :data:`~.walk.MAX_SPEED_DEG_S`)."""
    from .walk import MAX_SPEED_DEG_S, NO_LOAD_DEG_S

    if s.get("no_load_speed_deg_s") is None:
        text, no_load = f"AX-12A: {NO_LOAD_DEG_S:.0f} °/s at 12 V", NO_LOAD_DEG_S
    else:
        text, no_load = (
            f"AX-12A unloaded: {s['no_load_speed_deg_s']:.0f} °/s at {s['supply_v']:g} V",
            s["no_load_speed_deg_s"],
        )
    if s["max_joint_speed_deg_s"] > no_load:
        text += f"; faster, the servo lags its goal: the bound is page 32's {MAX_SPEED_DEG_S:.0f} °/s"
    return text


def _kick_markdown(w: Walk, s: dict[str, Any]) -> str:
    rows = [
        ("kicking foot", "right" if s["foot"] == "r" else "left"),
        ("reach ahead of the stance foot / drawn back", f"{s['reach_mm']:.1f} / {s['back_mm']:.1f} mm"),
        ("foot lift", f"{s['lift_mm']:.1f} mm"),
        ("kick (forward swing)", f"{s['kick_s']:g} s, the foot at up to {s['swing_speed_mm_s']:.0f} mm/s"),
        ("on one foot", f"{s['single_support_s']:.2f} s"),
        ("CoM from the stance sole's centre (on one foot, largest)", f"{s['com_from_stance_mm']:.1f} mm"),
        ("smallest ZMP margin to the support polygon", f"{s['zmp_min_margin_mm']:.1f} mm"),
        ("largest ZMP error (whole body)", f"{s['zmp_max_error_mm']:.2f} mm"),
        ("fastest joint", f"id {s['max_joint_speed_id']}: {s['max_joint_speed_deg_s']:.0f} °/s (AX-12A: 354 °/s)"),
        ("duration", f"{s['duration_s']:.2f} s"),
        (
            "pages: key frames, replay error",
            f"{s['mtn']['pages']}: {s['mtn']['keyframes']}, {s['mtn']['max_error_deg']:.2f}°",
        ),
    ]
    p = w.params
    head = (
        f"# Kick report\n\nPelvis {p.pelvis_height_mm:g} mm, hip pitch {p.hip_pitch_deg:g}°, ankle pitch trim "
        f"{p.ankle_pitch_deg:g}°, {p.rate_hz:g} Hz.\n\n"
    )
    body = "| | |\n|---|---|\n" + "".join(f"| {a} | {b} |\n" for a, b in rows)
    return head + body + "\n![ZMP and CoM over the feet](zmp.png)\n\n![Timeline](timeline.png)\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    _plt().close(fig)
    write_atomic(path, buf.getvalue())


def _top_view(w: Walk, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.5))
    from ..kinematics.compiled import physical
    from ..model import pose as posemod

    tree = physical(w.robot).tree
    q0 = np.radians(posemod.named_pose(w.robot, "init"))[None]
    colors = {"r": "tab:red", "l": "tab:blue"}
    for side in ("r", "l"):
        names = [f"{side}_foot_p{k}" for k in (1, 2, 4, 3)]  # around the sole
        rel = tree.relative(names, q0, f"{side}_foot")
        sole = np.array([rel[n][1][0, :3, 3] for n in names])  # in the sole frame (x left, z fwd)
        local = np.stack([sole[:, 2], sole[:, 0]], axis=1)  # → ground axes: forward, left
        for f in [w.plan.start[side]] + [f for f in w.plan.steps if f.side == side]:
            c, s_ = np.cos(f.yaw), np.sin(f.yaw)
            P = local @ np.array([[c, s_], [-s_, c]]) + f.xy
            ax.fill(P[:, 0], P[:, 1], color=colors[side], alpha=0.18, lw=0.8, ec=colors[side])
    ax.plot(w.zmp_ref[:, 0], w.zmp_ref[:, 1], color="black", lw=1.0, label="ZMP reference")
    ax.plot(w.zmp[:, 0], w.zmp[:, 1], color="tab:green", lw=1.0, label="ZMP (whole body)")
    ax.plot(w.com[:, 0], w.com[:, 1], color="tab:orange", lw=1.5, label="CoM")
    ax.set_aspect("equal")
    ax.set_xlabel("x mm (forward)")
    ax.set_ylabel("y mm (left)")
    ax.set_title("ZMP and CoM over the footprints (red: right foot, blue: left)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def _timeline(w: Walk, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    t = w.t_s
    for i, lab in ((0, "x"), (1, "y")):
        ax[i].plot(t, w.zmp_ref[:, i], color="black", lw=1.0, label="ZMP ref")
        ax[i].plot(t, w.zmp[:, i], color="tab:green", lw=1.0, label="ZMP")
        ax[i].plot(t, w.com[:, i], color="tab:orange", lw=1.2, label="CoM")
        ax[i].set_ylabel(f"{lab} mm")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[2].plot(t, w.feet["r"][:, 2, 3], color="tab:red", label="right sole")
    ax[2].plot(t, w.feet["l"][:, 2, 3], color="tab:blue", label="left sole")
    ax[2].set_ylabel("foot height mm")
    ax[2].legend(fontsize=8, loc="upper left")
    ax[3].plot(t, w.margin_mm, color="tab:green", lw=1.0)
    ax[3].axhline(0.0, color="grey", lw=0.8)
    ax[3].set_ylabel("ZMP margin mm")
    ax[3].set_xlabel("time s")
    fig.tight_layout()
    _save(fig, path)


def samples_csv(w) -> tuple[list[str], list[list]]:
    """``(header, rows)``: one row a sample (time, support, angles, pelvis, feet, CoM, ZMP)."""
    ids = w.robot.motor_ids
    header = (
        ["t_s", "support"]
        + [f"q{i}_deg" for i in ids]
        + [f"{a}_{c}_mm" for a in ("pelvis", "r_foot", "l_foot", "com", "zmp") for c in "xyz"]
        + ["zmp_ref_x_mm", "zmp_ref_y_mm"]
    )
    rows = []
    for k in range(len(w.t_s)):
        rows.append(
            [
                float(w.t_s[k]),
                str(w.support[k]),
                *w.q_deg[k].round(4).tolist(),
                *w.T_ground_pelvis[k, :3, 3].tolist(),
                *w.feet["r"][k, :3, 3].tolist(),
                *w.feet["l"][k, :3, 3].tolist(),
                *w.com[k].tolist(),
                *w.zmp[k].tolist(),
                *w.zmp_ref[k].tolist(),
            ]
        )
    return header, rows


def write_samples(w, path, kind: str) -> None:
    """The samples as ``jsonl``, ``json`` or ``csv``, written atomically."""
    import json

    from ..fileio import write_atomic

    if kind == "jsonl":
        data = "".join(json.dumps(r) + "\n" for r in w.records())
    elif kind == "json":
        data = json.dumps(list(w.records())) + "\n"
    else:
        from ..records.encode import csv_text

        data = csv_text(*samples_csv(w))
    write_atomic(path, data.encode())


def write_outputs(w, outs, tolerance: float, compliance: int, first_page: int) -> tuple[list[str], dict | None]:
    """Every output of ``walk -o`` by its extension: ``.mtn``/``.bin`` pages, ``.glb``/``.gltf``
    animation, ``.jsonl``/``.csv``/``.json`` samples, a folder (no extension): the report. The
    files written, and the ``.mtn`` writer's summary when one was written. All or none
    (:func:`~bioloidctl.fileio.all_or_nothing`): an output that fails leaves none of them."""
    from ..fileio import all_or_nothing

    files: list[str] = []
    mtn_summary = None
    with all_or_nothing():  # several -o: every one staged, then all moved into place, or none
        mtn_summary = _write_each(w, outs, tolerance, compliance, first_page, files)
    return files, mtn_summary


def _write_each(w, outs, tolerance: float, compliance: int, first_page: int, files: list[str]) -> dict | None:
    from ..errors import UsageError

    mtn_summary = None
    for o in outs:
        ext = o.suffix.lower()
        if ext in (".mtn", ".bin"):
            mtn_summary = write_mtn(w, o, tolerance, compliance, first_page)
            files.append(str(o))
        elif ext in (".glb", ".gltf"):
            write_glb(w, o)
            files.append(str(o))
        elif ext in (".jsonl", ".csv", ".json"):
            write_samples(w, o, ext[1:])
            files.append(str(o))
        elif ext == "":
            files += write_report(w, o, tolerance)
        else:
            raise UsageError(
                f"unknown output type {ext!r}; use .mtn, .bin, .glb, .gltf, .jsonl, .csv, .json or a folder", where="-o"
            )
    return mtn_summary


__all__ = [
    "LEG_COMPLIANCE",
    "pages_of",
    "samples_csv",
    "write_glb",
    "write_mtn",
    "write_outputs",
    "write_report",
    "write_samples",
]
