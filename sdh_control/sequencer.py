"""The pick's phase sequence, as a real SDH driver runs it (thesis 5-6, 6; SPEC section 7).

:class:`SequenceConfig` (:mod:`sdh_control.sequence_config`) holds the parameters of the phases:
how long the hand waits, closes and squeezes, the load phase's tugs and slow lift-off, the
optional excitation, the placing (or the hold at the place location), and how long a finger
may lack pad contact before the item counts as lost.

:class:`PickSequence` runs them. Each control tick the driver reads a
:class:`~sdh_control.measurement.Measurement`, calls :meth:`PickSequence.step`, and sends
what it returns: the finger torques to the hand and the palm set-point to the arm. The
sequence calls the :class:`~sdh_control.grasp_controller.GraspController` itself, in the mode
its phase asks for, so the phase logic and the controller's answers (both pads touching, the
grasp captured, the filtered slip the tugs watch) stay in one place.

Phases (:class:`Phase`, in this order; ``PHASES`` holds their names):

1. ``settle``    the hand waits open around the item (``HOLD_OPEN``);
2. ``close``     both fingers close until both pads feel contact (``CLOSE``); closing longer
                 than ``close_timeout_s`` ends the pick (``Status.NO_GRASP``);
3. ``squeeze``   computed torque; the reference ramps over the first half of ``squeeze_s``
                 from the felt force to its initial value (``SQUEEZE``);
4. ``load``      (default on; not in the thesis) the palm tugs the item straight up and back
                 (one excitation cycle, zero net motion) as long as the pads slid more than
                 ``load_tug_slip_m`` along it during the last tug, at most ``load_tugs``
                 times, then lifts it slowly off the floor, probing with the high gain while it
                 rises (``LOAD``; the "load" phase of Romano et al. 2011);
5. ``excite``    (optional) the shake before transport (thesis 6-4) (``MOVE``);
6. ``transport`` the triangle path to the place box, from the lifted point (``MOVE``);
7. ``hold``      without ``place``: at the place location for ``hold_s`` (``MOVE``); then
                 ``Status.DONE``.

With ``place`` (the default; thesis 7-2, "Placement") the transport is followed instead by:

8. ``steady``    (with ``sway_damp``, default on) the palm follows a swinging load's sideways
                 pull until the pads feel no sway for ``sway_window_s`` (at most ``sway_max_s``;
                 :class:`~sdh_control.sway.SwayDamper`, eqs. S1-S2), reference held (``PLACE``);
9. ``lower``     the palm goes straight down at eq. P1's speed (a slower stage only near the
                 floor, eq. P3), reference held (``PLACE``), until the
                 :class:`~sdh_control.placing.TouchdownDetector` feels the item stop; the lowest
                 safe palm height first (:func:`~sdh_control.placing.lowest_palm_z`) ends the
                 pick still holding it (``Status.NOT_PLACED``);
10. ``release``  the palm stops and the reference ramps to zero over ``release_s`` (``PLACE``);
11. ``open``     the fingers open by ``open_rad`` in joint space (``OPEN``);
12. ``retreat``  the palm rises by ``retreat_m``, the fingers held open (``OPEN``); then
                 ``Status.DONE``.

From the squeeze on (with ``squeeze_reclose``, the load), a finger without pad contact for ``loss_window_s`` ends the pick
(``Status.LOST``, with the time the contact went: with pad frames, the sampling time of the
first frame that missed it; :class:`sdh_control.pad_loss.PadLossWatch`), until the grip is let
go (the release).
:func:`grasp_pose` (:mod:`sdh_control.grasp_pose`) gives where the approach should leave the
palm and fingers around an item of a given size.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from sdh_control.extremum_seeking import plan_excitation
from sdh_control.grasp_controller import ControllerMode, ControlOutput, GraspController
from sdh_control.measurement import Measurement
from sdh_control.pad_loss import PadLossWatch
from sdh_control.pick_path import PickAndPlacePath, Shake
from sdh_control.placing import Stop, TouchdownDetector, lowest_palm_z, plan_lowering, touchdown_slip_threshold, touchdown_speed
from sdh_control.profiles import synchronised_segment
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sway import SwayDamper, lateral_load_n
from sdh_control.trajectory import Hold, PalmSetpoint, PalmTrajectory
from sdh_control.validation import require_finite_pair, require_positive, require_type

__all__ = ["Phase", "PHASES", "PLACING_PHASES", "GRASPED_PHASES", "Status", "SequenceTick", "PickSequence"]


class Phase(Enum):
    """The pick's phases, in their order."""

    SETTLE = "settle"
    CLOSE = "close"
    SQUEEZE = "squeeze"
    LOAD = "load"
    EXCITE = "excite"
    TRANSPORT = "transport"
    HOLD = "hold"
    STEADY = "steady"
    LOWER = "lower"
    RELEASE = "release"
    OPEN = "open"
    RETREAT = "retreat"


