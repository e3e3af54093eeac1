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

__all__ = ["taxel_integrals_into", "patch_into", "pad_frame_into", "pad_frame_one", "GL_NODES", "GL_WEIGHTS"]

#: 4-point Gauss-Legendre nodes and weights on [-1, 1]
GL_NODES, GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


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
            for j in range(n_e):
                t = min(max(dv[j], -w), w)
                s = w2 - t * t
                s = math.sqrt(s) if s > 0.0 else 0.0
                prim[j] = w2 * math.atan2(t, s) + t * s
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
def pad_frame_into(
    p: np.ndarray, scratch: np.ndarray, u_edges: np.ndarray, v_edges: np.ndarray, pitch: float,
    taxel_area: float, u_centres: np.ndarray, v_centres: np.ndarray, patches: np.ndarray,
    nodes: np.ndarray, weights: np.ndarray,
) -> tuple[float, float, float]:
    """One pad's frame from its contacts in one call: the sum of :func:`patch_into` of each
    row ``(u, v, force, a)`` of ``patches`` into ``p`` [Pa] (``scratch`` is work space), then
    its total force [N] and centre of pressure (u, v) [m] as ``read_pad`` computes them."""
    p[:, :] = 0.0
    for k in range(patches.shape[0]):
        patch_into(scratch, u_edges, v_edges, pitch, taxel_area, patches[k, 0], patches[k, 1],
                   patches[k, 2], patches[k, 3], nodes, weights)
        p += scratch
    return pad_reading_values(p, u_centres, v_centres, taxel_area)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def pad_frame_one(
    p: np.ndarray, scratch: np.ndarray, u_edges: np.ndarray, v_edges: np.ndarray, pitch: float,
    taxel_area: float, u_centres: np.ndarray, v_centres: np.ndarray, u: float, v: float, force: float,
    a: float, nodes: np.ndarray, weights: np.ndarray,
) -> tuple[float, float, float]:
    """:func:`pad_frame_into` of a single patch given as scalars (the usual case, one contact
    on the pad: no patch array to build); the same operations, so the same bits."""
    p[:, :] = 0.0
    patch_into(scratch, u_edges, v_edges, pitch, taxel_area, u, v, force, a, nodes, weights)
    p += scratch
    return pad_reading_values(p, u_centres, v_centres, taxel_area)
