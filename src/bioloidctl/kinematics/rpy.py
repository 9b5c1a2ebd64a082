"""Pitch-roll-yaw angles of the report, corrected (kinematics.md §4).

``O = Rx(θ) Rz(φ) Ry(ψ)``: pitch θ about x, then roll φ about the new z, then yaw ψ about the
new y (intrinsic rotations). Ranges: θ, ψ ∈ (−π, π], φ ∈ [−π/2, π/2]. At gimbal lock
(φ = ±90°, R12 = ∓1) the convention is ψ = 0 and θ = atan2(−R23, R33).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .transforms import Array

__all__ = ["pry_to_matrix", "matrix_to_pry", "GIMBAL_EPS"]

#: Below this value of cos φ the extraction takes the gimbal-lock branch.
GIMBAL_EPS = 1e-12


def pry_to_matrix(pry: ArrayLike) -> Array:
    """``(..., 3)`` radians (pitch θ, roll φ, yaw ψ) → ``(..., 3, 3)`` rotation ``Rx(θ)Rz(φ)Ry(ψ)``."""
    a = np.asarray(pry, dtype=np.float64)
    st, ct = np.sin(a[..., 0]), np.cos(a[..., 0])
    sf, cf = np.sin(a[..., 1]), np.cos(a[..., 1])
    sp, cp = np.sin(a[..., 2]), np.cos(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = cf * cp
    R[..., 0, 1] = -sf
    R[..., 0, 2] = cf * sp
    R[..., 1, 0] = ct * sf * cp + st * sp
    R[..., 1, 1] = ct * cf
    R[..., 1, 2] = ct * sf * sp - st * cp
    R[..., 2, 0] = st * sf * cp - ct * sp
    R[..., 2, 1] = st * cf
    R[..., 2, 2] = st * sf * sp + ct * cp
    return R


def matrix_to_pry(R: ArrayLike) -> Array:
    """``(..., 3, 3)`` rotation (or ``(..., 4, 4)`` transform) → ``(..., 3)`` radians (θ, φ, ψ).

    Uses the standard ``atan2(y, x)``; the report's printed formulas swap the arguments.
    """
    R = np.asarray(R, dtype=np.float64)[..., :3, :3]
    r12 = R[..., 0, 1]
    cphi = np.hypot(R[..., 0, 0], R[..., 0, 2])
    phi = np.arctan2(-r12, cphi)
    lock = cphi <= GIMBAL_EPS
    theta = np.where(lock, np.arctan2(-R[..., 1, 2], R[..., 2, 2]), np.arctan2(R[..., 2, 1], R[..., 1, 1]))
    psi = np.where(lock, 0.0, np.arctan2(R[..., 0, 2], R[..., 0, 0]))
    out = np.stack([theta, phi, psi], axis=-1)
    # atan2 returns [-π, π]; fold -π to +π so the range is (−π, π].
    out[..., 0] = np.where(out[..., 0] <= -np.pi, np.pi, out[..., 0])
    out[..., 2] = np.where(out[..., 2] <= -np.pi, np.pi, out[..., 2])
    return out
