"""Tests for sim.physics.sensors: pybullet contacts -> pad coordinates -> synthesised taxel
pressures -> PadReading, against pybullet's own contact (TrueContact).

Set-ups: a ball held in the air between the two vertical distal pads (stiff joint PD around
the configuration pressing each pad ``fn / k`` into the ball, gravity compensation and the
feed-forward ``J^T f``); and a ball on the pick box floor lightly squeezed (too lightly to
lift it) while the palm rises slowly, so the pads slide along the ball.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles import point_jacobian

from sdh_control.measurement import Measurement
from sdh_control.model import PAD_FRAMES, HandModel, PadPoint
from sdh_control.tactile import DISTAL_PAD
from sim.physics.builders import build_product
from sim.physics.friction import FrictionSwitch
from sim.physics.pad_synthesis import SensorNoise
from sim.physics.products import get_product
from sim.physics.sensors import PadSensors
from sim.physics.world import World

G = 9.81
A, B, C, E = 0.02858, 0.098, 0.0865, 0.01283  # SPEC section 3 [m]
PAD_START = 0.005  # distal pad frame origin below the distal joint [m]
QUARTER_TAXEL = 0.25 * DISTAL_PAD.pitch_m  # 0.85 mm
MODEL = HandModel()
FI = MODEL.finger_idx


class Pinch:
    """Both distal pads vertical on a ball's equator, ``d`` [m] below the distal joints,
    pressing ``fn`` [N] each; ``lift`` [N] per pad is the feed-forward upward friction."""

    def __init__(self, product_id: str, fn: float, z_ball: float, d: float, lift: float, **sensor_kw) -> None:
        p = get_product(product_id)
        self.product, self.fn, self.d, self.lift = p, fn, d, lift
        th = math.asin((A - E - p.radius_m + fn / p.stiffness_n_per_m) / C)
        self.q_ref = np.array([th, -th, th, -th])
        self.palm0 = (0.0, z_ball + d + B + C * math.cos(th))
        self.world = World(carriage_start=self.palm0, finger_start=tuple(self.q_ref))
        self.item = build_product(self.world, p, (0.0, z_ball))
        self.sensors = PadSensors(self.world, self.item.radius_of, **sensor_kw)
        self.friction = FrictionSwitch(self.world, self.item.item_lateral)

    def step(self, palm=None, palm_vel=(0.0, 0.0)):
        w = self.world
        meas, contacts, phalanx_states = self.sensors.measure()
        self.friction.update(contacts, phalanx_states)
        q, v = meas.q, meas.v
        MODEL.update(q, v)
        tau = MODEL.gravity(q)[FI] + 20.0 * (self.q_ref - q[FI]) - 0.06 * v[FI]
        for finger, sign in ((1, 1.0), (2, -1.0)):
            pad = f"f{finger}_distal_pad"
            jac = point_jacobian(MODEL, pad, MODEL.pad_point_world(PadPoint(pad, self.d - PAD_START)))[:, FI]
            tau += jac.T @ np.array([sign * self.fn, 0.0, self.lift])
        w.set_carriage(self.palm0 if palm is None else palm, palm_vel)
        w.set_finger_torques(tau)
        w.step()
        return meas, contacts


def _pinch_in_air(product_id: str, d: float, fn: float = 2.0, steps: int = 200, **kw):
    p = get_product(product_id)
    h = Pinch(product_id, fn, 0.25, d, 0.5 * (p.mass_kg + 1e-4) * G, **kw)
    for _ in range(steps):
        h.step()
    return h


@pytest.mark.parametrize("d", [0.022, 0.02628, 0.045])
@pytest.mark.parametrize("product_id", ["orange", "nominal_ball", "teddy_bear", "high_stiffness_ball"])
def test_pad_force_and_cop_match_the_contact(product_id, d):
    """Held ball: each distal pad's synthesised force equals pybullet's normal force within
    2 % (measured: equal to 1e-14, force conservation); its COP lies within a quarter taxel
    (0.85 mm) of the contact point's pad coordinates (measured 0.04 mm, 0.35 mm at u = 40 mm
    where the patch reaches the pad's end); the proximal pads feel nothing."""
    h = _pinch_in_air(product_id, d)
    try:
        meas, contacts, _states = h.sensors.measure()
        assert isinstance(meas, Measurement)
        assert meas.time_s == h.world.time_s
        q, v = h.world.gripper_joint_states()
        assert np.array_equal(meas.q, q) and np.array_equal(meas.v, v)
        by_pad = {c.pad: c for c in contacts}
        assert sorted(by_pad) == ["f1_distal_pad", "f2_distal_pad"]
        for pad, reading in zip(PAD_FRAMES, meas.pads):
            if "proximal" in pad:
                assert reading.force_n == 0.0 and not reading.in_contact
                continue
            c = by_pad[pad]
            assert c.u_m == pytest.approx(d - PAD_START, abs=2e-4)  # where the ball was put
            assert c.v_m == pytest.approx(DISTAL_PAD.width_m / 2, abs=1e-6)  # the plane y = 0
            assert c.normal_force_n == pytest.approx(2.0, rel=0.02)
            assert c.radius_m == h.product.radius_m
            assert reading.in_contact
            assert reading.force_n == pytest.approx(c.normal_force_n, rel=0.02)
            assert abs(reading.cop_m[0] - c.u_m) < QUARTER_TAXEL
            assert abs(reading.cop_m[1] - c.v_m) < QUARTER_TAXEL
    finally:
        h.world.close()


