"""Parameters of the physics world and of its pick and place boxes (SPEC section 7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sdh_control.tactile import SlipFilterParams
from sdh_control.validation import require_positive

__all__ = ["BoxGeometry", "WorldConfig"]


@dataclass(frozen=True)
class BoxGeometry:
    """A transport storage unit (TSU) in the plane: floor and two walls [m].

    The thesis' TSU is 600 x 400 x 300 mm; its plane section is 600 x 300 mm. The floor's top
    face is at ``z = floor_z``; walls are ``wall_thickness_m`` thick outside the 600 mm.
    """

    centre_x_m: float
    floor_z_m: float = 0.0
    length_m: float = 0.600
    height_m: float = 0.300
    depth_m: float = 0.400
    wall_thickness_m: float = 0.010

    def __post_init__(self) -> None:
        for name in ("length_m", "height_m", "depth_m", "wall_thickness_m"):
            require_positive(getattr(self, name), name)


@dataclass(frozen=True)
class WorldConfig:
    """Parameters of the physics world.

    Attributes
    ----------
    dt_s: physics time step [s] (default 0.5 ms); accepted range 0.1 ms to 5 ms.
    gui: open pybullet's GUI instead of a DIRECT client.
    solver_iterations: constraint solver iterations per step.
    gravity_m_s2: gravity along z [m/s^2].
    box_spacing_m: distance between the pick and place box centres [m] (0.96).
    floor_friction: ``lateralFriction`` of the box floors and walls.
    """

    dt_s: float = 1.0 / SlipFilterParams.rate_hz  # one physics step per control tick (0.5 ms)
    gui: bool = False
    solver_iterations: int = 50
    gravity_m_s2: float = -9.81
    box_spacing_m: float = 0.96
    floor_friction: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.dt_s, (int, float)) and math.isfinite(self.dt_s) and 1e-4 <= self.dt_s <= 5e-3):
            raise ValueError(f"dt_s must be between 0.0001 and 0.005 s, got {self.dt_s!r}")
        if not (isinstance(self.solver_iterations, int) and self.solver_iterations >= 1):
            raise ValueError(f"solver_iterations must be a positive integer, got {self.solver_iterations!r}")
        if not math.isfinite(self.gravity_m_s2):
            raise ValueError(f"gravity_m_s2 must be finite, got {self.gravity_m_s2!r}")
        require_positive(self.box_spacing_m, "box_spacing_m")
        require_positive(self.floor_friction, "floor_friction")
