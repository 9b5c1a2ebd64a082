"""Walking-pattern benchmark: prints one JSON object.

    python benchmarks/walk.py [--repeat 7]

Keys: ``walk_generate_s`` (a 20-step walk at 100 Hz, the default knobs otherwise: plan, preview
control, three whole-body IK/CoM passes, every check; best of ``--repeat``, one core; target
≤ 0.1 s), ``walk_generate_s_median``, ``walk_samples``, ``zmp_max_error_mm`` (the default walk,
T = 0.6 s, 20 % double support: the largest distance between the cart-table ZMP of the
whole-body CoM and the reference; target ≤ 10 mm), ``zmp_model_max_error_mm`` (the preview
model's own ZMP), ``spectral_radius``, ``mtn_s`` (the walk as RoboPlus pages) and
``mtn_max_error_deg`` (their replay against the trajectory). No peer: nothing else generates
walks for this robot.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _bench import cpu_model  # noqa: E402
from bioloidctl import model  # noqa: E402
from bioloidctl.gait import report  # noqa: E402
from bioloidctl.gait.walk import WalkParams, generate  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    robot = model.builtin()
    p20 = WalkParams(steps=20, rate_hz=100.0)
    generate(robot, p20)  # warm: the model's compiled kinematics
    times = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        w20 = generate(robot, p20)
        times.append(time.perf_counter() - t)
    w = generate(robot, WalkParams())
    t = time.perf_counter()
    _, info = report.pages_of(w)
    mtn_s = time.perf_counter() - t
    print(
        json.dumps(
            {
                "benchmark": "walk",
                "walk_generate_s": min(times),
                "walk_generate_s_median": statistics.median(times),
                "walk_samples": w20.summary["samples"],
                "zmp_max_error_mm": w.summary["zmp_max_error_mm"],
                "zmp_model_max_error_mm": w.summary["zmp_model_max_error_mm"],
                "spectral_radius": w.summary["spectral_radius"],
                "mtn_s": mtn_s,
                "mtn_max_error_deg": info["max_error_deg"],
                "targets": {"walk_generate_s": "<= 0.1", "zmp_max_error_mm": "<= 10"},
                "python": platform.python_version(),
                "machine": platform.machine(),
                "cpu": cpu_model(),
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
