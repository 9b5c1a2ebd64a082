"""AX-12 position units ↔ degrees, shared by the model and the servo layers (a leaf module).

θ = (position − 512) · 300/1024 degrees: 512 is 0°, 0.29297° a unit, 0…1023 covers 300°.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

POSITION_MIN = 0
POSITION_MAX = 1023
POSITION_CENTER = 512
DEG_PER_UNIT = 300.0 / 1024.0


def deg_from_position(pos: ArrayLike) -> np.ndarray:
    """AX-12 position units → degrees."""
    return (np.asarray(pos, dtype=np.float64) - POSITION_CENTER) * DEG_PER_UNIT


def position_from_deg(deg: ArrayLike) -> np.ndarray:
    """Degrees → AX-12 position units, rounded to the nearest unit (``int64``)."""
    return np.rint(np.asarray(deg, dtype=np.float64) / DEG_PER_UNIT + POSITION_CENTER).astype(np.int64)
