"""Forward kinematics of any ``.rbt`` part tree, batch-first.

A part's pose in its parent is ``T_parent_part = T · J(θ)`` where ``T`` is the file's 3×4 and
``J(θ)`` the rotation of its motor (if it has one) about the motor's local axis (``+z`` by
default; the model says which, per motor). Children and the moving side turn with the joint.

Named frames:

* ``world``: the file's root frame;
* every ``<Frame name=…>`` of the model (the built-in model names the report's frames);
* ``j<id>``: the joint frame of each motor part (after its rotation);
* ``part:<k>``: the k-th part in document order (depth first).

The default reference of a frame is the nearest *base* frame above it (``torso`` for the arms,
``pelvis`` for the legs in the built-in model), or ``world``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FrameError
from ..model.robot import Robot
from .transforms import Array, invert, rot_axis


@dataclass(frozen=True)
class FrameInfo:
    name: str
    part: int  # index into TreeKinematics.parts; -1 for world
    offset: Array  # (4, 4) pose of the frame in its part's frame
    base: bool
    default_ref: str


@dataclass(frozen=True)
class PartInfo:
    name: str
    parent: int
    T: Array  # (4, 4)
    joint: int  # index into motor_ids, or -1
    axis: int  # 0, 1, 2
    sign: float
    motor_id: int | None
    motor_type: str | None


class TreeKinematics:
    """The compiled part tree of a :class:`Robot` (immutable; build once, evaluate many)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.motor_ids = robot.motor_ids
        id_index = {m: i for i, m in enumerate(self.motor_ids)}
        axes = {m.id: m.axis for m in robot.motors}
        parts: list[PartInfo] = []
        frames: dict[str, FrameInfo] = {}
        base_above: list[str] = []  # per part: the nearest base frame at or above it
        frames["world"] = FrameInfo("world", -1, np.eye(4), True, "world")

        def visit(part, parent: int) -> None:
            idx = len(parts)
            joint = id_index.get(part.motor_id, -1) if part.motor_id is not None else -1
            ax = axes.get(part.motor_id, "+z") if joint >= 0 else "+z"
            parts.append(
                PartInfo(
                    part.name,
                    parent,
                    part.matrix,
                    joint,
                    "xyz".index(ax[1]),
                    -1.0 if ax[0] == "-" else 1.0,
                    part.motor_id,
                    part.motor_type,
                )
            )
            inherited = base_above[parent] if parent >= 0 else "world"
            own_base = next((f.name for f in part.frames if f.base), None)
            for f in part.frames:
                ref = inherited if f.base or own_base is None else own_base
                frames[f.name] = FrameInfo(f.name, idx, f.matrix, f.base, ref)
            base_above.append(own_base or inherited)
            if part.motor_id is not None and joint >= 0:
                frames.setdefault(
                    f"j{part.motor_id}", FrameInfo(f"j{part.motor_id}", idx, np.eye(4), False, base_above[idx])
                )
            frames[f"part:{idx}"] = FrameInfo(f"part:{idx}", idx, np.eye(4), False, base_above[idx])
            for c in part.children:
                visit(c, idx)

        for p in robot.parts:
            visit(p, -1)
        self.parts = tuple(parts)
        self.frames = frames
        self.named = tuple(f.name for p in robot.iter_parts() for f in p[0].frames)

    # -- frames ----------------------------------------------------------------------------------
    def named_frames(self) -> list[str]:
        """The model's named frames (``<Frame>`` names), in document order."""
        return list(self.named)

    def frame(self, name: str) -> FrameInfo:
        try:
            return self.frames[name]
        except KeyError:
            import difflib

            known = ", ".join(n for n in self.named[:40] if n)
            close = difflib.get_close_matches(name, [n for n in self.named if n] + ["world"], n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise FrameError(f"unknown frame {name!r}; {hint}known frames: {known}, j<id>, part:<k>, world") from None

    def default_ref(self, name: str) -> str:
        return self.frame(name).default_ref

    def _ancestors(self, part_indices: set[int]) -> list[int]:
        need: set[int] = set()
        for i in part_indices:
            while i >= 0 and i not in need:
                need.add(i)
                i = self.parts[i].parent
        return sorted(need)  # parents come before children in document order

    def part_poses(self, q_rad: Array, parts: set[int] | None = None) -> dict[int, Array]:
        """World poses of parts (and their ancestors).

        ``q_rad``: ``(..., n)`` radians in :attr:`motor_ids` order. Returns ``{part index:
        (..., 4, 4)}`` for the requested parts (all when ``None``) and every ancestor.
        """
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape[-1] != len(self.motor_ids):
            raise ValueError(f"expected {len(self.motor_ids)} joint values, got {q.shape[-1]}")
        batch = q.shape[:-1]
        order = range(len(self.parts)) if parts is None else self._ancestors(parts)
        out: dict[int, Array] = {}
        for i in order:
            p = self.parts[i]
            T = p.T if p.parent < 0 else out[p.parent] @ p.T
            if p.joint >= 0:
                T = T @ rot_axis(p.sign * q[..., p.joint], p.axis)
            out[i] = np.broadcast_to(T, batch + (4, 4)) if T.ndim == 2 else T
        return out

    def world_poses(self, names: list[str], q_rad: Array) -> dict[str, Array]:
        """``{frame: T_world_frame (..., 4, 4)}`` for the named frames."""
        infos = [self.frame(n) for n in names]
        poses = self.part_poses(q_rad, {f.part for f in infos if f.part >= 0})
        batch = np.asarray(q_rad).shape[:-1]
        out = {}
        for f in infos:
            if f.part < 0:
                out[f.name] = np.broadcast_to(np.eye(4), batch + (4, 4))
            else:
                out[f.name] = poses[f.part] @ f.offset
        return out

    def relative(
        self, names: list[str], q_rad: Array, relative_to: str | dict[str, str] | None = None
    ) -> dict[str, tuple[str, Array]]:
        """``{frame: (reference, T_ref_frame (..., 4, 4))}``.

        ``relative_to``: one reference for all, a per-frame mapping, or ``None`` for each
        frame's default reference.
        """
        refs = {}
        for n in names:
            if relative_to is None:
                refs[n] = self.default_ref(n)
            elif isinstance(relative_to, str):
                refs[n] = relative_to
            else:
                refs[n] = relative_to.get(n) or self.default_ref(n)
        world = self.world_poses(sorted(set(names) | set(refs.values())), q_rad)
        inv = {r: invert(world[r]) for r in set(refs.values())}
        return {n: (refs[n], inv[refs[n]] @ world[n]) for n in names}
