"""Computed-torque law: thesis reference torques (section 4-2-2), RNEA form == combined
dynamics form (eq. 3-74 to 3-79), null-space gripping force, saturation, feed-forward."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles import combined_dynamics, object_mass_matrix

from sdh_control.computed_torque import (
    ComputedTorque,
    CTGains,
    ObjectModel,
    grip_internal_force,
)
from sdh_control.grasp_kinematics import grasp_kinematics
from sdh_control.model import HandModel, PadPoint

U_REF = 0.02628 - 0.005  # thesis contact point d on the distal pad
Z_REF = -0.18544


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


@pytest.fixture(scope="module")
def ref_q(hand: HandModel) -> np.ndarray:
    return hand.configuration((0, 0), [-math.pi / 4, math.pi / 4, -math.pi / 4, math.pi / 4])


REF_CONTACTS = (PadPoint("f1_distal_pad", U_REF), PadPoint("f2_distal_pad", U_REF))


def hold(ct: ComputedTorque, q, v, contacts, x, fn, acc=np.zeros(2)):
    z3 = np.zeros(3)
    return ct.compute(q, v, contacts, x, z3, x, z3, z3, fn, carriage_acc=acc)


@pytest.mark.parametrize("fn,expected", [(0.25 * 9.81 / 1.0, [0.1072, 0.0322]), (0.25 * 9.81 / 0.5, [0.2145, 0.0645])])
def test_gripping_torques_match_thesis(hand, ref_q, fn, expected) -> None:
    """Thesis eq. 4-25 / 4-27: J_h^T f_n per finger for 2.45 N and 4.91 N."""
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769))
    res = hold(ct, ref_q, np.zeros(6), REF_CONTACTS, np.array([0, Z_REF, 0]), fn)
    np.testing.assert_allclose(res.tau_grip_nm, expected * 2, atol=5e-4)
    # the squeeze lies in the null space of G: no object wrench from it
    f_int = grip_internal_force(res.kinematics, fn)
    np.testing.assert_allclose(res.kinematics.G @ f_int, 0.0, atol=1e-12)


def test_object_load_torques_match_thesis(hand, ref_q) -> None:
    """J_h^T G^+ [0, m g, 0] = [-0.0593, 0.0157] per finger (m = 0.25 kg); the thesis'
    eq. 4-23 (-0.1727, 0.0458) adds finger weights with masses it never gives: ours (SDH
    masses, sdh-facts.md) give the value asserted below, computed independently here."""
    hand.update(ref_q)
    kin = grasp_kinematics(hand, REF_CONTACTS)
    load = kin.J.T @ kin.G_pinv @ np.array([0.0, 0.25 * 9.81, 0.0])
    np.testing.assert_allclose(load, [-0.0593, 0.0157] * 2, atol=5e-4)
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769), compensate_finger_squeeze=False)
    res = hold(ct, ref_q, np.zeros(6), REF_CONTACTS, np.array([0, Z_REF, 0]), 0.0)
    fingers = hand.gravity(ref_q)[hand.finger_idx]
    expected = kin.J.T @ np.linalg.pinv(kin.G) @ (kin.G @ np.linalg.solve(kin.J.T, fingers)) + load
    np.testing.assert_allclose(res.tau_nm, expected, atol=1e-12)
    # symmetric grasp: both fingers get the same torques; proximal lifts (negative), distal closes
    np.testing.assert_allclose(res.tau_nm[:2], res.tau_nm[2:], atol=1e-12)
    assert res.tau_nm[0] < 0 < res.tau_nm[1]


@pytest.mark.parametrize("fn", [0.0, 2.45, 4.91])
def test_squeeze_equals_reference_when_finger_weight_compensated(hand, ref_q, fn) -> None:
    """Static balance: the torques minus the fingers' own gravity torques are J^T f with f
    the force on the object; its normal components sum to f_n,ref (compensated), or to
    f_n,ref plus the finger-weight squeeze (thesis form, 1.13 N at the reference pose)."""
    x = np.array([0, Z_REF, 0])
    tau_fingers = hand.gravity(ref_q)[hand.finger_idx]
    for compensate, extra in ((True, 0.0), (False, 1.13)):
        ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769), compensate_finger_squeeze=compensate)
        res = hold(ct, ref_q, np.zeros(6), REF_CONTACTS, x, fn)
        kin = res.kinematics
        f = np.linalg.solve(kin.J.T, res.tau_nm - tau_fingers)
        assert f[0] + f[2] == pytest.approx(fn + extra, abs=0.01)
        np.testing.assert_allclose(f, res.contact_forces, atol=1e-9)
        # the object sees its weight carried, nothing else: G f = (0, m g, 0)
        np.testing.assert_allclose(kin.G @ f, [0, 0.25 * 9.81, 0], atol=1e-9)


def random_grasp(hand, seed: int):
    rng = np.random.default_rng(seed)
    q = hand.configuration((0.0, 0.0), [-0.7 + 0.3 * rng.random(), 0.5 + 0.4 * rng.random(), -0.7 + 0.3 * rng.random(), 0.5 + 0.4 * rng.random()])
    contacts = (PadPoint("f1_distal_pad", 0.01 + 0.03 * rng.random()), PadPoint("f2_distal_pad", 0.01 + 0.03 * rng.random()))
    hand.update(q)
    kin = grasp_kinematics(hand, contacts)
    x = np.array([kin.object_position[0], kin.object_position[2], 0.2 * rng.normal()])
    x_dot = 0.2 * rng.normal(size=3)
    v = np.zeros(6)
    v[hand.finger_idx] = np.linalg.solve(kin.J, kin.G.T @ x_dot)  # obeys the FGC (eq. 3-60)
    return q, v, contacts, x, x_dot, rng.normal(size=3)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_rnea_form_equals_combined_dynamics(hand, seed) -> None:
    q, v, contacts, x, x_dot, acc = random_grasp(hand, seed)
    obj = ObjectModel(0.25, 0.05)
    m_t, c_x, n_t = combined_dynamics(hand, obj, q, v, contacts, x, x_dot)
    ct = ComputedTorque(hand, obj, CTGains(0.0, 0.0))
    z3 = np.zeros(3)
    res = ct.compute(q, v, contacts, x, x_dot, x, x_dot, acc, 1.0)
    np.testing.assert_allclose(res.wrench, m_t @ acc + c_x + n_t, atol=1e-7)
    # M~ symmetric positive definite
    np.testing.assert_allclose(m_t, m_t.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(m_t) > 0)
    # tau = J^T G^+ F~ + J^T f_int, and F~ = G J^-T tau (eq. 3-80) recovers the wrench
    kin = res.kinematics
    np.testing.assert_allclose(kin.G @ np.linalg.solve(kin.J.T, res.tau_unsaturated_nm), res.wrench, atol=1e-9)
    del z3


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), fn=st.floats(0.0, 20.0))
def test_grip_force_does_not_change_object_wrench(hand, seed, fn) -> None:
    q, v, contacts, x, x_dot, acc = random_grasp(hand, seed)
    ct = ComputedTorque(hand, ObjectModel(), CTGains(100.0, 500.0))
    z3 = np.zeros(3)
    r0 = ct.compute(q, v, contacts, x, x_dot, x, z3, acc, 0.0)
    r1 = ct.compute(q, v, contacts, x, x_dot, x, z3, acc, fn)
    kin = r1.kinematics
    d_tau = r1.tau_unsaturated_nm - r0.tau_unsaturated_nm
    # the extra torques map to zero object wrench and to a total normal force of fn
    np.testing.assert_allclose(kin.G @ np.linalg.solve(kin.J.T, d_tau), 0.0, atol=1e-9)
    f_extra = np.linalg.solve(kin.J.T, d_tau)
    assert f_extra[0] + f_extra[2] == pytest.approx(fn, abs=1e-9)


def test_pd_terms_push_back_towards_the_desired_pose(hand, ref_q) -> None:
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769), CTGains(100.0, 10.0))
    x_d = np.array([0, Z_REF, 0])
    z3 = np.zeros(3)
    low = ct.compute(ref_q, np.zeros(6), REF_CONTACTS, x_d - [0, 0.01, 0], z3, x_d, z3, z3, 2.45)
    base = ct.compute(ref_q, np.zeros(6), REF_CONTACTS, x_d, z3, x_d, z3, z3, 2.45)
    # object 10 mm too low: F~ changes by M~ Kp e (M~ includes the fingers' reflected inertia)
    m_t, _, _ = combined_dynamics(hand, ct.obj, ref_q, np.zeros(6), REF_CONTACTS, x_d, z3)
    np.testing.assert_allclose(low.wrench - base.wrench, m_t @ [0, 100.0 * 0.01, 0], atol=1e-9)
    assert low.wrench[1] - base.wrench[1] > ct.obj.mass_kg * 100.0 * 0.01
    np.testing.assert_allclose(low.error, [0, -0.01, 0], atol=1e-12)


def test_palm_acceleration_is_fed_forward(hand, ref_q) -> None:
    """Accelerating the palm up at 2.43 m/s^2 with the object following it needs the
    load torques of gravity g + 2.43 (object and fingers)."""
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769), CTGains(0.0, 0.0))
    x = np.array([0, Z_REF, 0])
    z3 = np.zeros(3)
    still = ct.compute(ref_q, np.zeros(6), REF_CONTACTS, x, z3, x, z3, z3, 0.0)
    up = ct.compute(ref_q, np.zeros(6), REF_CONTACTS, x, z3, x, z3, np.array([0, 2.43, 0]), 0.0, carriage_acc=np.array([0.0, 2.43]))
    np.testing.assert_allclose(up.tau_nm, still.tau_nm * (9.81 + 2.43) / 9.81, rtol=1e-9)


def test_saturation_at_torque_limits(hand, ref_q) -> None:
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769))
    res = hold(ct, ref_q, np.zeros(6), REF_CONTACTS, np.array([0, Z_REF, 0]), 200.0)
    assert res.saturated
    np.testing.assert_allclose(np.abs(res.tau_nm), [2.1, 1.4, 2.1, 1.4], atol=1e-12)
    assert np.all(np.sign(res.tau_nm) == np.sign(res.tau_unsaturated_nm))


def test_validation() -> None:
    with pytest.raises(ValueError, match="mass_kg must be positive"):
        ObjectModel(mass_kg=-1.0)
    with pytest.raises(ValueError, match="radius_m must be positive"):
        ObjectModel(radius_m=float("nan"))
    with pytest.raises(ValueError, match="kp must be finite"):
        CTGains(kp=float("nan"))
    with pytest.raises(ValueError, match="kd must be finite"):
        CTGains(kd=-1.0)
    assert ObjectModel(0.25, 0.05).inertia_kg_m2 == pytest.approx(0.4 * 0.25 * 0.05**2)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_fast_planar_grasp_matrix_matches_grasp_layer(hand, seed) -> None:
    """grasp_kinematics' contact rotations and planar G equal the 3-D oracles' (frames from
    the pad normals by the conventions, G by Pinocchio's dual action) to 1e-12."""
    from oracles import contact_rotation, planar_grasp_matrix_3d

    q, v, contacts, x, x_dot, acc = random_grasp(hand, seed)
    hand.update(q)
    kin = grasp_kinematics(hand, contacts, np.array([x[0] + 0.01, 0.0, x[1] - 0.02]))
    rots = np.array([contact_rotation(hand.pad_normal_world(c.pad)) for c in contacts])
    np.testing.assert_allclose(kin.rotations, rots, atol=1e-12)
    np.testing.assert_allclose(kin.G, planar_grasp_matrix_3d(kin.points - kin.object_position, rots), atol=1e-12)


def test_grasp_kinematics_pinv_and_h_match_the_svd_forms(hand, ref_q) -> None:
    """G^+ and H of the reference grasp equal the SVD oracles (1e-12); SPEC 4: Q2 = 0.0725,
    and gqm() is quality().q2 (the one Q2)."""
    from oracles import hand_object_jacobian

    hand.update(ref_q)
    kin = grasp_kinematics(hand, REF_CONTACTS)
    np.testing.assert_allclose(kin.G_pinv, np.linalg.pinv(kin.G), atol=1e-12)
    np.testing.assert_allclose(kin.H, hand_object_jacobian(kin.G, kin.J), atol=1e-12)
    qual = kin.quality()
    assert qual.q2 == pytest.approx(0.0725, abs=1e-4)
    assert (qual.q1, qual.q3) == (pytest.approx(0.0336, abs=1e-4), pytest.approx(5.50e-4, abs=1e-6))
    assert kin.gqm() == qual.q2


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_compute_reads_nothing_from_the_model_cache(hand, seed) -> None:
    """Given the kinematics, compute() gives bit-for-bit the torques of computing everything
    from (q, v) itself, even after the hand model's cache was overwritten by another
    configuration: the drifts travel with the kinematics."""
    q, v, contacts, x, x_dot, acc = random_grasp(hand, seed)
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.05), CTGains(100.0, 500.0))
    own = ct.compute(q, v, contacts, x, x_dot, x, x_dot, acc, 2.0, carriage_acc=np.array([0.4, 1.0]))
    hand.update(q, v)
    kin = grasp_kinematics(hand, contacts, np.array([x[0], 0.0, x[1]]))
    hand.update(q + 0.3, -2.0 * v + 1.0)  # a different state in the cache
    given_kin = ct.compute(q, v, contacts, x, x_dot, x, x_dot, acc, 2.0, carriage_acc=np.array([0.4, 1.0]), kinematics=kin)
    for name in ("tau_nm", "tau_unsaturated_nm", "tau_grip_nm", "wrench", "contact_forces", "acceleration_cmd"):
        np.testing.assert_array_equal(getattr(given_kin, name), getattr(own, name))
    assert np.any(kin.drifts != 0.0)  # a moving grasp: the drifts matter