#: the phase names in order (``PHASES.index(name)`` is a phase's number in recorded series)
PHASES = tuple(p.value for p in Phase)
_ORDER = {p: i for i, p in enumerate(Phase)}
_SETTLE, _CLOSE, _SQUEEZE, _LOAD, _EXCITE, _TRANSPORT, _HOLD, _STEADY, _LOWER, _RELEASE, _OPEN, _RETREAT = Phase
_MODE = {_SETTLE: ControllerMode.HOLD_OPEN, _CLOSE: ControllerMode.CLOSE, _SQUEEZE: ControllerMode.SQUEEZE,
         _LOAD: ControllerMode.LOAD, _EXCITE: ControllerMode.MOVE, _TRANSPORT: ControllerMode.MOVE,
         _HOLD: ControllerMode.MOVE, _STEADY: ControllerMode.PLACE, _LOWER: ControllerMode.PLACE, _RELEASE: ControllerMode.PLACE,
         _OPEN: ControllerMode.OPEN, _RETREAT: ControllerMode.OPEN}
#: the placing phases, after the transport (with ``SequenceConfig.place``)
PLACING_PHASES = (_STEADY.value, _LOWER.value, _RELEASE.value, _OPEN.value, _RETREAT.value)
_PLACE_STEP = frozenset((_STEADY, _LOWER, _RELEASE, _OPEN, _RETREAT))
#: the phases in which the grip holds the item, from the squeeze to the touch-down: the pads are
#: watched for a loss, and the grasp is judged (metrics) over these
GRASPED_PHASES = frozenset((_SQUEEZE, _LOAD, _EXCITE, _TRANSPORT, _HOLD, _STEADY, _LOWER))


class Status(Enum):
    """Where the sequence stands after a tick."""

    RUNNING = "running"
    DONE = "done"  # the hold at the place location (or the retreat after placing) is over
    NOT_PLACED = "not_placed"  # the palm reached its lowest safe height without a touch-down
    LOST = "lost"  # a finger felt no pad contact for loss_window_s
    NO_GRASP = "no_grasp"  # the fingers closed for close_timeout_s without both feeling the item


class SequenceTick(NamedTuple):
    """One tick of the sequence (a named tuple: built every tick).

    Attributes
    ----------
    phase: the phase this tick's output belongs to (a phase that starts on this tick, e.g.
        the squeeze once both pads touch, shows from the next tick on).
    mode: the controller mode used.
    setpoint: the palm's :class:`~sdh_control.trajectory.PalmSetpoint` (position [m], velocity [m/s], acceleration [m/s^2]).
    output: the controller's output (its ``tau_nm`` go to the fingers); None with ``Status.DONE`` (not called).
    status: RUNNING, or how the sequence ended on this tick.
    lost_at_s: with LOST or NO_GRASP, when the item was lost [s] (frames: the first missing frame's sampling time).
    reason: with LOST or NO_GRASP, one line saying why.
    """

    phase: Phase
    mode: ControllerMode
    setpoint: PalmSetpoint
    output: ControlOutput | None
    status: Status
    lost_at_s: float | None = None
    reason: str | None = None


