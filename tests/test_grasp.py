"""The grasp model's live functions (sdh_control.planar_kernels: G, G^+, H; sdh_control.control_kernels: f_int; and
sdh_control.grasp: quality, friction cone, force bounds) against thesis Appendix D / section
4-2-2, the SPEC reference values, the general 3-D forms of tests/oracles.py, and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from oracles import (
    PLANAR_ROWS,
    contact_rotation,
    grasp_matrix,
    internal_force,
    isotropy_svd,
    planar_contact_index,
    planar_grasp_matrix_3d,
)
from oracles import hand_object_jacobian as hand_object_jacobian_svd
from scipy.linalg import block_diag
from scipy.spatial.transform import Rotation

from sdh_control.control_kernels import grip_internal
from sdh_control.grasp import (
    ForceBounds,
    GraspQuality,
    force_bounds,
    gqm_percent,
    gqm_percent_comb,
    grasp_quality,
    in_friction_cone,
    internal_force_in_null_space,
    isotropy_3,
    time_above,
)
from sdh_control.planar_kernels import grasp_pinv, hand_object_jacobian, planar_grasp_matrix

# ----------------------------------------------------------------------------- reference setup

R_BLOCK = 0.0769  # [m] block half-width (thesis section 4-2-2)
T_THESIS = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # thesis (x, y, z) = our (x, z, -y)
G_D2 = np.array(
    [
        [1, 0, 0, -1, 0, 0],
        [0, 1, 0, 0, -1, 0],
        [0, 0, 1, 0, 0, 1],
        [0, 0, 0, 0, 0, 0],
        [0, 0, 0.0769, 0, 0, -0.0769],
        [0, -0.0769, 0, 0, -0.0769, 0],
    ]
)
J1_THESIS = np.array([[0.0874, 0.0263], [-0.0483, 0.0128]])
J2_THESIS = np.array([[0.0874, 0.0263], [0.0483, -0.0128]])
JH_D1 = np.array(  # eq. D-1 (thesis rows per contact: normal, tangent, out of plane)
    [
        [0.0874, 0.0263, 0, 0],
        [-0.0483, 0.0128, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0.0874, 0.0263],
        [0, 0, 0.0483, -0.0128],
        [0, 0, 0, 0],
    ]
)
# Gripper geometry (SPEC section 3) [m]
A, B, C, D, E = 0.02858, 0.098, 0.0865, 0.02628, 0.01283
THETA_PROX, THETA_DIST = math.radians(-45.0), math.radians(45.0)
M_BALL, G_ACC = 0.25, 9.81


def block_contacts() -> tuple[np.ndarray, np.ndarray]:
    """Contacts of the reference block in our object frame: finger 1 left, finger 2 right."""
    positions = np.array([[-R_BLOCK, 0.0, 0.0], [R_BLOCK, 0.0, 0.0]])
    rotations = np.stack(
        [contact_rotation([1.0, 0.0, 0.0]), contact_rotation([-1.0, 0.0, 0.0])]
    )
    return positions, rotations


def exact_finger_jacobian(finger: int) -> np.ndarray:
    """Planar finger Jacobian in its contact frame (rows normal, tangent) from the geometry.

    Finger 1 rotates about -y (omega x r = w * (-r_z, r_x) in (x, z)); finger 2 about +y.
    """
    s = -1.0 if finger == 1 else 1.0  # side: finger 1 at x = -a
    th1, th12 = THETA_PROX, THETA_PROX + THETA_DIST
    # finger 1 geometry, then mirrored in x for finger 2
    distal = np.array([-A + C * math.sin(th1), -B - C * math.cos(th1)])
    contact = distal + np.array([E * math.cos(th12) + D * math.sin(th12),
                                 E * math.sin(th12) - D * math.cos(th12)])
    prox = np.array([-A, -B])
    mirror = np.array([-s, 1.0])  # s=-1 -> identity, s=+1 -> x flipped
    prox, distal, contact = prox * mirror, distal * mirror, contact * mirror
    cols = []
    for joint in (prox, distal):
        r = contact - joint
        w = 1.0 if finger == 1 else -1.0  # rate about -y (CCW in x-z drawing)
        cols.append(w * np.array([-r[1], r[0]]))
    v = np.array(cols).T  # (2 [x, z], 2 joints)
    n = np.array([1.0, 0.0]) if finger == 1 else np.array([-1.0, 0.0])
    t = np.array([0.0, 1.0]) if finger == 1 else np.array([0.0, -1.0])
    return np.vstack([n @ v, t @ v])


def test_exact_geometry_matches_thesis_contact_and_jacobian():
    contact1 = np.array([-A + C * math.sin(THETA_PROX) + E, -B - C * math.cos(THETA_PROX) - D])
    np.testing.assert_allclose(contact1, [-0.0769, -0.18544], atol=1e-4)
    np.testing.assert_allclose(exact_finger_jacobian(1), J1_THESIS, atol=1e-4)
    np.testing.assert_allclose(exact_finger_jacobian(2), J2_THESIS, atol=1e-4)


# ----------------------------------------------------------------------------- contact frames


def test_contact_rotation_convention():
    """The oracle's contact frames follow docs/conventions.md (the live frames of
    contact_kinematics are checked against these in test_planar_kernels/test_computed_torque)."""
    R1 = contact_rotation([1.0, 0.0, 0.0])
    R2 = contact_rotation([-1.0, 0.0, 0.0])
    np.testing.assert_allclose(R1[:, 1], [0, 0, 1], atol=1e-15)  # t up for finger 1
    np.testing.assert_allclose(R2[:, 1], [0, 0, -1], atol=1e-15)  # t down for finger 2
    for R in (R1, R2):
        np.testing.assert_allclose(R[:, 2], [0, -1, 0], atol=1e-15)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
    # finger 2's frame is finger 1's turned 180 deg about the plane normal
    Rz180 = Rotation.from_rotvec(np.pi * np.array([0.0, -1.0, 0.0])).as_matrix()
    np.testing.assert_allclose(R2, Rz180 @ R1, atol=1e-12)


# ----------------------------------------------------------------------------- grasp matrix


def test_grasp_matrix_matches_thesis_D2():
    """Eq. D-2: the 3-D oracle in full (thesis axes), and the live planar G as its planar rows
    (1, 2, 6) and columns (1, 2, 4, 5): moment rows -+0.0769."""
    G = grasp_matrix(*block_contacts())
    G_thesis = block_diag(T_THESIS, T_THESIS) @ G
    np.testing.assert_allclose(G_thesis, G_D2, atol=1e-12)
    Gp = planar_grasp_matrix(*block_contacts())
    r = R_BLOCK
    np.testing.assert_allclose(Gp, [[1, 0, -1, 0], [0, 1, 0, -1], [0, -r, 0, -r]], atol=1e-15)
    np.testing.assert_allclose(Gp, G_D2[np.ix_([0, 1, 5], [0, 1, 3, 4])], atol=1e-12)
    np.testing.assert_allclose(PLANAR_ROWS @ np.arange(6.0), [0.0, 2.0, -4.0])


planar_angle = st.floats(0.0, 2 * np.pi)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), planar_angle),
                min_size=1, max_size=4))
def test_planar_grasp_matrix_is_the_planar_part_of_the_3d_form(contacts):
    """Live planar G (compiled) == planar rows and (normal, tangent) columns of the 3-D
    oracle (Pinocchio's dual action), for in-plane contact frames anywhere, to 1e-15."""
    p = np.array([c[:3] for c in contacts])
    R = np.array([contact_rotation([math.cos(c[3]), 0.0, math.sin(c[3])]) for c in contacts])
    np.testing.assert_allclose(planar_grasp_matrix(p, R), planar_grasp_matrix_3d(p, R), atol=1e-15)


def test_eq_3_53_wrench():
    """Eq. 3-53 (thesis axes). Finger 2's tangent points down, so a lifting friction force
    of finger 2 is -mu X2 in its frame; the thesis' eq. 3-51 writes +mu X2 (sign slip)."""
    X1, X2, mu, r = 1.3, 0.7, 0.6, R_BLOCK
    G = block_diag(T_THESIS, T_THESIS) @ grasp_matrix(*block_contacts())
    expected = [X1 - X2, mu * (X1 + X2), 0, 0, 0, -mu * r * X1 + mu * r * X2]
    f_lifting = np.array([X1, mu * X1, 0, X2, -mu * X2, 0])
    np.testing.assert_allclose(G @ f_lifting, expected, atol=1e-12)
    # the literal eq. 3-51 (+mu X2) gives mu (X1 - X2) lift instead
    f_literal = np.array([X1, mu * X1, 0, X2, mu * X2, 0])
    np.testing.assert_allclose(
        G @ f_literal, [X1 - X2, mu * (X1 - X2), 0, 0, 0, -mu * r * (X1 + X2)], atol=1e-12
    )
    # the live planar G gives the planar rows (x, z, rot) of 3-53: rows (x, y, -z) thesis
    lift = planar_grasp_matrix(*block_contacts()) @ f_lifting[[0, 1, 3, 4]]
    np.testing.assert_allclose(lift, [X1 - X2, mu * (X1 + X2), -mu * r * X1 + mu * r * X2], atol=1e-15)


unit = st.floats(-1.0, 1.0, allow_nan=False)
coord = st.floats(-0.5, 0.5, allow_nan=False)


@st.composite
def rotations(draw):
    q = np.array([draw(unit) for _ in range(4)])
    assume(np.linalg.norm(q) > 0.1)
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4).flatmap(lambda k: st.tuples(
    st.lists(st.tuples(coord, coord, coord), min_size=k, max_size=k),
    st.lists(rotations(), min_size=k, max_size=k),
    st.lists(st.tuples(coord, coord, coord), min_size=k, max_size=k))))
