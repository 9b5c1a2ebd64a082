"""Options shared by several commands (model, limits, pose)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer

from .. import model as model_pkg
from ..errors import UsageError
from ..model import pose as posemod
from ..model.robot import Robot
from .common import parse_id_values, parse_json_line, read_lines

ModelOpt = typer.Option(
    None, "--model", "-m", help="Robot .rbt file (default: the built-in Premium type A).", show_default=False
)
LimitsOpt = typer.Option(
    None, "--limits", help='Joint-limit overrides, JSON {"15": [-23, 99], …} (degrees).', show_default=False
)
AnglesOpt = typer.Option(None, "--angles", "-a", help='Joint angles in degrees, "1=-45,8=45" (ids not given = 0).')
PositionsOpt = typer.Option(None, "--positions", "-p", help='AX-12 positions, "1=205,2=818" (ids not given = 512).')
PoseOpt = typer.Option(None, "--pose", help="A named pose: init (the model's init values) or zero.")
InputOpt = typer.Option(
    None, "--input", "-i", help='Batch of poses, JSON Lines ({"angles_deg": {...}} or {"positions": {...}}); - = stdin.'
)


def load_model(path: Optional[Path], limits: Optional[Path]) -> Robot:
    return model_pkg.load(path, limits)


def single_pose(robot: Robot, angles: str | None, positions: str | None, pose: str | None) -> np.ndarray | None:
    """The one pose given on the command line, ``(n,)`` degrees, or ``None`` if none was given."""
    given = [n for n, v in (("--angles", angles), ("--positions", positions), ("--pose", pose)) if v is not None]
    if len(given) > 1:
        raise UsageError(f"give only one of --angles, --positions, --pose (got {', '.join(given)})")
    if angles is not None:
        return posemod.from_angles(robot, parse_id_values(angles, "--angles"), "--angles")
    if positions is not None:
        return posemod.from_positions(robot, parse_id_values(positions, "--positions"), "--positions")
    if pose is not None:
        return posemod.named_pose(robot, pose)
    return None


def poses(
    robot: Robot, angles: str | None, positions: str | None, pose: str | None, source: str | None
) -> tuple[np.ndarray, list[str], bool]:
    """``(N, n)`` degrees, a label per pose (for messages), and whether it was a batch."""
    single = single_pose(robot, angles, positions, pose)
    if source is not None:
        if single is not None:
            raise UsageError("--input cannot be combined with --angles, --positions or --pose")
        where_base = "stdin" if source == "-" else source
        rows, labels = [], []
        for lineno, line in read_lines(source):
            where = f"{where_base}:{lineno}"
            rows.append(posemod.from_record(robot, parse_json_line(line, where), where))
            labels.append(where)
        if not rows:
            return np.zeros((0, len(robot.motor_ids))), [], True
        return np.stack(rows), labels, True
    if single is None:
        single = posemod.named_pose(robot, "zero")
    return single[None, :], ["pose"], False
