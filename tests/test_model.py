"""HandModel: URDF loading, kinematics against the thesis' closed forms and reference
Jacobians, Jacobians against finite differences, dynamics cross-checks."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdh_control.model import FINGER_JOINTS, PAD_FRAMES, HandModel, PadPoint

A, B, C, L2, D, E = 0.02858, 0.098, 0.0865, 0.0685, 0.02628, 0.01283
DIST_PAD_START = 0.005  # distal pad frame origin along the phalanx (urdf/generate.py)


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def thesis_contact(finger: int, t1: float, t2: float) -> np.ndarray:
    """Closed form of eq. 3-28 / B-9 in our axes: the contact point at distance d along the
    distal phalanx, offset e towards the object (x, z) [m]."""
    s = -1.0 if finger == 1 else 1.0
    # finger 1 closes towards +x: distal joint at (-a + c sin t1, -b - c cos t1)
    dj = np.array([s * A - s * C * math.sin(t1), -B - C * math.cos(t1)])
    phi = t1 + t2
    along = np.array([-s * math.sin(phi), -math.cos(phi)])  # unit vector down the phalanx
    inward = np.array([-s * math.cos(phi), math.sin(phi)])  # towards the object
    return dj + D * along + E * inward


def test_urdf_loads_everywhere(hand: HandModel) -> None:
    import pybullet
    import yourdfpy

    robot = yourdfpy.URDF.load(str(hand.urdf_path), load_meshes=False)
    assert robot.validate()
    assert set(FINGER_JOINTS) <= set(robot.joint_names)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(hand.urdf_path), useFixedBase=True, physicsClientId=client)
        names = {
            pybullet.getJointInfo(body, j, physicsClientId=client)[1].decode()
            for j in range(pybullet.getNumJoints(body, physicsClientId=client))
        }
    finally:
        pybullet.disconnect(client)
    assert set(FINGER_JOINTS) <= names
    assert {p + "_joint" for p in PAD_FRAMES} <= names


def test_limits_from_sdh_facts(hand: HandModel) -> None:
    lim = hand.limits
    np.testing.assert_allclose(lim.lower_rad, -math.pi / 2)
    np.testing.assert_allclose(lim.upper_rad, math.pi / 2)
    np.testing.assert_allclose(lim.velocity_rad_s, math.radians(100))
    np.testing.assert_allclose(lim.effort_nm, [2.1, 1.4, 2.1, 1.4])
    # palm 1.0288 + 2 x (0.167 + 0.0929) kg (sdh-facts.md), tiny frame links aside
    assert hand.total_mass() == pytest.approx(1.0288 + 2 * (0.167 + 0.0929), abs=1e-3)


@pytest.mark.parametrize(
    "t1,t2",
    [(0.0, 0.0), (math.pi / 2, 0.0), (0.0, math.pi / 2), (math.pi / 4, math.pi / 4), (-math.pi / 4, math.pi / 4)],
)
def test_contact_point_matches_thesis_closed_form(hand: HandModel, t1: float, t2: float) -> None:
    # eq. 3-29 to 3-32 evaluate the same formula at these angles (with e = 0 there)
    hand.update(hand.configuration((0, 0), [t1, t2, t1, t2]))
    for finger in (1, 2):
        p = hand.pad_point_world(PadPoint(f"f{finger}_distal_pad", D - DIST_PAD_START))
        np.testing.assert_allclose(p[[0, 2]], thesis_contact(finger, t1, t2), atol=1e-9)
        assert abs(p[1]) < 1e-12


def test_reference_pose_contact_points_and_jacobians(hand: HandModel) -> None:
    """Thesis Appendix D / section 4-2-2: proximal -45 deg, distal +45 deg."""
    q = hand.configuration((0, 0), [-math.pi / 4, math.pi / 4, -math.pi / 4, math.pi / 4])
    hand.update(q)
    ref = {1: [[0.0874, 0.0263], [-0.0483, 0.0128]], 2: [[0.0874, 0.0263], [0.0483, -0.0128]]}
    for finger, x_expected in ((1, -0.0769), (2, 0.0769)):
        pad = f"f{finger}_distal_pad"
        p = hand.pad_point_world(PadPoint(pad, D - DIST_PAD_START))
        assert p[0] == pytest.approx(x_expected, abs=5e-5)
        assert p[2] == pytest.approx(-0.18544, abs=1e-5)
        n = hand.pad_normal_world(pad)
        t = np.cross((0.0, -1.0, 0.0), n)
        jac = hand.point_jacobian(pad, p)[:, hand.finger_columns(finger)]
        np.testing.assert_allclose(np.vstack([n @ jac, t @ jac]), ref[finger], atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(
    q=st.lists(st.floats(-1.4, 1.4), min_size=4, max_size=4),
    carriage=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    v=st.lists(st.floats(-2, 2), min_size=6, max_size=6),
    u=st.floats(0.0, 0.044),
    pad=st.sampled_from(PAD_FRAMES),
)
def test_point_jacobian_and_drift_match_finite_differences(hand, q, carriage, v, u, pad) -> None:
    qv = hand.configuration(carriage, q)
    vv = np.array(v)
    point = PadPoint(pad, u, 0.002)
    h = 1e-6

    def world(qq: np.ndarray) -> np.ndarray:
        hand.update(qq, vv)
        return hand.pad_point_world(point)

    def jac(qq: np.ndarray) -> np.ndarray:
        hand.update(qq, vv)
        return hand.point_jacobian(pad, hand.pad_point_world(point))

    fd_vel = (world(qv + h * vv) - world(qv - h * vv)) / (2 * h)
    fd_drift = (jac(qv + h * vv) - jac(qv - h * vv)) @ vv / (2 * h)
    hand.update(qv, vv)
    p = hand.pad_point_world(point)
    np.testing.assert_allclose(hand.point_velocity(pad, p), fd_vel, atol=1e-7)
    np.testing.assert_allclose(hand.point_drift(pad, p), fd_drift, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    q=st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4),
    v=st.lists(st.floats(-3, 3), min_size=6, max_size=6),
    a=st.lists(st.floats(-5, 5), min_size=6, max_size=6),
)
def test_dynamics_cross_checks(hand, q, v, a) -> None:
    qq = hand.configuration((0.2, -0.1), q)
    vv, aa = np.array(v), np.array(a)
    m = hand.mass_matrix(qq)
    h = hand.nonlinear_effects(qq, vv)
    g = hand.gravity(qq)
    c = hand.coriolis_matrix(qq, vv)
    # M a + h == rnea; C v + g == h; M symmetric positive definite
    np.testing.assert_allclose(m @ aa + h, hand.rnea(qq, vv, aa), atol=1e-10)
    np.testing.assert_allclose(c @ vv + g, h, atol=1e-10)
    np.testing.assert_allclose(m, m.T, atol=1e-14)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    # Mdot - 2C skew-symmetric (thesis eq. 3-70), Mdot by central differences
    dt = 1e-6
    mdot = (hand.mass_matrix(qq + dt * vv) - hand.mass_matrix(qq - dt * vv)) / (2 * dt)
    s = mdot - 2 * c
    np.testing.assert_allclose(s, -s.T, atol=1e-6)
    # gravity pulls the carriage with the whole moving mass (z up, g = -9.81)
    assert g[1] == pytest.approx(9.81 * hand.total_mass(), rel=1e-9)


def test_fingers_decoupled_with_palm_at_rest(hand: HandModel) -> None:
    """Thesis eq. 3-67: no inertial coupling between the two fingers."""
    m = hand.mass_matrix(hand.configuration((0, 0), [0.3, 0.4, -0.2, 0.5]))
    f1, f2 = hand.finger_columns(1), hand.finger_columns(2)
    np.testing.assert_allclose(m[np.ix_(f1, f2)], 0.0, atol=1e-14)


def test_rnea_feeds_forward_palm_acceleration(hand: HandModel) -> None:
    """Accelerating the palm upwards at a_z loads each finger like gravity g + a_z."""
    q = hand.configuration((0, 0), [0.3, 0.2, 0.3, 0.2])
    a = np.zeros(6)
    a[1] = 2.43
    tau = hand.rnea(q, np.zeros(6), a)[hand.finger_idx]
    tau_g = hand.gravity(q)[hand.finger_idx]
    np.testing.assert_allclose(tau, tau_g * (9.81 + 2.43) / 9.81, rtol=1e-9)


def test_bad_input(hand: HandModel, tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="URDF file not found"):
        HandModel(tmp_path / "missing.urdf")
    with pytest.raises(ValueError, match="pad must be one of"):
        PadPoint("f3_distal_pad", 0.0)
    with pytest.raises(ValueError, match="u_m must be finite"):
        PadPoint("f1_distal_pad", float("nan"))
    with pytest.raises(KeyError, match="unknown joint"):
        hand.v_index("knuckle")


def test_pin_spatial_algebra_agrees(hand: HandModel) -> None:
    """The point Jacobian equals Pinocchio's own frame Jacobian of a frame placed there."""
    q = hand.configuration((0.1, 0.3), [0.4, 0.7, -0.3, 0.2])
    hand.update(q)
    pad = "f2_distal_pad"
    p = hand.pad_point_world(PadPoint(pad, 0.012))
    model = hand.model.copy()
    parent = hand.model.frames[hand.frame_id("f2_distal_link")]
    local = hand.data.oMf[hand.frame_id("f2_distal_link")].actInv(p)
    placement = parent.placement * pin.SE3(np.eye(3), local)
    fid = model.addFrame(pin.Frame("probe", parent.parentJoint, placement, pin.FrameType.OP_FRAME))
    data = model.createData()
    jac = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(hand.point_jacobian(pad, p), jac[:3], atol=1e-12)


