"""Chains, closed forms, mirror symmetry, test vectors, fast leg FK, part-tree FK."""

from __future__ import annotations

import numpy as np
import pytest

import closed_forms as CF
from bioloidctl.kinematics import chains as C
from bioloidctl.kinematics import fk, tree_of
from bioloidctl.kinematics.legs import LEG_IDS, leg_pose
from bioloidctl.kinematics.transforms import invert, is_rotation, rot_x, rot_y, rot_z, sincos
from bioloidctl.model.pose import deg_from_position, init_pose

N = 2000
TOL = 1e-9


def rand_q(rng, n, shape=(N,)):
    return rng.uniform(-np.pi, np.pi, shape + (n,))


def test_every_elementary_matrix_is_rigid():
    count = 0
    for chain in C.CHAINS.values():
        for step in chain.steps:
            if isinstance(step, C.Fixed):
                assert is_rotation(step.T[:3, :3], 1e-15), (chain.name, step.frame)
                assert np.array_equal(step.T[3], [0, 0, 0, 1])
                count += 1
    assert count == 2 * 4 + 2 * 7


def test_joint_rotations_are_rigid(rng):
    t = rng.uniform(-10, 10, 500)
    for f in (rot_x, rot_y, rot_z):
        R = f(t)[..., :3, :3]
        assert is_rotation(R, 1e-14).all()


def test_invert(rng):
    T = C.RIGHT_LEG.end(rand_q(rng, 6, (50,)))
    assert np.allclose(invert(T) @ T, np.eye(4), atol=1e-12)


def test_sincos_matches_numpy(rng):
    x = np.concatenate(
        [rng.uniform(-7, 7, 200_000), rng.uniform(-1e4, 1e4, 1000), [0.0, np.pi, -np.pi, np.pi / 2, 1e-300, 1e8]]
    )
    s, c = sincos(x)
    assert np.abs(s - np.sin(x)).max() < 1e-15
    assert np.abs(c - np.cos(x)).max() < 1e-15
    assert np.all(np.abs(s) <= 1) and np.all(np.abs(c) <= 1)


# --- closed forms --------------------------------------------------------------------------------


def test_eq9_right_hand(rng):
    q = rand_q(rng, 3)
    assert np.abs(C.RIGHT_ARM.end(q) - CF.eq9_right_hand(*q.T)).max() < TOL


def test_eq16_left_hand(rng):
    q = rand_q(rng, 3)
    assert np.abs(C.LEFT_ARM.end(q) - CF.eq16_left_hand(*q.T)).max() < TOL


def test_eq31_and_34_36_right_leg(rng):
    q = rand_q(rng, 6)
    f = C.RIGHT_LEG.frames(q)
    assert np.abs(f["PrDr12"][:, :3, :3] - CF.eq31_right_foot_rotation(*q.T)).max() < TOL
    assert np.abs(f["PrDr11"][:, :3, 3] - CF.eq34_36_right_ankle(*q.T[:4])).max() < TOL
    # the foot sole lies L9 below the ankle along −y12
    p12 = f["PrDr11"][:, :3, 3] - C.LENGTHS["L9"] * f["PrDr12"][:, :3, 1]
    assert np.abs(f["PrDr12"][:, :3, 3] - p12).max() < TOL


def test_eq48_and_50_52_left_leg(rng):
    q = rand_q(rng, 6)
    f = C.LEFT_LEG.frames(q)
    assert np.abs(f["PrIz12"][:, :3, :3] - CF.eq48_left_foot_rotation(*q.T)).max() < TOL
    assert np.abs(f["PrIz11"][:, :3, 3] - CF.eq50_52_left_ankle(*q.T[:4])).max() < TOL


def test_eqs_55_57_and_59_62_pelvis_in_foot(rng, robot):
    q = np.zeros((N, 18))
    ids = robot.motor_ids
    qr = rand_q(rng, 6)
    ql = rand_q(rng, 6)
    for j, mid in enumerate(LEG_IDS["r"]):
        q[:, ids.index(mid)] = qr[:, j]
    for j, mid in enumerate(LEG_IDS["l"]):
        q[:, ids.index(mid)] = ql[:, j]
    res = fk(robot, np.degrees(q), ["pelvis"], "r_foot")["pelvis"][1]
    assert np.abs(res[:, :3, :3] - np.swapaxes(CF.eq31_right_foot_rotation(*qr.T), -1, -2)).max() < TOL  # eq 54
    assert np.abs(res[:, :3, 3] - CF.eq55_57_pelvis_in_right_foot(*qr.T)).max() < TOL
    res = fk(robot, np.degrees(q), ["pelvis"], "l_foot")["pelvis"][1]
    assert np.abs(res[:, :3, :3] - CF.eq59_pelvis_rotation_in_left_foot(*ql.T)).max() < TOL
    assert np.abs(res[:, :3, 3] - CF.eq60_62_pelvis_in_left_foot(*ql.T)).max() < TOL


