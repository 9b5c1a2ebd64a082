"""Cart-table ZMP preview control (Kajita et al., ICRA 2003; the integral form of Katayama et al.
1985), one horizontal axis at a time, both axes in one pass.

The cart-table model: the centre of mass ``c`` at constant height ``z_c`` with the jerk as input,
state ``x = (c, ċ, c̈)``, ``x⁺ = A x + B u``, ZMP ``p = C x = c − (z_c / g) c̈``. The augmented
system (tracking error integral and state increments) gives the Riccati solution ``P`` (scipy's
``solve_discrete_are``), the gains ``G_i`` (integral), ``G_x`` (state) and the preview gains
``G_d(j)``, j = 1…N_L, computed once; the control is

    u_k = −G_i Σ_{i≤k} (p_i − p^ref_i) − G_x x_k − Σ_j G_d(j) p^ref_{k+j}.

The preview sum of a whole reference is one correlation; only the 3-state recursion loops.
Units: mm, s (the gains do not depend on the length unit: error and jerk are both squared).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

G_MM_S2 = 9806.65


class PreviewController:
    """Gains of the preview controller for time step ``dt_s``, CoM height ``zc_mm``, preview
    ``preview_s`` and weights ``q`` (ZMP error) and ``r`` (jerk). Attributes: ``A``, ``B``, ``C``,
    ``P`` (4×4), ``Gi``, ``Gx`` (3,), ``Gd`` (N_L,), ``closed_loop`` (4×4), ``spectral_radius``."""

    def __init__(self, dt_s: float, zc_mm: float, preview_s: float = 1.0, q: float = 1.0, r: float = 1e-6) -> None:
        self.dt, self.zc = float(dt_s), float(zc_mm)
        dt = self.dt
        self.A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        self.B = np.array([[dt**3 / 6.0], [dt * dt / 2.0], [dt]])
        self.C = np.array([[1.0, 0.0, -self.zc / G_MM_S2]])
        A1 = np.block([[np.eye(1), self.C @ self.A], [np.zeros((3, 1)), self.A]])
        B1 = np.vstack([self.C @ self.B, self.B])
        I1 = np.array([[1.0], [0.0], [0.0], [0.0]])
        F1 = np.vstack([self.C @ self.A, self.A])
        Q1 = np.zeros((4, 4))
        Q1[0, 0] = q
        R = np.array([[r]])
        P = solve_discrete_are(A1, B1, Q1, R)
        S = np.linalg.inv(R + B1.T @ P @ B1)
        self.P = P
        self.Gi = float((S @ B1.T @ P @ I1)[0, 0])
        self.Gx = (S @ B1.T @ P @ F1)[0]
        self.closed_loop = A1 - B1 @ (S @ B1.T @ P @ A1)
        self.spectral_radius = float(np.abs(np.linalg.eigvals(self.closed_loop)).max())
        n = max(1, round(preview_s / dt))
        Gd = np.empty(n)
        Gd[0] = -self.Gi
        X = -self.closed_loop.T @ P @ I1
        for j in range(1, n):
            Gd[j] = (S @ B1.T @ X)[0, 0]
            X = self.closed_loop.T @ X
        self.Gd = Gd

    def run(self, zmp_ref: np.ndarray, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The CoM states ``(K, 3, D)`` (position, velocity, acceleration) and the model's ZMP
        ``(K, D)`` for a reference ``zmp_ref (K, D)``; the reference is held at its last value
        beyond its end for the preview. ``x0`` ``(3, D)``: the initial state (default: at rest
        over the first reference point)."""
        ref = np.asarray(zmp_ref, dtype=np.float64)
        K, D = ref.shape
        n = len(self.Gd)
        padded = np.vstack([ref, np.repeat(ref[-1:], n, axis=0)])
        # f_k = Σ_{j=1..n} Gd(j) ref[k + j]: a correlation of each axis with the gains
        f = np.stack([np.correlate(padded[1:, d], self.Gd, mode="valid")[:K] for d in range(D)], axis=1)
        x = np.zeros((3, D))
        x[0] = ref[0]
        if x0 is not None:
            x[:] = x0
        (a00, a01, a02), (_, a11, a12), _ = self.A.tolist()
        b0, b1, b2 = self.B[:, 0].tolist()
        c0, _, c2 = self.C[0].tolist()
        g0, g1, g2 = self.Gx.tolist()
        gi = self.Gi
        states = np.empty((K, 3, D))
        zmp = np.empty((K, D))
        for d in range(D):  # plain floats: the recursion is 3 numbers a step
            p0, v0, a0 = x[:, d].tolist()
            r, fd = ref[:, d].tolist(), f[:, d].tolist()
            out = [0.0] * (3 * K)
            zk = [0.0] * K
            err = 0.0
            for k in range(K):
                out[3 * k], out[3 * k + 1], out[3 * k + 2] = p0, v0, a0
                z = c0 * p0 + c2 * a0
                zk[k] = z
                err += z - r[k]
                u = -gi * err - (g0 * p0 + g1 * v0 + g2 * a0) - fd[k]
                p0, v0, a0 = a00 * p0 + a01 * v0 + a02 * a0 + b0 * u, a11 * v0 + a12 * a0 + b1 * u, a0 + b2 * u
            states[:, :, d] = np.asarray(out).reshape(K, 3)
            zmp[:, d] = zk
        return states, zmp


__all__ = ["G_MM_S2", "PreviewController"]
