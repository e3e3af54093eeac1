"""Build the inventory's products in a :class:`sim.world.World`.

A built item is an :class:`Item`: its planar bodies, the body and link the fingers hold,
the friction bookkeeping, and (for nets) the spring-damper links that
:meth:`Item.apply_internal_forces` evaluates every step, vectorised over all links.

Friction: pybullet's pair coefficient is the product of both links' ``lateralFriction``.
Items carry ``item_lateral`` (1 for single items; ``sqrt(mu_item_item)`` for the oranges and
net nodes, so that orange-orange is 0.30); the gripper side is then set to
``mu / item_lateral`` by :class:`sim.friction.FrictionSwitch` so the gripper-item pair has the
product's mu. The orange-orange pair keeps its static 0.30: pybullet has no per-pair
coefficient, and the thesis' kinetic 0.33 differs by 10 % (docs/physics.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from sim.products import BallProduct, NetProduct, PendulumProduct, Product
from sim.world import PlanarBody, World

__all__ = ["Item", "build_product", "rest_centre_height"]


@dataclass
class _NetLinks:
    """Spring-damper links between planar bodies (indices into ``Item.bodies``)."""

    a: np.ndarray
    b: np.ndarray
    rest_m: np.ndarray
    k_n_per_m: float
    d_n_s_per_m: float
    forces: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.forces = np.zeros((int(max(self.a.max(), self.b.max())) + 1, 2))


@dataclass
class Item:
    """A product built in a world.

    Attributes
    ----------
    product: the product description (the *true* item; the controller never sees it).
    bodies: its planar bodies; ``bodies[0]`` holds the gripped sphere as its main link.
    item_lateral: the items' ``lateralFriction`` (see the module docstring).
    links: net spring-damper links, or None.
    """

    product: Product
    bodies: list[PlanarBody]
    item_lateral: float
    links: _NetLinks | None = None
    max_link_stretch_m: float = 0.0

    @property
    def grip(self) -> PlanarBody:
        """The body the fingers hold."""
        return self.bodies[0]

    @property
    def body_ids(self) -> tuple[int, ...]:
        return tuple(b.body_id for b in self.bodies)

    def radius_of(self, body_id: int, link: int) -> float:
        """Sphere radius of a (body, link) of this item [m] (0 if it is not one)."""
        for b in self.bodies:
            if b.body_id == body_id and link in b.shape_links:
                return b.radii_m[b.shape_links.index(link)]
        return 0.0

    def positions(self, world: World) -> np.ndarray:
        """World centres of every sphere of the item [m] (n, 3); row 0 is the gripped one."""
        return np.vstack([world.sphere_positions(b) for b in self.bodies])

    def grip_centre(self, world: World) -> np.ndarray:
        """World centre of the gripped sphere [m] (3,)."""
        return world.sphere_positions(self.grip)[0]

    def apply_internal_forces(self, world: World) -> None:
        """Net links: spring-damper forces along each link, applied for the next step."""
        if self.links is None:
            return
        lk = self.links
        states = [world.body_state(b) for b in self.bodies]
        pos = np.array([[b.origin[0] + s[0][0], b.origin[2] + s[0][1]] for b, s in zip(self.bodies, states)])
        vel = np.array([[s[1][0], s[1][1]] for s in states])
        d = pos[lk.b] - pos[lk.a]
        length = np.sqrt((d * d).sum(axis=1))
        unit = d / length[:, None]
        rate = ((vel[lk.b] - vel[lk.a]) * unit).sum(axis=1)
        tension = lk.k_n_per_m * (length - lk.rest_m) + lk.d_n_s_per_m * rate
        f = tension[:, None] * unit
        forces = lk.forces
        forces.fill(0.0)
        np.add.at(forces, lk.a, f)
        np.subtract.at(forces, lk.b, f)
        self.max_link_stretch_m = max(self.max_link_stretch_m, float((length - lk.rest_m).max()))
        for b, fv in zip(self.bodies, forces):
            world.apply_planar_force(b, fv[0], fv[1])

    def link_stretch(self, world: World) -> np.ndarray:
        """Current stretch of each net link [m] (empty for items without links)."""
        if self.links is None:
            return np.zeros(0)
        pos = self.positions(world)[:, [0, 2]]
        d = pos[self.links.b] - pos[self.links.a]
        return np.sqrt((d * d).sum(axis=1)) - self.links.rest_m


def rest_centre_height(product: Product, floor_z: float = 0.0) -> float:
    """Height of the gripped sphere's centre when the item rests on the floor [m]."""
    if isinstance(product, PendulumProduct):
        drops = _pendulum_drops(product)
        bodies = product.bodies()
        return floor_z + max(drops[i] + b.radius_m for i, b in enumerate(bodies))
    if isinstance(product, NetProduct):
        geom = product.geometry()
        lowest = min(
            geom.orange_centres_m[:, 1].min() - product.contents.radius_m,
            geom.node_centres_m[:, 1].min() - product.package.node_radius_m,
        )
        return floor_z - lowest
    return floor_z + product.grip_radius_m


