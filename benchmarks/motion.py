"""Motion benchmark: prints one JSON object.

    python benchmarks/motion.py

Keys: ``parse_official_ms`` (read the official 255-page file, best of 20; target ≤ 50 ms),
``write_official_ms``, ``fk_page32_samples_per_s`` (foot trajectories of the F_S_L walking page
at 1 kHz, two frames), ``target_parse_ms``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _bench import best  # noqa: E402
from bioloidctl import model  # noqa: E402
from bioloidctl.ax12 import deg_from_position  # noqa: E402
from bioloidctl.kinematics import fk  # noqa: E402
from bioloidctl.motion import mtn, playback  # noqa: E402

OFFICIAL = ROOT.parent / "shared/data/motions/bio_prm_humanoidtypea_en.mtn"


def main() -> None:
    if not OFFICIAL.exists():
        print(json.dumps({"error": f"needs {OFFICIAL}"}))
        return
    data = OFFICIAL.read_bytes()
    m = mtn.loads(data)
    t_parse = best(lambda: mtn.loads(data, str(OFFICIAL)), 20)
    t_write = best(lambda: mtn.dumps(m), 20)
    robot = model.builtin()
    pages, _ = playback.sequence(m, 32)
    segs = playback.schedule(pages)
    t0 = time.perf_counter()
    t, pos, _, _ = playback.sample(segs, 1000.0)
    q = deg_from_position(pos[:, list(robot.motor_ids)])
    fk(robot, q, ["r_foot", "l_foot"])
    dt = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "parse_official_ms": t_parse * 1e3,
                "write_official_ms": t_write * 1e3,
                "fk_page32_samples_per_s": len(t) / dt,
                "target_parse_ms": 50,
            }
        )
    )


if __name__ == "__main__":
    main()
