"""Walking-pattern generation (pure numpy + scipy): a footstep plan → the ZMP reference → the
centre of mass by cart-table preview control → swing feet → whole-body joint angles by the
closed-form leg IK. :func:`~bioloidctl.gait.walk.generate` runs the whole pipeline."""

from __future__ import annotations

__all__ = ["footsteps", "preview", "swing", "walk"]