def test_grasp_map_equals_direct_sum(data):
    """The 3-D oracle itself: G f = (sum R_i f_i, sum p_i x R_i f_i) for any frames."""
    p, R, f = (np.array(x) for x in data)
    G = grasp_matrix(p, R)
    forces = np.einsum("kij,kj->ki", R, f)
    expected = np.concatenate([forces.sum(0), np.cross(p, forces).sum(0)])
    np.testing.assert_allclose(G @ f.reshape(-1), expected, atol=1e-12)


# ----------------------------------------------------------------------------- internal force


def _planar_pair(c, phi, r, tilt1=0.0, tilt2=0.0):
    """Two contacts at c -+ r u (u at angle phi in the x-z plane), inward normals +-u turned
    by tilt1, tilt2 about -y: points (2, 3), frames (2, 3, 3)."""
    def direction(a):
        return np.array([math.cos(a), 0.0, math.sin(a)])
    u = direction(phi)
    p = np.array([c - r * u, c + r * u])
    R = np.stack([contact_rotation(direction(phi + tilt1)), contact_rotation(direction(phi + math.pi + tilt2))])
    return p, R


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(coord, coord, coord),
    st.floats(0.0, 2 * np.pi),
    st.floats(0.005, 0.2),
    st.floats(0.0, 50.0),
)
def test_internal_force_antipodal_is_the_thesis_form(centre, phi, r, fn):
    """Antipodal contacts: the live f_int (along the contact line) equals the thesis' literal
    fn/2 along each inward normal (oracle) to 1e-12 relative, and adds no wrench through the
    live planar G or the 3-D oracle G."""
    p, R = _planar_pair(np.array(centre), phi, r)
    f = grip_internal(p, R, fn)
    np.testing.assert_allclose(f, internal_force(R[:, [0, 2], 0], fn), rtol=1e-12, atol=1e-12 * (1 + fn))
    np.testing.assert_allclose(planar_grasp_matrix(p, R) @ f, 0.0, atol=1e-12 * (1 + fn))
    f3 = np.zeros(6)
    f3[planar_contact_index(2)] = f
    assert internal_force_in_null_space(grasp_matrix(p, R), f3)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 2 * np.pi), st.floats(0.01, 0.2), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(0.1, 50.0))
