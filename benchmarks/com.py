"""Whole-body centre-of-mass benchmark: prints one JSON object.

    python benchmarks/com.py [--n 1000000] [--repeat 5] [--peer-n 20000]

Keys: ``com_poses_per_s`` (whole-body CoM of the built-in model, batch of N random in-limit
poses, one core, best of ``--repeat``), ``com_ns_per_pose``, ``single_com_us`` (one pose), and,
when the optional ``pin`` package is installed, ``pinocchio_com_us`` (``pinocchio.centerOfMass``
on the URDF that ``bioloidctl convert`` exports, free-flyer base at the identity, one call a pose
from Python, best of ``--repeat`` loops over ``--peer-n`` poses, measured in the same run,
interleaved with ours), ``speedup_vs_pinocchio_com`` and ``max_diff_vs_pinocchio_mm`` (the two
agree on the poses timed). Target: ``speedup_vs_pinocchio_com`` ≥ 10.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

from _bench import best, cpu_model  # noqa: E402
from bioloidctl import kinematics, model  # noqa: E402
from bioloidctl.scene import urdf  # noqa: E402


def pinocchio_peer(robot, q_deg: np.ndarray):
    """(a function timing centerOfMass over ``q_deg``, max |difference| mm), or a reason string."""
    try:
        import pinocchio as pin
    except ImportError:
        return "not installed (pip install pin)"
    tree = kinematics.tree_of(robot)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "robot.urdf"
        urdf.write(robot, tree, path)
        pm = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = pm.createData()
    ids = robot.motor_ids
    Q = np.zeros((len(q_deg), pm.nq))
    Q[:, 6] = 1.0  # the free flyer's quaternion w: base at the identity
    for j, mid in enumerate(ids):
        jid = pm.getJointId(urdf.COMMUNITY[mid] + "_joint")
        Q[:, pm.joints[jid].idx_q] = np.radians(q_deg[:, j])
    rows = [Q[i] for i in range(len(Q))]
    ours = kinematics.mass_of(robot).com(q_deg, "torso")
    theirs = np.array([pin.centerOfMass(pm, data, r).copy() for r in rows[:2000]]) * 1000.0
    diff = float(np.abs(theirs - ours[:2000]).max())

    def run() -> None:
        for r in rows:
            pin.centerOfMass(pm, data, r)

    return run, diff


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--peer-n", type=int, default=20_000)
    args = ap.parse_args()
    robot = model.builtin()
    lim = robot.limits_deg()
    rng = np.random.default_rng(1)
    q = rng.uniform(lim[:, 0], lim[:, 1], (args.n, len(robot.motor_ids)))
    mk = kinematics.mass_of(robot)
    mk.com_world(q[:10_000])  # warm up
    peer = pinocchio_peer(robot, q[: args.peer_n])
    t_ours, t_peer = [], []
    for _ in range(args.repeat):  # interleaved, so both see the same machine load
        t_ours.append(best(lambda: mk.com_world(q), 1))
        if not isinstance(peer, str):
            t_peer.append(best(peer[0], 1))
    t_batch = min(t_ours)
    reps = 2000
    t = time.perf_counter()
    for i in range(reps):
        mk.com_world(q[i])
    t_single = (time.perf_counter() - t) / reps
    res = {
        "com_poses_per_s": args.n / t_batch,
        "com_ns_per_pose": t_batch / args.n * 1e9,
        "batch": args.n,
        "single_com_us": t_single * 1e6,
        "mass_g": mk.total_mass_g,
        "target_speedup_vs_pinocchio_com": 10,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
    }
    if isinstance(peer, str):
        res["pinocchio"] = peer
    else:
        t_pin = min(t_peer) / args.peer_n
        res["pinocchio_com_us"] = t_pin * 1e6
        res["speedup_vs_pinocchio_com"] = t_pin / (t_batch / args.n)
        res["max_diff_vs_pinocchio_mm"] = peer[1]
    print(json.dumps(res))


if __name__ == "__main__":
    main()
