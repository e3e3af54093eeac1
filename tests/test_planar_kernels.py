"""The compiled planar-grasp kernels (sdh_control.planar_kernels, the live implementation of
the grasp equations) against numpy, Pinocchio and the 3-D oracles of tests/oracles.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles import parent_frame_jacobian, parent_frame_motion, planar_grasp_matrix_3d, point_drift, point_jacobian

from sdh_control.control_kernels import solve_block_diagonal, wrap_angle
from sdh_control.model import HandModel, PadPoint
from sdh_control.planar_kernels import (
    contact_kinematics,
    grasp_pinv,
    hand_object_jacobian,
    planar_grasp_matrix,
    point_drifts,
    sphere_centre,
)


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def _block_diagonal(rng: np.random.Generator) -> np.ndarray:
    a = np.zeros((4, 4))
    a[:2, :2] = rng.normal(size=(2, 2))
    a[2:, 2:] = rng.normal(size=(2, 2))
    return a


@pytest.mark.parametrize("transpose", [False, True])
def test_block_solve_equals_numpy_solve(transpose) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        a, b = _block_diagonal(rng), rng.normal(size=4)
        ref = np.linalg.solve(a.T if transpose else a, b)
        np.testing.assert_allclose(solve_block_diagonal(a, b, transpose), ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("transpose", [False, True])
def test_singular_block_gets_numpy_lstsq_minimum_norm(transpose) -> None:
    """A contact on a proximal pad: the distal column is zero (rank one); and a zero block."""
    rng = np.random.default_rng(4)
    for _ in range(100):
        a, b = _block_diagonal(rng), rng.normal(size=4)
        a[:, 1] = 0.0  # finger 1: rank one
        if rng.random() < 0.3:
            a[2:, 2:] = 0.0  # finger 2: nothing
        m = a.T if transpose else a
        ref = np.linalg.lstsq(m, b, rcond=None)[0]
        np.testing.assert_allclose(solve_block_diagonal(a, b, transpose), ref, atol=1e-12)


def test_grasp_pinv_is_moore_penrose_and_rejects_rank_deficient_g() -> None:
    rng = np.random.default_rng(5)
    for _ in range(100):
        g = rng.normal(size=(3, 4))
        np.testing.assert_allclose(grasp_pinv(g), np.linalg.pinv(g), rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="singular"):
        grasp_pinv(np.array([[1.0, 0, 1, 0], [0, 1.0, 0, 1], [0, 0, 0, 0]]))


def _contacts() -> tuple[PadPoint, PadPoint]:
    return PadPoint("f1_distal_pad", 0.021, 0.0102), PadPoint("f2_proximal_pad", 0.030, 0.0102)


def test_contact_kinematics_equal_pinocchio_point_jacobians(hand) -> None:
    """Points, frames and the contact-row Jacobians (eq. 3-33) equal the 3-D point Jacobian
    of Pinocchio's frame Jacobians (oracle) per point; G about the contacts' midpoint equals
    the 3-D oracle's planar part."""
    rng = np.random.default_rng(6)
    contacts = _contacts()
    for _ in range(20):
        q = hand.configuration((rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.4)), rng.uniform(-0.6, 0.6, 4))
        hand.update(q)
        rot = np.array([hand.placement(c.pad).rotation for c in contacts])
        pos = np.array([hand.placement(c.pad).translation for c in contacts])
        local = np.array([c.local for c in contacts])
        jac, origin = zip(*(parent_frame_jacobian(hand, c.pad) for c in contacts))
        points, rotations, J, Jc = contact_kinematics(
            rot, pos, local, np.array(jac), np.array(origin), hand.finger_column_table, hand.carriage_idx
        )
        for i, c in enumerate(contacts):
            np.testing.assert_allclose(points[i], hand.pad_point_world(c), atol=1e-15)
            n = hand.pad_normal_world(c.pad)
            np.testing.assert_allclose(rotations[i][:, 0], n / np.linalg.norm(n), atol=1e-12)  # y dropped: planar
            np.testing.assert_allclose(np.cross(rotations[i][:, 0], rotations[i][:, 1]), rotations[i][:, 2], atol=1e-15)
            rows = rotations[i][:, :2].T @ point_jacobian(hand, c.pad, points[i])
            np.testing.assert_allclose(J[2 * i : 2 * i + 2, 2 * i : 2 * i + 2], rows[:, hand.finger_columns(c.finger)], atol=1e-14)
            np.testing.assert_allclose(Jc[2 * i : 2 * i + 2], rows[:, hand.carriage_idx], atol=1e-14)
        other = np.zeros((4, 4))
        other[:2, 2:], other[2:, :2] = 1.0, 1.0
        assert not np.any(J * other)  # block diagonal
        rel = points - points.mean(axis=0)
        np.testing.assert_allclose(planar_grasp_matrix(rel, rotations), planar_grasp_matrix_3d(rel, rotations), atol=1e-15)


