"""The pick's phase sequence, as a real SDH driver runs it (thesis 5-6, 6; SPEC section 7).

:class:`SequenceConfig` holds the parameters of the phases: how long the hand waits, closes and
squeezes, the load phase's tugs and slow lift-off, the optional excitation, the hold at the
place location, and how long a finger may lack pad contact before the item counts as lost.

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
7. ``hold``      at the place location for ``hold_s`` (``MOVE``); then ``Status.DONE``.

From the squeeze on, a finger without pad contact for ``loss_window_s`` ends the pick
(``Status.LOST``, with the time the contact went). :func:`grasp_pose` gives where the approach
should leave the palm and fingers around an item of a given size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

from sdh_control.extremum_seeking import plan_excitation
from sdh_control.grasp_controller import ControlOutput, ControllerMode, GraspController
from sdh_control.measurement import Measurement
from sdh_control.model import FingerGeometry
from sdh_control.tactile import DISTAL_PAD
from sdh_control.pick_path import PickAndPlacePath, Shake
from sdh_control.profiles import synchronised_segment
from sdh_control.trajectory import Hold, PalmTrajectory
from sdh_control.validation import require_positive

__all__ = ["SequenceConfig", "Phase", "PHASES", "Status", "SequenceTick", "PickSequence", "GraspPose", "grasp_pose"]

@dataclass(frozen=True)
class SequenceConfig:
    """Parameters of the pick's phases (units in the names).

    Attributes
    ----------
    settle_s: wait with the hand open before closing [s].
    close_timeout_s: the fingers closing without both pads feeling the item this long ends the
        pick [s].
    squeeze_s: duration of the squeeze; the reference ramps over its first half [s].
    load_phase: lift the item slowly before transport (not in the thesis; the "load" phase of
        Romano et al. 2011).
    load_lift_m, load_speed_m_s: height [m] and speed [m/s] of that lift.
    load_hold_s: pause at the top of the lift [s].
    load_tugs, load_tug_accel_m_s2, load_tug_period_s, load_tug_slip_m: before the lift, tug the
        item straight up and back (one cycle of the excitation pattern: zero net motion; peak
        acceleration [m/s^2], period [s]) while probing, and again as long as the pads slid
        more than ``load_tug_slip_m`` [m] along the item during the last tug (it did not
        follow), at most ``load_tugs`` times. The pads slide back on the way down, so the
        probing adaptation stays on the pads. 0 switches it off. Measured (docs/results.md):
        without tugs the 1 kg ball is lost at lift-off; with them every ball is held.
    excite: shake before transport (thesis 6-4).
    hold_s: hold at the place location [s].
    loss_window_s: a finger without pad contact this long means the item is lost [s].
    """

    settle_s: float = 0.1
    close_timeout_s: float = 1.5
    squeeze_s: float = 0.3
    load_phase: bool = True
    load_lift_m: float = 0.02
    load_speed_m_s: float = 0.05
    load_hold_s: float = 0.1
    load_tugs: int = 6
    load_tug_accel_m_s2: float = 1.5
    load_tug_period_s: float = 0.4
    load_tug_slip_m: float = 0.004
    excite: bool = False
    hold_s: float = 0.5
    loss_window_s: float = 0.02

    def __post_init__(self) -> None:
        for name in ("settle_s", "close_timeout_s", "squeeze_s", "load_lift_m", "load_speed_m_s", "load_hold_s",
                     "load_tug_accel_m_s2", "load_tug_period_s", "load_tug_slip_m", "hold_s", "loss_window_s"):
            require_positive(getattr(self, name), name)
        for name in ("load_phase", "excite"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not (isinstance(self.load_tugs, int) and not isinstance(self.load_tugs, bool) and self.load_tugs >= 0):
            raise ValueError(f"load_tugs must be a non-negative integer, got {self.load_tugs!r}")


class Phase(Enum):
    """The pick's phases, in their order."""

    SETTLE = "settle"
    CLOSE = "close"
    SQUEEZE = "squeeze"
    LOAD = "load"
    EXCITE = "excite"
    TRANSPORT = "transport"
    HOLD = "hold"


