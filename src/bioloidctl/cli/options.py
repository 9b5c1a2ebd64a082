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
MassesOpt = typer.Option(
    None,
    "--masses",
    help='Link or part masses, JSON {"trunk": 700, "r_foot": 40} (grams; or {"mass_g", "com_mm"}).',
    show_default=False,
)
AnglesOpt = typer.Option(
    None, "--angles", "-a", help='Joint angles in degrees, "1=-45,8=45" (other ids: from --pose, else 0).'
)
PositionsOpt = typer.Option(
    None, "--positions", "-p", help='AX-12 positions, "1=205,2=818" (other ids: from --pose, else 512).'
)
PoseOpt = typer.Option(None, "--pose", help="A named pose: init or zero; --angles/--positions override its ids.")
JobsOpt = typer.Option(
    None,
    "--jobs",
    "-j",
    min=1,
    help="--input as JSON Lines: worker processes for a long batch (default: $BIOLOIDCTL_JOBS or the CPUs, at most 4; "
    "1: this process only). Same output, same order.",
)


def _check_baud(value: int | None) -> int | None:
    from ..servo.control_table import bps_problem

    why = None if value is None else bps_problem(value)
    if why:
        raise typer.BadParameter(why)
    return value


def baud_option(default: int = 1_000_000, help: str = "Baud rate.") -> typer.models.OptionInfo:
    """``--baud``/``-b``: the one declaration every command's baud option uses (checked when
    parsed: 0 or a negative rate is a usage error, not a port that never answers)."""
    return typer.Option(default, "--baud", "-b", help=help, callback=_check_baud)


InputOpt = typer.Option(
    None, "--input", "-i", help='Batch of poses, JSON Lines ({"angles_deg": {...}} or {"positions": {...}}); - = stdin.'
)


def load_model(path: Optional[Path], limits: Optional[Path], masses: Optional[Path] = None) -> Robot:
    """The model every command runs on: parsed and checked (errors stop, warnings print)."""
    from .common import warn

    return model_pkg.load(path, limits, masses, warn)


def single_pose(robot: Robot, angles: str | None, positions: str | None, pose: str | None) -> np.ndarray | None:
    """The one pose given on the command line, ``(n,)`` degrees, or ``None`` if none was given.

    ``--pose`` is the base (default: zero); ``--angles`` and ``--positions`` set the ids they name
    on top of it (an id may be named by only one of them)."""
    if angles is None and positions is None and pose is None:
        return None
    base = posemod.named_pose(robot, pose if pose is not None else "zero")
    a = parse_id_values(angles, "--angles") if angles is not None else None
    p = parse_id_values(positions, "--positions") if positions is not None else None
    return posemod.with_values(robot, base, a, p)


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