def test_estimated_mass_equals_a_nominal_model_of_that_mass(hand, ref_q) -> None:
    """Passing object_mass_kg gives the torques of a controller whose nominal model has that
    mass (inertia scaled with it)."""
    x = np.array([0, Z_REF, 0])
    z3 = np.zeros(3)
    acc = np.array([0.3, -0.2, 1.5])
    base = ComputedTorque(hand, ObjectModel(0.25, 0.0769))
    heavy = ComputedTorque(hand, ObjectModel(0.6, 0.0769, 0.4 * 0.6 * 0.0769**2))
    r1 = base.compute(ref_q, np.zeros(6), REF_CONTACTS, x, z3, x, z3, acc, 3.0, object_mass_kg=0.6)
    r2 = heavy.compute(ref_q, np.zeros(6), REF_CONTACTS, x, z3, x, z3, acc, 3.0)
    np.testing.assert_allclose(r1.tau_unsaturated_nm, r2.tau_unsaturated_nm, atol=1e-12)
    with pytest.raises(ValueError, match="object_mass_kg"):
        base.compute(ref_q, np.zeros(6), REF_CONTACTS, x, z3, x, z3, acc, 3.0, object_mass_kg=-1.0)


def test_object_dynamics_equals_the_mass_matrix_form() -> None:
    """``M_o a + N_o`` written out equals the product with ``M_o = diag(m, m, I)`` (thesis
    eq. 3-72, planar rows; oracle) to the last bit for finite input; with an estimated mass
    it equals a nominal model of that mass with the inertia scaled (1e-15 relative); wrong
    shapes and masses are refused."""
    from sdh_control.computed_torque import ObjectModel, object_dynamics

    rng = np.random.default_rng(3)
    for _ in range(200):
        obj = ObjectModel(mass_kg=float(rng.uniform(0.01, 2.0)), inertia_kg_m2=float(rng.uniform(1e-5, 1e-2)))
        a = rng.normal(size=3) * 10.0
        want = object_mass_matrix(obj) @ a
        want[1] -= obj.mass_kg * -9.81
        np.testing.assert_array_equal(object_dynamics(obj, a, -9.81), want)
        np.testing.assert_array_equal(object_dynamics(obj, a, -9.81, obj.mass_kg), want)
        m = float(rng.uniform(0.01, 2.0))
        scaled = ObjectModel(mass_kg=m, inertia_kg_m2=obj.inertia_kg_m2 * m / obj.mass_kg)
        np.testing.assert_allclose(object_dynamics(obj, a, -9.81, m), object_dynamics(scaled, a, -9.81), rtol=1e-15, atol=1e-15)
    with pytest.raises(ValueError, match="acceleration"):
        object_dynamics(ObjectModel(), np.zeros(4), -9.81)
    with pytest.raises(ValueError, match="object_mass_kg"):
        object_dynamics(ObjectModel(), np.zeros(3), -9.81, float("nan"))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), fn=st.floats(0.0, 20.0))
