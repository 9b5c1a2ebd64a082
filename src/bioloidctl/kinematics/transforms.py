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
# numpy evaluates float64 sin/cos with the scalar C library (~10 ns an element). For large batches
# (FK, IK, workspace sweeps) we use an exact table e^{ia} of 2^14 angles a = k·2π/2^14 and a short
# series of the residual r = θ − a, |r| ≤ π/2^14: sin r = r − r³/6, cos r = 1 − r²/2 (the dropped
# terms are below 6e-17), then sin θ = sin a cos r + cos a sin r. The index k comes from the
# round-to-nearest bits of θ·2^14/2π + 1.5·2^52. Accuracy: a few ulp (checked in the tests).

_TABLE_N = 1 << 14
_TABLE_STEP = 2.0 * np.pi / _TABLE_N
_TABLE_SCALE = _TABLE_N / (2.0 * np.pi)
_TABLE = np.exp(1j * np.arange(_TABLE_N) * _TABLE_STEP)  # cos a + i sin a
_MAGIC = 1.5 * 2.0**52


class SinCosWorkspace:
    """Scratch buffers for :func:`sincos_into` on arrays of one shape (no allocation per call)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = shape
        self.u = np.empty(shape)
        self.r = np.empty(shape)
        self.r2 = np.empty(shape)
        self.sr = np.empty(shape)
        self.z = np.empty(shape, dtype=np.complex128)
        self.idx = np.empty(shape, dtype=np.int64)


def sincos_into(theta: Array, s: Array, c: Array, ws: SinCosWorkspace) -> None:
    """``s[:] = sin θ``, ``c[:] = cos θ`` using the buffers of ``ws``.

    Accurate to a few ulp for ``|θ|`` ≲ 100 rad (the error grows as |θ|·1e-16).
    """
    u, r, r2, sr, z, idx = ws.u, ws.r, ws.r2, ws.sr, ws.z, ws.idx
    np.multiply(theta, _TABLE_SCALE, out=u)
    u += _MAGIC
    np.bitwise_and(u.view(np.int64), _TABLE_N - 1, out=idx)  # low bits: round(θ/step) mod 2^14
    _TABLE.take(idx, out=z, mode="clip")
    u -= _MAGIC
    np.multiply(u, -_TABLE_STEP, out=r)
    r += theta
    np.multiply(r, r, out=r2)
    np.multiply(r2, -1.0 / 6.0, out=sr)
    sr += 1.0
    sr *= r  # sin r
    r2 *= -0.5
    r2 += 1.0  # cos r
    ca, sa = z.real, z.imag
    np.multiply(sa, r2, out=s)
    np.multiply(ca, sr, out=u)
    s += u
    np.multiply(ca, r2, out=c)
    np.multiply(sa, sr, out=u)
    c -= u


def sincos(theta: ArrayLike) -> tuple[Array, Array]:
    """``(sin θ, cos θ)`` of an array of radians, shape kept; a few ulp accurate for |θ| ≲ 100 rad."""
    t = np.ascontiguousarray(theta, dtype=np.float64)
    s, c = np.empty_like(t), np.empty_like(t)
    sincos_into(t, s, c, SinCosWorkspace(t.shape))
    return s, c