def test_internal_force_tilted_pads_stays_in_the_null_space(phi, r, tilt1, tilt2, fn):
    """Pads that are not parallel: the live f_int still adds no object wrench and its normal
    components sum to fn, where the literal fn/2 per normal pushes the item (net force)."""
    p, R = _planar_pair(np.zeros(3), phi, r, tilt1, tilt2)
    G = planar_grasp_matrix(p, R)
    f = grip_internal(p, R, fn)
    np.testing.assert_allclose(G @ f, 0.0, atol=1e-12 * fn)
    assert f[0] + f[2] == pytest.approx(fn, rel=1e-12)
    literal = G @ internal_force(R[:, [0, 2], 0], fn)
    # net force of the literal form: fn/2 |n1 + n2| = fn |sin((tilt1 - tilt2) / 2)|
    assert np.linalg.norm(literal[:2]) == pytest.approx(fn * abs(math.sin(0.5 * (tilt1 - tilt2))), rel=1e-9, abs=1e-12)


def test_internal_force_refuses_coincident_and_facing_away_contacts():
    p, R = _planar_pair(np.zeros(3), 0.0, R_BLOCK)
    with pytest.raises(ValueError, match="coincide"):
        grip_internal(np.array([p[0], p[0]]), R, 1.0)
    with pytest.raises(ValueError, match="face away"):
        grip_internal(p[::-1].copy(), R, 1.0)
    # the null-space check itself: a net moment is caught
    assert not internal_force_in_null_space(planar_grasp_matrix(p + [[0, 0, 0.01], [0, 0, -0.01]], R), [1.0, 0, 1.0, 0])


