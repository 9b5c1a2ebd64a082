"""The report's kinematic chains of the Premium type A, as corrected in ``docs/errata.md``.

Each limb is a sequence of steps from its base frame (torso ``To`` for the arms, pelvis ``Pel``
for the legs): a constant rigid transform, or a joint rotation ``Rz(sign·θ_id)`` about the local z
axis. The step list is the single source of the geometry: the built-in ``.rbt`` is generated from
it, the closed forms and the tests check against it.

Lengths are millimetres, ``k = √2/2`` exactly (never the report's 0.707).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .transforms import Array, from_3x4, rot_z

# Lengths, eq 4 and eq 21 (mm).
LENGTHS: dict[str, float] = {
    "L0": 47.0,
    "L1": 14.5,
    "L2": 25.0,
    "L3": 67.5,
    "L4": 74.5,
    "L5": 38.5,
    "L6": 31.0,
    "L7": 75.0,
    "L8": 14.5,
    "L9": 29.5,
}
#: Torso → pelvis: a pure translation 89.5 mm down (the only consistent reading of eq 1).
TORSO_TO_PELVIS_Y = -89.5
K = float(np.sqrt(0.5))


@dataclass(frozen=True)
class Fixed:
    """A constant transform step reaching ``frame`` (the report's name)."""

    frame: str
    T: Array


@dataclass(frozen=True)
class Joint:
    """A joint step ``Rz(sign·θ)`` of motor ``motor_id`` reaching ``frame``."""

    frame: str
    motor_id: int
    sign: int


Step = Fixed | Joint


@dataclass(frozen=True)
class Chain:
    """One limb: ``base`` frame name and its steps, in order from the base."""

    name: str
    base: str
    steps: tuple[Step, ...]

    @property
    def motor_ids(self) -> tuple[int, ...]:
        return tuple(s.motor_id for s in self.steps if isinstance(s, Joint))

    @property
    def signs(self) -> tuple[int, ...]:
        return tuple(s.sign for s in self.steps if isinstance(s, Joint))

    def frames(self, q_rad: Array) -> dict[str, Array]:
        """Every frame of the chain in its base frame.

        ``q_rad``: ``(..., n)`` joint angles (rad) in the order of :attr:`motor_ids`.
        Returns ``{frame: T_base_frame}``, each ``(..., 4, 4)``.
        """
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape[-1] != len(self.motor_ids):
            raise ValueError(f"chain {self.name} needs {len(self.motor_ids)} angles, got {q.shape[-1]}")
        T = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4)).copy()
        out: dict[str, Array] = {}
        j = 0
        for s in self.steps:
            if isinstance(s, Fixed):
                T = T @ s.T
            else:
                T = T @ rot_z(s.sign * q[..., j])
                j += 1
            out[s.frame] = T
        return out

    def end(self, q_rad: Array) -> Array:
        """``(..., 4, 4)`` pose of the last frame in the base frame."""
        return self.frames(q_rad)[self.steps[-1].frame]


def _m(rows: list[list[float]]) -> Array:
    return from_3x4(rows)