class PickSequence:
    """The pick's phases as a pure object: measurement in, mode, torques and palm set-point out.

    Parameters
    ----------
    controller: the grasp controller the sequence drives (it calls it every tick).
    palm_start: the palm position (x, z) [m] where the approach left it (:meth:`GraspPose.palm_xz`).
    config: the phase parameters.
    dt_s: the control period [s] (default the controller's ``1 / rate_hz``).

    Attributes
    ----------
    phase: the current phase; phase_starts: each phase's start time so far, by name [s].
    status: RUNNING until :meth:`step` ends the sequence.
    tugs: how many tugs the load phase made.
    lower_speed_m_s: the lowering's speed (eq. P1) once it began, else None [m/s].
    sway: the steady stage's :class:`~sdh_control.sway.SwayDamper`, once it began.
    """

    def __init__(self, controller: GraspController, palm_start: tuple[float, float],
                 config: SequenceConfig | None = None, dt_s: float | None = None) -> None:
        if not all(callable(getattr(controller, m, None)) for m in ("hold_open", "close", "start_grasp", "grasp")):
            raise ValueError(f"controller must be a GraspController (or offer its methods), got {type(controller).__name__}")
        require_finite_pair(palm_start, "palm_start")
        if config is not None:
            require_type(config, SequenceConfig, "config")
        self.controller, self._reclose = controller, controller.config.squeeze_reclose  # its squeeze closes on
        self.config = SequenceConfig() if config is None else config
        self.dt_s = controller.config.dt_s if dt_s is None else require_positive(dt_s, "dt_s")
        self.palm_start = (float(palm_start[0]), float(palm_start[1]))
        self.phase = _SETTLE
        self.status = Status.RUNNING
        self.tugs = 0
        self._starts: dict[Phase, float] = {_SETTLE: 0.0}
        self._t_phase = 0.0  # start of the close, then of the squeeze [s]
        self._trajectory: PalmTrajectory | None = None
        self._at_rest = PalmSetpoint(self.palm_start, (0.0, 0.0), (0.0, 0.0))
        self._lift_end = -1.0  # the load lift probes until then [s]
        self._t_end = math.inf  # end of the plan: the hold is over [s]
        self._next_start = -math.inf  # earliest start of a phase after the current one [s]
        self._tug_end: float | None = None  # end of the tug in progress [s]
        self._tug_slid = 0.0  # how far the pads slid along the item during it [m]
        self._loss = PadLossWatch(self.config.loss_window_s)
        self.touchdown: TouchdownDetector | None = None  # the lowering's detector, once it began
        self._fn_hold = math.nan  # the reference the transport ended with, held while lowering [N]
        self._lower_end = math.inf  # the lowering reaches the lowest safe palm height [s]
        self.lower_speed_m_s: float | None = None  # the lowering's speed (eq. P1), once it began [m/s]
        self._estimate = None  # the object estimate of the last grasping tick
        self._slow_from = math.inf  # the two-stage lowering's touch-down stage starts then [s] ...
        self._slow_detector: TouchdownDetector | None = None  # ... with this detector (eq. P2's step)
        self.sway: SwayDamper | None = None

    @property
    def phase_starts(self) -> dict[str, float]:
        return {p.value: t for p, t in self._starts.items()}

    @property
    def fn_transport_end_n(self) -> float | None:
        """The reference the transport ended with [N] (held while placing; else the hold's last, once done), or None."""
        fn = self._fn_hold if self.phase in _PLACE_STEP else (self.controller.fn_ref_n if self.status is Status.DONE else math.nan)
        return fn if self.status in (Status.RUNNING, Status.DONE, Status.NOT_PLACED) and math.isfinite(fn) else None

    @property
    def trajectory(self) -> PalmTrajectory | None:
        """The palm's plan in force (a tug, or the lift, path and hold), None before it."""
        return self._trajectory

    def step(self, meas: Measurement, *, external_position: tuple[float, float] | None = None) -> SequenceTick:
        """One control tick at ``meas.time_s``: advance the phases, run the controller in the
        phase's mode, watch the pads. ``external_position`` is passed to
        :meth:`GraspController.grasp` (an object centre from another sensor; default none).
        Raises ``RuntimeError`` once the sequence has ended; the controller's own errors pass
        through."""
        if type(meas) is not Measurement:
            require_type(meas, Measurement, "meas")
        if external_position is not None:
            require_finite_pair(external_position, "external_position")
        if self.status is not Status.RUNNING:
            raise RuntimeError(f"the pick sequence has ended ({self.status.value})")
        t = meas.time_s
        self._advance(t)
        phase = self.phase
        trajectory = self._trajectory
        setpoint = trajectory.sample(t) if trajectory is not None else self._at_rest
        mode = _MODE[phase]
        if t >= self._t_end:
            self.status = Status.DONE
            return SequenceTick(phase, mode, setpoint, None, Status.DONE)
        ctl = self.controller
        if phase is _SETTLE:
            out = ctl.hold_open(meas)
        elif phase in _PLACE_STEP:
            out, ended, setpoint = self._place_step(meas, t, setpoint)
            if ended is not None:
                return ended
        elif phase is _CLOSE:
            out, touching = ctl.close(meas)
            if touching and ctl.start_grasp(meas):
                self.phase, self._t_phase, self._starts[_SQUEEZE] = _SQUEEZE, t, t
            elif t - self._t_phase > self.config.close_timeout_s:
                self.status = Status.NO_GRASP
                return SequenceTick(phase, mode, setpoint, out, Status.NO_GRASP, t,
                                    "fingers closed without feeling the item")
        else:
            out = ctl.grasp(
                meas, setpoint, mode, ramp=(t - self._t_phase) / (0.5 * self.config.squeeze_s),
                probing=t < self._lift_end, external_position=external_position,
            )
            self._estimate = out.estimate
        if self._tug_end is not None:
            f = out.slip_filtered
            self._tug_slid += 0.5 * (abs(f[0]) + abs(f[1])) * self.dt_s
        if phase in GRASPED_PHASES and not (phase is _SQUEEZE and self._reclose):  # (re-closing on the floor)
            lost_at = self._loss.update(meas)
            if lost_at is not None:
                self.status = Status.LOST
                return SequenceTick(phase, mode, setpoint, out, Status.LOST, lost_at, "a finger lost contact with the item")
        elif phase is _CLOSE or phase is _SQUEEZE:
            self._loss.clock(meas)  # the frames' timing (their lag for eq. L1) before the watch begins
        return SequenceTick(phase, mode, setpoint, out, Status.RUNNING)

    def _place_step(self, meas: Measurement, t: float, setpoint: PalmSetpoint
                    ) -> tuple[ControlOutput, SequenceTick | None, PalmSetpoint]:
        """One tick of the placing phases; returns the output, the sequence's last tick when
        it ends on this one without a touch-down (else None), and the set-point (the
        lowering's first one when it begins on this tick)."""
        cfg, ctl, phase = self.config, self.controller, self.phase
        since = t - self._starts[phase]
        if phase is _STEADY:
            if self.sway is None:
                self._fn_hold = ctl.fn_ref_n
                self.sway = SwayDamper(cfg.sway_gain_m_s, cfg.sway_deadband, cfg.sway_settled, cfg.sway_speed_m_s, cfg.sway_accel_m_s2,
                                       cfg.sway_window_s, cfg.sway_max_s, cfg.sway_filter_s, setpoint[0], t)
            setpoint = self.sway.update(t, lateral_load_n(meas), ctl.mass.mass_kg, -float(ctl.model.gravity_world[2]))
            out = ctl.place(meas, setpoint, self._fn_hold)
            if out.estimate is not None and out.estimate.valid:
                self._estimate = out.estimate
            if self.sway.done_s is not None:  # lower from where the palm stands, from the next tick on
                self._trajectory = PalmTrajectory(phases=((t, Hold(setpoint[0], 0.0)),))
                self.phase, self._starts[_LOWER] = _LOWER, t
        elif phase is _LOWER:
            if self.touchdown is None:
                setpoint = self._start_lowering(meas, t, setpoint)
            elif self._slow_detector is not None and t >= self._slow_from:  # the touch-down stage begins
                self.touchdown, self._slow_detector = self._slow_detector, None
            out = ctl.place(meas, setpoint, self._fn_hold)
            est = out.estimate
            rel_z = float(est.pose[1] - meas.q[1]) if est is not None and est.valid else math.nan
            steady = setpoint[2][1] == 0.0 and setpoint[1][1] < 0.0
            if self.touchdown.update(t, out.slip_filtered, rel_z, steady):
                # stop (at the lowering's acceleration, eq. P4) and let the grip go from the next tick on
                self._trajectory = PalmTrajectory(phases=((t, Stop(setpoint[0], setpoint[1], cfg.lower_accel_m_s2)),))
                self.phase, self._starts[_RELEASE] = _RELEASE, t
            elif t >= self._lower_end:
                self.status = Status.NOT_PLACED
                reason = (f"no touch-down felt down to the lowest safe palm height z = {setpoint[0][1]:.4f} m "
                          f"(fingertips {cfg.place_clearance_m * 1000:.0f} mm above the floor)")
                return out, SequenceTick(phase, _MODE[phase], setpoint, out, Status.NOT_PLACED, None, reason), setpoint
        elif phase is _RELEASE:
            out = ctl.place(meas, setpoint, self._fn_hold * max(0.0, 1.0 - since / cfg.release_s))
            if since >= cfg.release_s:
                self.phase, self._starts[_OPEN] = _OPEN, t
        else:
            out = ctl.open(meas, cfg.open_speed_rad_s, cfg.open_rad)
            if phase is _OPEN and since >= cfg.open_rad / cfg.open_speed_rad_s:
                pos = setpoint[0]
                up = synchronised_segment(pos, (pos[0], pos[1] + cfg.retreat_m), a_path=cfg.lower_accel_m_s2,
                                          v_path=cfg.retreat_speed_m_s)
                self._trajectory = PalmTrajectory(phases=((t, up),))
                self.phase, self._starts[_RETREAT], self._t_end = _RETREAT, t, t + up.duration
        return out, None, setpoint

    def _start_lowering(self, meas: Measurement, t: float, setpoint: PalmSetpoint) -> PalmSetpoint:
        """Plan the lowering from the palm's set-point to the lowest safe height for the fingers
        as they are now (:func:`~sdh_control.placing.plan_lowering`, at eq. P1's speed; two stages
        when that is below the fastest, to eq. P3's height first). Returns this tick's set-point."""
        cfg, ctl = self.config, self.controller
        model = ctl.model
        pos = setpoint[0]
        z_low = lowest_palm_z(model.geometry(), meas.q[model.finger_idx], cfg.place_floor_z_m, cfg.place_clearance_m)
        v = touchdown_speed(ctl.mass.mass_kg, -float(model.gravity_world[2]), cfg.lower_impact_weights,
                            cfg.lower_damping_n_s_per_m, cfg.lower_speed_min_m_s, cfg.lower_speed_m_s)
        self.lower_speed_m_s = v
        self._fn_hold = ctl.fn_ref_n
        est = self._estimate
        bottom = (float(est.pose[1]) - float(est.radius_m) if est is not None and est.valid
                  and math.isfinite(est.radius_m) else None)
        plan = plan_lowering(t, pos, z_low, v, cfg.lower_speed_m_s, cfg.lower_accel_m_s2, bottom,
                             cfg.place_floor_z_m, cfg.lower_approach_clearance_m)
        rest = (cfg.touchdown_window_s, cfg.touchdown_hold_s, cfg.touchdown_rise_m, cfg.touchdown_same_sign, cfg.touchdown_rise_window_s)
        self.touchdown = TouchdownDetector(touchdown_slip_threshold(cfg.touchdown_slip_m_s, v, cfg.lower_speed_m_s), *rest)
        self._lower_end, self._slow_from = plan.end_s, plan.slow_from_s
        if plan.trajectory is None:
            return setpoint
        self._trajectory = plan.trajectory
        if math.isfinite(plan.slow_from_s):  # the approach's detector first, eq. P2's in the slow stage
            self._slow_detector, self.touchdown = self.touchdown, TouchdownDetector(cfg.touchdown_slip_m_s, *rest)
        return self._trajectory.sample(t)

    def _pace(self) -> float:
        """Eq. L1: the lift-off's slow-down ``max(1, v D / load_tug_unseen_m)``, ``v = a T / 4`` (SequenceConfig)."""
        cfg, lag = self.config, self._loss.lag_s
        off = cfg.load_tug_unseen_m is None or lag <= 0.0  # 1 with pads read every tick
        return 1.0 if off else max(1.0, 0.25 * cfg.load_tug_accel_m_s2 * cfg.load_tug_period_s * lag / cfg.load_tug_unseen_m)

    def _advance(self, t: float) -> None:
        """The phase transitions that depend on time alone (the close ends in :meth:`step`)."""
        cfg = self.config
        phase = self.phase
        if phase is _SETTLE:
            if t >= cfg.settle_s:
                self.phase, self._t_phase, self._starts[_CLOSE] = _CLOSE, t, t
        elif (phase is _SQUEEZE and t - self._t_phase >= cfg.squeeze_s) or (self._tug_end is not None and t >= self._tug_end):
            if phase is _SQUEEZE and cfg.load_phase and cfg.load_tugs > 0:
                # start tugging: the first tug always runs
                self._tug_end, self.tugs, self._tug_slid = t, 0, math.inf
                self.phase = _LOAD
                self._starts[_LOAD] = t
            if self._tug_end is not None and self._tug_slid > cfg.load_tug_slip_m and self.tugs < cfg.load_tugs:
                # the pads slid along the item during the last tug: it did not follow; tug
                # again (the pads slide back on the way down, so the adaptation stays on them)
                k = self._pace()
                tug = Shake(self.palm_start, (0.0, 1.0), cfg.load_tug_accel_m_s2 / (k * k), cfg.load_tug_period_s * k, 1, t)
                self._trajectory = PalmTrajectory(phases=((t, tug),))
                self._tug_end, self._tug_slid = t + tug.duration, 0.0
                self.tugs += 1
                self._lift_end, self._t_end = math.inf, math.inf
            else:
                self._tug_end = None
                self._trajectory, starts, self._lift_end = _palm_plan(cfg, t, self.palm_start, self._pace())
                self._t_end = math.inf if cfg.place else self._trajectory.t_end
                if phase is _SQUEEZE:
                    self.phase = next(iter(starts))
                else:
                    starts.pop(_LOAD, None)  # the load phase began with the first tug
                self._starts.update(starts)
            self._next_start = -math.inf  # the plan changed: look at the phase starts again
        elif self._trajectory is not None and t >= self._next_start:
            order = _ORDER
            for p, start in self._starts.items():
                if order[p] > order[self.phase] and t >= start:
                    self.phase = p
            now = order[self.phase]
            self._next_start = min((st for p, st in self._starts.items() if order[p] > now), default=math.inf)