# ----------------------------------------------------------------------------- torques, section 4-2-2


@pytest.fixture(params=["thesis", "exact"])
def planar_jh(request):
    if request.param == "thesis":
        return block_diag(J1_THESIS, J2_THESIS)
    return block_diag(exact_finger_jacobian(1), exact_finger_jacobian(2))


@pytest.mark.parametrize(
    "fn, expected", [(M_BALL * G_ACC / 1.0, [0.1072, 0.0322]), (M_BALL * G_ACC / 0.5, [0.2145, 0.0645])]
)
def test_gripping_force_torques(planar_jh, fn, expected):
    """SPEC 4 / thesis 4-25, 4-27: J_h^T f_int per finger, f_int from the live kernel."""
    p, R = block_contacts()
    f_int = grip_internal(p, R, fn)
    np.testing.assert_allclose(f_int, [fn / 2, 0, fn / 2, 0], atol=1e-15)
    tau = planar_jh.T @ f_int
    np.testing.assert_allclose(tau, expected * 2, atol=5e-4)
    assert internal_force_in_null_space(planar_grasp_matrix(p, R), f_int)


def test_object_load_torques(planar_jh):
    """SPEC 4: J_h^T G^+ (0, m g, 0) = (-0.0593, 0.0157) per finger, G and G^+ live."""
    Gp = planar_grasp_matrix(*block_contacts())
    f = grasp_pinv(Gp) @ np.array([0.0, M_BALL * G_ACC, 0.0])
    np.testing.assert_allclose(f, [0, M_BALL * G_ACC / 2, 0, -M_BALL * G_ACC / 2], atol=1e-12)
    assert np.all(in_friction_cone(f.reshape(2, 2) + [[1.3, 0], [1.3, 0]], 1.0))
    np.testing.assert_allclose(planar_jh.T @ f, [-0.0593, 0.0157] * 2, atol=5e-4)


# ----------------------------------------------------------------------------- grasp quality


def _live_h(J_h: np.ndarray) -> np.ndarray:
    return hand_object_jacobian(grasp_pinv(planar_grasp_matrix(*block_contacts())), J_h)


def test_grasp_quality_reference_planar():
    """SPEC 4: singular values 0.4631, 0.0354, 0.0336; Q1 0.0336, Q2 0.0725, Q3 5.50e-4 (1 %),
    H from the live kernels, equal to the SVD-pseudo-inverse oracle to 1e-15."""
    Jh = block_diag(exact_finger_jacobian(1), exact_finger_jacobian(2))
    H = _live_h(Jh)
    assert H.shape == (3, 4)
    np.testing.assert_allclose(H, hand_object_jacobian_svd(planar_grasp_matrix(*block_contacts()), Jh), atol=1e-15)
    q = grasp_quality(H)
    np.testing.assert_allclose(q.singular_values, [0.4631, 0.0354, 0.0336], rtol=1e-2)
    assert q.q2 == pytest.approx(0.0725, rel=1e-2)
    assert q.q1 == pytest.approx(0.0336, rel=1e-2)
    assert q.q3 == pytest.approx(5.50e-4, rel=1e-2)
    assert q.q3 == pytest.approx(math.sqrt(np.linalg.det(H @ H.T)), rel=1e-9)
    assert q.q2 == isotropy_3(H)  # the one Q2
    assert q.q2 == pytest.approx(q.q1 / q.singular_values[0], rel=1e-9)
    # rounded thesis Jacobians give the same within 1 %
    assert grasp_quality(_live_h(block_diag(J1_THESIS, J2_THESIS))).q2 == pytest.approx(0.0725, rel=1e-2)


