"""glTF 2.0 / GLB writer (metres, as the specification says): one node per scene node in the
tree's hierarchy, named after the part and motor id (motor id in ``extras``), TRS transforms so
viewers and animations can pose them, optional animations (node rotations over time)."""

from __future__ import annotations

import base64
import json
import os
import struct
from dataclasses import dataclass, field

import numpy as np

from ..fileio import write_atomic
from .compose import Scene

MM = 0.001


def quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix ``(3, 3)``."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


@dataclass
class Animation:
    """``rotations``: node index → (K, 3, 3) local rotations at ``times`` (K,) seconds;
    ``translations``: node index → (K, 3) local translations (mm); a node without one keeps its
    composed translation."""

    name: str
    times: np.ndarray
    rotations: dict[int, np.ndarray]
    translations: dict[int, np.ndarray] = field(default_factory=dict)


class _Builder:
    def __init__(self) -> None:
        self.bin = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def _view(self, data: bytes, target: int | None) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target:
            v["target"] = target
        self.bin += data
        self.views.append(v)
        return len(self.views) - 1

    def accessor(self, arr: np.ndarray, kind: str, comp: int, target: int | None, minmax: bool = False) -> int:
        view = self._view(arr.tobytes(), target)
        a = {"bufferView": view, "componentType": comp, "count": int(arr.shape[0]), "type": kind}
        if minmax:
            a["min"] = arr.min(axis=0).astype(float).tolist() if arr.ndim > 1 else [float(arr.min())]
            a["max"] = arr.max(axis=0).astype(float).tolist() if arr.ndim > 1 else [float(arr.max())]
        self.accessors.append(a)
        return len(self.accessors) - 1


#: rotation of the .rbt world in glTF's frame: x forward → +Z, y left → +X, z up → +Y
R_GLTF_WORLD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


Q_GLTF_WORLD = quat_xyzw(R_GLTF_WORLD).tolist()


