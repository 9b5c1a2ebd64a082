"""Kinematics of the Premium type A and of any ``.rbt`` part tree (pure numpy, batch-first): the
compiled tree (:mod:`.tree`), the report's corrected chains (:mod:`.chains`), closed-form and
numeric IK (:mod:`.ik`, :mod:`.legs`, :mod:`.solve`, :mod:`.numeric_ik`), mass and balance
(:mod:`.mass`, :mod:`.balance`) and workspaces (:mod:`.workspace`). Above ``model``; below
everything that moves or draws the robot.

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
    if frames and relative_to in (None, "pelvis") and getattr(q_deg, "ndim", None) in (1, 2):
        # leg frames: the closed form (~5 µs a single pose; a batch without the tree's other parts)
        fast = (_single_legs if q_deg.ndim == 1 else _batch_legs)(robot, q_deg, frames)
        if fast is not None:
            return fast
    tree = tree_of(robot)
    names = list(frames) if frames else tree.named_frames() or sorted(tree.frames)
    return tree.relative(names, np.radians(np.asarray(q_deg, dtype=np.float64)), relative_to)


_LEG_FRAMES = {"r_foot": ("r", "foot"), "l_foot": ("l", "foot"), "r_ankle": ("r", "ankle"), "l_ankle": ("l", "ankle")}


def _leg_columns(robot: Robot) -> dict[str, list[int]] | None:
    """The columns of each leg's joints when the closed forms serve ``robot``, else None (kept
    on the model object: hashing a model for a cache key costs more than the FK)."""
    cached = robot.__dict__.get("_leg_columns", False)
    if cached is not False:
        return cached
    from .ik import LIMB_IDS
    from .solve import closed_form_serves

    cols = None
    if closed_form_serves(robot):
        ids = robot.motor_ids
        cols = {s: [ids.index(m) for m in LIMB_IDS[f"{s}_leg"]] for s in ("r", "l")}
    robot.__dict__["_leg_columns"] = cols  # a frozen dataclass: its __dict__ still takes a cache
    return cols


def _batch_legs(robot: Robot, q_deg: Array, frames: list[str]) -> dict[str, tuple[str, Array]] | None:
    if not all(f in _LEG_FRAMES for f in frames) or q_deg.shape[-1] != len(robot.motor_ids):
        return None
    cols = _leg_columns(robot)
    if cols is None:
        return None
    from .legs import leg_pose

    q = np.radians(np.asarray(q_deg, dtype=np.float64))
    out = {}
    for f in frames:
        side, which = _LEG_FRAMES[f]
        out[f] = ("pelvis", leg_pose(q[:, cols[side]], side, which))
    return out


def _single_legs(robot: Robot, q_deg: Array, frames: list[str]) -> dict[str, tuple[str, Array]] | None:
    if not all(f in _LEG_FRAMES for f in frames) or len(q_deg) != len(robot.motor_ids):
        return None
    cols = _leg_columns(robot)
    if cols is None:
        return None
    from .legs import leg_pose

    q = np.radians(np.asarray(q_deg, dtype=np.float64)).tolist()
    out = {}
    for f in frames:
        side, which = _LEG_FRAMES[f]
        out[f] = ("pelvis", leg_pose([q[j] for j in cols[side]], side, which))
    return out
