"""The hand-side controller as one object: what a real SDH driver would call every tick.

:class:`GraspController` consumes a :class:`~sdh_control.measurement.Measurement` (joint
encoders, the arm's palm position and the four pads) plus the palm's set-point, and returns
finger torques. It never sees the item's true properties. Modes, chosen by the caller (the
pick sequencer, :class:`sdh_control.sequencer.PickSequence`), one :class:`ControllerMode` each:

- ``HOLD_OPEN`` (:meth:`hold_open`): the fingers kept where they are;
- ``CLOSE`` (:meth:`close`): joint-space closing at a limited speed, each finger stopping where
  its pads feel contact (no item model needed); :meth:`start_grasp` then captures the grasp;
- ``SQUEEZE`` (:meth:`grasp`): computed torque on the object pose with the grip force ramping
  from the contact force to the initial reference; no adaptation (the floor still carries the
  item);
- ``LOAD``: the slow lift-off; extremum seeking with the probing gain ``gamma_load`` while the
  palm moves (``probing=True``), the mass estimate with ``mass_rate_load``; on entering the
  move mode the desired pose is re-captured where the item sits;
- ``MOVE``: transport and hold; extremum seeking with ``gamma`` (thesis eq. 6-10);
- ``PLACE`` (:meth:`place`): computed torque at a reference the caller chooses (the
  sequencer's lowering and release ramp), with no adaptation, mass update or slip events;
- ``OPEN`` (:meth:`open`): joint-space opening, the closing run outwards.

Per tick in the grasp modes: slip filters on each pad's COP -> object estimate (pads and
joints) -> the sliding slip (eq. RS1, :mod:`sdh_control.rolling`: the pads' rolling taken
out; without a valid estimate in the squeeze, the fingers close on; with pad frames, a frame
that misses a finger keeps the last valid grasp tick's torques) -> slip events (re-capture the
desired pose when one ends) -> computed torque with the
mass estimate -> extremum seeking clamped by the torque limits (opt-in: its slip gated on the
item's height, a rising slip and the sliding sense; the reference at least the path's
feed-forward, eq. RF2; its leak when secure, eq. RF3; none of it while a tug's way back
pushes the item onto the floor) -> mass estimate update. With
``reference_is_total_normal`` the reference is the pads' total normal force (eq. RF1).
"""

from __future__ import annotations

import math

import numpy as np

from sdh_control.closing import gentle_close_speed
from sdh_control.computed_torque import ComputedTorque, CTResult, _max_grip_force
from sdh_control.config import ControllerConfig
from sdh_control.control_output import _OUTPUT, GRASP_MODES, ControlOutput, ControllerMode
from sdh_control.estimation import MassAdaptation, ObjectEstimate, ObjectEstimator
from sdh_control.extremum_seeking import ExtremumSeeking
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel
from sdh_control.pad_frames import PadSlipEstimator
from sdh_control.rolling import RollingSlip
from sdh_control.validation import (
    require_bool,
    require_finite,
    require_finite_pair,
    require_nonnegative,
    require_positive,
    require_setpoint,
    require_type,
)

__all__ = ["ControlOutput", "ControllerMode", "GraspController", "GRASP_MODES"]

_SQUEEZE, _LOAD, _MOVE = GRASP_MODES




