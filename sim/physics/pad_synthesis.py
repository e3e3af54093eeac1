"""Taxel pressures synthesised from the simulator's single contact point on a pad.

pybullet reports one contact point per finger-item pair, with a normal force and a penetration
and no spatial distribution (SPEC section 7, measured facts). A real pad measures a pressure
field; this module makes one, so the controller can use the same ``read_pad`` path as with a
real SDH. Lives in ``sim`` because it stands in for the physical sensor; the taxel integration is
compiled (:mod:`sim.physics.pad_kernel`).

Model
-----
- Patch radius: a sphere of radius ``R`` pressed a depth ``delta`` into a flat face touches it
  over a disc of radius ``a = sqrt(2 R delta - delta^2)`` (``delta`` is capped at ``R``, where
  ``a = R``). It is floored at ``min_patch_radius_m`` (default ``0.75 pitch`` = 2.55 mm on the
  SDH pads), standing in for the spreading of the pad's elastic cover. Why 0.75 and not a
  quarter pitch: the taxel-centre COP of a Hertz patch of radius ``a`` is off the true centre
  by up to 0.27 pitch (0.92 mm) for ``a = pitch / 4`` (a small patch inside one taxel reads as
  that taxel's centre, so a sliding point contact gives a staircase COP and slip spikes),
  0.10 pitch for ``a = pitch / 2`` and 0.013 pitch (0.045 mm) for ``a = 0.75 pitch``; the COP's
  rate then follows the contact's within about +-11 % (1D analysis of the binned parabolic
  marginal, reproduced in tests/test_pad_synthesis.py).
- Profile: Hertz, ``p(r) = p0 sqrt(1 - r^2 / a^2)`` for ``r < a`` (an elastic sphere on a flat).
- Taxel values: the profile is integrated over each taxel's square (exactly in ``v`` by the
  closed-form chord integral, by Gauss-Legendre in ``u`` on pieces split at every point where
  the integrand has a kink: taxel edges, patch ends, and where the patch boundary crosses a
  column edge; 4 nodes a piece), then divided by the taxel area: the taxel's mean pressure
  [Pa]. Per-taxel error is about 1e-5 of the force (checked against adaptive quadrature).
- Force: the pressures are scaled so that ``sum(p) * taxel_area`` equals the given normal force
  exactly (float rounding). When the patch is partly off the pad, the FULL force is put on the
  on-pad part (the pad carries the whole contact load; the item bulges around the edge) and
  ``PatchSynthesis.on_pad_fraction`` reports the share of the ideal patch that lies on the pad.
  A patch entirely off the pad gives zero pressures.
- Optional sensor realism (``SensorNoise``): additive Gaussian noise, saturation and
  quantisation, driven by a caller-supplied seeded ``numpy.random.Generator`` (deterministic).
  Default: none, and then force is conserved exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sdh_control.tactile import PadGeometry
from sdh_control.validation import require_finite, require_nonnegative, require_positive
from sim.physics.pad_kernel import GL_NODES, GL_WEIGHTS, patch_into, patch_radius

__all__ = [
    "MIN_PATCH_RADIUS_PITCHES",
    "SensorNoise",
    "PatchSynthesis",
    "contact_patch_radius",
    "patch_radius_unchecked",
    "synthesise_patch",
    "synthesise_pressures",
]

MIN_PATCH_RADIUS_PITCHES: float = 0.75
"""Default floor on the patch radius, in taxel pitches (see the module docstring)."""





@dataclass(frozen=True)
class SensorNoise:
    """Sensor imperfections applied to synthesised pressures.

    Attributes
    ----------
    std_pa : float
        Standard deviation of additive Gaussian noise per taxel [Pa] (0: none).
    quantisation_pa : float
        Quantisation step [Pa]; values are rounded to the nearest multiple (0: none).
    full_scale_pa : float
        Saturation pressure [Pa] (``inf``: none). Readings are also clipped at 0 (a capacitive
        cell cannot report tension). The DSA 9205's full scale is *unverified* here.
    """

    std_pa: float = 0.0
    quantisation_pa: float = 0.0
    full_scale_pa: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "std_pa", require_nonnegative(self.std_pa, "std_pa"))
        object.__setattr__(
            self, "quantisation_pa", require_nonnegative(self.quantisation_pa, "quantisation_pa")
        )
        fs = float(self.full_scale_pa)
        if not (fs > 0.0) or math.isnan(fs):
            raise ValueError(f"full_scale_pa must be positive (inf allowed), got {fs!r}")
        object.__setattr__(self, "full_scale_pa", fs)

    @property
    def is_ideal(self) -> bool:
        """True when applying it changes nothing (no noise, quantisation or saturation)."""
        return self.std_pa == 0.0 and self.quantisation_pa == 0.0 and math.isinf(
            self.full_scale_pa
        )

    def apply(self, pressures_pa: NDArray[np.float64], rng: np.random.Generator | None) -> None:
        """Corrupt ``pressures_pa`` [Pa] in place: noise, clip to ``[0, full_scale]``, quantise.

        Raises ValueError if ``std_pa > 0`` and no generator is given.
        """
        if self.std_pa > 0.0:
            if not isinstance(rng, np.random.Generator):
                raise ValueError("rng must be a numpy Generator when std_pa > 0")
            pressures_pa += rng.normal(0.0, self.std_pa, size=pressures_pa.shape)
        np.clip(pressures_pa, 0.0, self.full_scale_pa, out=pressures_pa)
        if self.quantisation_pa > 0.0:
            q = self.quantisation_pa
            np.multiply(np.rint(pressures_pa / q), q, out=pressures_pa)


@dataclass(frozen=True, eq=False)
class PatchSynthesis:
    """Result of ``synthesise_patch``.

    Attributes
    ----------
    pressures_pa : ndarray, shape (rows, cols)
        Taxel mean pressures [Pa] (the ``out`` buffer when one was given).
    patch_radius_m : float
        Patch radius used, after the floor [m].
    on_pad_fraction : float
        Share of the ideal Hertz patch's load that lies on the pad, in ``[0, 1]``; the full
        force is nevertheless put on the pad when it is > 0.
    """

    pressures_pa: NDArray[np.float64]
    patch_radius_m: float
    on_pad_fraction: float


def contact_patch_radius(
    penetration_m: float, radius_m: float, min_radius_m: float = 0.0
) -> float:
    """Patch radius of a sphere pressed into a flat face [m].

    ``a = sqrt(2 R delta - delta^2)`` with ``delta`` capped at ``R``, then ``max(a, min_radius_m)``.
    """
    d = require_nonnegative(penetration_m, "penetration_m")
    r = require_positive(radius_m, "radius_m")
    floor = require_nonnegative(min_radius_m, "min_radius_m")
    return patch_radius_unchecked(d, r, floor)


#: :func:`contact_patch_radius` without input checks [m] (compiled: the sensors' synthesis
#: kernel computes every patch's radius with it)
patch_radius_unchecked = patch_radius


def synthesise_patch(
    geometry: PadGeometry,
    u_m: float,
    v_m: float,
    force_n: float,
    penetration_m: float,
    radius_m: float,
    *,
    min_patch_radius_m: float | None = None,
    out: NDArray[np.float64] | None = None,
    noise: SensorNoise | None = None,
    rng: np.random.Generator | None = None,
) -> PatchSynthesis:
    """Taxel pressures of one contact on a pad, with patch radius and on-pad fraction.

    Parameters
    ----------
    geometry : PadGeometry
        The pad.
    u_m, v_m : float
        Contact point in pad coordinates [m] (may lie off the pad).
    force_n : float
        Normal force [N], >= 0.
    penetration_m : float
        Penetration depth ``delta`` [m], >= 0.
    radius_m : float
        Item radius of curvature ``R`` at the contact [m], > 0.
    min_patch_radius_m : float, optional
        Floor on the patch radius [m], > 0; default ``MIN_PATCH_RADIUS_PITCHES * pitch``.
    out : ndarray, shape (rows, cols), float64, optional
        Buffer written in place and returned.
    noise : SensorNoise, optional
        Sensor imperfections (default none).
    rng : numpy.random.Generator, optional
        Required when ``noise.std_pa > 0``.
    """
    if not isinstance(geometry, PadGeometry):
        raise ValueError(f"geometry must be a PadGeometry, got {type(geometry).__name__}")
    u = require_finite(u_m, "u_m")
    v = require_finite(v_m, "v_m")
    f = require_nonnegative(force_n, "force_n")
    if min_patch_radius_m is None:
        floor = MIN_PATCH_RADIUS_PITCHES * geometry.pitch_m
    else:
        floor = require_positive(min_patch_radius_m, "min_patch_radius_m")
    a = contact_patch_radius(penetration_m, radius_m, floor)
    if out is None:
        out = np.empty((geometry.rows, geometry.cols))
    elif (
        not isinstance(out, np.ndarray)
        or out.shape != (geometry.rows, geometry.cols)
        or out.dtype != np.float64
    ):
        raise ValueError(
            f"out must be a float64 array of shape {(geometry.rows, geometry.cols)}"
        )
    fraction = patch_into(
        out, geometry.u_edges_m, geometry.v_edges_m, geometry.pitch_m, geometry.taxel_area_m2,
        u, v, f, a, GL_NODES, GL_WEIGHTS,
    )
    if noise is not None and not noise.is_ideal:
        noise.apply(out, rng)
    return PatchSynthesis(out, a, fraction)


def synthesise_pressures(
    geometry: PadGeometry,
    u_m: float,
    v_m: float,
    force_n: float,
    penetration_m: float,
    radius_m: float,
    **options,
) -> NDArray[np.float64]:
    """(rows, cols) taxel pressures [Pa] of one contact: ``synthesise_patch(...)`` with the
    same arguments and keyword options (``min_patch_radius_m``, ``out``, ``noise``, ``rng``),
    its ``pressures_pa`` alone."""
    return synthesise_patch(geometry, u_m, v_m, force_n, penetration_m, radius_m, **options).pressures_pa
