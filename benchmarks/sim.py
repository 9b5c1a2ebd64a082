"""Simulation benchmark: prints one JSON object.

    python benchmarks/sim.py [--mtn FILE] [--page 32] [--loops 5] [--repeat 5]

Keys: ``realtime_factor`` (simulated seconds per wall second of ``sim motion`` on a walking page
— the official file's page 32 "F_S_L" and its linked pages, ``--loops`` rounds of the walking loop
— one core, best of ``--repeat``, measurement and contact analysis included), ``realtime_factor_min``
(the worst of the repeats), ``physics_only_realtime_factor`` (the same targets stepped with no
measurement: the ceiling), ``build_model_s`` (robot → MJCF → ``MjModel``, best of ``--repeat``),
``sim_seconds``, ``fell`` and ``travel_mm`` (what the run found), ``randomized_runs_per_s`` (16
runs of the same job under ``--randomize`` physics, on every core: ``cores``) and
``randomized_stood_fraction``. Target: ``realtime_factor`` ≥ 50.
No peer: nothing else simulates this robot. Without the official file (``../shared/data``) the
init pose is held for 6 s instead (``motion`` says which).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

from _bench import best, cpu_model  # noqa: E402
from bioloidctl import model, sim  # noqa: E402
from bioloidctl.model import pose  # noqa: E402
from bioloidctl.sim import jobs  # noqa: E402

OFFICIAL = ROOT.parent / "shared/data/motions/bio_prm_humanoidtypea_en.mtn"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mtn", default=str(OFFICIAL))
    ap.add_argument("--page", type=int, default=32)
    ap.add_argument("--loops", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    import mujoco

    robot = model.builtin()
    build_s = best(lambda: sim.build(robot), a.repeat)
    sm = sim.build(robot)
    if Path(a.mtn).exists():
        from bioloidctl.motion import mtn

        m = mtn.load(a.mtn)
        job = jobs.motion_job(robot, m, a.page, a.loops)
        what = f"{Path(a.mtn).name} page {a.page} ({m.page(a.page).name}), {a.loops} loops"
    else:
        job = jobs.pose_job(robot, pose.named_pose(robot, "init"), 6.0)
        what = "init pose held 6 s (the official motion file is not here)"
    rtf = []
    rep = {}
    for _ in range(a.repeat):
        rep = jobs.run(robot, job, sm).report
        rtf.append(rep["realtime_factor"])
    m_, d = sm.model, mujoco.MjData(sm.model)
    ctrl = np.radians(job.target_deg)

    def physics_only() -> None:
        mujoco.mj_resetData(m_, d)
        d.qpos[:] = sm.qpos(job.target_deg[0], job.start)
        for k in range(len(ctrl)):
            d.ctrl[sm.act] = ctrl[k]
            mujoco.mj_step(m_, d, 2)

    t_phys = best(physics_only, a.repeat)
    import time

    from bioloidctl.engines import local_mapper

    n_random = 16
    t = time.perf_counter()
    spread = jobs.randomized(robot, job, n_random, 0, 0.0, True, local_mapper())
    t_random = time.perf_counter() - t
    print(
        json.dumps(
            {
                "benchmark": "sim",
                "motion": what,
                "realtime_factor": max(rtf),
                "realtime_factor_min": min(rtf),
                "physics_only_realtime_factor": rep["sim_seconds"] / t_phys,
                "build_model_s": build_s,
                "sim_seconds": rep["sim_seconds"],
                "fell": rep["fell"],
                "travel_mm": rep["travel_mm"],
                "timestep_s": float(m_.opt.timestep),
                "randomized_runs_per_s": n_random / t_random,
                "randomized_stood_fraction": spread["stood_fraction"],
                "cores": os.cpu_count(),
                "target": "realtime_factor >= 50",
                "mujoco": mujoco.__version__,
                "python": platform.python_version(),
                "machine": platform.machine(),
                "cpu": cpu_model(),
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
