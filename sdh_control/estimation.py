"""Object state estimated from what a gripper measures: joint angles and velocities and the
pads' centres of pressure (no vision, no simulator truth).

The object frame is the thesis' grasp frame (Fig. 3-6): its origin midway between the two
contact points (each finger's COP), its angle ``phi`` that of the line from the finger-1
contact to the finger-2 contact, about the plane normal ``-y``. Its twist follows from the
fundamental grasping constraint (eq. 3-60): the contact points move with the fingers,
``v_c = J_h theta_dot + J_carriage p_dot = G^T zeta``, so ``zeta = (G^+)^T v_c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sdh_control.grasp_kinematics import GraspKinematics, grasp_kinematics
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel, PadPoint

__all__ = ["ObjectEstimate", "ObjectEstimator", "finger_contacts"]


def finger_contacts(meas: Measurement) -> tuple[PadPoint | None, PadPoint | None]:
    """Each finger's contact as the COP of its more loaded pad in contact (None if neither)."""
    out: list[PadPoint | None] = []
    for finger in (1, 2):
        prox, dist = meas.pads[2 * (finger - 1)], meas.pads[2 * (finger - 1) + 1]
        best = None
        if dist.in_contact and (not prox.in_contact or dist.force_n >= prox.force_n):
            best = PadPoint(f"f{finger}_distal_pad", dist.cop_m[0], dist.cop_m[1])
        elif prox.in_contact:
            best = PadPoint(f"f{finger}_proximal_pad", prox.cop_m[0], prox.cop_m[1])
        out.append(best)
    return out[0], out[1]


@dataclass(frozen=True)
class ObjectEstimate:
    """Estimated planar object state.

    Attributes
    ----------
    valid: both fingers feel contact (otherwise pose and twist are NaN).
    pose: (x [m], z [m], phi [rad]) in the world.
    twist: (vx, vz [m/s], omega [rad/s]).
    contacts: the contact points used (finger 1, finger 2).
    kinematics: the grasp kinematics at those contacts (None when not valid).
    """

    valid: bool
    pose: np.ndarray
    twist: np.ndarray
    contacts: tuple[PadPoint | None, PadPoint | None]
    kinematics: GraspKinematics | None


_NAN3 = np.full(3, np.nan)


class ObjectEstimator:
    """Estimate the grasped object's pose and twist from a :class:`Measurement`."""

    def __init__(self, model: HandModel) -> None:
        self.model = model

    def estimate(self, meas: Measurement) -> ObjectEstimate:
        contacts = finger_contacts(meas)
        if contacts[0] is None or contacts[1] is None:
            return ObjectEstimate(False, _NAN3.copy(), _NAN3.copy(), contacts, None)
        model = self.model
        model.update(meas.q, meas.v)
        kin = grasp_kinematics(model, (contacts[0], contacts[1]))
        d = kin.points[1] - kin.points[0]
        phi = math.atan2(d[2], d[0])
        centre = kin.object_position
        v_contacts = kin.J @ meas.v[model.finger_idx] + kin.J_carriage @ meas.v[model.carriage_idx]
        twist = np.linalg.pinv(kin.G).T @ v_contacts
        return ObjectEstimate(True, np.array([centre[0], centre[2], phi]), twist, contacts, kin)
