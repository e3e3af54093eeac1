"""The simulator's grasp monitor: what only the simulator can see of a pick.

Every control tick, after the torques are sent and before the physics step, the scenario asks
it two things the controller cannot know (the controller's own loss detection, a finger
without pad contact for ``loss_window_s``, is in :class:`sdh_control.sequencer.PickSequence`):

- :meth:`GraspMonitor.divergence`: the simulation diverged (a non-finite state, or a contact
  penetrating beyond half the item's grip radius); the run stops and is reported as
  diverged;
- :meth:`GraspMonitor.dropped`: the item's true centre is below the fingertips (ground truth:
  it fell out of the hand even if a pad still touches something).
"""

from __future__ import annotations

import math

from sdh_control.model import FingerGeometry

__all__ = ["GraspMonitor", "LOST_BELOW_FINGERTIPS"]

LOST_BELOW_FINGERTIPS = "item dropped below the fingertips"


class GraspMonitor:
    """Divergence and truth-based loss checks of one run.

    Parameters
    ----------
    radius_m: the item's true grip radius [m].
    geometry: the hand's dimensions (the fingertips hang ``b + c + l2`` below the palm at
        most).
    """

    def __init__(self, radius_m: float, geometry: FingerGeometry) -> None:
        self.radius_m = float(radius_m)
        self.tip_drop_m = geometry.b + geometry.c + geometry.l2

    def divergence(self, t: float, centre: list[float], q: list[float], tau: list[float], penetration_m: float) -> str | None:
        """Why the simulation diverged at ``t`` [s], or None: ``centre`` the gripped sphere's
        world centre [m], ``q`` the joint positions, ``tau`` the finger torques sent, as
        plain floats (cheaper to check), ``penetration_m`` the deepest gripper contact [m]."""
        if not math.isfinite(sum(centre) + sum(tau) + sum(q)):
            return f"non-finite state at t = {t:.4f} s"
        if penetration_m > 0.5 * self.radius_m:
            return f"penetration {penetration_m * 1000:.1f} mm exceeds half the item radius at t = {t:.4f} s"
        return None

    def dropped(self, centre: list[float], q: list[float]) -> bool:
        """The gripped sphere's centre (world x, y, z) [m] is below the lowest a fingertip can
        reach with the palm at ``q[1]`` [m]."""
        return centre[2] < q[1] - self.tip_drop_m
