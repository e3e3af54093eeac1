"""HandModel: URDF loading; the live contact kinematics (HandModel's frame data through the
compiled contact_kinematics / point_drifts) against the thesis' closed forms, the SPEC
reference Jacobians, finite differences and Pinocchio's own frame Jacobians; dynamics
cross-checks."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import parent_frame_jacobian, parent_frame_motion

from sdh_control.grasp_kinematics import grasp_kinematics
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
    contacts = (PadPoint("f1_distal_pad", D - DIST_PAD_START), PadPoint("f2_distal_pad", D - DIST_PAD_START))
    points = grasp_kinematics(hand, contacts).points
    for finger in (1, 2):
        p = points[finger - 1]
        np.testing.assert_allclose(p[[0, 2]], thesis_contact(finger, t1, t2), atol=1e-9)
        assert abs(p[1]) < 1e-12
        np.testing.assert_allclose(hand.pad_point_world(contacts[finger - 1]), p, atol=1e-15)


def test_reference_pose_contact_points_and_jacobians(hand: HandModel) -> None:
    """SPEC 4 / thesis Appendix D, section 4-2-2 (proximal -45 deg, distal +45 deg): contact
    points (-+0.0769, -0.18544) m and J per finger in its contact frame (1e-4), from the live
    contact kinematics; the distal column is exactly (d, +-e)."""
    q = hand.configuration((0, 0), [-math.pi / 4, math.pi / 4, -math.pi / 4, math.pi / 4])
    hand.update(q)
    ref = {1: [[0.0874, 0.0263], [-0.0483, 0.0128]], 2: [[0.0874, 0.0263], [0.0483, -0.0128]]}
    kin = grasp_kinematics(hand, (PadPoint("f1_distal_pad", D - DIST_PAD_START), PadPoint("f2_distal_pad", D - DIST_PAD_START)))
    for finger, x_expected in ((1, -0.0769), (2, 0.0769)):
        p = kin.points[finger - 1]
        assert p[0] == pytest.approx(x_expected, abs=5e-5)
        assert p[2] == pytest.approx(-0.18544, abs=1e-5)
        block = kin.J[2 * finger - 2 : 2 * finger, 2 * finger - 2 : 2 * finger]
        np.testing.assert_allclose(block, ref[finger], atol=1e-4)
        np.testing.assert_allclose(block[:, 1], [D, E if finger == 1 else -E], atol=1e-12)
    np.testing.assert_array_equal(kin.J[:2, 2:], 0.0)
    np.testing.assert_array_equal(kin.J[2:, :2], 0.0)


@settings(max_examples=40, deadline=None)
@given(
    q=st.lists(st.floats(-1.4, 1.4), min_size=4, max_size=4),
    carriage=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    v=st.lists(st.floats(-2, 2), min_size=6, max_size=6),
    u=st.tuples(st.floats(0.0, 0.044), st.floats(0.0, 0.044)),
    pads=st.tuples(st.sampled_from(PAD_FRAMES[:2]), st.sampled_from(PAD_FRAMES[2:])),
)
def test_contact_jacobian_and_drift_match_finite_differences(hand, q, carriage, v, u, pads) -> None:
    """The live J_h (with J_carriage) gives the contact points' velocity (FD of the points,
    1e-7), and the live drifts their acceleration at zero joint acceleration (FD of that
    velocity along q + t v, 1e-6): eq. 3-33 and the Jdot v of eq. 3-60's derivative."""
    qv = hand.configuration(carriage, q)
    vv = np.array(v)
    contacts = (PadPoint(pads[0], u[0], 0.002), PadPoint(pads[1], u[1], 0.015))
    h = 1e-6

    def kin_at(qq: np.ndarray):
        hand.update(qq, vv)
        return grasp_kinematics(hand, contacts)

    def world_velocity(kin) -> np.ndarray:
        rows = kin.J @ vv[hand.finger_idx] + kin.J_carriage @ vv[hand.carriage_idx]
        return np.array([kin.rotations[i][:, :2] @ rows[2 * i : 2 * i + 2] for i in range(2)])

    k_plus, k_minus, k0 = kin_at(qv + h * vv), kin_at(qv - h * vv), kin_at(qv)
    np.testing.assert_allclose(world_velocity(k0), (k_plus.points - k_minus.points) / (2 * h), atol=1e-7)
    fd_drift = (world_velocity(k_plus) - world_velocity(k_minus)) / (2 * h)
    np.testing.assert_allclose(k0.drifts, fd_drift, atol=1e-6)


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
    """The live contact Jacobian rows (fingers and carriage) equal Pinocchio's own frame
    Jacobian of a frame placed at each contact point, in the contact frame (1e-12)."""
    q = hand.configuration((0.1, 0.3), [0.4, 0.7, -0.3, 0.2])
    hand.update(q)
    contacts = (PadPoint("f1_proximal_pad", 0.02), PadPoint("f2_distal_pad", 0.012))
    kin = grasp_kinematics(hand, contacts)
    for i, c in enumerate(contacts):
        link = c.pad.replace("_pad", "_link")
        model = hand.model.copy()
        parent = hand.model.frames[hand.frame_id(link)]
        local = hand.data.oMf[hand.frame_id(link)].actInv(kin.points[i])
        placement = parent.placement * pin.SE3(np.eye(3), local)
        fid = model.addFrame(pin.Frame("probe", parent.parentJoint, placement, pin.FrameType.OP_FRAME))
        jac = pin.computeFrameJacobian(model, model.createData(), q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        rows = kin.rotations[i][:, :2].T @ jac[:3]
        np.testing.assert_allclose(kin.J[2 * i : 2 * i + 2, 2 * i : 2 * i + 2], rows[:, hand.finger_columns(c.finger)], atol=1e-12)
        np.testing.assert_allclose(kin.J_carriage[2 * i : 2 * i + 2], rows[:, hand.carriage_idx], atol=1e-12)


def test_batched_frame_data_equals_the_per_pad_queries(hand: HandModel) -> None:
    """contact_frame_data and parent_frame_motions (the control loop's one-pass reads) give
    exactly what placement, PadPoint.local and Pinocchio's per-frame reads (oracle) give."""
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
            j, o = parent_frame_jacobian(hand, p.pad)
            np.testing.assert_array_equal(jac[i], j)
            np.testing.assert_array_equal(origin[i], o)
            for k, vec in enumerate(parent_frame_motion(hand, p.pad)):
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