def test_batched_frame_data_equals_the_per_pad_queries(hand: HandModel) -> None:
    """contact_frame_data and parent_frame_motions (the control loop's one-pass reads) give
    exactly what placement, PadPoint.local, parent_frame_jacobian and parent_frame_motion give."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = hand.configuration((rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.4)), rng.uniform(-0.6, 0.6, 4))
        hand.update(q, rng.normal(size=hand.nv))
        points = (PadPoint("f1_proximal_pad", 0.01, 0.01), PadPoint("f2_distal_pad", 0.03, 0.004))
        rot, pos, local, jac, origin = hand.contact_frame_data(points)
        motion = hand.parent_frame_motions([p.pad for p in points])
        for i, p in enumerate(points):
            np.testing.assert_array_equal(rot[i], hand.placement(p.pad).rotation)
            np.testing.assert_array_equal(pos[i], hand.placement(p.pad).translation)
            np.testing.assert_array_equal(local[i], p.local)
            j, o = hand.parent_frame_jacobian(p.pad)
            np.testing.assert_array_equal(jac[i], j)
            np.testing.assert_array_equal(origin[i], o)
            for k, vec in enumerate(hand.parent_frame_motion(p.pad)):
                np.testing.assert_array_equal(motion[i, k], vec)


@pytest.mark.parametrize("duplicate", ["deepcopy", "pickle"])
def test_copied_model_reads_its_own_kinematics(duplicate: str) -> None:
    """The cached frame references follow a copied or unpickled model's own data: after an
    update of the copy only, its frame data equal a fresh model's at that configuration and
    the original's are unchanged (exact equality: the same Pinocchio calls)."""
    import copy
    import pickle

    original = HandModel()
    q0 = original.configuration((0.0, 0.1), np.array([0.3, -0.3, 0.3, -0.3]))
    original.update(q0, np.zeros(original.nv))
    points = (PadPoint("f1_distal_pad", 0.01), PadPoint("f2_proximal_pad", 0.02))
    before = original.contact_frame_data(points)
    twin = copy.deepcopy(original) if duplicate == "deepcopy" else pickle.loads(pickle.dumps(original))
    q1 = original.configuration((0.02, 0.15), np.array([0.4, -0.2, 0.5, -0.1]))
    v1 = np.linspace(-0.3, 0.3, original.nv)
    twin.update(q1, v1)
    fresh = HandModel()
    fresh.update(q1, v1)
    for got, want in zip(twin.contact_frame_data(points), fresh.contact_frame_data(points)):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(twin.parent_frame_motions(("f1_distal_pad",)), fresh.parent_frame_motions(("f1_distal_pad",)))
    for got, want in zip(original.contact_frame_data(points), before):
        np.testing.assert_array_equal(got, want)
