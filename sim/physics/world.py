"""The pybullet world: client, gripper, pick and place boxes, planar bodies, contacts.

Every pybullet call goes through the world's own client id (``self.cid``), so several worlds
can live in one process or in many processes without interfering. pybullet's tuples are
unpacked once into named structures (:class:`ContactPoint`, :class:`JointState`).

Physics choices (SPEC section 7, docs/physics.md):

- time step 0.5 ms by default; ``contactSlop`` 0 so penetration is exactly ``F / k``;
- the gripper from the same URDF as :class:`sdh_control.model.HandModel`; default motors
  disabled; finger joints torque-controlled; the carriage in position control;
- every item body is a chain ``prismatic x -> prismatic z -> revolute about y`` from a fixed,
  massless base, so it moves only in the x-z plane (pybullet has no planar joint);
- soft contact (``contactStiffness``, ``contactDamping``) is set on the *item* side only, so
  the finger-item and item-floor pairs have exactly the item's k and d (pybullet combines two
  soft sides in series);
- Coulomb friction: the pair coefficient is the product of both links' ``lateralFriction``;
  static versus kinetic is switched by :class:`sim.physics.friction.FrictionSwitch`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import pybullet as pb

from sdh_control.model import CARRIAGE_JOINTS, FINGER_JOINTS, default_urdf_path
from sim.physics.planar_body import PlanarBody, create_planar_spheres
from sim.physics.world_config import BoxGeometry, WorldConfig

__all__ = ["ContactPoint", "World", "GRIPPER_FRICTION"]

_CARRIAGE_KP = (0.2, 0.2)  # carriage position-control gains (pybullet's normalised units)
_CARRIAGE_KD = (1.0, 1.0)

#: ``lateralFriction`` of the gripper links when the item side carries 1/GRIPPER_FRICTION of
#: the pair coefficient; see :meth:`World.set_pair_friction`.
GRIPPER_FRICTION = 1.0



@dataclass(frozen=True)
class ContactPoint:
    """One pybullet contact point, unpacked (``getContactPoints``).

    Attributes
    ----------
    body_a, link_a, body_b, link_b: the pair (link -1 is a body's base).
    position_on_a, position_on_b: world points on each surface [m] (3,).
    normal_on_b: contact normal on B, pointing from B to A (3,).
    distance_m: signed distance, negative when penetrating [m].
    normal_force_n: normal force [N].
    friction1_n, friction2_n: friction forces along the two lateral directions [N].
    friction_dir1, friction_dir2: those directions (3,).
    """

    body_a: int
    body_b: int
    link_a: int
    link_b: int
    position_on_a: np.ndarray
    position_on_b: np.ndarray
    normal_on_b: np.ndarray
    distance_m: float
    normal_force_n: float
    friction1_n: float
    friction_dir1: np.ndarray
    friction2_n: float
    friction_dir2: np.ndarray

    @classmethod
    def from_pybullet(cls, c: tuple) -> "ContactPoint":
        return cls(
            body_a=c[1],
            body_b=c[2],
            link_a=c[3],
            link_b=c[4],
            position_on_a=np.asarray(c[5]),
            position_on_b=np.asarray(c[6]),
            normal_on_b=np.asarray(c[7]),
            distance_m=c[8],
            normal_force_n=c[9],
            friction1_n=c[10],
            friction_dir1=np.asarray(c[11]),
            friction2_n=c[12],
            friction_dir2=np.asarray(c[13]),
        )

    @property
    def penetration_m(self) -> float:
        """Penetration depth, ``max(0, -distance)`` [m]."""
        return max(0.0, -self.distance_m)

@dataclass
class _GripperIndex:
    body_id: int
    joint: dict[str, int] = field(default_factory=dict)
    link: dict[str, int] = field(default_factory=dict)


class World:
    """A pybullet world with the gripper, the pick and place boxes and planar items.

    Parameters
    ----------
    config: physics parameters.
    urdf_path: gripper URDF (default: the shipped one, as for ``HandModel``).
    carriage_start: initial carriage position (x, z) [m].
    finger_start: initial finger angles [rad], ``FINGER_JOINTS`` order.
    """

    def __init__(
        self,
        config: WorldConfig | None = None,
        urdf_path: str | Path | None = None,
        carriage_start: tuple[float, float] = (0.0, 0.3),
        finger_start: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    ) -> None:
        self.config = WorldConfig() if config is None else config
        path = default_urdf_path() if urdf_path is None else Path(urdf_path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {path}")
        self.cid = pb.connect(pb.GUI if self.config.gui else pb.DIRECT)
        if self.cid < 0:
            raise RuntimeError("could not start a pybullet client")
        cid = self.cid
        pb.resetSimulation(physicsClientId=cid)
        pb.setGravity(0, 0, self.config.gravity_m_s2, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.config.dt_s,
            numSolverIterations=self.config.solver_iterations,
            numSubSteps=0,
            contactSlop=0.0,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        self.time_s = 0.0
        self.steps = 0
        #: steps taken since the world was built (``reset_clock`` does not reset it)
        self.physics_steps = 0
        self.boxes = (
            BoxGeometry(centre_x_m=0.0),
            BoxGeometry(centre_x_m=self.config.box_spacing_m),
        )
        self.static_body_ids: list[int] = [self._add_box(b) for b in self.boxes]
        gid = pb.loadURDF(
            str(path),
            basePosition=(0, 0, 0),
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        self.gripper = _GripperIndex(body_id=gid)
        for j in range(pb.getNumJoints(gid, physicsClientId=cid)):
            info = pb.getJointInfo(gid, j, physicsClientId=cid)
            self.gripper.joint[info[1].decode()] = j
            self.gripper.link[info[12].decode()] = j
        missing = [n for n in CARRIAGE_JOINTS + FINGER_JOINTS if n not in self.gripper.joint]
        if missing:
            raise ValueError(f"gripper URDF lacks joints {missing}")
        self.carriage_joints = [self.gripper.joint[n] for n in CARRIAGE_JOINTS]
        self.finger_joints = [self.gripper.joint[n] for n in FINGER_JOINTS]
        self.all_joints = self.carriage_joints + self.finger_joints
        #: phalanx links that own collision shapes, by name
        self.phalanx_links = {
            name: self.gripper.link[name]
            for name in ("f1_proximal_link", "f1_distal_link", "f2_proximal_link", "f2_distal_link")
        }
        self.link_to_phalanx = {v: k for k, v in self.phalanx_links.items()}
        for j in range(-1, pb.getNumJoints(gid, physicsClientId=cid)):
            pb.changeDynamics(
                gid, j, lateralFriction=GRIPPER_FRICTION, linearDamping=0.0, angularDamping=0.0,
                jointDamping=0.0, physicsClientId=cid,
            )
        # default velocity motors off: fingers are torque-controlled
        pb.setJointMotorControlArray(
            gid, self.finger_joints, pb.VELOCITY_CONTROL, forces=[0.0] * 4, physicsClientId=cid
        )
        self.carriage_force_n = 5000.0
        start = list(carriage_start) + list(finger_start)
        for j, value in zip(self.all_joints, start):
            pb.resetJointState(gid, j, value, 0.0, physicsClientId=cid)
        self.set_carriage(carriage_start, (0.0, 0.0))
        self.bodies: list[PlanarBody] = []

    # ------------------------------------------------------------ scenery
    def _add_box(self, box: BoxGeometry) -> int:
        cid = self.cid
        t = box.wall_thickness_m
        half = (box.length_m / 2, box.depth_m / 2, t / 2)
        wall = (t / 2, box.depth_m / 2, box.height_m / 2)
        shapes = [
            pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid),
            pb.createCollisionShape(pb.GEOM_BOX, halfExtents=wall, physicsClientId=cid),
            pb.createCollisionShape(pb.GEOM_BOX, halfExtents=wall, physicsClientId=cid),
        ]
        visuals = [
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=(0.3, 0.5, 0.8, 1), physicsClientId=cid),
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=wall, rgbaColor=(0.3, 0.5, 0.8, 0.6), physicsClientId=cid),
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=wall, rgbaColor=(0.3, 0.5, 0.8, 0.6), physicsClientId=cid),
        ]
        x0, z0 = box.centre_x_m, box.floor_z_m
        positions = [
            (0, 0, 0),
            (-box.length_m / 2 - t / 2, 0, t / 2 + box.height_m / 2),
            (box.length_m / 2 + t / 2, 0, t / 2 + box.height_m / 2),
        ]
        body = pb.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=-1,
            basePosition=(x0, 0, z0 - t / 2),
            linkMasses=[0, 0, 0],
            linkCollisionShapeIndices=shapes,
            linkVisualShapeIndices=visuals,
            linkPositions=positions,
            linkOrientations=[(0, 0, 0, 1)] * 3,
            linkInertialFramePositions=[(0, 0, 0)] * 3,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * 3,
            linkParentIndices=[0, 0, 0],
            linkJointTypes=[pb.JOINT_FIXED] * 3,
            linkJointAxis=[(0, 0, 1)] * 3,
            physicsClientId=cid,
        )
        for j in range(-1, 3):
            pb.changeDynamics(body, j, lateralFriction=self.config.floor_friction, physicsClientId=cid)
        return body

    def add_planar_spheres(self, *args, **kwargs) -> PlanarBody:
        """Add a planar item to this world; the arguments of
        :func:`sim.physics.planar_body.create_planar_spheres` after its client id."""
        item = create_planar_spheres(self.cid, *args, **kwargs)
        self.bodies.append(item)
        return item

    # ------------------------------------------------------------ gripper I/O
    def set_finger_torques(self, tau_nm: np.ndarray) -> None:
        """Finger joint torques [N m] (``FINGER_JOINTS`` order), for the next step only."""
        pb.setJointMotorControlArray(
            self.gripper.body_id, self.finger_joints, pb.TORQUE_CONTROL,
            forces=np.asarray(tau_nm, dtype=float).tolist(), physicsClientId=self.cid,
        )

    def set_carriage(self, position: tuple[float, float], velocity: tuple[float, float]) -> None:
        """Carriage set-point (x, z) [m] and (vx, vz) [m/s], tracked by position control."""
        pb.setJointMotorControlArray(  # positional (every tick): targetPositions, targetVelocities, forces, gains
            self.gripper.body_id, self.carriage_joints, pb.POSITION_CONTROL,
            [float(position[0]), float(position[1])], [float(velocity[0]), float(velocity[1])],
            [self.carriage_force_n] * 2, _CARRIAGE_KP, _CARRIAGE_KD, self.cid,
        )

    def place_carriage(self, position: tuple[float, float]) -> None:
        """Teleport the carriage to (x, z) [m] at rest (the approach is not simulated)."""
        for j, value in zip(self.carriage_joints, position):
            pb.resetJointState(self.gripper.body_id, j, float(value), 0.0, physicsClientId=self.cid)
        self.set_carriage(position, (0.0, 0.0))

    def reset_clock(self) -> None:
        """Restart the world's time at zero (the physics state is kept)."""
        self.steps = 0
        self.time_s = 0.0

    def gripper_joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``q`` [m, rad] and ``v`` [m/s, rad/s] in Pinocchio order."""
        q, v, _forces, _torques = zip(*pb.getJointStates(self.gripper.body_id, self.all_joints, self.cid))
        return np.array(q), np.array(v)

    def link_pose(self, link: int, body: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World position [m] and rotation matrix of a link's frame (URDF link frame)."""
        body = self.gripper.body_id if body is None else body
        s = pb.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=self.cid)
        pos = np.asarray(s[4])
        rot = np.asarray(pb.getMatrixFromQuaternion(s[5], physicsClientId=self.cid)).reshape(3, 3)
        return pos, rot

    # ------------------------------------------------------------ items
    def body_state(self, item: PlanarBody) -> tuple[np.ndarray, np.ndarray]:
        """Planar chain joints ``(x, z, theta_y, hinges...)`` and their rates."""
        joints = list(item.planar_joints) + list(item.extra_joints)
        states = pb.getJointStates(item.body_id, joints, physicsClientId=self.cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def sphere_positions(self, item: PlanarBody) -> np.ndarray:
        """World centres of an item's spheres now [m] (n, 3)."""
        return self.sphere_positions_of((item,))

    def sphere_positions_of(self, items: Sequence[PlanarBody], planar_rows: Sequence[tuple] | None = None) -> np.ndarray:
        """World centres of the spheres of several items now, stacked in order [m] (n, 3).

        A single-sphere item's centre is its planar chain's origin plus the slider positions:
        ``planar_rows`` are those items' :meth:`planar_rows` (in order) if already read at
        this physics state, else they are read; an item with hinged spheres is read from
        pybullet with forward kinematics (``getLinkStates`` without it returns the link
        frames at the start of the last step, one step old)."""
        gls, cid = pb.getLinkStates, self.cid
        out: list = []
        if planar_rows is None:
            planar_rows = self.planar_rows([it for it in items if len(it.shape_links) == 1])
        rows = iter(planar_rows)
        for it in items:
            if len(it.shape_links) == 1:
                x, z, _vx, _vz = next(rows)
                ox, oy, oz = it.origin_xyz
                out.append((ox + x, oy, oz + z))
            else:
                out.extend(
                    st[0] for st in gls(it.body_id, it.shape_links, computeForwardKinematics=1, physicsClientId=cid)
                )
        return np.array(out)

    def planar_rows(self, items: Sequence[PlanarBody]) -> list[tuple[float, float, float, float]]:
        """(x, z, vx, vz) of each item's sliders [m, m/s] as plain floats (one
        ``getJointStates`` per item): the x and z slider positions (the main sphere's centre
        minus ``origin``) and rates."""
        gjs, cid = pb.getJointStates, self.cid
        rows = []
        for it in items:
            sx, sz = gjs(it.body_id, it.slider_joints, cid)
            rows.append((sx[0], sz[0], sx[1], sz[1]))
        return rows

    def planar_states(self, items: Sequence[PlanarBody]) -> np.ndarray:
        """:meth:`planar_rows` as an array, one row per item (n, 4) [m, m/s]."""
        return np.array(self.planar_rows(items))

    def apply_planar_forces(self, items: Sequence[PlanarBody], forces_n: np.ndarray) -> None:
        """Forces (fx, fz) [N] (n, 2) on several items' planar chains for the next step, as
        :meth:`apply_planar_force` item by item."""
        sjm, cid, mode = pb.setJointMotorControlArray, self.cid, pb.TORQUE_CONTROL
        for it, f in zip(items, forces_n.tolist()):
            sjm(it.body_id, it.slider_joints, mode, forces=f, physicsClientId=cid)

    def apply_planar_force(self, item: PlanarBody, fx: float, fz: float) -> None:
        """A force (fx, fz) [N] on the item's planar chain for the next step (its prismatic
        joints): used for net links and external test loads."""
        self.apply_planar_forces((item,), np.array([[fx, fz]], dtype=float))

    def set_link_friction(self, body: int, link: int, lateral_friction: float) -> None:
        """Change one link's ``lateralFriction`` (effective from the next step)."""
        pb.changeDynamics(body, link, lateralFriction=lateral_friction, physicsClientId=self.cid)

    def contacts(self, body_a: int, body_b: int | None = None) -> list[ContactPoint]:
        """Contact points of ``body_a`` (with ``body_b`` only, when given), unpacked."""
        if body_b is None:
            raw = pb.getContactPoints(bodyA=body_a, physicsClientId=self.cid)
        else:
            raw = pb.getContactPoints(bodyA=body_a, bodyB=body_b, physicsClientId=self.cid)
        return [ContactPoint.from_pybullet(c) for c in raw]

    def normal_force(self, body_a: int, link_a: int, bodies_b: frozenset[int]) -> float:
        """Sum of the normal forces [N] of the contacts of ``body_a``'s link ``link_a`` with any
        of ``bodies_b``, in pybullet's order (one query, the link filtered by pybullet; no
        :class:`ContactPoint` built: read every tick)."""
        return sum(c[9] for c in pb.getContactPoints(body_a, -1, link_a, -2, self.cid) if c[2] in bodies_b)

    # ------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance the physics by one time step."""
        pb.stepSimulation(self.cid)
        self.physics_steps += 1
        self.steps += 1
        self.time_s = self.steps * self.config.dt_s

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        if self.cid >= 0:
            try:
                pb.disconnect(physicsClientId=self.cid)
            finally:
                self.cid = -1

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass
