"""The gripper description, shipped as package data ``sdh_control.urdf``.

``sdh_planar.urdf`` is the single source of geometry and inertia for both the Pinocchio
model (``sdh_control.model``) and the pybullet world (``sim.physics.world``).
"""

from importlib.resources import files
from pathlib import Path

__all__ = ["DEFAULT_URDF", "urdf_path"]


def urdf_path(name: str = "sdh_planar.urdf") -> Path:
    """Path of a shipped URDF file (works from a checkout and from an installed copy)."""
    return Path(str(files(__name__) / name))


DEFAULT_URDF = urdf_path()
