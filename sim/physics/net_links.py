"""The net's spring-damper links between planar bodies, integrated linearly implicitly (stable
at 1 ms; the tensions of all links solved together, compiled)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from sim.physics.planar_body import PlanarBody

__all__ = ["NetLinks", "implicit_link_forces"]


@dataclass(frozen=True, eq=False)
class NetLinks:
    """Spring-damper links between planar bodies, integrated linearly implicitly.

    Each link pulls its two sphere centres together with the tension
    ``T = k (L - rest) + c dL/dt`` [N], evaluated at the *end* of the coming step,
    linearised: with pybullet's semi-implicit Euler (``v' = v + dt M^-1 f``,
    ``x' = x + dt v'``) and ``L' = L + dt u . (v'_b - v'_a)``, the tensions solve

        (I + (k dt + c) dt J M^-1 J^T) T = k (L - rest) + (k dt + c) J (v + dt a_o),

    ``J`` (links x bodies) holding ``+u`` at a link's end b and ``-u`` at its end a, ``M`` the
    bodies' planar inertia (sphere plus the chain's sliders, per axis, from pybullet's link
    masses) and ``a_o`` the acceleration the *other* forces (gravity, contacts, holds) give each
    body, predicted as in the last step: ``(v - v_last) / dt - M^-1 f_link,last``. (Gravity
    gives every body the same acceleration and drops out of ``J``; the prediction carries the
    contacts' and holds' forces, which pybullet solves within the step, so that the links do
    not answer them one step late: without it, ``predict_other_forces=False`` and on the first
    call, the peak stretch as the bag drops into the net is 4.6 mm at 1 ms and 2.8 mm at
    0.5 ms instead of the converged 2.3 mm; with it 2.26 mm at both.) The 22 x 22 system is
    symmetric positive definite and solved by Cholesky, compiled (:func:`implicit_link_forces`).

    Along the links this is backward Euler: stable at any step (a body the step's contacts
    or holds make less mobile than ``M`` says only lowers the effective stiffness), exact at
    rest (``T = k (L - rest)``), and it damps the link modes a step cannot resolve
    (``sqrt(k / m_node) dt = 1.4`` at 1 ms) numerically. The transverse (geometric)
    stiffness ``T / L`` stays explicit: :func:`_check_link_step`.

    Attributes
    ----------
    bodies: those bodies (n,).
    origin_xz: their planar chains' zero (x, z) [m] (n, 2).
    a, b: each link's ends, as indices into ``bodies`` (m,).
    rest_m: rest lengths [m] (m,).
    k_n_per_m, d_n_s_per_m: link stiffness [N/m] and damping [N s/m].
    dt_s: the world's time step [s].
    inv_mass_x, inv_mass_z: 1 / planar inertia of each linked body along x and z [1/kg] (n,).
    """

    bodies: tuple[PlanarBody, ...]
    origin_xz: np.ndarray
    a: np.ndarray
    b: np.ndarray
    rest_m: np.ndarray
    k_n_per_m: float
    d_n_s_per_m: float
    dt_s: float
    inv_mass_x: np.ndarray
    inv_mass_z: np.ndarray
    predict_other_forces: bool = True
    tension_n: np.ndarray = field(init=False, repr=False)
    stretch_m: np.ndarray = field(init=False, repr=False)
    forces_n: np.ndarray = field(init=False, repr=False)
    _w: np.ndarray = field(init=False, repr=False)
    _prev_v: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n, m = len(self.bodies), len(self.rest_m)
        if self.origin_xz.shape != (n, 2):
            raise ValueError("bodies and origin_xz do not describe the same bodies")
        if self.a.shape != (m,) or self.b.shape != (m,) or m < 1:
            raise ValueError("a, b and rest_m do not describe the same links")
        if np.any(self.a < 0) or np.any(self.b < 0) or np.any(self.a >= n) or np.any(self.b >= n) or np.any(self.a == self.b):
            raise ValueError("link ends must be two different linked bodies")
        for name in ("k_n_per_m", "d_n_s_per_m", "dt_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        for name in ("rest_m", "inv_mass_x", "inv_mass_z"):
            v = getattr(self, name)
            if v.shape != ((m,) if name == "rest_m" else (n,)) or not np.all(np.isfinite(v) & (v > 0)):
                raise ValueError(f"{name} must be positive and finite, one per {'link' if name == 'rest_m' else 'body'}")
        object.__setattr__(self, "tension_n", np.zeros(m))
        object.__setattr__(self, "stretch_m", np.zeros(m))
        object.__setattr__(self, "forces_n", np.zeros((n, 2)))
        object.__setattr__(self, "_w", np.zeros((m, m)))
        object.__setattr__(self, "_prev_v", np.zeros((n, 2)))

    def solve(self, state: np.ndarray, follows_last: bool) -> float:
        """Tensions, stretches and body forces for ``state`` (n, 4: x, z [m], vx, vz [m/s]),
        into ``tension_n``, ``stretch_m``, ``forces_n``; returns the largest stretch [m].
        ``follows_last``: ``state`` is one step after the last call's, whose ``forces_n``
        were applied (then the other forces are predicted from that step, if
        ``predict_other_forces``)."""
        return implicit_link_forces(
            state, self.a, self.b, self.rest_m, self.k_n_per_m, self.d_n_s_per_m, self.dt_s,
            self.inv_mass_x, self.inv_mass_z, self._w, self.tension_n, self.stretch_m, self.forces_n,
            self._prev_v, bool(follows_last and self.predict_other_forces),
        )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def implicit_link_forces(
    state: np.ndarray, a: np.ndarray, b: np.ndarray, rest: np.ndarray, k: float, c: float,
    dt: float, inv_mx: np.ndarray, inv_mz: np.ndarray, w: np.ndarray, tension: np.ndarray,
    stretch: np.ndarray, forces: np.ndarray, prev_v: np.ndarray, lag: bool,
) -> float:
    """Link tensions at the linearised end-of-step state (see :class:`NetLinks`).

    ``state`` (n, 4): each linked body's centre ``x, z`` [m] and ``vx, vz`` [m/s]. Writes the
    tensions [N], the current stretches [m] and the net force on each body (n, 2) [N];
    ``w`` (m, m) is scratch. Returns the largest current stretch [m].
    """
    m = a.shape[0]
    n = state.shape[0]
    ux = np.empty(m)
    uz = np.empty(m)
    alpha = k * dt + c
    vx = np.empty(n)
    vz = np.empty(n)
    for i in range(n):
        vx[i] = state[i, 2]
        vz[i] = state[i, 3]
        if lag:  # + dt x (the other forces' acceleration in the last step)
            vx[i] += state[i, 2] - prev_v[i, 0] - dt * inv_mx[i] * forces[i, 0]
            vz[i] += state[i, 3] - prev_v[i, 1] - dt * inv_mz[i] * forces[i, 1]
        prev_v[i, 0] = state[i, 2]
        prev_v[i, 1] = state[i, 3]
    for l in range(m):
        dx = state[b[l], 0] - state[a[l], 0]
        dz = state[b[l], 1] - state[a[l], 1]
        length = math.sqrt(dx * dx + dz * dz)
        ux[l] = dx / length
        uz[l] = dz / length
        stretch[l] = length - rest[l]
        rate = (vx[b[l]] - vx[a[l]]) * ux[l] + (vz[b[l]] - vz[a[l]]) * uz[l]
        tension[l] = k * stretch[l] + alpha * rate  # right-hand side, solved below
    # w = I + alpha dt J M^-1 J^T, J[l] = +u_l on body b[l], -u_l on body a[l]
    for l in range(m):
        for j in range(l, m):
            s = 0.0
            if a[l] == a[j]:
                s += inv_mx[a[l]] * ux[l] * ux[j] + inv_mz[a[l]] * uz[l] * uz[j]
            if b[l] == b[j]:
                s += inv_mx[b[l]] * ux[l] * ux[j] + inv_mz[b[l]] * uz[l] * uz[j]
            if a[l] == b[j]:
                s -= inv_mx[a[l]] * ux[l] * ux[j] + inv_mz[a[l]] * uz[l] * uz[j]
            if b[l] == a[j]:
                s -= inv_mx[b[l]] * ux[l] * ux[j] + inv_mz[b[l]] * uz[l] * uz[j]
            s *= alpha * dt
            if j == l:
                s += 1.0
            w[l, j] = s
            w[j, l] = s
    # Cholesky (w is symmetric positive definite), then two triangular solves, in place
    for j in range(m):
        d = w[j, j]
        for p in range(j):
            d -= w[j, p] * w[j, p]
        d = math.sqrt(d)
        w[j, j] = d
        for i in range(j + 1, m):
            s = w[i, j]
            for p in range(j):
                s -= w[i, p] * w[j, p]
            w[i, j] = s / d
    for i in range(m):
        s = tension[i]
        for p in range(i):
            s -= w[i, p] * tension[p]
        tension[i] = s / w[i, i]
    for i in range(m - 1, -1, -1):
        s = tension[i]
        for p in range(i + 1, m):
            s -= w[p, i] * tension[p]
        tension[i] = s / w[i, i]
    for i in range(n):
        forces[i, 0] = 0.0
        forces[i, 1] = 0.0
    top = -math.inf
    for l in range(m):
        forces[a[l], 0] += tension[l] * ux[l]
        forces[a[l], 1] += tension[l] * uz[l]
        forces[b[l], 0] -= tension[l] * ux[l]
        forces[b[l], 1] -= tension[l] * uz[l]
        if stretch[l] > top:
            top = stretch[l]
    return top
