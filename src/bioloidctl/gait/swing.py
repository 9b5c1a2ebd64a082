"""Smooth profiles of a step: zero velocity at both ends (a cycloid), for the swing foot's travel
and lift and for the ZMP's start and stop shifts."""

from __future__ import annotations

import numpy as np


def cycloid(s: np.ndarray) -> np.ndarray:
    """Fraction of the way travelled at phase ``s`` ∈ [0, 1]: ``s − sin(2πs)/2π`` (0 → 1, zero
    velocity and acceleration at both ends, peak speed twice the mean at s = ½)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s - np.sin(2.0 * np.pi * s) / (2.0 * np.pi)


def lift(s: np.ndarray, height: float) -> np.ndarray:
    """Height of the swing foot at phase ``s``: ``h (1 − cos 2πs) / 2`` (0 at both ends, ``h`` at
    s = ½, zero vertical speed at lift-off and landing)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return height * (1.0 - np.cos(2.0 * np.pi * s)) / 2.0


def smoothstep(s: np.ndarray) -> np.ndarray:
    """``(1 − cos πs) / 2``: 0 → 1 with zero velocity at both ends."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return (1.0 - np.cos(np.pi * s)) / 2.0


__all__ = ["cycloid", "lift", "smoothstep"]