class GraspController:
    """Closing, computed torque, extremum seeking and the mass estimate, from measurements.

    Parameters
    ----------
    model: the hand model (Pinocchio); config: the parameters.
    """

    def __init__(self, model: HandModel, config: ControllerConfig | None = None) -> None:
        require_type(model, HandModel, "model")
        if config is not None:
            require_type(config, ControllerConfig, "config")
        self.model = model
        self.config = ControllerConfig() if config is None else config
        c = self.config
        self.ct = ComputedTorque(model, c.nominal, c.ct_gains, c.compensate_finger_squeeze, c.reference_is_total_normal)
        self.esc = ExtremumSeeking(c.esc_params)
        self.mass = MassAdaptation(c.nominal.mass_kg, c.mass_rate)
        self.estimator = ObjectEstimator(model)
        self.slip = PadSlipEstimator(c.slip_filter_params)  # per frame: sdh_control.pad_frames
        self.rolling = RollingSlip(model) if c.slip_rolling_free else None  # eq. RS1
        self._effort = model.limits.effort_nm
        self._fi = model.finger_idx
        self._q_ref: np.ndarray | None = None
        self._stopped = [False, False]
        self._q_close_start: np.ndarray | None = None  # finger references at the first close call
        self.x_offset: np.ndarray | None = None  # desired object pose relative to the palm
        self._fn_start = 0.0
        self._mode_start_s = 0.0
        self._mode: ControllerMode | None = None
        self.slipping = False
        self._slip_sum_prev = 0.0  # last tick's summed filtered slip (slip_gate_rising)
        self._fn_lift: float | None = None  # the reference when the move began (eq. RF2)
        self._secure_s = 0.0  # time since the last slip event (eq. RF3)
        self._fn_hw = math.inf  # the hardware limit of the last tick's grasp [N]
        self._held: tuple[np.ndarray, float] | None = None  # the last valid grasp tick's torques, reference
        self._g = -float(model.gravity_world[2])
        self.reanchors = 0
        self.fn_ref_n = math.nan
        self._open_from: np.ndarray | None = None  # finger angles where the opening began
        # the computed torque's desired pose, rate and acceleration and the palm acceleration
        self._desired = (np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2))

    # ------------------------------------------------------------------ slip
    def _slips(self, meas: Measurement) -> tuple[tuple[float, float], tuple[float, float]]:
        return self.slip._update(meas.time_s, meas.pads, meas.pad_time_s)  # a Measurement is checked

    def _sliding(self, meas: Measurement, est: ObjectEstimate, raw: tuple[float, float], filt: tuple[float, float]):
        """The sliding slip of eq. RS1 (:mod:`sdh_control.rolling`) with ``slip_rolling_free``, else the COP
        rate: the grasp modes' slip (the placing's touch-down watches the COP rate itself)."""
        sl = self.slip
        if self.rolling is None:
            return raw, filt
        return self.rolling.update(est, raw, filt, sl.stepped, sl.inv_dt, sl.alpha, meas)

    # ------------------------------------------------------------------ close
    def close(self, meas: Measurement) -> tuple[ControlOutput, bool]:
        """Close both fingers (proximal at ``close_speed_rad_s``, or, with ``close_clearance_rad``
        set, at the gentle closing's speed of the travel since the first call, eq. C2 of
        :mod:`sdh_control.closing`; distal keeping the pad orientation); a finger stops where
        its pads feel contact, and closes on if it stops feeling it (the item was pushed off it before the other finger arrived). Returns the
        output and whether both fingers touch."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        c = self.config
        q = meas.q
        qf = q[self._fi]
        if self._q_ref is None:
            self._q_ref = qf.copy()
        if self._q_close_start is None:
            self._q_close_start = self._q_ref.copy()
        for f in (1, 2):
            j = 2 * (f - 1)
            touching = meas.finger_in_contact(f)
            if not self._stopped[f - 1] and touching:
                self._stopped[f - 1] = True
                self._q_ref[j : j + 2] = qf[j : j + 2]
            elif self._stopped[f - 1] and not touching:
                # the item moved off this finger while the other was still closing: close on
                self._stopped[f - 1] = False
            if not self._stopped[f - 1]:
                w = self._close_speed(j)
                self._q_ref[j] = min(self._q_ref[j] + w * c.dt_s, 1.2)
                self._q_ref[j + 1] = self._q_ref[1 + j] - w * c.dt_s
        return self._joint_pd(meas), all(self._stopped)

    def _joint_pd(self, meas: Measurement) -> ControlOutput:
        """Track ``self._q_ref`` in joint space: gravity compensation plus the closing's PD
        (``close_kp``, ``close_kd``), clipped to the torque limits; no grasp output."""
        c = self.config
        q, v = meas.q, meas.v
        tau = self.model.gravity(q)[self._fi] + c.close_kp * (self._q_ref - q[self._fi]) - c.close_kd * v[self._fi]
        raw, filt = self._slips(meas)
        return _OUTPUT(np.clip(tau, -self._effort, self._effort), math.nan, raw, filt, self.mass.mass_kg,
                             None, None, math.nan, False)

    def _close_speed(self, j: int) -> float:
        """The proximal closing speed of the finger whose proximal joint is ``j`` [rad/s]."""
        c = self.config
        if c.close_clearance_rad is None:
            return c.close_speed_rad_s
        travel = self._q_ref[j] - self._q_close_start[j]
        return gentle_close_speed(travel, c.close_clearance_rad, c.close_speed_rad_s, c.close_slow_rad_s,
                                  c.close_approach_tau_s, c.close_margin_rad)

    def hold_open(self, meas: Measurement) -> ControlOutput:
        """Keep the fingers where they are (gravity compensated PD), e.g. before closing."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        if self._q_ref is None:
            self._q_ref = meas.q[self._fi].copy()
        return self._joint_pd(meas)

    # ------------------------------------------------------------------ grasp
    def start_grasp(self, meas: Measurement) -> bool:
        """Capture the grasp: the object pose relative to the palm becomes the desired one,
        and the grip force ramps from what the pads feel now. False without a valid grasp."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        est = self.estimator.estimate(meas)
        if not est.valid:
            return False
        self._capture(est, meas.q)
        self._fn_start = max(meas.grip_force_n, self.config.squeeze_start_min_n)  # the ramp's start
        self._mode = None
        self._fn_lift = None  # a new grasp: its own lift-off, slip history and hardware limit
        self._secure_s = 0.0
        self._slip_sum_prev = 0.0
        self._fn_hw = math.inf
        self._held = None
        if self.rolling is not None:
            self.rolling.reset()
        return True

    def _capture(self, est: ObjectEstimate, q: np.ndarray) -> None:
        """The estimated object pose relative to the palm becomes the desired one."""
        self.x_offset = est.pose - np.array([q[0], q[1], 0.0])

    def grasp(
        self,
        meas: Measurement,
        palm_setpoint: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
        mode: ControllerMode,
        *,
        ramp: float = 1.0,
        probing: bool = False,
        external_position: tuple[float, float] | None = None,
    ) -> ControlOutput:
        """One tick of the grasp controller.

        Parameters
        ----------
        meas: the measurement.
        palm_setpoint: the palm's (position, velocity, acceleration) (x, z) [m, m/s, m/s^2].
        mode: one of ``GRASP_MODES`` (see the module docstring).
        ramp: squeeze progress in [0, 1]: the reference is ``fn_start + ramp (fn_target -
            fn_start)``.
        probing: in the load mode, adapt with ``gamma_load`` (while the palm lifts).
        external_position: the object centre (x, z) [m] as another sensor measures it (a
            camera, motion capture; the simulator offers its own state for comparison runs),
            fed back to the computed torque instead of the estimated centre. Only the
            feedback changes: the angle stays the estimate's, and the desired pose is still
            captured from the estimate.
        """
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        require_setpoint(palm_setpoint, "palm_setpoint")
        require_finite(ramp, "ramp")
        if probing is not False and probing is not True:
            require_bool(probing, "probing")
        if external_position is not None:
            require_finite_pair(external_position, "external_position")
        if mode is not _SQUEEZE and mode is not _LOAD and mode is not _MOVE:
            raise ValueError(f"mode must be one of {[m.name for m in GRASP_MODES]}, got {mode!r}")
        if self.x_offset is None:
            raise RuntimeError("call start_grasp() before grasp()")
        c = self.config
        dt = c.dt_s
        raw, filt = self._slips(meas)
        q = meas.q
        est = self.estimator.estimate(meas)
        raw, filt = self._sliding(meas, est, raw, filt)
        if not est.valid:
            if mode is _SQUEEZE and self.config.squeeze_reclose:  # a light touch faded: close on
                self._held = None  # the fingers move on: nothing to hold
                return self.close(meas)[0]
            fn = self.fn_ref_n
            tau = self._blind_torques(meas, fn)
            return _OUTPUT(tau, fn, raw, filt, self.mass.mass_kg, est, None, math.nan, self.slipping)
        if mode is _LOAD and self._mode is not _LOAD:
            # the item is about to leave the floor: hold it where it sits now
            self._capture(est, q)
        if self._mode is _LOAD and mode is _MOVE:
            self._capture(est, q)
        if mode is _MOVE and self._fn_lift is None:
            self._fn_lift = self.esc.fn_ref_n
        self._mode = mode
        fn_target = c.constant_force_n if c.constant_force_n is not None else self.esc.fn_ref_n
        if mode is _MOVE and c.feedforward_margin is not None and c.constant_force_n is None:
            # never beyond what the finger torques allowed last tick (the seeking's own bound)
            fn_target = max(fn_target, min(self._feedforward(palm_setpoint[2][1]), self._fn_hw))
        if mode is _SQUEEZE:
            r = min(max(ramp, 0.0), 1.0)
            fn_ref = self._fn_start + r * (fn_target - self._fn_start)
        else:
            fn_ref = fn_target
        # with the signed gate only a slide (positive slip) counts, for slip events and seeking; a roll does not
        e1, e2 = (max(filt[0], 0.0), max(filt[1], 0.0)) if c.slip_gate_signed else filt
        slip_now = max(abs(e1), abs(e2))
        if mode is not _SQUEEZE:
            if slip_now > c.slip_on_m_s:
                self.slipping = True
            elif self.slipping and slip_now < c.slip_off_m_s:
                # a slip event ends: the item sits elsewhere on the pads; hold it there
                self.slipping = False
                self.reanchors += 1
                self._capture(est, q)
        pose = est.pose if external_position is None else np.array([external_position[0], external_position[1], est.pose[2]])
        res = self._computed_torque(meas, est, pose, palm_setpoint, fn_ref)
        # a tug's way back pushes the item onto the floor: the floor moves it, not a short grip
        pushed = c.load_descent_gate and mode is _LOAD and palm_setpoint[1][1] < 0.0
        if mode is not _SQUEEZE and not pushed:
            if c.constant_force_n is None:
                gamma = c.gamma_load if (mode is _LOAD and probing) else None
                slip_sum = abs(e1) + abs(e2)
                rising = not c.slip_gate_rising or slip_sum >= self._slip_sum_prev
                self._slip_sum_prev = slip_sum
                limit = self._hardware_limit(res, fn_ref)
                if rising and (c.slip_gate_drop_m is None or res.error[1] < -c.slip_gate_drop_m):
                    self.esc.update(e1, e2, dt, limit, gamma=gamma)
                self._secure_s = 0.0 if self.slipping else self._secure_s + dt
                if c.leak_per_s > 0.0 and self._secure_s >= c.secure_s:
                    floor = c.fn_init_n
                    if mode is _MOVE:
                        floor = max(floor, self._fn_lift * (c.feedforward_margin or 1.0))
                    self.esc.relax(floor, c.leak_per_s, dt)
            if mode is _LOAD and c.load_mass_always:
                self.mass.rate = c.mass_rate_load
                self.mass._advance(res.error[1], dt)
            elif not self.slipping:
                # the pose error tells the weight only while the item sits still on the pads
                self.mass.rate = c.mass_rate_load if mode is _LOAD else c.mass_rate
                self.mass._advance(res.error[1], dt)
        self.fn_ref_n = fn_ref
        self._held = (res.tau_nm, fn_ref)
        return _OUTPUT(
            res.tau_nm, fn_ref, raw, filt, self.mass.mass_kg, est, res,
            est.kinematics.gqm(), self.slipping,
        )

    def _blind_torques(self, meas: Measurement, fn_ref: float) -> np.ndarray:
        """The finger torques of a grasp tick without a valid estimate at the reference ``fn_ref``:
        with pad frames, the last valid grasp tick's, until the estimate is valid again (a frame
        that misses a finger's contact is 33 ms of a grasp the pads cannot see, not a loss: the
        pick's loss watch decides that), unless the reference asked for is below that tick's (the
        release's ramp: the grip is being let go); with pads read every tick, gravity compensation."""
        if meas.pad_time_s is not None and self._held is not None and fn_ref >= self._held[1]:
            return self._held[0].copy()  # each output owns its torques
        return self.model.gravity(meas.q)[self._fi]

    def _hardware_limit(self, res: CTResult, fn_ref: float) -> float:
        """The largest reference the finger torques allow at this tick's grasp [N], kept for
        the next tick's feed-forward (eq. RF2)."""
        self._fn_hw = _max_grip_force(res, fn_ref, self._effort)  # fn_ref checked, effort the model's
        return self._fn_hw

    def _feedforward(self, acc_z: float) -> float:
        """Eq. RF2, the anticipatory feed-forward (thesis 7-2: the path is known, so it is known
        when the accelerations are coming): ``f_ff = f_seek max(1, |g + a_z| / g) kappa``, with
        ``f_seek`` the seeking's reference (at the transport's start, what the lift-off's probe
        found carrying the item's weight), ``a_z`` the palm set-point's vertical acceleration
        and ``kappa`` = ``feedforward_margin``. The item's mass is not needed: the ratio of the
        loads is the path's. Scaling the seeking's current reference (since the third change of
        2026-12-18; before, the lift-off's) lets a slip in the move raise the applied reference
        at once: under a feed-forward of the lift-off's reference the seeking's rise stayed
        hidden until it passed it (measured on the simplified net: 3.65 toward 4.9 N under the
        feed-forward's 5.01 N while the item slid at up to 325 mm/s)."""
        return self.esc.fn_ref_n * max(1.0, abs(self._g + acc_z) / self._g) * self.config.feedforward_margin

    def _computed_torque(self, meas: Measurement, est: ObjectEstimate, pose: np.ndarray, palm_setpoint,
                         fn_ref: float) -> CTResult:
        """The computed-torque law on the object pose ``pose``: the desired pose is the captured
        offset carried by the palm set-point (position, velocity, acceleration), the palm's
        acceleration fed to RNEA, the mass estimate as the object's mass."""
        pos_d, vel_d, acc_d = palm_setpoint
        off = self.x_offset
        x_d, xdot_d, xddot_d, a_c = self._desired  # filled in full: the law reads them, keeps none
        x_d[0], x_d[1], x_d[2] = pos_d[0] + off[0], pos_d[1] + off[1], off[2]
        xdot_d[0], xdot_d[1] = vel_d
        xddot_d[0], xddot_d[1] = a_c[0], a_c[1] = acc_d
        # the law's own checks once, here: the measurement, set-point and estimate are checked
        # float arrays, the mass estimate stays within its positive bounds; the reference is
        # computed here, so it is checked here
        if not (type(fn_ref) is float and fn_ref >= 0.0 and fn_ref != math.inf):
            fn_ref = require_nonnegative(fn_ref, "fn_ref_n")
        return self.ct._compute(meas.q, meas.v, pose, est.twist, x_d, xdot_d, xddot_d, fn_ref, a_c, est.kinematics,
                                self.mass.mass_kg)

    # ------------------------------------------------------------------ place
    def place(
        self,
        meas: Measurement,
        palm_setpoint: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
        fn_ref_n: float,
    ) -> ControlOutput:
        """Computed torque on the object pose (the desired pose as last captured) with the
        reference ``fn_ref_n`` [N] chosen by the caller: no extremum seeking, no mass update,
        no slip events (the floor of the place box takes the item over, which the pads feel
        as slip). Used while the palm lowers onto the floor and while the grip is released."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        require_setpoint(palm_setpoint, "palm_setpoint")
        require_nonnegative(fn_ref_n, "fn_ref_n")
        if self.x_offset is None:
            raise RuntimeError("call start_grasp() before place()")
        raw, filt = self._slips(meas)
        # the COP rate itself, not eq. RS1: the floor turns the pads as it takes the item over,
        # and that rolling is the touch-down's first sign (nominal ball: 3.5 ms against 79 ms)
        est = self.estimator.estimate(meas)
        fn_ref = float(fn_ref_n)
        if not est.valid:
            return _OUTPUT(self._blind_torques(meas, fn_ref), fn_ref, raw, filt, self.mass.mass_kg, est, None, math.nan,
                           self.slipping)
        res = self._computed_torque(meas, est, est.pose, palm_setpoint, fn_ref)
        self.fn_ref_n = fn_ref
        self._held = (res.tau_nm, fn_ref)
        return _OUTPUT(res.tau_nm, fn_ref, raw, filt, self.mass.mass_kg, est, res, est.kinematics.gqm(), self.slipping)

    def open(self, meas: Measurement, speed_rad_s: float, opening_rad: float) -> ControlOutput:
        """Open both fingers in joint space: from the angles of the first call, the proximal
        references move outwards at ``speed_rad_s`` [rad/s] by at most ``opening_rad`` [rad],
        the distal ones the opposite way (the pads keep their orientation), tracked by the
        closing's gravity-compensated PD."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        require_positive(speed_rad_s, "speed_rad_s")
        require_nonnegative(opening_rad, "opening_rad")
        c = self.config
        q = meas.q
        qf = q[self._fi]
        if self._open_from is None:
            self._open_from = qf.copy()
            self._q_ref = qf.copy()
        step = float(speed_rad_s) * c.dt_s
        for j in (0, 2):
            target = self._open_from[j] - float(opening_rad)
            moved = max(self._q_ref[j] - step, target) - self._q_ref[j]
            self._q_ref[j] += moved
            self._q_ref[j + 1] -= moved
        return self._joint_pd(meas)
