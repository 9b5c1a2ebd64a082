"""``bioloidctl convert``: the posed robot as GLB/glTF, VRML97, URDF or a PNG preview."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from ..fileio import check_writable
from ..kinematics import tree_of
from ..model import pose as posemod
from . import options as opt
from .common import emit_json, handle_errors, warn

FORMATS = (".glb", ".gltf", ".wrl", ".urdf", ".xml", ".png")


@handle_errors
def convert_command(
    out: Path = typer.Option(
        ..., "-o", "--out", help="Output file: .glb, .gltf, .wrl, .urdf, .xml (MJCF, with scene.xml) or .png."
    ),
    model: Optional[Path] = opt.ModelOpt,
    limits: Optional[Path] = opt.LimitsOpt,
    parts: Optional[Path] = typer.Option(None, "--parts", help="Folder of part meshes, <name>.igs (RoboPlus Models/)."),
    pose: Optional[str] = opt.PoseOpt,
    angles: Optional[str] = opt.AnglesOpt,
    positions: Optional[str] = opt.PositionsOpt,
    markers: str = typer.Option("frames,joints,skeleton", "--markers", help="frames,joints,skeleton or none."),
    color: list[str] = typer.Option(
        [], "--color", help="GROUP=#rrggbb (torso, r_arm, …, motors, frames, joints, skeleton)."
    ),
    transparency: list[str] = typer.Option([], "--transparency", help="GROUP=0…1."),
    tolerance: float = typer.Option(0.1, "--tolerance", help="Tessellation tolerance of CAD parts (mm)."),
    strict: bool = typer.Option(False, "--strict", help="A missing part mesh is an error (else a stand-in)."),
    view: str = typer.Option("iso", "--view", help="PNG: front, side, iso or top."),
    no_cache: bool = typer.Option(False, "--no-cache", help="Do not use the cache of tessellated parts."),
) -> None:
    """Convert a model (default: the built-in one, stand-in parts) into one posed robot scene, or
    into a robot description: URDF (.urdf) or MuJoCo MJCF (.xml, with a scene.xml beside it that
    includes it; the MJCF stands at the init pose, the URDF at zero)."""
    from ..scene import compose as C

    ext = out.suffix.lower()
    if ext not in FORMATS:
        raise UsageError(f"unknown output type {ext or out.name!r}; use {', '.join(FORMATS)}", where="-o")
    if tolerance <= 0:
        raise UsageError("--tolerance must be positive")
    mk = set() if markers.strip() == "none" else {m.strip() for m in markers.split(",") if m.strip()}
    bad = mk - {"frames", "joints", "skeleton"}
    if bad:
        raise UsageError(
            f"unknown markers {', '.join(sorted(bad))}; use frames,joints,skeleton or none", where="--markers"
        )
    check_writable(out)
    robot = opt.load_model(model, limits)
    if not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)  # as workspace -o does
    q = opt.single_pose(robot, angles, positions, pose)
    if q is None:
        q = posemod.named_pose(robot, "init")
    for v in posemod.limit_violations(robot, q):
        warn(v.message())
    tree = tree_of(robot)
    cols = dict(C.parse_color(c) for c in color)
    trans = dict(C.parse_transparency(t) for t in transparency)
    if ext == ".urdf":
        from ..scene import urdf

        files = urdf.write(
            robot, tree, out, parts_dir=str(parts) if parts else None, tolerance_mm=tolerance, use_cache=not no_cache
        )
        emit_json({"output": str(out), "files": files})
        return
    if ext == ".xml":
        from ..scene import mjcf
        from ..scene.parts import part_meshes

        mesh_for = part_meshes(str(parts) if parts else None, tolerance, not no_cache)
        files = mjcf.write(robot, tree, out, mesh_for)
        emit_json({"output": str(out), "scene": files[1], "files": files})
        return
    scene = C.compose(robot, tree, q, str(parts) if parts else None, tolerance, strict, mk, use_cache=not no_cache)
    scene.colors.update(cols)
    scene.transparency.update(trans)
    for w in scene.warnings:
        warn(w)
    if ext in (".glb", ".gltf"):
        from ..scene import gltf

        gltf.write(scene, out)
    elif ext == ".wrl":
        from ..scene import vrml

        vrml.write(scene, out)
    else:
        from ..scene import preview

        preview.write_png(scene, out, view)
    emit_json({"output": str(out), "nodes": len(scene.nodes), "bytes": out.stat().st_size})
