"""Conversion benchmark: prints one JSON object.

    python benchmarks/convert.py

Keys: ``builtin_glb_s`` (the built-in model with stand-ins and markers → GLB, best of 5),
``cad_cold_s`` / ``cad_warm_s`` (the full robot with every AX-12 drawn from the real AX-12A IGES
of ../shared/data/cad, the tessellation cache empty / filled), ``glb_bytes``, ``wrl_bytes``,
``urdf_s``, ``target_warm_s``.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from bioloidctl import model  # noqa: E402
from bioloidctl.kinematics import tree_of  # noqa: E402
from bioloidctl.model.pose import init_pose  # noqa: E402
from bioloidctl.scene import gltf, urdf, vrml  # noqa: E402
from bioloidctl.scene.compose import compose  # noqa: E402

CAD = ROOT.parent / "shared/data/cad/AX-12A.igs"


def main() -> None:
    r = model.builtin()
    tree = tree_of(r)
    q = init_pose(r)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = [time.perf_counter()]
        for _ in range(5):
            scene = compose(r, tree, q)
            gltf.write(scene, Path(tmp) / "a.glb")
            t.append(time.perf_counter())
        out["builtin_glb_s"] = min(b - a for a, b in itertools.pairwise(t))
        out["glb_bytes"] = (Path(tmp) / "a.glb").stat().st_size
        vrml.write(scene, Path(tmp) / "a.wrl")
        out["wrl_bytes"] = (Path(tmp) / "a.wrl").stat().st_size
        t0 = time.perf_counter()
        urdf.write(r, tree, Path(tmp) / "a.urdf")
        out["urdf_s"] = time.perf_counter() - t0
        if CAD.exists():
            parts = Path(tmp) / "Models"
            parts.mkdir()
            os.symlink(CAD, parts / "ax-12.igs")
            os.environ["BIOLOIDCTL_CACHE"] = str(Path(tmp) / "cache")
            for key in ("cad_cold_s", "cad_warm_s"):
                t0 = time.perf_counter()
                scene = compose(r, tree, q, str(parts))
                gltf.write(scene, Path(tmp) / "cad.glb")
                out[key] = time.perf_counter() - t0
            out["cad_glb_bytes"] = (Path(tmp) / "cad.glb").stat().st_size
    out["target_warm_s"] = 2.0
    print(json.dumps(out))


if __name__ == "__main__":
    main()