#: the phase names in order (``PHASES.index(name)`` is a phase's number in recorded series)
PHASES = tuple(p.value for p in Phase)
_ORDER = {p: i for i, p in enumerate(Phase)}
_SETTLE, _CLOSE, _SQUEEZE, _LOAD, _EXCITE, _TRANSPORT, _HOLD = Phase
_MODE = {_SETTLE: ControllerMode.HOLD_OPEN, _CLOSE: ControllerMode.CLOSE, _SQUEEZE: ControllerMode.SQUEEZE,
         _LOAD: ControllerMode.LOAD, _EXCITE: ControllerMode.MOVE, _TRANSPORT: ControllerMode.MOVE,
         _HOLD: ControllerMode.MOVE}
_EXCITE_S = 0.8  # plan_excitation's shake: 2 cycles of 0.4 s


class Status(Enum):
    """Where the sequence stands after a tick."""

    RUNNING = "running"
    DONE = "done"  # the hold at the place location is over
    LOST = "lost"  # a finger felt no pad contact for loss_window_s
    NO_GRASP = "no_grasp"  # the fingers closed for close_timeout_s without both feeling the item


class SequenceTick(NamedTuple):
    """One tick of the sequence (a named tuple: built every tick).

    Attributes
    ----------
    phase: the phase this tick's output belongs to (a phase that starts on this tick, e.g.
        the squeeze once both pads touch, shows from the next tick on).
    mode: the controller mode used.
    setpoint: the palm's ((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]).
    output: the controller's output (its ``tau_nm`` go to the fingers); None with
        ``Status.DONE``, where the controller is not called.
    status: RUNNING, or how the sequence ended on this tick.
    lost_at_s: with LOST or NO_GRASP, when the item was lost [s].
    reason: with LOST or NO_GRASP, one line saying why.
    """

    phase: Phase
    mode: ControllerMode
    setpoint: tuple
    output: ControlOutput | None
    status: Status
    lost_at_s: float | None = None
    reason: str | None = None


@dataclass(frozen=True)
class GraspPose:
    """Where the approach leaves the hand around a ball-like item (see :func:`grasp_pose`).

    Attributes
    ----------
    proximal_rad: the proximal angle at which the distal phalanx hangs vertical and touches the
        item at its equator (the distal joint at minus that angle).
    contact_m: distance along the distal phalanx from the distal joint to that contact [m].
    geometry: the hand's dimensions it was computed from.
    """

    proximal_rad: float
    contact_m: float
    geometry: FingerGeometry

    def palm_xz(self, centre_xz: tuple[float, float]) -> tuple[float, float]:
        """The palm position [m] that puts the contacts level with the item's centre (x, z)."""
        g = self.geometry
        return (float(centre_xz[0]), float(centre_xz[1] + self.contact_m + g.b + g.c * math.cos(self.proximal_rad)))

    def finger_angles(self, opening_rad: float = 0.0) -> tuple[float, float, float, float]:
        """Finger joint angles (``FINGER_JOINTS`` order) opened by ``opening_rad`` from the
        touching pose, the distal phalanges kept vertical [rad]."""
        th = self.proximal_rad - opening_rad
        return (th, -th, th, -th)


def grasp_pose(geometry: FingerGeometry, radius_m: float) -> GraspPose:
    """The grasp pose for an item of ``radius_m`` (a vision system's size estimate) [m]: the
    distal phalanges vertical, touching the sphere at its equator at the thesis' ``d`` along
    the phalanx, or lower so that the fingertips stay off the floor, within the pad."""
    g = geometry
    s = (g.a - g.e - radius_m) / g.c
    theta = math.asin(max(-0.99, min(0.99, s)))
    d_contact = max(0.02628, g.l2 - radius_m + 0.006)
    pad_end = g.distal_pad_start + DISTAL_PAD.length_m
    return GraspPose(theta, min(d_contact, pad_end - 0.004), g)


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
    """

    def __init__(self, controller: GraspController, palm_start: tuple[float, float],
                 config: SequenceConfig | None = None, dt_s: float | None = None) -> None:
        self.controller = controller
        self.config = SequenceConfig() if config is None else config
        self.dt_s = controller.config.dt_s if dt_s is None else float(dt_s)
        require_positive(self.dt_s, "dt_s")
        self.palm_start = (float(palm_start[0]), float(palm_start[1]))
        self.phase = _SETTLE
        self.status = Status.RUNNING
        self.tugs = 0
        self._starts: dict[Phase, float] = {_SETTLE: 0.0}
        self._t_phase = 0.0  # start of the close, then of the squeeze [s]
        self._trajectory: PalmTrajectory | None = None
        self._at_rest = (self.palm_start, (0.0, 0.0), (0.0, 0.0))
        self._lift_end = -1.0  # the load lift probes until then [s]
        self._t_end = math.inf  # end of the plan: the hold is over [s]
        self._next_start = -math.inf  # earliest start of a phase after the current one [s]
        self._tug_end: float | None = None  # end of the tug in progress [s]
        self._tug_slid = 0.0  # how far the pads slid along the item during it [m]
        self._no_contact_since: list[float | None] = [None, None]

    @property
    def phase_starts(self) -> dict[str, float]:
        return {p.value: t for p, t in self._starts.items()}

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
        if self._tug_end is not None:
            f = out.slip_filtered
            self._tug_slid += 0.5 * (abs(f[0]) + abs(f[1])) * self.dt_s
        if self.phase is not _SETTLE and self.phase is not _CLOSE:
            lost_at = self._pad_loss(meas, t)
            if lost_at is not None:
                self.status = Status.LOST
                return SequenceTick(phase, mode, setpoint, out, Status.LOST, lost_at,
                                    "a finger lost contact with the item")
        return SequenceTick(phase, mode, setpoint, out, Status.RUNNING)

    def _pad_loss(self, meas: Measurement, t: float) -> float | None:
        """When a finger's pads stopped feeling the item, if that is ``loss_window_s`` ago."""
        since = self._no_contact_since
        for f in (1, 2):
            if meas.finger_in_contact(f):
                since[f - 1] = None
            elif since[f - 1] is None:
                since[f - 1] = t
        gone = [s for s in since if s is not None and t - s >= self.config.loss_window_s]
        return min(gone) if gone else None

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
                tug = Shake(self.palm_start, (0.0, 1.0), cfg.load_tug_accel_m_s2, cfg.load_tug_period_s, 1, t)
                self._trajectory = PalmTrajectory(phases=((t, tug),))
                self._tug_end, self._tug_slid = t + tug.duration, 0.0
                self.tugs += 1
                self._lift_end, self._t_end = math.inf, math.inf
            else:
                self._tug_end = None
                self._trajectory, starts, self._lift_end = _palm_plan(cfg, t, self.palm_start)
                self._t_end = self._trajectory.t_end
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


def _palm_plan(cfg: SequenceConfig, t0: float, start: tuple[float, float]) -> tuple[PalmTrajectory, dict[Phase, float], float]:
    """The palm's motion after the squeeze (or the tugs): [load lift, pause] [shake] path
    hold, back to back; returns it, the start time of each phase and the end of the lift
    (-1 without one) [s]."""
    segments = []
    starts: dict[Phase, float] = {}
    t = t0
    pos = start
    lift_end = -1.0
    if cfg.load_phase:
        starts[_LOAD] = t
        top = (start[0], start[1] + cfg.load_lift_m)
        lift = synchronised_segment(start, top, a_path=0.5, v_path=cfg.load_speed_m_s)
        segments.append((t, lift))
        t += lift.duration
        lift_end = t
        segments.append((t, Hold(top, cfg.load_hold_s)))  # let the grip settle
        t += cfg.load_hold_s
        pos = top
    path_t0 = t + (_EXCITE_S if cfg.excite else 0.0)
    path = PickAndPlacePath(x0=pos[0], z0=pos[1], t0=path_t0)
    if cfg.excite:
        segments.append((t, plan_excitation(path, t0=t)))
        starts[_EXCITE] = t
    segments.append((path.t0, path))
    starts[_TRANSPORT] = path.t0
    segments.append((path.t_end, Hold(path.end_pos, cfg.hold_s)))
    starts[_HOLD] = path.t_end
    return PalmTrajectory(phases=tuple(segments)), starts, lift_end
