"""``bioloidctl info`` and ``bioloidctl validate``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .. import kinematics
from ..errors import shown
from ..model import rbt
from ..model.describe import describe
from . import options as opt
from . import render
from .common import InfoFormat, emit_json, handle_errors, stdout_console


@handle_errors
def info_command(
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    masses: Optional[Path] = opt.MassesOpt,
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Show a model: name, motors (init, axis, limits), mirror pairs, lengths, frames, part count,
    total mass and the links' masses and centres of mass (in each link's joint frame)."""
    robot = opt.load_model(model, limits, masses)
    d = describe(robot, kinematics.tree_of(robot).named_frames())
    if render.choose(fmt) == render.JSON:
        emit_json(d)
        return
    con = stdout_console()
    from rich.markup import escape

    con.print(f"[bold]{escape(shown(d['name']))}[/bold]  ({escape(shown(str(d['source'])))})")
    con.print(f"parts: {d['part_count']}   motors: {len(d['motors'])}   IK module: {d['ik_module'] or '-'}")
    mirror = {a: b for a, b in d["mirror"]} | {b: a for a, b in d["mirror"]}
    rows = []
    for m in d["motors"]:
        rows.append(
            [
                str(m["id"]),
                m["model"],
                str(m["init"]),
                f"{m['init_deg']:.3f}",
                m["axis"],
                f"{m['min_deg']:g}",
                f"{m['max_deg']:g}",
                str(mirror.get(m["id"], "")),
            ]
        )
    render.table(["id", "model", "init", "init°", "axis", "min°", "max°", "mirror"], rows, justify="right", out=con)
    if d["lengths_mm"]:
        con.print("lengths (mm): " + ", ".join(f"{k}={v:g}" for k, v in d["lengths_mm"].items()))
    con.print("frames: " + ", ".join(d["frames"]) + ", j<id>, part:<k>, world")
    massive = [ln for ln in d["links"] if ln["mass_g"] > 0]
    if not massive:
        con.print("mass: none given (see docs/mass.md)")
        return
    con.print(f"mass: {d['mass_g']:.1f} g in {len(massive)} links")
    rows = [
        [
            ln["link"],
            "" if ln["motor_id"] is None else str(ln["motor_id"]),
            f"{ln['mass_g']:.1f}",
            *[f"{v:.2f}".replace("-0.00", "0.00") for v in ln["com_mm"]],
        ]
        for ln in massive
    ]
    cols = ["link", "id", "mass g", "com x", "com y", "com z"]
    render.table(cols, rows, justify=["left", *["right"] * 5], out=con)


@handle_errors
def validate_command(
    path: Path = typer.Argument(..., help="The .rbt file to check."),
    fmt: Optional[InfoFormat] = render.format_option(),
) -> None:
    """Check an .rbt file: every problem with its line (T, ids, mirror, init, limits, frames).

    Exits 1 when any error is found (warnings alone exit 0).
    """
    problems = rbt.validate(path)
    errors = [p for p in problems if p.severity == "error"]
    if render.choose(fmt) == render.JSON:
        emit_json(
            {
                "file": str(path),
                "ok": not errors,
                "problems": [{"line": p.line, "severity": p.severity, "message": p.message} for p in problems],
            }
        )
    else:
        out = stdout_console()
        for p in problems:
            out.print(f"{p.severity}: {p.render(str(path))}", markup=False)
        if not problems:
            out.print(f"{path}: ok", markup=False)
    if errors:
        raise typer.Exit(1)
