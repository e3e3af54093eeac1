"""Placing the item (thesis 7-2, "Placement"): the touch-down detector and the lowest safe palm
height.

The item's height below the palm is not known in advance, so after the transport the arm
lowers the palm until the hand feels the item touch the floor of the place box, stops, lowers
the grip force and opens (:mod:`sdh_control.sequencer` runs those phases). The touch-down is
detected from what the hand measures only (joints and pads), never from the item's size or
mass:

- the object estimate (:class:`~sdh_control.estimation.ObjectEstimator`: joints and the pads'
  COPs) moves with the palm while the item hangs in the fingers; once the floor holds the
  item up, the palm goes on down and the estimate rises *relative to the palm* (slowly for a
  soft item, which first sinks into the floor);
- the pads' COPs on both fingers start moving the same way at once within a few milliseconds
  of the touch-down (measured: docs/results.md, "Placing"), while during the steady lowering
  the item sits still on them (or, swinging, makes them move slowly);
- :class:`TouchdownDetector` watches for a step in both fingers' filtered slip at once, the
  same way (the fast signal) and, as a fallback, the relative height rising by a fixed amount
  since the steady lowering began.

:func:`lowest_palm_z` is the lowest palm height at which no fingertip comes closer than a
clearance to the box floor: the lowering ends there, without a touch-down, when the item
hangs lower than it is allowed to go (or is too small to touch the floor before the fingers).

:func:`touchdown_speed` (eq. P1) chooses the lowering speed from the online mass estimate: at
the first contact the floor's Kelvin-Voigt force is ``d v`` (zero penetration), so a light item
must arrive slowly; :func:`touchdown_slip_threshold` (eq. P2) scales the detector's slip step
with that speed (the pads slide along the stopped item at a rate proportional to it);
:func:`approach_palm_z` (eq. P3) is where a slow touch-down stage begins, after an approach at
the fastest speed.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sdh_control.model import FingerGeometry
from sdh_control.profiles import synchronised_segment
from sdh_control.trajectory import Sample, PalmTrajectory, Vec2
from sdh_control.validation import (
    require_bool,
    require_finite,
    require_finite_pair,
    require_finite_vector,
    require_nonnegative,
    require_positive,
    require_type,
)

__all__ = ["fingertip_drop", "lowest_palm_z", "touchdown_speed", "touchdown_slip_threshold", "approach_palm_z",
           "TouchdownDetector", "LoweringPlan", "plan_lowering", "Stop"]


def fingertip_drop(geometry: FingerGeometry, q_fingers: np.ndarray) -> float:
    """How far the lowest fingertip corner hangs below the palm frame [m], for the finger
    angles ``q_fingers`` (``FINGER_JOINTS`` order, [rad]; positive closes): the proximal joint
    ``b`` below the palm, the proximal phalanx ``c`` at the proximal angle from the vertical,
    the distal ``l2`` at the sum of both angles, the phalanx's half thickness ``e`` at its
    tip corners."""
    require_type(geometry, FingerGeometry, "geometry")
    q_fingers = require_finite_vector(q_fingers, "q_fingers", 4)
    g = geometry
    drop = -math.inf
    for j in (0, 2):
        th_p, th_d = float(q_fingers[j]), float(q_fingers[j + 1])
        tip = g.b + g.c * math.cos(th_p) + g.l2 * math.cos(th_p + th_d) + g.e * abs(math.sin(th_p + th_d))
        drop = max(drop, tip)
    return drop


def lowest_palm_z(geometry: FingerGeometry, q_fingers: np.ndarray, floor_z_m: float, clearance_m: float) -> float:
    """The lowest palm height [m] at which every fingertip stays ``clearance_m`` above a floor
    at ``floor_z_m`` (world z) with the fingers at ``q_fingers`` [rad]."""
    return require_finite(floor_z_m, "floor_z_m") + require_nonnegative(clearance_m, "clearance_m") + fingertip_drop(
        geometry, q_fingers)


def touchdown_speed(mass_kg: float, gravity_m_s2: float, impact_weights: float, damping_n_s_per_m: float,
                    speed_min_m_s: float, speed_max_m_s: float) -> float:
    """Eq. P1 (ours; the placing of thesis 7-2), the lowering speed [m/s] from the mass estimate:
    ``v = clip(n m^ g / d, v_min, v_max)``. At the first floor contact the Kelvin-Voigt force
    is ``d v`` (no penetration yet), so ``n m^ g / d`` keeps it at ``impact_weights`` = n
    weights of an item of the estimated mass ``mass_kg`` = m^ [kg] on a contact of damping
    ``damping_n_s_per_m`` = d [N s/m] (an assumption: a stiffer-damped floor or item than
    assumed hits harder); ``gravity_m_s2`` = g. ``speed_min_m_s`` bounds the lowering's time
    for a tiny estimate, ``speed_max_m_s`` is the fastest lowering."""
    m = require_positive(mass_kg, "mass_kg")
    g = require_positive(gravity_m_s2, "gravity_m_s2")
    n = require_positive(impact_weights, "impact_weights")
    d = require_positive(damping_n_s_per_m, "damping_n_s_per_m")
    lo, hi = require_positive(speed_min_m_s, "speed_min_m_s"), require_positive(speed_max_m_s, "speed_max_m_s")
    if lo > hi:
        raise ValueError(f"speed_min_m_s ({lo:g}) must not exceed speed_max_m_s ({hi:g})")
    return min(max(n * m * g / d, lo), hi)


def touchdown_slip_threshold(slip_m_s: float, speed_m_s: float, speed_max_m_s: float) -> float:
    """Eq. P2 (ours), the detector's slip step [m/s] at the lowering speed ``speed_m_s``:
    ``s = s_max v / v_max``. Once the floor holds the item the pads slide along it with the
    palm, so the step in their slip scales with the lowering speed; ``slip_m_s`` = s_max is
    the step at the fastest lowering ``speed_max_m_s`` = v_max [m/s]."""
    s = require_positive(slip_m_s, "slip_m_s")
    v, v_max = require_positive(speed_m_s, "speed_m_s"), require_positive(speed_max_m_s, "speed_max_m_s")
    return s * (v / v_max)  # exactly s_max at v_max


def approach_palm_z(palm_z_m: float, bottom_z_m: float, floor_z_m: float, clearance_m: float) -> float:
    """Eq. P3 (ours), the palm height [m] at which the estimated bottom of the gripped part
    stands ``clearance_m`` above the floor: ``z_palm - (z_bottom - z_floor - c)``, with the
    palm at ``palm_z_m`` and that bottom at ``bottom_z_m`` now (world z [m], the estimate's
    centre less its radius; it moves with the palm while the item hangs in the fingers). A part
    hanging below the gripped one is not in it."""
    return require_finite(palm_z_m, "palm_z_m") - (require_finite(bottom_z_m, "bottom_z_m") - require_finite(
        floor_z_m, "floor_z_m") - require_nonnegative(clearance_m, "clearance_m"))


@dataclass
class TouchdownDetector:
    """Touch-down of the held item on a floor, from the pads' slip and the object estimate.

    Parameters
    ----------
    slip_m_s: each finger's filtered COP rate (the slip signal,
        :class:`~sdh_control.tactile.SlipFilter`, ``eta_i,f``) changed by more than this [m/s]
        over the last ``window_s`` [s], both in the same direction ...
    hold_s: ... on consecutive samples for this long [s]. While the palm lowers at a constant
        speed the item sits still on the pads; when the floor stops it, both pads start to
        slide along it the same way within a few milliseconds (a step in both rates). An item
        turning in the grip moves the two COPs in opposite directions, a swinging item (the
        pendulum) makes the rates oscillate slowly (its period is hundreds of ms, so the
        change over ``window_s`` stays small), and a hanging part tugging on one side makes
        one pad slide alone;
    rise_m: or the estimated item has risen this much relative to the palm since the steady
        lowering began [m] (the fallback for an item that the fingers hold without the pads
        sliding); with ``rise_window_s``, this much within the last ``rise_window_s`` [s]
        (above the window's lowest height): the floor stops the item while the palm goes on at
        the lowering's speed (1 mm in 0.2 s at the slowest, 5 mm/s), while the grasp's own
        creep on the palm is slower (measured on the 0.5 kg ball: 1.6 mm/s, 1.05 mm over a
        0.65 s lowering, detected 170 ms before the floor with the rise since the start).
    same_sign: the slip step counts only while the two filtered rates themselves have the same
        sign (both pads sliding the same way), not only their changes: an item turning in the
        grip moves the COPs in opposite directions (measured on the simplified net: -16.2 and
        +1.2 mm/s, both falling by more than 3 mm/s in 10 ms, 318 ms before its oranges
        touched the floor).

    The defaults are :class:`~sdh_control.sequence_config.SequenceConfig`'s ``touchdown_*``
    fields. Call :meth:`update` once per control tick while the palm lowers; ``steady`` says whether
    the lowering has reached its constant speed (before, during the acceleration's
    transient, nothing is detected and the references follow the signals).
    """

    slip_m_s: float
    window_s: float
    hold_s: float
    rise_m: float
    same_sign: bool
    rise_window_s: float | None = None
    detected_s: float | None = field(default=None, init=False)
    reason: str | None = field(default=None, init=False)
    _ref_z: float | None = field(default=None, init=False, repr=False)
    _since: float | None = field(default=None, init=False, repr=False)
    _history: deque = field(default_factory=deque, init=False, repr=False)  # (t, eta_1,f, eta_2,f) of the last window_s
    _lows: deque = field(default_factory=deque, init=False, repr=False)  # (t, z) rising in z: the window's minimum first

    def __post_init__(self) -> None:
        for name in ("slip_m_s", "window_s", "hold_s", "rise_m"):
            require_positive(getattr(self, name), name)
        if self.rise_window_s is not None:
            require_positive(self.rise_window_s, "rise_window_s")
        require_bool(self.same_sign, "same_sign")

    def update(self, t: float, slip_m_s: tuple[float, float], rel_z_m: float, steady: bool) -> bool:
        """Feed one sample at ``t`` [s]: each finger's filtered slip [m/s] and the estimated
        object height above the palm ``rel_z_m`` [m] (NaN without an estimate). Returns True
        from the tick the touch-down is detected on (``detected_s``, ``reason``)."""
        require_finite(t, "t")
        require_finite_pair(slip_m_s, "slip_m_s")
        if rel_z_m == rel_z_m:  # NaN is "no estimate"; inf and strings are refused
            require_finite(rel_z_m, "rel_z_m")
        if steady is not True and steady is not False:
            require_bool(steady, "steady")
        if self.detected_s is not None:
            return True
        hist = self._history
        if not steady:
            self._ref_z = rel_z_m if math.isfinite(rel_z_m) else None
            self._since = None
            hist.clear()
            self._lows.clear()
            return False
        s1, s2 = float(slip_m_s[0]), float(slip_m_s[1])
        hist.append((t, s1, s2))
        while len(hist) > 1 and t - hist[1][0] >= self.window_s - 1e-12:
            hist.popleft()
        t0, s1_0, s2_0 = hist[0]
        d1, d2 = s1 - s1_0, s2 - s2_0
        if (t - t0 >= self.window_s - 1e-12 and d1 * d2 > 0.0 and min(abs(d1), abs(d2)) > self.slip_m_s
                and (s1 * s2 > 0.0 or not self.same_sign)):
            if self._since is None:
                self._since = t
            if t - self._since >= self.hold_s - 1e-12:
                self.detected_s, self.reason = t, "both pads slid along the item together"
                return True
        else:
            self._since = None
        if math.isfinite(rel_z_m):
            if self.rise_window_s is not None:  # the window's lowest height (a monotone queue)
                lows = self._lows
                while lows and lows[-1][1] >= rel_z_m:
                    lows.pop()
                lows.append((t, rel_z_m))
                while t - lows[0][0] > self.rise_window_s + 1e-12:
                    lows.popleft()
                ref = lows[0][1]
            else:  # the height when the steady lowering began
                if self._ref_z is None:
                    self._ref_z = rel_z_m
                ref = self._ref_z
            if rel_z_m - ref > self.rise_m:
                self.detected_s, self.reason = t, "the item rose relative to the palm"
                return True
        return False


@dataclass(frozen=True)
class LoweringPlan:
    """The lowering's palm motion (:func:`plan_lowering`): ``trajectory`` (None when the palm
    is already as low as it may go), ``speed_m_s`` the touch-down speed (eq. P1), ``end_s``
    when the palm reaches the lowest safe height [s], ``slow_from_s`` when the slow touch-down
    stage begins (inf for one stage) [s]."""

    trajectory: PalmTrajectory | None
    speed_m_s: float
    end_s: float
    slow_from_s: float = math.inf


def plan_lowering(t: float, pos: tuple[float, float], z_low: float, speed_m_s: float, speed_max_m_s: float,
                  accel_m_s2: float, bottom_z_m: float | None, floor_z_m: float, clearance_m: float) -> LoweringPlan:
    """The palm straight down from ``pos`` at ``t`` [s] to the lowest safe height ``z_low``
    [m] at eq. P1's ``speed_m_s``; when that is below ``speed_max_m_s`` and the gripped part's
    estimated bottom ``bottom_z_m`` (world z [m], None without an estimate) is known, in two
    stages: the fastest speed down to eq. P3's height (the bottom ``clearance_m`` above the
    floor at ``floor_z_m``), then ``speed_m_s``. ``accel_m_s2`` is the lowering's acceleration."""
    if z_low >= pos[1]:  # already as low as the fingers may go
        return LoweringPlan(None, speed_m_s, t)
    z_slow = z_low
    if speed_m_s < speed_max_m_s and bottom_z_m is not None:
        z_slow = approach_palm_z(pos[1], bottom_z_m, floor_z_m, clearance_m)
    if z_low < z_slow < pos[1]:
        fast = synchronised_segment(pos, (pos[0], z_slow), a_path=accel_m_s2, v_path=speed_max_m_s)
        slow = synchronised_segment((pos[0], z_slow), (pos[0], z_low), a_path=accel_m_s2, v_path=speed_m_s)
        slow_from = t + fast.duration
        return LoweringPlan(PalmTrajectory(phases=((t, fast), (slow_from, slow))), speed_m_s,
                            slow_from + slow.duration, slow_from)
    down = synchronised_segment(pos, (pos[0], z_low), a_path=accel_m_s2, v_path=speed_m_s)
    return LoweringPlan(PalmTrajectory(phases=((t, down),)), speed_m_s, t + down.duration)


