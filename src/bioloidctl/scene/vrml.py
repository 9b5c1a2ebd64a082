"""VRML97 writer (``#VRML V2.0 utf8``, metres): DEF names, nested Transforms (rotation as
axis–angle), Shape/Appearance/Material with diffuseColor and transparency, IndexedFaceSet,
IndexedLineSet for the skeleton; a mesh used twice is written once (DEF/USE)."""

from __future__ import annotations

import os
import re

import numpy as np

from ..fileio import write_atomic
from .compose import Scene

MM = 0.001


def axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    ang = float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    if ang < 1e-12:
        return np.array([0.0, 0.0, 1.0]), 0.0
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.linalg.norm(v) < 1e-9:  # 180°: the axis from the symmetric part
        B = (R + np.eye(3)) / 2
        v = np.sqrt(np.clip(np.diag(B), 0, None))
        i = int(np.argmax(v))
        for j in range(3):
            if j != i and B[i, j] < 0:
                v[j] = -v[j]
    return v / np.linalg.norm(v), ang


def _def(name: str, used: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_]", "_", name) or "N"
    if base[0].isdigit():
        base = "N_" + base
    out, k = base, 2
    while out in used:
        out, k = f"{base}_{k}", k + 1
    used.add(out)
    return out


def _f(x: float) -> str:
    return f"{x:.6g}"


#: the .rbt world (x forward, y left, z up) in VRML's frame (+Y up, the viewer looking along −Z
#: at a robot that faces +Z): the same rotation as glTF's
R_VRML_WORLD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def _vrml_text(t: str) -> str:
    return t.replace("\\", "\\\\").replace('"', '\\"')


def _frame_view(scene: Scene) -> tuple[list[str], str, str]:
    """The header lines (WorldInfo, NavigationInfo, a Viewpoint that frames the robot) and the
    wrapper Transform's translation and rotation."""
    ground = scene.ground_z_mm
    W = scene.world()
    pts = []
    for n, T in zip(scene.nodes, W):
        if n.mesh is not None and len(n.mesh.vertices):
            v = n.mesh.vertices[:: max(1, len(n.mesh.vertices) // 50)]
            pts.append(v @ T[:3, :3].T + T[:3, 3])
        else:
            pts.append(T[None, :3, 3])
    P = np.vstack(pts) if pts else np.zeros((1, 3))
    if ground is None:
        ground = float(P[:, 2].min())
    Q = (P - [0.0, 0.0, ground]) @ R_VRML_WORLD.T * MM  # in the VRML frame, metres
    lo, hi = Q.min(axis=0), Q.max(axis=0)
    c = (lo + hi) / 2
    size = float(max(hi[1] - lo[1], hi[0] - lo[0], 0.05))
    fov = 0.785398
    dist = 1.3 * size / (2 * np.tan(fov / 2)) + (hi[2] - lo[2]) / 2
    ax, ang = axis_angle(R_VRML_WORLD)
    head = [
        "#VRML V2.0 utf8",
        "# bioloidctl: posed robot, metres, +Y up, the robot facing +Z, its soles on y = 0",
        f'WorldInfo {{ title "{_vrml_text(scene.title)}" info [ "units: metres (the model is in millimetres)" ] }}',
        'NavigationInfo { type [ "EXAMINE" "ANY" ] headlight TRUE }',
        f'Viewpoint {{ position {_f(c[0])} {_f(c[1])} {_f(c[2] + dist)} fieldOfView {_f(fov)} description "front" }}',
        f"Viewpoint {{ position {_f(c[0] + dist)} {_f(c[1])} {_f(c[2])} orientation 0 1 0 1.570796 "
        f'fieldOfView {_f(fov)} description "left side" }}',
        "",
    ]
    return head, f"0 {_f(-ground * MM)} 0", f"{_f(ax[0])} {_f(ax[1])} {_f(ax[2])} {_f(ang)}"


def dumps(scene: Scene) -> str:
    out, shift, rot = _frame_view(scene)
    out += [
        "DEF robot Transform {",
        f"  translation {shift}",
        "  children [",
        "DEF rbt_world Transform {",
        f"  rotation {rot}",
        "  children [",
    ]
    kids: dict[int, list[int]] = {}
    for i, n in enumerate(scene.nodes):
        kids.setdefault(n.parent, []).append(i)
    used: set[str] = {"robot", "rbt_world"}
    geo_def: dict[int, str] = {}

    def node(i: int, ind: str) -> None:
        n = scene.nodes[i]
        ax, ang = axis_angle(n.T[:3, :3])
        t = n.T[:3, 3] * MM
        out.append(f"{ind}DEF {_def(n.name, used)} Transform {{")
        out.append(f"{ind}  translation {_f(t[0])} {_f(t[1])} {_f(t[2])}")
        out.append(f"{ind}  rotation {_f(ax[0])} {_f(ax[1])} {_f(ax[2])} {_f(ang)}")
        out.append(f"{ind}  children [")
        col = scene.color_of(n)
        tr = scene.transparency.get(n.group, 0.0)
        app = (
            f"appearance Appearance {{ material Material {{ diffuseColor {_f(col[0])} {_f(col[1])} {_f(col[2])} "
            f"transparency {_f(tr)} }} }}"
        )
        if n.mesh is not None and len(n.mesh.faces):
            key = id(n.mesh)
            if key in geo_def:
                out.append(f"{ind}    Shape {{ {app} geometry USE {geo_def[key]} }}")
            else:
                name = _def("mesh_" + n.name.split(" #")[0], used)
                geo_def[key] = name
                pts = " ".join(f"{_f(a)} {_f(b)} {_f(c)}," for a, b, c in n.mesh.vertices * MM)
                idx = " ".join(f"{a} {b} {c} -1," for a, b, c in n.mesh.faces)
                out.append(f"{ind}    Shape {{ {app}")
                out.append(f"{ind}      geometry DEF {name} IndexedFaceSet {{ solid FALSE")
                out.append(f"{ind}        coord Coordinate {{ point [ {pts} ] }}")
                out.append(f"{ind}        coordIndex [ {idx} ] }} }}")
        if n.lines is not None and len(n.lines):
            pts = " ".join(f"{_f(a)} {_f(b)} {_f(c)}," for a, b, c in n.lines.reshape(-1, 3) * MM)
            idx = " ".join(f"{2 * k} {2 * k + 1} -1," for k in range(len(n.lines)))
            out.append(
                f"{ind}    Shape {{ appearance Appearance {{ material Material {{ emissiveColor "
                f"{_f(col[0])} {_f(col[1])} {_f(col[2])} }} }}"
            )
            out.append(
                f"{ind}      geometry IndexedLineSet {{ coord Coordinate {{ point [ {pts} ] }}"
                f" coordIndex [ {idx} ] }} }}"
            )
        for c in kids.get(i, []):
            node(c, ind + "    ")
        out.append(f"{ind}  ]")
        out.append(f"{ind}}}")

    for r in kids.get(-1, []):
        node(r, "")
    out += ["  ]", "}", "  ]", "}"]
    return "\n".join(out) + "\n"


def write(scene: Scene, path: str | os.PathLike[str]) -> None:
    write_atomic(path, dumps(scene).encode("utf-8"))