def test_point_drifts_equal_the_3d_point_drift(hand) -> None:
    """The compiled drift equals the oracle's numpy form of the same Pinocchio motions
    (independent read of the frame motions) to 1e-13; both are checked against finite
    differences in test_model."""
    rng = np.random.default_rng(7)
    contacts = _contacts()
    for _ in range(20):
        q = hand.configuration((0.0, 0.3), rng.uniform(-0.6, 0.6, 4))
        v = rng.normal(size=hand.nv)
        hand.update(q, v)
        points = np.array([hand.pad_point_world(c) for c in contacts])
        motion = np.array([parent_frame_motion(hand, c.pad) for c in contacts])
        ref = np.array([point_drift(hand, c.pad, p) for c, p in zip(contacts, points)])
        np.testing.assert_allclose(point_drifts(motion, points), ref, atol=1e-13)


def test_sphere_centre_recovers_a_known_sphere_and_falls_back_to_the_midpoint() -> None:
    rng = np.random.default_rng(8)
    for _ in range(50):
        centre, radius = rng.normal(size=3) * 0.1, rng.uniform(0.01, 0.3)
        a1, a2 = rng.uniform(-0.5, 0.5), rng.uniform(np.pi - 0.5, np.pi + 0.5)  # roughly antipodal
        out1 = np.array([np.cos(a1), 0.0, np.sin(a1)])
        out2 = np.array([np.cos(a2), 0.0, np.sin(a2)])
        points = np.array([centre + radius * out1, centre + radius * out2])
        c, r = sphere_centre(points, -np.array([out1, out2]))  # inward normals
        np.testing.assert_allclose(c, centre, atol=1e-12)
        assert r == pytest.approx(radius, rel=1e-12)
    points = np.array([[0.0, 0, 0], [0.1, 0, 0.02]])
    c, r = sphere_centre(points, np.array([[1.0, 0, 0], [1.0, 0, 0]]))  # parallel normals
    np.testing.assert_allclose(c, [0.05, 0, 0.01])
    assert np.isnan(r)
    c, r = sphere_centre(points, np.array([[-1.0, 0, 0], [1.0, 0, 0]]))  # facing away: R < 0
    assert np.isnan(r)


def test_block_solve_edges_follow_numpy() -> None:
    """NaN propagates; nearly (not exactly) singular blocks are solved, as np.linalg.solve
    does; off-diagonal blocks are refused."""
    a = np.eye(4)
    a[0, 0] = np.nan
    x = solve_block_diagonal(a, np.ones(4), False)
    assert np.isnan(x[:2]).any() and np.all(x[2:] == 1.0)
    a = np.eye(4)
    a[:2, :2] = [[1.0, 1.0], [1.0, 1.0 + 1e-13]]
    b = np.array([1.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(solve_block_diagonal(a, b, False), np.linalg.solve(a, b), rtol=1e-3)
    a = np.eye(4)
    a[0, 3] = 0.1
    with pytest.raises(ValueError, match="block diagonal"):
        solve_block_diagonal(a, b, False)


def test_hand_object_jacobian_equals_the_svd_form() -> None:
    """H = (G^+)^T J (eq. 3-14) from the compiled G^+ equals numpy's pinv form to 1e-12."""
    rng = np.random.default_rng(9)
    for _ in range(100):
        g, j = rng.normal(size=(3, 4)), _block_diagonal(rng)
        np.testing.assert_allclose(hand_object_jacobian(grasp_pinv(g), j), np.linalg.pinv(g).T @ j, rtol=1e-9, atol=1e-12)


def test_wrap_angle() -> None:
    for a, want in ((0.0, 0.0), (math.pi, -math.pi), (3 * math.pi, -math.pi), (-math.pi, -math.pi), (2.5, 2.5), (4.0, 4.0 - 2 * math.pi)):
        assert wrap_angle(a) == pytest.approx(want, abs=1e-15)


def test_grasp_pinv_raises_linalg_error_for_coincident_contacts() -> None:
    g = np.array([[1.0, 0, 1, 0], [0, 1.0, 0, 1], [0, 0, 0, 0]])
    with pytest.raises(np.linalg.LinAlgError):
        grasp_pinv(g)


def test_max_grip_checks_lengths_and_matches_the_linear_bound() -> None:
    from sdh_control.control_kernels import max_grip

    tau_grip = np.array([0.1, -0.05, 0.2, 0.0])
    tau = tau_grip + np.array([0.3, 0.1, -0.2, 0.5])
    effort = np.array([2.1, 1.4, 2.1, 1.4])
    fn = 2.0
    # joint k allows f with |tau_grip_k / fn| f + sign-aligned rest <= effort
    expect = min((e - np.sign(u) * (t - g)) / abs(u / fn) for u, t, g, e in zip(tau_grip / fn * fn, tau, tau_grip, effort) if u != 0)
    assert max_grip(tau_grip, tau, fn, effort) == pytest.approx(expect, rel=1e-12)
    with pytest.raises(ValueError, match="same length"):
        max_grip(tau_grip, tau, fn, effort[:2])
