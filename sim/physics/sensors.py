"""Sensors: pybullet state -> the :class:`sdh_control.measurement.Measurement` a real SDH
driver would deliver (joint encoders, the arm's carriage position, four tactile pads).

pybullet reports one contact point per finger-item pair; :mod:`sim.physics.pad_synthesis` spreads it
over the taxels as a contact patch sized by the penetration and the item's radius. Contacts
that are not on a pad face (phalanx sides, fingertips, the back) are felt by no pad but are
kept as ground truth (:class:`TrueContact`) for the metrics.

:meth:`PadSensors.measure` returns a :class:`SensorReadout`: the measurement, the true
contacts behind it, and this step's link states of the phalanges (read once for the pads, and
what :class:`sim.physics.friction.FrictionSwitch` needs to know how fast each contact slides).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pybullet as pb

from sdh_control.measurement import Measurement
from sdh_control.model import PAD_FRAMES
from sdh_control.tactile import DEFAULT_CONTACT_THRESHOLD_N, DISTAL_PAD, PROXIMAL_PAD, PadGeometry, PadReading, read_pad
from sim.physics.pad_kernel import GL_NODES, GL_WEIGHTS, pads_frames_into
from sim.physics.pad_synthesis import MIN_PATCH_RADIUS_PITCHES, SensorNoise
from sim.physics.tactile_frames import TactileSystem
from sim.physics.world import World

__all__ = ["TrueContact", "SensorReadout", "PadSensors", "PAD_GEOMETRY"]

#: taxel grids of the pads, by pad frame name
PAD_GEOMETRY: dict[str, PadGeometry] = {
    pad: (DISTAL_PAD if "distal" in pad else PROXIMAL_PAD) for pad in PAD_FRAMES
}

_MIN_NORMAL_ALIGNMENT = 0.7  # cos 45 deg: a contact whose normal is further off is not on the face


class TrueContact(NamedTuple):
    """A gripper contact as the simulator knows it (ground truth, for metrics and tests).

    An immutable named tuple (built for every contact every step: a frozen dataclass's
    field-by-field ``__init__`` costs four times as much).

    Attributes
    ----------
    phalanx: gripper link name (e.g. ``f1_distal_link``).
    pad: pad frame name when the contact lies on the pad face, else None.
    u_m, v_m: pad coordinates of the contact point [m] (NaN when not on a pad face).
    normal_force_n: normal force [N]; penetration_m: penetration depth [m].
    body_id, link: the item part touched; radius_m: its sphere radius [m].
    point: world contact point on the gripper [m]; normal: unit normal from item to gripper;
    friction_n: friction force on the gripper [N] (world x, y, z each, plain floats: they are
    read component by component every step).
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
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    friction_n: tuple[float, float, float]


class SensorReadout(NamedTuple):
    """One step's sensor sample and the simulator's truth behind it.

    Attributes
    ----------
    measurement: what a real SDH driver would deliver.
    contacts: every gripper contact with positive normal force (ground truth).
    phalanx_states: this step's pybullet link state (with velocities and forward kinematics)
        of each phalanx's pad frame (a frame fixed to the phalanx), by phalanx link name.
    """

    measurement: Measurement
    contacts: list[TrueContact]
    phalanx_states: dict[str, tuple]


