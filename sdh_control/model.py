"""Pinocchio model of the planar SDH on its x-z carriage.

``HandModel`` wraps a ``pinocchio.Model`` built from the shipped URDF (``sdh_control.urdf``)
and gives the quantities the controllers need, by joint and frame *name*: pad placements,
the phalanx frames' Jacobians and motions under any two pad points (in one pass; from them
:mod:`sdh_control.planar_kernels` forms the hand Jacobian and its drift at the contact, which
follows the centre of pressure), the mass matrix, nonlinear effects, gravity, the Coriolis
matrix and RNEA, which sees the carriage (palm) acceleration.

Conventions (docs/conventions.md): ``q = [carriage_x, carriage_z, f1_proximal, f1_distal,
f2_proximal, f2_distal]``; finger angles positive closing; world z up; pad frames with x the
inward pad normal and y along the phalanx towards the tip.

Usage pattern: call :meth:`HandModel.update` once per control step with the measured
``q, v``; the kinematic queries (placements, Jacobians, drifts) then read the cached data.
The dynamics methods take ``q`` (and ``v``) explicitly. Only the stage that calls
:meth:`HandModel.update` reads the kinematic queries (the estimator, or
:func:`sdh_control.grasp_kinematics.grasp_kinematics`); what it reads travels on as arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from sdh_control.tactile import DISTAL_PAD
from sdh_control.validation import (UnknownNameError, require_finite, require_finite_array, require_finite_pair,
                                    require_finite_result, require_finite_vector, require_type)

__all__ = ["CARRIAGE_JOINTS", "FINGER_JOINTS", "PAD_FRAMES", "PadPoint", "JointLimits", "FingerGeometry", "HandModel",
           "default_urdf_path"]

CARRIAGE_JOINTS: tuple[str, ...] = ("carriage_x", "carriage_z")
FINGER_JOINTS: tuple[str, ...] = ("f1_proximal", "f1_distal", "f2_proximal", "f2_distal")
PAD_FRAMES: tuple[str, ...] = (
    "f1_proximal_pad",
    "f1_distal_pad",
    "f2_proximal_pad",
    "f2_distal_pad",
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def default_urdf_path() -> Path:
    """The shipped ``sdh_planar.urdf``: package data ``sdh_control.urdf`` when installed,
    the checkout's ``urdf/`` folder when run from a source tree."""
    try:
        from sdh_control.urdf import DEFAULT_URDF

        return DEFAULT_URDF
    except ImportError:
        return Path(__file__).resolve().parents[1] / "urdf" / "sdh_planar.urdf"


@dataclass(frozen=True)
class PadPoint:
    """A point on a pad face, in the pad frame: ``(0, u, v)``.

    Attributes
    ----------
    pad: pad frame name, one of ``PAD_FRAMES``.
    u_m: coordinate along the phalanx, towards the tip [m].
    v_m: coordinate across the pad [m]; default the pad's centre line (the plane y = 0).
    """

    pad: str
    u_m: float
    v_m: float = DISTAL_PAD.width_m / 2

    def __post_init__(self) -> None:
        if not isinstance(self.pad, str) or self.pad not in PAD_FRAMES:
            raise ValueError(f"pad must be one of {', '.join(PAD_FRAMES)}, got {self.pad!r}")
        for name in ("u_m", "v_m"):
            value = getattr(self, name)
            # two pad points are built every control tick: math.isfinite for a float (the
            # usual case), numpy's check, with its own acceptance, for anything else
            if not (type(value) is float and math.isfinite(value)):
                require_finite(value, name)

    @property
    def finger(self) -> int:
        """1 (left finger) or 2 (right finger, the thesis' thumb)."""
        return int(self.pad[1])

    @property
    def local(self) -> np.ndarray:
        """The point in the pad frame [m]."""
        return np.array([0.0, self.u_m, self.v_m])


