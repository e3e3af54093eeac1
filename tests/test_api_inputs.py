"""Bad input at the public API of ``sdh_control`` (issue 17, item 2: no NaN reaches an actuator).

A property-based test drives every public entry point (the functions in ``sdh_control.__all__``,
the config and value dataclasses, and the public methods of the classes) from a valid call
with one argument replaced by a hostile value: NaN, +-inf, huge finite numbers, wrong shapes,
strings, None, bools, wrong objects. Each call must either raise ``ValueError`` (naming the
argument, where it is one of its own) or return finite numbers: a TypeError, an IndexError or
garbage is a failure. Documented "no value" sentinels (``fn_ref_n`` and ``gqm`` NaN while
closing, the NaN radius of a sphere that cannot be estimated, an invalid estimate's NaN pose)
are the only NaN allowed; the finger torques ``tau_nm`` must always be finite.

Then one plain test per failure the issue lists, and the rule that the compiled kernels are
reached only through checked entry points.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sdh_control
from sdh_control import (
    DISTAL_PAD,
    ComputedTorque,
    ControllerConfig,
    ControllerMode,
    CTGains,
    ESCParams,
    ExtremumSeeking,
    ForceBounds,
    GraspController,
    GraspQuality,
    HandModel,
    Hold,
    JointLimits,
    MassAdaptation,
    Measurement,
    ObjectEstimator,
    ObjectModel,
    PadGeometry,
    PadPoint,
    PadReading,
    PalmTrajectory,
    PickAndPlacePath,
    PickSequence,
    SequenceConfig,
    Shake,
    SlipFilter,
    SlipFilterParams,
    TrapezoidProfile,
    force_bounds,
    gentle_close_speed,
    gqm_percent,
    gqm_percent_comb,
    grasp_kinematics,
    grasp_pose,
    grasp_quality,
    grip_internal_force,
    in_friction_cone,
    plan_excitation,
    planar_grasp_matrix,
    read_pad,
    sphere_centre,
    time_above,
)
from sdh_control.planar_kernels import planar_grasp_matrix as planar_grasp_matrix_kernel
from sdh_control.planar_kernels import sphere_centre as sphere_centre_kernel

MODEL = HandModel()
GEOMETRY = MODEL.geometry()
A, C, E = 0.02858, 0.0865, 0.01283  # SDH geometry [m] (docs/model.md), as tests/test_grasp_controller.py
THETA = math.asin((A - E - 0.05) / C)  # proximal angle touching a 50 mm ball [rad]
Q_GRASP = np.array([0.0, 0.3, THETA, -THETA, THETA, -THETA])
U0, V0 = 0.021, 0.0102  # contact on the distal pads [m]
PALM = ((0.0, 0.3), (0.0, 0.0), (0.0, 0.0))
OFF = PadReading(0.0, (0.0, 0.0), False)
TOUCH = PadReading(1.0, (U0, V0), True)
PADS = (OFF, TOUCH, OFF, TOUCH)  # PAD_FRAMES order: both distal pads touch
CONTACTS = (PadPoint("f1_distal_pad", U0, V0), PadPoint("f2_distal_pad", U0, V0))
ROT = np.array([np.eye(3), np.eye(3)[:, [1, 0, 2]]])


def measurement(time_s=0.0, q=Q_GRASP, v=np.zeros(6), pads=PADS) -> Measurement:
    return Measurement(time_s, q, v, pads)


MEAS = measurement()
MEAS_OPEN = measurement(pads=(OFF, OFF, OFF, OFF))


def grasped() -> GraspController:
    ctl = GraspController(MODEL)
    assert ctl.start_grasp(MEAS)
    return ctl


def kinematics():
    MODEL.update(Q_GRASP, np.zeros(6))
    return grasp_kinematics(MODEL, CONTACTS)


def ct_args() -> dict:
    return dict(q=Q_GRASP, v=np.zeros(6), contacts=CONTACTS, x=np.array([0.0, 0.2, 0.0]), x_dot=np.zeros(3),
                x_d=np.array([0.0, 0.2, 0.0]), x_dot_d=np.zeros(3), x_ddot_d=np.zeros(3), fn_ref_n=2.45,
                carriage_acc=np.zeros(2), kinematics=None, object_mass_kg=0.3)


def sequence_step(meas, external_position=None):
    """A tick of a fresh pick (its settle phase: the controller holds the fingers open)."""
    return PickSequence(GraspController(MODEL), (0.0, 0.3)).step(meas, external_position=external_position)


def close_twice(meas):
    ctl = GraspController(MODEL, ControllerConfig(close_clearance_rad=0.25))
    ctl.close(MEAS_OPEN)
    return ctl.close(meas)


def _fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.init]


def config_call(cls):
    return lambda **kw: cls(**kw)


# Each entry: (name, call, valid keyword arguments, names whose values may be NaN in the result).
# A value of ``None`` in the valid arguments is an optional argument left out by default.
_SENTINELS = frozenset({"fn_ref_n", "gqm", "radius_m", "radius"})
ENTRIES = [
    # ----------------------------------------------------------------- config and value objects
    ("ControllerConfig", config_call(ControllerConfig), {k: getattr(ControllerConfig(), k) for k in _fields(ControllerConfig)}, _SENTINELS),
    ("SequenceConfig", config_call(SequenceConfig), {k: getattr(SequenceConfig(), k) for k in _fields(SequenceConfig)}, _SENTINELS),
    ("ESCParams", config_call(ESCParams), dict(gamma_n_per_m=70.0, fn_init_n=2.45), _SENTINELS),
    ("CTGains", config_call(CTGains), dict(kp=100.0, kd=500.0), _SENTINELS),
    ("ObjectModel", config_call(ObjectModel), dict(mass_kg=0.25, radius_m=0.05, inertia_kg_m2=2.5e-4), _SENTINELS),
    ("SlipFilterParams", config_call(SlipFilterParams), dict(cutoff_hz=250.0, rate_hz=2000.0), _SENTINELS),
    ("PadGeometry", config_call(PadGeometry), dict(name="distal", rows=13, cols=6, pitch_m=3.4e-3), _SENTINELS),
    ("PadReading", config_call(PadReading), dict(force_n=1.0, cop_m=(U0, V0), in_contact=True), _SENTINELS),
    ("PadPoint", config_call(PadPoint), dict(pad="f1_distal_pad", u_m=U0, v_m=V0), _SENTINELS),
    ("JointLimits", config_call(JointLimits), dict(lower_rad=-np.ones(4), upper_rad=np.ones(4), velocity_rad_s=np.ones(4),
                                                   effort_nm=np.ones(4)), _SENTINELS),
    ("Measurement", measurement, dict(time_s=0.0, q=Q_GRASP, v=np.zeros(6), pads=PADS), _SENTINELS),
    ("ForceBounds", config_call(ForceBounds), dict(fn_min_static_n=2.45, fn_min_kinetic_n=3.8, fn_max_n=5.7), _SENTINELS),
    ("GraspQuality", config_call(GraspQuality), dict(q1=0.1, q2=0.5, q3=0.01, singular_values=(0.2, 0.1)), _SENTINELS),
    ("MassAdaptation", config_call(MassAdaptation), dict(initial_kg=0.25, rate_kg_per_m_s=100.0, bounds_kg=(0.01, 5.0)),
     _SENTINELS),
    ("TrapezoidProfile.sample", lambda start, distance, v_max, a_max, t: TrapezoidProfile(start, distance, v_max, a_max).sample(t),
     dict(start=0.0, distance=0.3, v_max=1.5, a_max=3.0, t=0.1), _SENTINELS),
    ("TrapezoidProfile.sample_many", lambda ts: TrapezoidProfile(0.0, 0.3, 1.5, 3.0).sample_many(ts),
     dict(ts=np.linspace(-0.1, 1.0, 5)), _SENTINELS),
    ("Hold.sample_local", lambda pos, duration_s, tau: Hold(pos, duration_s).sample_local(tau),
     dict(pos=(0.0, 0.3), duration_s=0.5, tau=0.1), _SENTINELS),
    ("PickAndPlacePath.sample", lambda x0, z0, t0, apex, place, a_path_max, v_path_max, t_cruise_s, t:
        PickAndPlacePath(x0, z0, t0, apex, place, a_path_max, v_path_max, t_cruise_s).sample(t),
     dict(x0=0.0, z0=0.3, t0=1.0, apex=(0.48, 0.66), place=(0.96, 0.0), a_path_max=3.0, v_path_max=1.5, t_cruise_s=0.0451,
          t=1.5), _SENTINELS),
    ("PickAndPlacePath.sample_many", lambda ts: PickAndPlacePath(t0=1.0).sample_many(ts),
     dict(ts=np.linspace(0.0, 4.0, 7)), _SENTINELS),
    ("Shake.sample", lambda start, direction, accel, period_s, n_cycles, t0, t:
        Shake(start, direction, accel, period_s, n_cycles, t0).sample(t),
     dict(start=(0.0, 0.3), direction=(0.6, 0.8), accel=3.0, period_s=0.4, n_cycles=2, t0=0.0, t=0.25), _SENTINELS),
    ("Shake.sample_many", lambda ts: Shake((0.0, 0.3), (0.6, 0.8), 3.0).sample_many(ts),
     dict(ts=np.linspace(-0.1, 1.0, 6)), _SENTINELS),
    ("PalmTrajectory.sample", lambda t_start, t: PalmTrajectory.back_to_back(t_start, [Hold((0.0, 0.3), 0.2)]).sample(t),
     dict(t_start=0.5, t=0.6), _SENTINELS),
    ("PalmTrajectory.sample_many", lambda ts: PalmTrajectory(((0.0, Hold((0.0, 0.3), 0.2)),)).sample_many(ts),
     dict(ts=np.linspace(-0.1, 0.5, 4)), _SENTINELS),
    ("PalmTrajectory.phase_index", lambda t: PalmTrajectory(((0.0, Hold((0.0, 0.3), 0.2)),)).phase_index(t),
     dict(t=0.1), _SENTINELS),
    ("GraspPose.palm_xz", lambda radius_m, centre_xz: grasp_pose(GEOMETRY, radius_m).palm_xz(centre_xz),
     dict(radius_m=0.05, centre_xz=(0.0, 0.05)), _SENTINELS),
    ("GraspPose.finger_angles", lambda opening_rad: grasp_pose(GEOMETRY, 0.05).finger_angles(opening_rad),
     dict(opening_rad=0.25), _SENTINELS),
    # ----------------------------------------------------------------- functions
    ("gentle_close_speed", gentle_close_speed, dict(travel_rad=0.1, clearance_rad=0.25, omega_fast_rad_s=0.6,
                                                    omega_slow_rad_s=0.05, tau_s=0.15, margin_rad=0.02), _SENTINELS),
    ("sphere_centre", lambda **kw: dict(zip(("centre", "radius"), sphere_centre(**kw))), dict(points=np.array([[-0.05, 0.0, 0.2], [0.05, 0.0, 0.2]]),
                                          normals=np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])), _SENTINELS),
    ("planar_grasp_matrix", planar_grasp_matrix, dict(positions=np.array([[-0.05, 0.0, 0.0], [0.05, 0.0, 0.0]]),
                                                      rotations=ROT), _SENTINELS),
    ("plan_excitation", plan_excitation, dict(path=PickAndPlacePath(), t0=0.0, period_s=0.4, n_cycles=2), _SENTINELS),
    ("force_bounds", force_bounds, dict(mass_kg=0.25, mu_static=1.0, mu_kinetic=0.8, a_z_max=2.43, g=9.81, margin=1.5),
     _SENTINELS),
    ("gqm_percent", gqm_percent, dict(gqm_series_or_means=np.array([0.1, 0.2]), gqm_max=0.3), _SENTINELS),
    ("gqm_percent_comb", gqm_percent_comb, dict(gqm_percent_mean=np.array([90.0]), t_percent=np.array([50.0])), _SENTINELS),
    ("grasp_quality", grasp_quality, dict(H_planar=np.arange(12.0).reshape(3, 4) / 10), _SENTINELS),
    ("in_friction_cone", in_friction_cone, dict(f=np.array([1.0, 0.2, 0.0]), mu=0.8, tol=1e-9), _SENTINELS),
    ("time_above", time_above, dict(gqm_percent_series=np.array([90.0, 96.0, 99.0]), threshold=95.0, dt_s=None,
                                    times_s=np.array([0.0, 0.1, 0.3])), _SENTINELS),
    ("grasp_pose", grasp_pose, dict(geometry=GEOMETRY, radius_m=0.05), _SENTINELS),
    ("read_pad", read_pad, dict(geometry=DISTAL_PAD, pressures_pa=np.full((13, 6), 1000.0), threshold_n=0.05), _SENTINELS),
    ("grasp_kinematics", lambda model, contacts, object_position: grasp_kinematics(model, contacts, object_position),
     dict(model=MODEL, contacts=CONTACTS, object_position=np.array([0.0, 0.0, 0.2])), _SENTINELS),
    ("grip_internal_force", grip_internal_force, dict(kin=kinematics(), fn_n=2.45), _SENTINELS),
    # ----------------------------------------------------------------- HandModel
    ("HandModel.update", MODEL.update, dict(q=Q_GRASP, v=np.zeros(6)), _SENTINELS),
    ("HandModel.gravity", MODEL.gravity, dict(q=Q_GRASP), _SENTINELS),
    ("HandModel.mass_matrix", MODEL.mass_matrix, dict(q=Q_GRASP), _SENTINELS),
    ("HandModel.nonlinear_effects", MODEL.nonlinear_effects, dict(q=Q_GRASP, v=np.ones(6)), _SENTINELS),
    ("HandModel.coriolis_matrix", MODEL.coriolis_matrix, dict(q=Q_GRASP, v=np.ones(6)), _SENTINELS),
    ("HandModel.rnea", MODEL.rnea, dict(q=Q_GRASP, v=np.ones(6), a=np.ones(6)), _SENTINELS),
    ("HandModel.configuration", MODEL.configuration, dict(carriage_xz=(0.0, 0.3), fingers=Q_GRASP[2:]), _SENTINELS),
    ("HandModel.pad_point_world", MODEL.pad_point_world, dict(point=CONTACTS[0]), _SENTINELS),
    ("HandModel.pad_normal_world", MODEL.pad_normal_world, dict(pad="f1_distal_pad"), _SENTINELS),
    ("HandModel.finger_columns", MODEL.finger_columns, dict(finger=1), _SENTINELS),
    ("HandModel.v_index", MODEL.v_index, dict(joint="f1_distal"), _SENTINELS),
    ("HandModel.frame_id", MODEL.frame_id, dict(frame="f1_distal_pad"), _SENTINELS),
    # ----------------------------------------------------------------- the controller's parts
    ("ExtremumSeeking.update", lambda **kw: ExtremumSeeking().update(**kw),
     dict(eta1_f=0.01, eta2_f=-0.01, dt_s=5e-4, fn_limit_n=10.0, gamma=150.0), _SENTINELS),
    ("ExtremumSeeking.relax", lambda **kw: ExtremumSeeking(ESCParams(fn_init_n=5.0)).relax(**kw),
     dict(target_n=2.45, rate_per_s=2.0, dt_s=5e-4), _SENTINELS),
    ("MassAdaptation.update", lambda **kw: MassAdaptation(0.25, 100.0).update(**kw), dict(error_z_m=-0.001, dt_s=5e-4),
     _SENTINELS),
    ("SlipFilter.update", lambda cop_m, in_contact: [SlipFilter().update(cop_m, in_contact) for _ in range(2)],
     dict(cop_m=0.02, in_contact=True), _SENTINELS),
    ("ObjectEstimator.estimate", lambda meas: ObjectEstimator(MODEL).estimate(meas), dict(meas=MEAS), _SENTINELS),
    ("ComputedTorque", ComputedTorque, dict(model=MODEL, obj=ObjectModel(), gains=CTGains(), compensate_finger_squeeze=True),
     _SENTINELS),
    ("GraspKinematics", lambda **kw: dataclasses.replace(kinematics(), **kw).G_pinv,
     {k: getattr(kinematics(), k) for k in ("object_position", "points", "rotations", "G", "J", "J_carriage", "drifts")},
     _SENTINELS),
    ("PalmTrajectory.from_timed", lambda segments: (PalmTrajectory.from_timed(*segments) if isinstance(segments, tuple)
                                                    else PalmTrajectory.from_timed(segments)).sample(2.0),
     dict(segments=(Shake((0.0, 0.0), (0.6, 0.8), 3.0, t0=0.0), PickAndPlacePath(t0=0.8))), _SENTINELS),
    ("HandModel.placement", lambda frame: MODEL.placement(frame).translation, dict(frame="f1_distal_pad"), _SENTINELS),
    ("ComputedTorque.compute", lambda **kw: ComputedTorque(MODEL).compute(**kw), ct_args(), _SENTINELS),
    # ----------------------------------------------------------------- GraspController, PickSequence
    ("GraspController", GraspController, dict(model=MODEL, config=ControllerConfig()), _SENTINELS),
    ("GraspController.hold_open", lambda meas: GraspController(MODEL).hold_open(meas), dict(meas=MEAS), _SENTINELS),
    ("GraspController.close", close_twice, dict(meas=MEAS_OPEN), _SENTINELS),
    ("GraspController.start_grasp", lambda meas: GraspController(MODEL).start_grasp(meas), dict(meas=MEAS), _SENTINELS),
    ("GraspController.grasp", lambda **kw: grasped().grasp(**kw),
     dict(meas=MEAS, palm_setpoint=PALM, mode=ControllerMode.MOVE, ramp=1.0, probing=False,
          external_position=(0.0, 0.2)), _SENTINELS),
    ("GraspController.place", lambda **kw: grasped().place(**kw), dict(meas=MEAS, palm_setpoint=PALM, fn_ref_n=2.0),
     _SENTINELS),
    ("GraspController.open", lambda **kw: GraspController(MODEL).open(**kw),
     dict(meas=MEAS, speed_rad_s=1.0, opening_rad=0.3), _SENTINELS),
    ("PickSequence", lambda controller, palm_start, config, dt_s: PickSequence(controller, palm_start, config, dt_s),
     dict(controller=GraspController(MODEL), palm_start=(0.0, 0.3), config=SequenceConfig(), dt_s=5e-4), _SENTINELS),
    ("PickSequence.step", sequence_step, dict(meas=MEAS, external_position=(0.0, 0.2)), _SENTINELS),
]
ENTRY_NAMES = [e[0] for e in ENTRIES]

_BAD_SCALARS = [math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, 0.0, 1e-300, "1.0", "no", None, True, False, 3,
                [1.0], object()]


def _bad_values(valid):
    """A strategy of hostile replacements for the argument whose valid value is ``valid``."""
    generic = st.sampled_from(_BAD_SCALARS)
    if isinstance(valid, np.ndarray) and valid.dtype.kind == "f":
        shape = valid.shape

        @st.composite
        def poisoned(draw):
            arr = valid.copy()
            idx = tuple(draw(st.integers(0, n - 1)) for n in shape)
            arr[idx] = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e308]))
            return arr

        wrong = st.sampled_from([valid[..., :-1] if valid.shape[-1] > 1 else np.zeros(0), np.ones((1, 3)), np.zeros(0),
                                 valid.astype(str), valid.tolist() + [1.0] if valid.ndim == 1 else valid.ravel()])
        return st.one_of(poisoned(), wrong, generic)
    if isinstance(valid, tuple) and valid and isinstance(valid[0], tuple):  # the palm set-point
        @st.composite
        def poisoned_setpoint(draw):
            parts = [list(p) for p in valid]
            i, j = draw(st.integers(0, len(parts) - 1)), draw(st.integers(0, 1))
            parts[i][j] = draw(st.sampled_from([math.nan, math.inf, -math.inf, "0.1", None]))
            return tuple(tuple(p) for p in parts)

        wrong = st.sampled_from([((0.0, 0.3, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), valid[:2], valid + (valid[0],),
                                 np.zeros((3, 3)), np.zeros(6)])
        return st.one_of(poisoned_setpoint(), wrong, generic)
    if isinstance(valid, tuple) and len(valid) == 2 and all(isinstance(v, float) for v in valid):  # an (x, z) pair
        return st.one_of(st.tuples(st.sampled_from([math.nan, math.inf, 0.0, "x"]), st.sampled_from([0.3, math.nan])),
                         st.sampled_from([(0.0,), (0.0, 0.3, 0.0), "xz", np.array([np.nan, 0.0])]), generic)
    return generic


def _plain_fault(value) -> bool:
    """A value wrong by itself (NaN, inf, a string, None, an object, or an array holding
    NaN or inf), whose refusal must name its argument; an extreme finite number may instead
    be refused by a check it causes downstream (an overflow, a derived limit)."""
    if isinstance(value, (str, bytes)) or value is None or type(value) is object:
        return True
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        return not np.isfinite(value).all()
    return False


def _assert_finite(value, allow_nan: frozenset, path: str = "result") -> None:
    """Every number in ``value`` finite (NaN allowed only under the names in ``allow_nan``,
    and in an estimate that says it is not valid)."""
    if value is None or isinstance(value, (bool, np.bool_, str, ControllerMode)) or callable(value) and not \
            dataclasses.is_dataclass(value):
        return
    if isinstance(value, (int, float, np.integer, np.floating)):
        assert math.isfinite(value), f"{path} = {value!r}"
        return
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert np.isfinite(value).all(), f"{path} = {value!r}"
        return
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        invalid_estimate = getattr(value, "valid", True) is False
        for f in dataclasses.fields(value):
            if f.name.startswith("_") or f.name in ("geometry", "params"):
                continue
            item = getattr(value, f.name)
            if f.name in allow_nan or invalid_estimate:
                continue
            _assert_finite(item, allow_nan, f"{path}.{f.name}")
        return
    if isinstance(value, tuple) and hasattr(value, "_fields"):  # a NamedTuple (SequenceTick)
        for name in value._fields:
            _assert_finite(getattr(value, name), allow_nan, f"{path}.{name}")
        return
    if isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            _assert_finite(item, allow_nan, f"{path}[{i}]")
        return
    if isinstance(value, dict):
        for k, item in value.items():
            if k in allow_nan:
                continue
            _assert_finite(item, allow_nan, f"{path}[{k!r}]")
        return
    if hasattr(value, "__dict__"):  # a result object (a trajectory, a controller): its numbers
        for k, item in vars(value).items():
            if not k.startswith("_") and k not in allow_nan and k not in ("model", "config", "params", "controller"):
                _assert_finite(item, allow_nan, f"{path}.{k}")


def _call(entry, kwargs):
    name, call, _, allow_nan = entry
    kwargs = {k: v for k, v in kwargs.items() if not (v is None and k in _OPTIONAL.get(name, ()))}
    return call(**kwargs)


_OPTIONAL = {"time_above": ("dt_s",)}


@pytest.mark.parametrize("entry", ENTRIES, ids=ENTRY_NAMES)
def test_valid_calls_return_finite_numbers(entry) -> None:
    """The starting points are valid: each returns finite numbers (with the torques), so a
    failure below is the replaced argument's."""
    result = _call(entry, entry[2])
    _assert_finite(result, entry[3])
    if isinstance(result, tuple) and result and hasattr(result[0], "tau_nm"):
        result = result[0]
    if hasattr(result, "tau_nm"):
        assert result.tau_nm.shape == (4,) and np.isfinite(result.tau_nm).all()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow on the way to a refusal