def test_total_normal_reference_is_the_contacts_normal_sum(hand, seed, fn) -> None:
    """Eq. G5: with ``reference_is_total_normal`` the contact forces' normal components sum to
    the reference (the squeeze is the reference less the load's normal share, not below zero),
    the object wrench is the thesis' law's, and the torques are the thesis' law's at the
    squeeze ``grip_internal_n``; the hardware limit counts the load's share."""
    from sdh_control.computed_torque import max_grip_force

    q, v, contacts, x, x_dot, acc = random_grasp(hand, seed)
    z3 = np.zeros(3)
    thesis = ComputedTorque(hand, ObjectModel(), CTGains(100.0, 500.0))
    total = ComputedTorque(hand, ObjectModel(), CTGains(100.0, 500.0), reference_is_total_normal=True)
    r_t = total.compute(q, v, contacts, x, x_dot, x, z3, acc, fn)
    load = thesis.compute(q, v, contacts, x, x_dot, x, z3, acc, 0.0).contact_forces
    share = load[0] + load[2]
    assert r_t.grip_internal_n == pytest.approx(max(fn - share, 0.0), abs=1e-12)
    cf = r_t.contact_forces
    assert cf[0] + cf[2] == pytest.approx(max(fn, share), abs=1e-9)
    r_th = thesis.compute(q, v, contacts, x, x_dot, x, z3, acc, r_t.grip_internal_n)
    np.testing.assert_allclose(r_t.tau_unsaturated_nm, r_th.tau_unsaturated_nm, atol=1e-12)
    np.testing.assert_allclose(r_t.wrench, r_th.wrench, atol=1e-12)
    assert thesis.compute(q, v, contacts, x, x_dot, x, z3, acc, fn).grip_internal_n == fn
    if r_t.grip_internal_n > 1e-6:
        limit_th = max_grip_force(r_th, r_t.grip_internal_n, hand.limits.effort_nm)
        expected = max(limit_th + (fn - r_t.grip_internal_n), 0.0)  # never negative
        assert max_grip_force(r_t, fn, hand.limits.effort_nm) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_the_hardware_limit_is_never_negative(hand) -> None:
    """With the total-normal reference a load whose normal share is negative makes the squeeze
    exceed the reference; with the torques at their limits the largest allowed reference is 0,
    not the negative share (measured under SDH-2 sensing: -0.53 N made the seeking raise)."""
    import dataclasses

    from sdh_control.computed_torque import max_grip_force

    q, v, contacts, x, x_dot, acc = random_grasp(hand, 3)
    total = ComputedTorque(hand, ObjectModel(), CTGains(100.0, 500.0), reference_is_total_normal=True)
    r = total.compute(q, v, contacts, x, x_dot, x, np.zeros(3), acc, 2.0)
    effort = hand.limits.effort_nm
    # the squeeze 1 N above the reference, and every joint already at its limit in the squeeze's sense
    at_limit = dataclasses.replace(r, grip_internal_n=3.0, tau_grip_nm=np.array([0.1, -0.1, 0.1, -0.1]),
                                   tau_unsaturated_nm=np.array([0.1, -0.1, 0.1, -0.1]) + np.sign([0.1, -0.1, 0.1, -0.1]) * effort)
    assert max_grip_force(at_limit, 2.0, effort) == 0.0
    roomy = dataclasses.replace(at_limit, tau_unsaturated_nm=np.array([0.1, -0.1, 0.1, -0.1]))
    assert max_grip_force(roomy, 2.0, effort) == pytest.approx(3.0 * min(effort) / 0.1 - 1.0, rel=1e-12)
