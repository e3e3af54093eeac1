"""Build the inventory's products in a :class:`sim.physics.world.World`.

A built item is an :class:`Item`: its planar bodies, the body and link the fingers hold,
the friction bookkeeping, and (for nets) the spring-damper links that
:meth:`Item.apply_internal_forces` evaluates every step, linearly implicitly (stable at 1 ms,
:class:`NetLinks`).

Friction: pybullet's pair coefficient is the product of both links' ``lateralFriction``.
Items carry ``item_lateral`` (1 for single items; ``sqrt(mu_item_item)`` for the oranges and
net nodes, so that orange-orange is 0.30); the gripper side is then set to
``mu / item_lateral`` by :class:`sim.physics.friction.FrictionSwitch` so the gripper-item pair has the
product's mu. The orange-orange pair keeps its static 0.30: pybullet has no per-pair
coefficient, and the thesis' kinetic 0.33 differs by 10 % (docs/physics.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pybullet as pb

from sim.physics.net_links import NetLinks
from sim.physics.planar_body import PlanarBody
from sim.physics.products import BallProduct, NetProduct, PendulumProduct, Product
from sim.physics.world import World
from sim.physics.world_config import WorldConfig

__all__ = ["Item", "ItemState", "build_product", "rest_centre_height"]


#: Worst link tension the builder requires the net to stand at its time step, as a multiple of
#: the product's weight (the whole load on one tie: 1 while hanging, 1.3 shaken at 3 m/s^2; the
#: rest is margin for the bag's drops into the net; see :func:`_check_link_step`).
LINK_TENSION_FACTOR = 4.0

_G = -WorldConfig.gravity_m_s2  # [m/s^2]


class ItemState(NamedTuple):
    """One read of an item's bodies at one physics state (:meth:`Item.read_state`), shared by
    everything that needs it within a tick (net links, monitor, recorder, ground truth).

    Attributes
    ----------
    physics_step: the world's ``physics_steps`` when it was read.
    positions: world centre of every sphere [m] (n, 3); row 0 is the gripped one.
    planar_rows: (x, z, vx, vz) of each single-sphere body's sliders [m, m/s], plain floats,
        in ``Item.bodies`` order (the bodies with hinged spheres left out).
    """

    physics_step: int
    positions: np.ndarray
    planar_rows: list[tuple[float, float, float, float]]


@dataclass
class Item:
    """A product built in a world.

    Attributes
    ----------
    product: the product description (the *true* item; the controller never sees it).
    bodies: its planar bodies; ``bodies[0]`` holds the gripped sphere as its main link.
    item_lateral: the items' ``lateralFriction`` (see the module docstring).
    links: net spring-damper links, or None.
    max_link_stretch_m: the largest link stretch seen by :meth:`apply_internal_forces` [m].
    """

    product: Product
    bodies: list[PlanarBody]
    item_lateral: float
    links: NetLinks | None = None
    max_link_stretch_m: float = 0.0
    #: ``physics_step`` of the state the links last solved (their integrator's memory), or None
    _links_step: int | None = field(default=None, init=False, repr=False)
    _radii: dict[tuple[int, int], float] = field(default_factory=dict, init=False, repr=False)
    _single: tuple[PlanarBody, ...] = field(default=(), init=False, repr=False)
    _linked_rows: tuple[int, ...] = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        self._single = tuple(b for b in self.bodies if len(b.shape_links) == 1)
        if self.links is not None:
            row = {id(b): i for i, b in enumerate(self._single)}
            if any(id(b) not in row for b in self.links.bodies):
                raise ValueError("net links must join single-sphere bodies of the item")
            self._linked_rows = tuple(row[id(b)] for b in self.links.bodies)

    @property
    def grip(self) -> PlanarBody:
        """The body the fingers hold."""
        return self.bodies[0]

    @property
    def body_ids(self) -> tuple[int, ...]:
        """The pybullet ids of the item's bodies."""
        return tuple(b.body_id for b in self.bodies)

    def radius_of(self, body_id: int, link: int) -> float:
        """Sphere radius of a (body, link) of this item [m] (0 if it is not one); looked up
        once per (body, link), then remembered (the sensors ask for every contact every step)."""
        key = (body_id, link)
        radius = self._radii.get(key)
        if radius is None:
            radius = 0.0
            for b in self.bodies:
                if b.body_id == body_id and link in b.shape_links:
                    radius = float(b.radii_m[b.shape_links.index(link)])
                    break
            self._radii[key] = radius
        return radius

    def read_state(self, world: World) -> ItemState:
        """Every body's state now: one ``getJointStates`` per single-sphere body, one
        ``getLinkStates`` per body with hinged spheres."""
        rows = world.planar_rows(self._single)
        return ItemState(world.physics_steps, world.sphere_positions_of(self.bodies, rows), rows)

    def positions(self, world: World) -> np.ndarray:
        """World centres of every sphere of the item now [m] (n, 3); row 0 is the gripped one."""
        return world.sphere_positions_of(self.bodies)

    def grip_centre(self, world: World) -> np.ndarray:
        """World centre of the gripped sphere now [m] (3,)."""
        return world.sphere_positions(self.grip)[0]

    def apply_internal_forces(self, world: World, state: ItemState | None = None) -> None:
        """Net links: the linearly implicit spring-damper tensions (:class:`NetLinks`) as
        forces on the linked bodies' planar chains, for the next step, from ``state`` (this
        physics state's :meth:`read_state`; the linked bodies are read when omitted). One
        force command per linked body (the oranges other than the gripped one have no links
        and are not touched). The links predict the other forces from their last solve when
        ``state`` is the physics step right after it."""
        lk = self.links
        if lk is None:
            return
        if state is None:
            step, rows = world.physics_steps, world.planar_rows(lk.bodies)
        else:
            step, every = state.physics_step, state.planar_rows
            rows = [every[i] for i in self._linked_rows]
        planar = np.array(rows)
        planar[:, :2] += lk.origin_xz
        top = lk.solve(planar, self._links_step is not None and step == self._links_step + 1)
        self._links_step = step
        if top > self.max_link_stretch_m:
            self.max_link_stretch_m = top
        world.apply_planar_forces(lk.bodies, lk.forces_n)

    @property
    def link_tensions_n(self) -> np.ndarray:
        """Tensions of the net links applied by the last :meth:`apply_internal_forces` [N]
        (empty for items without links)."""
        return np.zeros(0) if self.links is None else self.links.tension_n.copy()

    def link_stretch(self, world: World) -> np.ndarray:
        """Current stretch of each net link [m] (empty for items without links), from the
        planar joints."""
        lk = self.links
        if lk is None:
            return np.zeros(0)
        pos = world.planar_states(lk.bodies)[:, :2] + lk.origin_xz
        d = pos[lk.b] - pos[lk.a]
        return np.sqrt((d * d).sum(axis=1)) - lk.rest_m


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