@settings(max_examples=1500)
@given(data=st.data())
def test_hostile_arguments_raise_value_error_or_give_finite_numbers(data) -> None:
    """One argument of a valid call replaced by a hostile value: ValueError, or finite numbers
    (an actuator command is never NaN)."""
    entry = data.draw(st.sampled_from(ENTRIES), label="entry")
    name, _, valid, allow_nan = entry
    arg = data.draw(st.sampled_from(sorted(valid)), label="argument")
    bad = data.draw(_bad_values(valid[arg]), label="value")
    kwargs = dict(valid, **{arg: bad})
    try:
        result = _call(entry, kwargs)
    except ValueError as err:
        if _plain_fault(bad):
            assert arg in str(err), f"{name}({arg}={bad!r}) raised {err!r}, which does not name {arg}"
        return
    _assert_finite(result, allow_nan, f"{name}({arg}={bad!r})")


# ---------------------------------------------------------------- the failures issue 17 lists


@pytest.mark.parametrize("setpoint, part", [
    (((math.nan, 0.3), (0.0, 0.0), (0.0, 0.0)), "position"),
    (((0.0, 0.3), (math.inf, 0.0), (0.0, 0.0)), "velocity"),
    (((0.0, 0.3), (0.0, 0.0), (0.0, -math.inf)), "acceleration"),
    (((0.0, 0.3, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), "position"),  # a 3-element set-point
    (((0.0, 0.3), (0.0, 0.0)), "palm_setpoint"),
])
@pytest.mark.parametrize("mode", [ControllerMode.SQUEEZE, ControllerMode.LOAD, ControllerMode.MOVE])
def test_grasp_refuses_a_non_finite_or_misshaped_palm_setpoint(setpoint, part, mode) -> None:
    ctl = grasped()
    with pytest.raises(ValueError, match=f"palm_setpoint.*{part}|palm_setpoint must"):
        ctl.grasp(MEAS, setpoint, mode)
    out = ctl.grasp(MEAS, PALM, mode)  # the refused call changed nothing: the next tick is fine
    assert np.isfinite(out.tau_nm).all()


def test_place_refuses_a_nan_setpoint_and_reference() -> None:
    with pytest.raises(ValueError, match="palm_setpoint position"):
        grasped().place(MEAS, ((math.nan, 0.3), (0.0, 0.0), (0.0, 0.0)), 2.0)
    with pytest.raises(ValueError, match="fn_ref_n"):
        grasped().place(MEAS, PALM, math.nan)


def test_sphere_centre_refuses_a_one_by_three_input_and_matches_the_kernel() -> None:
    points = np.array([[-0.05, 0.0, 0.2], [0.05, 0.0, 0.2]])
    normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"points must have shape \(2, 3\)"):
        sphere_centre(points[:1], normals)
    with pytest.raises(ValueError, match=r"normals must have shape \(2, 3\)"):
        sphere_centre(points, normals[:1])
    with pytest.raises(ValueError, match="normals must be finite"):
        sphere_centre(points, np.array([[math.nan, 0.0, 0.0], [-1.0, 0.0, 0.0]]))
    centre, radius = sphere_centre(points, normals)
    ref_c, ref_r = sphere_centre_kernel(points, normals)
    assert centre.tolist() == ref_c.tolist() == [0.0, 0.0, 0.2] and radius == ref_r == pytest.approx(0.05, abs=1e-15)


