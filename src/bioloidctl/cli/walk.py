"""``bioloidctl walk``: a walk of your own from a footstep plan (ZMP preview control + leg IK)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from . import options as opt
from .common import emit_csv, emit_json, emit_jsonl, err_console, handle_errors, open_servo_bus

FORMATS = ("jsonl", "json", "csv", "summary")


@handle_errors
def walk_command(
    ctx: typer.Context,
    steps: Optional[int] = typer.Option(None, "--steps", "-n", help="Number of steps (default 8)."),
    distance: Optional[float] = typer.Option(
        None, "--distance", help="Walk this far (mm) in steps of at most --step-length, instead of --steps."
    ),
    step_length: float = typer.Option(30.0, "--step-length", help="Forward step (mm; < 0 walks backward)."),
    lateral: float = typer.Option(0.0, "--lateral", help="Sideways step (mm, + = left)."),
    turn: float = typer.Option(0.0, "--turn", help="Turn per step (degrees, + = left)."),
    period: float = typer.Option(0.6, "--period", help="Time of one step (s)."),
    double_support: float = typer.Option(0.2, "--double-support", help="Share of the period on both feet."),
    foot_lift: float = typer.Option(20.0, "--foot-lift", help="Swing foot height (mm)."),
    pelvis_height: float = typer.Option(190.0, "--pelvis-height", help="Pelvis frame over the ground (mm)."),
    hip_pitch: float = typer.Option(0.0, "--hip-pitch", help="Torso lean forward at the hips (degrees)."),
    torso_roll: float = typer.Option(0.0, "--torso-roll", help="Torso roll trim (degrees, + = right side down)."),
    ankle_pitch: float = typer.Option(0.0, "--ankle-pitch", help="Ankle pitch trim (degrees on id 15, mirrored)."),
    ankle_roll: float = typer.Option(0.0, "--ankle-roll", help="Ankle roll trim (degrees on id 17, mirrored)."),
    arm_swing: float = typer.Option(0.0, "--arm-swing", help="Arms swing with the other leg's hip pitch × this."),
    zmp_inset: float = typer.Option(
        10.0, "--zmp-inset", help="ZMP reference this far inside each stance foot's centre, toward the middle (mm)."
    ),
    separation: Optional[float] = typer.Option(None, "--separation", help="Feet apart (mm; default: the init pose's)."),
    lead: str = typer.Option("auto", "--lead", help="Foot that steps first: r, l or auto."),
    rate: float = typer.Option(100.0, "--rate", help="Samples per second."),
    preview: float = typer.Option(1.0, "--preview", help="Preview horizon of the controller (s)."),
    settle: float = typer.Option(1.0, "--settle", help="Hold after the last step (s)."),
    tolerance: float = typer.Option(0.5, "--tolerance", help="-o .mtn: key-frame tolerance (degrees)."),
    compliance: int = typer.Option(3, "--compliance", help="-o .mtn / --port: the legs' compliance level 1…7."),
    first_page: int = typer.Option(
        1, "--first-page", help="-o .mtn/.bin: the walk's pages start at this page (links follow)."
    ),
    out: list[Path] = typer.Option(
        [], "-o", "--out", help="walk.mtn (RoboPlus pages), walk.glb (animation), a .jsonl/.csv, or a folder (report)."
    ),
    fmt: Optional[str] = typer.Option(
        None, "--format", help="stdout: jsonl (default), json, csv, or summary (default with -o)."
    ),
    port: Optional[str] = typer.Option(
        None, "--port", "-P", help="Play the walk on the servos (serial port or sim://)."
    ),
    baud: int = opt.baud_option(),
    torque_on: bool = typer.Option(False, "--torque-on", help="--port: turn the torque on where it is off."),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    masses: Optional[Path] = opt.MassesOpt,
    params_file: Optional[Path] = typer.Option(
        None,
        "--params",
        help='Walk parameters, JSON {"period_s": 0.3, …} (what walk tune writes); a flag given explicitly wins.',
    ),
) -> None:
    """Generate a walk: footsteps → ZMP reference → centre of mass by cart-table preview control
    (Kajita 2003) → cycloid swing feet → leg IK at every sample, checked against the joint
    limits, the AX-12A's 354°/s and the support polygon. stdout: one JSON line a sample (t_s,
    angles_deg, positions, pelvis_mm, pelvis_pry_deg, r_foot_mm, l_foot_mm, com_mm, zmp_mm,
    zmp_ref_mm, support) in the ground frame of the start (x forward, z up, origin between the
    feet).

    Examples:

      bioloidctl walk --steps 8 --step-length 30 -o walk.mtn

      bioloidctl walk --distance 300 --turn 5 -o report/

      bioloidctl walk --steps 4 | bioloidctl fk --input - --frames r_foot --format jsonl
    """
    from ..gait import report as rep
    from ..gait import walk as W
    from ..gait.footsteps import steps_for_distance

    if params_file is not None:  # the file's values where no flag was given (a flag wins)
        knobs = dict(
            steps=steps, step_length=step_length, lateral=lateral, turn=turn, period=period,
            double_support=double_support, foot_lift=foot_lift, pelvis_height=pelvis_height,
            hip_pitch=hip_pitch, torso_roll=torso_roll, ankle_pitch=ankle_pitch, ankle_roll=ankle_roll,
            arm_swing=arm_swing, zmp_inset=zmp_inset, separation=separation, lead=lead, rate=rate,
            preview=preview, settle=settle, compliance=compliance,
        )  # fmt: skip
        for key, value in W.load_params(params_file).items():
            name = _FLAG_OF.get(key, key)
            if name == "steps" and distance is not None:
                continue  # --distance given: it sets the steps
            src = ctx.get_parameter_source(name)
            if src is None or src.name in ("DEFAULT", "DEFAULT_MAP"):
                knobs[name] = value
        steps, step_length, lateral, turn, period = (
            knobs[k] for k in ("steps", "step_length", "lateral", "turn", "period")
        )
        double_support, foot_lift, pelvis_height = knobs["double_support"], knobs["foot_lift"], knobs["pelvis_height"]
        hip_pitch, torso_roll = knobs["hip_pitch"], knobs["torso_roll"]
        ankle_pitch, ankle_roll, arm_swing = knobs["ankle_pitch"], knobs["ankle_roll"], knobs["arm_swing"]
        zmp_inset, separation, lead = knobs["zmp_inset"], knobs["separation"], knobs["lead"]
        rate, preview, settle, compliance = knobs["rate"], knobs["preview"], knobs["settle"], knobs["compliance"]

    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"unknown format {fmt!r}; use {', '.join(FORMATS)}", where="--format")
    if steps is not None and distance is not None:
        raise UsageError("give --steps or --distance, not both")
    if not (math.isfinite(tolerance) and 0.05 <= tolerance <= 10):
        raise UsageError(f"{tolerance} must be in [0.05, 10] degrees", where="--tolerance")
    if not 1 <= compliance <= 7:
        raise UsageError(f"{compliance} must be a compliance level 1…7", where="--compliance")
    if not 1 <= first_page <= 255:
        raise UsageError(f"{first_page} is not a page 1…255", where="--first-page")
    if distance is not None:
        steps, step_length = steps_for_distance(distance, abs(step_length) if step_length else 30.0)
    params = W.WalkParams(
        steps=8 if steps is None else steps,
        step_length_mm=step_length,
        lateral_mm=lateral,
        turn_deg=turn,
        period_s=period,
        double_support=double_support,
        foot_lift_mm=foot_lift,
        pelvis_height_mm=pelvis_height,
        hip_pitch_deg=hip_pitch,
        torso_roll_deg=torso_roll,
        ankle_pitch_deg=ankle_pitch,
        ankle_roll_deg=ankle_roll,
        arm_swing=arm_swing,
        zmp_inset_mm=zmp_inset,
        separation_mm=separation,
        lead=lead,
        rate_hz=rate,
        preview_s=preview,
        settle_s=settle,
    )
    from ..fileio import check_writable

    for o in out:  # every output named and writable before the walk is computed
        if o.suffix.lower() not in (".mtn", ".bin", ".glb", ".gltf", ".jsonl", ".csv", ".json", ""):
            raise UsageError(
                f"unknown output type {o.suffix.lower()!r}; "
                "use .mtn, .bin, .glb, .gltf, .jsonl, .csv, .json or a folder",
                where="-o",
            )
        check_writable(o, folder=o.suffix == "")
    robot = opt.load_model(model, limits, masses)
    w = W.generate(robot, params)
    summary = dict(w.summary)
    files, mtn_summary = rep.write_outputs(w, out, tolerance, compliance, first_page)
    if mtn_summary is not None:
        summary["mtn"] = mtn_summary
    if port is not None:
        _play(w, port, baud, compliance, torque_on, tolerance)
    if files:
        summary["files"] = files
    fmt = fmt or ("summary" if out or port else "jsonl")
    if fmt == "summary":
        emit_json(summary)
    elif fmt == "jsonl":
        emit_jsonl(w.records())
    elif fmt == "json":
        emit_json(list(w.records()))
    else:
        header, rows = rep.samples_csv(w)
        emit_csv(header, rows)


#: a parameters file's key → the walk command's parameter it sets
_FLAG_OF = {
    "step_length_mm": "step_length",
    "lateral_mm": "lateral",
    "turn_deg": "turn",
    "period_s": "period",
    "foot_lift_mm": "foot_lift",
    "pelvis_height_mm": "pelvis_height",
    "hip_pitch_deg": "hip_pitch",
    "torso_roll_deg": "torso_roll",
    "ankle_pitch_deg": "ankle_pitch",
    "ankle_roll_deg": "ankle_roll",
    "zmp_inset_mm": "zmp_inset",
    "separation_mm": "separation",
    "rate_hz": "rate",
    "preview_s": "preview",
    "settle_s": "settle",
}


def _play(w, port: str, baud: int, compliance: int, torque_on: bool, tolerance: float) -> None:
    from ..gait import report as rep
    from ..motion import play

    pages, _ = rep.pages_of(w, tolerance, compliance)
    bus = open_servo_bus(port, baud)
    try:
        err_console.print(f"walking {w.summary['distance_mm']:.0f} mm", markup=False)
        say = lambda m: err_console.print(m, markup=False)  # noqa: E731
        play.play_pages(bus, pages, list(w.robot.motor_ids), torque_on, say=say, offer_anyway=False)
    except KeyboardInterrupt:
        err_console.print("stopped: the servos hold their last goal", markup=False)
        raise typer.Exit(130) from None
    finally:
        bus.close()


__all__ = ["walk_command"]