class PadSensors:
    """Virtual tactile pads and joint sensors of one world.

    Parameters
    ----------
    world: the physics world.
    radius_of: callable ``(body_id, link) -> radius [m]`` of the touched sphere (0 when the
        body is not a sphere, e.g. a box wall: then a point-size patch is used); asked for
        every contact every step (``Item.radius_of`` remembers its answers).
    noise: optional sensor noise; rng: its generator (seeded, for determinism).
    tactile: optional frame-based tactile system (then ``noise`` must be None).
    """

    def __init__(self, world: World, radius_of, noise: SensorNoise | None = None, rng: np.random.Generator | None = None,
                 tactile: TactileSystem | None = None) -> None:
        if tactile is not None and noise is not None:
            raise ValueError("give noise or tactile, not both (the tactile system models its own noise)")
        self.tactile = tactile
        self.world = world
        self.radius_of = radius_of
        self.noise = noise
        self.rng = rng
        self._pad_link = {pad: world.gripper.link[pad] for pad in PAD_FRAMES}
        self._phalanx_pad = {pad.replace("_pad", "_link"): pad for pad in PAD_FRAMES}
        self._pads = _PadFrames(tuple(PAD_GEOMETRY[pad] for pad in PAD_FRAMES))
        self._pressure = dict(zip(PAD_FRAMES, self._pads.frames))  # the pads' own buffers
        self._pad_index = {pad: i for i, pad in enumerate(PAD_FRAMES)}
        self._pad_links = [self._pad_link[pad] for pad in PAD_FRAMES]
        self._empty = read_pad(DISTAL_PAD, np.zeros(DISTAL_PAD.shape))
        self._pad_phalanx = {pad: phalanx for phalanx, pad in self._phalanx_pad.items()}
        self._phalanx_of_pads = [self._pad_phalanx[pad] for pad in PAD_FRAMES]

    def _pad_link_states(self) -> tuple:
        """pybullet link states of the four pad frames with velocities (one batched query)."""
        world = self.world
        # positional (every tick): computeLinkVelocity, computeForwardKinematics, physicsClientId
        return pb.getLinkStates(world.gripper.body_id, self._pad_links, 1, 1, world.cid)

    def true_contacts(self, states: tuple | None = None) -> list[TrueContact]:
        """Every gripper contact with positive normal force, with pad coordinates.

        ``states``: this step's pad link states (:meth:`_pad_link_states`), queried if omitted."""
        world = self.world
        cid = world.cid
        states = self._pad_link_states() if states is None else states
        by_pad = dict(zip(PAD_FRAMES, states))
        frames: dict[str, tuple] = {}  # pad frame origin and rotation, for the pads touched
        static = world.static_body_ids
        link_to_phalanx = world.link_to_phalanx
        out: list[TrueContact] = []
        for c in pb.getContactPoints(world.gripper.body_id, -1, -2, -2, cid):  # any body, any links
            force = c[9]
            if force <= 0.0 or c[2] in static:
                continue
            phalanx = link_to_phalanx.get(c[3])
            if phalanx is None:
                continue
            pad = self._phalanx_pad[phalanx]
            frame = frames.get(pad)
            if frame is None:
                st = by_pad[pad]
                frame = frames[pad] = (st[4], pb.getMatrixFromQuaternion(st[5], cid))
            (ox, oy, oz), m = frame
            p = c[5]
            n = c[7]
            # pad frame axes are the rotation's columns: x = inward normal, y along, z across
            on_face = -(n[0] * m[0] + n[1] * m[3] + n[2] * m[6]) >= _MIN_NORMAL_ALIGNMENT
            if on_face:
                dx, dy, dz = p[0] - ox, p[1] - oy, p[2] - oz
                u = dx * m[1] + dy * m[4] + dz * m[7]
                v = dx * m[2] + dy * m[5] + dz * m[8]
            else:
                u = v = math.nan
            f1, d1, f2, d2 = c[10], c[11], c[12], c[13]
            body, link = c[2], c[4]
            depth = -c[8]
            out.append(TrueContact(  # positional, in field order (phalanx, pad, u_m, v_m, ...)
                phalanx, pad if on_face else None, u, v, force, depth if depth > 0.0 else 0.0, body, link,
                float(self.radius_of(body, link)),
                p, n, (f1 * d1[0] + f2 * d2[0], f1 * d1[1] + f2 * d2[1], f1 * d1[2] + f2 * d2[2]),
            ))
        return out

    def pad_readings(self, contacts: list[TrueContact]) -> tuple[PadReading, ...]:
        """Synthesised taxel pressures of each pad, reduced to readings (PAD_FRAMES order)."""
        readings = self._pads.synthesise(contacts, self._pad_index).tolist()
        if self.noise is None:  # an untouched pad reads a zero frame
            out = []
            for pad, (force, cop_u, cop_v, touched) in zip(PAD_FRAMES, readings):
                if not touched:
                    out.append(self._empty)
                    continue
                if not math.isfinite(force):
                    raise ValueError(f"pad {pad}: non-finite synthesised pressures")
                out.append(PadReading(force, (cop_u, cop_v), force > DEFAULT_CONTACT_THRESHOLD_N))
            return tuple(out)
        out = []
        for pad in PAD_FRAMES:  # noise lands on every pad, touched or not
            p = self._pressure[pad]
            self.noise.apply(p, self.rng)  # in place, then read the noisy frame
            out.append(read_pad(PAD_GEOMETRY[pad], p))
        return tuple(out)

    def true_pressures(self, contacts: list[TrueContact]) -> list[np.ndarray]:
        """Exact taxel pressures [Pa] of every pad (PAD_FRAMES order; the pads' own buffers,
        overwritten by the next call), untouched pads zero."""
        self._pads.synthesise(contacts, self._pad_index)
        return list(self._pads.frames)

    def measure(self) -> SensorReadout:
        """One sample of every sensor, the ground-truth contacts behind it and the phalanx
        link states (one batched query of the pad frames)."""
        q, v = self.world.gripper_joint_states()
        states = self._pad_link_states()
        contacts = self.true_contacts(states)
        if self.tactile is not None:
            frame = self.tactile.step(self.world.time_s, self.true_pressures(contacts))
            meas = Measurement(time_s=self.world.time_s, q=q, v=v, pads=frame.pads, pad_time_s=frame.time_s)
            return SensorReadout(meas, contacts, dict(zip(self._phalanx_of_pads, states)))
        meas = Measurement(time_s=self.world.time_s, q=q, v=v, pads=self.pad_readings(contacts))
        return SensorReadout(meas, contacts, dict(zip(self._phalanx_of_pads, states)))


