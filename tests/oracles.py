"""Reference forms of the thesis equations, for tests only.

The library writes each equation once, in the form the control loop runs (mostly the compiled
planar kernels of ``sdh_control.planar_kernels``). The general forms below (3-D, Pinocchio's
spatial algebra, SVD pseudo-inverses, the thesis' closed-form combined dynamics) are what the
tests check those live functions against. Nothing in ``sdh_control`` or ``sim`` imports this
module. Frames and signs: docs/conventions.md (plane normal ``n_p = -y``, planar rows
``(x, z, rot about -y)`` = ``(fx, fz, -my)`` of a 6-wrench ``(fx, fy, fz, mx, my, mz)``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from sdh_control.computed_torque import ObjectModel
from sdh_control.grasp_kinematics import grasp_kinematics
from sdh_control.model import HandModel, PadPoint

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

PLANAR_ROWS = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, -1.0, 0.0],
    ]
)
"""(3, 6) selection: a 6-wrench ``(fx, fy, fz, mx, my, mz)`` (or twist ``(v; omega)``) ->
planar ``(x, z, rot about -y)`` = ``(fx, fz, -my)`` (thesis ``H([1:2,6],:)``)."""


# --------------------------------------------------------------------------- grasp model, 3-D


def contact_rotation(normal, plane_normal=(0.0, -1.0, 0.0)) -> np.ndarray:
    """Contact frame (3, 3), columns (inward normal ``n``, tangent ``t = b x n``, ``b``), for a
    unit in-plane ``normal`` (docs/conventions.md): ``n = +x`` gives ``t = +z``."""
    n = np.asarray(normal, dtype=float)
    b = np.asarray(plane_normal, dtype=float)
    return np.column_stack((n, np.cross(b, n), b))


def grasp_matrix(positions, rotations) -> np.ndarray:
    """3-D grasp matrix (6, 3k) of point contacts with friction (eq. 3-43, 3-46 to 3-50):
    ``G_i = [R_i; hat(p_i) R_i] B_i``, ``B_i = [I3; 0]``, i.e. the first three columns of the
    dual action (wrench transform) of the SE(3) element ``(R_i, p_i)`` (Pinocchio)."""
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    R = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    return np.hstack([pin.SE3(R[i], p[i]).toDualActionMatrix()[:, :3] for i in range(len(p))])


def planar_contact_index(k: int) -> np.ndarray:
    """Indices of the (normal, tangent) entries of k stacked 3-D contacts."""
    return (3 * np.arange(k)[:, None] + np.array([0, 1])[None, :]).reshape(-1)


def planar_grasp_matrix_3d(positions, rotations) -> np.ndarray:
    """The planar rows and the (normal, tangent) columns of :func:`grasp_matrix` (3, 2k)."""
    G = grasp_matrix(positions, rotations)
    return PLANAR_ROWS @ G[:, planar_contact_index(G.shape[1] // 3)]


def hand_object_jacobian(G, J_h) -> np.ndarray:
    """``H = (G^+)^T J_h`` (eq. 3-14) with the SVD pseudo-inverse, any shape."""
    return np.linalg.pinv(np.asarray(G, dtype=float)).T @ np.asarray(J_h, dtype=float)


def isotropy_svd(H) -> float:
    """Q2 = sigma_min / sigma_max (eq. 4-4) from the SVD of a (3, n) H (0 for a zero H)."""
    H = np.asarray(H, dtype=float)
    s = np.linalg.svd(H, compute_uv=False)
    if H.shape[0] > H.shape[1]:
        s = np.concatenate((s, np.zeros(H.shape[0] - H.shape[1])))
    return float(s[-1] / s[0]) if s[0] > 0.0 else 0.0


def internal_force(normals, fn_total: float) -> np.ndarray:
    """The thesis' literal gripping force (eq. 4-22): each of the k contacts pushes
    ``fn_total / k`` along its own inward normal, no tangential part; (2k,) for planar (k, 2)
    normals, (3k,) for (k, 3)."""
    N = np.asarray(normals, dtype=float)
    f = np.zeros(N.shape)
    f[:, 0] = fn_total / N.shape[0]
    return f.reshape(-1)


# --------------------------------------------------------------------------- hand model, 3-D


def parent_frame_id(hand: HandModel, pad: str) -> int:
    """Pinocchio frame of the phalanx that carries ``pad`` (the URDF's naming)."""
    return hand.frame_id(pad.replace("_pad", "_link"))


def parent_frame_jacobian(hand: HandModel, pad: str) -> tuple[np.ndarray, np.ndarray]:
    """6 x nv world-aligned Jacobian (linear rows first) of the pad's phalanx frame and that
    frame's world position, read from Pinocchio (after ``hand.update``)."""
    fid = parent_frame_id(hand, pad)
    return pin.getFrameJacobian(hand.model, hand.data, fid, _LWA), hand.data.oMf[fid].translation.copy()


def parent_frame_motion(hand: HandModel, pad: str) -> tuple[np.ndarray, ...]:
    """World position, linear and angular velocity, linear and angular drift acceleration
    of the pad's phalanx frame, world aligned (after ``hand.update(q, v)``)."""
    fid = parent_frame_id(hand, pad)
    vel = pin.getFrameVelocity(hand.model, hand.data, fid, _LWA)
    acc = pin.getFrameAcceleration(hand.model, hand.data, fid, _LWA)
    return (hand.data.oMf[fid].translation.copy(), vel.linear.copy(), vel.angular.copy(),
            acc.linear.copy(), acc.angular.copy())


def point_jacobian(hand: HandModel, pad: str, point_world) -> np.ndarray:
    """Linear-velocity Jacobian (3 x nv, world axes) of the material point of the pad's
    phalanx at ``point_world`` [m] (eq. 3-33 in 3-D): ``J_v - hat(r) J_w``."""
    jac, origin = parent_frame_jacobian(hand, pad)
    r = np.asarray(point_world, dtype=float) - origin
    return jac[:3] - pin.skew(r) @ jac[3:]


def point_drift(hand: HandModel, pad: str, point_world) -> np.ndarray:
    """Classical acceleration [m/s^2] of that material point at zero joint acceleration
    (``Jdot v``): ``a + alpha x r + w x (v + w x r)``."""
    origin, v_lin, w, a_lin, alpha = parent_frame_motion(hand, pad)
    r = np.asarray(point_world, dtype=float) - origin
    return a_lin + np.cross(alpha, r) + np.cross(w, v_lin + np.cross(w, r))


# --------------------------------------------------------------------------- combined dynamics


def object_mass_matrix(obj: ObjectModel) -> np.ndarray:
    """Planar ``M_o = diag(m, m, I)`` (eq. 3-72, planar rows)."""
    return np.diag([obj.mass_kg, obj.mass_kg, obj.inertia_kg_m2])


def combined_dynamics(
    hand: HandModel,
    obj: ObjectModel,
    q: np.ndarray,
    v: np.ndarray,
    contacts: tuple[PadPoint, PadPoint],
    x: np.ndarray,
    x_dot: np.ndarray,
    h: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The thesis' combined dynamics (eq. 3-76 to 3-78) with the palm at rest.

    Returns ``(M~, C~ x_dot, N~)`` so that ``F~ = M~ xdd + C~ x_dot + N~``::

        M~ = M_o + G J^-T M_g J^-1 G^T
        C~ = C_o + G J^-T (C_g J^-1 G^T + M_g d/dt(J^-1 G^T))
        N~ = N_o + G J^-T N_g

    ``M_g``, ``C_g``, ``N_g`` are the finger blocks of Pinocchio's CRBA, Coriolis matrix and
    gravity; ``d/dt(J^-1 G^T)`` is a central difference of step ``h`` [s] along the motion
    (fingers with ``v``, object with ``x_dot``; contact points fixed on the phalanges). ``v``
    should satisfy the grasping constraint ``J v_f = G^T x_dot``.
    """
    fi = hand.finger_idx
    q, v, x, x_dot = (np.asarray(a, dtype=float) for a in (q, v, x, x_dot))

    def a_matrix(qq: np.ndarray, xx: np.ndarray):
        hand.update(qq, v)
        kin = grasp_kinematics(hand, contacts, np.array([xx[0], 0.0, xx[1]]))
        return np.linalg.solve(kin.J, kin.G.T), kin

    a_plus, _ = a_matrix(q + h * v, x + h * x_dot)
    a_minus, _ = a_matrix(q - h * v, x - h * x_dot)
    a_dot = (a_plus - a_minus) / (2 * h)
    a0, kin = a_matrix(q, x)
    m_g = hand.mass_matrix(q)[np.ix_(fi, fi)]
    c_g = hand.coriolis_matrix(q, v)[np.ix_(fi, fi)]
    n_g = hand.gravity(q)[fi]
    gjt = kin.G @ np.linalg.inv(kin.J.T)
    m_t = object_mass_matrix(obj) + gjt @ m_g @ a0
    c_t = gjt @ (c_g @ a0 + m_g @ a_dot)
    n_o = np.array([0.0, -obj.mass_kg * hand.gravity_world[2], 0.0])  # N_o: the weight, up
    n_t = n_o + gjt @ n_g
    return m_t, c_t @ x_dot, n_t
