"""Tests for sim.builders: the inventory's products as pybullet bodies.

The pendulum swings with the physical-pendulum period; the net carries the whole 0.250 kg,
keeps every orange inside while shaken at +-3 m/s^2 and its links stay stiff. Items are held
fixed by pybullet position control of their planar joints (0, 1), which the per-step torques
of ``Item.apply_internal_forces`` add to.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as pb
import pytest
from matplotlib.path import Path as MplPath

from sdh_control.trajectory import Shake
from sim.builders import Item, build_product, rest_centre_height
from sim.products import BallProduct, NetProduct, PendulumProduct, get_product
from sim.world import World

G = 9.81


def _hold(world: World, item: Item, pos=(0.0, 0.0), vel=(0.0, 0.0)) -> None:
    """Hold the gripped body's centre at ``origin + pos`` [m] moving at ``vel`` [m/s]."""
    b = item.grip
    pb.setJointMotorControlArray(
        b.body_id, list(b.planar_joints[:2]), pb.POSITION_CONTROL,
        targetPositions=[pos[0] - b.origin[0], pos[1] - b.origin[2]],
        targetVelocities=list(vel), forces=[1000.0, 1000.0], physicsClientId=world.cid,
    )


@pytest.fixture
def world():
    with World(carriage_start=(0.0, 0.9)) as w:
        yield w


# ------------------------------------------------------------------ layout


def test_ball_built_where_asked(world):
    p = get_product("orange")
    item = build_product(world, p, (0.3, 0.2))
    assert isinstance(item.product, BallProduct) and len(item.bodies) == 1
    np.testing.assert_allclose(item.grip_centre(world), [0.3, 0.0, 0.2], atol=1e-12)
    assert item.grip.masses_kg == (p.mass_kg,) and item.grip.radii_m == (p.radius_m,)
    assert item.item_lateral == 1.0
    assert item.radius_of(item.grip.body_id, item.grip.main_link) == p.radius_m
    assert item.radius_of(world.gripper.body_id, 0) == 0.0
    assert rest_centre_height(p) == p.radius_m


def test_pendulum_layout_and_inertia(world):
    """Lower ball 0.140 m below the upper one; both spheres' inertia 2/5 m r^2 (what the
    period formula assumes); the resting pendulum's lower ball touches the floor."""
    p = get_product("pendulum")
    assert isinstance(p, PendulumProduct)
    item = build_product(world, p, (0.2, rest_centre_height(p)))
    pos = item.positions(world)
    np.testing.assert_allclose(pos[1] - pos[0], [0.0, 0.0, -0.140], atol=1e-12)
    assert pos[1, 2] - p.hanging_ball.radius_m == pytest.approx(0.0, abs=1e-12)
    assert item.grip.total_mass_kg == pytest.approx(0.250, abs=1e-12)
    for link, ball in zip(item.grip.shape_links, p.bodies()):
        info = pb.getDynamicsInfo(item.grip.body_id, link, physicsClientId=world.cid)
        assert info[0] == ball.mass_kg
        np.testing.assert_allclose(info[2], [0.4 * ball.mass_kg * ball.radius_m**2] * 3, rtol=1e-9)
    assert item.grip.extra_joints == (3,)


def test_pendulum_small_swing_period(world):
    """Upper ball held fixed, lower ball released at 0.05 rad: the period matches
    2 pi sqrt((I_c + m L^2) / (m g L)), I_c = 2/5 m r^2, within 5 % (measured 0.016 %, the
    finite-amplitude correction theta0^2/16 = 0.016 %)."""
    p = get_product("pendulum")
    item = build_product(world, p, (0.5, 0.5))
    pb.resetJointState(item.grip.body_id, 3, 0.05, 0.0, physicsClientId=world.cid)
    _hold(world, item, (0.5, 0.5))
    dt = world.config.dt_s
    xs = []
    for _ in range(int(1.7 / dt)):
        item.apply_internal_forces(world)  # no links: a no-op, as in the scenario loop
        world.step()
        pos = item.positions(world)
        xs.append(pos[1, 0] - pos[0, 0])
    x = np.array(xs)
    t = dt * np.arange(1, len(x) + 1)
    i = np.nonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)[0]
    crossings = t[i] - x[i] * dt / (x[i + 1] - x[i])
    assert len(crossings) >= 4
    period = 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    m, r, length = p.hanging_ball.mass_kg, p.hanging_ball.radius_m, 0.140
    theory = 2 * math.pi * math.sqrt((0.4 * m * r * r + m * length**2) / (m * G * length))
    assert period == pytest.approx(theory, rel=0.05)
    np.testing.assert_allclose(item.grip_centre(world), [0.5, 0.0, 0.5], atol=1e-6)