def test_printed_eq9_is_wrong(rng):
    """The erratum is real: the report's printed eq 9 x entry (+L4 c35) disagrees with the chain."""
    q = rand_q(rng, 3, (100,))
    x_printed = -47 - 25 - 67.5 * np.cos(q[:, 1]) + 74.5 * np.cos(q[:, 1] + q[:, 2])
    assert np.abs(C.RIGHT_ARM.end(q)[:, 0, 3] - x_printed).max() > 1.0


# --- mirror symmetry ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("right", "left"), [(C.RIGHT_ARM, C.LEFT_ARM), (C.RIGHT_LEG, C.LEFT_LEG)])
def test_mirror_symmetry_is_exact(rng, right, left):
    M = C.MIRROR
    q = rand_q(rng, len(right.motor_ids))
    assert np.abs(left.end(-q) - M @ right.end(q) @ M).max() < 1e-12


def test_ankle_frame_mirror(rng):
    q = rand_q(rng, 6)
    D = np.diag([1.0, -1.0, 1.0, 1.0])
    lhs = C.LEFT_LEG.frames(-q)["PrIz11"]
    rhs = C.MIRROR @ C.RIGHT_LEG.frames(q)["PrDr11"] @ D
    assert np.abs(lhs - rhs).max() < 1e-12


# --- test vectors of kinematics.md §5 -------------------------------------------------------------------


def P(T):
    return T[..., :3, 3]


def test_vectors_arms_zero():
    assert np.allclose(P(C.RIGHT_ARM.end(np.zeros(3))), [-214, 0, 14.5], atol=1e-12)
    assert np.allclose(P(C.LEFT_ARM.end(np.zeros(3))), [214, 0, 14.5], atol=1e-12)
    assert np.allclose(C.RIGHT_ARM.end(np.zeros(3))[:3, :3], np.eye(3), atol=1e-15)


