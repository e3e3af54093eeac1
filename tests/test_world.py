"""Tests for sim.physics.world: soft contact (penetration = F / k), the planar constraint,
determinism, independence of worlds in one process, and input validation.

The held-ball set-up used here and in tests/test_friction.py and tests/test_sensors.py:
the palm placed so that both distal phalanges are vertical and touch the ball at its
equator (as ``sdh_control.grasp_pose.grasp_pose`` does), 26.28 mm below the distal joints (the
thesis' contact distance d), the ball in the air well above the pick box floor.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from oracles import point_jacobian

from sdh_control.computed_torque import ComputedTorque, CTGains, ObjectModel
from sdh_control.estimation import ObjectEstimator
from sdh_control.model import HandModel, PadPoint
from sdh_control.pick_path import Shake
from sdh_control.tactile import DISTAL_PAD
from sim.physics.builders import build_product
from sim.physics.friction import FrictionSwitch
from sim.physics.products import get_product
from sim.physics.sensors import PadSensors
from sim.physics.world import World
from sim.physics.world_config import WorldConfig

G = 9.81
A, B, C, E = 0.02858, 0.098, 0.0865, 0.01283  # SPEC section 3 [m]
D_CONTACT = 0.02628  # contact distance along the distal phalanx [m]
PAD_START = 0.005  # distal pad frame origin below the distal joint [m]
SLIDER_MASS = 1e-4  # the z slider of the planar chain rides on the item [kg]
STIFFNESS_IDS = {3200.0: "low_stiffness_ball", 6874.0: "nominal_ball", 12600.0: "high_stiffness_ball"}
MODEL = HandModel()
FI = MODEL.finger_idx


def grasp_angles(radius: float, penetration: float) -> np.ndarray:
    """Finger angles with vertical distal phalanges whose pads are ``penetration`` [m] into a
    sphere of ``radius`` [m] centred at x = 0 between them."""
    th = math.asin((A - E - radius + penetration) / C)
    return np.array([th, -th, th, -th])


class HeldBall:
    """A ball held in the air by the two distal pads.

    Before the pads feel the ball (and always when ``closed_loop`` is False) the fingers
    are held by a joint PD around the configuration that presses each pad ``fn_each / k``
    into the ball, plus gravity compensation and ``J^T f`` with ``f`` = (``fn_each`` along
    the pad normal, half the weight upwards) at the nominal contact point. With
    ``closed_loop`` the computed-torque controller takes over as soon as both pads feel
    contact, estimating the ball from the pads (the controller's own path), regulating the
    ball to its first estimated pose with the gripping force ``2 fn_each``.
    """

    def __init__(self, product_id: str = "nominal_ball", fn_each: float = 2.0, z_ball: float = 0.25,
                 closed_loop: bool = False, start_touching: bool = False,
                 shake: Shake | None = None) -> None:
        p = get_product(product_id)
        self.product = p
        self.fn_each = fn_each
        self.q_ref = grasp_angles(p.radius_m, fn_each / p.stiffness_n_per_m)
        q0 = grasp_angles(p.radius_m, 0.0) if start_touching else self.q_ref
        self.palm = (0.0, z_ball + D_CONTACT + B + C * math.cos(self.q_ref[0]))
        self.world = World(carriage_start=self.palm, finger_start=tuple(q0))
        self.item = build_product(self.world, p, (0.0, z_ball))
        self.sensors = PadSensors(self.world, self.item.radius_of)
        self.friction = FrictionSwitch(self.world, self.item.item_lateral)
        self.closed_loop = closed_loop
        self.shake = shake
        self.estimator = ObjectEstimator(MODEL)
        self.ct = ComputedTorque(MODEL, ObjectModel(p.mass_kg, p.radius_m), CTGains(100.0, 500.0))
        self.x_d: np.ndarray | None = None
        self.weight_each = 0.5 * (p.mass_kg + SLIDER_MASS) * G
        self.contacts = []

    def hold_torques(self, q: np.ndarray, v: np.ndarray, kp: float = 20.0, kd: float = 0.06) -> np.ndarray:
        MODEL.update(q, v)
        tau = MODEL.gravity(q)[FI] + kp * (self.q_ref - q[FI]) - kd * v[FI]
        for finger, sign in ((1, 1.0), (2, -1.0)):
            pad = f"f{finger}_distal_pad"
            point = MODEL.pad_point_world(PadPoint(pad, D_CONTACT - PAD_START))
            jac = point_jacobian(MODEL, pad, point)[:, FI]
            tau += jac.T @ np.array([sign * self.fn_each, 0.0, self.weight_each])
        return tau

    def step(self, extra_fz: float = 0.0) -> None:
        w = self.world
        meas, self.contacts, phalanx_states = self.sensors.measure()
        self.friction.update(self.contacts, phalanx_states)
        pos, vel, acc = ((self.palm, (0.0, 0.0), (0.0, 0.0)) if self.shake is None
                         else self.shake.sample(w.time_s))
        tau = None
        if self.closed_loop:
            est = self.estimator.estimate(meas)
            if est.valid:
                if self.x_d is None:
                    self.x_d = est.pose - np.array([pos[0], pos[1], 0.0])
                x_d = self.x_d + np.array([pos[0], pos[1], 0.0])
                res = self.ct.compute(meas.q, meas.v, est.contacts, est.pose, est.twist, x_d,
                                      np.array([vel[0], vel[1], 0.0]), np.array([acc[0], acc[1], 0.0]),
                                      2.0 * self.fn_each, carriage_acc=np.array(acc),
                                      kinematics=est.kinematics)
                tau = res.tau_nm
        if tau is None:
            tau = self.hold_torques(meas.q, meas.v)
        w.set_carriage(pos, vel)
        w.set_finger_torques(tau)
        if extra_fz:
            w.apply_planar_force(self.item.grip, 0.0, extra_fz)
        self.item.apply_internal_forces(w)
        w.step()

    def state(self) -> np.ndarray:
        """Gripper joints and item joints (positions and rates), one flat array."""
        q, v = self.world.gripper_joint_states()
        qi, vi = self.world.body_state(self.item.grip)
        return np.concatenate([q, v, qi, vi, self.item.positions(self.world).ravel()])


# ------------------------------------------------------------------ soft contact


@pytest.mark.parametrize("k", sorted(STIFFNESS_IDS))
def test_penetration_on_floor_is_weight_over_k(k):
    """A ball resting on the pick box floor: penetration = m g / k within 5 % (SPEC 7:
    contactSlop 0). Measured: pybullet's own normal force / penetration = k to 1e-7, and
    m g / k to 0.04 % (the 0.1 g z slider also rests on the ball)."""
    p = get_product(STIFFNESS_IDS[k])
    with World(carriage_start=(0.0, 0.6)) as w:
        item = build_product(w, p, (0.0, p.radius_m))
        for _ in range(600):  # 0.3 s; overdamped (zeta 0.8 to 1.2): settled
            w.step()
        (c,) = w.contacts(item.grip.body_id)
        assert c.body_b == w.static_body_ids[0]
        weight = p.mass_kg * G
        assert c.penetration_m == pytest.approx(weight / k, rel=0.05)
        assert c.penetration_m == pytest.approx(c.normal_force_n / k, rel=1e-4)
        assert c.normal_force_n == pytest.approx((p.mass_kg + SLIDER_MASS) * G, rel=1e-4)


def test_soft_contact_on_item_side_only():
    """Only the items carry contactStiffness/Damping (pybullet reports -1 where unset)."""
    p = get_product("nominal_ball")
    with World() as w:
        item = build_product(w, p, (0.5, 0.3))
        for body in [w.gripper.body_id, *w.static_body_ids]:
            for j in range(-1, pb.getNumJoints(body, physicsClientId=w.cid)):
                assert pb.getDynamicsInfo(body, j, physicsClientId=w.cid)[8:10] == (-1.0, -1.0)
        info = pb.getDynamicsInfo(item.grip.body_id, item.grip.main_link, physicsClientId=w.cid)
        assert info[8:10] == (p.damping_n_s_per_m, p.stiffness_n_per_m)


@pytest.mark.parametrize(("k_floor", "d_floor"), [(6874.0, 67.8), (20000.0, 10.0)])
def test_soft_on_both_sides_combines_in_series(k_floor, d_floor):
    """Why soft contact is set on one side only: with k on both bodies pybullet's pair
    stiffness is 1 / (1/k1 + 1/k2) (within 0.1 %; measured 1e-9): 6874 on both halves it."""
    p = get_product("nominal_ball")
    with World(carriage_start=(0.0, 0.6)) as w:
        item = build_product(w, p, (0.0, p.radius_m))
        pb.changeDynamics(w.static_body_ids[0], 0, contactStiffness=k_floor, contactDamping=d_floor,
                          physicsClientId=w.cid)
        for _ in range(1000):
            w.step()
        (c,) = w.contacts(item.grip.body_id)
        series = 1.0 / (1.0 / p.stiffness_n_per_m + 1.0 / k_floor)
        assert c.normal_force_n / c.penetration_m == pytest.approx(series, rel=1e-3)


@pytest.mark.parametrize("k", sorted(STIFFNESS_IDS))
def test_penetration_between_pads_is_normal_force_over_k(k):
    """A ball squeezed in the air by computed torque (fn_ref 4 N, from the pads' COPs), the
    fingers starting just touching: each pad's penetration = its normal force / k within 5 %
    (measured 1e-5), and the squeeze is the commanded 2 N per pad within 5 %."""
    h = HeldBall(STIFFNESS_IDS[k], fn_each=2.0, closed_loop=True, start_touching=True)
    try:
        for _ in range(500):
            h.step()
        pads = sorted(c.pad for c in h.contacts)
        assert pads == ["f1_distal_pad", "f2_distal_pad"]
        for c in h.contacts:
            assert c.penetration_m == pytest.approx(c.normal_force_n / k, rel=0.05)
            assert c.normal_force_n == pytest.approx(2.0, rel=0.05)
        assert h.item.grip_centre(h.world)[2] == pytest.approx(0.25, abs=1e-3)
    finally:
        h.world.close()


# ------------------------------------------------------------------ closed loop: planar, deterministic


def _shake_run() -> HeldBall:
    """Closed loop: squeeze for 0.1 s, then one +-3 m/s^2 shake cycle (0.4 s) of the palm."""
    p = get_product("nominal_ball")
    palm = (0.0, 0.25 + D_CONTACT + B + C * math.cos(grasp_angles(p.radius_m, 2.0 / p.stiffness_n_per_m)[0]))
    shake = Shake(palm, (0.48, 0.66), 3.0, period_s=0.4, n_cycles=1, t0=0.1)
    return HeldBall(closed_loop=True, shake=shake)


@pytest.fixture(scope="module")
def shaken():
    h = _shake_run()
    for _ in range(1000):
        h.step()
    yield h
    h.world.close()


def test_shake_keeps_ball_and_stays_in_plane(shaken):
    """After a closed-loop squeeze and shake: the ball is still held (both pads in contact,
    the ball within 0.5 mm of its place in the palm; measured 0.08 mm while the palm moves
    30 mm); every item sphere has |y| < 1e-9; every moving gripper link frame |y| < 1e-9 with
    rotations about y only; the pads' centre lines (v = width / 2) lie in the plane y = 0 to
    1e-7 (measured 3e-9: pybullet keeps the fixed pad joints' rotations to about 1e-7 rad)."""
    h = shaken
    w = h.world
    assert h.shake.sample(w.time_s)[0] == pytest.approx(h.palm)
    assert sorted(c.pad for c in h.contacts) == ["f1_distal_pad", "f2_distal_pad"]
    q, _ = w.gripper_joint_states()
    centre = h.item.grip_centre(w)
    assert centre[0] - q[0] == pytest.approx(0.0, abs=5e-4)
    assert centre[2] - q[1] == pytest.approx(0.25 - h.palm[1], abs=5e-4)
    assert np.all(np.abs(h.item.positions(w)[:, 1]) < 1e-9)
    for name in ("palm", "f1_proximal_link", "f1_distal_link", "f2_proximal_link", "f2_distal_link"):
        pos, rot = w.link_pose(w.gripper.link[name])
        assert abs(pos[1]) < 1e-9, name
        assert np.allclose(rot[:, 1], [0.0, 1.0, 0.0], atol=1e-9), name
    for pad in ("f1_distal_pad", "f2_distal_pad", "f1_proximal_pad", "f2_proximal_pad"):
        origin, rot = w.link_pose(w.gripper.link[pad])
        mid = origin + rot @ np.array([0.0, 0.02, DISTAL_PAD.width_m / 2])
        assert abs(mid[1]) < 1e-7, pad  # pybullet keeps the fixed pad joints' rotations to ~1e-7 rad


def test_drop_with_collisions_stays_in_plane():
    """A pendulum and a ball dropped into the pick box, against the floor and a wall: every
    sphere keeps |y| < 1e-9 and rotates about y only."""
    with World(carriage_start=(0.0, 0.7)) as w:
        pend = build_product(w, get_product("pendulum"), (0.2, 0.30))
        ball = build_product(w, get_product("nominal_ball"), (-0.22, 0.12))
        pb.resetJointState(pend.grip.body_id, 3, 0.6, 0.0, physicsClientId=w.cid)
        pb.resetJointState(ball.grip.body_id, 0, 0.0, -1.5, physicsClientId=w.cid)  # towards the wall
        touched = set()
        for _ in range(1000):
            w.step()
            for it in (pend, ball):
                for c in w.contacts(it.grip.body_id):
                    touched.add((it.grip.body_id, c.body_b, c.link_b))
        box = w.static_body_ids[0]
        assert (pend.grip.body_id, box, 0) in touched  # floor
        assert (ball.grip.body_id, box, 0) in touched
        assert (ball.grip.body_id, box, 1) in touched  # left wall
        for it in (pend, ball):
            assert np.all(np.abs(it.positions(w)[:, 1]) < 1e-9)
            for link in it.grip.shape_links:
                rot = w.link_pose(link, it.grip.body_id)[1]
                assert np.allclose(rot[:, 1], [0.0, 1.0, 0.0], atol=1e-9)
        # the wall (inner face x = -0.3) stopped the ball
        assert w.sphere_positions(ball.grip)[0, 0] > -0.3 + 0.05 - 2e-3


def test_identical_runs_are_bit_identical(shaken):
    """Two identical closed-loop runs give bit-identical joint states and item positions."""
    again = _shake_run()
    try:
        for _ in range(1000):
            again.step()
        assert np.array_equal(again.state(), shaken.state())
    finally:
        again.world.close()


def test_interleaved_worlds_match_a_world_alone(shaken):
    """Two worlds in one process stepped alternately (one shaken, one held still) end exactly
    where each ends alone: the clients do not share state."""
    a = _shake_run()
    b = HeldBall(closed_loop=True)
    alone = HeldBall(closed_loop=True)
    try:
        for _ in range(1000):
            a.step()
            b.step()
        for _ in range(1000):
            alone.step()
        assert np.array_equal(a.state(), shaken.state())
        assert np.array_equal(b.state(), alone.state())
        assert not np.array_equal(a.state(), b.state())
    finally:
        for h in (a, b, alone):
            h.world.close()


# ------------------------------------------------------------------ input validation


@pytest.mark.parametrize("dt", [0.1, float("nan"), 0.0, -0.0005, 5e-5, float("inf")])
def test_bad_time_step_names_dt(dt):
    with pytest.raises(ValueError, match="dt_s"):
        WorldConfig(dt_s=dt)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("solver_iterations", {"solver_iterations": 0}),
        ("gravity_m_s2", {"gravity_m_s2": float("nan")}),
        ("box_spacing_m", {"box_spacing_m": -0.96}),
        ("floor_friction", {"floor_friction": float("nan")}),
    ],
)
def test_bad_world_config_names_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        WorldConfig(**kwargs)


@pytest.fixture(scope="module")
def bare_world():
    with World() as w:
        yield w


@pytest.mark.parametrize(
    ("field", "radii", "masses", "k", "d"),
    [
        ("mass_kg", (0.05,), (-0.25,), 6874.0, 67.8),
        ("mass_kg", (0.05,), (float("nan"),), 6874.0, 67.8),
        ("radius_m", (0.0,), (0.25,), 6874.0, 67.8),
        ("stiffness_n_per_m", (0.05,), (0.25,), -1.0, 67.8),
        ("damping_n_s_per_m", (0.05,), (0.25,), 6874.0, float("inf")),
    ],
)
def test_bad_sphere_names_field(bare_world, field, radii, masses, k, d):
    with pytest.raises(ValueError, match=field):
        bare_world.add_planar_spheres((0.0, 0.0, 0.2), radii, masses, k, d, 1.0)
    assert bare_world.bodies == []


def test_missing_urdf_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="URDF"):
        World(urdf_path=tmp_path / "missing.urdf")


