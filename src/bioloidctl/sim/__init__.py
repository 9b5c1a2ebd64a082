"""Physics simulation in MuJoCo: the one place that imports ``mujoco`` (the ``sim`` extra).

:func:`build` makes a :class:`~bioloidctl.sim.model.SimModel` from a robot (through the MJCF
writer of :mod:`bioloidctl.scene.mjcf`); :func:`~bioloidctl.sim.run.simulate` plays a target
trajectory on it and measures what the physics did (:class:`~bioloidctl.sim.run.SimResult`).
"""

from __future__ import annotations

from .runtime import WARNINGS, require_mujoco


def build(robot):
    """The :class:`~bioloidctl.sim.model.SimModel` of ``robot``."""
    from .model import SimModel

    return SimModel(robot)


__all__ = ["WARNINGS", "build", "require_mujoco"]
