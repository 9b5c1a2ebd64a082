"""Numeric inverse kinematics for any chain of any ``.rbt``: damped least squares
(Levenberg–Marquardt) with the joint limits enforced by projection, several seeds, vectorised.

The chain is the set of joints that move ``frame`` relative to ``relative_to`` (joints on either
side of their common ancestor). The Jacobian is analytic (revolute joints: ``a × (p − o)`` and
``a``), expressed in the reference frame. A target may be a full pose or a position only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FrameError
from .transforms import Array, invert
from .tree import TreeKinematics

#: weight of the orientation error against the position error (mm per rad)
ROT_WEIGHT_MM = 100.0


@dataclass(frozen=True)
class NumericResult:
    """``q``: ``(N, k)`` radians of the chain joints (:attr:`NumericIK.joints` order);
    ``converged``: ``(N,)``; ``residual_mm`` / ``residual_rad``: ``(N,)``; ``iterations``: ``(N,)``."""

    q: Array
    converged: Array
    residual_mm: Array
    residual_rad: Array
    iterations: Array


def _rotvec(R: Array) -> Array:
    """Rotation vectors (axis·angle) of ``(..., 3, 3)`` rotations, robust near 0 and π."""
    tr = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    ang = np.arccos(tr)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.sin(ang)
    small = s < 1e-6
    k = np.where(small, 0.5 + ang**2 / 12.0, ang / (2.0 * np.where(small, 1.0, s)))
    out = v * k[..., None]
    near_pi = ang > np.pi - 1e-4
    if np.any(near_pi):
        Rp = R[near_pi]
        B = (Rp + np.swapaxes(Rp, -1, -2)) / 2.0
        diag = np.clip(np.diagonal(B, axis1=-2, axis2=-1), 0.0, None)
        axis = np.sqrt(np.clip((diag - np.cos(ang[near_pi])[:, None]) / (1.0 - np.cos(ang[near_pi])[:, None]), 0, None))
        i = np.argmax(axis, axis=-1)
        sgn = np.sign(np.take_along_axis(B, i[:, None, None].repeat(3, 1), axis=-1)[..., 0])
        sgn[sgn == 0] = 1.0
        axis = axis * sgn
        # choose the sign consistent with the antisymmetric part
        flip = np.einsum("ni,ni->n", axis, v[near_pi]) < 0
        axis[flip] *= -1.0
        out[near_pi] = axis * ang[near_pi][:, None]
    return out


class NumericIK:
    """Solver for one ``frame`` relative to ``relative_to`` of a compiled tree."""

    def __init__(self, tree: TreeKinematics, frame: str, relative_to: str) -> None:
        self.tree = tree
        self.frame = frame
        self.relative_to = relative_to
        fi, ri = tree.frame(frame), tree.frame(relative_to)
        up_f, up_r = self.path_to_root(fi.part), self.path_to_root(ri.part)
        tip_side = [i for i in up_f if i not in up_r]
        ref_side = [i for i in up_r if i not in up_f]
        self.sides: list[tuple[int, float]] = []  # (part index, +1 tip side / −1 reference side)
        for i in tip_side:
            if tree.parts[i].joint >= 0:
                self.sides.append((i, 1.0))
        for i in ref_side:
            if tree.parts[i].joint >= 0:
                self.sides.append((i, -1.0))
        if not self.sides:
            raise FrameError(f"no joint moves {frame} relative to {relative_to}")
        self.sides.sort(key=lambda it: tree.parts[it[0]].motor_id or 0)
        self.joint_index = np.array([tree.parts[i].joint for i, _ in self.sides])
        self.joints = tuple(tree.motor_ids[j] for j in self.joint_index)

    def path_to_root(self, part: int) -> list[int]:
        out = []
        while part >= 0:
            out.append(part)
            part = self.tree.parts[part].parent
        return out

    def fk(self, q_full: Array) -> tuple[Array, dict[int, Array], Array, Array]:
        tree = self.tree
        fi, ri = tree.frame(self.frame), tree.frame(self.relative_to)
        want = {i for i, _ in self.sides} | {p for p in (fi.part, ri.part) if p >= 0}
        poses = {key: np.array(v) for key, v in tree.part_poses(q_full, want).items()}
        batch = q_full.shape[:-1]
        W_f = poses[fi.part] @ fi.offset if fi.part >= 0 else np.tile(np.eye(4), batch + (1, 1))
        W_r = poses[ri.part] @ ri.offset if ri.part >= 0 else np.tile(np.eye(4), batch + (1, 1))
        return invert(W_r) @ W_f, poses, W_f, W_r

    def jacobian(self, poses: dict[int, Array], W_f: Array, W_r: Array) -> Array:
        """``(B, 6, k)``: d(position mm, rotation rad)/dθ in the reference frame."""
        cols = []
        p = W_f[..., :3, 3]
        for i, side in self.sides:
            part = self.tree.parts[i]
            a = poses[i][..., :3, part.axis] * part.sign
            o = poses[i][..., :3, 3]
            cols.append(side * np.concatenate([np.cross(a, p - o), a], axis=-1))
        J = np.stack(cols, axis=-1)  # world
        Rt = np.swapaxes(W_r[..., :3, :3], -1, -2)
        return np.concatenate([Rt @ J[..., :3, :], Rt @ J[..., 3:, :]], axis=-2)

    def solve(
        self,
        T_target: Array,
        q_ref: Array,
        limits: Array,
        has_rot: Array | None = None,
        seeds: int = 8,
        max_iter: int = 200,
        tol_mm: float = 1e-9,
        tol_rad: float = 1e-11,
        rng_seed: int = 0,
    ) -> NumericResult:
        """Solve ``N`` targets (``(N, 4, 4)``, in ``relative_to``) from several seeds.

        ``q_ref``: ``(n,)`` radians of every motor (the first seed, and the values of the motors
        not in the chain); ``limits``: ``(n, 2)`` radians; ``has_rot``: ``(N,)`` (False = position
        only). Per target the converged seed nearest ``q_ref`` wins.
        """
        T_target = np.asarray(T_target, dtype=np.float64).reshape(-1, 4, 4)
        N = T_target.shape[0]
        k = len(self.joint_index)
        has_rot = np.ones(N, bool) if has_rot is None else np.asarray(has_rot, bool)
        lo, hi = limits[self.joint_index, 0], limits[self.joint_index, 1]
        rng = np.random.default_rng(rng_seed)
        q0 = np.clip(q_ref[self.joint_index], lo, hi)
        S = max(1, seeds)
        init = np.empty((N, S, k))
        init[:, 0] = q0
        if S > 1:
            init[:, 1:] = rng.uniform(lo, hi, (N, S - 1, k))
        q = init.reshape(N * S, k)
        B = N * S
        Tt = np.repeat(T_target, S, axis=0)
        rot = np.repeat(has_rot, S)
        lam = np.full(B, 1e-3)
        qref_b = np.broadcast_to(q_ref, (B, len(q_ref)))

        def evaluate(idx: Array, qc: Array) -> tuple[Array, dict[int, Array], Array, Array, Array, Array]:
            full = qref_b[idx].copy()
            full[:, self.joint_index] = qc
            T, poses, W_f, W_r = self.fk(full)
            ep = Tt[idx, :3, 3] - T[:, :3, 3]
            er = _rotvec(Tt[idx, :3, :3] @ np.swapaxes(T[:, :3, :3], -1, -2))
            er[~rot[idx]] = 0.0
            e = np.concatenate([ep, er * ROT_WEIGHT_MM], axis=-1)
            return e, poses, W_f, W_r, np.linalg.norm(ep, axis=-1), np.linalg.norm(er, axis=-1)

        every = np.arange(B)
        e, poses, W_f, W_r, np_, nr = evaluate(every, q)
        cost = np.einsum("bi,bi->b", e, e)
        iters = np.zeros(B, int)
        done = (np_ < tol_mm) & (nr < tol_rad)
        eye = np.eye(k)
        for _ in range(max_iter):
            act = np.nonzero(~done)[0]
            if act.size == 0:
                break
            pa = {key: v[act] for key, v in poses.items()}
            J = self.jacobian(pa, W_f[act], W_r[act])
            J[:, 3:, :] *= ROT_WEIGHT_MM
            J[~rot[act], 3:, :] = 0.0
            JtJ = np.einsum("bij,bik->bjk", J, J)
            g = np.einsum("bij,bi->bj", J, e[act])
            damp = lam[act, None, None] * (eye * np.diagonal(JtJ, axis1=1, axis2=2)[:, None, :] + 1e-9 * eye)
            step = np.linalg.solve(JtJ + damp, g[..., None])[..., 0]
            q_new = np.clip(q[act] + step, lo, hi)
            e2, poses2, Wf2, Wr2, np2, nr2 = evaluate(act, q_new)
            cost2 = np.einsum("bi,bi->b", e2, e2)
            better = cost2 < cost[act]
            ib = act[better]
            q[ib] = q_new[better]
            e[ib] = e2[better]
            cost[ib] = cost2[better]
            np_[ib] = np2[better]
            nr[ib] = nr2[better]
            for key in poses:
                poses[key][ib] = poses2[key][better]
            W_f[ib] = Wf2[better]
            W_r[ib] = Wr2[better]
            lam[act] = np.where(better, np.maximum(lam[act] / 3.0, 1e-12), np.minimum(lam[act] * 4.0, 1e8))
            iters[act] += 1
            done |= ((np_ < tol_mm) & (nr < tol_rad)) | (lam >= 1e8)
            # a target is finished as soon as one of its seeds has converged
            solved = ((np_ < tol_mm) & (nr < tol_rad)).reshape(N, S).any(axis=1)
            done |= np.repeat(solved, S)
        conv = (np_ < max(tol_mm, 1e-7)) & (nr < max(tol_rad, 1e-9))
        q = q.reshape(N, S, k)
        conv_s = conv.reshape(N, S)
        dist = np.linalg.norm(q - q0, axis=-1) + np.where(conv_s, 0.0, 1e9) + cost.reshape(N, S) * 1e-3
        best = np.argmin(dist, axis=1)
        pick = (np.arange(N), best)
        return NumericResult(
            q[pick], conv_s[pick], np_.reshape(N, S)[pick], nr.reshape(N, S)[pick], iters.reshape(N, S)[pick]
        )
