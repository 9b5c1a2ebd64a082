"""Homogeneous transforms, batch-first (pure numpy).

Conventions: a transform is an array of shape ``(..., 4, 4)``; ``T_a_b`` is the pose of frame
``b`` in frame ``a`` (it maps ``b`` coordinates into ``a``), so ``T_a_c = T_a_b @ T_b_c``.
Angles are radians here; degrees are converted at the interfaces.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

__all__ = [
    "Array",
    "rot_axis",
    "rot_x",
    "rot_y",
    "rot_z",
    "translation",
    "from_3x4",
    "invert",
    "is_rotation",
    "sincos",
    "sincos_into",
    "SinCosWorkspace",
]


def rot_axis(theta: ArrayLike, axis: int) -> Array:
    """Rotation about axis 0, 1 or 2 (x, y, z) by ``theta`` (rad): ``(...,)`` → ``(..., 4, 4)``."""
    t = np.asarray(theta, dtype=np.float64)
    c, s = np.cos(t), np.sin(t)
    out = np.zeros(t.shape + (4, 4))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., 3, 3] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def rot_x(theta: ArrayLike) -> Array:
    """Rotation about x by ``theta`` (rad), shape ``(...,)`` → ``(..., 4, 4)``."""
    return rot_axis(theta, 0)


def rot_y(theta: ArrayLike) -> Array:
    """Rotation about y by ``theta`` (rad), shape ``(...,)`` → ``(..., 4, 4)``."""
    return rot_axis(theta, 1)


def rot_z(theta: ArrayLike) -> Array:
    """Rotation about z by ``theta`` (rad), shape ``(...,)`` → ``(..., 4, 4)``."""
    return rot_axis(theta, 2)


def translation(x: float, y: float, z: float) -> Array:
    """Pure translation, shape ``(4, 4)``."""
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def from_3x4(values: ArrayLike) -> Array:
    """Row-major 3×4 (12 numbers, or a 3×4 nested list) → ``(4, 4)``."""
    m = np.asarray(values, dtype=np.float64).reshape(3, 4)
    out = np.eye(4)
    out[:3, :] = m
    return out


def invert(T: ArrayLike) -> Array:
    """Inverse of rigid transforms, ``(..., 4, 4)`` → ``(..., 4, 4)`` (uses Rᵀ, exact for rotations)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def is_rotation(R: ArrayLike, tol: float = 1e-6) -> NDArray[np.bool_]:
    """Whether ``R`` (``(..., 3, 3)``) is a proper rotation: ‖RᵀR − I‖∞ ≤ tol and det ≈ +1."""
    R = np.asarray(R, dtype=np.float64)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(R)
    return (err <= tol) & (np.abs(det - 1.0) <= tol)


# --- fast, accurate sin/cos for large batches --------------------------------------------------
# numpy evaluates float64 sin and cos with the scalar C library (~10-20 ns an element) but tan with
# SIMD code (~3 ns). With t = tan(θ/2): sin θ = 2t/(1+t²), cos θ = (1−t²)/(1+t²), accurate to a
# couple of ulp for every finite θ (t never overflows: |tan| of a double stays below ~1e16).


class SinCosWorkspace:
    """Scratch buffers for :func:`sincos_into` on arrays of one shape (no allocation per call)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = shape
        self.t = np.empty(shape)
        self.t2 = np.empty(shape)


def sincos_into(theta: Array, s: Array, c: Array, ws: SinCosWorkspace) -> None:
    """``s[:] = sin θ``, ``c[:] = cos θ`` using the buffers of ``ws`` (a couple of ulp)."""
    t, t2 = ws.t, ws.t2
    np.multiply(theta, 0.5, out=t)
    np.tan(t, out=t)
    np.multiply(t, t, out=t2)
    np.add(t2, 1.0, out=c)
    np.reciprocal(c, out=c)  # 1/(1+t²)
    np.multiply(t, c, out=s)
    s += s
    np.subtract(1.0, t2, out=t2)
    c *= t2


def sincos(theta: ArrayLike) -> tuple[Array, Array]:
    """``(sin θ, cos θ)`` of an array of radians, shape kept; a couple of ulp accurate."""
    t = np.ascontiguousarray(theta, dtype=np.float64)
    s, c = np.empty_like(t), np.empty_like(t)
    sincos_into(t, s, c, SinCosWorkspace(t.shape))
    return s, c