def test_planar_grasp_matrix_is_the_checked_kernel() -> None:
    pos = np.array([[-0.05, 0.0, 0.01], [0.05, 0.0, -0.02]])
    assert planar_grasp_matrix(pos, ROT).tolist() == planar_grasp_matrix_kernel(pos, ROT).tolist()
    with pytest.raises(ValueError, match="rotations must have shape"):
        planar_grasp_matrix(pos, ROT[:1])
    with pytest.raises(ValueError, match="positions must be finite"):
        planar_grasp_matrix(np.array([[math.nan, 0, 0], [0, 0, 0.0]]), ROT)


@pytest.mark.parametrize("kwargs, field", [
    (dict(eta1_f=math.nan), "eta1_f"), (dict(eta2_f=math.inf), "eta2_f"), (dict(dt_s=-5e-4), "dt_s"),
    (dict(dt_s=0.0), "dt_s"), (dict(fn_limit_n=math.nan), "fn_limit_n"), (dict(gamma=-1.0), "gamma"),
    (dict(eta1_f="0.1"), "eta1_f"), (dict(eta1_f=1e308, eta2_f=1e308, fn_limit_n=math.inf), "eta1_f"),
])
def test_extremum_seeking_update_refuses_nan_and_a_negative_step(kwargs, field) -> None:
    esc = ExtremumSeeking(ESCParams(deadband_m_s=0.0))  # the thesis' law
    args = dict(eta1_f=0.01, eta2_f=0.01, dt_s=5e-4, fn_limit_n=10.0) | kwargs
    with pytest.raises(ValueError, match=field):
        esc.update(**args)
    assert esc.fn_ref_n == ESCParams().fn_init_n  # refused before any change
    # eq. 4-46: one step of 70 N/m * 0.02 m/s for 0.5 ms
    assert esc.update(0.01, -0.01, 5e-4) == pytest.approx(ESCParams().fn_init_n + 70.0 * 0.02 * 5e-4, rel=1e-15)