def make_chains(lengths: dict[str, float] | None = None) -> dict[str, Chain]:
    """The four limbs with the given lengths (default :data:`LENGTHS`; others keep their value),
    e.g. to sweep a link length."""
    L = {**LENGTHS, **(lengths or {})}
    k = K
    RIGHT_ARM = Chain(
        "r_arm",
        "To",
        (
            Fixed("BrDr0", _m([[0, 0, -1, -L["L0"]], [1, 0, 0, 0], [0, -1, 0, 0]])),  # eq 2
            Joint("BrDr1", 1, +1),
            Fixed("BrDr2", _m([[0, 0, 1, 0], [-1, 0, 0, -L["L1"]], [0, -1, 0, L["L2"]]])),
            Joint("BrDr3", 3, -1),
            Fixed("BrDr4", _m([[1, 0, 0, 0], [0, 1, 0, -L["L3"]], [0, 0, 1, 0]])),  # eq 3
            Joint("BrDr5", 5, -1),
            Fixed("BrDr6", _m([[0, 0, 1, 0], [1, 0, 0, -L["L4"]], [0, 1, 0, 0]])),
        ),
    )

    LEFT_ARM = Chain(
        "l_arm",
        "To",
        (
            Fixed("BrIz0", _m([[0, 0, 1, L["L0"]], [1, 0, 0, 0], [0, 1, 0, 0]])),  # eq 11
            Joint("BrIz1", 2, +1),
            Fixed("BrIz2", _m([[0, 0, 1, 0], [-1, 0, 0, L["L1"]], [0, -1, 0, L["L2"]]])),
            Joint("BrIz3", 4, -1),
            Fixed("BrIz4", _m([[1, 0, 0, 0], [0, 1, 0, -L["L3"]], [0, 0, 1, 0]])),  # eq 12
            Joint("BrIz5", 6, -1),
            # eq 12's end matrix (eq 14 is a copy of the right arm's and is wrong)
            Fixed("BrIz6", _m([[0, 0, -1, 0], [-1, 0, 0, -L["L4"]], [0, 1, 0, 0]])),
        ),
    )

    RIGHT_LEG = Chain(
        "r_leg",
        "Pel",
        (
            Fixed("PrDr0", _m([[-1, 0, 0, -L["L5"]], [0, 0, -1, 0], [0, -1, 0, 0]])),  # eq 17
            Joint("PrDr1", 7, +1),
            Fixed("PrDr2", _m([[k, 0, -k, 0], [k, 0, k, 0], [0, -1, 0, L["L6"]]])),
            Joint("PrDr3", 9, -1),
            Fixed("PrDr4", _m([[0, 0, -1, 0], [1, 0, 0, 0], [0, -1, 0, 0]])),  # eq 18
            Joint("PrDr5", 11, +1),
            Fixed("PrDr6", _m([[-1, 0, 0, -L["L7"]], [0, -1, 0, -L["L8"]], [0, 0, 1, 0]])),
            Joint("PrDr7", 13, -1),
            Fixed("PrDr8", _m([[0, 1, 0, L["L7"]], [-1, 0, 0, -L["L8"]], [0, 0, 1, 0]])),  # eq 19
            Joint("PrDr9", 15, -1),
            Fixed("PrDr10", _m([[0, 0, -1, 0], [1, 0, 0, 0], [0, -1, 0, 0]])),
            Joint("PrDr11", 17, +1),
            Fixed("PrDr12", _m([[0, -1, 0, L["L9"]], [-1, 0, 0, 0], [0, 0, -1, 0]])),  # eq 20
        ),
    )

    # eqs 37-40 with the frame names corrected (the printed names are garbled).
    LEFT_LEG = Chain(
        "l_leg",
        "Pel",
        (
            Fixed("PrIz0", _m([[1, 0, 0, L["L5"]], [0, 0, -1, 0], [0, 1, 0, 0]])),
            Joint("PrIz1", 8, +1),
            Fixed("PrIz2", _m([[-k, 0, -k, 0], [k, 0, -k, 0], [0, -1, 0, L["L6"]]])),
            Joint("PrIz3", 10, -1),
            Fixed("PrIz4", _m([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0]])),
            Joint("PrIz5", 12, +1),
            Fixed("PrIz6", _m([[1, 0, 0, -L["L7"]], [0, 1, 0, L["L8"]], [0, 0, 1, 0]])),
            Joint("PrIz7", 14, -1),
            Fixed("PrIz8", _m([[0, -1, 0, -L["L7"]], [1, 0, 0, -L["L8"]], [0, 0, 1, 0]])),
            Joint("PrIz9", 16, -1),
            Fixed("PrIz10", _m([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0]])),
            Joint("PrIz11", 18, +1),
            Fixed("PrIz12", _m([[0, -1, 0, L["L9"]], [-1, 0, 0, 0], [0, 0, -1, 0]])),
        ),
    )
    return {c.name: c for c in (RIGHT_ARM, LEFT_ARM, RIGHT_LEG, LEFT_LEG)}


CHAINS: dict[str, Chain] = make_chains()
RIGHT_ARM, LEFT_ARM, RIGHT_LEG, LEFT_LEG = (CHAINS[n] for n in ("r_arm", "l_arm", "r_leg", "l_leg"))


#: Foot corners in the foot (sole) frame 12, mm (kinematics.md §11 reading (a)). Right foot;
#: the left foot is the mirror image (x → −x).
RIGHT_FOOT_CORNERS: dict[str, tuple[float, float, float]] = {
    "p1": (28.0, 0.0, 45.0),
    "p2": (-28.0, 0.0, 45.0),
    "p3": (28.0, 0.0, -48.0),
    "p4": (-28.0, 0.0, -48.0),
}

#: Mirror of the frame x → −x, as a 4×4 (``M T M`` mirrors a pose).
MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])
