"""Kinematics of the Premium type A and of any ``.rbt`` part tree (pure numpy, batch-first).

Interfaces take degrees and millimetres; the math inside is radians.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model.robot import Robot
from .rpy import matrix_to_pry, pry_to_matrix
from .transforms import Array
from .tree import TreeKinematics

__all__ = ["fk", "tree_of", "mass_of", "matrix_to_pry", "pry_to_matrix", "TreeKinematics"]


@lru_cache(maxsize=8)
def tree_of(robot: Robot) -> TreeKinematics:
    """The compiled :class:`TreeKinematics` of a model (cached)."""
    return TreeKinematics(robot)


@lru_cache(maxsize=8)
def mass_of(robot: Robot):
    """The compiled :class:`~bioloidctl.kinematics.mass.MassKinematics` of a model (cached)."""
    from .mass import MassKinematics

    return MassKinematics(robot, tree_of(robot))


def fk(
    robot: Robot,
    q_deg: Array,
    frames: list[str] | None = None,
    relative_to: str | None = None,
) -> dict[str, tuple[str, Array]]:
    """Forward kinematics of named frames.

    ``q_deg``: ``(..., n)`` degrees in ``robot.motor_ids`` order. ``frames``: names (default:
    the model's named frames). ``relative_to``: one reference frame for all, or ``None`` for
    each frame's default (torso for arm frames, pelvis for leg frames in the built-in model).
    Returns ``{frame: (reference, T_ref_frame (..., 4, 4))}`` in millimetres.
    """
    tree = tree_of(robot)
    names = list(frames) if frames else tree.named_frames() or sorted(tree.frames)
    return tree.relative(names, np.radians(np.asarray(q_deg, dtype=np.float64)), relative_to)