@pytest.mark.parametrize("kwargs, field", [
    (dict(target_n=math.nan), "target_n"), (dict(rate_per_s=-1.0), "rate_per_s"), (dict(dt_s=-5e-4), "dt_s"),
    (dict(dt_s=math.inf), "dt_s"), (dict(target_n="2"), "target_n"),
])
def test_extremum_seeking_relax_refuses_nan_and_a_negative_step(kwargs, field) -> None:
    esc = ExtremumSeeking(ESCParams(fn_init_n=5.0))
    with pytest.raises(ValueError, match=field):
        esc.relax(**(dict(target_n=2.45, rate_per_s=2.0, dt_s=5e-4) | kwargs))
    assert esc.fn_ref_n == 5.0
    # eq. RF3: the excess over the target decays as exp(-rate dt)
    assert esc.relax(2.45, 2.0, 5e-4) == pytest.approx(2.45 + 2.55 * math.exp(-1e-3), rel=1e-15)


@pytest.mark.parametrize("kwargs, field", [
    (dict(error_z_m=math.nan), "error_z_m"), (dict(error_z_m=-math.inf), "error_z_m"), (dict(dt_s=-5e-4), "dt_s"),
    (dict(dt_s=math.nan), "dt_s"), (dict(error_z_m=None), "error_z_m"),
])
def test_mass_adaptation_update_refuses_nan_and_a_negative_step(kwargs, field) -> None:
    mass = MassAdaptation(0.25, 100.0)
    with pytest.raises(ValueError, match=field):
        mass.update(**(dict(error_z_m=-0.001, dt_s=5e-4) | kwargs))
    assert mass.mass_kg == 0.25
    assert mass.update(-0.001, 5e-4) == pytest.approx(0.25 + 100.0 * 0.001 * 5e-4, rel=1e-15)  # m_dot = -rate e_z


