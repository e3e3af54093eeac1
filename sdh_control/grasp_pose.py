"""Where the approach leaves the hand around a ball-like item: :func:`grasp_pose`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sdh_control.model import FingerGeometry
from sdh_control.tactile import DISTAL_PAD

__all__ = ["GraspPose", "grasp_pose"]


@dataclass(frozen=True)
class GraspPose:
    """Where the approach leaves the hand around a ball-like item (see :func:`grasp_pose`).

    Attributes
    ----------
    proximal_rad: the proximal angle at which the distal phalanx hangs vertical and touches the
        item at its equator (the distal joint at minus that angle).
    contact_m: distance along the distal phalanx from the distal joint to that contact [m].
    geometry: the hand's dimensions it was computed from.
    """

    proximal_rad: float
    contact_m: float
    geometry: FingerGeometry

    def palm_xz(self, centre_xz: tuple[float, float]) -> tuple[float, float]:
        """The palm position [m] that puts the contacts level with the item's centre (x, z)."""
        g = self.geometry
        return (float(centre_xz[0]), float(centre_xz[1] + self.contact_m + g.b + g.c * math.cos(self.proximal_rad)))

    def finger_angles(self, opening_rad: float = 0.0) -> tuple[float, float, float, float]:
        """Finger joint angles (``FINGER_JOINTS`` order) opened by ``opening_rad`` from the
        touching pose, the distal phalanges kept vertical [rad]."""
        th = self.proximal_rad - opening_rad
        return (th, -th, th, -th)


def grasp_pose(geometry: FingerGeometry, radius_m: float) -> GraspPose:
    """The grasp pose for an item of ``radius_m`` (a vision system's size estimate) [m]: the
    distal phalanges vertical, touching the sphere at its equator at the thesis' ``d`` along
    the phalanx, or lower so that the fingertips stay off the floor, within the pad."""
    g = geometry
    s = (g.a - g.e - radius_m) / g.c
    theta = math.asin(max(-0.99, min(0.99, s)))
    d_contact = max(0.02628, g.l2 - radius_m + 0.006)
    pad_end = g.distal_pad_start + DISTAL_PAD.length_m
    return GraspPose(theta, min(d_contact, pad_end - 0.004), g)
