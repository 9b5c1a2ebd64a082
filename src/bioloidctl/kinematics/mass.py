"""Centre of mass of the whole body and of each link, batch-first (pure numpy).

The whole-body centre of mass is computed by one backward pass over the part tree: for each part
``i`` the mass-weighted sum of the centres below it, in its own frame,

    S_i = m_i c_i + Σ_children ( M_c t_c + R_c J_c(θ_c) S_c ),

where ``(R_c, t_c)`` is the child's constant ``T`` and ``J_c`` its joint rotation; the root's
``S`` over the total mass is the centre of mass. Each joint costs one planar rotation of a
3-vector (no 4×4 products); constant subtrees fold to constants; signed-permutation rotations
(every constant rotation but the hip-yaw blocks of the Premium type A) cost nothing beyond sign
changes. Poses are processed in chunks so the work stays in cache.

Angles: degrees at the interface (``q_deg (..., n)`` in ``robot.motor_ids`` order); millimetres
and grams throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..model import mass as massmod
from ..model.robot import Robot
from .transforms import Array, invert
from .tree import TreeKinematics

CHUNK = 4096
_PLANES = ((1, 2), (2, 0), (0, 1))


@dataclass
class _Val:
    """A symbolic component at compile time: ``sign · register + const`` (register None = 0)."""

    reg: int | None = None
    sign: float = 1.0
    const: float = 0.0


class _Program:
    """Straight-line numpy operations over a register file, built once per model.

    Operands are registers (``("r", k)``), cosine/sine rows of a joint (``("c", j)``, ``("s", j)``)
    or Python floats. Ops: ``mul`` (out = a·b), ``iadd``/``isub`` (out ±= a), ``addc`` (out += k).
    """

    def __init__(self) -> None:
        self.ops: list[tuple] = []
        self.free: list[int] = []
        self.nreg = 0

    def alloc(self) -> int:
        if self.free:
            return self.free.pop()
        self.nreg += 1
        return self.nreg - 1

    def release(self, v: _Val) -> None:
        if v.reg is not None:
            self.free.append(v.reg)

    def materialise(self, v: _Val) -> _Val:
        """Fold the constant into the register (value = sign · reg)."""
        if v.reg is not None and v.const != 0.0:
            self.ops.append(("addc", v.reg, v.sign * v.const))
            v = _Val(v.reg, v.sign, 0.0)
        return v

    def scaled(self, v: _Val, row: tuple[str, int], k: float = 1.0) -> _Val:
        """``k · row · v`` for a materialised or constant ``v``, in a new register."""
        out = self.alloc()
        if v.reg is None:
            self.ops.append(("mul", out, row, k * v.const))
            return _Val(out, 1.0, 0.0)
        self.ops.append(("mul", out, row, ("r", v.reg)))
        if k != 1.0 and k != -1.0:
            self.ops.append(("mul", out, ("r", out), abs(k)))
        return _Val(out, v.sign * (1.0 if k >= 0 else -1.0), 0.0)

    def add_into(self, acc: _Val, v: _Val, k: float = 1.0) -> _Val:
        """``acc + k · v`` (consumes both)."""
        const = acc.const + k * v.const
        if v.reg is None:
            return _Val(acc.reg, acc.sign, const)
        if acc.reg is None:
            if abs(k) == 1.0:
                return _Val(v.reg, v.sign * k, const)
            self.ops.append(("mul", v.reg, ("r", v.reg), k))
            return _Val(v.reg, v.sign, const)
        coef = k * v.sign * acc.sign  # acc.reg += coef · v.reg keeps acc's sign
        if coef == 1.0:
            self.ops.append(("iadd", acc.reg, ("r", v.reg)))
        elif coef == -1.0:
            self.ops.append(("isub", acc.reg, ("r", v.reg)))
        else:
            self.ops.append(("mul", v.reg, ("r", v.reg), coef))
            self.ops.append(("iadd", acc.reg, ("r", v.reg)))
        self.free.append(v.reg)
        return _Val(acc.reg, acc.sign, const)

    def bind(self, C: np.ndarray, S: np.ndarray, regs: np.ndarray) -> list[tuple]:
        """The ops as ``(ufunc, a, b, out)`` on these buffers: ``C``, ``S`` ``(J, N)`` the cosines
        and sines of the joint angles (:func:`sincos_rows`), ``regs`` ``(nreg, N)``. Running the
        list is one ufunc call an op."""
        cur = 0

        def operand(x):
            if not isinstance(x, tuple):
                return x
            return C[cur] if x[0] == "c" else S[cur] if x[0] == "s" else regs[x[1]]

        out: list[tuple] = []
        for op in self.ops:
            kind = op[0]
            if kind == "sincos":  # the joint whose rows ("c", 0) and ("s", 0) name from here
                cur = op[2]
            elif kind == "mul":
                out.append((np.multiply, operand(op[2]), operand(op[3]), regs[op[1]]))
            elif kind == "iadd":
                out.append((np.add, regs[op[1]], operand(op[2]), regs[op[1]]))
            elif kind == "isub":
                out.append((np.subtract, regs[op[1]], operand(op[2]), regs[op[1]]))
            else:  # addc
                out.append((np.add, regs[op[1]], op[2], regs[op[1]]))
        return out

    def python(self, joints: int, total: list[_Val], mass_g: float) -> str:
        """The same program as the source of a Python function ``com(q)`` of one pose (``q``: the
        joint angles in degrees, a sequence in program-row order) → ``(x, y, z)``: straight-line
        float arithmetic, ~10 µs where a numpy call costs ~1 µs an op."""

        def operand(x):
            if not isinstance(x, tuple):
                return repr(float(x))
            return f"{x[0]}{x[1]}" if x[0] == "r" else x[0]

        lines = ["def com(q):"]
        for op in self.ops:
            kind = op[0]
            if kind == "sincos":
                lines.append(f"    a = q[{op[2]}] * {math.pi / 180.0!r}")
                lines.append("    c = cos(a); s = sin(a)")
            elif kind == "mul":
                lines.append(f"    r{op[1]} = {operand(op[2])} * {operand(op[3])}")
            elif kind == "iadd":
                lines.append(f"    r{op[1]} += {operand(op[2])}")
            elif kind == "isub":
                lines.append(f"    r{op[1]} -= {operand(op[2])}")
            else:
                lines.append(f"    r{op[1]} += {float(op[2])!r}")
        comps = [
            repr(v.const / mass_g) if v.reg is None else f"({v.sign!r} * r{v.reg} + {v.const!r}) / {mass_g!r}"
            for v in total
        ]
        lines.append(f"    return ({', '.join(comps)})")
        return "\n".join(lines) + "\n"


#: sines and cosines by table: θ = k·2π/M + r, the table (2 × 128 KiB) holds sin/cos(k·2π/M), and
#: |r| ≤ π/M is small enough for two-term series (sin: r − r³/6, error < 1e-21; cos: 1 − r²/2,
#: error < 6e-17): 20 passes of cheap ufuncs over the rows, ~7 ns an angle for the pair, where
#: libm's tan, sin and cos cost 13–20 ns each
SINCOS_M = 16384
_D = 2.0 * math.pi / SINCOS_M
_TS = np.sin(np.arange(SINCOS_M) * _D)
_TC = np.cos(np.arange(SINCOS_M) * _D)
_C1, _C3 = _D, -(_D**3) / 6.0  # sin(r'D) = r'(C1 + r'^2 C3), |r'| ≤ 1/2
_K2 = -(_D**2) / 2.0  # cos(r'D) = 1 + r'^2 K2
#: 1.5·2^52: x + this rounds x (|x| < 2^51) to the nearest integer, held in the low mantissa bits
_ROUND = 6755399441055744.0


def sincos_rows(q_deg: Array, C: Array, S: Array, w: dict[str, Array]) -> None:
    """``C``, ``S`` ``(J, N)`` ← cos and sin of the angles ``q_deg`` ``(J, N)`` (degrees, any
    magnitude; a transposed view is fine), with the work rows ``w`` (``t, k, r2, a, b`` float and
    ``i`` int64, ``(J, N)``). Within 1e-15 of ``np.sin``/``np.cos`` of ``np.radians(q_deg)``."""
    t, k, r2, a, b, i = w["t"], w["k"], w["r2"], w["a"], w["b"], w["i"]
    np.copyto(t, q_deg)  # contiguous first: the passes below then stream
    np.multiply(t, SINCOS_M / 360.0, out=t)  # the angle in table steps
    np.add(t, _ROUND, out=k)  # rounded to an integer k in the float's low mantissa bits
    np.bitwise_and(k.view(np.int64), SINCOS_M - 1, out=i)  # k mod M (negative k too)
    np.subtract(k, _ROUND, out=k)  # k as a float
    np.subtract(t, k, out=t)  # r' in [-0.5, 0.5] steps
    np.take(_TS, i, out=S, mode="clip")  # (in range already: clip skips the bounds check)
    np.take(_TC, i, out=C, mode="clip")
    np.multiply(t, t, out=r2)
    np.multiply(r2, _C3, out=a)  # a = sin r
    np.add(a, _C1, out=a)
    np.multiply(a, t, out=a)
    np.multiply(r2, _K2, out=b)  # b = cos r
    np.add(b, 1.0, out=b)
    np.multiply(C, a, out=t)  # sin = S cos r + C sin r ; cos = C cos r − S sin r
    np.multiply(S, a, out=a)
    np.multiply(S, b, out=S)
    np.add(S, t, out=S)
    np.multiply(C, b, out=C)
    np.subtract(C, a, out=C)


def _execute(bound: list[tuple]) -> None:
    for f, a, b, out in bound:
        if b is None:
            f(a, out=out)
        else:
            f(a, b, out=out)


@dataclass(frozen=True)
class _Node:
    index: int
    parent: int
    R: np.ndarray  # (3, 3) of the part's T
    t: np.ndarray  # (3,)
    joint: int  # column of q, or -1
    plane: tuple[int, int]
    sign: float
    m_c: np.ndarray  # (3,) own mass × own centre (part frame)
    subtree_mass: float


class MassKinematics:
    """The mass model of a :class:`Robot` compiled for fast whole-body centres of mass."""

    def __init__(self, robot: Robot, tree: TreeKinematics | None = None) -> None:
        self.robot = robot
        self.tree = tree or TreeKinematics(robot)
        parts = [p for p, _, _ in robot.iter_parts()]
        tp = self.tree.parts
        n = len(tp)
        sub = np.zeros(n)
        own = np.zeros((n, 3))
        for i, p in enumerate(parts):
            if p.mass_g:
                sub[i] = p.mass_g
                own[i] = p.mass_g * np.asarray(p.com_mm or (0.0, 0.0, 0.0))
        for i in range(n - 1, -1, -1):
            if tp[i].parent >= 0:
                sub[tp[i].parent] += sub[i]
        self.total_mass_g = round(float(sum(sub[i] for i in range(n) if tp[i].parent < 0)), 9)
        self.nodes = tuple(
            _Node(
                i,
                tp[i].parent,
                tp[i].T[:3, :3].copy(),
                tp[i].T[:3, 3].copy(),
                tp[i].joint,
                _PLANES[tp[i].axis],
                tp[i].sign,
                own[i],
                float(sub[i]),
            )
            for i in range(n)
            if sub[i] > 0
        )
        self.links = massmod.links(robot)
        self._joints = sorted({nd.joint for nd in self.nodes if nd.joint >= 0})
        self._prog, self._total = self._compile()
        self._bindings: dict[int, tuple] = {}
        self._all_joints = self._joints == list(range(len(robot.motor_ids)))
        namespace: dict = {"cos": math.cos, "sin": math.sin}
        exec(self._prog.python(len(self._joints), self._total, self.total_mass_g or 1.0), namespace)
        self._com1 = namespace["com"]

    # -- whole body ------------------------------------------------------------------------------
    def _compile(self) -> tuple[_Program, list[_Val]]:
        """The backward pass as a :class:`_Program`; returns it and the world-frame result."""
        prog = _Program()
        row = {j: k for k, j in enumerate(self._joints)}
        S: dict[int, list[_Val]] = {}
        total = [_Val(), _Val(), _Val()]
        for nd in reversed(self.nodes):
            v = S.pop(nd.index, [_Val(), _Val(), _Val()])
            v = [_Val(x.reg, x.sign, x.const + float(nd.m_c[k])) for k, x in enumerate(v)]
            if nd.joint >= 0:
                i, j = nd.plane
                prog.ops.append(("sincos", 0, row[nd.joint]))  # into the c and s rows, just before use
                cj, sj, sg = ("c", 0), ("s", 0), nd.sign
                u, w = prog.materialise(v[i]), prog.materialise(v[j])
                # u' = c u − σ s w,  w' = σ s u + c w
                nu = prog.add_into(prog.scaled(u, cj), prog.scaled(w, sj), -sg)
                nw = prog.add_into(prog.scaled(w, cj), prog.scaled(u, sj), sg)
                prog.release(u)
                prog.release(w)
                v[i], v[j] = nu, nw
            shared = (nd.R != 0.0).sum(axis=0) > 1  # components that feed more than one row
            out = []
            for r in range(3):
                acc = _Val(const=nd.subtree_mass * float(nd.t[r]))
                for k in range(3):
                    coef = float(nd.R[r, k])
                    if coef != 0.0:
                        x = v[k]
                        if x.reg is not None and shared[k]:
                            y = prog.alloc()  # this component feeds two rows: a scaled copy
                            prog.ops.append(("mul", y, ("r", x.reg), x.sign * coef))
                            x, coef = _Val(y, 1.0, x.const * coef), 1.0
                        acc = prog.add_into(acc, x, coef)
                out.append(acc)
            for k in range(3):
                if v[k].reg is not None and shared[k]:
                    prog.release(v[k])
            target = total if nd.parent < 0 else S.setdefault(nd.parent, [_Val(), _Val(), _Val()])
            for k in range(3):
                target[k] = prog.add_into(target[k], out[k])
        return prog, total

    def _bound(self, N: int) -> tuple[dict[str, Array], Array, list[tuple]]:
        """Buffers and bound program for chunks of ``N`` poses (a few sizes kept; not thread-safe)."""
        hit = self._bindings.get(N)
        if hit is None:
            if len(self._bindings) >= 8:
                self._bindings.pop(next(iter(self._bindings)))
            J = len(self._joints)
            w = {name: np.empty((J, N)) for name in ("C", "S", "t", "k", "r2", "a", "b")}
            w["i"] = np.empty((J, N), dtype=np.int64)
            regs = np.empty((max(1, self._prog.nreg), N))
            hit = self._bindings[N] = (w, regs, self._prog.bind(w["C"], w["S"], regs))
        return hit

    def com_world(self, q_deg: Array) -> Array:
        """Whole-body centre of mass in the world (``.rbt`` root) frame: ``(..., n)`` → ``(..., 3)``.
        One pose (``(n,)``) runs the program as Python floats (~10 µs); a batch runs it as numpy
        ufuncs over chunks of poses (~200 ns a pose)."""
        if self.total_mass_g <= 0:
            raise ModelError(f"the model {self.robot.name!r} has no masses (see docs/mass.md)")
        q = np.asarray(q_deg, dtype=np.float64)
        if q.ndim == 1:
            vals = q.tolist() if self._all_joints else q[self._joints].tolist()
            return np.array(self._com1(vals))
        batch = q.shape[:-1]
        flat = q.reshape(-1, q.shape[-1])
        total = flat.shape[0]
        out = np.empty((total, 3))
        inv_mass = 1.0 / self.total_mass_g
        for a in range(0, total, CHUNK):
            qc = flat[a : a + CHUNK]
            w, regs, ops = self._bound(qc.shape[0])
            cols = qc.T if self._all_joints else qc[:, self._joints].T  # (J, N), no copy when all
            sincos_rows(cols, w["C"], w["S"], w)
            _execute(ops)
            res = out[a : a + qc.shape[0]]
            for k, v in enumerate(self._total):  # (sign · register + const) / mass, in two passes
                if v.reg is None:
                    res[:, k] = v.const * inv_mass
                else:
                    np.multiply(regs[v.reg], v.sign * inv_mass, out=res[:, k])
                    if v.const:
                        np.add(res[:, k], v.const * inv_mass, out=res[:, k])
        return out.reshape(batch + (3,))

    def com(self, q_deg: Array, relative_to: str = "world", com_world: Array | None = None) -> Array:
        """Whole-body centre of mass in a named frame: ``(..., n)`` → ``(..., 3)`` mm
        (``com_world``: the result of :meth:`com_world` for these poses, when already known)."""
        c = self.com_world(q_deg) if com_world is None else com_world
        if relative_to == "world":
            return c
        T = self.tree.world_poses([relative_to], np.radians(np.asarray(q_deg, dtype=np.float64)))[relative_to]
        return to_frame(T, c)

    # -- per link --------------------------------------------------------------------------------
    def link_centres(self, q_deg: Array, relative_to: str = "world") -> dict[str, tuple[float, Array]]:
        """``{link: (mass g, centre (..., 3) mm in relative_to)}`` for every link with a mass."""
        q_rad = np.radians(np.asarray(q_deg, dtype=np.float64))
        flat = massmod.flat_parts(self.robot)
        heads = {}
        for ln in self.links:
            m, c = massmod.link_mass(self.robot, ln, flat)
            if c is not None:
                heads[ln.name] = (ln.head, m, c)
        poses = self.tree.part_poses(q_rad, {h for h, _, _ in heads.values()})
        T_ref = None
        if relative_to != "world":
            T_ref = invert(self.tree.world_poses([relative_to], q_rad)[relative_to])
        out = {}
        for name, (h, m, c) in heads.items():
            T = poses[h] if T_ref is None else T_ref @ poses[h]
            out[name] = (m, np.einsum("...ij,j->...i", T[..., :3, :3], c) + T[..., :3, 3])
        return out


def to_frame(T_world_frame: Array, p_world: Array) -> Array:
    """Points ``(..., 3)`` in the world frame → in the frame whose world pose is ``(..., 4, 4)``."""
    R = T_world_frame[..., :3, :3]
    d = p_world - T_world_frame[..., :3, 3]
    return np.einsum("...ji,...j->...i", R, d)