def test_grasp_quality_3d_form_equals_planar():
    """Eq. D-1 / D-2 in thesis axes, H([1:2,6],:), and the 3-D oracle G in our axes
    (PLANAR_ROWS): the same singular values as the live planar H (1e-10 relative)."""
    H_th = hand_object_jacobian_svd(G_D2, JH_D1)
    s_th = np.linalg.svd(H_th[[0, 1, 5], :], compute_uv=False)
    G_ours = grasp_matrix(*block_contacts())
    s_ours = np.linalg.svd(PLANAR_ROWS @ hand_object_jacobian_svd(G_ours, JH_D1), compute_uv=False)
    Jh = JH_D1[planar_contact_index(2)]
    np.testing.assert_allclose(Jh, block_diag(J1_THESIS, J2_THESIS), atol=0)
    s_planar = np.array(grasp_quality(_live_h(Jh)).singular_values)
    np.testing.assert_allclose(s_th, s_planar, rtol=1e-10)
    np.testing.assert_allclose(s_ours, s_planar, rtol=1e-10)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12),
    st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3),
    st.floats(0.1, 10.0),
)
def test_quality_bounds_and_invariances(entries, signs, scale):
    H = np.array(entries).reshape(3, 4)
    assume(np.linalg.norm(H) > 1e-3)
    q = grasp_quality(H)
    assert 0.0 <= q.q2 <= 1.0
    s = np.linalg.svd(H, compute_uv=False)
    assert q.q1 == pytest.approx(s[-1], abs=1e-12)
    assert q.q3 == pytest.approx(math.sqrt(max(np.linalg.det(H @ H.T), 0.0)), abs=1e-9)
    # Q2 is the closed form: invariant within its error bound (1e-6, see the isotropy tests)
    assert q.q2 == pytest.approx(isotropy_svd(H), abs=1e-6)
    qf = grasp_quality(np.diag(signs) @ H)
    assert qf.q2 == pytest.approx(q.q2, abs=2e-6)
    assert qf.q3 == pytest.approx(q.q3, abs=1e-9)
    qs = grasp_quality(scale * H)
    assert qs.q2 == pytest.approx(q.q2, abs=2e-6)
    assert qs.q1 == pytest.approx(scale * q.q1, rel=1e-9, abs=1e-12)


def test_grasp_quality_edge_cases():
    assert grasp_quality(np.zeros((3, 4))).q2 == 0.0
    assert grasp_quality(np.eye(3)).q2 == pytest.approx(1.0)
    assert grasp_quality(np.ones((3, 2))).q1 == 0.0  # more rows than columns: rank deficient
    with pytest.raises(ValueError, match="finite"):
        grasp_quality([[np.nan, 1.0]])
    with pytest.raises(ValueError, match="empty"):
        grasp_quality(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="planar rows"):
        grasp_quality(np.zeros((6, 4)))
    with pytest.raises(ValueError, match="q2"):
        GraspQuality(q1=0.1, q2=1.5, q3=0.1)


def test_gqm_percent_and_combined():
    # thesis E1: first-run mean 0.0373 with max 0.0512 -> 72.9 %
    assert gqm_percent(0.0373, 0.0512) == pytest.approx(72.85, abs=0.01)
    np.testing.assert_allclose(gqm_percent([0.0512, 0.0256], 0.0512), [100.0, 50.0])
    assert gqm_percent_comb(80.0, 40.0) == pytest.approx(60.0)
    np.testing.assert_allclose(gqm_percent_comb([80.0, 10.0], [40.0, 0.0]), [60.0, 5.0])
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="gqm_max"):
            gqm_percent([0.03], bad)
    with pytest.raises(ValueError, match="finite"):
        gqm_percent([0.03, np.nan], 0.05)
    with pytest.raises(ValueError, match="empty"):
        gqm_percent([], 0.05)
    with pytest.raises(ValueError, match="t_percent"):
        gqm_percent_comb(50.0, 120.0)


