"""The workspace study ``bioloidctl workspace`` runs, as library calls: a chain's sampling spec
(:func:`chain_spec`: the closed-form limbs, or any ``FRAME:FRAME`` through the tree), the spec of
each value of a parameter sweep (:func:`parameter_spec`), and a finished sweep's report
(:func:`report`). The sampling itself is :func:`bioloidctl.kinematics.workspace.sweep`."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import UsageError
from ..model import pose as posemod
from . import tree_of
from . import workspace as W
from .numeric_ik import NumericIK

LIMB_FRAMES = {
    "r_leg": ("pelvis", {"r_foot": "foot", "r_ankle": "ankle"}),
    "l_leg": ("pelvis", {"l_foot": "foot", "l_ankle": "ankle"}),
    "r_arm": ("torso", {"r_hand": "hand"}),
    "l_arm": ("torso", {"l_hand": "hand"}),
}


def chain_spec(
    robot,
    chain: str,
    frame: str | None,
    relative_to: str | None,
    lengths: dict[str, float] | None,
    limits_deg: np.ndarray,
    builtin_geometry: bool,
) -> tuple[W.Spec, str, str]:
    """The sampling spec of ``chain`` (a built-in limb, its closed form where the model has the
    built-in geometry; else ``FRAME:FRAME`` through the tree) with the joint limits
    ``limits_deg (n, 2)`` and optional link ``lengths``: ``(spec, end frame, reference frame)``."""
    ids_all = robot.motor_ids
    if chain in LIMB_FRAMES and builtin_geometry:
        base, frames = LIMB_FRAMES[chain]
        frame = frame or next(iter(frames))
        rel = relative_to or base
        if frame in frames and rel == base:
            ids = W.limb_spec(chain, frames[frame], np.zeros((1, 2))).ids
            lim = np.radians(limits_deg[[ids_all.index(i) for i in ids]])
            return W.limb_spec(chain, frames[frame], lim, lengths), frame, rel
    if lengths:
        raise UsageError("link-length sweeps need a built-in limb (r_leg, l_leg, r_arm, l_arm) in its base frame")
    if chain in LIMB_FRAMES:
        base, frames = LIMB_FRAMES[chain]
        a, b = base, frame or next(iter(frames))
    elif ":" in chain:
        a, b = chain.split(":", 1)
        b = frame or b
    else:
        raise UsageError(f"unknown chain {chain!r}; use r_leg, l_leg, r_arm, l_arm or FRAME:FRAME", where="--chain")
    rel = relative_to or a
    tree = tree_of(robot)
    solver = NumericIK(tree, b, rel)
    cols = list(solver.joint_index)
    lim = np.radians(limits_deg[cols])
    q_rest = np.radians(posemod.init_pose(robot))
    # a radius that bounds every reachable point: the lengths of the parts on the path
    path = set(solver.path_to_root(tree.frame(b).part)) ^ set(solver.path_to_root(tree.frame(rel).part))
    bound = sum(float(np.linalg.norm(tree.parts[i].T[:3, 3])) for i in path)
    bound += float(np.linalg.norm(tree.frame(b).offset[:3, 3])) + float(np.linalg.norm(tree.frame(rel).offset[:3, 3]))

    def full(q: np.ndarray) -> np.ndarray:
        Q = np.tile(q_rest, (len(q), 1))
        Q[:, cols] = q
        return Q

    def fk_pos(q):
        return tree.relative([b], full(q), rel)[b][1][:, :3, 3]

    def fk_rot(q):
        return tree.relative([b], full(q), rel)[b][1][:, :3, :3]

    return W.Spec(solver.joints, lim, fk_pos, fk_rot, np.zeros(3), bound + 1.0), b, rel


def parameter_spec(
    robot, chain: str, frame, relative_to, name: str, value: float, limits_deg: np.ndarray, builtin_geometry: bool
) -> W.Spec:
    """The spec with parameter ``name`` (a link length ``L0``…``L9``, or ``idN.min``/``idN.max``)
    set to ``value``."""
    from .chains import LENGTHS

    if name in LENGTHS:
        return chain_spec(robot, chain, frame, relative_to, {name: float(value)}, limits_deg, builtin_geometry)[0]
    mid, which = int(name[2:].split(".")[0]), name.split(".")[1]
    if mid not in robot.motor_ids:
        raise UsageError(f"id {mid} is not a motor", where="--sweep")
    ld = limits_deg.copy()
    ld[robot.motor_ids.index(mid), 0 if which == "min" else 1] = value
    return chain_spec(robot, chain, frame, relative_to, None, ld, builtin_geometry)[0]


def report(
    acc: W.Accumulator, chain, frame, rel, sampler, seed, voxel, constraint, engine, elapsed, spec, limits_deg, robot
) -> dict[str, Any]:
    """The report (``report.json``) of a finished sweep ``acc``: volumes, convergence, hull,
    bounding box, reach, extents, orientation histograms, speed."""
    v3 = voxel**3
    n = acc.samples
    marks = sorted(acc.milestones)
    occ_flat = np.nonzero(acc.occupied)[0]
    hull = W.convex_hull_volume(acc.grid.centers(occ_flat)) if len(occ_flat) else 0.0
    pry = {}
    for i, k in enumerate(("pitch", "roll", "yaw")):
        pry[k] = {
            "min": float(acc.pry_min[i]) if acc.oriented else None,
            "max": float(acc.pry_max[i]) if acc.oriented else None,
            "bin_edges": W.PRY_BINS[i].tolist(),
            "counts": acc.hist[i].tolist(),
        }
    ok = acc.kept > 0
    return {
        "chain": chain,
        "frame": frame,
        "relative_to": rel,
        "joint_ids": list(spec.ids),
        "limits_deg": {str(m): list(map(float, limits_deg[robot.motor_ids.index(m)])) for m in spec.ids},
        "sampler": sampler,
        "seed": seed,
        "engine": engine,
        "samples": n,
        "accepted_samples": acc.kept,
        "constraint": constraint,
        "voxel_mm": voxel,
        "voxel_count": acc.voxel_count(),
        "voxel_volume_mm3": acc.voxel_count() * v3,
        "voxel_volume_quarter_mm3": acc.milestones.get(n // 4, 0) * v3,
        "voxel_volume_half_mm3": acc.milestones.get(n // 2, 0) * v3,
        "convergence": {"samples": marks, "voxel_volume_mm3": [acc.milestones[m] * v3 for m in marks]},
        "convex_hull_volume_mm3": hull,
        "bbox_mm": [acc.lo.tolist(), acc.hi.tolist()] if ok else None,
        "extents_mm": dict(zip("xyz", (acc.hi - acc.lo).tolist())) if ok else None,
        "reach_mm": acc.reach,
        "orientation_samples": acc.oriented,
        "orientation_deg": pry,
        "elapsed_s": elapsed,
        "samples_per_s": n / elapsed if elapsed > 0 else None,
    }


__all__ = ["LIMB_FRAMES", "chain_spec", "parameter_spec", "report"]