@pytest.fixture(scope="module")
def slide():
    """Ball on the floor, 0.8 N per pad (2 x 0.8 x mu 1.0 < m g: it cannot be lifted), the
    palm rising at 20 mm/s for 0.8 s after 0.1 s: the pads slide 16 mm along the ball."""
    p = get_product("nominal_ball")
    z_ball = p.radius_m - p.mass_kg * G / p.stiffness_n_per_m
    h = Pinch("nominal_ball", 0.8, z_ball, 0.02628, 0.0)
    speed, t_start = 0.020, 0.1
    rows = []
    try:
        while h.world.time_s < 0.9:
            t = h.world.time_s
            palm = (0.0, h.palm0[1] + speed * max(0.0, t - t_start))
            meas, contacts = h.step(palm, (0.0, speed if t >= t_start else 0.0))
            if h.world.steps == 1:
                continue  # pybullet has found no contacts before its first step
            (c,) = [c for c in contacts if c.pad == "f1_distal_pad"]
            reading = meas.pad("f1_distal_pad")
            rows.append((t, meas.q[1], h.item.grip_centre(h.world)[2], reading.cop_m[0],
                         reading.cop_m[1], c.u_m, c.v_m, reading.force_n, c.normal_force_n,
                         h.friction.kinetic["f1_distal_link"]))
        return np.array(rows)
    finally:
        h.world.close()


def test_cop_follows_sliding_contact(slide):
    """While the pads slide along the ball, the COP's change along the pad equals the ball's
    displacement relative to the palm within 1 mm (measured 0.12 mm over 16 mm), the COP
    stays within a quarter taxel of the contact point (measured 0.09 mm), and the pad force
    equals pybullet's normal force within 2 %."""
    t, palm_z, ball_z, cop_u, cop_v, u, v, force, normal, kinetic = slide.T
    rel = (ball_z - palm_z) - (ball_z[0] - palm_z[0])
    du = cop_u - cop_u[0]
    assert du[-1] > 0.015  # it really slid (towards the fingertip: u grows)
    assert abs(ball_z[-1] - ball_z[0]) < 5e-4  # the ball stayed on the floor
    assert kinetic[-1] == 1.0  # the phalanx is sliding, kinetic
    np.testing.assert_allclose(du, -rel, atol=1e-3)
    assert np.max(np.abs(cop_u - u)) < QUARTER_TAXEL
    assert np.max(np.abs(cop_v - v)) < QUARTER_TAXEL
    np.testing.assert_allclose(force, normal, rtol=0.02)


def test_noisy_pads_are_seeded_and_deterministic():
    """With sensor noise from a seeded generator, two identical worlds read identical pads,
    and the noise is really there (the force differs from the noiseless one)."""
    noise = SensorNoise(std_pa=200.0)
    forces = []
    for seed in (7, 7):
        h = _pinch_in_air("nominal_ball", 0.02628, steps=20, noise=noise, rng=np.random.default_rng(seed))
        try:
            meas, contacts, _states = h.sensors.measure()
            forces.append([r.force_n for r in meas.pads])
            clean = {c.pad: c.normal_force_n for c in contacts}
        finally:
            h.world.close()
    assert forces[0] == forces[1]
    assert forces[0][1] != clean["f1_distal_pad"]
