"""Tests for sim.physics.friction: Coulomb hold and slip between the pads and a held ball, the
static/kinetic switch with hysteresis, and the pair coefficient as the product of both
links' ``lateralFriction``.

Set-up: the ball held in the air by both distal pads (vertical, touching at the equator),
the fingers "fixed" by a stiff joint PD (20 N m/rad) around the configuration pressing each
pad 2 N / k into the ball, with gravity compensation and the feed-forward ``J^T f``; a
downward load on the ball ramped at 4 N/s until it slides, then removed.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from oracles import point_jacobian

from sdh_control.model import HandModel, PadPoint
from sim.physics.builders import build_product
from sim.physics.friction import FrictionModel, FrictionSwitch
from sim.physics.products import get_product
from sim.physics.sensors import PadSensors
from sim.physics.world import World

G = 9.81
A, B, C, E = 0.02858, 0.098, 0.0865, 0.01283  # SPEC section 3 [m]
D_CONTACT, PAD_START = 0.02628, 0.005  # contact distance on the distal phalanx, pad origin [m]
FN_EACH = 2.0  # normal force per pad [N]
RAMP_N_S = 4.0  # load ramp [N/s]
SLIP_M_S = 1e-4  # "sliding": contact slip speed above 0.1 mm/s (stuck: ~5e-11 m/s)
MODEL = HandModel()
FI = MODEL.finger_idx


def _held_ball(item_lateral: float, friction: FrictionModel):
    p = get_product("nominal_ball")
    th = math.asin((A - E - p.radius_m + FN_EACH / p.stiffness_n_per_m) / C)
    q_ref = np.array([th, -th, th, -th])
    palm = (0.0, 0.25 + D_CONTACT + B + C * math.cos(th))
    w = World(carriage_start=palm, finger_start=tuple(q_ref))
    item = build_product(w, p, (0.0, 0.25))
    w.set_link_friction(item.grip.body_id, item.grip.main_link, item_lateral)
    switch = FrictionSwitch(w, item_lateral, friction)
    weight_each = 0.5 * (p.mass_kg + 1e-4) * G

    def torques() -> np.ndarray:
        q, v = w.gripper_joint_states()
        MODEL.update(q, v)
        tau = MODEL.gravity(q)[FI] + 20.0 * (q_ref - q[FI]) - 0.06 * v[FI]
        for finger, sign in ((1, 1.0), (2, -1.0)):
            pad = f"f{finger}_distal_pad"
            jac = point_jacobian(MODEL, pad, MODEL.pad_point_world(PadPoint(pad, D_CONTACT - PAD_START)))[:, FI]
            tau += jac.T @ np.array([sign * FN_EACH, 0.0, weight_each])
        return tau

    return w, item, switch, PadSensors(w, item.radius_of), torques, palm


def _ramp_until_slip(item_lateral: float, friction: FrictionModel) -> dict:
    """Ramp the load until the switch turns kinetic, hold it 20 ms, remove it, run until the
    switch is static again plus 20 ms. Per step: friction/normal of the more loaded pad,
    largest slip speed, kinetic flag, ball height."""
    w, item, switch, sensors, torques, palm = _held_ball(item_lateral, friction)
    lateral0 = {n: pb.getDynamicsInfo(w.gripper.body_id, l, physicsClientId=w.cid)[1]
                for n, l in w.phalanx_links.items()}
    log = []
    extra = 0.0
    i_kin = i_release = i_stick = None
    try:
        for i in range(4000):
            _meas, contacts, phalanx_states = sensors.measure()
            switch.update(contacts, phalanx_states)
            kinetic = any(switch.kinetic.values())
            on_pads = [c for c in contacts if c.pad is not None]
            ratio = max((float(np.linalg.norm(c.friction_n)) / c.normal_force_n for c in on_pads), default=0.0)
            log.append((ratio, max(switch.slip_speed.values()), kinetic, item.grip_centre(w)[2], len(on_pads)))
            if i_kin is None and kinetic:
                i_kin = i
            if i_kin is None:
                extra = RAMP_N_S * w.time_s
            elif i_release is None and i >= i_kin + 40:
                i_release, extra = i, 0.0
            elif i_release is not None and i_stick is None and not kinetic:
                i_stick = i
            if i_stick is not None and i >= i_stick + 40:
                break
            w.set_carriage(palm, (0.0, 0.0))
            w.set_finger_torques(torques())
            w.apply_planar_force(item.grip, 0.0, -extra)
            w.step()
        lateral_end = {n: pb.getDynamicsInfo(w.gripper.body_id, l, physicsClientId=w.cid)[1]
                       for n, l in w.phalanx_links.items()}
        return dict(log=np.array(log), i_kin=i_kin, i_release=i_release, i_stick=i_stick,
                    switches=switch.switches, lateral0=lateral0, lateral_end=lateral_end)
    finally:
        w.close()


CASES = [
    # (item lateralFriction, mu_static, mu_kinetic): the thesis' rubber pair on a single item,
    # and the oranges' sqrt(0.30) item side with a pair 0.9 / 0.7 that neither side has alone
    pytest.param((1.0, 1.0, 0.8), id="item1-mu1.0"),
    pytest.param((math.sqrt(0.30), 0.9, 0.7), id="item0.548-mu0.9"),
]


@pytest.fixture(scope="module", params=CASES)
def ramp(request):
    lateral, mu_s, mu_k = request.param
    out = _ramp_until_slip(lateral, FrictionModel(mu_s, mu_k))
    out.update(lateral=lateral, mu_s=mu_s, mu_k=mu_k)
    return out


def test_switch_sets_gripper_side_to_mu_over_item_lateral(ramp):
    """The gripper side carries mu / item_lateral (static at the start and again at the end)."""
    for value in (*ramp["lateral0"].values(), *ramp["lateral_end"].values()):
        assert value == pytest.approx(ramp["mu_s"] / ramp["lateral"], rel=1e-12)


def test_ball_holds_until_ratio_reaches_mu_static(ramp):
    """Stuck (slip < 0.1 mm/s) while friction / normal < mu_static; sliding starts when it
    reaches mu_static within 5 % (measured: 1.0000 and 0.9000, to 1e-12), i.e. the pair's
    coefficient is the product of both lateralFriction values."""
    log, mu_s = ramp["log"], ramp["mu_s"]
    assert np.all(log[:, 4][5:] == 2)  # both pads in contact throughout
    i_slip = int(np.argmax(log[:, 1] > SLIP_M_S))
    assert i_slip > 100
    assert log[i_slip, 0] == pytest.approx(mu_s, rel=0.05)
    stuck = log[10:i_slip]
    assert stuck[:, 0].max() <= mu_s * 1.05
    assert stuck[-1, 0] >= 0.95 * mu_s  # it held until (almost) mu_static
    assert not stuck[:, 2].any()  # no kinetic switch before slip
    assert np.all(stuck[stuck[:, 0] < 0.95 * mu_s, 1] < 1e-8)  # truly stuck below mu


def test_kinetic_ratio_after_switch(ramp):
    """After the switch (slip above 2 mm/s) the ratio settles at mu_kinetic within 5 %
    (measured: exactly 0.8 / 0.7 from the next step on) and the ball slides down."""
    log, i_kin, i_rel = ramp["log"], ramp["i_kin"], ramp["i_release"]
    assert i_kin is not None and i_rel is not None
    assert log[i_kin, 1] > FrictionModel().v_kinetic_m_s
    assert log[i_kin - 1, 1] <= FrictionModel().v_kinetic_m_s
    sliding = log[i_kin + 1 : i_rel]
    assert np.all(sliding[:, 2])
    np.testing.assert_allclose(sliding[:, 0], ramp["mu_k"], rtol=0.05)
    assert log[i_rel, 3] < log[i_kin, 3] - 1e-4  # slid down more than 0.1 mm


def test_sticks_again_after_load_removed(ramp):
    """Load removed: the ball stops, both phalanges switch back to static once slip is below
    0.5 mm/s (hysteresis), and the ratio falls below mu_static again (4 switches in all)."""
    log, i_rel, i_stick = ramp["log"], ramp["i_release"], ramp["i_stick"]
    assert i_stick is not None and i_stick > i_rel
    assert log[i_stick, 1] < FrictionModel().v_static_m_s
    assert ramp["switches"] == 4
    after = log[i_stick + 5 :]
    assert not after[:, 2].any()
    assert after[:, 0].max() < 0.95 * ramp["mu_s"]
    assert np.ptp(after[:, 3]) < 1e-5  # held still again


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("mu_static", {"mu_static": -1.0}),
        ("mu_kinetic", {"mu_kinetic": float("nan")}),
        ("v_kinetic_m_s", {"v_kinetic_m_s": 0.0}),
        ("v_static_m_s", {"v_static_m_s": 3e-3}),  # not below v_kinetic: no hysteresis
    ],
)
def test_bad_friction_model_names_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        FrictionModel(**kwargs)


def test_default_thresholds():
    m = FrictionModel()
    assert (m.mu_static, m.mu_kinetic, m.v_kinetic_m_s, m.v_static_m_s) == (1.0, 0.8, 2e-3, 5e-4)
