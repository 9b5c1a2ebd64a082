"""A model summarised as plain data (what ``bioloidctl info`` shows)."""

from __future__ import annotations

from typing import Any

from .mass import mass_table, total_mass_g
from .pose import deg_from_position
from .robot import Robot


def describe(robot: Robot, frames: list[str]) -> dict[str, Any]:
    """Name, motors (with init and limits), mirror pairs, IK module, lengths, frames, part count,
    total mass and the mass table of the links (grams, centre of mass in the link's head frame)."""
    lim = robot.limits_deg()
    motors = []
    for i, mid in enumerate(robot.motor_ids):
        m = robot.motor(mid)
        motors.append(
            {
                "id": mid,
                "model": m.model,
                "init": m.init,
                "init_deg": round(float(deg_from_position(m.init)), 6),
                "axis": m.axis,
                "min_deg": float(lim[i, 0]),
                "max_deg": float(lim[i, 1]),
            }
        )
    return {
        "name": robot.name,
        "names": [{"text": n.text, "culture": n.culture} for n in robot.names],
        "source": robot.source,
        "motors": motors,
        "mirror": [list(p) for p in robot.mirror.pairs()],
        "ik_module": robot.ik_module,
        "lengths_mm": dict(robot.lengths),
        "frames": frames,
        "part_count": sum(1 for _ in robot.iter_parts()),
        "mass_g": round(total_mass_g(robot), 6),
        "links": mass_table(robot),
    }
