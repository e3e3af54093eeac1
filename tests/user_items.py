"""Shared test data: the text of a user product file with one ball (the TOML format of
sim/data/inventory.toml), for the tests of the product loader, the pick CLI and sweeps."""

from __future__ import annotations

__all__ = ["ball_toml"]

_BALL = """\
[products.{pid}]
kind = "ball"
name = "{name}"
description = "{description}"
mass_kg = {mass}
radius_m = {radius}
stiffness_n_per_m = {k}
damping_n_s_per_m = {d}
gripper_friction = {{ mu_static = 1.0, mu_kinetic = 0.8 }}
"""


def ball_toml(
    pid: str = "foo", *, name: str = "Test ball", description: str = "a test item",
    mass: object = "0.25", radius: object = "0.05", k: object = "6874.0", d: object = "67.8",
) -> str:
    """``[products.<pid>]`` of a ball; the values are written as given (numbers or text)."""
    return _BALL.format(pid=pid, name=name, description=description, mass=mass, radius=radius, k=k, d=d)