def test_world_geometry_and_close():
    """Boxes 0.96 m apart, 600 x 300 mm sections; the step counter drives time; close() is
    idempotent and the client is gone afterwards."""
    w = World(WorldConfig(dt_s=0.001))
    assert [b.centre_x_m for b in w.boxes] == [0.0, 0.96]
    assert all((b.length_m, b.height_m) == (0.600, 0.300) for b in w.boxes)
    aabb = pb.getAABB(w.static_body_ids[1], 0, physicsClientId=w.cid)
    assert aabb[1][2] == pytest.approx(0.0, abs=1e-3)  # floor top at z = 0 (AABB margin)
    assert (aabb[1][0] + aabb[0][0]) / 2 == pytest.approx(0.96, abs=1e-9)
    for _ in range(3):
        w.step()
    assert w.time_s == pytest.approx(0.003, abs=1e-15)
    cid = w.cid
    w.close()
    w.close()
    assert not pb.isConnected(physicsClientId=cid)


def test_normal_force_of_a_link_is_the_filtered_contact_sum():
    """World.normal_force (the recorder's place-box floor force): a ball resting on the place
    box floor (link 0) presses it with its weight and the 0.1 g slider's (to 1e-4), exactly the
    sum of the unpacked contacts of that link with the ball; nothing from other bodies or links."""
    p = get_product("nominal_ball")
    with World(carriage_start=(0.0, 0.6)) as w:
        box = w.boxes[1]
        item = build_product(w, p, (box.centre_x_m, box.floor_z_m + p.radius_m))
        for _ in range(600):  # 0.3 s: settled (see the floor penetration test)
            w.step()
        place, ball = w.static_body_ids[1], frozenset(item.body_ids)
        fn = w.normal_force(place, 0, ball)
        assert fn == pytest.approx((p.mass_kg + SLIDER_MASS) * G, rel=1e-4)
        assert fn == sum(c.normal_force_n for c in w.contacts(place) if c.link_a == 0 and c.body_b in ball)
        assert w.normal_force(place, 0, frozenset()) == 0
        assert w.normal_force(place, 1, ball) == 0  # a wall
        assert w.normal_force(w.static_body_ids[0], 0, ball) == 0  # the pick box
