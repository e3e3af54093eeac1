"""Object state estimated from what a gripper measures: joint angles and velocities and the
pads' centres of pressure (no vision, no simulator truth).

The object frame's origin is the item's centre, found from the two contacts (each finger's
COP on its pad) and the pad normals by assuming the gripped part is locally a sphere:
``c_1 + R n_1 = c_2 + R n_2`` gives the radius ``R`` and the centre, for any tilt of the pads
(:func:`sphere_centre`). The contact midpoint (the thesis' Fig. 3-6 origin) is not a material
point of a ball once it rolls on the pads: with tilted pads it lies ``R sin(tilt)`` below the
centre, and a controller regulating it curls the fingers ever further (measured: the distal
joints closed by 0.2 rad in 0.5 s). The frame's angle ``phi`` is that of the line from the
finger-1 contact to the finger-2 contact, about the plane normal ``-y`` (the grasp frame). Its twist follows from the
fundamental grasping constraint (eq. 3-60): the contact points move with the fingers,
``v_c = J_h theta_dot + J_carriage p_dot = G^T zeta``, so ``zeta = (G^+)^T v_c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sdh_control.grasp_kinematics import GraspKinematics
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel, PadPoint
from sdh_control.planar_kernels import MIN_SQUEEZE_SUM, estimate_terms
from sdh_control.planar_kernels import sphere_centre as _sphere_centre_kernel
from sdh_control.validation import (
    require_finite,
    require_finite_array,
    require_nonnegative,
    require_positive,
    require_type,
    unchecked_constructor,
)

__all__ = ["ObjectEstimate", "ObjectEstimator", "MassAdaptation", "finger_contacts", "sphere_centre"]


def sphere_centre(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre [m] (3,) and radius [m] of the sphere touched at two ``points`` (2, 3) [m] with
    inward unit ``normals`` (2, 3): the checked entry to the compiled
    :func:`sdh_control.planar_kernels.sphere_centre` (its least-squares solution; the radius
    is NaN, and the centre the contact midpoint, when the normals are nearly parallel or the
    radius not in (0, 0.5) m). ValueError for another shape, a non-finite entry, or points
    so far out that the centre overflows."""
    p = require_finite_array(points, "points", (2, 3))
    n = require_finite_array(normals, "normals", (2, 3))
    centre, radius = _sphere_centre_kernel(np.ascontiguousarray(p), np.ascontiguousarray(n))
    if not np.isfinite(centre).all():
        raise ValueError("points and normals give no finite centre (values too large)")
    return centre, radius


_PAD_POINT = unchecked_constructor(PadPoint)  # a pad name below and a reading's finite COP
_DISTAL, _PROXIMAL = {1: "f1_distal_pad", 2: "f2_distal_pad"}, {1: "f1_proximal_pad", 2: "f2_proximal_pad"}


def finger_contacts(meas: Measurement) -> tuple[PadPoint | None, PadPoint | None]:
    """Each finger's contact as the COP of its more loaded pad in contact (None if neither)."""
    out: list[PadPoint | None] = []
    for finger in (1, 2):
        prox, dist = meas.pads[2 * (finger - 1)], meas.pads[2 * (finger - 1) + 1]
        best = None
        if dist.in_contact and (not prox.in_contact or dist.force_n >= prox.force_n):
            best = _PAD_POINT(_DISTAL[finger], dist.cop_m[0], dist.cop_m[1])
        elif prox.in_contact:
            best = _PAD_POINT(_PROXIMAL[finger], prox.cop_m[0], prox.cop_m[1])
        out.append(best)
    return out[0], out[1]


@dataclass(frozen=True)
class ObjectEstimate:
    """Estimated planar object state.

    Attributes
    ----------
    valid: both fingers feel contact, and their contacts face each other so that a squeeze is
        possible (:func:`~sdh_control.planar_kernels.squeeze_line`); otherwise pose and twist
        are NaN.
    pose: (x [m], z [m], phi [rad]) in the world.
    radius_m: estimated radius of the gripped part [m] (NaN when not estimable).
    twist: (vx, vz [m/s], omega [rad/s]).
    contacts: the contact points used (finger 1, finger 2).
    kinematics: the grasp kinematics at those contacts (None when not valid).
    """

    valid: bool
    pose: np.ndarray
    twist: np.ndarray
    radius_m: float
    contacts: tuple[PadPoint | None, PadPoint | None]
    kinematics: GraspKinematics | None


_NAN3 = np.full(3, np.nan)
# the estimate's records, from the kernel's arrays of the shapes GraspKinematics checks
_ESTIMATE, _KINEMATICS = unchecked_constructor(ObjectEstimate), unchecked_constructor(GraspKinematics)


