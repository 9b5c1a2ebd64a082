"""``bioloidctl fk``: forward kinematics of named frames."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer
from rich.table import Table

from .. import kinematics
from ..errors import JointLimitError
from ..model import pose as posemod
from . import options as opt
from .common import Format, emit_csv, emit_json, emit_jsonl, handle_errors, parse_list, stdout_console, warn

CSV_HEADER = ["pose", "frame", "relative_to", "x_mm", "y_mm", "z_mm", "pitch_deg", "roll_deg", "yaw_deg"] + [
    f"r{i}{j}" for i in range(1, 4) for j in range(1, 4)
]


def frame_record(ref: str, T: np.ndarray) -> dict[str, Any]:
    """The JSON object of one frame pose ``T`` (4×4) relative to ``ref``."""
    pry = np.degrees(kinematics.matrix_to_pry(T))
    return {"relative_to": ref, "position_mm": T[:3, 3], "pry_deg": pry, "matrix": T}


@handle_errors
def fk_command(
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    angles: Optional[str] = opt.AnglesOpt,
    positions: Optional[str] = opt.PositionsOpt,
    pose: Optional[str] = opt.PoseOpt,
    input: Optional[str] = opt.InputOpt,
    frames: Optional[str] = typer.Option(
        None, "--frames", "-f", help="Comma-separated frames (default: all named frames). Also j<id>, part:<k>, world."
    ),
    relative_to: Optional[str] = typer.Option(
        None, "--relative-to", "-r", help="Reference frame (default: torso for arm frames, pelvis for leg frames)."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="Output format."),
    strict: bool = typer.Option(False, "--strict", help="Make a pose outside the joint limits an error."),
) -> None:
    """Forward kinematics: the pose (position mm, pitch-roll-yaw deg, 4×4) of named frames.

    Examples:

      bioloidctl fk --pose init --frames r_foot,l_foot

      bioloidctl fk --angles "1=-45,8=45" --frames r_hand --relative-to torso --format json

      echo '{"positions": {"13": 300}}' | bioloidctl fk --input - --frames r_ankle --format jsonl
    """
    robot = opt.load_model(model, limits)
    q, labels, batch = opt.poses(robot, angles, positions, pose, input)
    violations = posemod.limit_violations(robot, q)
    if violations:
        if strict:
            v = violations[0]
            more = f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""
            raise JointLimitError(f"{labels[v.index]}: {v.message()}{more}")
        for v in violations:
            warn(f"{labels[v.index]}: {v.message()}")
    names = parse_list(frames)
    result = kinematics.fk(robot, q, names, relative_to)
    order = list(result)
    ids = robot.motor_ids

    def record(i: int) -> dict[str, Any]:
        return {
            "frames": {n: frame_record(result[n][0], result[n][1][i]) for n in order},
            "angles_deg": {str(m): float(q[i, j]) for j, m in enumerate(ids)},
        }

    if fmt is Format.json:
        if batch:
            emit_json([record(i) for i in range(len(q))])
        else:
            emit_json(record(0))
    elif fmt is Format.jsonl:
        emit_jsonl(record(i) for i in range(len(q)))
    elif fmt is Format.csv:
        rows = []
        for i in range(len(q)):
            for n in order:
                ref, T = result[n][0], result[n][1][i]
                pry = np.degrees(kinematics.matrix_to_pry(T))
                rows.append([i, n, ref, *T[:3, 3], *pry, *T[:3, :3].reshape(9)])
        emit_csv(CSV_HEADER, rows)
    else:
        table = Table(show_edge=False, header_style="bold")
        cols = (["pose"] if batch else []) + ["frame", "rel. to", "x mm", "y mm", "z mm", "pitch°", "roll°", "yaw°"]
        for c in cols:
            table.add_column(c, justify="left" if c in ("pose", "frame", "rel. to") else "right")
        for i in range(len(q)):
            for n in order:
                ref, T = result[n][0], result[n][1][i]
                pry = np.degrees(kinematics.matrix_to_pry(T))
                cells = [f"{v:.3f}" for v in (*T[:3, 3], *pry)]
                table.add_row(*([str(i)] if batch else []), n, ref, *[c.replace("-0.000", "0.000") for c in cells])
        stdout_console().print(table)