@dataclass(frozen=True)
class FingerGeometry:
    """Planar dimensions of the hand as the URDF has them (thesis Table 3-1 symbols) [m].

    Derived by :meth:`HandModel.geometry` from the joint placements, the pad frames and the
    phalanx collision boxes (Pinocchio's geometry model), so nothing else copies them.

    Attributes
    ----------
    a: half distance between the proximal joints; b: their depth below the palm frame.
    c: proximal joint to distal joint (the proximal phalanx length).
    l2: distal phalanx length, distal joint to fingertip.
    e: pad face offset from the phalanx axis (half the phalanx thickness).
    width: phalanx width across the plane.
    proximal_pad_start, distal_pad_start: pad frame origin along its phalanx from the joint.
    palm_half_width, palm_height: the palm box (x half extent, z extent below the palm frame).
    """

    a: float
    b: float
    c: float
    l2: float
    e: float
    width: float
    proximal_pad_start: float
    distal_pad_start: float
    palm_half_width: float
    palm_height: float


@dataclass(frozen=True)
class JointLimits:
    """Limits of the four finger joints, in ``FINGER_JOINTS`` order.

    Attributes: ``lower_rad``, ``upper_rad`` [rad], ``velocity_rad_s`` [rad/s],
    ``effort_nm`` [N m] (the torque limits are commonly quoted datasheet figures, unverified).
    """

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray

    def __post_init__(self) -> None:
        for name in ("lower_rad", "upper_rad", "velocity_rad_s", "effort_nm"):
            arr = np.array(require_finite_array(getattr(self, name), name, (len(FINGER_JOINTS),)))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.lower_rad >= self.upper_rad):
            raise ValueError("lower_rad must be below upper_rad for every joint")
        if np.any(self.velocity_rad_s <= 0) or np.any(self.effort_nm <= 0):
            raise ValueError("velocity_rad_s and effort_nm must be positive")


def _require_pad(pad: object, name: str) -> None:
    if not isinstance(pad, str) or pad not in PAD_FRAMES:
        raise UnknownNameError(f"{name} must be pad frame names ({', '.join(PAD_FRAMES)}), got {pad!r}")