class ObjectEstimator:
    """Estimate the grasped object's pose and twist from a :class:`Measurement`.

    :meth:`estimate` updates the hand model with the measured joints and reads from it, in
    that one call, everything later stages need: the estimate's :class:`GraspKinematics`
    carries the contact drifts too, so the computed-torque law given it reads nothing from
    the model's cache."""

    def __init__(self, model: HandModel) -> None:
        require_type(model, HandModel, "model")
        self.model = model

    def estimate(self, meas: Measurement) -> ObjectEstimate:
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        contacts = finger_contacts(meas)
        if contacts[0] is None or contacts[1] is None:
            return _ESTIMATE(False, _NAN3.copy(), _NAN3.copy(), math.nan, contacts, None)
        model = self.model
        model._update(meas.q, meas.v)  # a Measurement's q, v are checked finite float arrays
        pair = c1, c2 = (contacts[0], contacts[1])
        e = np.empty
        points, rotations, J, Jc, drifts, centre, G, Gp, pose, twist = (
            e((2, 3)), e((2, 3, 3)), e((4, 4)), e((4, 2)), e((2, 3)), e(3), e((3, 4)), e((4, 3)), e(3), e(3))
        radius, gqm, squeeze_sum = estimate_terms(
            *model._grasp_frame_data(c1.pad, c1.u_m, c1.v_m, c2.pad, c2.u_m, c2.v_m),
            model.finger_column_table, model.carriage_idx, meas.v,
            points, rotations, J, Jc, drifts, centre, G, Gp, pose, twist,
        )
        if squeeze_sum <= MIN_SQUEEZE_SUM:
            # contacts that face away from each other (noisy pads) admit no squeeze: no grasp
            return _ESTIMATE(False, _NAN3.copy(), _NAN3.copy(), math.nan, contacts, None)
        kin = _KINEMATICS(pair, centre, points, rotations, G, J, Jc, drifts)._seed(Gp, gqm)
        return _ESTIMATE(True, pose, twist, radius, contacts, kin)


class MassAdaptation:
    """Online estimate of the grasped object's mass from the vertical pose error.

    The computed-torque law carries the object's weight with its model mass; a heavier item
    sags below the desired pose and a lighter one is pushed above it, until ``Kp e`` makes up
    the difference (the law has no integral action), and a sagging or rising item rolls or
    slides along the pads. A gradient law ``m_dot = -rate * e_z`` (``e_z = z - z_d`` [m])
    removes that steady error, i.e. it estimates the mass the fingers really carry. Not in the
    thesis (its chapter 7 recommends adaptive model parameters); ``rate = 0`` switches it off.

    Parameters
    ----------
    initial_kg: start value, the nominal model's mass [kg].
    rate_kg_per_m_s: adaptation gain [kg/(m s)].
    bounds_kg: clamp of the estimate [kg].
    """

    def __init__(self, initial_kg: float, rate_kg_per_m_s: float, bounds_kg: tuple[float, float] = (0.01, 5.0)) -> None:
        require_positive(initial_kg, "initial_kg")
        require_nonnegative(rate_kg_per_m_s, "rate_kg_per_m_s")
        try:
            lo, hi = bounds_kg
        except (TypeError, ValueError):
            raise ValueError(f"bounds_kg must be a pair (low, high), got {bounds_kg!r}") from None
        require_positive(lo, "bounds_kg low")
        require_positive(hi, "bounds_kg high")
        if not (0 < lo <= initial_kg <= hi):
            raise ValueError(f"bounds_kg must satisfy 0 < low <= initial_kg <= high, got {bounds_kg!r}")
        self.initial_kg = float(initial_kg)
        self.rate = float(rate_kg_per_m_s)
        self.bounds = (float(lo), float(hi))
        self.mass_kg = self.initial_kg

    def update(self, error_z_m: float, dt_s: float) -> float:
        """Advance by ``dt_s`` [s] with the vertical pose error [m]; returns the estimate [kg]."""
        require_finite(error_z_m, "error_z_m")
        require_positive(dt_s, "dt_s")
        require_nonnegative(self.rate, "rate")  # an attribute the controller sets per mode
        return self._advance(error_z_m, dt_s)

    def _advance(self, error_z_m: float, dt_s: float) -> float:
        """:meth:`update` for checked arguments: the grasp controller's tick (a checked pose
        error, its config's time step and rates)."""
        m = self.mass_kg - self.rate * error_z_m * dt_s
        self.mass_kg = min(max(m, self.bounds[0]), self.bounds[1])
        return self.mass_kg
