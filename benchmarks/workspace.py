"""Workspace benchmark: prints one JSON object.

    python benchmarks/workspace.py [--n 20000000] [--big 100000000]

Keys: ``leg_samples_per_s`` and ``arm_samples_per_s`` (end to end: sampling, FK, voxel
accumulation, histograms, subsample; one process), ``big_samples``/``big_seconds`` (one sweep of
``--big`` samples of the right leg, the "10⁸ in under a minute" claim), ``peak_rss_mb``,
``target_samples_per_s``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from bioloidctl import model  # noqa: E402
from bioloidctl.kinematics import workspace as W  # noqa: E402


def rate(spec, n):
    W.sweep(spec, 200_000)
    t = time.perf_counter()
    W.sweep(spec, n)
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20_000_000)
    ap.add_argument("--big", type=int, default=100_000_000)
    args = ap.parse_args()
    robot = model.builtin()
    lim = np.radians(robot.limits_deg())
    leg = W.limb_spec("r_leg", "foot", lim[[6, 8, 10, 12, 14, 16]])
    arm = W.limb_spec("r_arm", "hand", lim[[0, 2, 4]])
    out = {"leg_samples_per_s": rate(leg, args.n), "arm_samples_per_s": rate(arm, args.n), "samples": args.n}
    if args.big:
        t = time.perf_counter()
        W.sweep(leg, args.big)
        out["big_samples"] = args.big
        out["big_seconds"] = time.perf_counter() - t
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["target_samples_per_s"] = 5_000_000
    print(json.dumps(out))


if __name__ == "__main__":
    main()
