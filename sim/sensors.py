"""Sensors: pybullet state -> the :class:`sdh_control.measurement.Measurement` a real SDH
driver would deliver (joint encoders, the arm's carriage position, four tactile pads).

pybullet reports one contact point per finger-item pair; :mod:`sim.pad_synthesis` spreads it
over the taxels as a contact patch sized by the penetration and the item's radius. Contacts
that are not on a pad face (phalanx sides, fingertips, the back) are felt by no pad but are
kept as ground truth (:class:`TrueContact`) for the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from sdh_control.measurement import Measurement
from sdh_control.model import PAD_FRAMES
from sdh_control.tactile import DISTAL_PAD, PROXIMAL_PAD, PadGeometry, PadReading, read_pad
from sim.pad_synthesis import SensorNoise, synthesise_patch
from sim.world import World

__all__ = ["TrueContact", "PadSensors", "PAD_GEOMETRY"]

#: taxel grids of the pads, by pad frame name
PAD_GEOMETRY: dict[str, PadGeometry] = {
    pad: (DISTAL_PAD if "distal" in pad else PROXIMAL_PAD) for pad in PAD_FRAMES
}

_MIN_NORMAL_ALIGNMENT = 0.7  # cos 45 deg: a contact whose normal is further off is not on the face


@dataclass(frozen=True)
class TrueContact:
    """A gripper contact as the simulator knows it (ground truth, for metrics and tests).

    Attributes
    ----------
    phalanx: gripper link name (e.g. ``f1_distal_link``).
    pad: pad frame name when the contact lies on the pad face, else None.
    u_m, v_m: pad coordinates of the contact point [m] (NaN when not on a pad face).
    normal_force_n: normal force [N]; penetration_m: penetration depth [m].
    body_id, link: the item part touched; radius_m: its sphere radius [m].
    point: world contact point on the gripper [m] (3,); normal: from item to gripper (3,).
    """

    phalanx: str
    pad: str | None
    u_m: float
    v_m: float
    normal_force_n: float
    penetration_m: float
    body_id: int
    link: int
    radius_m: float
    point: np.ndarray
    normal: np.ndarray
    friction_n: np.ndarray


class PadSensors:
    """Virtual tactile pads and joint sensors of one world.

    Parameters
    ----------
    world: the physics world.
    radius_of: callable ``(body_id, link) -> radius [m]`` of the touched sphere (0 when the
        body is not a sphere, e.g. a box wall: then a point-size patch is used).
    noise: optional sensor noise; rng: its generator (seeded, for determinism).
    """

    def __init__(self, world: World, radius_of, noise: SensorNoise | None = None, rng: np.random.Generator | None = None) -> None:
        self.world = world
        self.radius_of = radius_of
        self.noise = noise
        self.rng = rng
        self._pad_link = {pad: world.gripper.link[pad] for pad in PAD_FRAMES}
        self._phalanx_pad = {pad.replace("_pad", "_link"): pad for pad in PAD_FRAMES}
        self._pressure = {pad: np.zeros(PAD_GEOMETRY[pad].shape) for pad in PAD_FRAMES}
        self._scratch = {pad: np.zeros(PAD_GEOMETRY[pad].shape) for pad in PAD_FRAMES}
        self._pad_links = [self._pad_link[pad] for pad in PAD_FRAMES]
        self._empty = read_pad(DISTAL_PAD, np.zeros(DISTAL_PAD.shape))

    def pad_frames(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World position and rotation of each pad frame, from pybullet (one batched query)."""
        world = self.world
        states = pb.getLinkStates(
            world.gripper.body_id, self._pad_links, computeForwardKinematics=1, physicsClientId=world.cid
        )
        return {
            pad: (np.asarray(st[4]), np.asarray(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3))
            for pad, st in zip(PAD_FRAMES, states)
        }

    def true_contacts(self, frames: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> list[TrueContact]:
        """Every gripper contact with positive normal force, with pad coordinates."""
        world = self.world
        frames = self.pad_frames() if frames is None else frames
        out: list[TrueContact] = []
        for c in world.gripper_contacts():
            if c.normal_force_n <= 0.0 or c.body_b in world.static_body_ids:
                continue
            phalanx = world.link_to_phalanx.get(c.link_a)
            if phalanx is None:
                continue
            pad = self._phalanx_pad[phalanx]
            origin, rot = frames[pad]
            local = rot.T @ (c.position_on_a - origin)
            on_face = float(-c.normal_on_b @ rot[:, 0]) >= _MIN_NORMAL_ALIGNMENT
            out.append(
                TrueContact(
                    phalanx=phalanx,
                    pad=pad if on_face else None,
                    u_m=float(local[1]) if on_face else float("nan"),
                    v_m=float(local[2]) if on_face else float("nan"),
                    normal_force_n=c.normal_force_n,
                    penetration_m=c.penetration_m,
                    body_id=c.body_b,
                    link=c.link_b,
                    radius_m=float(self.radius_of(c.body_b, c.link_b)),
                    point=c.position_on_a,
                    normal=c.normal_on_b,
                    friction_n=c.tangential_force,
                )
            )
        return out

    def pad_readings(self, contacts: list[TrueContact]) -> tuple[PadReading, ...]:
        """Synthesised taxel pressures of each pad, reduced to readings (PAD_FRAMES order)."""
        readings = []
        for pad in PAD_FRAMES:
            mine = [c for c in contacts if c.pad == pad]
            if not mine and self.noise is None:
                readings.append(self._empty)  # nothing touches this pad: a zero frame
                continue
            geom = PAD_GEOMETRY[pad]
            p = self._pressure[pad]
            p.fill(0.0)
            for c in mine:
                radius = c.radius_m if c.radius_m > 0 else geom.pitch_m
                synthesise_patch(
                    geom, c.u_m, c.v_m, c.normal_force_n, max(c.penetration_m, 1e-9), radius,
                    out=self._scratch[pad],
                )
                p += self._scratch[pad]
            if self.noise is not None:
                self.noise.apply(p, self.rng)  # in place
            readings.append(read_pad(geom, p))
        return tuple(readings)

    def measure(self) -> tuple[Measurement, list[TrueContact]]:
        """One sample of every sensor, and the ground-truth contacts behind it."""
        q, v = self.world.gripper_joint_states()
        contacts = self.true_contacts()
        meas = Measurement(time_s=self.world.time_s, q=q, v=v, pads=self.pad_readings(contacts))
        return meas, contacts
