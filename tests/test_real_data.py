"""Checks against real files from the field (../shared/data)."""

from __future__ import annotations

import numpy as np

from bioloidctl.kinematics import fk
from bioloidctl.model.pose import deg_from_position
from conftest import data_file


def read_pages(path):
    """Minimal .mtn page reader for this test: [(name, [positions of each step])]."""
    pages, cur = [], None
    for line in path.read_text(encoding="latin-1").splitlines():
        line = line.strip().lstrip("\ufeff")
        if line == "page_begin":
            cur = {"name": "", "steps": []}
        elif line == "page_end" and cur is not None:
            pages.append(cur)
            cur = None
        elif cur is not None and line.startswith("name="):
            cur["name"] = line[5:].strip()
        elif cur is not None and line.startswith("step="):
            vals = line[5:].split()
            cur["steps"].append([int(v) for v in vals[:26]])
    return pages


def test_walk_ready_feet_are_mirror_images_with_parallel_soles(robot):
    pages = read_pages(data_file("motions/bio_prm_humanoidtypea_en.mtn"))
    assert len(pages) == 255
    page = pages[30]
    assert page["name"] == "Walk Ready"
    pos = np.array(page["steps"][0][1:19])
    q = deg_from_position(pos)
    res = fk(robot, q, ["r_foot", "l_foot"])
    R, L = res["r_foot"][1], res["l_foot"][1]
    assert np.allclose(R[:3, 3], [-41.79, -191.63, 28.92], atol=0.01)
    assert np.allclose(L[:3, 3], [41.13, -191.86, 28.76], atol=0.01)
    mirrored = L[:3, 3] * [-1, 1, 1]
    assert np.abs(R[:3, 3] - mirrored).max() < 0.67  # per axis, as kinematics.md §10b
    # soles parallel: the angle between the sole normals (y axes of frame 12)
    ang = np.degrees(np.arccos(np.clip(R[:3, 1] @ L[:3, 1], -1, 1)))
    assert ang < 0.31
    # and the soles are tilted ~10° from the pelvis (the pelvis leans forward)
    tilt = np.degrees(np.arccos(R[1, 1]))
    assert 8 < tilt < 12
