"""Reachable workspaces by sampling the joints within their limits: chunked, memory-bounded,
deterministic per seed and chunk (so a Dask cluster gives the same numbers as one process).

A sweep samples the chain's joints (random, Sobol or a grid), computes the frame's position for
every sample (the fast closed forms for the built-in limbs, the part tree for any other chain),
keeps those that meet an orientation constraint, and accumulates: a dense occupancy grid of
``voxel_mm`` cubes (bounded by the chain's reach, so memory is known before the sweep), the
bounding box, the reach, pitch-roll-yaw histograms (from every sample) and a fixed-size
subsample of points.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import UsageError
from .chains import LENGTHS
from .ik import arm_fk
from .legs import leg_pose, leg_positions
from .rpy import matrix_to_pry
from .transforms import SinCosWorkspace, sincos_into

CHUNK = 1 << 18
SUBSAMPLE = 100_000
#: without a constraint, orientations are histogrammed from every ORIENT_EVERY-th sample
ORIENT_EVERY = 16
PRY_BINS = (np.linspace(-180, 180, 73), np.linspace(-90, 90, 37), np.linspace(-180, 180, 73))


@dataclass(frozen=True)
class Constraint:
    """``sole-flat:TOLdeg``: the frame's y axis within TOL of the reference frame's y axis."""

    kind: str
    tol_deg: float

    @classmethod
    def parse(cls, text: str | None) -> Constraint | None:
        if not text:
            return None
        kind, _, tol = text.partition(":")
        if kind != "sole-flat":
            raise UsageError(f"unknown constraint {kind!r}; known: sole-flat:TOLdeg", where="--constraint")
        try:
            t = float(tol.lower().removesuffix("deg").strip() or "2")
        except ValueError:
            raise UsageError(f"{tol!r} is not an angle", where="--constraint") from None
        if not 0 < t <= 180:
            raise UsageError("the tolerance must be in (0, 180] degrees", where="--constraint")
        return cls(kind, t)


@dataclass
class Spec:
    """What to sweep. ``fk``: joints ``(m, k)`` rad → positions ``(m, 3)`` and, when orientation is
    needed, rotations ``(m, 3, 3)``; ``limits_rad``: ``(k, 2)``; ``bound_mm``: a radius around
    ``center_mm`` that contains every reachable point (sizes the grid)."""

    ids: tuple[int, ...]
    limits_rad: np.ndarray
    fk_pos: Callable[[np.ndarray], np.ndarray]
    fk_rot: Callable[[np.ndarray], np.ndarray]
    center_mm: np.ndarray
    bound_mm: float
    origin_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: task-space specs: which samples are reachable (``(m, k)`` → ``(m,)`` bool)
    keep: Callable[[np.ndarray], np.ndarray] | None = None


def limb_spec(limb: str, frame: str, limits_rad: np.ndarray, lengths: dict[str, float] | None = None) -> Spec:
    """A built-in limb (``r_leg``, ``l_leg``: frame ``foot``/``ankle``; ``r_arm``, ``l_arm``)."""
    L = {**LENGTHS, **(lengths or {})}
    side = limb[0]
    if limb.endswith("leg"):
        reach = L["L6"] + 2 * float(np.hypot(L["L7"], L["L8"])) + (L["L9"] if frame == "foot" else 0.0)
        hip = np.array([(-1 if side == "r" else 1) * L["L5"], 0.0, 0.0])

        def fk_rot(q: np.ndarray) -> np.ndarray:  # orientation does not depend on the lengths
            return leg_pose(q, side, frame)[:, :3, :3]

        return Spec(
            (7, 9, 11, 13, 15, 17) if side == "r" else (8, 10, 12, 14, 16, 18),
            limits_rad,
            lambda q: leg_positions(q, side, frame, L),
            fk_rot,
            hip,
            reach + 1.0,
        )
    if limb.endswith("arm"):
        shoulder = np.array([(-1 if side == "r" else 1) * L["L0"], 0.0, 0.0])
        reach = float(np.hypot(L["L1"], L["L2"])) + L["L3"] + L["L4"]
        return Spec(
            (1, 3, 5) if side == "r" else (2, 4, 6),
            limits_rad,
            lambda q: arm_positions(q, side, L),
            lambda q: arm_fk(q, side)[:, :3, :3],
            shoulder,
            reach + 1.0,
        )
    raise UsageError(f"unknown limb {limb!r}")


def flat_foot_spec(limb: str, frame: str, joint_limits_rad: np.ndarray, tol_deg: float) -> Spec:
    """Task-space sampling of where a foot can be with its sole within ``tol_deg`` of the pelvis
    axes (any yaw): positions uniform in the leg's reach box, pitch and roll uniform in ±tol, yaw
    uniform; a sample counts when the closed-form IK finds a branch within the joint limits.

    The "joints" of this spec are (x, y, z mm, pitch, roll, yaw rad)."""
    from .rpy import pry_to_matrix
    from .solve import leg_solve

    base = limb_spec(limb, frame, joint_limits_rad)
    side = limb[0]
    c, r = base.center_mm, base.bound_mm
    t = np.radians(tol_deg)
    box = np.array(
        [[c[0] - r, c[0] + r], [c[1] - r, c[1] + r], [c[2] - r, c[2] + r], [-t, t], [-t, t], [-np.pi, np.pi]]
    )
    lim_deg = np.degrees(joint_limits_rad)
    seed = lim_deg.mean(axis=1)

    def poses(q: np.ndarray) -> np.ndarray:
        T = np.zeros((len(q), 4, 4))
        T[:, :3, :3] = pry_to_matrix(q[:, 3:])
        T[:, :3, 3] = q[:, :3]
        T[:, 3, 3] = 1.0
        return T

    def keep(q: np.ndarray) -> np.ndarray:
        _, found, _ = leg_solve(poses(q), side, frame, lim_deg, seed)
        return found

    return Spec(
        base.ids, box, lambda q: np.ascontiguousarray(q[:, :3]), lambda q: pry_to_matrix(q[:, 3:]), c, r, keep=keep
    )


def arm_positions(q: np.ndarray, side: str, L: dict[str, float]) -> np.ndarray:
    """Hand positions in the torso frame (eq 9/16 corrected): ``(m, 3)`` rad → ``(m, 3)``."""
    q = np.asarray(q, dtype=np.float64)
    n = q.shape[0]
    out = np.empty((n, 3))
    sg = -1.0 if side == "l" else 1.0
    m = min(8192, max(n, 1))
    a, s, c = np.empty((3, m)), np.empty((3, m)), np.empty((3, m))
    ws = SinCosWorkspace((3, m))
    for start in range(0, n, m):
        stop = min(start + m, n)
        if stop - start != m:
            m = stop - start
            a, s, c = np.empty((3, m)), np.empty((3, m)), np.empty((3, m))
            ws = SinCosWorkspace((3, m))
        qq = q[start:stop]
        np.multiply(qq[:, 0], sg, out=a[0])
        np.multiply(qq[:, 1], sg, out=a[1])
        np.add(qq[:, 1], qq[:, 2], out=a[2])
        a[2] *= sg
        sincos_into(a, s, c, ws)
        k = L["L1"] - L["L3"] * s[1] - L["L4"] * s[2]
        o = out[start:stop]
        o[:, 0] = sg * (-L["L0"] - L["L2"] - L["L3"] * c[1] - L["L4"] * c[2])
        o[:, 1] = s[0] * k * sg
        o[:, 2] = c[0] * k
    return out


# --- sampling -------------------------------------------------------------------------------------


def chunk_plan(n: int, chunk: int = CHUNK) -> list[tuple[int, int]]:
    return [(a, min(a + chunk, n)) for a in range(0, n, chunk)]


def joints_chunk(
    limits_rad: np.ndarray, start: int, stop: int, sampler: str, seed: int, grid: list[np.ndarray] | None = None
) -> np.ndarray:
    """The samples ``start…stop`` of a sweep, ``(stop − start, k)`` radians: the same values
    whichever process computes them (random: one generator per chunk seeded by (seed, start);
    Sobol: the scrambled sequence fast-forwarded to ``start``; grid: the product, in C order)."""
    lo, hi = limits_rad[:, 0], limits_rad[:, 1]
    m = stop - start
    if sampler == "random":
        rng = np.random.default_rng([seed, start])
        r = rng.random((len(lo), m))  # joint-major: the FK kernels read one joint at a time
        r *= (hi - lo)[:, None]
        r += lo[:, None]
        return r.T
    if sampler == "sobol":
        import warnings

        from scipy.stats import qmc

        eng = qmc.Sobol(d=len(lo), scramble=True, seed=seed)
        if start:
            eng.fast_forward(start)
        with warnings.catch_warnings():  # chunks need not be powers of 2: the whole sequence is used
            warnings.simplefilter("ignore", UserWarning)
            return lo + (hi - lo) * eng.random(m)
    if sampler == "grid":
        assert grid is not None
        idx = np.unravel_index(np.arange(start, stop), [len(g) for g in grid])
        return np.stack([g[i] for g, i in zip(grid, idx)], axis=-1)
    raise UsageError(f"unknown sampler {sampler!r}; use random, sobol or grid", where="--sampler")


def make_grid(limits_rad: np.ndarray, step_deg: float) -> list[np.ndarray]:
    if step_deg <= 0:
        raise UsageError("the grid step must be positive", where="--grid")
    out = []
    for lo, hi in limits_rad:
        n = int(np.floor((hi - lo) / np.radians(step_deg) + 1e-9)) + 1
        out.append(lo + np.arange(n) * np.radians(step_deg))
    return out


# --- accumulation ---------------------------------------------------------------------------------


@dataclass
class Grid:
    origin: np.ndarray  # (3,) mm, the corner of voxel (0, 0, 0)
    voxel: float
    shape: tuple[int, int, int]

    @classmethod
    def around(cls, center: np.ndarray, radius: float, voxel: float) -> Grid:
        n = int(np.ceil(2 * radius / voxel)) + 2
        if n**3 > 2_000_000_000:
            raise UsageError(f"a {voxel} mm voxel needs a {n}³ grid: use a larger --voxel", where="--voxel")
        return cls(center - radius - voxel, voxel, (n, n, n))

    def flat_index(self, p: np.ndarray) -> np.ndarray:
        ijk = ((p - self.origin) * (1.0 / self.voxel)).astype(np.int64)  # ≥ 0 inside the grid: floor
        _, n1, n2 = self.shape
        flat = ijk[:, 0] * (n1 * n2)
        flat += ijk[:, 1] * n2
        flat += ijk[:, 2]
        return flat

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def occupied_in(self, p: np.ndarray) -> np.ndarray:
        """The sorted distinct flat indices of the voxels holding the points ``p``."""
        if not len(p):
            return np.zeros(0, np.int64)
        flat = self.flat_index(p)
        if self.size <= 1 << 24:  # a scratch bitmap beats sorting
            mark = np.zeros(self.size, bool)
            mark[flat] = True
            return np.flatnonzero(mark)
        return np.unique(flat)

    def centers(self, flat: np.ndarray) -> np.ndarray:
        ijk = np.stack(np.unravel_index(flat, self.shape), axis=-1)
        return self.origin + (ijk + 0.5) * self.voxel


def chunk_stats(
    spec: Spec,
    grid: Grid,
    start: int,
    stop: int,
    sampler: str,
    seed: int,
    constraint: Constraint | None,
    grids: list[np.ndarray] | None,
    want_points: int,
) -> dict[str, Any]:
    """Everything one chunk contributes (what a Dask worker returns)."""
    q = joints_chunk(spec.limits_rad, start, stop, sampler, seed, grids)
    p = spec.fk_pos(q)
    keep = np.ones(len(q), bool)
    if spec.keep is not None:
        keep = spec.keep(q)
        p = p[keep]
        R = spec.fk_rot(q[keep][::ORIENT_EVERY])
    elif constraint is not None:
        R = spec.fk_rot(q)
        cosang = R[:, 1, 1]  # y axis of the frame · y axis of the reference
        keep = cosang >= np.cos(np.radians(constraint.tol_deg))
        p, R = p[keep], R[keep]
    else:
        R = spec.fk_rot(q[::ORIENT_EVERY])
    flat = grid.occupied_in(p)
    pry = np.degrees(matrix_to_pry(R)) if len(R) else np.zeros((0, 3))
    hists = [np.histogram(pry[:, i], bins=PRY_BINS[i])[0] for i in range(3)]
    pt = np.ascontiguousarray(p.T)  # (3, m): fast reductions
    d2 = np.zeros(len(p))
    for i in range(3):
        c = pt[i] - spec.origin_mm[i]
        c *= c
        d2 += c
    take = min(len(p), want_points)
    pts = p[:: max(1, len(p) // max(take, 1))][:take].copy() if take else np.zeros((0, 3))  # no view: frees p
    return {
        "n": stop - start,
        "kept": int(keep.sum()),
        "oriented": len(R),
        "voxels": flat,
        "hist": hists,
        "pry_min": pry.min(axis=0) if len(pry) else np.full(3, np.inf),
        "pry_max": pry.max(axis=0) if len(pry) else np.full(3, -np.inf),
        "min": pt.min(axis=1) if len(p) else np.full(3, np.inf),
        "max": pt.max(axis=1) if len(p) else np.full(3, -np.inf),
        "reach": float(np.sqrt(d2.max())) if len(p) else 0.0,
        "points": pts,
    }


@dataclass
class Accumulator:
    grid: Grid
    occupied: np.ndarray = field(init=False)
    samples: int = 0
    kept: int = 0
    oriented: int = 0
    hist: list[np.ndarray] = field(default_factory=lambda: [np.zeros(len(b) - 1, np.int64) for b in PRY_BINS])
    pry_min: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    pry_max: np.ndarray = field(default_factory=lambda: np.full(3, -np.inf))
    lo: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    hi: np.ndarray = field(default_factory=lambda: np.full(3, -np.inf))
    reach: float = 0.0
    points: list[np.ndarray] = field(default_factory=list)
    milestones: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.occupied = np.zeros(int(np.prod(self.grid.shape)), bool)

    def add(self, st: dict[str, Any]) -> None:
        self.samples += st["n"]
        self.kept += st["kept"]
        self.oriented += st["oriented"]
        self.occupied[st["voxels"]] = True
        for h, x in zip(self.hist, st["hist"]):
            h += x
        self.pry_min = np.minimum(self.pry_min, st["pry_min"])
        self.pry_max = np.maximum(self.pry_max, st["pry_max"])
        self.lo = np.minimum(self.lo, st["min"])
        self.hi = np.maximum(self.hi, st["max"])
        self.reach = max(self.reach, st["reach"])
        self.points.append(st["points"])

    def voxel_count(self) -> int:
        return int(np.count_nonzero(self.occupied))


def sweep(
    spec: Spec,
    n: int,
    voxel_mm: float = 5.0,
    sampler: str = "random",
    seed: int = 0,
    constraint: Constraint | None = None,
    grid_step_deg: float | None = None,
    map_chunks: Callable[[Callable[[int, int], dict[str, Any]], list[tuple[int, int]]], Iterator[dict[str, Any]]]
    | None = None,
    progress: Callable[[int], None] | None = None,
    chunk: int = CHUNK,
) -> Accumulator:
    """Run a sweep. ``map_chunks(fn, plan)`` yields ``fn(start, stop)`` for every chunk **in plan
    order** (the local engine is a plain loop; the Dask engine submits them to a cluster)."""
    if voxel_mm <= 0:
        raise UsageError("--voxel must be positive")
    grids = make_grid(spec.limits_rad, grid_step_deg) if sampler == "grid" else None
    if grids is not None:
        n = int(np.prod([len(g) for g in grids]))
    if n <= 0:
        raise UsageError("the number of samples must be positive", where="--samples")
    grid = Grid.around(spec.center_mm, spec.bound_mm, voxel_mm)
    plan = chunk_plan(n, chunk)
    per_chunk = max(1, SUBSAMPLE * chunk // max(n, 1))

    def fn(a: int, b: int) -> dict[str, Any]:
        return chunk_stats(spec, grid, a, b, sampler, seed, constraint, grids, per_chunk)

    acc = Accumulator(grid)
    quarter, half = n // 4, n // 2
    chunks = map_chunks(fn, plan) if map_chunks is not None else (fn(a, b) for a, b in plan)
    for (a, b), st in zip(plan, chunks):
        crossing = [m for m in (quarter, half) if m and m not in acc.milestones and a < m < b]
        before = acc.occupied.copy() if crossing else None
        acc.add(st)
        for mark in (quarter, half):
            if not mark or mark in acc.milestones:
                continue
            if mark in crossing:  # the chunk's first mark − a samples are fn(a, mark)'s (same seed)
                part = before.copy()
                part[fn(a, mark)["voxels"]] = True
                acc.milestones[mark] = int(np.count_nonzero(part))
            elif acc.samples >= mark:
                acc.milestones[mark] = acc.voxel_count()
        if progress:
            progress(st["n"])
    acc.milestones[n] = acc.voxel_count()
    return acc


def convex_hull_volume(points: np.ndarray) -> float:
    if len(points) < 4:
        return 0.0
    from scipy.spatial import ConvexHull, QhullError

    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0
