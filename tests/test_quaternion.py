"""Quaternion conversions checked against an outside reference (scipy's Rotation)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gyrovert.estimator import quaternion as Q

N = 10_000


@pytest.fixture(scope="module")
def random_quats():
    rng = np.random.default_rng(7)
    q = rng.standard_normal((N, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)


def _scipy(q):  # scipy uses [x, y, z, w]
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def test_euler_matches_scipy_zyx(random_quats):
    yaw, pitch, roll = _scipy(random_quats).as_euler("ZYX").T
    r, p, y = Q.to_euler_array(random_quats)
    np.testing.assert_allclose(p, pitch, atol=1e-9)
    ok = np.abs(np.cos(pitch)) > 1e-3  # away from gimbal lock roll/yaw are defined
    np.testing.assert_allclose(np.sin(r[ok] - roll[ok]), 0, atol=1e-9)
    np.testing.assert_allclose(np.sin(y[ok] - yaw[ok]), 0, atol=1e-9)
    for i in range(0, N, 997):  # the scalar form agrees with the array form
        assert Q.to_euler(*random_quats[i]) == pytest.approx((r[i], p[i], y[i]), abs=1e-12)


def test_from_euler_round_trip(random_quats):
    r, p, y = Q.to_euler_array(random_quats)
    back = Q.from_euler_array(r, p, y)
    np.testing.assert_allclose(np.abs(np.sum(back * random_quats, axis=1)), 1.0, atol=1e-9)
    for i in range(0, N, 997):
        np.testing.assert_allclose(Q.from_euler(r[i], p[i], y[i]), back[i], atol=1e-12)


def test_rotation_and_product_match_scipy(random_quats):
    rng = np.random.default_rng(8)
    v = rng.standard_normal((N, 3))
    np.testing.assert_allclose(Q.rotate_array(random_quats, v), _scipy(random_quats).apply(v), atol=1e-12)
    for i in range(0, N, 997):
        np.testing.assert_allclose(Q.rotate_body_to_earth(*random_quats[i], *v[i]),
                                   _scipy(random_quats[i:i + 1]).apply(v[i])[0], atol=1e-12)
    a, b = random_quats[:-1], random_quats[1:]
    prod = Q.multiply_array(a, b)
    ref = (_scipy(a) * _scipy(b)).as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(np.abs(np.sum(prod * ref, axis=1)), 1.0, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-7, 1e-5, 0.3, 3.0])
def test_rotation_vector_matches_scipy(angle):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    rv = axis * angle
    ref = Rotation.from_rotvec(rv).as_quat()[[3, 0, 1, 2]]
    np.testing.assert_allclose(Q.rotation_vector_to_quat(*rv), ref, atol=1e-15)
    assert math.isclose(sum(c * c for c in Q.rotation_vector_to_quat(*rv)), 1.0, abs_tol=1e-15)
