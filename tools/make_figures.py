"""Draw docs/img/skeleton.png: the built-in model's kinematic skeleton and report frames.

python tools/make_figures.py        (needs matplotlib)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bioloidctl import model  # noqa: E402
from bioloidctl.kinematics import tree_of  # noqa: E402
from bioloidctl.model.pose import init_pose  # noqa: E402
from bioloidctl.scene.compose import REPORT_FRAMES  # noqa: E402


def draw(ax, robot, q_deg, title):
    tree = tree_of(robot)
    q = np.radians(q_deg)
    poses = tree.part_poses(q)
    for i, p in enumerate(tree.parts):
        if p.parent >= 0:
            a, b = poses[p.parent][:3, 3], poses[i][:3, 3]
            ax.plot(*zip(a, b), color="0.25", lw=2.5)
        ax.scatter(*poses[i][:3, 3], color="orange" if p.motor_id else "0.4", s=18, zorder=3)
    ends = {"r_hand": "j5", "l_hand": "j6", "r_foot": "j17", "l_foot": "j18"}
    wp = tree.world_poses(list(REPORT_FRAMES) + list(ends.values()), q)
    for f, j in ends.items():
        ax.plot(*zip(wp[j][:3, 3], wp[f][:3, 3]), color="0.25", lw=2.5)
    for f in REPORT_FRAMES:
        T = wp[f]
        for k, col in enumerate(("red", "green", "blue")):
            ax.quiver(*T[:3, 3], *(T[:3, k] * 22), color=col, lw=1.2)
    ax.set_title(title)
    ax.set_box_aspect((160, 460, 340))
    ax.set_xlim(-80, 80)
    ax.set_ylim(-230, 230)
    ax.set_zlim(0, 340)
    ax.view_init(elev=14, azim=25)
    ax.set_xlabel("x (forward) mm")
    ax.set_ylabel("y (left) mm")
    ax.set_zlabel("z (up) mm")


def main() -> None:
    robot = model.builtin()
    fig = plt.figure(figsize=(10, 7), dpi=110)
    draw(fig.add_subplot(1, 2, 1, projection="3d"), robot, init_pose(robot), "ROBOTIS init pose")
    q = np.zeros(18)
    q[6], q[7] = -45, 45
    draw(fig.add_subplot(1, 2, 2, projection="3d"), robot, q, "aligned pose (θ7 = −45°, θ8 = 45°)")
    fig.suptitle("bioloidctl built-in Premium type A: skeleton and the report's frames (x red, y green, z blue)")
    fig.tight_layout()
    out = ROOT / "docs/img/skeleton.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(f"wrote {out.relative_to(ROOT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