def test_time_above():
    x = np.array([90.0, 96.0, 95.0, 99.0])  # strictly above 95: two of four
    assert time_above(x) == pytest.approx(50.0)
    assert time_above(x, dt_s=0.0005) == pytest.approx(50.0)
    assert time_above(x, times_s=[0.0, 0.1, 0.2, 0.3]) == pytest.approx(50.0)
    # non-uniform: sample 1 holds 0.1 -> 0.5 s, sample 3 lasts as long as the one before (0.1)
    assert time_above(x, times_s=[0.0, 0.1, 0.5, 0.6]) == pytest.approx(100 * 0.5 / 0.7)
    assert time_above(x, threshold=80.0) == 100.0
    with pytest.raises(ValueError, match="increasing"):
        time_above(x, times_s=[0.0, 0.2, 0.1, 0.3])
    with pytest.raises(ValueError, match="at most one"):
        time_above(x, dt_s=0.1, times_s=[0, 1, 2, 3])
    with pytest.raises(ValueError, match="dt_s"):
        time_above(x, dt_s=-0.1)
    with pytest.raises(ValueError, match="empty"):
        time_above([])
    with pytest.raises(ValueError, match="finite"):
        time_above([np.nan, 96.0])


# ----------------------------------------------------------------------------- friction cone


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-10.0, 10.0),
    st.floats(0.0, 2 * np.pi),
    st.floats(0.0, 2.0),
    st.floats(0.05, 3.0),
)
def test_friction_cone_agrees_with_polar_construction(f1, phi, s, mu):
    assume(abs(s - 1.0) > 1e-6 and abs(f1) > 1e-6)
    ft = s * mu * abs(f1)
    f = np.array([f1, ft * math.cos(phi), ft * math.sin(phi)])
    expected = f1 > 0 and s <= 1.0
    assert in_friction_cone(f, mu, tol=0.0) is expected
    sign = 1.0 if math.cos(phi) >= 0.0 else -1.0
    assert in_friction_cone(np.array([f1, sign * ft]), mu, tol=0.0) is expected  # planar
    many = in_friction_cone(np.stack([f, [1.0, 0.0, 0.0]]), mu, tol=0.0)
    assert many.shape == (2,) and bool(many[0]) is expected and bool(many[1])


def test_friction_cone_tolerance_and_validation():
    assert in_friction_cone([1.0, 1.0 + 1e-12, 0.0], 1.0)
    assert not in_friction_cone([1.0, 1.0 + 1e-12, 0.0], 1.0, tol=0.0)
    assert in_friction_cone([0.0, 0.0, 0.0], 0.5)
    with pytest.raises(ValueError, match="mu"):
        in_friction_cone([1.0, 0, 0], -0.1)
    with pytest.raises(ValueError, match="shape"):
        in_friction_cone([1.0, 0, 0, 0], 0.5)


# ----------------------------------------------------------------------------- force bounds


def test_force_bounds_nominal_ball():
    fb = force_bounds(0.25, 1.0, 0.8)
    assert fb.fn_min_static_n == pytest.approx(0.25 * 9.81, rel=1e-12)
    assert fb.fn_min_kinetic_n == pytest.approx(0.25 * (9.81 + 2.43) / 0.8, rel=1e-12)
    assert fb.fn_max_n == pytest.approx(1.5 * fb.fn_min_kinetic_n, rel=1e-12)
    # thesis rounded values 2.45, 3.82, 5.74 N
    np.testing.assert_allclose(
        [fb.fn_min_static_n, fb.fn_min_kinetic_n, fb.fn_max_n], [2.45, 3.82, 5.74], atol=6e-3
    )


