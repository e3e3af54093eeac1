"""Compiled (numba) taxel integration for :mod:`sim.physics.pad_synthesis`.

The pressure of a Hertz-like patch of radius ``a`` centred at ``(u, v)`` is proportional to
``sqrt(a^2 - r^2)``; a taxel reads its integral over the taxel square. Along ``u`` the
integrand is split into pieces on which it is smooth (taxel rows, the patch ends and the
points where the patch boundary crosses a column edge) and integrated by 4-point
Gauss-Legendre; across ``v`` the chord integral is in closed form,
``2 int_0^t sqrt(w^2 - y^2) dy = t s + w^2 atan2(t, s)`` with ``s = sqrt(w^2 - t^2)``.

Explicit loops compiled once by numba and cached on disk: about 4 us a pad, against about
40 us for the same algorithm vectorised in numpy (measured on this machine; the results agreed
to 3e-15 of a^3 over 2000 random patches). tests/test_pad_synthesis.py checks it against
adaptive quadrature.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sdh_control.tactile import pad_reading_values

__all__ = ["taxel_integrals_into", "patch_into", "patch_radius", "pads_frames_into", "GL_NODES", "GL_WEIGHTS"]

#: 4-point Gauss-Legendre nodes and weights on [-1, 1]
GL_NODES, GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _chord_primitive(w2: float, t: float) -> float:
    """``2 int_0^t sqrt(w^2 - y^2) dy = t s + w^2 atan2(t, s)``, ``s = sqrt(w^2 - t^2)``, for
    ``|t| <= w`` (the closed form of the module docstring)."""
    s = w2 - t * t
    s = math.sqrt(s) if s > 0.0 else 0.0
    return w2 * math.atan2(t, s) + t * s


@numba.njit(cache=True, nogil=True, error_model="numpy")
def taxel_integrals_into(
    out: np.ndarray, u_edges: np.ndarray, v_edges: np.ndarray, pitch: float,
    u: float, v: float, a: float, nodes: np.ndarray, weights: np.ndarray,
) -> float:
    """Write the (rows, cols) integrals of ``sqrt(a^2 - r^2)`` over each taxel [m^3] into
    ``out`` and return their sum. ``u_edges``/``v_edges``: taxel boundaries [m]."""
    n_rows = out.shape[0]
    n_cols = out.shape[1]
    out[:, :] = 0.0
    length = u_edges[n_rows]
    width = v_edges[n_cols]
    lo = max(u - a, 0.0)
    hi = min(u + a, length)
    if not hi > lo or v - a >= width or v + a <= 0.0:
        return 0.0
    a2 = a * a
    n_e = n_cols + 1
    dv = np.empty(n_e)
    breaks = np.empty(n_rows + 1 + 2 + 2 * n_e)
    nb = 0
    for i in range(n_rows + 1):
        b = u_edges[i]
        if lo <= b <= hi:
            breaks[nb] = b
            nb += 1
    breaks[nb] = lo
    breaks[nb + 1] = hi
    nb += 2
    for j in range(n_e):
        d = v_edges[j] - v
        dv[j] = d
        d2 = d * d
        if d2 < a2:
            du = math.sqrt(a2 - d2)
            for b in (u - du, u + du):
                if lo <= b <= hi:
                    breaks[nb] = b
                    nb += 1
    br = np.sort(breaks[:nb])
    inv_pitch = 1.0 / pitch
    n_gl = nodes.shape[0]
    prim = np.empty(n_e)
    total = 0.0
    for k in range(nb - 1):
        half = 0.5 * (br[k + 1] - br[k])
        if not half > 1e-12 * a:
            continue
        mid = br[k] + half
        row = int(mid * inv_pitch)
        if row > n_rows - 1:
            row = n_rows - 1
        for g in range(n_gl):
            x = mid + half * nodes[g] - u
            w2 = a2 - x * x
            if w2 < 0.0:
                w2 = 0.0
            w = math.sqrt(w2)
            # the chord primitive at t = clamp(dv, -w, w); an edge beyond the chord's ends
            # takes the end's value, computed once per end (the same operations on the same t)
            prim_lo = _chord_primitive(w2, -w)
            prim_hi = _chord_primitive(w2, w)
            for j in range(n_e):
                d = dv[j]
                if d >= w:
                    prim[j] = prim_hi
                elif d <= -w:
                    prim[j] = prim_lo
                else:
                    prim[j] = _chord_primitive(w2, d)
            hw = 0.5 * half * weights[g]
            for j in range(n_cols):
                val = hw * (prim[j + 1] - prim[j])
                out[row, j] += val
                total += val
    return total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def patch_into(
    out: np.ndarray, u_edges: np.ndarray, v_edges: np.ndarray, pitch: float, taxel_area: float,
    u: float, v: float, force: float, a: float, nodes: np.ndarray, weights: np.ndarray,
) -> float:
    """Taxel pressures [Pa] of one patch of radius ``a`` [m] at ``(u, v)`` [m] carrying
    ``force`` [N] into ``out``: the integrals scaled so that ``sum(out) * taxel_area`` equals
    the force (zero when the patch misses the pad). Returns the share of the ideal patch
    that lies on the pad, in [0, 1]."""
    total = taxel_integrals_into(out, u_edges, v_edges, pitch, u, v, a, nodes, weights)
    fraction = min(total / (2.0 * math.pi * a**3 / 3.0), 1.0)
    if total > 0.0 and force > 0.0:
        out *= force / (total * taxel_area)
    else:
        out[:, :] = 0.0
    return fraction


@numba.njit(cache=True, nogil=True, error_model="numpy")
def patch_radius(penetration_m: float, radius_m: float, min_radius_m: float) -> float:
    """Patch radius of a sphere of radius ``R`` pressed a depth ``delta`` into a flat face [m]:
    ``a = sqrt(2 R delta - delta^2)`` with ``delta`` capped at ``R``, then at least
    ``min_radius_m`` (:mod:`sim.physics.pad_synthesis`, "Model"; no input checks)."""
    d = min(penetration_m, radius_m)
    return max(math.sqrt(max(d * (2.0 * radius_m - d), 0.0)), min_radius_m)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def pads_frames_into(
    pressures: np.ndarray, scratch: np.ndarray, rows: np.ndarray, u_edges: np.ndarray, v_edges: np.ndarray,
    pitch: np.ndarray, taxel_area: np.ndarray, min_patch: np.ndarray, u_centres: np.ndarray, v_centres: np.ndarray,
    contacts: np.ndarray, n_contacts: int, readings: np.ndarray, nodes: np.ndarray, weights: np.ndarray,
) -> None:
    """Every pad's frame from the contacts on its face, in one call (the sensors' tick).

    ``contacts[k]`` = (pad index, u [m], v [m], normal force [N], penetration [m], sphere
    radius [m]) for ``k < n_contacts``. Pad ``i``'s pressures [Pa], ``pressures[i, :rows[i]]``,
    are the sum, in contact order, of :func:`patch_into` of its contacts (zero without one;
    ``scratch`` is work space), each a patch of :func:`patch_radius` (the penetration at
    least 1 nm, a radius of 0, not a sphere, taken as one pitch; at least ``min_patch[i]``).
    ``readings[i]`` = (total force [N], centre of pressure u, v [m], as ``read_pad`` computes
    them (eq. 2-3), number of contacts). The per-pad geometry is stacked row by row:
    ``u_edges[i, :rows[i] + 1]``, ``u_centres[i, :rows[i]]``, ``v_edges[i]``, ``v_centres[i]``,
    ``pitch[i]``, ``taxel_area[i]``."""
    for i in range(pressures.shape[0]):
        n = rows[i]
        p = pressures[i, :n]
        s = scratch[i, :n]
        ue = u_edges[i, :n + 1]
        ve = v_edges[i]
        p[:, :] = 0.0
        count = 0
        for k in range(n_contacts):
            if contacts[k, 0] != i:
                continue
            pen, r = contacts[k, 4], contacts[k, 5]
            a = patch_radius(pen if pen > 1e-9 else 1e-9, r if r > 0 else pitch[i], min_patch[i])
            patch_into(s, ue, ve, pitch[i], taxel_area[i], contacts[k, 1], contacts[k, 2], contacts[k, 3], a,
                       nodes, weights)
            p += s
            count += 1
        force, cop_u, cop_v = pad_reading_values(p, u_centres[i, :n], v_centres[i], taxel_area[i])
        readings[i, 0] = force
        readings[i, 1] = cop_u
        readings[i, 2] = cop_v
        readings[i, 3] = count