@dataclass(frozen=True)
class Stop:
    """The palm's stop at the touch-down (a :class:`~sdh_control.trajectory.Segment`): from
    ``start`` [m] moving at ``velocity`` [m/s], a constant deceleration ``decel_m_s2``
    [m/s^2] along the motion to rest after ``|v| / a`` [s] and ``|v|^2 / (2 a)`` [m] (eq. P4,
    ours: the stop's set-point ``p(tau) = p0 + v tau - a u tau^2 / 2``, ``u = v / |v|``).
    Measured (docs/results.md, "Placing"): stopping at once instead (an infinite deceleration)
    adds a brief peak to the grip force."""

    start: Vec2
    velocity: Vec2
    decel_m_s2: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", require_finite_pair(self.start, "start"))
        object.__setattr__(self, "velocity", require_finite_pair(self.velocity, "velocity"))
        require_positive(self.decel_m_s2, "decel_m_s2")

    @property
    def duration(self) -> float:
        return math.hypot(*self.velocity) / self.decel_m_s2

    @property
    def start_pos(self) -> Vec2:
        return self.start

    @property
    def end_pos(self) -> Vec2:
        return self.sample_local(self.duration)[0]

    def sample_local(self, tau: float) -> Sample:
        """((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]) ``tau`` [s] after the stop began."""
        (x0, z0), (vx, vz) = self.start, self.velocity
        speed = math.hypot(vx, vz)
        if speed == 0.0:
            return ((x0, z0), (0.0, 0.0), (0.0, 0.0))
        ux, uz, a = vx / speed, vz / speed, self.decel_m_s2
        tau = min(max(require_finite(tau, "tau"), 0.0), speed / a)
        s, v = speed * tau - 0.5 * a * tau * tau, speed - a * tau
        moving = tau < speed / a
        return ((x0 + ux * s, z0 + uz * s), (ux * v, uz * v), (-ux * a, -uz * a) if moving else (0.0, 0.0))

    def sample_many_local(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = [self.sample_local(float(t)) for t in np.asarray(taus, dtype=float).ravel()]
        return tuple(np.array([r[i] for r in rows], dtype=float).reshape(-1, 2) for i in range(3))