def _check_link_step(product: NetProduct, dt: float) -> None:
    """The links' transverse (geometric) stiffness ``T / L`` is explicit: a node between two
    links under tension ``T`` is stable while ``4 (T / L) dt^2 / m < 4``, i.e.
    ``T < m L / dt^2``. Require that of ``LINK_TENSION_FACTOR`` times the product's weight
    on the lightest node and the shortest link (raises ``ValueError`` otherwise)."""
    geom = product.geometry()
    shortest = float(min(geom.loop_rest_lengths_m.min(), geom.tie_rest_lengths_m.min()))
    m = product.node.mass_kg
    need = LINK_TENSION_FACTOR * product.mass_kg * _G
    if m * shortest / dt**2 <= need:
        raise ValueError(
            f"product '{product.product_id}': net links (nodes {m * 1000:.2f} g, shortest link "
            f"{shortest * 1000:.1f} mm) cannot carry {LINK_TENSION_FACTOR:g} x its weight "
            f"({need:.2f} N) stably at dt_s = {dt:g} s; use dt_s <= {math.sqrt(m * shortest / need) * 0.999:.5f} s"
        )


def _planar_inverse_masses(world: World, body: PlanarBody) -> tuple[float, float]:
    """1 / inertia of a single-sphere planar chain along x (both sliders and the sphere move)
    and along z (the z slider and the sphere) [1/kg], from pybullet's own link masses."""
    mass = [pb.getDynamicsInfo(body.body_id, j, physicsClientId=world.cid)[0] for j in range(3)]
    return 1.0 / (mass[0] + mass[1] + mass[2]), 1.0 / (mass[1] + mass[2])


def _build_net(world: World, product: NetProduct, x0: float, z0: float) -> Item:
    dt = world.config.dt_s
    _check_link_step(product, dt)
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
    linked = np.unique(np.concatenate([a, b]))  # sorted: the gripped orange, then the nodes
    where = {int(i): j for j, i in enumerate(linked)}
    inv = np.array([_planar_inverse_masses(world, bodies[i]) for i in linked])
    links = NetLinks(
        bodies=tuple(bodies[i] for i in linked),
        origin_xz=np.array([[bodies[i].origin[0], bodies[i].origin[2]] for i in linked]),
        a=np.array([where[int(i)] for i in a]),
        b=np.array([where[int(i)] for i in b]),
        rest_m=rest,
        k_n_per_m=float(product.package.link_stiffness_n_per_m),
        d_n_s_per_m=float(product.package.link_damping_n_s_per_m),
        dt_s=float(dt),
        inv_mass_x=inv[:, 0].copy(),
        inv_mass_z=inv[:, 1].copy(),
    )
    # the tie links pass through the oranges' spheres: no collision between a tie's ends
    for i, j in ties:
        pb.setCollisionFilterPair(
            bodies[i].body_id, bodies[j].body_id, bodies[i].main_link, bodies[j].main_link, 0,
            physicsClientId=world.cid,
        )
    return Item(product, bodies, item_lateral=lateral, links=links)
