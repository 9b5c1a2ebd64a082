"""Small writers shared by reports: PLY point clouds and voxel GLBs (atomic writes)."""

from __future__ import annotations

import os

import numpy as np

from ..fileio import write_atomic


def ply_points(path: str | os.PathLike[str], points: np.ndarray) -> None:
    """Binary little-endian PLY of ``(n, 3)`` points (float32, millimetres)."""
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment bioloidctl workspace samples, millimetres\n"
        f"element vertex {len(pts)}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    write_atomic(path, header.encode("ascii") + pts.tobytes())


def voxel_glb(path: str | os.PathLike[str], occupied: np.ndarray, origin: np.ndarray, voxel_mm: float) -> int:
    """The surface voxels of a boolean grid as boxes in a GLB (metres, as glTF specifies).
    Returns the number of boxes written."""
    import trimesh
    from trimesh.voxel import VoxelGrid

    if not occupied.any():
        write_atomic(path, empty_glb())
        return 0
    hollow = VoxelGrid(occupied).hollow()
    n = int(hollow.filled_count)
    mesh = hollow.as_boxes()
    mesh.apply_scale(voxel_mm)
    mesh.apply_translation(np.asarray(origin) + 0.5 * voxel_mm)
    mesh.apply_scale(0.001)
    write_atomic(path, trimesh.Scene(mesh).export(file_type="glb"))
    return n


def empty_glb() -> bytes:
    """A valid GLB with an empty scene (trimesh refuses to export one)."""
    import json
    import struct

    doc = json.dumps({"asset": {"version": "2.0", "generator": "bioloidctl"}, "scenes": [{"nodes": []}], "scene": 0})
    body = doc.encode() + b" " * (-len(doc) % 4)
    return struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(body)) + struct.pack("<II", len(body), 0x4E4F534A) + body
