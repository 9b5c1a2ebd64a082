"""Optional peer measurements on the right leg of ../shared/data/urdf (Pinocchio, ikpy).

Each function returns a dict of numbers, or a dict saying why it could not run. The peers use
their own model of the leg (the community URDF), with targets from their own FK at random poses
within that URDF's limits, so each is measured on problems it can solve.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT.parent / "shared/data/urdf/bioloid_ros2_typea/typea.urdf"
LEG_JOINTS = [
    "r_hip_twist_joint",
    "r_hip_lateral_joint",
    "r_hip_swing_joint",
    "r_knee_joint",
    "r_ankle_swing_joint",
    "r_ankle_lateral_joint",
]
FOOT = "r_foot_link"


def _pin_leg():
    """(pinocchio, model, data, foot frame id), or a dict saying why Pinocchio cannot run."""
    if not URDF.exists():
        return {"pinocchio": "no ../shared/data/urdf"}
    try:
        import pinocchio as pin
    except ImportError:
        return {"pinocchio": "not installed (pip install pin)"}

    full = pin.buildModelFromUrdf(str(URDF))
    lock = [full.getJointId(n) for n in full.names[1:] if n not in LEG_JOINTS]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    return pin, model, model.createData(), model.getFrameId(FOOT)


def pinocchio_fk(reps: int = 20000) -> dict:
    leg = _pin_leg()
    if isinstance(leg, dict):
        return leg
    pin, model, data, fid = leg
    rng = np.random.default_rng(0)
    qs = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (reps, model.nq))
    t = time.perf_counter()
    for q in qs:
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, fid)
    dt = time.perf_counter() - t
    return {"pinocchio_fk_poses_per_s": reps / dt, "pinocchio_fk_us_per_pose": dt / reps * 1e6}


def pinocchio_ik(n: int = 200) -> dict:
    """Pinocchio's damped-least-squares example loop (it ignores joint limits), from neutral."""
    leg = _pin_leg()
    if isinstance(leg, dict):
        return leg
    pin, model, data, fid = leg
    rng = np.random.default_rng(1)
    targets = []
    for q in rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (n, model.nq)):
        pin.framesForwardKinematics(model, data, q)
        targets.append(data.oMf[fid].copy())
    ok, in_lim = 0, 0
    t = time.perf_counter()
    for target in targets:
        q = pin.neutral(model)
        for _ in range(1000):
            pin.framesForwardKinematics(model, data, q)
            iMd = data.oMf[fid].actInv(target)
            err = pin.log(iMd).vector
            if np.linalg.norm(err) < 1e-6:
                ok += 1
                lo, hi = model.lowerPositionLimit, model.upperPositionLimit
                in_lim += bool(np.all(q >= lo - 1e-9) & np.all(q <= hi + 1e-9))
                break
            J = pin.computeFrameJacobian(model, data, q, fid)
            J = -np.dot(pin.Jlog6(iMd.inverse()), J)
            v = -J.T.dot(np.linalg.solve(J.dot(J.T) + 1e-12 * np.eye(6), err))
            q = pin.integrate(model, q, v * 1e-1)
    dt = time.perf_counter() - t
    return {
        "pinocchio_dls_solves_per_s": n / dt,
        "pinocchio_dls_ms_per_solve": dt / n * 1e3,
        "pinocchio_dls_convergence": ok / n,
        "pinocchio_dls_in_limit_fraction": in_lim / n,
    }


def ikpy_ik(n: int = 30) -> dict:
    if not URDF.exists():
        return {"ikpy": "no ../shared/data/urdf"}
    try:
        from ikpy.chain import Chain
    except ImportError:
        return {"ikpy": "not installed (pip install ikpy)"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            chain = Chain.from_urdf_file(str(URDF), base_elements=["torso_link", "r_hip_twist_joint"], name="r_leg")
        except Exception as exc:  # ikpy raises plain exceptions on URDFs it cannot follow
            return {"ikpy": f"could not build the chain: {exc}"}
    names = [link.name for link in chain.links]
    if not any("ankle_lateral" in nm for nm in names):
        return {"ikpy": f"the chain ikpy followed is not the right leg: {names}"}
    mask = [link.name in LEG_JOINTS for link in chain.links]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(chain.links, active_links_mask=mask)
    rng = np.random.default_rng(2)
    bounds = [link.bounds for link, m in zip(chain.links, mask) if m]
    ok = 0
    t = time.perf_counter()
    for _ in range(n):
        q = np.zeros(len(chain.links))
        q[np.array(mask)] = [rng.uniform(max(b[0], -2), min(b[1], 2)) for b in bounds]
        T = chain.forward_kinematics(q)
        sol = chain.inverse_kinematics(T[:3, 3], T[:3, :3], orientation_mode="all")
        T2 = chain.forward_kinematics(sol)
        if np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 1e-3 and np.abs(T2[:3, :3] - T[:3, :3]).max() < 1e-3:
            ok += 1
    dt = time.perf_counter() - t
    return {"ikpy_solves_per_s": n / dt, "ikpy_ms_per_solve": dt / n * 1e3, "ikpy_success_1um": ok / n}
