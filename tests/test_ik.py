"""Inverse kinematics: closed form (every branch, limits, singularities), numeric, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bioloidctl.kinematics import fk, tree_of
from bioloidctl.kinematics import ik as cf
from bioloidctl.kinematics.solve import IKPlan
from bioloidctl.model.pose import init_pose

LIMBS = ["r_leg", "l_leg", "r_arm", "l_arm"]


def cols(robot, limb):
    return [robot.motor_ids.index(m) for m in cf.LIMB_IDS[limb]]


def random_in_limit(robot, limb, n, rng):
    lim = robot.limits_deg()[cols(robot, limb)]
    return rng.uniform(lim[:, 0], lim[:, 1], (n, lim.shape[0]))


def full_pose(robot, limb, q_limb):
    q = np.tile(init_pose(robot), (q_limb.shape[0], 1))
    q[:, cols(robot, limb)] = q_limb
    return q


@pytest.mark.parametrize("limb", LIMBS)
def test_fk_ik_fk_round_trip_10000(robot, rng, limb):
    n = 10_000
    q = random_in_limit(robot, limb, n, rng)
    frame = {"r_leg": "r_foot", "l_leg": "l_foot", "r_arm": "r_hand", "l_arm": "l_hand"}[limb]
    T = fk(robot, full_pose(robot, limb, q), [frame])[frame][1]
    plan = IKPlan(robot, tree_of(robot), limb)
    arm = limb.endswith("arm")
    outs = plan.solve(T, np.full(n, not arm), init_pose(robot))
    assert all(o.error is None for o in outs)
    best = np.array([o.solutions[0].q_deg for o in outs])
    T2 = fk(robot, full_pose(robot, limb, best), [frame])[frame][1]
    assert np.abs(T2[:, :3, 3] - T[:, :3, 3]).max() < 1e-6
    if not arm:
        assert np.abs(T2[:, :3, :3] - T[:, :3, :3]).max() < 1e-9
    # the original configuration is among the in-limit branches
    found = [min(np.abs(cf.wrap(np.radians(s.q_deg - q[i]))).max() for s in o.solutions) for i, o in enumerate(outs)]
    assert max(found) < 1e-8
    # every reported branch is in the limits and reproduces the target
    lim = robot.limits_deg()[cols(robot, limb)]
    for o in outs[:500]:
        for s in o.solutions:
            assert np.all(s.q_deg >= lim[:, 0] - 1e-9) and np.all(s.q_deg <= lim[:, 1] + 1e-9)
            assert s.residual_mm < 1e-6


def test_branches_are_ordered_by_distance_to_the_seed(robot, rng):
    plan = IKPlan(robot, tree_of(robot), "r_leg")
    q = np.array([[-45.0, 0.0, -30.0, -15.0, 15.0, 0.0]])  # knee bent less than 43.77°: 2 knee branches
    T = fk(robot, full_pose(robot, "r_leg", q), ["r_foot"])["r_foot"][1]
    seed = init_pose(robot)
    out = plan.solve(T, np.array([True]), seed)[0]
    assert len(out.solutions) >= 2
    ref = seed[cols(robot, "r_leg")]
    d = [np.linalg.norm(s.q_deg - ref) for s in out.solutions]
    assert d == sorted(d)
    seed2 = seed.copy()
    seed2[cols(robot, "r_leg")] = out.solutions[-1].q_deg
    out2 = plan.solve(T, np.array([True]), seed2)[0]
    assert np.allclose(out2.solutions[0].q_deg, out.solutions[-1].q_deg)


def test_knee_straight_singularity(robot):
    beta = np.degrees(np.arctan2(14.5, 75.0))
    q = np.array([[-45.0, 0.0, -beta, -2 * beta, beta, 0.0]])
    T = fk(robot, full_pose(robot, "r_leg", q), ["r_foot"])["r_foot"][1]
    sols = cf.leg_ik(T, "r", "foot")
    assert sols.exists[0].sum() == 2  # the knee branches coincide: only the 2 roll branches
    out = IKPlan(robot, tree_of(robot), "r_leg").solve(T, np.array([True]), init_pose(robot))[0]
    assert out.error is None
    assert np.allclose(out.solutions[0].q_deg, q[0], atol=1e-5)
    # a hair beyond full extension is unreachable, with how far
    T2 = T.copy()
    T2[0, 1, 3] -= 0.01
    out = IKPlan(robot, tree_of(robot), "r_leg").solve(T2, np.array([True]), init_pose(robot))[0]
    assert out.error is not None and "0.010 mm beyond the reach of r_leg" in out.error


def test_hip_on_ankle_roll_axis(robot):
    # foot flat and directly under the hip centre H: r_xy = 0, θ17 free → the seed's value is used
    T = np.eye(4)
    T[:3, 3] = [-38.5, -31.0 - 140.0 - 29.5, 0.0]
    sols = cf.leg_ik(T[None], "r", "foot", np.radians([-45, 0, 0, 0, 0, 0.3]))
    assert sols.exists[0].any()
    Tc = cf.leg_pose(np.nan_to_num(sols.q[0]), "r", "foot")
    ok = np.abs(Tc - T).max(axis=(1, 2)) < 1e-9
    assert ok[sols.exists[0]].all()


def test_hand_on_shoulder_axis(robot):
    # y = z = 0: θ1 is free; the seed's θ1 is used and the branches still reproduce the target
    p = np.array([-47.0 - 25.0 - 60.0, 0.0, 0.0])
    # reachable? u = 60, v = L1 = 14.5, |(u, v)| = 61.7 within [7, 142]
    sols = cf.arm_ik(p, "r", np.radians([33.0, 0, 0]))
    assert sols.exists.any()
    for k in np.nonzero(sols.exists)[0]:
        assert np.isclose(np.degrees(sols.q[k, 0]), 33.0)
        assert np.abs(cf.arm_fk(sols.q[k], "r")[:3, 3] - p).max() < 1e-9


def test_limit_blocked_target_names_the_joint(robot):
    q = np.array([[-125.0, 0.0, -30.0, -60.0, 30.0, 0.0]])  # θ7 outside [−95, 10]
    T = cf.leg_pose(np.radians(q), "r", "foot")
    out = IKPlan(robot, tree_of(robot), "r_leg").solve(T, np.array([True]), init_pose(robot))[0]
    assert out.error is not None
    assert "outside the joint limits" in out.error and "id 7" in out.error and "by 30.000°" in out.error


def test_arm_orientation_is_checked_not_dropped(robot):
    plan = IKPlan(robot, tree_of(robot), "r_arm")
    q = np.array([[30.0, -40.0, 20.0]])
    T = cf.arm_fk(np.radians(q), "r")
    out = plan.solve(T, np.array([True]), init_pose(robot))[0]
    assert out.error is None
    assert all(s.residual_deg < 1e-6 for s in out.solutions)
    T2 = T.copy()
    T2[0, :3, :3] = np.eye(3)
    out = plan.solve(T2, np.array([True]), init_pose(robot))[0]
    assert out.error is not None and "orientation not reachable" in out.error


@pytest.mark.parametrize("limb", LIMBS)
def test_numeric_agrees_with_closed_form(robot, rng, limb):
    n = 200
    q = random_in_limit(robot, limb, n, rng)
    frame = {"r_leg": "r_foot", "l_leg": "l_foot", "r_arm": "r_hand", "l_arm": "l_hand"}[limb]
    T = fk(robot, full_pose(robot, limb, q), [frame])[frame][1]
    arm = limb.endswith("arm")
    tree = tree_of(robot)
    numeric = IKPlan(robot, tree, limb, solver="numeric").solve(T, np.full(n, not arm), init_pose(robot))
    closed = IKPlan(robot, tree, limb).solve(T, np.full(n, not arm), init_pose(robot))
    conv = [o.error is None for o in numeric]
    assert np.mean(conv) >= (0.95 if arm else 0.99)
    for a, b in zip(numeric, closed):
        if a.error is None:
            # the numeric solution is one of the closed form's in-limit branches
            d = min(np.abs(cf.wrap(np.radians(a.solutions[0].q_deg - s.q_deg))).max() for s in b.solutions)
            assert d < 1e-6


def test_numeric_any_chain(robot, rng):
    """pelvis:r_foot through the part tree (the closed form is bypassed)."""
    q = random_in_limit(robot, "r_leg", 50, rng)
    T = fk(robot, full_pose(robot, "r_leg", q), ["r_foot"])["r_foot"][1]
    plan = IKPlan(robot, tree_of(robot), "pelvis:r_foot")
    assert plan.solver == "numeric" and plan.ids == (7, 9, 11, 13, 15, 17)
    outs = plan.solve(T, np.ones(50, bool), init_pose(robot))
    assert sum(o.error is None for o in outs) >= 49
    for o in outs:
        if o.error is None:
            assert o.solutions[0].residual_mm < 1e-6 and o.solutions[0].residual_deg < 1e-6


# --- CLI -------------------------------------------------------------------------------------------


def test_cli_fk_to_ik_round_trip(cli, robot, rng):
    q = random_in_limit(robot, "r_leg", 30, rng)
    lines = "".join(
        json.dumps({"angles_deg": {str(m): v for m, v in zip(cf.LIMB_IDS["r_leg"], row)}}) + "\n" for row in q
    )
    f = cli("fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl", input=lines)
    assert f.code == 0, f.err
    r = cli("ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl", "--all", input=f.out)
    assert r.code == 0, r.err
    recs = [json.loads(x) for x in r.out.splitlines()]
    assert len(recs) == 30
    for row, rec in zip(q, recs):
        assert rec["residual_mm"] < 1e-6
        best = min(
            max(abs(s["angles_deg"][str(m)] - v) for m, v in zip(cf.LIMB_IDS["r_leg"], row)) for s in rec["solutions"]
        )
        assert best < 1e-6
        assert set(rec["positions"]) == {"7", "9", "11", "13", "15", "17"}


def test_cli_single_target_and_errors(cli):
    r = cli("ik", "--chain", "r_leg", "--target", "-38.5 -200 10", "--pry", "0 0 0", "--format", "json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["angles_deg"]["7"] == pytest.approx(-45.0) and d["residual_mm"] < 1e-9
    r = cli("ik", "--chain", "r_leg", "--target", "-38.5 -300 0")
    assert r.code == 1 and r.out == "" and "beyond the reach of r_leg" in r.err
    assert len(r.err.strip().splitlines()) == 1
    r = cli("ik", "--chain", "r_leg", "--target", "-38.5 -200 10", "--pry", "0 0 80")
    assert r.code == 1 and "outside the joint limits" in r.err and "id 7" in r.err
    r = cli("ik", "--chain", "r_knee", "--target", "0 0 0")
    assert r.code != 0 and "unknown chain" in r.err and "Traceback" not in r.err
    r = cli("ik", "--chain", "r_leg")
    assert r.code != 0 and "give a target" in r.err


def test_cli_batch_with_bad_lines(cli):
    lines = (
        '{"position_mm": [-38.5, -200, 10]}\n{"position_mm": [0, -500, 0]}\nnope\n{"position_mm": [-38.5, -205, 0]}\n'
    )
    r = cli("ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl", input=lines)
    assert r.code == 1
    recs = [json.loads(x) for x in r.out.splitlines()]
    assert len(recs) == 4
    assert "angles_deg" in recs[0] and "angles_deg" in recs[3]
    assert "beyond the reach" in recs[1]["error"] and "stdin:3" in recs[2]["error"]


def test_cli_arm_and_csv(cli):
    r = cli("ik", "--chain", "r_arm", "--target", "-105.233958 -152.556083 0.156012", "--all", "--format", "csv")
    assert r.code == 0, r.err
    rows = r.out.strip().splitlines()
    assert rows[0].startswith("target,solution,q1_deg,q3_deg,q5_deg")
    assert len(rows) >= 2
    assert any(abs(float(x.split(",")[2]) + 89.941406) < 1e-4 for x in rows[1:])


def test_cli_legs_helper(cli, robot):
    r = cli(
        "ik",
        "--chain",
        "legs",
        "--support",
        "r_foot",
        "--target",
        "38.5 210 0",
        "--pry",
        "0 0 0",
        "--swing",
        "77 0 30",
        "--format",
        "json",
    )
    assert r.code == 0, r.err
    d = json.loads(r.out)
    q = init_pose(robot)
    for k, v in d["angles_deg"].items():
        q[robot.motor_ids.index(int(k))] = v
    res = fk(robot, q, ["pelvis", "l_foot"], "r_foot")
    assert np.allclose(res["pelvis"][1][:3, 3], [38.5, 210, 0], atol=1e-6)
    assert np.allclose(res["pelvis"][1][:3, :3], np.eye(3), atol=1e-9)
    assert np.allclose(res["l_foot"][1][:3, 3], [77, 0, 30], atol=1e-6)


@pytest.mark.parametrize("side", ["r", "l"])
def test_vectorised_leg_solve_matches_the_plan(robot, rng, side):
    from bioloidctl.kinematics.solve import leg_solve

    limb = f"{side}_leg"
    q = random_in_limit(robot, limb, 3000, rng)
    frame = f"{side}_foot"
    T = fk(robot, full_pose(robot, limb, q), [frame])[frame][1]
    c = cols(robot, limb)
    best, found, count = leg_solve(T, side, "foot", robot.limits_deg()[c], init_pose(robot)[c])
    assert found.all() and (count >= 1).all()
    outs = IKPlan(robot, tree_of(robot), limb).solve(T, np.ones(len(T), bool), init_pose(robot))
    want = np.array([o.solutions[0].q_deg for o in outs])
    assert np.abs(best - want).max() < 1e-7
    assert np.array_equal(count, [len(o.solutions) for o in outs])
    # a blocked target: nothing found, NaN angles
    bad = cf.leg_pose(np.radians([[-125.0, 0, -30, -60, 30, 0]]), "r", "foot")
    if side == "l":
        bad = bad * cf._SIGN_MM
    b, f, _ = leg_solve(bad, side, "foot", robot.limits_deg()[c], init_pose(robot)[c])
    assert not f[0] and np.isnan(b[0]).all()


def test_single_target_path_equals_the_batch_kernel():
    """One target takes a Python-float path (latency); it must give the batch kernel's answer."""
    from bioloidctl.kinematics.ik import leg_ik
    from bioloidctl.kinematics.legs import leg_pose

    rng = np.random.default_rng(11)
    for _ in range(300):
        q = rng.uniform(-1.5, 1.5, 6)
        for side in ("r", "l"):
            for frame in ("foot", "ankle"):
                T = leg_pose(q, side, frame)
                one = leg_ik(T, side, frame)
                two = leg_ik(np.stack([T, T]), side, frame)
                assert (one.exists == two.exists[0]).all()
                np.testing.assert_allclose(np.nan_to_num(one.q, nan=9.0), np.nan_to_num(two.q[0], nan=9.0), atol=1e-9)
                batch = leg_pose(np.stack([q, q]), side, frame)[0]
                np.testing.assert_allclose(leg_pose(q, side, frame), batch, atol=1e-9)
