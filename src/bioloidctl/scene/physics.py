"""Physical properties of each link for the URDF (and MJCF) exporters: mass, centre of mass,
inertia tensor and collision boxes, from the model's mass table (``docs/mass.md``).

* Inertia: a uniform solid box about the link's centre of mass, axes of the link frame, sized as
  the link's collision box (a coarse but positive-definite and physically sized tensor; the
  source of the masses gives no inertias).
* Collision: one box per link, the box of its skeleton (joint origins and named frames) grown by
  :data:`PAD_MM`, each side at least :data:`MIN_SIDE_MM` (about an AX-12A). A link that carries
  a sole (frames ``<side>_foot_p1…p4``) gets the sole instead: the rectangle of its four corners,
  :data:`SOLE_MM` thick, on the sole plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import mass as massmod
from ..model.robot import Robot

PAD_MM = 12.0
MIN_SIDE_MM = 32.0
SOLE_MM = 6.0


@dataclass(frozen=True)
class LinkPhysics:
    """A link's physics in its head part's frame (mm, g): ``box_center_mm``/``box_size_mm``
    the collision box, ``inertia_g_mm2`` ``(3, 3)`` about the centre of mass; ``sole`` whether
    the box is a foot's sole."""

    name: str
    head: int
    mass_g: float
    com_mm: np.ndarray
    inertia_g_mm2: np.ndarray
    box_center_mm: np.ndarray
    box_size_mm: np.ndarray
    sole: bool
    foot: str | None = None  # the sole's frame (``<side>_foot``) when ``sole``


def _sole_box(flat: list, link: massmod.Link) -> tuple[np.ndarray, np.ndarray, str] | None:
    frames = {}
    for i, T in zip(link.parts, link.T_head_part):
        for f in flat[i][0].frames:
            frames[f.name] = T @ f.matrix
    for name in frames:
        if name.endswith("_foot"):
            corners = [frames.get(f"{name}_p{k}") for k in range(1, 5)]
            if all(c is not None for c in corners):
                up = frames[name][:3, 1]  # the sole frame's +y is up from the sole
                pts = np.array([c[:3, 3] for c in corners])
                pts = np.vstack([pts, pts + SOLE_MM * up])
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                return (lo + hi) / 2, hi - lo, name
    return None


def link_physics(robot: Robot) -> dict[int, LinkPhysics]:
    """``{head part index: LinkPhysics}`` for every link with a mass."""
    flat = massmod.flat_parts(robot)
    out = {}
    for ln in massmod.links(robot):
        m, c = massmod.link_mass(robot, ln, flat)
        if c is None:
            continue
        sole = _sole_box(flat, ln)
        foot = None
        if sole is not None:
            center, size, foot = sole
        else:
            lo, hi = ln.points.min(axis=0) - PAD_MM, ln.points.max(axis=0) + PAD_MM
            center, size = (lo + hi) / 2, np.maximum(hi - lo, MIN_SIDE_MM)
        a, b, d = size
        inertia = m / 12.0 * np.diag([b * b + d * d, a * a + d * d, a * a + b * b])
        out[ln.head] = LinkPhysics(ln.name, ln.head, m, c, inertia, center, size, sole is not None, foot)
    return out
