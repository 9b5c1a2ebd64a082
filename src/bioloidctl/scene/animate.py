"""Animations of a composed scene: motor nodes turning through joint-angle trajectories."""

from __future__ import annotations

import numpy as np

from ..kinematics.transforms import rot_axis
from ..kinematics.tree import TreeKinematics
from .compose import Scene
from .gltf import Animation


def joint_animation(scene: Scene, tree: TreeKinematics, name: str, times: np.ndarray, q_deg: np.ndarray) -> Animation:
    """``q_deg``: ``(K, n)`` in the model's motor order at ``times`` ``(K,)`` seconds."""
    q = np.radians(q_deg)
    rotations: dict[int, np.ndarray] = {}
    for idx, node in enumerate(scene.nodes):
        if node.part_index is None:
            continue
        p = tree.parts[node.part_index]
        if p.joint < 0:
            continue
        J = rot_axis(p.sign * q[:, p.joint], p.axis)[:, :3, :3]
        rotations[idx] = p.T[:3, :3] @ J
        # the motor's fixed side is a child node with J⁻¹: it must turn back the other way
        for cidx, child in enumerate(scene.nodes):
            if child.parent == idx and child.name.startswith(node.name.split(" #")[0] + " fixed side"):
                rotations[cidx] = np.swapaxes(J, -1, -2)
    return Animation(name, np.asarray(times, dtype=np.float64), rotations)


def with_root_motion(anim: Animation, scene: Scene, T_ground_world: np.ndarray) -> Animation:
    """``anim`` with the scene's root nodes carried by ``T_ground_world`` ``(K, 4, 4)`` mm (the
    robot's world frame in an inertial ground frame at each key time). The scene's roots are set
    to the first key frame and its floor to the ground frame's z = 0 (so that writers do not lift
    the robot a second time)."""
    for idx, node in enumerate(scene.nodes):
        if node.parent >= 0:
            continue
        if node.T_rbt is None:
            node.T_rbt = node.T.copy()
        T = T_ground_world @ node.T_rbt
        node.T = T[0].copy()  # the still scene is the first frame, in the ground frame too
        R = T[:, :3, :3]
        if idx in anim.rotations:  # a jointed root: its joint turns inside the carried frame
            R = T_ground_world[:, :3, :3] @ anim.rotations[idx]
        anim.rotations[idx] = R
        anim.translations[idx] = T[:, :3, 3]
    scene.ground_z_mm = 0.0  # the root motion stands the soles on z = 0 of the ground frame
    return anim
