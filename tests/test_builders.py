"""Tests for sim.physics.builders: the inventory's products as pybullet bodies.

The pendulum swings with the physical-pendulum period; the net carries the whole 0.250 kg,
keeps every orange inside while shaken at +-3 m/s^2 at 0.5 ms and 1 ms, and its links stay
stiff; the links' linearly implicit law applies the spring-damper force of the end-of-step
state. Items are held fixed by pybullet position control of their planar joints (0, 1), which
the per-step torques of ``Item.apply_internal_forces`` add to.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from matplotlib.path import Path as MplPath

import sim.physics.builders as B
from sdh_control.pick_path import Shake
from sim.physics.builders import Item, build_product, rest_centre_height
from sim.physics.net_links import NetLinks
from sim.physics.products import BallProduct, NetProduct, PendulumProduct, get_product
from sim.physics.world import World
from sim.physics.world_config import WorldConfig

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


# ------------------------------------------------------------------ the link law


def _two_node_item(world: World, k: float, c: float, m_kg: float, s0: float, vertical: bool = False,
                   predict: bool = True) -> Item:
    """Two spheres of ``m_kg`` joined by one link of rest 0.05 m, stretched by ``s0`` [m]:
    along x at z = 1 m (clear of everything), or hanging below the first (``vertical``)."""
    rest = 0.05
    ends = [(0.5, 0.0, 1.0), (0.5 + rest + s0, 0.0, 1.0)] if not vertical else [(0.5, 0.0, 1.0), (0.5, 0.0, 1.0 - rest - s0)]
    bodies = [world.add_planar_spheres(o, (0.01,), (m_kg,), 5000.0, 50.0, 1.0) for o in ends]
    inv = np.array([B._planar_inverse_masses(world, b) for b in bodies])
    links = NetLinks(
        bodies=tuple(bodies),
        origin_xz=np.array([[o[0], o[2]] for o in ends]), a=np.array([0]), b=np.array([1]),
        rest_m=np.array([rest]), k_n_per_m=k, d_n_s_per_m=c, dt_s=world.config.dt_s,
        inv_mass_x=inv[:, 0].copy(), inv_mass_z=inv[:, 1].copy(), predict_other_forces=predict,
    )
    return Item(get_product("orange"), bodies, item_lateral=1.0, links=links)


@pytest.mark.parametrize("dt", [0.0005, 0.001])
@pytest.mark.parametrize("predict", [True, False])
def test_link_tension_is_the_end_of_step_spring_damper_force(dt, predict):
    """Two free 1.25 g nodes (no gravity), one link (the net's k 2500 N/m, c 0.25 N s/m)
    stretched 1 mm along x:

    - every applied tension equals ``k s + c ds/dt`` measured *after* the step it acts in
      (backward Euler; the explicit law used the state before it), to 1e-9 of k s0
      (measured 2e-13);
    - the stretch follows the scheme's recurrence ``T_n = (k s_n + a r_n) / (1 + a dt w)``,
      ``r_n+1 = r_n - dt w T_n``, ``s_n+1 = s_n + dt r_n+1`` (``a = k dt + c``,
      ``w = 2 / m_x``, ``m_x`` = sphere plus both sliders = 1.45 g, pybullet's planar inertia
      along x) to 1e-9 of s0; the pair's momentum stays 0 to 1e-12 N s;
    - so the 296 Hz link mode, which neither step resolves, is damped numerically: after 10 ms
      |s| < 1e-3 s0 (measured 4e-4 at 0.5 ms, 7e-5 at 1 ms; the physical damping alone,
      ratio 0.093, would leave 0.18 s0).

    With ``predict`` (the other forces predicted from the last step) the numbers are the same:
    there are no other forces."""
    k, c, m, s0 = 2500.0, 0.25, 0.00125, 0.001
    with World(WorldConfig(dt_s=dt, gravity_m_s2=0.0), carriage_start=(0.0, 0.3)) as w:
        item = _two_node_item(w, k, c, m, s0, predict=predict)
        np.testing.assert_allclose(1.0 / item.links.inv_mass_x, m + 2e-4, rtol=1e-12)
        np.testing.assert_allclose(1.0 / item.links.inv_mass_z, m + 1e-4, rtol=1e-12)
        alpha, inv_w = k * dt + c, 2.0 / (m + 2e-4)
        s_th, r_th = s0, 0.0
        errors, deviation, momentum, stretch = [], [], [], []
        for _ in range(int(0.05 / dt)):
            item.apply_internal_forces(w)
            tension = float(item.link_tensions_n[0])
            w.step()
            st = w.planar_states(item.bodies)
            s = float(item.link_stretch(w)[0])
            errors.append(tension - (k * s + c * (st[1, 2] - st[0, 2])))
            t_th = (k * s_th + alpha * r_th) / (1.0 + alpha * dt * inv_w)
            r_th -= dt * inv_w * t_th
            s_th += dt * r_th
            deviation.append(s - s_th)
            momentum.append((st[0, 2] + st[1, 2]) * (m + 2e-4))
            stretch.append(abs(s))
        assert np.abs(errors).max() < 1e-9 * k * s0
        assert np.abs(deviation).max() < 1e-9 * s0
        assert np.abs(momentum).max() < 1e-12
        assert max(stretch[int(round(0.01 / dt)):]) < 1e-3 * s0


@pytest.mark.parametrize("dt", [0.0005, 0.001])
def test_hanging_link_stretches_by_weight_over_k(dt):
    """A 20 g sphere hanging by one link (k 2500 N/m, c 0.25 N s/m) from a held one: at rest
    after 1 s, stretch = m_z g / k with m_z = sphere + z slider (the mass gravity pulls on the
    z joint), to 1e-6 relative (the law is exact at rest; measured 4e-13)."""
    k, c, m = 2500.0, 0.25, 0.020
    with World(WorldConfig(dt_s=dt), carriage_start=(0.0, 0.3)) as w:
        item = _two_node_item(w, k, c, m, 0.0, vertical=True)
        top = item.bodies[0]
        pb.setJointMotorControlArray(
            top.body_id, [0, 1], pb.POSITION_CONTROL, targetPositions=[0.0, 0.0],
            targetVelocities=[0.0, 0.0], forces=[1000.0, 1000.0], physicsClientId=w.cid,
        )
        for _ in range(int(1.0 / dt)):
            item.apply_internal_forces(w)
            w.step()
        m_z = 1.0 / item.links.inv_mass_z[1]
        assert m_z == pytest.approx(m + 1e-4, rel=1e-12)
        assert float(item.link_stretch(w)[0]) == pytest.approx(m_z * G / k, rel=1e-6)
        assert float(item.link_tensions_n[0]) == pytest.approx(m_z * G, rel=1e-6)


def test_net_step_limit_is_checked():
    """The links' transverse stiffness T / L stays explicit: the builder accepts a step while
    the lightest node (1.25 g) on the shortest link stands 4 x the product's weight
    (m L / dt^2 > 4 x 0.250 kg x g = 9.81 N): up to dt 2.45 ms. Measured: hung and shaken,
    the net is stable at 2 ms (peak stretch 3.3 mm) and no longer at 3 ms (13 mm) or 5 ms."""
    p = get_product("net_with_oranges")
    geom = p.geometry()
    shortest = min(geom.loop_rest_lengths_m.min(), geom.tie_rest_lengths_m.min())
    limit = math.sqrt(p.node.mass_kg * shortest / (B.LINK_TENSION_FACTOR * p.mass_kg * G))
    assert limit == pytest.approx(0.00245, abs=5e-5)
    with World(WorldConfig(dt_s=0.002), carriage_start=(0.0, 0.9)) as w:
        assert len(build_product(w, p, (0.5, 0.5)).links.rest_m) == 22
    with World(WorldConfig(dt_s=0.003), carriage_start=(0.0, 0.9)) as w:
        with pytest.raises(ValueError, match=r"dt_s <= 0\.0024"):
            build_product(w, p, (0.5, 0.5))


# ------------------------------------------------------------------ the shaken net


def _shake_net(product: NetProduct, dt_s: float = 0.0005, hang_s: float = 0.5, n_cycles: int = 2,
               after_s: float = 0.0) -> dict:
    """Hang the net from its held orange ``hang_s``, then shake the orange along the path's
    largest-acceleration direction (0.48, 0.66) at +-3 m/s^2, ``n_cycles`` 0.4 s cycles, then
    hold it still ``after_s``."""
    with World(WorldConfig(dt_s=dt_s), carriage_start=(0.0, 0.9)) as w:
        x0, z0 = 0.5, 0.5
        item = build_product(w, product, (x0, z0))
        shake = Shake((x0, z0), (0.48, 0.66), 3.0, period_s=0.4, n_cycles=n_cycles, t0=hang_s)
        n_or = product.orange_count
        outside = []
        margin = math.inf
        stretch_settle = stretch_shake = stretch_after = tension = 0.0
        while w.time_s < shake.t_end + after_s:
            pos, vel, _ = shake.sample(w.time_s)
            _hold(w, item, pos, vel)
            item.apply_internal_forces(w)
            tension = max(tension, float(np.abs(item.link_tensions_n).max()))
            w.step()
            s = float(item.link_stretch(w).max())
            if w.time_s <= shake.t0:
                stretch_settle = max(stretch_settle, s)
            elif w.time_s <= shake.t_end:
                stretch_shake = max(stretch_shake, s)
            else:
                stretch_after = max(stretch_after, s)
            if w.steps % 5 == 0:
                xz = item.positions(w)[:, [0, 2]]
                net = xz[n_or:]  # node k is linked to node k + 1: the loop in order
                inside = MplPath(net).contains_points(xz[1:n_or])
                outside.extend(np.nonzero(~inside)[0] + 1)
                margin = min(margin, _distance_to_polygon(xz[1:n_or], net).min())
        held_at = item.grip_centre(w)
        speed = np.abs(w.planar_states(item.bodies)[:, 2:]).max()
        return dict(outside=sorted(set(outside)), margin=margin, stretch_settle=stretch_settle,
                    stretch_shake=stretch_shake, stretch_after=stretch_after,
                    stretch_tracked=item.max_link_stretch_m, tension=tension, speed=speed,
                    mass=sum(b.total_mass_kg for b in item.bodies),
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
    assert max(out["stretch_settle"], out["stretch_shake"], out["stretch_after"]) < 3e-3
    assert out["stretch_tracked"] == pytest.approx(max(out["stretch_settle"], out["stretch_shake"], out["stretch_after"]))
    assert out["tension"] < B.LINK_TENSION_FACTOR * 0.250 * G  # what the builder's step check assumes
    assert out["mass"] == pytest.approx(0.250, abs=1e-9)
    assert out["y"] < 1e-9
    np.testing.assert_allclose(out["held_error"], 0.0, atol=1e-4)


def test_shipped_net_survives_shake():
    """The shipped net at the default 0.5 ms, hung 0.5 s and shaken two cycles: all oranges
    inside, link stretch < 3 mm (measured 2.26 mm, when the bag first drops into the net)."""
    _check_shaken_net(_shake_net(get_product("net_with_oranges")))


@pytest.mark.parametrize("dt", [0.0005, 0.001])
def test_net_stable_hanging_and_shaken_for_seconds(dt):
    """The shipped net (links k 2500 N/m, c 0.25 N s/m, linearly implicit) at 0.5 ms and at
    1 ms (where the explicit law diverged: 4 k dt^2 / m = 8 > 4), hung 2 s from the held
    orange, shaken at +-3 m/s^2 four 0.4 s cycles, held still 1 s: no orange leaves the net
    (centres >= 30 mm inside the node polygon; measured 40 mm, an orange resting between two
    nodes is 41.6 mm in); the largest stretch < 3 mm (measured 2.26 mm at both steps as the bag
    first drops in, against 2.32 mm for the explicit law converged at 0.1 ms; 0.25 x 12.81 /
    2500 = 1.3 mm static for the whole shaken load on one link) and < 2 mm while shaken and
    after (measured 1.36 / 1.08 mm at 0.5 ms, 1.32 / 0.98 mm at 1 ms); peak tension < 4 x the
    weight (measured 5.6 N = 2.3 x); no divergence: every body slower than 1 m/s at the end
    (measured 0.16 m/s, the bag still swinging); total mass 0.250 kg."""
    out = _shake_net(get_product("net_with_oranges"), dt_s=dt, hang_s=2.0, n_cycles=4, after_s=1.0)
    _check_shaken_net(out)
    assert out["stretch_settle"] == pytest.approx(2.26e-3, abs=0.2e-3)
    assert max(out["stretch_shake"], out["stretch_after"]) < 2e-3
    assert out["speed"] < 1.0


def test_net_is_deterministic_at_1ms():
    """Two identical 0.3 s hangs at 1 ms give bit-identical sphere positions and tensions."""
    runs = []
    for _ in range(2):
        with World(WorldConfig(dt_s=0.001), carriage_start=(0.0, 0.9)) as w:
            item = build_product(w, get_product("net_with_oranges"), (0.5, 0.5))
            for _ in range(300):
                _hold(w, item, (0.5, 0.5))
                item.apply_internal_forces(w)
                w.step()
            runs.append((item.positions(w), item.link_tensions_n))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert np.abs(runs[0][1]).max() > 0.1  # the links carry the load


def test_build_rejects_unknown_product(world):
    with pytest.raises(TypeError, match="cannot build"):
        build_product(world, object(), (0.0, 0.1))  # type: ignore[arg-type]