class _PadFrames:
    """The four pads' pressure frames and their synthesis as one compiled call per tick
    (:func:`sim.physics.pad_kernel.pads_frames_into`): the geometry stacked once, the
    contacts on pad faces written into a table the pads own (no per-tick arrays)."""

    def __init__(self, pads: tuple[PadGeometry, ...], capacity: int = 8) -> None:
        n = len(pads)
        rows = max(g.rows for g in pads)
        cols = pads[0].cols
        if any(g.cols != cols for g in pads):
            raise ValueError("the pads must have the same number of columns")
        self._pressures = np.zeros((n, rows, cols))
        self.frames = tuple(self._pressures[i, :g.rows] for i, g in enumerate(pads))  # C-contiguous views
        u_edges, u_centres = np.zeros((n, rows + 1)), np.zeros((n, rows))
        for i, g in enumerate(pads):
            u_edges[i, :g.rows + 1] = g.u_edges_m
            u_centres[i, :g.rows] = g.taxel_u_m
        self._args = (
            self._pressures, np.zeros((n, rows, cols)), np.array([g.rows for g in pads], dtype=np.int64), u_edges,
            np.array([g.v_edges_m for g in pads]), np.array([g.pitch_m for g in pads]),
            np.array([g.taxel_area_m2 for g in pads]), np.array([MIN_PATCH_RADIUS_PITCHES * g.pitch_m for g in pads]),
            u_centres, np.array([g.taxel_v_m for g in pads]),
        )
        self.table = np.zeros((capacity, 6))
        self.readings = np.zeros((n, 4))

    def synthesise(self, contacts: list[TrueContact], pad_index: dict[str, int]) -> np.ndarray:
        """Fill every pad's frame from the contacts on its face; returns the (pads, 4) array of
        each pad's force [N], COP (u, v) [m] and number of contacts (the pads' own array,
        overwritten next tick)."""
        table = self.table
        n = 0
        for c in contacts:
            pad = c.pad
            if pad is None:
                continue
            if n == table.shape[0]:
                self.table = table = np.concatenate([table, np.zeros_like(table)])
            table[n] = (pad_index[pad], c.u_m, c.v_m, c.normal_force_n, c.penetration_m, c.radius_m)
            n += 1
        pads_frames_into(*self._args, table, n, self.readings, GL_NODES, GL_WEIGHTS)
        return self.readings
