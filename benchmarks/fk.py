"""Forward-kinematics benchmark: prints one JSON object.

    python benchmarks/fk.py [--n 1000000] [--repeat 10]

Keys: ``leg_fk_poses_per_s`` (full 4×4 pose of the right foot frame in the pelvis frame, batch of
N random in-limit poses, one core, best of ``--repeat``), ``single_pose_latency_us`` (one pose
through the same call), ``tree_fk_poses_per_s`` (the general part-tree FK of any .rbt, all 20 named
frames), ``target_leg_fk_poses_per_s``. Pinocchio's compiled FK is measured on the same leg of
../shared/data/urdf when the optional `pin` package is installed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

import _peers  # noqa: E402
from _bench import best, cpu_model  # noqa: E402
from bioloidctl import model  # noqa: E402
from bioloidctl.kinematics import fk  # noqa: E402
from bioloidctl.kinematics.legs import LEG_IDS, leg_pose  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    robot = model.builtin()
    ids = robot.motor_ids
    lim = np.radians(robot.limits_deg()[[ids.index(i) for i in LEG_IDS["r"]]])
    rng = np.random.default_rng(1)
    q = rng.uniform(lim[:, 0], lim[:, 1], (args.n, 6))
    out = np.empty((args.n, 4, 4))
    leg_pose(q[:10_000])  # warm up
    t_batch = best(lambda: leg_pose(q, "r", "foot", out=out), args.repeat)
    one = q[0]
    reps = 20_000
    t = time.perf_counter()
    for _ in range(reps):
        leg_pose(one)
    t_single = (time.perf_counter() - t) / reps
    qq = rng.uniform(-60, 60, (20_000, 18))
    fk(robot, qq[:10])
    t_tree = best(lambda: fk(robot, qq), 3)
    res = {
        "leg_fk_poses_per_s": args.n / t_batch,
        "leg_fk_ns_per_pose": t_batch / args.n * 1e9,
        "batch": args.n,
        "single_pose_latency_us": t_single * 1e6,
        "tree_fk_poses_per_s": len(qq) / t_tree,
        "tree_fk_frames": 20,
        "target_leg_fk_poses_per_s": 10_000_000,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
    }
    peer = _peers.pinocchio_fk()
    res.update(peer)
    if "pinocchio_fk_poses_per_s" in peer:
        res["speedup_vs_pinocchio_fk"] = res["leg_fk_poses_per_s"] / peer["pinocchio_fk_poses_per_s"]
    print(json.dumps(res))


if __name__ == "__main__":
    main()
