"""Walking-pattern benchmark: prints one JSON object.

    python benchmarks/walk.py [--repeat 7]

Keys: ``walk_generate_s`` (a 20-step walk at 100 Hz, the default knobs otherwise: plan, preview
control, three whole-body IK/CoM passes, every check; best of ``--repeat``, one core; target
≤ 0.1 s), ``walk_generate_s_median``, ``walk_samples``, ``zmp_max_error_mm`` (the default walk,
T = 0.6 s, 20 % double support: the largest distance between the cart-table ZMP of the
whole-body CoM and the reference; target ≤ 10 mm), ``zmp_model_max_error_mm`` (the preview
model's own ZMP), ``spectral_radius``, ``mtn_s`` (the walk as RoboPlus pages) and
``mtn_max_error_deg`` (their replay against the trajectory). No peer: nothing else generates
walks for this robot. The ZMP keys are the reference walk's (T = 0.6 s, 20 % double support,
30 mm steps: the defaults before the tuned ones); ``tuned_zmp_max_error_mm`` is the built-in one's
(issue #36: ≤ 10 mm, with the warm-started preview control).

In simulation (the sim extra, and the official motion file in ``../shared/data``), measured in
the same run: ``tuned_speed_mm_s`` (the built-in default walk, 20 steps, as ``walk tune``
measures a candidate: travel over the pages' time), ``tuned_stood_fraction`` (its nominal run
and 100 randomised ones, seed 100; issue #26: ≥ 0.9), ``page32_speed_mm_s`` (ROBOTIS' forward
walk, page 32, 10 loops, measured the same way: each from its own start pose, the walk's first
and page 32's Walk Ready) and ``speed_ratio_vs_page32`` (issue #26's target: ≥ 1.5), both on the
built-in AX-12A at 11.1 V (``supply_v``; the randomised runs draw a battery's supply, the latency
and the friction); ``page32_rms_torque_nm`` and its ``page32_rms_torque_id`` (what ROBOTIS' walk
needs of its hottest servo, measured as a candidate is), ``torque_bound_nm`` (what ``walk tune``
derives from it: ``tune.torque_bound``, held as ``tune.CONTINUOUS_NM``) and the default walk's
``tuned_rms_torque_nm``.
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
    ref = dict(step_length_mm=30.0, period_s=0.6, double_support=0.2, foot_lift_mm=20.0, pelvis_height_mm=190.0)
    ref |= dict(hip_pitch_deg=0.0, ankle_pitch_deg=0.0, arm_swing=0.0, zmp_inset_mm=10.0)
    ref |= dict(swing_ramp=0.5, hold_s=0.5, shift=1.0)  # a cycloid swing, the 0.5 s hold, a one-period shift
    ref |= dict(pelvis_yaw=0.0)  # the pelvis facing the feet
    w = generate(robot, WalkParams(**ref))
    tuned = generate(robot, WalkParams(steps=20))
    t = time.perf_counter()
    _, info = report.pages_of(w)
    mtn_s = time.perf_counter() - t
    sim = _in_simulation(robot)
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
                "tuned_zmp_max_error_mm": tuned.summary["zmp_max_error_mm"],
                **sim,
                "targets": {
                    "walk_generate_s": "<= 0.1",
                    "zmp_max_error_mm": "<= 10",
                    "tuned_zmp_max_error_mm": "<= 10",
                    "speed_ratio_vs_page32": ">= 1.5",
                    "tuned_stood_fraction": ">= 0.9",
                },
                "python": platform.python_version(),
                "machine": platform.machine(),
                "cpu": cpu_model(),
            },
            indent=1,
        )
    )


def _in_simulation(robot) -> dict:
    """The tuned default walk against ROBOTIS' page 32 in the same simulator (empty without the
    sim extra or the official file)."""
    official = ROOT.parent / "shared" / "data" / "motions" / "bio_prm_humanoidtypea_en.mtn"
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return {"sim": "skipped: the sim extra (mujoco) is not installed"}
    if not official.exists():
        return {"sim": f"skipped: no {official}"}
    from bioloidctl.engines import LocalSession
    from bioloidctl.gait import tune
    from bioloidctl.motion import mtn

    page = tune.page_speed(robot, mtn.load(official))
    t = time.perf_counter()
    with LocalSession() as s:  # {}: the built-in defaults and the pages' leg compliance
        rec = tune.evaluate(robot, {}, "forward", steps=20, randomize=100, seed=100, mapper=s.mapper)
    return {
        "tuned_speed_mm_s": rec["speed_mm_s"],
        "tuned_stood_fraction": rec["stood_fraction"],
        "tuned_reach": rec["reach"],
        "tuned_rms_torque_nm": rec["rms_torque_nm"],
        "page32_speed_mm_s": page["speed_mm_s"],
        "speed_ratio_vs_page32": round(rec["speed_mm_s"] / page["speed_mm_s"], 3),
        "page32_rms_torque_nm": page["rms_torque_nm"],
        "page32_rms_torque_id": page["rms_torque_id"],
        "torque_bound_nm": tune.torque_bound(page["rms_torque_nm"]),
        "torque_bound_held_nm": tune.CONTINUOUS_NM,
        "supply_v": page["supply_v"],
        "sim_eval_s": round(time.perf_counter() - t, 2),
    }


if __name__ == "__main__":
    main()