def test_simplified_net_builds_with_quarter_kilo(world):
    p = get_product("simplified_net")
    item = build_product(world, p, (0.3, 0.4))
    assert len(item.grip.masses_kg) == 7
    assert sum(b.total_mass_kg for b in item.bodies) == pytest.approx(0.250, abs=1e-9)
    pos = item.positions(world)
    lengths = sorted(np.round(np.hypot(*(pos[1:] - pos[0])[:, [0, 2]].T), 9))
    assert lengths == pytest.approx([0.128, 0.128, 0.128, 0.128, 0.214, 0.214], abs=1e-9)


def test_net_built_as_laid_out(world):
    """Net: 11 oranges + 20 nodes, total 0.250 kg within 1e-9; spheres at the product's
    layout; 20 loop links and 2 ties, all at rest length (stretch 0 to 1e-12)."""
    p = get_product("net_with_oranges")
    assert isinstance(p, NetProduct)
    item = build_product(world, p, (0.5, 0.5))
    geom = p.geometry()
    assert len(item.bodies) == p.orange_count + p.node_count == 31
    assert sum(b.total_mass_kg for b in item.bodies) == pytest.approx(0.250, abs=1e-9)
    layout = np.vstack([geom.orange_centres_m, geom.node_centres_m]) + [0.5, 0.5]
    np.testing.assert_allclose(item.positions(world)[:, [0, 2]], layout, atol=1e-12)
    assert len(item.links.rest_m) == 22
    np.testing.assert_allclose(item.link_stretch(world), 0.0, atol=1e-12)
    assert item.item_lateral == pytest.approx(math.sqrt(0.30), rel=1e-12)


# ------------------------------------------------------------------ the shaken net


def _shake_net(product: NetProduct) -> dict:
    """Hang the net from its held orange 0.5 s, then shake the orange along the path's
    largest-acceleration direction (0.48, 0.66) at +-3 m/s^2, two 0.4 s cycles."""
    with World(carriage_start=(0.0, 0.9)) as w:
        x0, z0 = 0.5, 0.5
        item = build_product(w, product, (x0, z0))
        shake = Shake((x0, z0), (0.48, 0.66), 3.0, period_s=0.4, n_cycles=2, t0=0.5)
        n_or = product.orange_count
        outside = []
        margin = math.inf
        stretch_settle = stretch_shake = 0.0
        while w.time_s < shake.t_end:
            pos, vel, _ = shake.sample(w.time_s)
            _hold(w, item, pos, vel)
            item.apply_internal_forces(w)
            w.step()
            s = float(item.link_stretch(w).max())
            if w.time_s <= shake.t0:
                stretch_settle = max(stretch_settle, s)
            else:
                stretch_shake = max(stretch_shake, s)
            if w.steps % 5 == 0:
                xz = item.positions(w)[:, [0, 2]]
                net = xz[n_or:]  # node k is linked to node k + 1: the loop in order
                inside = MplPath(net).contains_points(xz[1:n_or])
                outside.extend(np.nonzero(~inside)[0] + 1)
                margin = min(margin, _distance_to_polygon(xz[1:n_or], net).min())
        held_at = item.grip_centre(w)
        return dict(outside=sorted(set(outside)), margin=margin, stretch_settle=stretch_settle,
                    stretch_shake=stretch_shake, stretch_tracked=item.max_link_stretch_m,
                    y=np.abs(item.positions(w)[:, 1]).max(), held_error=held_at - [x0, 0.0, z0])


def _distance_to_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((points[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None, :] - closest, axis=-1).min(axis=1)


def _check_shaken_net(out: dict) -> None:
    assert out["outside"] == []  # no orange left the net
    assert out["margin"] > 0.030  # centres stay >= 30 mm inside the node polygon
    assert max(out["stretch_settle"], out["stretch_shake"]) < 5e-3
    assert out["stretch_tracked"] == pytest.approx(max(out["stretch_settle"], out["stretch_shake"]))
    assert out["y"] < 1e-9
    np.testing.assert_allclose(out["held_error"], 0.0, atol=1e-4)


def test_shipped_net_survives_shake():
    """The shipped net, hung and shaken: all oranges inside, link stretch < 5 mm."""
    _check_shaken_net(_shake_net(get_product("net_with_oranges")))


def test_net_with_stable_link_damping_survives_shake():
    """The net with link damping 0.25 N s/m (4 k dt^2/m + 8 c dt/m = 2.8 < 4), hung from the
    held orange and shaken at +-3 m/s^2: no orange leaves the net (centres >= 30 mm inside the
    node polygon; measured 40 mm, an orange resting between two nodes is 41.6 mm in), the
    largest link stretch stays < 5 mm (measured 2.3 mm, when the bag first drops into the
    net; 0.25 * 12.81 / 2500 = 1.3 mm static for the whole load on one link), all in-plane."""
    p = get_product("net_with_oranges")
    p = dataclasses.replace(p, package=dataclasses.replace(p.package, link_damping_n_s_per_m=0.25))
    _check_shaken_net(_shake_net(p))


def test_build_rejects_unknown_product(world):
    with pytest.raises(TypeError, match="cannot build"):
        build_product(world, object(), (0.0, 0.1))  # type: ignore[arg-type]