def _pendulum_drops(product: PendulumProduct) -> list[float]:
    drops = [0.0] * len(product.bodies())
    for link in product.links():
        drops[link.child] = drops[link.parent] + link.length_m
    return drops


def build_product(world: World, product: Product, centre_xz: tuple[float, float]) -> Item:
    """Build ``product`` with its gripped sphere's centre at ``centre_xz`` [m]."""
    x0, z0 = centre_xz
    if isinstance(product, BallProduct):
        body = world.add_planar_spheres(
            (x0, 0.0, z0), (product.radius_m,), (product.mass_kg,),
            product.stiffness_n_per_m, product.damping_n_s_per_m, 1.0,
        )
        return Item(product, [body], item_lateral=1.0)
    if isinstance(product, PendulumProduct):
        bodies = product.bodies()
        hinges = tuple((lk.parent, lk.length_m) for lk in sorted(product.links(), key=lambda l: l.child))
        body = world.add_planar_spheres(
            (x0, 0.0, z0),
            tuple(b.radius_m for b in bodies),
            tuple(b.mass_kg for b in bodies),
            tuple(b.stiffness_n_per_m for b in bodies),
            tuple(b.damping_n_s_per_m for b in bodies),
            1.0,
            hinges=hinges,
        )
        return Item(product, [body], item_lateral=1.0)
    if isinstance(product, NetProduct):
        return _build_net(world, product, x0, z0)
    raise TypeError(f"cannot build product of type {type(product).__name__}")


def _stable_dt(k: float, c: float, m: float) -> float:
    """Largest step [s] with ``4 k dt^2 / m + 8 c dt / m < 4`` (explicit link forces)."""
    a, b = 4 * k / m, 8 * c / m
    return (-b + math.sqrt(b * b + 16 * a)) / (2 * a) * 0.999


def _build_net(world: World, product: NetProduct, x0: float, z0: float) -> Item:
    geom = product.geometry()
    lateral = math.sqrt(product.item_friction.mu_static)
    orange, node = product.orange, product.node
    bodies: list[PlanarBody] = []
    for c in geom.orange_centres_m:
        bodies.append(
            world.add_planar_spheres(
                (x0 + c[0], 0.0, z0 + c[1]), (orange.radius_m,), (orange.mass_kg,),
                orange.stiffness_n_per_m, orange.damping_n_s_per_m, lateral,
            )
        )
    n_oranges = len(bodies)
    for c in geom.node_centres_m:
        bodies.append(
            world.add_planar_spheres(
                (x0 + c[0], 0.0, z0 + c[1]), (node.radius_m,), (node.mass_kg,),
                node.stiffness_n_per_m, node.damping_n_s_per_m, lateral, rgba=(0.2, 0.6, 0.2, 1.0),
            )
        )
    loop = np.array(geom.loop_links) + n_oranges
    ties = np.array([[0, n + n_oranges] for n in geom.tie_nodes])
    a = np.concatenate([loop[:, 0], ties[:, 0]])
    b = np.concatenate([loop[:, 1], ties[:, 1]])
    rest = np.concatenate([geom.loop_rest_lengths_m, geom.tie_rest_lengths_m])
    k_link, c_link = product.package.link_stiffness_n_per_m, product.package.link_damping_n_s_per_m
    dt = world.config.dt_s
    margin = 4 * k_link * dt**2 / node.mass_kg + 8 * c_link * dt / node.mass_kg
    if margin >= 4.0:
        raise ValueError(
            f"product '{product.product_id}': net links (k {k_link:g} N/m, c {c_link:g} N s/m, node "
            f"{node.mass_kg * 1000:.2f} g) are unstable at dt_s = {dt:g} s; use dt_s <= "
            f"{_stable_dt(k_link, c_link, node.mass_kg):.5f} s"
        )
    links = _NetLinks(a, b, rest, k_link, c_link)
    # the tie links pass through the oranges' spheres: no collision between a tie's ends
    for i, j in ties:
        pb.setCollisionFilterPair(
            bodies[i].body_id, bodies[j].body_id, bodies[i].main_link, bodies[j].main_link, 0,
            physicsClientId=world.cid,
        )
    return Item(product, bodies, item_lateral=lateral, links=links)
