"""Smooth profiles of a step: zero velocity at both ends (a cycloid, or a ramped profile whose
cruise lowers the peak speed), for the swing foot's travel and lift and for the ZMP's start and
stop shifts."""

from __future__ import annotations

import numpy as np


def cycloid(s: np.ndarray) -> np.ndarray:
    """Fraction of the way travelled at phase ``s`` ∈ [0, 1]: ``s − sin(2πs)/2π`` (0 → 1, zero
    velocity and acceleration at both ends, peak speed twice the mean at s = ½)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s - np.sin(2.0 * np.pi * s) / (2.0 * np.pi)


def ramped(s: np.ndarray, ramp: float = 0.5) -> np.ndarray:
    """Fraction of the way travelled at phase ``s`` ∈ [0, 1] when the speed rises on a raised
    cosine over the first ``ramp`` of the phase, cruises, and falls over the last ``ramp``
    (0 < ramp ≤ ½): zero velocity and acceleration at both ends, peak speed ``1 / (1 − ramp)``
    times the mean. ``ramp = ½`` is :func:`cycloid` (peak twice the mean); ``ramp = ⅓`` peaks at
    1.5× the mean, so the same step needs 25 % less joint speed."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    a = float(ramp)
    if not 0.0 < a <= 0.5:
        raise ValueError(f"ramp {a}: must be in (0, 0.5]")
    v = 1.0 / (1.0 - a)  # the cruise speed
    # distance over a ramp of length a: v (a/2 − a sin(π x/a)/(2π)) at x into it
    up = v * (s / 2.0 - a * np.sin(np.pi * s / a) / (2.0 * np.pi))
    r = 1.0 - s
    down = 1.0 - v * (r / 2.0 - a * np.sin(np.pi * r / a) / (2.0 * np.pi))
    mid = v * (a / 2.0) + v * (s - a)
    return np.where(s < a, up, np.where(s > 1.0 - a, down, mid))


def lift(s: np.ndarray, height: float) -> np.ndarray:
    """Height of the swing foot at phase ``s``: ``h (1 − cos 2πs) / 2`` (0 at both ends, ``h`` at
    s = ½, zero vertical speed at lift-off and landing)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return height * (1.0 - np.cos(2.0 * np.pi * s)) / 2.0


def smoothstep(s: np.ndarray) -> np.ndarray:
    """``(1 − cos πs) / 2``: 0 → 1 with zero velocity at both ends."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return (1.0 - np.cos(np.pi * s)) / 2.0


__all__ = ["cycloid", "lift", "ramped", "smoothstep"]
