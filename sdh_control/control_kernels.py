"""The computed-torque side of the planar two-finger grasp model, compiled (numba): the one
implementation of its equations (the kinematic side is :mod:`sdh_control.planar_kernels`).

The time derivative of the grasping constraint (:func:`finger_accelerations`, eq. 3-60), the pose
law (:func:`pose_control_accelerations`, eq. 4-21, with :func:`wrap_angle`), the internal force
(:func:`grip_internal`, eq. 4-22), the torque side of computed torque
(:func:`computed_torque_terms`, eq. 3-80, 3-81, 4-22) and the largest gripping force the torque
limits allow (:func:`max_grip`). Shapes as in :mod:`sdh_control.planar_kernels`; the hand Jacobian
``J`` is block diagonal, one 2 x 2 block per finger, so the solves are closed-form
(:func:`solve_block_diagonal`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sdh_control.planar_kernels import JIT_OPTIONS, MIN_SQUEEZE_SUM, mat_vec, squeeze_line

__all__ = ["wrap_angle", "solve_block_diagonal", "finger_accelerations", "pose_control_accelerations", "grip_internal",
           "computed_torque_terms", "max_grip"]


@numba.njit(**JIT_OPTIONS)
def wrap_angle(a):
    """Angle ``a`` [rad] wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(**JIT_OPTIONS)
def solve_block_diagonal(A, b, transpose):
    """Solve ``A x = b`` (or ``A^T x = b``) for a 4 x 4 matrix made of two 2 x 2 diagonal
    blocks (the planar two-finger hand Jacobian), by Cramer's rule per block, as
    ``np.linalg.solve`` would. An exactly singular block (a contact on a proximal pad has no
    distal column) gets the minimum-norm least-squares solution, ``A^+ b`` with
    ``A^+ = A^T / |A|_F^2`` for a rank-one block and 0 for a zero block, as ``lstsq`` would
    give. NaN in a block gives NaN. Raises ValueError when an off-diagonal block is not zero."""
    for r in range(2):
        for c in range(2, 4):
            if A[r, c] != 0.0 or A[c, r] != 0.0:
                raise ValueError("the hand Jacobian must be block diagonal (one finger per contact)")
    x = np.zeros(4)
    for i in range(2):
        o = 2 * i
        a, bb, c, d = A[o, o], A[o, o + 1], A[o + 1, o], A[o + 1, o + 1]
        if transpose:
            bb, c = c, bb
        r0, r1 = b[o], b[o + 1]
        det = a * d - bb * c
        fro = a * a + bb * bb + c * c + d * d
        if det != 0.0 or not math.isfinite(det):
            x[o] = (d * r0 - bb * r1) / det
            x[o + 1] = (a * r1 - c * r0) / det
        elif fro > 0.0:
            x[o] = (a * r0 + c * r1) / fro
            x[o + 1] = (bb * r0 + d * r1) / fro
    return x


@numba.njit(**JIT_OPTIONS)
def finger_accelerations(points, rotations, object_position, drift, acc_cmd, omega, J, Jc, carriage_acc):
    """Finger joint accelerations (4,) that make each contact point accelerate with the
    object's material point there (time derivative of the grasping constraint
    ``J_h theta_dot = G^T zeta``, eq. 3-60):
    ``J qdd = R^T (a_o + alpha perp(r) - omega^2 r - drift) - J_carriage a_c`` (``perp(r)`` is ``r`` turned
    by +90 deg in the plane) in contact
    rows; ``drift`` (2, 3) is each finger point's acceleration at zero joint acceleration
    (:func:`point_drifts`), ``acc_cmd`` the object's (x, z, rot) acceleration, ``omega`` its
    rate [rad/s]."""
    rhs = np.empty(4)
    w2 = omega * omega
    for i in range(2):
        rx = points[i, 0] - object_position[0]
        rz = points[i, 2] - object_position[2]
        ax = acc_cmd[0] - acc_cmd[2] * rz - w2 * rx - drift[i, 0]
        ay = -w2 * (points[i, 1] - object_position[1]) - drift[i, 1]
        az = acc_cmd[1] + acc_cmd[2] * rx - w2 * rz - drift[i, 2]
        for j in range(2):
            rhs[2 * i + j] = rotations[i, 0, j] * ax + rotations[i, 1, j] * ay + rotations[i, 2, j] * az
    for r in range(4):
        rhs[r] -= Jc[r, 0] * carriage_acc[0] + Jc[r, 1] * carriage_acc[1]
    return solve_block_diagonal(J, rhs, False)


@numba.njit(**JIT_OPTIONS)
def pose_control_accelerations(
    x, x_dot, x_d, x_dot_d, x_ddot_d, kp, kd, points, rotations, object_position, drift, omega, J, Jc,
    carriage_acc, err_out, acc_out, qdd_out,
):
    """The object-pose law's acceleration and the finger accelerations that realise it.

    ``e = x - x_d`` (angle wrapped to [-pi, pi)), ``acc = xdd_d - Kd (x_dot - x_dot_d) - Kp e``
    (the bracket of eq. 4-21), then :func:`finger_accelerations` with the contacts' ``drift``.
    Writes ``e``, ``acc`` (3,) and the finger accelerations (4,) into ``err_out``, ``acc_out``,
    ``qdd_out``."""
    err = x - x_d
    err[2] = wrap_angle(err[2])
    acc = x_ddot_d - kd * (x_dot - x_dot_d) - kp * err
    qdd_out[:] = finger_accelerations(points, rotations, object_position, drift, acc, omega, J, Jc, carriage_acc)
    err_out[:] = err
    acc_out[:] = acc