@settings(max_examples=50, deadline=None)
@given(st.floats(0.01, 5.0), st.floats(0.1, 20.0), st.floats(0.1, 2.0), st.floats(0.1, 2.0))
def test_force_bounds_linear_in_mass(m, k, mu_s, mu_k):
    a, b = force_bounds(m, mu_s, mu_k), force_bounds(k * m, mu_s, mu_k)
    for name in ("fn_min_static_n", "fn_min_kinetic_n", "fn_max_n"):
        assert getattr(b, name) == pytest.approx(k * getattr(a, name), rel=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mass_kg=-1.0), "mass_kg"),
        (dict(mass_kg=np.nan), "mass_kg"),
        (dict(mu_static=0.0), "mu_static"),
        (dict(mu_kinetic=-0.5), "mu_kinetic"),
        (dict(a_z_max=-1.0), "a_z_max"),
        (dict(margin=0.9), "margin"),
    ],
)
def test_force_bounds_validation(kwargs, field):
    args = dict(mass_kg=0.25, mu_static=1.0, mu_kinetic=0.8) | kwargs
    with pytest.raises(ValueError, match=field):
        force_bounds(**args)


def test_force_bounds_dataclass_validation():
    with pytest.raises(ValueError, match="fn_max_n"):
        ForceBounds(fn_min_static_n=1.0, fn_min_kinetic_n=2.0, fn_max_n=1.0)
    with pytest.raises(ValueError, match="fn_min_static_n"):
        ForceBounds(fn_min_static_n=float("nan"), fn_min_kinetic_n=2.0, fn_max_n=3.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12), st.floats(1e-3, 1e3))
def test_isotropy_fast_path_equals_svd(values, scale) -> None:
    """The closed-form Q2 (the one implementation) equals the SVD oracle within the closed
    form's error (see the structured test below): 1e-7 on Q2^2, and so 1e-6 on Q2 where Q2 is
    not tiny. Near rank deficiency the square root magnifies the error of Q2^2: hypothesis found
    Q2 = 1.57e-6 against an exact 0 (Q2^2 = 2.5e-12, within its bound) for H with a zero row and
    two small eigenvalues of H H^T (0 and 1.2e-5 against 1.25)."""
    H = np.array(values).reshape(3, 4) * scale
    assume(np.linalg.norm(H) >= 1e-9)
    fast, svd = isotropy_3(H), isotropy_svd(H)
    assert abs(fast * fast - svd * svd) <= 1e-7
    if svd >= 1e-3:
        assert fast == pytest.approx(svd, abs=1e-6)


def test_isotropy_fast_path_error_at_rank_deficiency_and_repeated_values() -> None:
    """The closed form's error bound, on the matrices where it is largest. Q2^2 is the
    eigenvalue ratio of H H^T: an absolute eigenvalue error d gives Q2 = sqrt(d / lambda_max)
    where the true Q2 is 0 (measured up to 6e-8, d of order 20 eps lambda_max), and Smith's
    acos step loses half the digits where two eigenvalues coincide (d of order sqrt(eps)
    lambda_max: up to 2.6e-7 on Q2 and 7.5e-9 on Q2^2 with the two smallest equal). Both
    bounds hold with a margin of 3.8 or more over 2000 seeded matrices of each kind, at
    scales 1e-3 to 1e3."""
    rng = np.random.default_rng(7)
    worst_q, worst_q2 = 0.0, 0.0
    for trial in range(8000):
        u, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        w, _ = np.linalg.qr(rng.normal(size=(4, 4)))
        s = np.sort(rng.uniform(0.0, 1.0, 3))[::-1]
        kind = trial % 4
        if kind in (1, 2):
            s[2] = 0.0  # rank 2 (e.g. both contacts on proximal pads)
        if kind == 2:
            s[1] = s[0]  # and the two others equal
        if kind == 3:
            s[2] = s[1]  # two equal smallest
        sig = np.zeros((3, 4))
        sig[0, 0], sig[1, 1], sig[2, 2] = s
        H = u @ sig @ w.T * 10.0 ** rng.uniform(-3.0, 3.0)
        fast, svd = isotropy_3(H), isotropy_svd(H)
        worst_q = max(worst_q, abs(fast - svd))
        worst_q2 = max(worst_q2, abs(fast * fast - svd * svd))
    assert worst_q <= 1e-6
    assert worst_q2 <= 1e-7


def test_isotropy_fast_path_reference_pose() -> None:
    H = np.diag([0.4631, 0.0354, 0.0336]) @ np.eye(3, 4)
    assert isotropy_3(H) == pytest.approx(0.0336 / 0.4631, rel=1e-12)
    assert isotropy_3(np.zeros((3, 4))) == 0.0