def to_gltf(scene: Scene, animations: list[Animation] | None = None, y_up: bool = True) -> tuple[dict, bytes]:
    """The glTF document and its binary buffer. ``y_up``: the robot in glTF's own frame (+Y up,
    +Z forward, metres, the floor at y = 0) under one wrapper node, as every viewer expects."""
    b = _Builder()
    materials: list[dict] = []
    mat_of: dict[tuple, int] = {}
    meshes: list[dict] = []
    mesh_of: dict[tuple, int] = {}

    def material(color, alpha) -> int:
        key = (tuple(round(c, 4) for c in color), round(alpha, 4))
        if key not in mat_of:
            m = {
                "pbrMetallicRoughness": {
                    "baseColorFactor": [*key[0], key[1]],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.8,
                },
                "doubleSided": True,
            }
            if alpha < 1:
                m["alphaMode"] = "BLEND"
            materials.append(m)
            mat_of[key] = len(materials) - 1
        return mat_of[key]

    nodes: list[dict] = []
    children: dict[int, list[int]] = {}
    for i, n in enumerate(scene.nodes):
        node: dict = {"name": n.name}
        t = n.T[:3, 3] * MM
        if np.any(t):
            node["translation"] = t.tolist()
        q = quat_xyzw(n.T[:3, :3])
        if not np.allclose(q, [0, 0, 0, 1], atol=1e-12):
            node["rotation"] = q.tolist()
        if n.motor_id is not None:
            node["extras"] = {"motor_id": n.motor_id}
        alpha = 1.0 - scene.transparency.get(n.group, 0.0)
        color = scene.color_of(n)
        if n.mesh is not None and len(n.mesh.faces):
            key = (id(n.mesh), color, alpha)
            if key not in mesh_of:
                v = (n.mesh.vertices * MM).astype("<f4")
                f = n.mesh.faces.astype("<u4").reshape(-1)
                pa = b.accessor(v, "VEC3", 5126, 34962, minmax=True)
                ia = b.accessor(f, "SCALAR", 5125, 34963)
                meshes.append(
                    {
                        "name": n.name.split(" #")[0],
                        "primitives": [
                            {
                                "attributes": {"POSITION": pa},
                                "indices": ia,
                                "material": material(color, alpha),
                                "mode": 4,
                            }
                        ],
                    }
                )
                mesh_of[key] = len(meshes) - 1
            node["mesh"] = mesh_of[key]
        if n.lines is not None and len(n.lines):
            v = (n.lines.reshape(-1, 3) * MM).astype("<f4")
            pa = b.accessor(v, "VEC3", 5126, 34962, minmax=True)
            meshes.append(
                {
                    "name": n.name,
                    "primitives": [{"attributes": {"POSITION": pa}, "material": material(color, alpha), "mode": 1}],
                }
            )
            node["mesh"] = len(meshes) - 1
        nodes.append(node)
        if n.parent >= 0:
            children.setdefault(n.parent, []).append(i)
    for p, ch in children.items():
        nodes[p]["children"] = ch
    roots = [i for i, n in enumerate(scene.nodes) if n.parent < 0]
    if y_up:  # one wrapper node: the .rbt world (x forward, y left, z up, mm) in glTF's frame
        wrap = {"name": "robot (glTF frame: +Y up, +Z forward, metres)", "children": roots, "rotation": Q_GLTF_WORLD}
        g = scene.ground_z_mm
        if g is None:
            zs = [w[2, 3] for w in scene.world()]
            g = min(zs) if zs else 0.0
        if g:
            wrap["translation"] = [0.0, -g * MM, 0.0]  # the feet on the ground plane y = 0
        nodes.append(wrap)
        roots = [len(nodes) - 1]
    doc: dict = {
        "asset": {"version": "2.0", "generator": "bioloidctl"},
        "scene": 0,
        "scenes": [{"name": "robot", "nodes": roots}],
        "nodes": nodes,
    }
    if meshes:
        doc["meshes"] = meshes
    if materials:
        doc["materials"] = materials
    if animations:
        anims = []
        for a in animations:
            tacc = b.accessor(np.asarray(a.times, "<f4"), "SCALAR", 5126, None, minmax=True)
            samplers, channels = [], []
            for node, R in a.rotations.items():
                qs = np.array([quat_xyzw(r) for r in R])
                for k in range(1, len(qs)):  # keep the shortest arc between keys
                    if np.dot(qs[k], qs[k - 1]) < 0:
                        qs[k] = -qs[k]
                oacc = b.accessor(qs.astype("<f4"), "VEC4", 5126, None)
                samplers.append({"input": tacc, "output": oacc, "interpolation": "LINEAR"})
                channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": "rotation"}})
            for node, t in a.translations.items():
                oacc = b.accessor((np.asarray(t) * MM).astype("<f4"), "VEC3", 5126, None)
                samplers.append({"input": tacc, "output": oacc, "interpolation": "LINEAR"})
                channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": "translation"}})
            anims.append({"name": a.name, "samplers": samplers, "channels": channels})
        doc["animations"] = anims
    if b.accessors:
        doc["accessors"] = b.accessors
        doc["bufferViews"] = b.views
        while len(b.bin) % 4:
            b.bin.append(0)
        doc["buffers"] = [{"byteLength": len(b.bin)}]
    return doc, bytes(b.bin)


def glb_bytes(scene: Scene, animations: list[Animation] | None = None, y_up: bool = True) -> bytes:
    doc, binary = to_gltf(scene, animations, y_up)
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


def write(
    scene: Scene, path: str | os.PathLike[str], animations: list[Animation] | None = None, y_up: bool = True
) -> None:
    """``.glb`` (binary) or ``.gltf`` (JSON with the buffer embedded as a data URI)."""
    if str(path).lower().endswith(".gltf"):
        doc, binary = to_gltf(scene, animations, y_up)
        if binary:
            doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(binary).decode()
        write_atomic(path, json.dumps(doc, indent=1).encode())
    else:
        write_atomic(path, glb_bytes(scene, animations, y_up))
