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
