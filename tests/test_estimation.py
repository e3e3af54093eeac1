"""The object estimate (sdh_control.estimation): the fundamental grasping constraint's twist
(eq. 3-60), and the one-call kernel equal to the stage-by-stage kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from sdh_control.estimation import ObjectEstimator
from sdh_control.grasp import isotropy_3
from sdh_control.grasp_kinematics import grasp_kinematics
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel, PadPoint
from sdh_control.tactile import PadReading


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def _measurement(q: np.ndarray, v: np.ndarray, u: tuple[float, float]) -> Measurement:
    """Both distal pads in contact at COP u along the pad, on its centre line."""
    off = PadReading(0.0, (0.0, 0.0), False)
    pads = (off, PadReading(1.0, (u[0], 0.0102), True), off, PadReading(1.0, (u[1], 0.0102), True))
    return Measurement(0.0, q, v, pads)


@pytest.mark.parametrize("seed", range(5))
def test_estimated_twist_obeys_the_grasping_constraint(hand, seed) -> None:
    """Joint rates with J v_f + J_c v_c = G^T zeta (eq. 3-60, G about the estimated centre)
    give back zeta (1e-12); the estimate's kinematics (one kernel call) equal
    grasp_kinematics' (stage by stage) about that centre to 1e-14 relative, 1e-16 absolute
    (the same compiled functions, inlined in another kernel, may round the ~1e-17
    out-of-plane components differently; those meet zeros of the contact frames), and its
    GQM is isotropy_3 of its H."""
    rng = np.random.default_rng(seed)
    q = hand.configuration((rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.3)),
                           [-0.6 + 0.2 * rng.random(), 0.5 + 0.3 * rng.random(), -0.6 + 0.2 * rng.random(), 0.5 + 0.3 * rng.random()])
    u = (0.01 + 0.02 * rng.random(), 0.01 + 0.02 * rng.random())
    contacts = (PadPoint("f1_distal_pad", u[0]), PadPoint("f2_distal_pad", u[1]))
    est0 = ObjectEstimator(hand).estimate(_measurement(q, np.zeros(hand.nv), u))
    zeta = rng.normal(size=3) * 0.2
    v = np.zeros(hand.nv)
    v[hand.carriage_idx] = rng.normal(size=2) * 0.1
    kin0 = est0.kinematics
    v[hand.finger_idx] = np.linalg.solve(kin0.J, kin0.G.T @ zeta - kin0.J_carriage @ v[hand.carriage_idx])
    est = ObjectEstimator(hand).estimate(_measurement(q, v, u))
    assert est.valid
    np.testing.assert_allclose(est.twist, zeta, atol=1e-12)
    hand.update(q, v)
    ref = grasp_kinematics(hand, contacts, est.kinematics.object_position)
    for name in ("points", "rotations", "G", "J", "J_carriage", "drifts", "G_pinv"):
        np.testing.assert_allclose(getattr(est.kinematics, name), getattr(ref, name), rtol=1e-14, atol=1e-16)
    assert np.abs(ref.drifts[:, [0, 2]]).max() > 1e-3  # a moving grasp: the drifts matter
    assert est.kinematics.gqm() == isotropy_3(est.kinematics.H)


def test_contacts_facing_away_are_no_valid_grasp():
    """The estimate is invalid (NaN pose, no kinematics) where the two contacts face away from
    each other, the state in which the squeeze of eq. 4-22 is impossible and the computed
    torque would refuse (measured under 30 counts of pad noise); the squeeze line's normal sum
    is the test, exactly the one grip_internal uses."""
    import numpy as np

    from sdh_control.control_kernels import grip_internal
    from sdh_control.planar_kernels import squeeze_line

    R = np.stack([np.eye(3), np.diag([-1.0, 1.0, -1.0])])  # contact 1 normal +x, contact 2 normal -x
    p = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    f = np.empty(4)
    assert squeeze_line(p, R, f) == pytest.approx(2.0, abs=1e-15)  # facing: both normals along the line
    assert grip_internal(p, R, 3.0)[[0, 2]].sum() == pytest.approx(3.0, abs=1e-12)
    assert squeeze_line(p[::-1].copy(), R, f) == pytest.approx(-2.0, abs=1e-15)  # swapped: facing away
    assert squeeze_line(np.array([p[0], p[0]]), R, f) == 0.0  # coincident: no line


def test_the_estimator_calls_a_grasp_whose_contacts_face_away_invalid(monkeypatch):
    """The estimator's validity is the squeeze line's sign (estimate_terms' ``squeeze_sum``):
    forced to face away, a measurement that otherwise gives a valid estimate gives an invalid
    one (NaN pose, no kinematics)."""
    import math

    import sdh_control.estimation as estimation
    from test_grasp_controller import meas

    est = estimation.ObjectEstimator(HandModel())
    good = est.estimate(meas())
    assert good.valid and good.kinematics is not None
    real = estimation.estimate_terms
    monkeypatch.setattr(estimation, "estimate_terms", lambda *a: (*real(*a)[:2], -1.0))
    bad = est.estimate(meas())
    assert not bad.valid and bad.kinematics is None and all(math.isnan(x) for x in bad.pose)