class HandModel:
    """The planar hand: kinematics and dynamics from Pinocchio, addressed by name.

    Parameters
    ----------
    urdf_path:
        URDF file; default the shipped ``sdh_planar.urdf``.
    """

    def __init__(self, urdf_path: str | Path | None = None) -> None:
        if urdf_path is not None:
            require_type(urdf_path, (str, os.PathLike), "urdf_path")
        path = default_urdf_path() if urdf_path is None else Path(urdf_path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {path}")
        self.urdf_path = path
        self.model: pin.Model = pin.buildModelFromUrdf(str(path))
        self._data: pin.Data = self.model.createData()
        names = list(self.model.names)[1:]
        expected = list(CARRIAGE_JOINTS + FINGER_JOINTS)
        if names != expected:
            raise ValueError(f"URDF joints must be {expected} in this order, got {names}")
        self.nq = self.model.nq
        self.nv = self.model.nv
        self.joint_names: tuple[str, ...] = tuple(names)
        self.carriage_idx = np.array([self.v_index(n) for n in CARRIAGE_JOINTS])
        self.finger_idx = np.array([self.v_index(n) for n in FINGER_JOINTS])
        self._frame_ids = {f.name: i for i, f in enumerate(self.model.frames)}
        missing = [p for p in PAD_FRAMES if p not in self._frame_ids]
        if missing:
            raise ValueError(f"URDF lacks pad frames: {missing}")
        self._pad_parent_frame = {
            pad: self.frame_id(pad.replace("_pad", "_link")) for pad in PAD_FRAMES
        }
        self._bind_frames()
        self.gravity_world = np.array(self.model.gravity.linear)
        fi = self.finger_idx
        self.limits = JointLimits(
            lower_rad=self.model.lowerPositionLimit[fi],
            upper_rad=self.model.upperPositionLimit[fi],
            velocity_rad_s=self.model.velocityLimit[fi],
            effort_nm=self.model.effortLimit[fi],
        )
        self._geometry: FingerGeometry | None = None
        #: (2, 2) velocity indices of each finger's (proximal, distal) joints
        self.finger_column_table = np.array([self.finger_idx[0:2], self.finger_idx[2:4]])
        self._q = pin.neutral(self.model)
        self._v = np.zeros(self.nv)
        self.update(self._q, self._v)
        # -(v axis . y): the same at every q, every joint turns about y (pad_tangent_sign)
        self._pad_tangent_sign = {pad: -1.0 if self.placement(pad).rotation[1, 2] > 0.0 else 1.0 for pad in PAD_FRAMES}

    @property
    def data(self) -> pin.Data:
        """Pinocchio's data of :attr:`model` (read-only: the cached frame references below
        point into it)."""
        return self._data

    def _bind_frames(self) -> None:
        """References into ``data.oMf`` for the pad and phalanx frames (Pinocchio's stored SE3,
        updated in place by forward kinematics) and the buffers of the tick's reads: a copy or
        an unpickled model binds its own (:meth:`__setstate__`)."""
        oMf, parent = self.data.oMf, self._pad_parent_frame
        #: per pad, what a control tick reads: its placement, its phalanx frame's placement and id
        self._pad_reads = {pad: (oMf[self.frame_id(pad)], oMf[parent[pad]], parent[pad]) for pad in PAD_FRAMES}
        motion = np.empty((2, 5, 3))  # the arrays :meth:`_grasp_frame_data` fills, allocated once
        self._frame_buffers = (np.empty((2, 3, 3)), np.empty((2, 3)), np.empty((2, 3)), np.empty((2, 6, self.nv)),
                               np.empty((2, 3)), motion)
        self._motion_flat = motion.reshape(2, 15)  # a view: rows of (position, v, w, a, alpha)

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("_pad_reads", "_frame_buffers", "_motion_flat")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_frames()

    # ------------------------------------------------------------------ names
    def v_index(self, joint: str) -> int:
        """Index of a joint in ``q`` and ``v`` (all joints have one degree of freedom)."""
        if not isinstance(joint, str) or not self.model.existJointName(joint):
            raise UnknownNameError(f"unknown joint {joint!r}; joints are {', '.join(self.joint_names)}")
        return self.model.joints[self.model.getJointId(joint)].idx_v

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index by name."""
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise UnknownNameError(f"unknown frame {frame!r}") from None

    def finger_columns(self, finger: int) -> np.ndarray:
        """Indices in ``v`` of the proximal and distal joint of ``finger`` (1 or 2)."""
        if finger not in (1, 2):
            raise ValueError(f"finger must be 1 or 2, got {finger!r}")
        return self.finger_idx[2 * (finger - 1) : 2 * finger]

    def configuration(
        self, carriage_xz: tuple[float, float] = (0.0, 0.0), fingers: np.ndarray | None = None
    ) -> np.ndarray:
        """Build ``q`` from the carriage position [m] and the four finger angles [rad]."""
        carriage_xz = require_finite_pair(carriage_xz, "carriage_xz")
        if fingers is not None:
            fingers = require_finite_vector(fingers, "fingers", len(FINGER_JOINTS))
        q = np.zeros(self.nq)
        q[self.carriage_idx] = carriage_xz
        if fingers is not None:
            q[self.finger_idx] = fingers
        return q

    # ------------------------------------------------------------ kinematics
    def update(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Forward kinematics (placements, velocities, zero-acceleration drifts) and joint
        Jacobians for ``q`` [m, rad] and ``v`` [m/s, rad/s]; queried by the methods below."""
        self._update(require_finite_vector(q, "q", self.nq), None if v is None else require_finite_vector(v, "v", self.nv))

    def _update(self, q: np.ndarray, v: np.ndarray | None) -> None:
        """:meth:`update` for float arrays already checked (a :class:`Measurement`'s)."""
        self._q = q
        self._v = np.zeros(self.nv) if v is None else v
        pin.forwardKinematics(self.model, self.data, self._q, self._v, np.zeros(self.nv))
        pin.updateFramePlacements(self.model, self.data)
        pin.computeJointJacobians(self.model, self.data, self._q)

    def placement(self, frame: str) -> pin.SE3:
        """World placement of a frame (after :meth:`update`)."""
        return self.data.oMf[self.frame_id(frame)]

    def pad_point_world(self, point: PadPoint) -> np.ndarray:
        """World position [m] of a pad point (after :meth:`update`)."""
        require_type(point, PadPoint, "point")
        return self.placement(point.pad).act(point.local)

    def pad_tangent_sign(self, pad: str) -> float:
        """+1 where the pad's ``u`` axis is its contact tangent (the inward normal turned +90 degrees
        in the (x, z) plane, the contact frames' 2nd column), -1 where opposite; the same at every ``q``."""
        _require_pad(pad, "pad")
        return self._pad_tangent_sign[pad]

    def pad_normal_world(self, pad: str) -> np.ndarray:
        """Inward pad normal (the pad frame's x axis) in the world (after :meth:`update`)."""
        _require_pad(pad, "pad")
        return self.placement(pad).rotation[:, 0].copy()

    def contact_frame_data(self, points: tuple[PadPoint, PadPoint]) -> tuple[np.ndarray, ...]:
        """For two pad points (after :meth:`update`): the pad frames' world rotations (2, 3, 3)
        and positions (2, 3) [m], the points in their pad frames (2, 3) [m], the phalanx
        frames' world-aligned Jacobians (2, 6, nv) and positions (2, 3) [m]."""
        if len(points) != 2 or type(points[0]) is not PadPoint or type(points[1]) is not PadPoint:
            raise ValueError(f"points must be two PadPoints, got {points!r}")
        a, b = points
        return tuple(x.copy() for x in self._grasp_frame_data(a.pad, a.u_m, a.v_m, b.pad, b.u_m, b.v_m)[:5])

    def _grasp_frame_data(self, pad_1: str, u_1: float, v_1: float, pad_2: str, u_2: float, v_2: float
                          ) -> tuple[np.ndarray, ...]:
        """:meth:`contact_frame_data` of two pad points, unchecked, and :meth:`parent_frame_motions`
        of their pads in one pass, into arrays this model owns (overwritten by the next call:
        the caller, the estimator's kernel, uses them at once)."""
        model, data = self.model, self.data
        pad_rot, pad_pos, local, parent_jac, parent_pos, _motion = bufs = self._frame_buffers
        flat = self._motion_flat
        for i, pad, u, v in ((0, pad_1, u_1, v_1), (1, pad_2, u_2, v_2)):
            placement, parent, fid = self._pad_reads[pad]
            pad_rot[i] = placement.rotation
            pad_pos[i] = placement.translation
            local[i] = (0.0, u, v)
            parent_jac[i] = pin.getFrameJacobian(model, data, fid, _LWA)
            flat[i, 0:3] = parent_pos[i] = parent.translation
            flat[i, 3:9] = pin.getFrameVelocity(model, data, fid, _LWA).vector
            flat[i, 9:15] = pin.getFrameAcceleration(model, data, fid, _LWA).vector
        return bufs

    def parent_frame_motions(self, pads: Sequence[str]) -> np.ndarray:
        """Motion of several pads' phalanx frames as one array (n, 5, 3): world position [m],
        linear and angular velocity [m/s, rad/s] and the zero-joint-acceleration (linear,
        angular) acceleration, world aligned, spatial convention (after :meth:`update` with
        ``v``); the input of :func:`sdh_control.planar_kernels.point_drifts`."""
        for pad in pads:
            _require_pad(pad, "pads")
        model, data = self.model, self.data
        out = np.empty((len(pads), 5, 3))
        flat = out.reshape(len(pads), 15)  # a view: rows of (position, v, w, a, alpha)
        for i, pad in enumerate(pads):
            _placement, parent, fid = self._pad_reads[pad]
            flat[i, 0:3] = parent.translation
            flat[i, 3:9] = pin.getFrameVelocity(model, data, fid, _LWA).vector
            flat[i, 9:15] = pin.getFrameAcceleration(model, data, fid, _LWA).vector
        return out

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (nv x nv, symmetric) [kg, kg m, kg m^2]."""
        m = pin.crba(self.model, self.data, require_finite_vector(q, "q", self.nq))
        return require_finite_result(np.triu(m) + np.triu(m, 1).T, "q")

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity terms h(q, v) [N, N m]."""
        q, v = require_finite_vector(q, "q", self.nq), require_finite_vector(v, "v", self.nv)
        return require_finite_result(pin.nonLinearEffects(self.model, self.data, q, v).copy(), "q, v")

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, v) with ``C v = h - g`` and ``Mdot - 2C`` skew-symmetric (eq. 3-70)."""
        q, v = require_finite_vector(q, "q", self.nq), require_finite_vector(v, "v", self.nv)
        return require_finite_result(pin.computeCoriolisMatrix(self.model, self.data, q, v).copy(), "q, v")

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity g(q) [N, N m]."""
        return require_finite_result(pin.computeGeneralizedGravity(self.model, self.data, require_finite_vector(q, "q", self.nq)).copy(), "q")

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics ``M(q) a + h(q, v)`` by RNEA (the finger dynamics of eq. 3-65 / 3-67,
        with the carriage); ``a`` includes the carriage
        acceleration, so the finger torques include the palm's inertial loads."""
        q, v = require_finite_vector(q, "q", self.nq), require_finite_vector(v, "v", self.nv)
        return require_finite_result(self._rnea(q, v, require_finite_vector(a, "a", self.nv)), "q, v, a")

    def _rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """:meth:`rnea` for float arrays already checked, its result unchecked (the caller's)."""
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def geometry(self) -> FingerGeometry:
        """The hand's planar dimensions from the URDF (computed once)."""
        if self._geometry is None:
            model = self.model
            prox = model.jointPlacements[model.getJointId("f2_proximal")].translation
            dist = model.jointPlacements[model.getJointId("f2_distal")].translation
            boxes = {}
            geom = pin.buildGeomFromUrdf(model, str(self.urdf_path), pin.GeometryType.COLLISION)
            for obj in geom.geometryObjects:
                boxes[model.frames[obj.parentFrame].name] = np.asarray(obj.geometry.halfSide)
            pad = {n: model.frames[self.frame_id(n)].placement.translation for n in ("f2_proximal_pad", "f2_distal_pad")}
            self._geometry = FingerGeometry(
                a=float(prox[0]), b=float(-prox[2]), c=float(-dist[2]),
                l2=float(2 * boxes["f2_distal_link"][2]), e=float(boxes["f2_distal_link"][0]),
                width=float(2 * boxes["f2_distal_link"][1]),
                proximal_pad_start=float(-pad["f2_proximal_pad"][2]),
                distal_pad_start=float(-pad["f2_distal_pad"][2]),
                palm_half_width=float(boxes["palm"][0]), palm_height=float(2 * boxes["palm"][2]),
            )
        return self._geometry

    def total_mass(self) -> float:
        """Mass carried by the carriage: palm, fingers and pad frames [kg]."""
        pin.computeSubtreeMasses(self.model, self.data)
        return float(self.data.mass[self.model.getJointId("carriage_z")])

    def summary(self) -> str:
        """A short human-readable description of the model (used by ``python -m sdh_control``)."""
        lim = self.limits
        lines = [
            f"URDF: {self.urdf_path}",
            f"joints (q order): {', '.join(self.joint_names)}",
            f"moving mass: {self.total_mass():.4f} kg",
            "finger joint limits: "
            + ", ".join(
                f"{n} [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg, "
                f"{np.degrees(vel):.0f} deg/s, {eff:.1f} N m"
                for n, lo, hi, vel, eff in zip(
                    FINGER_JOINTS, lim.lower_rad, lim.upper_rad, lim.velocity_rad_s, lim.effort_nm
                )
            ),
            f"pad frames: {', '.join(PAD_FRAMES)}",
        ]
        return "\n".join(lines)
