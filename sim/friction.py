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

import numpy as np
import pybullet as pb

from sdh_control.model import cross3
from sim.sensors import TrueContact
from sim.world import World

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
    :mod:`sim.builders`); model: the coefficients and thresholds.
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
    def _point_velocity(state: tuple, point: np.ndarray) -> np.ndarray:
        """Velocity of a material point from a link state (COM velocity and angular rate)."""
        return np.asarray(state[6]) + cross3(state[7], (point - np.asarray(state[0])).tolist())

    def update(self, contacts: list[TrueContact]) -> None:
        """Re-evaluate every phalanx from this step's contacts; switch where needed."""
        world = self.world
        speeds = {name: 0.0 for name in self.kinetic}
        if contacts:
            links = list(world.phalanx_links.values())
            finger_states = dict(zip(world.phalanx_links, pb.getLinkStates(
                world.gripper.body_id, links, computeLinkVelocity=1, physicsClientId=world.cid)))
            item_states: dict[tuple[int, int], tuple] = {}
        for c in contacts:
            key = (c.body_id, c.link)
            if key not in item_states:
                item_states[key] = pb.getLinkState(c.body_id, c.link, computeLinkVelocity=1, physicsClientId=world.cid)
            v_finger = self._point_velocity(finger_states[c.phalanx], c.point)
            v_item = self._point_velocity(item_states[key], c.point)
            rel = v_finger - v_item
            rel -= (rel @ c.normal) * c.normal
            speeds[c.phalanx] = max(speeds[c.phalanx], float(np.linalg.norm(rel)))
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
