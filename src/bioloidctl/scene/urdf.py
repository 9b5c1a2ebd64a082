"""URDF writer: a link per rigid group between motors, a revolute joint per motor (axis, limits
from the model), the named frames as fixed child links, STL meshes written beside it (metres);
every link with a mass has an ``<inertial>`` and a ``<collision>`` box (:mod:`.physics`)."""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..fileio import write_atomic
from ..kinematics.tree import TreeKinematics
from ..model.robot import Robot
from .parts import Mesh, find_part, load_file, merge, stand_in
from .physics import LinkPhysics, link_physics

MM = 0.001
#: the ROS community's joint names for the Premium type A, by servo id (odd = right)
COMMUNITY = {
    1: "r_shoulder_swing",
    2: "l_shoulder_swing",
    3: "r_shoulder_lateral",
    4: "l_shoulder_lateral",
    5: "r_elbow",
    6: "l_elbow",
    7: "r_hip_twist",
    8: "l_hip_twist",
    9: "r_hip_lateral",
    10: "l_hip_lateral",
    11: "r_hip_swing",
    12: "l_hip_swing",
    13: "r_knee",
    14: "l_knee",
    15: "r_ankle_swing",
    16: "l_ankle_swing",
    17: "r_ankle_lateral",
    18: "l_ankle_lateral",
}


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF fixed-axis roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r))."""
    p = float(np.arcsin(np.clip(-R[2, 0], -1, 1)))
    if abs(np.cos(p)) > 1e-9:
        r = float(np.arctan2(R[2, 1], R[2, 2]))
        y = float(np.arctan2(R[1, 0], R[0, 0]))
    else:
        r = float(np.arctan2(-R[1, 2], R[1, 1]))
        y = 0.0
    return r, p, y


def _origin(T: np.ndarray) -> str:
    x, y, z = (T[:3, 3] * MM).tolist()
    r, p, w = _rpy(T[:3, :3])
    return f'<origin xyz="{x:.9g} {y:.9g} {z:.9g}" rpy="{r:.12g} {p:.12g} {w:.12g}"/>'


def _stl(mesh: Mesh) -> bytes:
    import struct

    v = mesh.vertices * MM
    tri = v[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, tri
    return b"bioloidctl".ljust(80, b" ") + struct.pack("<I", len(tri)) + rec.tobytes()


def _inertial(ph: LinkPhysics) -> str:
    x, y, z = (ph.com_mm * MM).tolist()
    Ig = ph.inertia_g_mm2 * 1e-3 * MM * MM  # g·mm² → kg·m²
    return (
        f'    <inertial>\n      <origin xyz="{x:.9g} {y:.9g} {z:.9g}" rpy="0 0 0"/>\n'
        f'      <mass value="{ph.mass_g * 1e-3:.9g}"/>\n'
        f'      <inertia ixx="{Ig[0, 0]:.9g}" ixy="0" ixz="0" iyy="{Ig[1, 1]:.9g}" iyz="0" izz="{Ig[2, 2]:.9g}"/>\n'
        "    </inertial>"
    )


def dumps(
    robot: Robot,
    tree: TreeKinematics,
    mesh_dir: str | None = None,
    parts_dir: str | None = None,
    tolerance_mm: float = 0.1,
    use_cache: bool = True,
) -> tuple[str, dict[str, bytes]]:
    """The URDF text and the mesh files ``{relative path: STL bytes}``."""
    parts = tree.parts
    link_of: dict[int, str] = {}
    T_link: dict[int, np.ndarray] = {}  # pose of each part in its link's frame (zero pose)
    root_name = "torso" if "torso" in tree.frames else (parts[0].name if parts else "base")
    links: dict[str, list[tuple[Mesh, np.ndarray]]] = {root_name: []}
    joints: list[str] = []
    lim = robot.limits_deg()
    used: set[str] = {root_name}
    meshes: dict[str, tuple[Mesh, Mesh | None]] = {}
    head_of: dict[str, int] = {root_name: 0}
    physics = link_physics(robot)

    def mesh_for(name: str) -> tuple[Mesh, Mesh | None]:
        if name not in meshes:
            f = find_part(name, parts_dir)
            meshes[name] = (load_file(f, tolerance_mm, use_cache), None) if f else stand_in(name)
        return meshes[name]

    for i, p in enumerate(parts):
        if p.parent < 0:
            base_link, T_in = root_name, np.eye(4)
            # the root part is the root link's frame (its pose in the .rbt world is dropped)
        else:
            base_link, T_in = link_of[p.parent], T_link[p.parent] @ p.T
        body, horn = mesh_for(p.name)
        if p.joint >= 0 and p.motor_id is not None:
            name = (
                COMMUNITY.get(p.motor_id, f"joint_{p.motor_id}")
                if robot.name.startswith("Premium")
                else f"joint_{p.motor_id}"
            )
            child = f"{name}_link"
            while child in used:
                child += "_"
            used.add(child)
            links[child] = []
            head_of[child] = i
            link_of[i], T_link[i] = child, np.eye(4)
            axis = np.zeros(3)
            axis[p.axis] = p.sign
            j = robot.motor_ids.index(p.motor_id)
            lo, hi = np.radians(lim[j])
            joints.append(
                f'  <joint name={quoteattr(name + "_joint")} type="revolute">\n'
                f"    <parent link={quoteattr(base_link)}/>\n    <child link={quoteattr(child)}/>\n"
                f'    {_origin(T_in)}\n    <axis xyz="{axis[0]:g} {axis[1]:g} {axis[2]:g}"/>\n'
                f'    <limit lower="{lo:.9g}" upper="{hi:.9g}" effort="1.5" velocity="5.9"/>\n  </joint>'
            )
            moving, fixed = (body, horn) if p.motor_type != "horn" else (horn, body)
            if moving is not None:
                links[child].append((moving, np.eye(4)))
            if fixed is not None:
                links[base_link].append((fixed, T_in))
        else:
            link_of[i], T_link[i] = base_link, T_in
            links[base_link].append((body, T_in))
    for name, fr in tree.frames.items():
        if fr.part < 0 or name.startswith(("part:", "j")) or name == root_name:
            continue
        child = name if name not in used else f"{name}_frame"
        used.add(child)
        links[child] = []
        joints.append(
            f'  <joint name={quoteattr(child + "_fixed")} type="fixed">\n'
            f"    <parent link={quoteattr(link_of[fr.part])}/>\n"
            f"    <child link={quoteattr(child)}/>\n    {_origin(T_link[fr.part] @ fr.offset)}\n  </joint>"
        )
    files: dict[str, bytes] = {}
    out = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot.name or 'robot')}>"]
    for lname, items in links.items():
        body = []
        ph = physics.get(head_of[lname]) if lname in head_of else None
        if ph is not None:
            body.append(_inertial(ph))
        if items and mesh_dir is not None:
            merged = merge(*[Mesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces) for m, T in items])
            rel = f"{mesh_dir}/{lname}.stl"
            files[rel] = _stl(merged)
            body.append(f"    <visual>\n      <geometry><mesh filename={quoteattr(rel)}/></geometry>\n    </visual>")
        if ph is not None:
            x, y, z = (ph.box_center_mm * MM).tolist()
            a, b, c = (ph.box_size_mm * MM).tolist()
            body.append(
                f'    <collision name={quoteattr(lname + ("_sole" if ph.sole else "_box"))}>\n'
                f'      <origin xyz="{x:.9g} {y:.9g} {z:.9g}" rpy="0 0 0"/>\n'
                f'      <geometry><box size="{a:.9g} {b:.9g} {c:.9g}"/></geometry>\n    </collision>'
            )
        if body:
            out.append(f"  <link name={quoteattr(lname)}>\n" + "\n".join(body) + "\n  </link>")
        else:
            out.append(f"  <link name={quoteattr(lname)}/>")
    out += joints
    out.append("</robot>")
    return "\n".join(out) + "\n", files


def write(robot: Robot, tree: TreeKinematics, path: str | os.PathLike[str], **kw) -> list[str]:
    p = Path(path)
    mesh_dir = f"{p.stem}_meshes"
    text, files = dumps(robot, tree, mesh_dir, **kw)
    (p.parent / mesh_dir).mkdir(parents=True, exist_ok=True)
    for rel, data in files.items():
        write_atomic(p.parent / rel, data)
    write_atomic(p, text.encode("utf-8"))
    return [str(p)] + [str(p.parent / r) for r in files]


__all__ = ["write", "dumps", "COMMUNITY"]
