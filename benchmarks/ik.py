"""Inverse-kinematics benchmark: prints one JSON object.

    python benchmarks/ik.py [--n 100000] [--numeric 2000]

Keys: ``leg_ik_solves_per_s`` (closed form, batch of N full-pose right-foot targets from random
in-limit poses: every branch, the joint limits, ordering by the init pose; best of 5),
``leg_ik_all_branches_per_s`` (the 4 raw branches only), ``leg_ik_solved_fraction``,
``numeric_ik_solves_per_s`` and ``numeric_ik_convergence`` (damped least squares, 8 seeds, on the
same kind of targets), ``single_target_latency_us``; ``ikpy_*`` and ``pinocchio_*`` on the same
leg of ../shared/data/urdf when those optional packages are installed.
"""

from __future__ import annotations

import argparse
import json
import os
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
from _bench import best  # noqa: E402
from bioloidctl import model  # noqa: E402
from bioloidctl.kinematics import tree_of  # noqa: E402
from bioloidctl.kinematics.ik import leg_ik  # noqa: E402
from bioloidctl.kinematics.legs import LEG_IDS, leg_pose  # noqa: E402
from bioloidctl.kinematics.numeric_ik import NumericIK  # noqa: E402
from bioloidctl.kinematics.solve import leg_solve  # noqa: E402
from bioloidctl.model.pose import init_pose  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--numeric", type=int, default=2000)
    args = ap.parse_args()
    robot = model.builtin()
    ids = robot.motor_ids
    cols = [ids.index(i) for i in LEG_IDS["r"]]
    lim = robot.limits_deg()[cols]
    rng = np.random.default_rng(7)
    q = rng.uniform(lim[:, 0], lim[:, 1], (args.n, 6))
    T = leg_pose(np.radians(q), "r", "foot")
    seed = init_pose(robot)[cols]
    leg_solve(T[:100], "r", "foot", lim, seed)
    t_all = best(lambda: leg_ik(T, "r", "foot"))
    t_solve = best(lambda: leg_solve(T, "r", "foot", lim, seed))
    bq, found, _ = leg_solve(T, "r", "foot", lim, seed)
    err = np.abs(leg_pose(np.radians(np.nan_to_num(bq)), "r", "foot") - T).max(axis=(1, 2))
    solved = float(np.mean(found & (err < 1e-9)))
    reps = 2000
    t = time.perf_counter()
    for i in range(reps):
        leg_solve(T[i : i + 1], "r", "foot", lim, seed)
    t_single = (time.perf_counter() - t) / reps
    # numeric
    m = min(args.numeric, args.n)
    solver = NumericIK(tree_of(robot), "r_foot", "pelvis")
    t = time.perf_counter()
    res = solver.solve(T[:m], np.radians(init_pose(robot)), np.radians(robot.limits_deg()))
    t_num = time.perf_counter() - t
    out = {
        "leg_ik_solves_per_s": args.n / t_solve,
        "leg_ik_all_branches_per_s": args.n / t_all,
        "leg_ik_solved_fraction": solved,
        "batch": args.n,
        "single_target_latency_us": t_single * 1e6,
        "numeric_ik_solves_per_s": m / t_num,
        "numeric_ik_convergence": float(np.mean(res.converged)),
        "numeric_ik_median_iterations": float(np.median(res.iterations)),
        "target_leg_ik_solves_per_s": 1_000_000,
    }
    pd = _peers.pinocchio_ik()
    ik = _peers.ikpy_ik()
    out.update(pd)
    out.update(ik)
    if "pinocchio_dls_solves_per_s" in pd:
        out["speedup_vs_pinocchio_dls"] = out["leg_ik_solves_per_s"] / pd["pinocchio_dls_solves_per_s"]
    if "ikpy_solves_per_s" in ik:
        out["speedup_vs_ikpy"] = out["leg_ik_solves_per_s"] / ik["ikpy_solves_per_s"]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
