"""The robot as links and joints, the shape shared by the URDF and MJCF writers.

A link is a rigid group of parts between motors: the root group (named ``torso`` when the model
has that frame) and one link per motor part, whose frame is that part's frame. Each joint turns
its link about the motor's axis; at zero angle the link sits at ``T_parent_link`` in its
parent. A motor's body turns with its link and its horn stays on the parent, or the other way
round for a horn-mounted motor (``motor_type="horn"``). Named frames hang on the link that
carries them (fixed child links in URDF, sites in MJCF).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..kinematics.tree import TreeKinematics
from ..model.robot import Robot
from .parts import Mesh, merge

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


@dataclass
class LinkSpec:
    """One link: ``head`` the part index whose frame is the link frame; ``parent`` the parent
    link's name (``None`` for the root); ``T_parent_link`` ``(4, 4)`` mm at zero angle; for a
    jointed link ``joint`` (name stem), ``motor_id``, ``axis`` ``(3,)`` unit in the link frame and
    ``limits_rad``; ``visuals`` the meshes ``(Mesh, T_link_mesh)`` it carries."""

    name: str
    head: int
    parent: str | None
    T_parent_link: np.ndarray
    joint: str | None = None
    motor_id: int | None = None
    axis: np.ndarray | None = None
    limits_rad: tuple[float, float] | None = None
    visuals: list[tuple[Mesh, np.ndarray]] = field(default_factory=list)


@dataclass(frozen=True)
class FrameSpec:
    """A named frame on a link: ``T_link_frame`` ``(4, 4)`` mm."""

    name: str
    link: str
    T_link_frame: np.ndarray


def joint_name(robot: Robot, motor_id: int) -> str:
    """The joint's name stem: the community names for the Premium type A, ``joint_<id>`` else."""
    if robot.name.startswith("Premium"):
        return COMMUNITY.get(motor_id, f"joint_{motor_id}")
    return f"joint_{motor_id}"


def merged_visual(link: LinkSpec) -> Mesh:
    """The link's visual meshes as one mesh in the link frame (mm)."""
    return merge(*[Mesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces) for m, T in link.visuals])


def structure(
    robot: Robot,
    tree: TreeKinematics,
    mesh_for: Callable[[str], tuple[Mesh, Mesh | None]] | None = None,
) -> tuple[list[LinkSpec], list[FrameSpec]]:
    """Links (parents before children) and named frames of ``robot``. ``mesh_for(part name)``
    gives ``(body, horn)`` meshes; without it the links carry no visuals."""
    parts = tree.parts
    root_name = "torso" if "torso" in tree.frames else (parts[0].name if parts else "base")
    root = LinkSpec(root_name, 0, None, np.eye(4))
    links: dict[str, LinkSpec] = {root_name: root}
    link_of: dict[int, str] = {}
    T_link: dict[int, np.ndarray] = {}  # each part's pose in its link's frame
    lim = robot.limits_deg()
    used = {root_name}
    for i, p in enumerate(parts):
        if p.parent < 0:
            base, T_in = root_name, np.eye(4)  # the root part is the root link's frame
        else:
            base, T_in = link_of[p.parent], T_link[p.parent] @ p.T
        body, horn = mesh_for(p.name) if mesh_for else (None, None)
        if p.joint >= 0 and p.motor_id is not None:
            name = joint_name(robot, p.motor_id)
            child = f"{name}_link"
            while child in used:
                child += "_"
            used.add(child)
            axis = np.zeros(3)
            axis[p.axis] = p.sign
            j = robot.motor_ids.index(p.motor_id)
            lo, hi = np.radians(lim[j])
            links[child] = LinkSpec(child, i, base, T_in, name, p.motor_id, axis, (float(lo), float(hi)))
            link_of[i], T_link[i] = child, np.eye(4)
            moving, fixed = (body, horn) if p.motor_type != "horn" else (horn, body)
            if moving is not None:
                links[child].visuals.append((moving, np.eye(4)))
            if fixed is not None:
                links[base].visuals.append((fixed, T_in))
        else:
            link_of[i], T_link[i] = base, T_in
            if body is not None:
                links[base].visuals.append((body, T_in))
    frames = [
        FrameSpec(name, link_of[fr.part], T_link[fr.part] @ fr.offset)
        for name, fr in tree.frames.items()
        if fr.part >= 0 and not name.startswith("part:") and not re.fullmatch(r"j\d+", name) and name != root_name
    ]
    return list(links.values()), frames


__all__ = ["COMMUNITY", "FrameSpec", "LinkSpec", "joint_name", "merged_visual", "structure"]
