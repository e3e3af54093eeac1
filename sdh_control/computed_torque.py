"""Low-level computed-torque control of the grasped object (thesis 4-2, eq. 4-21, 4-22).

The law regulates the object pose ``x = (x, z, phi)`` (world, planar; ``phi`` about the plane
normal ``-y``) to a desired pose held fixed in the palm frame::

    F~  = M~(q) (xdd_d - Kd e_dot - Kp e) + C~ x_dot + N~,     e = x - x_d       (4-21)
    tau = J_h^T G^+ F~ + J_h^T f_int(f_n,ref)                                   (4-22)

It is evaluated *RNEA-based* (:meth:`ComputedTorque.compute`): the desired object
acceleration gives, through the fundamental grasping constraint, the finger joint
accelerations; ``pin.rnea`` with the carriage (palm) acceleration gives the finger torques
``tau_g``; the object model gives the object wrench ``W_o``; then
``F~ = G J_h^-T tau_g + W_o``. This is the one implementation of eq. 4-21/4-22 that runs; it
equals the combined-dynamics form of eq. 3-74 to 3-79 (palm at rest), which is a test oracle
(``combined_dynamics`` in ``tests/oracles.py``), and it feeds forward the trajectory's inertial
loads when the palm accelerates. The gripping force enters only through ``f_int``, which lies
in the null space of ``G``: it squeezes without pushing the object. The arithmetic is that of
:mod:`sdh_control.control_kernels`.

Everything :meth:`ComputedTorque.compute` needs comes in as arguments: the joints ``q, v``
(RNEA takes them explicitly) and the grasp kinematics, which carry the contact drifts; it
updates the hand model itself when it is not given the kinematics.

The object model (mass, size) is the controller's own nominal model: it never sees the true
item (thesis requirement G7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sdh_control.control_kernels import computed_torque_terms, grip_internal, max_grip, pose_control_accelerations
from sdh_control.grasp_kinematics import GraspKinematics, grasp_kinematics
from sdh_control.model import HandModel, PadPoint
from sdh_control.validation import (
    require_bool,
    require_finite,
    require_finite_result,
    require_finite_vector,
    require_nonnegative,
    require_positive,
    require_real,
    require_type,
    unchecked_constructor,
)

__all__ = [
    "ObjectModel",
    "CTGains",
    "CTResult",
    "ComputedTorque",
    "object_dynamics",
    "grip_internal_force",
    "max_grip_force",
]


@dataclass(frozen=True)
class ObjectModel:
    """The controller's nominal object: a solid ball by default (thesis nominal ball).

    Attributes
    ----------
    mass_kg: nominal mass [kg] (0.25, the nominal ball).
    radius_m: nominal radius [m] (0.05).
    inertia_kg_m2: rotational inertia about the plane normal [kg m^2]; default that of a
        solid sphere, 2/5 m r^2.
    """

    mass_kg: float = 0.25
    radius_m: float = 0.05
    inertia_kg_m2: float | None = None

    def __post_init__(self) -> None:
        require_positive(self.mass_kg, "mass_kg")
        require_positive(self.radius_m, "radius_m")
        if self.inertia_kg_m2 is None:
            object.__setattr__(self, "inertia_kg_m2", 0.4 * self.mass_kg * self.radius_m**2)
        require_positive(self.inertia_kg_m2, "inertia_kg_m2")


@dataclass(frozen=True)
class CTGains:
    """Computed-torque gains on the object pose error.

    Attributes
    ----------
    kp: proportional gain [1/s^2], scalar or one per axis (x, z, rot).
    kd: derivative gain [1/s], scalar or one per axis.
    Thesis values: demo Kp 100, Kd 10; nominal-ball optimum 500/500; inventory 100/500.
    """

    kp: float | tuple[float, float, float] = 100.0
    kd: float | tuple[float, float, float] = 500.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if isinstance(value, (tuple, list, np.ndarray)):  # one per axis
                if len(value) != 3:
                    raise ValueError(f"{name} must be a number or three numbers (x, z, rot), got {value!r}")
                for i, v in enumerate(value):
                    require_nonnegative(require_real(v, f"{name}[{i}]"), f"{name}[{i}]")
            else:
                require_nonnegative(require_real(value, name), name)

    @property
    def kp_vec(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.kp, dtype=float), (3,)).copy()

    @property
    def kd_vec(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.kd, dtype=float), (3,)).copy()


@dataclass(frozen=True)
class CTResult:
    """One evaluation of the computed-torque law.

    Attributes
    ----------
    tau_nm: finger torques after saturation at the joint torque limits [N m] (4,).
    tau_unsaturated_nm: before saturation [N m] (4,).
    tau_grip_nm: the gripping-force part ``J_h^T f_int`` [N m] (4,).
    wrench: ``F~``, the planar object wrench the fingers must produce [N, N, N m] (3,).
    contact_forces: the planar contact forces (n1, t1, n2, t2) the fingers exert on the
        object if the model holds [N] (4,): ``G^+ W_o + f_int`` (minus the finger-weight
        squeeze when it is not compensated).
    acceleration_cmd: desired object acceleration ``xdd_d - Kd e_dot - Kp e`` (3,).
    error: pose error ``e = x - x_d`` [m, m, rad] (3,).
    saturated: True when any torque hit its limit.
    kinematics: the grasp kinematics used (G, J_h, contact points).
    grip_internal_n: the total normal force of the squeeze ``f_int`` [N]: the reference, or
        with ``reference_is_total_normal`` the reference less the load's normal components.
    """

    tau_nm: np.ndarray
    tau_unsaturated_nm: np.ndarray
    tau_grip_nm: np.ndarray
    wrench: np.ndarray
    contact_forces: np.ndarray
    acceleration_cmd: np.ndarray
    error: np.ndarray
    saturated: bool
    kinematics: GraspKinematics = field(repr=False)
    grip_internal_n: float = math.nan


def object_dynamics(
    obj: ObjectModel, acceleration: np.ndarray, gravity_z: float, mass_kg: float | None = None
) -> np.ndarray:
    """Object dynamics ``W_o = M_o a + C_o x_dot + N_o`` (eq. 3-71, 3-72, planar rows)
    [N, N, N m], with ``M_o = diag(m, m, I)``, ``C_o = 0`` (world-aligned planar coordinates
    about the centre of mass) and ``N_o = (0, -m g_z, 0)``.

    ``mass_kg``: an estimate of the mass that replaces the nominal model's (the inertia
    scales with it); None or the nominal mass gives the nominal model. The rows are written
    out (a control-tick path: no 3 x 3 matrix; a non-finite component stays in its own row).
    The two cases keep the rounding they had when they were written (``m a_z - m g_z`` and
    ``m (a_z - g_z)``), so that results stay bit-identical.
    """
    a = require_finite_vector(acceleration, "acceleration", 3)
    gravity_z = require_finite(gravity_z, "gravity_z")
    require_type(obj, ObjectModel, "obj")
    if mass_kg is not None:
        require_positive(mass_kg, "object_mass_kg")
    return _object_dynamics(obj, a, gravity_z, mass_kg)


def _object_dynamics(obj: ObjectModel, a: np.ndarray, gravity_z: float, mass_kg: float | None) -> np.ndarray:
    """:func:`object_dynamics` for checked arguments (the computed-torque tick's)."""
    if mass_kg is None or mass_kg == obj.mass_kg:
        m = obj.mass_kg
        return np.array([m * a[0], m * a[1] - m * gravity_z, obj.inertia_kg_m2 * a[2]])
    m = float(mass_kg)
    inertia = obj.inertia_kg_m2 * m / obj.mass_kg
    return np.array([m * a[0], m * (a[1] - gravity_z), inertia * a[2]])


def grip_internal_force(kin: GraspKinematics, fn_n: float) -> np.ndarray:
    """The internal force ``f_int`` of eq. 4-22 (planar contact forces (n1, t1, n2, t2) [N] of
    a pure squeeze of total normal force ``fn_n``) at the contacts of ``kin``: a call of
    :func:`~sdh_control.control_kernels.grip_internal`, which the law itself runs and which
    documents the squeeze direction. Raises ValueError when the contacts coincide or face
    away from each other."""
    if not isinstance(kin, GraspKinematics):
        raise ValueError(f"kin must be a GraspKinematics, got {type(kin).__name__}")
    return grip_internal(kin.points, kin.rotations, require_nonnegative(fn_n, "fn_n"))


class ComputedTorque:
    """The low-level controller: object-pose computed torque plus the gripping force.

    Parameters
    ----------
    model: the hand model (Pinocchio).
    obj: the controller's nominal object model (never the true item).
    gains: Kp, Kd on the object pose error.
    compensate_finger_squeeze: the thesis' ``tau = J^T G^+ F~ + J^T f_int`` drops the part of
        the finger dynamics ``J^-T tau_g`` that lies in the null space of G; the fingers'
        own weight then squeezes (or releases) the item on top of ``f_n,ref`` (1.13 N extra at
        the thesis' reference pose with SDH finger masses). True (default) adds that part back,
        so the contact forces are exactly ``G^+ W_o + f_int`` and the squeeze equals
        ``f_n,ref``; False gives the thesis' law. Both produce the same object wrench ``F~``.
    reference_is_total_normal: the reference is the total normal force of both contacts,
        the load's share included (eq. RF1 of
        :func:`~sdh_control.control_kernels.computed_torque_terms`): what the pads measure
        and what the force bounds f_n,min, f_n,max are about. False (the thesis' law): the
        reference is the squeeze alone, and pads that are not vertical add the normal part
        of the load they carry (measured on the nominal ball at rest: +0.45 N on 2.5 N).
    """

    def __init__(
        self,
        model: HandModel,
        obj: ObjectModel | None = None,
        gains: CTGains | None = None,
        compensate_finger_squeeze: bool = True,
        reference_is_total_normal: bool = False,
    ) -> None:
        require_type(model, HandModel, "model")
        if obj is not None:
            require_type(obj, ObjectModel, "obj")
        self.model = model
        self.compensate_finger_squeeze = require_bool(compensate_finger_squeeze, "compensate_finger_squeeze")
        self.reference_is_total_normal = require_bool(reference_is_total_normal, "reference_is_total_normal")
        self.obj = ObjectModel() if obj is None else obj
        gains = CTGains() if gains is None else gains
        if not isinstance(gains, CTGains):
            raise ValueError(f"gains must be a CTGains, got {type(gains).__name__}")
        self.gains = gains
        self._kp = gains.kp_vec
        self._kd = gains.kd_vec
        self._effort = model.limits.effort_nm.copy()
        self._gravity_z = model.gravity_world[2]
        self._qdd, self._qdd_f, self._fn_int = np.zeros(model.nv), np.empty(4), np.empty(1)  # the tick's scratch
        self._carriage, self._fingers = _as_slice(model.carriage_idx), _as_slice(model.finger_idx)

    def compute(
        self,
        q: np.ndarray,
        v: np.ndarray,
        contacts: tuple[PadPoint, PadPoint],
        x: np.ndarray,
        x_dot: np.ndarray,
        x_d: np.ndarray,
        x_dot_d: np.ndarray,
        x_ddot_d: np.ndarray,
        fn_ref_n: float,
        carriage_acc: np.ndarray | None = None,
        kinematics: GraspKinematics | None = None,
        object_mass_kg: float | None = None,
    ) -> CTResult:
        """Finger torques for the measured joints and the estimated object state: the computed-torque
        law of eq. 4-21/4-22 on the combined dynamics of eq. 3-74 to 3-79, evaluated with RNEA.

        Parameters
        ----------
        q, v: measured joint positions [m, rad] and velocities [m/s, rad/s] (nq,), (nv,).
        contacts: current contact points (finger 1, finger 2), e.g. the pads' COPs.
        x, x_dot: estimated object pose (x [m], z [m], phi [rad]) and its rate (3,), (3,).
        x_d, x_dot_d, x_ddot_d: desired pose, rate and acceleration (3,) each.
        fn_ref_n: reference gripping force, the sum of both normal forces [N].
        carriage_acc: palm acceleration (x, z) [m/s^2], fed to RNEA; default zero.
        kinematics: grasp kinematics already computed for this ``q, v`` and these contacts
            (e.g. by the estimator); default: computed here (the hand model is updated with
            ``q, v``). Nothing else is read from the hand model's cache.
        object_mass_kg: an online estimate of the object's mass [kg] that replaces the
            nominal model's (see :class:`sdh_control.estimation.MassAdaptation`); the
            inertia scales with it.
        """
        model = self.model
        fn_ref_n = require_nonnegative(fn_ref_n, "fn_ref_n")
        a_c = np.zeros(2) if carriage_acc is None else carriage_acc
        # every tick: types and shapes here (the kernels index by them), finiteness on the
        # kernels' results below (any NaN or inf in these arrays reaches them), named by _refuse
        f, s3 = _F64, (3,)
        if not (type(q) is _ND and type(v) is _ND and type(x) is _ND and type(x_dot) is _ND and type(x_d) is _ND
                and type(x_dot_d) is _ND and type(x_ddot_d) is _ND and type(a_c) is _ND and q.shape == (model.nq,)
                and v.shape == (model.nv,) and x.shape == s3 and x_dot.shape == s3 and x_d.shape == s3
                and x_dot_d.shape == s3 and x_ddot_d.shape == s3 and a_c.shape == (2,) and q.dtype is f and v.dtype is f
                and x.dtype is f and x_dot.dtype is f and x_d.dtype is f and x_dot_d.dtype is f and x_ddot_d.dtype is f
                and a_c.dtype is f):
            q, v, x, x_dot, x_d, x_dot_d, x_ddot_d, a_c = (
                require_finite_vector(a, name, n) for a, name, n in zip(
                    (q, v, x, x_dot, x_d, x_dot_d, x_ddot_d, a_c), _ARGS, (model.nq, model.nv, 3, 3, 3, 3, 3, 2)))
        if object_mass_kg is not None:
            require_positive(object_mass_kg, "object_mass_kg")
        if kinematics is not None and not isinstance(kinematics, GraspKinematics):
            raise ValueError(f"kinematics must be a GraspKinematics or None, got {type(kinematics).__name__}")
        if kinematics is None:
            x = require_finite_vector(x, "x", 3)  # its position becomes the kinematics' object origin
            model.update(q, v)
            kin = grasp_kinematics(model, contacts, np.array([x[0], 0.0, x[1]]))
        else:
            kin = kinematics
        return self._compute(q, v, x, x_dot, x_d, x_dot_d, x_ddot_d, fn_ref_n, a_c, kin, object_mass_kg)

    def _compute(self, q: np.ndarray, v: np.ndarray, x: np.ndarray, x_dot: np.ndarray, x_d: np.ndarray,
                 x_dot_d: np.ndarray, x_ddot_d: np.ndarray, fn_ref_n: float, a_c: np.ndarray, kin: GraspKinematics,
                 object_mass_kg: float | None) -> CTResult:
        """:meth:`compute` for arguments already checked (float arrays of the right shapes, a
        non-negative float reference, a positive mass or None, the grasp kinematics): the
        grasp controller's tick, whose arguments the controller checked or built itself. The
        results are still checked."""
        model = self.model
        e = np.empty
        err, acc_cmd = e(3), e(3)  # kept by the result, as are the torque terms below
        qdd_f, fn_int = self._qdd_f, self._fn_int  # read here, not kept
        pose_control_accelerations(
            x, x_dot, x_d, x_dot_d, x_ddot_d, self._kp, self._kd, kin.points, kin.rotations, kin.object_position,
            kin.drifts, float(x_dot[2]), kin.J, kin.J_carriage, a_c,
            err, acc_cmd, qdd_f,
        )
        if not math.isfinite(sum(err.tolist()) + sum(acc_cmd.tolist()) + sum(qdd_f.tolist())):
            _refuse(q, v, x, x_dot, x_d, x_dot_d, x_ddot_d, a_c, (err, acc_cmd, qdd_f))
        qdd = self._qdd  # the joint accelerations for RNEA, filled in full every tick
        qdd[self._carriage] = a_c
        qdd[self._fingers] = qdd_f
        tau_g = model._rnea(q, v, qdd)[self._fingers]  # tau checked below
        w_o = _object_dynamics(self.obj, acc_cmd, self._gravity_z, object_mass_kg)
        tau_sat, tau, tau_grip, wrench, f_object = e(4), e(4), e(4), e(3), e(4)
        computed_torque_terms(
            kin.J, kin.G, kin.G_pinv, kin.points, kin.rotations, tau_g, w_o, float(fn_ref_n),
            self._effort, self.compensate_finger_squeeze, self.reference_is_total_normal,
            tau_sat, tau, tau_grip, wrench, f_object, fn_int,
        )
        if not math.isfinite(sum(tau.tolist())):  # an actuator never gets NaN
            _refuse(q, v, x, x_dot, x_d, x_dot_d, x_ddot_d, a_c, (tau,))
        return _CT_RESULT(tau_sat, tau, tau_grip, wrench, f_object, acc_cmd, err, tau_sat.tolist() != tau.tolist(), kin,
                          float(fn_int[0]))


_ND, _F64 = np.ndarray, np.dtype(np.float64)
_CT_RESULT = unchecked_constructor(CTResult)  # the tick's result: its arrays are the kernels' own


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A run of consecutive indices as a slice (a basic index: cheaper than an index array,
    the same elements), any other index array as it is."""
    lo = int(index[0])
    if index.tolist() == list(range(lo, lo + len(index))):
        return slice(lo, lo + len(index))
    return index
_ARGS = ("q", "v", "x", "x_dot", "x_d", "x_dot_d", "x_ddot_d", "carriage_acc")


def _refuse(*arrays) -> None:
    """Raise the ValueError for a computed-torque tick whose results (the last argument) are
    not finite: naming the first input that is not, or saying that finite ones overflowed.
    A sum of finite results can overflow too: then they are checked one by one."""
    *inputs, results = arrays
    for value, name in zip(inputs, _ARGS):
        require_finite_vector(value, name, value.shape[0])
    for r in results:
        require_finite_result(r, ", ".join(_ARGS) + ", object_mass_kg")


def max_grip_force(result: CTResult, fn_ref_n: float, effort_nm: np.ndarray) -> float:
    """Largest reference gripping force [N] the joint torque limits allow, the other torques
    of ``result`` (computed with ``fn_ref_n``) unchanged: grip torques are linear in the
    squeeze ``f_int`` (``result.grip_internal_n``), and the load's normal share
    (``fn_ref_n - f_int`` with a total-normal reference, else 0) comes on top."""
    if not isinstance(result, CTResult):
        raise ValueError(f"result must be a CTResult, got {type(result).__name__}")
    effort = require_finite_vector(effort_nm, "effort_nm", result.tau_grip_nm.shape[0])
    return _max_grip_force(result, require_nonnegative(fn_ref_n, "fn_ref_n"), effort)


def _max_grip_force(result: CTResult, fn_ref_n: float, effort: np.ndarray) -> float:
    """:func:`max_grip_force` for checked arguments (the grasp controller's tick). Never negative:
    a load whose normal share pulls the pads apart (``f_int`` above ``fn_ref_n``) while the torques
    are at their limits allows no reference at all, not a negative one."""
    fn_int = result.grip_internal_n if math.isfinite(result.grip_internal_n) else fn_ref_n
    share = fn_ref_n - fn_int
    return max(max_grip(result.tau_grip_nm, result.tau_unsaturated_nm, fn_int, effort) + share, 0.0)
