"""Items that move only in the x-z plane: a body of spheres on a planar joint chain (pybullet has
no planar joint), with free hinges for hanging parts (pendulums, trees of them)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from sdh_control.validation import require_positive

__all__ = ["PlanarBody", "create_planar_spheres"]


@dataclass(frozen=True)
class PlanarBody:
    """A body (or chain of bodies) constrained to the x-z plane.

    Attributes
    ----------
    body_id: pybullet body id.
    origin: world position of the fixed base, the zero of the planar joints [m] (3,).
    shape_links: pybullet link indices that carry the collision shapes (the rigid parts).
    radii_m: radius of each shape link's sphere [m].
    masses_kg: mass of each shape link [kg].
    planar_joints: the base chain's joint indices (x, z, rotation about y).
    extra_joints: further free joints (e.g. the pendulum's hinge).
    """

    body_id: int
    origin: np.ndarray
    shape_links: tuple[int, ...]
    radii_m: tuple[float, ...]
    masses_kg: tuple[float, ...]
    planar_joints: tuple[int, int, int] = (0, 1, 2)
    extra_joints: tuple[int, ...] = ()
    #: ``origin`` as floats and the (x, z) slider joints, for the per-step reads
    origin_xyz: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    slider_joints: tuple[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin_xyz", tuple(float(c) for c in self.origin))
        object.__setattr__(self, "slider_joints", tuple(self.planar_joints[:2]))

    @property
    def main_link(self) -> int:
        """The first shape link: the part a gripper holds."""
        return self.shape_links[0]

    @property
    def total_mass_kg(self) -> float:
        return float(sum(self.masses_kg))


def create_planar_spheres(
    cid: int,
    origin: tuple[float, float, float] | np.ndarray,
    radii_m: tuple[float, ...],
    masses_kg: tuple[float, ...],
    stiffness_n_per_m: float | tuple[float, ...],
    damping_n_s_per_m: float | tuple[float, ...],
    lateral_friction: float,
    hinges: tuple[tuple[int, float], ...] = (),
    rgba: tuple[float, float, float, float] = (0.9, 0.55, 0.2, 1.0),
) -> PlanarBody:
    """A planar item in client ``cid``: sphere 0 on the planar chain (x, z, rotation about y), and each
    further sphere ``i`` hanging from a free hinge (about y) at the centre of sphere
    ``hinges[i-1][0]``, ``hinges[i-1][1]`` [m] below it at rest (pendulums, trees of them).
    Soft contact on every sphere; the spheres of one body do not collide with each other.

    Parameters
    ----------
    origin: world position of sphere 0's centre at rest [m].
    radii_m, masses_kg: per sphere [m], [kg].
    stiffness_n_per_m, damping_n_s_per_m: contact k [N/m] and d [N s/m], one or per sphere.
    lateral_friction: the spheres' ``lateralFriction`` (pair coefficient = product).
    hinges: (parent sphere index, centre distance [m]) for spheres 1, 2, ...
    """
    n = len(radii_m)
    if n < 1 or len(masses_kg) != n or len(hinges) != n - 1:
        raise ValueError("radii_m, masses_kg and hinges do not describe one body")
    ks = np.broadcast_to(np.asarray(stiffness_n_per_m, dtype=float), (n,))
    ds = np.broadcast_to(np.asarray(damping_n_s_per_m, dtype=float), (n,))
    for i in range(n):
        require_positive(float(radii_m[i]), "radius_m")
        require_positive(float(masses_kg[i]), "mass_kg")
        require_positive(float(ks[i]), "stiffness_n_per_m")
        require_positive(float(ds[i]), "damping_n_s_per_m")
    for i, (parent, length) in enumerate(hinges, start=1):
        if not (0 <= parent < i):
            raise ValueError(f"hinge of sphere {i}: parent must be an earlier sphere, got {parent}")
        require_positive(float(length), "hinge length_m")
    tiny = 1e-4
    col = [-1, -1]
    vis = [-1, -1]
    masses = [tiny, tiny]
    link_pos = [(0, 0, 0), (0, 0, 0)]
    parents = [0, 1]
    types = [pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC]
    axes = [(1, 0, 0), (0, 0, 1)]
    inertial = [(0, 0, 0), (0, 0, 0)]
    drop = [0.0] + [float(length) for _, length in hinges]  # hinge -> centre, per sphere
    for i, (r, m) in enumerate(zip(radii_m, masses_kg)):
        # link frame at the hinge (the parent's centre); centre of mass and sphere
        # ``drop[i]`` below it (pybullet: joint frames relative to the parent link frame)
        centre = (0.0, 0.0, -drop[i])
        col.append(pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(r), collisionFramePosition=centre, physicsClientId=cid))
        vis.append(pb.createVisualShape(pb.GEOM_SPHERE, radius=float(r), visualFramePosition=centre, rgbaColor=rgba, physicsClientId=cid))
        masses.append(float(m))
        inertial.append(centre)
        if i == 0:
            link_pos.append((0, 0, 0))
            parents.append(2)  # the z slider (pybullet parent indices are link index + 1)
        else:
            parent = hinges[i - 1][0]
            link_pos.append((0.0, 0.0, -drop[parent]))
            parents.append(parent + 3)
        types.append(pb.JOINT_REVOLUTE)
        axes.append((0, 1, 0))
    k = len(masses)
    body = pb.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=-1,
        basePosition=tuple(float(c) for c in origin),
        linkMasses=masses,
        linkCollisionShapeIndices=col,
        linkVisualShapeIndices=vis,
        linkPositions=link_pos,
        linkOrientations=[(0, 0, 0, 1)] * k,
        linkInertialFramePositions=inertial,
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * k,
        linkParentIndices=parents,
        linkJointTypes=types,
        linkJointAxis=axes,
        physicsClientId=cid,
    )
    joints = list(range(k))
    pb.setJointMotorControlArray(body, joints, pb.VELOCITY_CONTROL, forces=[0.0] * k, physicsClientId=cid)
    for j in range(-1, k):
        pb.changeDynamics(
            body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
            lateralFriction=lateral_friction, physicsClientId=cid,
        )
    for i in range(n):
        pb.changeDynamics(
            body, i + 2, contactStiffness=float(ks[i]), contactDamping=float(ds[i]),
            physicsClientId=cid,
        )
    item = PlanarBody(
        body_id=body,
        origin=np.asarray(origin, dtype=float),
        shape_links=tuple(range(2, k)),
        radii_m=tuple(float(r) for r in radii_m),
        masses_kg=tuple(float(m) for m in masses_kg),
        extra_joints=tuple(range(3, k)),
    )
    return item