@numba.njit(**JIT_OPTIONS)
def grip_internal(points, rotations, fn_n):
    """Internal (gripping) force ``f_int`` of eq. 4-22: planar contact forces (n1, t1, n2, t2)
    [N] of a pure squeeze of total normal force ``fn_n`` (``f_int,n1 + f_int,n2 = fn_n``).

    Both fingers push along the unit line ``u`` from contact 1 to contact 2 (finger 1 with
    ``+u``, finger 2 with ``-u``), which spans the null space of the two-contact planar ``G``,
    so ``G f_int = 0``; expressed in each contact frame and scaled so that the normal
    components sum to ``fn_n``. For antipodal contacts (parallel pads) this is the thesis'
    ``fn/2`` along each inward normal; for pads that are not parallel it keeps the squeeze
    from pushing the item out of the grasp (``fn/2`` per normal would then add a net force).
    Raises ValueError when the contacts coincide or face away from each other (the object
    estimate calls such a grasp invalid first:
    :func:`~sdh_control.planar_kernels.squeeze_line`, its ``squeeze_sum``)."""
    f = np.empty(4)
    normal_sum = squeeze_line(points, rotations, f)
    if normal_sum <= MIN_SQUEEZE_SUM:
        if math.hypot(points[1, 0] - points[0, 0], points[1, 2] - points[0, 2]) < 1e-9:
            raise ValueError("contact points coincide: no squeeze direction")
        raise ValueError("contacts face away from each other: no squeeze possible")
    f *= fn_n / normal_sum
    return f


@numba.njit(**JIT_OPTIONS)
def computed_torque_terms(
    J, G, G_pinv, points, rotations, tau_g, w_o, fn_n, effort, compensate, total_normal,
    tau_sat, tau_out, tau_grip_out, wrench_out, f_object_out, fn_int_out,
):
    """The torque side of the computed-torque law (eq. 4-21, 4-22), RNEA-based:
    ``F~ = G J_h^-T tau_g + W_o`` and ``tau = J_h^T G^+ F~ + J_h^T f_int``.

    ``tau_g`` (4,): finger torques of the hand's own motion (RNEA); ``w_o`` (3,): the object
    wrench ``M_o a + N_o``. Writes into the last five arrays: the torques after and before
    saturation at ``effort`` [N m] (4,), the grip part ``J^T f_int`` (4,), the object wrench
    ``F~ = G J^-T tau_g + W_o`` (3,) and the contact forces on the object [N] (4,). With
    ``compensate`` the null-space part of the fingers' own load is cancelled (default law).

    ``total_normal`` (eq. RF1): ``fn_n`` is the total normal force of the contacts, the pads'
    measured grip, load included: the squeeze is ``fn_n`` less the normal components the
    load's contact forces ``G^+ W_o`` already press with (not below zero). Without it (the
    thesis' law) the squeeze alone is ``fn_n`` and tilted pads carrying the load add to it.
    ``fn_int_out`` (1,) receives the squeeze's total normal force [N].
    """
    f_fingers = solve_block_diagonal(J, tau_g, True)
    wrench = mat_vec(G, f_fingers) + w_o
    f_load = mat_vec(G_pinv, w_o)
    fn_int = max(fn_n - (f_load[0] + f_load[2]), 0.0) if total_normal else fn_n
    fn_int_out[0] = fn_int
    f_int = grip_internal(points, rotations, fn_int)
    f_null = f_fingers - mat_vec(G_pinv, mat_vec(G, f_fingers))
    tau_grip = mat_vec(J.T, f_int)
    tau = mat_vec(J.T, mat_vec(G_pinv, wrench)) + tau_grip
    f_object = f_load + f_int
    if compensate:
        tau = tau + mat_vec(J.T, f_null)
    else:
        f_object = f_object - f_null
    for k in range(4):
        tau_sat[k] = min(max(tau[k], -effort[k]), effort[k])
    tau_out[:] = tau
    tau_grip_out[:] = tau_grip
    wrench_out[:] = wrench
    f_object_out[:] = f_object


@numba.njit(**JIT_OPTIONS)
def max_grip(tau_grip, tau, fn_n, effort):
    """Largest total grip force [N] the torque limits ``effort`` allow when the grip torques
    ``tau_grip`` (computed for ``fn_n``) scale linearly with it and the rest of ``tau`` stays."""
    if tau.shape[0] != effort.shape[0] or tau_grip.shape[0] != effort.shape[0]:
        raise ValueError("tau_grip, tau and effort must have the same length")
    if fn_n <= 1e-9:
        return math.inf
    best = math.inf
    for k in range(tau.shape[0]):
        u = tau_grip[k] / fn_n
        r = tau[k] - tau_grip[k]
        if abs(u) > 1e-12:
            best = min(best, (effort[k] - math.copysign(1.0, u) * r) / abs(u))
    return max(best, 0.0)