def test_vectors_legs_zero_and_aligned():
    for q7 in (0.0, -45.0):
        f = C.RIGHT_LEG.frames(np.radians([q7, 0, 0, 0, 0, 0]))
        assert np.allclose(P(f["PrDr11"]), [-38.5, -181, 0], atol=1e-12)
        assert np.allclose(P(f["PrDr12"]), [-38.5, -210.5, 0], atol=1e-12)
        g = C.LEFT_LEG.frames(np.radians([-q7, 0, 0, 0, 0, 0]))
        assert np.allclose(P(g["PrIz11"]), [38.5, -181, 0], atol=1e-12)
        assert np.allclose(P(g["PrIz12"]), [38.5, -210.5, 0], atol=1e-12)
    k = np.sqrt(0.5)
    zero = C.RIGHT_LEG.frames(np.zeros(6))
    assert np.allclose(zero["PrDr12"][:3, :3], [[k, 0, -k], [0, 1, 0], [k, 0, k]], atol=1e-15)
    assert np.allclose(C.LEFT_LEG.end(np.zeros(6))[:3, :3], np.array([[k, 0, -k], [0, 1, 0], [k, 0, k]]).T, atol=1e-15)
    al = C.RIGHT_LEG.frames(np.radians([-45, 0, 0, 0, 0, 0]))
    assert np.allclose(al["PrDr12"][:3, :3], np.eye(3), atol=1e-15)
    assert np.allclose(al["PrDr11"][:3, :3], [[0, -1, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-15)
    assert np.allclose(C.LEFT_LEG.end(np.radians([45, 0, 0, 0, 0, 0]))[:3, :3], np.eye(3), atol=1e-15)


def test_vectors_init_pose(robot):
    q = init_pose(robot)
    assert np.allclose(q[:8], [-89.941406, 89.648438, -76.464844, 76.171875, 0, 0, -45.117188, 45.117188], atol=1e-6)
    res = fk(robot, q, ["r_hand", "l_hand", "r_ankle", "r_foot", "l_foot"])
    assert np.allclose(P(res["r_hand"][1]), [-105.233958, -152.556083, 0.156012], atol=1e-6)
    assert np.allclose(P(res["l_hand"][1]), [105.939439, -152.381556, 0.935013], atol=1e-6)
    assert np.allclose(P(res["r_ankle"][1]), [-38.500799, -183.777072, -0.390595], atol=1e-6)
    assert np.allclose(P(res["r_foot"][1]), [-38.501107, -213.276686, -0.541436], atol=1e-6)
    lf = P(res["l_foot"][1])
    assert np.allclose(lf, [38.501107, -213.276686, -0.541436], atol=1e-6)
    # the foot is flat to 0.3°
    tilt = np.degrees(np.arccos(res["r_foot"][1][1, 1]))
    assert tilt < 0.3


def test_vectors_random():
    d = np.radians
    T = C.RIGHT_ARM.end(d([52.75, -59.28, -38.11]))
    assert np.allclose(
        T,
        [
            [-0.128623, 0, 0.991694, -96.899527],
            [-0.789390, 0.605294, -0.102384, 116.541993],
            [-0.600266, -0.796002, -0.077854, 88.620591],
            [0, 0, 0, 1],
        ],
        atol=1e-6,
    )
    assert np.allclose(P(C.LEFT_ARM.end(d([-126.38, -55.64, -28.07]))), [118.258663, -92.806627, 68.372955], atol=1e-6)
    f = C.RIGHT_LEG.frames(d([-83.93, -3.42, -127.3, -75.95, 47.24, 48.33]))
    assert np.allclose(P(f["PrDr11"]), [46.932157, -32.600334, 105.916070], atol=1e-6)
    assert np.allclose(
        f["PrDr12"],
        [
            [0.985563, 0.162369, -0.047969, 42.142268],
            [0.071712, -0.143687, 0.987022, -28.361576],
            [0.153369, -0.976212, -0.153256, 134.714332],
            [0, 0, 0, 1],
        ],
        atol=1e-6,
    )
    f = C.RIGHT_LEG.frames(d([-32.33, -32.98, -96.84, -79.13, -2.98, 57.99]))
    assert np.allclose(P(f["PrDr11"]), [-101.749321, -91.816767, 101.417629], atol=1e-6)
    g = C.LEFT_LEG.frames(d([12.38, -16.27, 98.88, 38.11, -66.3, -64.93]))
    assert np.allclose(P(g["PrIz11"]), [112.445623, -56.648837, 129.423073], atol=1e-6)
    assert np.allclose(P(g["PrIz12"]), [141.204761, -56.901993, 122.858175], atol=1e-6)
    g = C.LEFT_LEG.frames(d([39.06, -17.5, 111.23, 40.66, -4.6, -11.63]))
    assert np.allclose(P(g["PrIz11"]), [54.804937, -28.741992, 149.829968], atol=1e-6)


def test_hand_pry_matches_the_corrected_e20(rng):
    from bioloidctl.kinematics.rpy import matrix_to_pry

    q = rng.uniform(-1.4, 1.4, (500, 3))
    pry = matrix_to_pry(C.RIGHT_ARM.end(q))
    want = np.stack([-q[:, 0], np.zeros(500), -(q[:, 1] + q[:, 2])], axis=-1)
    d = (pry - want + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-12


def test_unit_conversion():
    assert deg_from_position(512) == 0.0
    assert deg_from_position(358) == pytest.approx(-45.1171875)
    assert deg_from_position(1023) == pytest.approx(149.70703125)


# --- fast legs and the part tree ----------------------------------------------------------------


@pytest.mark.parametrize("side", ["r", "l"])
@pytest.mark.parametrize("frame", ["foot", "ankle"])
def test_fast_leg_fk_equals_chain(rng, side, frame):
    chain = C.RIGHT_LEG if side == "r" else C.LEFT_LEG
    name = ("PrDr" if side == "r" else "PrIz") + ("12" if frame == "foot" else "11")
    q = rand_q(rng, 6, (10_000,))  # crosses several chunks
    assert np.abs(leg_pose(q, side, frame) - chain.frames(q)[name]).max() < 1e-12
    one = leg_pose(q[3], side, frame)
    assert one.shape == (4, 4)
    assert np.abs(one - chain.frames(q[3])[name]).max() < 1e-12
    grid = leg_pose(q[:12].reshape(3, 4, 6), side, frame)  # the small-batch path
    assert grid.shape == (3, 4, 4, 4)
    assert np.abs(grid.reshape(12, 4, 4) - chain.frames(q[:12])[name]).max() < 1e-12


def test_fast_leg_fk_rejects_bad_shapes():
    with pytest.raises(ValueError, match="6 joints"):
        leg_pose(np.zeros(5))
    with pytest.raises(ValueError, match="side"):
        leg_pose(np.zeros(6), side="x")


def test_part_tree_fk_equals_chain_fk(rng, robot):
    q = rng.uniform(-150, 150, (N, 18))
    ids = robot.motor_ids
    res = fk(robot, q, ["r_hand", "l_hand", "r_ankle", "r_foot", "l_ankle", "l_foot", "j13", "j14"])

    def sub(chain):
        return np.radians(q[:, [ids.index(i) for i in chain.motor_ids]])

    pairs = [
        ("r_hand", C.RIGHT_ARM, "BrDr6"),
        ("l_hand", C.LEFT_ARM, "BrIz6"),
        ("r_ankle", C.RIGHT_LEG, "PrDr11"),
        ("r_foot", C.RIGHT_LEG, "PrDr12"),
        ("l_ankle", C.LEFT_LEG, "PrIz11"),
        ("l_foot", C.LEFT_LEG, "PrIz12"),
        ("j13", C.RIGHT_LEG, "PrDr7"),
        ("j14", C.LEFT_LEG, "PrIz7"),
    ]
    for name, chain, frame in pairs:
        ref, T = res[name]
        assert ref == ("torso" if chain.base == "To" else "pelvis")
        assert np.abs(T - chain.frames(sub(chain))[frame]).max() < 1e-9, name


def test_pelvis_below_torso(robot):
    ref, T = fk(robot, np.zeros(18), ["pelvis"])["pelvis"]
    assert ref == "torso"
    assert np.allclose(T, [[1, 0, 0, 0], [0, 1, 0, -89.5], [0, 0, 1, 0], [0, 0, 0, 1]])


def test_relative_frames_compose(rng, robot):
    q = rng.uniform(-100, 100, (50, 18))
    a = fk(robot, q, ["r_foot"], "pelvis")["r_foot"][1]
    b = fk(robot, q, ["pelvis"], "r_foot")["pelvis"][1]
    assert np.allclose(a @ b, np.eye(4), atol=1e-10)
    w = fk(robot, q, ["r_hand"], "world")["r_hand"][1]
    t = fk(robot, q, ["torso"], "world")["torso"][1]
    h = fk(robot, q, ["r_hand"], "torso")["r_hand"][1]
    assert np.allclose(w, t @ h, atol=1e-9)


def test_foot_corners(robot):
    q = np.zeros(18)
    q[robot.motor_ids.index(7)] = -45
    q[robot.motor_ids.index(8)] = 45
    res = fk(robot, q, [f"r_foot_p{i}" for i in range(1, 5)] + [f"l_foot_p{i}" for i in range(1, 5)])
    assert np.allclose(P(res["r_foot_p1"][1]), [-10.5, -210.5, 45])
    assert np.allclose(P(res["r_foot_p3"][1]), [-10.5, -210.5, -48])
    assert np.allclose(P(res["r_foot_p2"][1]), [-66.5, -210.5, 45])
    assert np.allclose(P(res["r_foot_p4"][1]), [-66.5, -210.5, -48])
    assert np.allclose(P(res["l_foot_p1"][1]), [10.5, -210.5, 45])
    assert np.allclose(P(res["l_foot_p4"][1]), [66.5, -210.5, -48])


def test_unknown_frame(robot):
    from bioloidctl.errors import FrameError

    with pytest.raises(FrameError, match="unknown frame 'r_knee'"):
        fk(robot, np.zeros(18), ["r_knee"])


def test_joint_axes_match_the_report(robot):
    """§6: at the aligned pose the right leg's axes are −y, +z, +x, −x, −x, −z (pelvis frame)."""
    q = np.zeros(18)
    q[robot.motor_ids.index(7)] = -45
    tree = tree_of(robot)
    want = {7: (0, -1, 0), 9: (0, 0, 1), 11: (1, 0, 0), 13: (-1, 0, 0), 15: (-1, 0, 0), 17: (0, 0, -1)}
    res = fk(robot, q, [f"j{i}" for i in want])
    for mid, axis in want.items():
        sign = -1.0 if robot.motor(mid).axis.startswith("-") else 1.0
        assert np.allclose(sign * res[f"j{mid}"][1][:3, 2], axis, atol=1e-12), mid
    assert tree.frames["j13"].default_ref == "pelvis"


def test_single_pose_leg_frames_take_the_closed_form_and_agree(robot, rng):
    """``fk`` of one pose of leg frames uses the closed-form leg FK (a 1 kHz loop's call); it
    equals the part-tree FK, and a batch or another frame takes the tree as before."""
    from bioloidctl import kinematics
    from bioloidctl.kinematics import tree_of

    lim = robot.limits_deg()
    names = ["r_foot", "l_foot", "r_ankle", "l_ankle"]
    for _ in range(50):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        a = kinematics.fk(robot, q, names)
        b = tree_of(robot).relative(names, np.radians(q), None)
        for n in names:
            assert a[n][0] == b[n][0] == "pelvis"
            assert a[n][1].shape == (4, 4) and np.abs(a[n][1] - b[n][1]).max() < 1e-9
    assert robot.__dict__["_leg_columns"] is not None
    batch = kinematics.fk(robot, q[None], ["r_foot"])
    assert batch["r_foot"][1].shape == (1, 4, 4)
    other = kinematics.fk(robot, q, ["r_foot", "r_hand"])  # a hand: the tree for all
    assert np.abs(other["r_foot"][1] - b["r_foot"][1]).max() < 1e-12
