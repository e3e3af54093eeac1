"""Screw-theory grasp model: contact frames, grasp matrix, friction cone, quality, force bounds.

Thesis chapter 3 (eqs 3-14, 3-43 to 3-53, 3-81) and section 4-1 (eqs 4-3 to 4-5,
4-12 to 4-14, 6-4); SPEC sections 4 and 5. Frames and signs follow docs/conventions.md:

- contact frame ``R_i``: columns (inward normal ``n``, in-plane tangent ``t = b x n``,
  ``b = n_p = -y``), expressed in the object frame;
- wrenches are ordered (force; moment) = ``(fx, fy, fz, mx, my, mz)``, twists (v; omega);
- planar rows ``(x, z, rot about n_p = -y)`` = ``(fx, fz, -my)`` (thesis ``H([1:2,6],:)``);
- planar contact forces per contact: ``(f_normal, f_tangent)``.

Contact ``i`` with pose ``(R_i, p_i)`` in the object frame maps its contact force
``f_i`` (contact coordinates, point contact with friction ``B_i = [I3; 0]``) to the object
wrench ``F_oi = G_i f_i`` with ``G_i = [R_i; hat(p_i) R_i]``: the first three columns of
the dual action (wrench transform) of the SE(3) element ``(R_i, p_i)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PLANE_NORMAL",
    "PLANAR_ROWS",
    "contact_rotation",
    "grasp_matrix",
    "planar_wrench_rows",
    "planar_contact_columns",
    "planar_contact_rows",
    "planar_grasp_matrix",
    "in_friction_cone",
    "hand_object_jacobian",
    "GraspQuality",
    "grasp_quality",
    "isotropy_3",
    "gqm_percent",
    "time_above",
    "gqm_percent_comb",
    "ForceBounds",
    "force_bounds",
    "internal_force",
    "internal_force_in_null_space",
]

PLANE_NORMAL: NDArray[np.float64] = np.array([0.0, -1.0, 0.0])
"""Plane normal ``n_p = -y`` (out of the page); positive planar rotations are about it."""

PLANAR_ROWS: NDArray[np.float64] = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, -1.0, 0.0],
    ]
)
"""(3, 6) selection: a 6-wrench ``(fx, fy, fz, mx, my, mz)`` -> planar ``(fx, fz, -my)``.

