"""A PNG preview of a scene (matplotlib, headless)."""

from __future__ import annotations

import io
import os

import numpy as np

from ..errors import UsageError
from ..fileio import write_atomic
from .compose import Scene, merged_world_mesh

VIEWS = {"front": (0, 0), "side": (0, 90), "iso": (20, 35), "top": (89, 0)}


def write_png(scene: Scene, path: str | os.PathLike[str], view: str = "iso", max_faces: int = 60_000) -> None:
    if view not in VIEWS:
        raise UsageError(f"unknown view {view!r}; use {', '.join(VIEWS)}", where="--view")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    mesh, cols = merged_world_mesh(scene)
    fig = plt.figure(figsize=(7, 8), dpi=110)
    ax = fig.add_subplot(projection="3d")
    if len(mesh.faces):
        step = max(1, len(mesh.faces) // max_faces)
        tri = mesh.vertices[mesh.faces[::step]]
        cc = np.asarray(cols)[::step]
        alpha = np.ones(len(cc))
        ax.add_collection3d(Poly3DCollection(tri, facecolors=np.c_[cc, alpha], edgecolors="none"))
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    else:
        lo, hi = np.full(3, -100.0), np.full(3, 100.0)
    for n, W in zip(scene.nodes, scene.world()):
        if n.lines is not None:
            segs = n.lines @ W[:3, :3].T + W[:3, 3]
            ax.add_collection3d(Line3DCollection(segs, colors=[scene.color_of(n)], linewidths=2.0))
    c, r = (lo + hi) / 2, float((hi - lo).max()) / 2 or 100.0
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    elev, azim = VIEWS[view]
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    write_atomic(path, buf.getvalue())