@pytest.mark.parametrize("ts", [[math.nan], [0.0, math.inf], np.array([1.0, -math.inf]), ["1.0"]])
def test_path_sampling_refuses_non_finite_times(ts) -> None:
    path = PickAndPlacePath()
    with pytest.raises(ValueError, match="ts must"):
        path.sample_many(ts)
    with pytest.raises(ValueError, match="t must be finite"):
        path.sample(math.nan)
    pos, _, _ = path.sample_many([0.0, path.duration])  # finite times still give the ends
    assert pos.tolist() == [list(path.start_pos), list(path.end_pos)]


@pytest.mark.parametrize("kwargs, field", [
    (dict(kp="100"), "kp"), (dict(kd=True), "kd"), (dict(kp=(1.0, 2.0, "3")), r"kp\[2\]"),
    (dict(compensate_finger_squeeze="no"), "compensate_finger_squeeze"), (dict(load_mass_always=1), "load_mass_always"),
    (dict(gamma="70"), "gamma"), (dict(rate_hz="2000"), "rate_hz"), (dict(constant_force_n="3"), "constant_force_n"),
])
def test_controller_config_types(kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        ControllerConfig(**kwargs)


def test_config_keeps_real_numbers_and_flags() -> None:
    cfg = ControllerConfig(kp=100, kd=np.float64(500.0), compensate_finger_squeeze=np.bool_(False))
    assert cfg.ct_gains.kp_vec.tolist() == [100.0] * 3 and cfg.ct_gains.kd_vec.tolist() == [500.0] * 3
    assert ControllerConfig(kp=(1.0, 2.0, 3.0)).ct_gains.kp_vec.tolist() == [1.0, 2.0, 3.0]


def test_sequence_config_types() -> None:
    with pytest.raises(ValueError, match="place_floor_z_m"):
        SequenceConfig(place_floor_z_m="0")
    with pytest.raises(ValueError, match="place"):
        SequenceConfig(place="no")


def test_hand_model_refuses_non_finite_and_misshaped_joints() -> None:
    with pytest.raises(ValueError, match=r"q must have shape \(6,\)"):
        MODEL.gravity(np.zeros(5))
    with pytest.raises(ValueError, match="v must be finite"):
        MODEL.update(Q_GRASP, np.array([0, 0, 0, 0, 0, math.nan]))
    with pytest.raises(ValueError, match="unknown frame") as err:
        MODEL.frame_id("nope")
    assert isinstance(err.value, KeyError)  # the lookup error it always was, now also a ValueError


# ---------------------------------------------------------------- the kernels stay behind checks


def test_no_compiled_kernel_is_exported_from_the_package() -> None:
    """Every name of ``sdh_control.__all__`` is a checked Python entry point, never a numba
    dispatcher (whose wrong-shaped input reads out of bounds)."""
    kernels = [n for n in sdh_control.__all__ if isinstance(getattr(sdh_control, n), numba.core.registry.CPUDispatcher)]
    assert kernels == []
    assert isinstance(sphere_centre_kernel, numba.core.registry.CPUDispatcher)  # the check can fail


def test_only_the_kernel_modules_export_compiled_kernels() -> None:
    """Outside the compiled layer (:mod:`sdh_control.planar_kernels`,
    :mod:`sdh_control.control_kernels`, unchecked by design and called only from checked code)
    no module of the package lists a numba dispatcher in its ``__all__``."""
    import importlib
    import pkgutil

    found = []
    for info in pkgutil.iter_modules(sdh_control.__path__):
        if info.name in ("planar_kernels", "control_kernels", "__main__"):
            continue
        mod = importlib.import_module(f"sdh_control.{info.name}")
        found += [f"{info.name}.{n}" for n in getattr(mod, "__all__", ())
                  if isinstance(getattr(mod, n), numba.core.registry.CPUDispatcher)]
    assert found == []


def test_checked_entry_points_return_what_the_kernels_return() -> None:
    """The checks only reject, they convert nothing that changes a value: a controller tick
    gives the same torques, bit for bit, with the joints as lists and the set-point as mixed
    arrays, tuples and ints as with the usual float arrays and tuples."""
    a = grasped().grasp(MEAS, PALM, ControllerMode.MOVE)
    b = grasped().grasp(measurement(q=Q_GRASP.tolist(), v=[0.0] * 6), (np.array([0.0, 0.3]), [0.0, 0.0], (0, 0)),
                        ControllerMode.MOVE)
    assert a.tau_nm.tolist() == b.tau_nm.tolist()
