"""The kinematic side of the planar two-finger grasp model, compiled (numba): the one
implementation of its equations (the computed-torque side is :mod:`sdh_control.control_kernels`).

The control loop evaluates the same few 2x2, 3x3 and 4x4 products every tick; in numpy each
costs a microsecond or more of call overhead, which made the controller several times slower
than the physics step. So the thesis' grasp equations for the planar two-finger hand are
written here once, as explicit array loops with the equation beside them, compiled once and
cached on disk, and these functions are what runs: the hand Jacobian ``J_h`` and the contact
frames (:func:`contact_kinematics`, eq. 3-33), the drift ``Jdot v`` (:func:`point_drifts`), the
grasp matrix (:func:`planar_grasp_matrix`, eq. 3-43, 3-46 to 3-50), its pseudo-inverse
(:func:`grasp_pinv`), the hand-object Jacobian (:func:`hand_object_jacobian`, eq. 3-14), the
object centre from the two contacts (:func:`sphere_centre`), the squeeze line between them
(:func:`squeeze_line`, eq. 4-22's direction, which :mod:`sdh_control.control_kernels` scales)
and the whole estimate of one tick (:func:`estimate_terms`, with the object twist of eq. 3-60).
The GQM (Q2, eq. 4-4) is :func:`sdh_control.grasp.isotropy_3`, compiled in the same way and
called from :func:`estimate_terms`. They take plain arrays (Pinocchio's placements and Jacobians, the contact frames) and return
plain arrays; :mod:`sdh_control.grasp_kinematics`, :mod:`sdh_control.estimation` and
:mod:`sdh_control.computed_torque` give them meaning, checks and result types. The general
3-D forms of the thesis (the 6 x 3k grasp matrix, pseudo-inverses by SVD, point Jacobians
from Pinocchio) live in ``tests/oracles.py``, against which ``tests/test_planar_kernels.py``
and ``tests/test_grasp.py`` check these kernels.

Shapes: two contacts (finger 1, finger 2); world axes (x, y, z) with the plane x-z; contact
frame columns (normal, tangent, binormal); the hand Jacobian ``J`` (4 x 4) is block diagonal,
one 2 x 2 block (normal, tangent rows x proximal, distal columns) per finger, which is what
makes the solves closed-form.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sdh_control.grasp import isotropy_3

__all__ = [
    "JIT_OPTIONS",
    "mat_vec",
    "contact_kinematics",
    "planar_grasp_matrix",
    "grasp_pinv",
    "hand_object_jacobian",
    "point_drifts",
    "sphere_centre",
    "squeeze_line",
    "MIN_SQUEEZE_SUM",
    "estimate_terms",
]

#: compiled once, cached on disk; numpy's error model: a division by zero gives inf or NaN (which
#: the callers' finiteness checks catch), not ZeroDivisionError
#: numba options of every compiled kernel: cached on disk, no GIL, numpy-like float errors
JIT_OPTIONS = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**JIT_OPTIONS)
def mat_vec(A, x):
    """``A x`` in loops (numba's ``@`` would need scipy's BLAS); ``mat_vec(A.T, x)`` is ``A^T x``."""
    out = np.zeros(A.shape[0])
    for r in range(A.shape[0]):
        acc = 0.0
        for c in range(A.shape[1]):
            acc += A[r, c] * x[c]
        out[r] = acc
    return out


@numba.njit(**JIT_OPTIONS)
def contact_kinematics(pad_rot, pad_pos, local, parent_jac, parent_pos, cols, carriage):
    """Contact points (eq. 3-28), contact frames and the planar hand Jacobian ``J_h``
    (eq. 3-7 to 3-9, 3-33: ``v_contact = J_h theta_dot``, ``T = J_h^T f``) of two pad points.

    Each contact point is the material point of its phalanx under the pad point ``local``;
    its velocity is the phalanx frame's ``v + w x r`` (``r`` from the frame origin to the
    point), projected on the contact frame's (normal, tangent) rows. ``J_h`` is block
    diagonal (eq. 3-42): one 2 x 2 block per finger.

    Parameters
    ----------
    pad_rot, pad_pos: world rotation (2, 3, 3) and position (2, 3) [m] of each pad frame.
    local: each contact point in its pad frame [m] (2, 3).
    parent_jac: 6 x nv world-aligned Jacobian of each pad's parent frame (2, 6, nv), linear
        rows first; parent_pos: that frame's world position [m] (2, 3).
    cols: velocity indices of each finger's (proximal, distal) joints (2, 2).
    carriage: velocity indices of the carriage (x, z) joints (2,).

    Returns ``points`` (2, 3) [m], ``rotations`` (2, 3, 3) (columns: inward normal
    ``(nx, 0, nz)``, tangent ``(-nz, 0, nx)``, binormal ``(0, -1, 0)``), ``J`` (4, 4) and
    ``J_carriage`` (4, 2), rows (n1, t1, n2, t2).
    """
    points = np.empty((2, 3))
    rotations = np.zeros((2, 3, 3))
    J = np.zeros((4, 4))
    Jc = np.zeros((4, 2))
    nv = parent_jac.shape[2]
    for i in range(2):
        for a in range(3):
            points[i, a] = (
                pad_rot[i, a, 0] * local[i, 0] + pad_rot[i, a, 1] * local[i, 1]
                + pad_rot[i, a, 2] * local[i, 2] + pad_pos[i, a]
            )
        nx = pad_rot[i, 0, 0]
        nz = pad_rot[i, 2, 0]
        norm = math.hypot(nx, nz)
        nx /= norm
        nz /= norm
        rotations[i, 0, 0] = nx
        rotations[i, 2, 0] = nz
        rotations[i, 0, 1] = -nz
        rotations[i, 2, 1] = nx
        rotations[i, 1, 2] = -1.0
        rx = points[i, 0] - parent_pos[i, 0]
        ry = points[i, 1] - parent_pos[i, 1]
        rz = points[i, 2] - parent_pos[i, 2]
        for k in range(nv):
            # linear velocity of the material point: v_frame + w x r = v - r x w
            wx, wy, wz = parent_jac[i, 3, k], parent_jac[i, 4, k], parent_jac[i, 5, k]
            vx = parent_jac[i, 0, k] + wy * rz - wz * ry
            vz = parent_jac[i, 2, k] + wx * ry - wy * rx
            vn = nx * vx + nz * vz
            vt = -nz * vx + nx * vz
            for j in range(2):
                if k == cols[i, j]:
                    J[2 * i, 2 * i + j] = vn
                    J[2 * i + 1, 2 * i + j] = vt
                if k == carriage[j]:
                    Jc[2 * i, j] = vn
                    Jc[2 * i + 1, j] = vt
    return points, rotations, J, Jc


@numba.njit(**JIT_OPTIONS)
def planar_grasp_matrix(positions, rotations):
    """Grasp matrix ``G = [G_1 ... G_k]``, ``G_i = [R_i; hat(p_i) R_i] B_i`` (eq. 3-43,
    3-46 to 3-50), planar: rows (x, z, rot about -y), columns (normal, tangent) per contact
    (3 x 2k), so ``F_o = G f`` (for the thesis' block, the lifting wrench of eq. 3-51 to 3-53). Contacts at ``positions`` (k, 3) [m] relative to the object
    origin, frames ``rotations`` (k, 3, 3) (columns: normal, tangent, binormal). Per column
    ``d`` (the contact axis in the world): force rows ``(d_x, d_z)``, moment row
    ``(p x d) . (-y) = p_x d_z - p_z d_x``. No input checks."""
    k = positions.shape[0]
    g = np.empty((3, 2 * k))
    for i in range(k):
        px = positions[i, 0]
        pz = positions[i, 2]
        for j in range(2):
            fx = rotations[i, 0, j]
            fz = rotations[i, 2, j]
            g[0, 2 * i + j] = fx
            g[1, 2 * i + j] = fz
            g[2, 2 * i + j] = px * fz - pz * fx
    return g


@numba.njit(**JIT_OPTIONS)
def grasp_pinv(G):
    """Moore-Penrose inverse ``G^+ = G^T (G G^T)^-1`` of a full-row-rank 3 x n matrix (n x 3)
    (the ``G^+`` of eq. 3-14, 3-81 and 4-22), the 3 x 3 inverse by its adjugate. Raises ``numpy.linalg.LinAlgError`` (a ValueError) when
    ``G G^T`` is singular or within 1e-14 of it (relative to its diagonal product), i.e. for
    coincident contacts."""
    n = G.shape[1]
    a = np.zeros((3, 3))
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for k in range(n):
                acc += G[r, k] * G[c, k]
            a[r, c] = acc
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    scale = abs(a[0, 0] * a[1, 1] * a[2, 2]) + 1e-300
    if not abs(det) > 1e-14 * scale:
        raise np.linalg.LinAlgError("G G^T is singular: the contacts do not span the plane's wrenches")
    inv = np.empty((3, 3))
    inv[0, 0] = c00
    inv[1, 0] = c01
    inv[2, 0] = c02
    inv[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    inv[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    inv[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    inv[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    inv[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    inv[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    inv /= det
    out = np.empty((n, 3))
    for r in range(n):
        for c in range(3):
            out[r, c] = G[0, r] * inv[0, c] + G[1, r] * inv[1, c] + G[2, r] * inv[2, c]
    return out


@numba.njit(**JIT_OPTIONS)
def hand_object_jacobian(G_pinv, J):
    """Hand-object Jacobian ``H = (G^+)^T J_h`` (eq. 3-14), (3 x 4) from ``G^+`` (4 x 3,
    :func:`grasp_pinv`) and ``J_h`` (4 x 4): ``H[r, c] = sum_k G^+[k, r] J_h[k, c]``."""
    H = np.zeros((3, J.shape[1]))
    for r in range(3):
        for c in range(J.shape[1]):
            acc = 0.0
            for k in range(J.shape[0]):
                acc += G_pinv[k, r] * J[k, c]
            H[r, c] = acc
    return H


@numba.njit(**JIT_OPTIONS)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@numba.njit(**JIT_OPTIONS)
def point_drifts(motion, points):
    """Drift term ``Jdot_h theta_dot`` of the hand Jacobian (time derivative of eq. 3-33; the part of the contact
    acceleration at zero joint acceleration that the derivative of eq. 3-60 needs): the
    classical acceleration [m/s^2] (2, 3) of the finger material point at each of ``points``
    (2, 3), from its phalanx frame's ``motion`` (2, 5, 3): world position, linear and angular
    velocity, and Pinocchio's spatial (linear, angular) drift acceleration, world aligned
    (:meth:`HandModel.parent_frame_motions`): ``a + alpha x r + w x (v + w x r)``, ``r`` from
    the frame origin to the point."""
    out = np.empty((2, 3))
    for i in range(2):
        r = points[i] - motion[i, 0]
        w = motion[i, 2]
        v_point = motion[i, 1] + _cross(w, r)
        out[i] = motion[i, 3] + _cross(motion[i, 4], r) + _cross(w, v_point)
    return out


@numba.njit(**JIT_OPTIONS)
def sphere_centre(points, normals):
    """Centre [m] (3,) and radius [m] of the sphere touched at two points (2, 3) with inward
    normals (2, 3).

    Least squares solution of ``c_1 + R n_1 = c_2 + R n_2`` for ``R``:
    ``R = (c_2 - c_1) . (n_1 - n_2) / |n_1 - n_2|^2``; the centre is the mean of
    ``c_i + R n_i``. Falls back to the contact midpoint (radius NaN) when the normals are
    nearly parallel or the result is not a positive radius below 0.5 m.
    """
    dn = normals[0] - normals[1]
    den = dn[0] * dn[0] + dn[1] * dn[1] + dn[2] * dn[2]
    if den > 1e-6:
        d = points[1] - points[0]
        radius = (d[0] * dn[0] + d[1] * dn[1] + d[2] * dn[2]) / den
        if 0.0 < radius < 0.5:
            return 0.5 * (points[0] + points[1] + radius * (normals[0] + normals[1])), radius
    return 0.5 * (points[0] + points[1]), math.nan


#: a squeeze line's normal sum at or below this: the contacts coincide or face away from each
#: other, and no squeeze is possible (:func:`squeeze_line`; the estimate's validity and
#: :func:`sdh_control.control_kernels.grip_internal` test the same)
MIN_SQUEEZE_SUM = 1e-9


@numba.njit(**JIT_OPTIONS)
def squeeze_line(points, rotations, f):
    """The squeeze of eq. 4-22 before its scaling: writes into ``f`` the contact components
    (n1, t1, n2, t2) of both fingers pushing along the unit line from contact 1 to contact 2,
    and returns their normal sum; 0 when the contacts coincide (no line). A sum at or below
    :data:`MIN_SQUEEZE_SUM` means no squeeze is possible."""
    dx = points[1, 0] - points[0, 0]
    dz = points[1, 2] - points[0, 2]
    norm = math.hypot(dx, dz)
    if norm < 1e-9:
        return 0.0
    dx /= norm
    dz /= norm
    f[0] = rotations[0, 0, 0] * dx + rotations[0, 2, 0] * dz
    f[1] = rotations[0, 0, 1] * dx + rotations[0, 2, 1] * dz
    f[2] = -(rotations[1, 0, 0] * dx + rotations[1, 2, 0] * dz)
    f[3] = -(rotations[1, 0, 1] * dx + rotations[1, 2, 1] * dz)
    return f[0] + f[2]


@numba.njit(**JIT_OPTIONS)
def estimate_terms(
    pad_rot, pad_pos, local, parent_jac, parent_pos, motion, cols, carriage, v,
    points_out, rotations_out, J_out, Jc_out, drift_out, centre_out, G_out, Gp_out, pose_out, twist_out,
):
    """The object estimate of :class:`sdh_control.estimation.ObjectEstimator` in one call.

    Inputs as for :func:`contact_kinematics`, plus the phalanx frames' ``motion`` (as for
    :func:`point_drifts`) and the joint velocities ``v`` (nv,). Writes the contact kinematics
    (``points_out`` (2, 3), ``rotations_out`` (2, 3, 3), ``J_out`` (4, 4), ``Jc_out`` (4, 2),
    ``drift_out`` (2, 3)); the sphere centre [m] (3,); G (3 x 4) and its pseudo-inverse
    (4 x 3) about that centre; the pose (x, z, phi) with ``phi`` the direction of the line
    from contact 1 to contact 2 [rad]; and the twist ``G^+T (J v_f + J_c v_c)`` (vx, vz,
    omega; the grasping constraint, eq. 3-60). Returns ``(radius, gqm, squeeze_sum)``: the
    sphere radius [m] (NaN when not estimable), the GQM (Q2) of ``H = G^+T J`` and the squeeze
    line's normal sum (:func:`squeeze_line`; at or below zero the contacts face away and no
    squeeze is possible). (Arrays come in to be
    filled: numba's boxing of a returned array costs more than the caller's ``np.empty``.)
    """
    points, rotations, J, Jc = contact_kinematics(pad_rot, pad_pos, local, parent_jac, parent_pos, cols, carriage)
    drift = point_drifts(motion, points)
    normals = np.empty((2, 3))
    for i in range(2):
        for a in range(3):
            normals[i, a] = rotations[i, a, 0]
    centre, radius = sphere_centre(points, normals)
    G = planar_grasp_matrix(points - centre, rotations)
    Gp = grasp_pinv(G)
    pose = np.empty(3)
    pose[0] = centre[0]
    pose[1] = centre[2]
    pose[2] = math.atan2(points[1, 2] - points[0, 2], points[1, 0] - points[0, 0])
    vf = np.empty(4)
    for k in range(2):
        for j in range(2):
            vf[2 * k + j] = v[cols[k, j]]
    vc = np.empty(2)
    vc[0] = v[carriage[0]]
    vc[1] = v[carriage[1]]
    v_contacts = mat_vec(J, vf) + mat_vec(Jc, vc)
    twist = mat_vec(Gp.T, v_contacts)
    H = hand_object_jacobian(Gp, J)
    points_out[:] = points
    rotations_out[:] = rotations
    J_out[:] = J
    Jc_out[:] = Jc
    drift_out[:] = drift
    centre_out[:] = centre
    G_out[:] = G
    Gp_out[:] = Gp
    pose_out[:] = pose
    twist_out[:] = twist
    return radius, isotropy_3(H), squeeze_line(points, rotations, np.empty(4))