def _palm_plan(cfg: SequenceConfig, t0: float, start: tuple[float, float], pace: float) -> tuple[PalmTrajectory, dict, float]:
    """The palm's motion after the squeeze (or the tugs): [load lift at 1 / pace of its speed (eq. L1), pause] [shake]
    path [hold], back to back (placing plans its own); returns it, each phase's start and the lift's end (-1: none) [s]."""
    segments = []
    starts: dict[Phase, float] = {}
    t = t0
    pos = start
    lift_end = -1.0
    if cfg.load_phase:
        starts[_LOAD] = t
        top = (start[0], start[1] + cfg.load_lift_m)
        lift = synchronised_segment(start, top, a_path=0.5, v_path=cfg.load_speed_m_s / pace)
        segments.append((t, lift))
        t += lift.duration
        lift_end = t
        segments.append((t, Hold(top, cfg.load_hold_s)))  # let the grip settle
        t += cfg.load_hold_s
        pos = top
    path = PickAndPlacePath(x0=pos[0], z0=pos[1], t0=t)
    if cfg.excite:  # the shake (along the path's largest acceleration) comes first
        shake = plan_excitation(path, t0=t)
        segments.append((t, shake))
        starts[_EXCITE] = t
        path = PickAndPlacePath(x0=pos[0], z0=pos[1], t0=t + shake.duration)
    segments.append((path.t0, path))
    starts[_TRANSPORT] = path.t0
    if cfg.place:
        starts[_STEADY if cfg.sway_damp else _LOWER] = path.t_end
    else:
        segments.append((path.t_end, Hold(path.end_pos, cfg.hold_s)))
        starts[_HOLD] = path.t_end
    return PalmTrajectory(phases=tuple(segments)), starts, lift_end