The same matrix maps a twist ``(v; omega)`` to ``(vx, vz, omega about -y)``.
"""

_ROT_TOL = 1e-6


def _as_finite(x: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {x!r}") from exc
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN/inf), got {arr!r}")
    return arr


def _check_positive(value: float, name: str, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number, got {value!r}") from exc
    ok = math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {kind} and finite, got {value!r}")
    return v


# --------------------------------------------------------------------------- contact frames


def contact_rotation(
    normal: ArrayLike, plane_normal: ArrayLike = (0.0, -1.0, 0.0), tol: float = 1e-6
) -> NDArray[np.float64]:
    """Contact frame rotation for a planar contact.

    Parameters
    ----------
    normal : (3,) inward contact normal in the object frame (pushing into the object);
        must be unit length and orthogonal to ``plane_normal`` within ``tol``.
    plane_normal : (3,) unit plane normal ``b`` (default ``n_p = -y``).
    tol : tolerance on the unit-norm and in-plane checks.

    Returns
    -------
    (3, 3) rotation with columns ``(n, t = b x n, b)``. For ``n = +x``: ``t = +z``;
    for ``n = -x``: ``t = -z``.
    """
    n = _as_finite(normal, "normal").reshape(-1)
    b = _as_finite(plane_normal, "plane_normal").reshape(-1)
    if n.shape != (3,):
        raise ValueError(f"normal must have 3 components, got shape {n.shape}")
    if b.shape != (3,):
        raise ValueError(f"plane_normal must have 3 components, got shape {b.shape}")
    if abs(np.linalg.norm(b) - 1.0) > tol:
        raise ValueError(f"plane_normal must be a unit vector, got norm {np.linalg.norm(b)}")
    if abs(np.linalg.norm(n) - 1.0) > tol:
        raise ValueError(f"normal must be a unit vector, got norm {np.linalg.norm(n)}")
    if abs(float(n @ b)) > tol:
        raise ValueError(f"normal must lie in the plane (normal . plane_normal = {n @ b})")
    b = b / np.linalg.norm(b)
    n = n - (n @ b) * b
    n = n / np.linalg.norm(n)
    t = np.cross(b, n)
    return np.column_stack((n, t, b))


# --------------------------------------------------------------------------- grasp matrix


def grasp_matrix(positions: ArrayLike, rotations: ArrayLike) -> NDArray[np.float64]:
    """Grasp matrix ``G = [G_1 ... G_k]`` for point contacts with friction (eqs 3-46 to 3-50).

    Parameters
    ----------
    positions : (k, 3) contact positions in the object frame [m].
    rotations : (k, 3, 3) contact frame rotations in the object frame (first column =
        inward normal), proper rotations within 1e-6.

    Returns
    -------
    (6, 3k) ``G`` with ``G_i = [R_i; hat(p_i) R_i]``; ``F_o = G f`` with ``F_o`` ordered
    (force [N]; moment [N m]) and ``f`` the stacked contact-frame forces [N].
    """
    p = _as_finite(positions, "positions")
    R = _as_finite(rotations, "rotations")
    if p.ndim == 1:
        p = p.reshape(1, -1)
    if R.ndim == 2:
        R = R.reshape(1, *R.shape)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (k, 3), got {p.shape}")
    if R.ndim != 3 or R.shape[1:] != (3, 3):
        raise ValueError(f"rotations must have shape (k, 3, 3), got {R.shape}")
    if R.shape[0] != p.shape[0]:
        raise ValueError(
            f"rotations ({R.shape[0]}) and positions ({p.shape[0]}) must count the same contacts"
        )
    k = p.shape[0]
    G = np.empty((6, 3 * k))
    for i in range(k):
        Ri = R[i]
        if not np.allclose(Ri.T @ Ri, np.eye(3), atol=_ROT_TOL) or np.linalg.det(Ri) < 0.0:
            raise ValueError(f"rotations[{i}] must be a proper rotation matrix")
        # Dual action of (R_i, p_i) on a wrench in contact coordinates, times B_i = [I3; 0].
        G[:, 3 * i : 3 * i + 3] = pin.SE3(Ri, p[i]).toDualActionMatrix()[:, :3]
    return G


def planar_wrench_rows(G_or_H: ArrayLike) -> NDArray[np.float64]:
    """Planar rows ``(fx, fz, -my)`` of a 6-row matrix or 6-vector (``PLANAR_ROWS @ X``)."""
    X = _as_finite(G_or_H, "G_or_H")
    if X.shape[0] != 6:
        raise ValueError(f"G_or_H must have 6 rows (wrench/twist space), got shape {X.shape}")
    return PLANAR_ROWS @ X


def _planar_contact_index(n3: int, name: str) -> NDArray[np.intp]:
    if n3 % 3 != 0:
        raise ValueError(f"{name} must have 3 entries per contact, got {n3}")
    k = n3 // 3
    return (3 * np.arange(k)[:, None] + np.array([0, 1])[None, :]).reshape(-1)


def planar_contact_columns(M: ArrayLike) -> NDArray[np.float64]:
    """Columns (normal, tangent) of each contact of a (rows, 3k) matrix such as G -> (rows, 2k)."""
    X = _as_finite(M, "M")
    if X.ndim != 2:
        raise ValueError(f"M must be 2-D, got shape {X.shape}")
    return X[:, _planar_contact_index(X.shape[1], "M columns")]


def planar_contact_rows(M: ArrayLike) -> NDArray[np.float64]:
    """Rows (normal, tangent) of each contact of a (3k, n) matrix such as J_h -> (2k, n).

    Also takes a stacked contact-force vector (3k,) -> (2k,).
    """
    X = _as_finite(M, "M")
    if X.ndim not in (1, 2):
        raise ValueError(f"M must be 1-D or 2-D, got shape {X.shape}")
    return X[_planar_contact_index(X.shape[0], "M rows")]


def planar_grasp_matrix(positions: ArrayLike, rotations: ArrayLike) -> NDArray[np.float64]:
    """Planar grasp matrix (3, 2k): rows ``(fx, fz, rot about -y)``, columns (normal, tangent)
    per contact; see :func:`grasp_matrix` for the arguments."""
    return planar_wrench_rows(planar_contact_columns(grasp_matrix(positions, rotations)))


# --------------------------------------------------------------------------- friction cone


def in_friction_cone(f: ArrayLike, mu: float, tol: float = 1e-9) -> bool | NDArray[np.bool_]:
    """Friction cone test (eq. 3-45): ``sqrt(f2^2 + f3^2) <= mu f1`` and ``f1 >= 0``.

    Parameters
    ----------
    f : contact force(s) in contact coordinates [N]: (3,) or planar (2,) for one contact,
        (k, 3) or (k, 2) for several.
    mu : friction coefficient [-], non-negative.
    tol : slack [N] on both inequalities.

    Returns
    -------
    ``bool`` for one contact, a (k,) boolean array for several.
    """
    mu_v = _check_positive(mu, "mu", allow_zero=True)
    tol_v = _check_positive(tol, "tol", allow_zero=True)
    F = _as_finite(f, "f")
    if F.ndim not in (1, 2) or F.shape[-1] not in (2, 3):
        raise ValueError(f"f must have shape (3,), (2,), (k, 3) or (k, 2), got {F.shape}")
    fn = F[..., 0]
    ft = np.linalg.norm(F[..., 1:], axis=-1)
    inside = (fn >= -tol_v) & (ft <= mu_v * fn + tol_v)
    return bool(inside) if F.ndim == 1 else inside


# --------------------------------------------------------------------------- hand-object Jacobian


def hand_object_jacobian(G: ArrayLike, J_h: ArrayLike, rcond: float = 1e-12) -> NDArray[np.float64]:
    """Hand-object Jacobian ``H = (G^+)^T J_h`` (eq. 3-14).

    Parameters
    ----------
    G : (d, m) grasp matrix, full (6, 3k) or planar (3, 2k).
    J_h : (m, n) hand Jacobian in contact coordinates [m] (rows matching G's columns).
    rcond : relative cut-off for small singular values in the pseudo-inverse.

    Returns
    -------
    (d, n) ``H``, with ``zeta = H theta_dot`` and ``tau = H^T F_o``.
    """
    Gm = _as_finite(G, "G")
    Jm = _as_finite(J_h, "J_h")
    if Gm.ndim != 2 or Jm.ndim != 2:
        raise ValueError(f"G and J_h must be 2-D, got shapes {Gm.shape} and {Jm.shape}")
    if Gm.shape[1] != Jm.shape[0]:
        raise ValueError(
            f"J_h must have one row per column of G: G is {Gm.shape}, J_h is {Jm.shape}"
        )
    return np.linalg.pinv(Gm, rcond=rcond).T @ Jm


# --------------------------------------------------------------------------- grasp quality


@dataclass(frozen=True)
class GraspQuality:
    """Grasp quality measures of a hand-object Jacobian (thesis eqs 4-3 to 4-5).

    Attributes
    ----------
    q1 : smallest singular value of H [m].
    q2 : grasp isotropy index sigma_min / sigma_max in [0, 1] (the GQM) [-].
    q3 : sqrt(det(H H^T)) = product of the singular values (manipulability volume).
    singular_values : singular values of H, descending (zeros padded if H has more rows
        than columns).
    """

    q1: float
    q2: float
    q3: float
    singular_values: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("q1", "q3"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {v!r}")
        if not (isinstance(self.q2, (int, float)) and 0.0 <= self.q2 <= 1.0 + 1e-12):
            raise ValueError(f"q2 must be in [0, 1], got {self.q2!r}")
        if any(not math.isfinite(s) or s < 0.0 for s in self.singular_values):
            raise ValueError(f"singular_values must be non-negative and finite, got {self.singular_values!r}")

    @property
    def gqm(self) -> float:
        """The grasp quality measure used throughout (``q2``)."""
        return self.q2


def grasp_quality(H_planar: ArrayLike) -> GraspQuality:
    """Grasp quality of H (use the planar rows ``(x, z, rot)``, shape (3, n), in the plane).

    A zero H gives ``q2 = 0`` (degenerate grasp).
    """
    H = _as_finite(H_planar, "H_planar")
    if H.ndim != 2:
        raise ValueError(f"H_planar must be 2-D, got shape {H.shape}")
    d, n = H.shape
    s = np.linalg.svd(H, compute_uv=False)
    if d > n:
        s = np.concatenate((s, np.zeros(d - n)))
    s_max, s_min = float(s[0]), float(s[-1])
    q2 = min(s_min / s_max, 1.0) if s_max > 0.0 else 0.0
    return GraspQuality(
        q1=s_min, q2=q2, q3=float(np.prod(s)), singular_values=tuple(float(v) for v in s)
    )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def isotropy_3(H: NDArray[np.float64]) -> float:
    """Q2 = sigma_min / sigma_max of a 3 x n matrix, from the eigenvalues of the symmetric
    3 x 3 ``H H^T`` in closed form (Smith's trigonometric method); a fast path for the control
    loop (compiled), equal to :func:`grasp_quality`'s ``q2`` to 1e-6 absolute and its square
    to 1e-7 (tested). Generic H agree to about 1e-11; a rank-deficient H (e.g. both contacts
    on proximal pads) gives up to about 6e-8 instead of 0; two equal smallest singular values
    cost half the digits (up to about 3e-7 on Q2, 8e-9 on Q2^2).
    No input checks."""
    a = np.zeros((3, 3))
    for r in range(3):
        for c in range(r, 3):
            acc = 0.0
            for k in range(H.shape[1]):
                acc += H[r, k] * H[c, k]
            a[r, c] = acc
    a00, a01, a02, a11, a12, a22 = a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    if p1 <= 1e-30 * (q * q + 1e-300):
        ev = (min(a00, a11, a22), 0.0, max(a00, a11, a22))
    else:
        p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
        p = math.sqrt(p2 / 6.0)
        b00, b11, b22 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p
        b01, b02, b12 = a01 / p, a02 / p, a12 / p
        r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
        phi = math.acos(max(-1.0, min(1.0, r))) / 3.0
        e1 = q + 2.0 * p * math.cos(phi)
        e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
        ev = (e3, 3.0 * q - e1 - e3, e1)
    lo, hi = max(ev[0], 0.0), ev[2]
    return math.sqrt(lo / hi) if hi > 0.0 else 0.0


def gqm_percent(gqm_series_or_means: ArrayLike, gqm_max: float) -> NDArray[np.float64] | float:
    """GQM% = 100 * GQM / gqm_max [%] (thesis 6-1-1); gqm_max is the maximum over a sweep.

    Returns a float for a scalar input, else an array of the input's shape.
    """
    g_max = _check_positive(gqm_max, "gqm_max")
    g = _as_finite(gqm_series_or_means, "gqm_series_or_means")
    if np.any(g < 0.0):
        raise ValueError("gqm_series_or_means must be non-negative")
    out = 100.0 * g / g_max
    return float(out) if out.ndim == 0 else out


def time_above(
    gqm_percent_series: ArrayLike,
    threshold: float = 95.0,
    dt_s: float | None = None,
    times_s: ArrayLike | None = None,
) -> float:
    """``t%(GQM% > threshold)``: share of the run time with GQM% strictly above threshold [%].

    Parameters
    ----------
    gqm_percent_series : (N,) GQM% samples [%].
    threshold : [%], default 95.
    dt_s : uniform sample period [s] (each sample lasts dt_s); optional.
    times_s : (N,) strictly increasing sample times [s]; sample i lasts until sample i+1,
        the last one as long as the one before. Give at most one of dt_s, times_s; with
        neither, samples are taken as uniform.
    """
    x = _as_finite(gqm_percent_series, "gqm_percent_series")
    if x.ndim != 1:
        raise ValueError(f"gqm_percent_series must be 1-D, got shape {x.shape}")
    thr = float(threshold)
    if not math.isfinite(thr):
        raise ValueError(f"threshold must be finite, got {threshold!r}")
    if dt_s is not None and times_s is not None:
        raise ValueError("give at most one of dt_s and times_s")
    above = x > thr
    if times_s is None:
        if dt_s is not None:
            _check_positive(dt_s, "dt_s")
        return 100.0 * float(np.count_nonzero(above)) / x.size
    t = _as_finite(times_s, "times_s")
    if t.shape != x.shape:
        raise ValueError(f"times_s must match gqm_percent_series shape {x.shape}, got {t.shape}")
    if x.size == 1:
        return 100.0 * float(above[0])
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        raise ValueError("times_s must be strictly increasing")
    w = np.append(dt, dt[-1])
    return 100.0 * float(np.sum(w[above]) / np.sum(w))


def gqm_percent_comb(
    gqm_percent_mean: ArrayLike, t_percent: ArrayLike
) -> NDArray[np.float64] | float:
    """Combined measure ``GQM%_comb = (GQM% + t%(GQM% > 95%)) / 2`` [%] (eq. 6-4)."""
    a = _as_finite(gqm_percent_mean, "gqm_percent_mean")
    b = _as_finite(t_percent, "t_percent")
    if np.any(a < 0.0):
        raise ValueError("gqm_percent_mean must be non-negative")
    if np.any(b < 0.0) or np.any(b > 100.0):
        raise ValueError("t_percent must be in [0, 100]")
    try:
        out = 0.5 * (a + b)
    except ValueError as exc:
        raise ValueError(
            f"gqm_percent_mean {a.shape} and t_percent {b.shape} must broadcast"
        ) from exc
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------- force bounds


@dataclass(frozen=True)
class ForceBounds:
    """Gripping-force bounds (thesis eqs 4-12 to 4-14), all [N], f_n = sum of both normals.

    Attributes
    ----------
    fn_min_static_n : m g / mu_static.
    fn_min_kinetic_n : m (g + a_z_max) / mu_kinetic.
    fn_max_n : margin * fn_min_kinetic_n.
    """

    fn_min_static_n: float
    fn_min_kinetic_n: float
    fn_max_n: float

    def __post_init__(self) -> None:
        for name in ("fn_min_static_n", "fn_min_kinetic_n", "fn_max_n"):
            _check_positive(getattr(self, name), name)
        if self.fn_max_n < self.fn_min_kinetic_n:
            raise ValueError(
                f"fn_max_n must be >= fn_min_kinetic_n ({self.fn_min_kinetic_n}), got {self.fn_max_n}"
            )


def force_bounds(
    mass_kg: float,
    mu_static: float,
    mu_kinetic: float,
    a_z_max: float = 2.43,
    g: float = 9.81,
    margin: float = 1.5,
) -> ForceBounds:
    """Gripping-force bounds for an item (evaluation only; the controller does not know m, mu).

    Parameters
    ----------
    mass_kg : item mass [kg].
    mu_static, mu_kinetic : friction coefficients gripper-item [-].
    a_z_max : largest vertical acceleration of the trajectory [m/s^2].
    g : gravitational acceleration [m/s^2].
    margin : safety factor on the kinetic minimum (1.5 = 50 % human margin), >= 1.

    Nominal ball (0.25 kg, mu 1.0/0.8): 2.45 N, 3.82 N, 5.74 N.
    """
    m = _check_positive(mass_kg, "mass_kg")
    mu_s = _check_positive(mu_static, "mu_static")
    mu_k = _check_positive(mu_kinetic, "mu_kinetic")
    a_z = _check_positive(a_z_max, "a_z_max", allow_zero=True)
    g_v = _check_positive(g, "g")
    mg = _check_positive(margin, "margin")
    if mg < 1.0:
        raise ValueError(f"margin must be >= 1, got {margin!r}")
    fn_kin = m * (g_v + a_z) / mu_k
    return ForceBounds(
        fn_min_static_n=m * g_v / mu_s, fn_min_kinetic_n=fn_kin, fn_max_n=mg * fn_kin
    )


# --------------------------------------------------------------------------- internal force


def internal_force(normals: ArrayLike | Sequence[Sequence[float]], fn_total: float) -> NDArray[np.float64]:
    """Gripping (internal) contact force vector ``f_int`` in contact coordinates [N].

    Each of the k contacts pushes ``fn_total / k`` along its own inward normal (the first
    contact-frame axis); tangential components are zero. For two fingers, fn/2 each.

    Parameters
    ----------
    normals : (k, 2) planar (x, z) or (k, 3) inward normals; their number and dimension
        select the output layout (planar: (normal, tangent) per contact; 3-D: 3 per contact).
        They must be non-zero and finite.
    fn_total : gripping force f_n = sum of the normal forces [N], non-negative.

    Returns
    -------
    (2k,) or (3k,) ``f_int``. It lies in the null space of G when the contacts are antipodal
    (see :func:`internal_force_in_null_space`).
    """
    N = _as_finite(normals, "normals")
    if N.ndim != 2 or N.shape[1] not in (2, 3):
        raise ValueError(f"normals must have shape (k, 2) or (k, 3), got {N.shape}")
    if np.any(np.linalg.norm(N, axis=1) == 0.0):
        raise ValueError("normals must be non-zero")
    fn = _check_positive(fn_total, "fn_total", allow_zero=True)
    k, dim = N.shape
    f = np.zeros((k, dim))
    f[:, 0] = fn / k
    return f.reshape(-1)


def internal_force_in_null_space(G: ArrayLike, f_int: ArrayLike, tol: float = 1e-9) -> bool:
    """True if ``||G f_int|| <= tol (1 + ||f_int||)``: the gripping force adds no object wrench."""
    Gm = _as_finite(G, "G")
    f = _as_finite(f_int, "f_int").reshape(-1)
    if Gm.ndim != 2 or Gm.shape[1] != f.size:
        raise ValueError(f"f_int must have one entry per column of G {Gm.shape}, got {f.size}")
    tol_v = _check_positive(tol, "tol", allow_zero=True)
    return bool(np.linalg.norm(Gm @ f) <= tol_v * (1.0 + np.linalg.norm(f)))
