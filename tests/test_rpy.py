from __future__ import annotations

import numpy as np
import pytest

from bioloidctl.kinematics.rpy import matrix_to_pry, pry_to_matrix
from bioloidctl.kinematics.transforms import rot_x, rot_y, rot_z


def test_composition_is_rx_rz_ry(rng):
    a = rng.uniform(-np.pi, np.pi, (1000, 3))
    want = rot_x(a[:, 0]) @ rot_z(a[:, 1]) @ rot_y(a[:, 2])
    assert np.abs(pry_to_matrix(a) - want[:, :3, :3]).max() < 1e-15


def test_round_trip_in_range(rng):
    n = 10_000
    a = np.stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi / 2, np.pi / 2, n), rng.uniform(-np.pi, np.pi, n)], -1
    )
    b = matrix_to_pry(pry_to_matrix(a))
    assert np.abs(b - a).max() < 1e-12
    assert np.abs(pry_to_matrix(b) - pry_to_matrix(a)).max() < 1e-15


@pytest.mark.parametrize("phi", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock(rng, phi):
    n = 2000
    a = np.stack([rng.uniform(-np.pi, np.pi, n), np.full(n, phi), rng.uniform(-np.pi, np.pi, n)], -1)
    R = pry_to_matrix(a)
    b = matrix_to_pry(R)
    assert np.all(b[:, 2] == 0.0)  # convention: yaw = 0
    assert np.allclose(b[:, 1], phi)
    assert np.abs(pry_to_matrix(b) - R).max() < 1e-12
    # θ_out = θ − sgn(φ) ψ (mod 2π)
    d = (b[:, 0] - (a[:, 0] - np.sign(phi) * a[:, 2]) + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-12


def test_near_gimbal_lock(rng):
    for eps in (1e-8, 1e-6, 1e-3):
        a = np.array([[0.3, np.pi / 2 - eps, -0.7], [-2.0, -np.pi / 2 + eps, 1.1]])
        assert np.abs(matrix_to_pry(pry_to_matrix(a)) - a).max() < 1e-7
        assert np.abs(pry_to_matrix(matrix_to_pry(pry_to_matrix(a))) - pry_to_matrix(a)).max() < 1e-14


def test_ranges_and_identity():
    assert np.allclose(matrix_to_pry(np.eye(3)), 0)
    b = matrix_to_pry(pry_to_matrix([np.pi, 0, np.pi]))
    assert -np.pi < b[0] <= np.pi and -np.pi < b[2] <= np.pi
