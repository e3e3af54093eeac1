"""Static versus kinetic Coulomb friction between the gripper and the item (thesis eq. 5-2).

pybullet has one friction coefficient per pair (the product of both links'
``lateralFriction``). We emulate the thesis' velocity-dependent coefficient by switching each
phalanx link's ``lateralFriction`` between ``mu_static / item_lateral`` and
``mu_kinetic / item_lateral`` from the slip speed of its contacts, with hysteresis: a phalanx
turns kinetic when any of its contacts slides faster than ``v_kinetic_m_s`` and back to
static when all of them are slower than ``v_static_m_s``. The change acts from the next step
(measured: 2 us a call). The slip speed is the tangential relative velocity of the two
material points at the contact, from the bodies' link velocities (ground truth: this is the
physics, not the controller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as pb

from sim.physics.sensors import TrueContact
from sim.physics.world import World

__all__ = ["FrictionModel", "FrictionSwitch"]


@dataclass(frozen=True)
class FrictionModel:
    """Gripper-item friction with a static/kinetic switch.

    Attributes
    ----------
    mu_static, mu_kinetic: Coulomb coefficients [-] (thesis: rubber 1.0 / 0.8).
    v_kinetic_m_s: slip speed above which a contact turns kinetic [m/s] (2 mm/s).
    v_static_m_s: slip speed below which it sticks again [m/s] (0.5 mm/s).
    """

    mu_static: float = 1.0
    mu_kinetic: float = 0.8
    v_kinetic_m_s: float = 2e-3
    v_static_m_s: float = 5e-4

    def __post_init__(self) -> None:
        for name in ("mu_static", "mu_kinetic", "v_kinetic_m_s", "v_static_m_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if self.v_static_m_s >= self.v_kinetic_m_s:
            raise ValueError("v_static_m_s must be below v_kinetic_m_s (hysteresis)")


class FrictionSwitch:
    """Per-phalanx static/kinetic switching for one world and one item.

    Parameters
    ----------
    world: the physics world; item_lateral: the item's ``lateralFriction`` (see
    :mod:`sim.physics.builders`); model: the coefficients and thresholds.
    """

    def __init__(self, world: World, item_lateral: float, model: FrictionModel | None = None) -> None:
        self.world = world
        self.model = FrictionModel() if model is None else model
        self.item_lateral = float(item_lateral)
        self.kinetic = {name: False for name in world.phalanx_links}
        self.slip_speed = {name: 0.0 for name in world.phalanx_links}
        self.switches = 0
        for link in world.phalanx_links.values():
            world.set_link_friction(world.gripper.body_id, link, self.model.mu_static / self.item_lateral)

    @staticmethod
    def _point_velocity(state: tuple, point) -> tuple[float, float, float]:
        """Velocity of a material point from a pybullet link state (COM position and velocity,
        angular rate): ``v + w x (p - c)`` [m/s], in plain floats (3-vectors are too small for
        numpy to pay off)."""
        c, v, w = state[0], state[6], state[7]
        rx, ry, rz = point[0] - c[0], point[1] - c[1], point[2] - c[2]
        return (
            v[0] + w[1] * rz - w[2] * ry,
            v[1] + w[2] * rx - w[0] * rz,
            v[2] + w[0] * ry - w[1] * rx,
        )

    def update(self, contacts: list[TrueContact], phalanx_states: dict[str, tuple]) -> None:
        """Re-evaluate every phalanx from this step's contacts; switch where needed.

        ``phalanx_states``: this step's pybullet link state (with velocities and forward
        kinematics) of each phalanx or of a frame fixed to it, by phalanx link name (e.g.
        :attr:`sim.physics.sensors.SensorReadout.phalanx_states`). The item's link
        states are read without forward kinematics: their centres of mass, like the contact
        points, are those of the start of the last step (the lever arm of ``w x r`` is off by
        at most ``v dt``, 0.5 mm at 1 m/s and 0.5 ms); the velocities are current."""
        world = self.world
        cid = world.cid
        speeds = dict.fromkeys(self.kinetic, 0.0)
        if contacts:
            wanted: dict[int, list[int]] = {}
            for c in contacts:
                links = wanted.setdefault(c.body_id, [])
                if c.link not in links:
                    links.append(c.link)
            item_states = {
                (body, link): st
                for body, links in wanted.items()
                for link, st in zip(links, pb.getLinkStates(body, links, 1, 0, cid))
            }
        for c in contacts:
            p = c.point
            vf = self._point_velocity(phalanx_states[c.phalanx], p)
            vi = self._point_velocity(item_states[(c.body_id, c.link)], p)
            n = c.normal
            rx, ry, rz = vf[0] - vi[0], vf[1] - vi[1], vf[2] - vi[2]
            rn = rx * n[0] + ry * n[1] + rz * n[2]
            rx, ry, rz = rx - rn * n[0], ry - rn * n[1], rz - rn * n[2]
            speed = math.sqrt(rx * rx + ry * ry + rz * rz)
            if speed > speeds[c.phalanx]:
                speeds[c.phalanx] = speed
        m = self.model
        for name, speed in speeds.items():
            self.slip_speed[name] = speed
            kinetic = self.kinetic[name]
            if not kinetic and speed > m.v_kinetic_m_s:
                kinetic = True
            elif kinetic and speed < m.v_static_m_s:
                kinetic = False
            if kinetic != self.kinetic[name]:
                self.kinetic[name] = kinetic
                self.switches += 1
                mu = m.mu_kinetic if kinetic else m.mu_static
                world.set_link_friction(world.gripper.body_id, world.phalanx_links[name], mu / self.item_lateral)
