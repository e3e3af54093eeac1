"""Palm (carriage) trajectories: trapezoids, the pick-and-place triangle, the shake.

Thesis section 5-6 (SPEC section 7) and 6-4 (SPEC section 6). All positions are world
``(x, z)`` [m] (docs/conventions.md: x from the pick box to the place box, z up).

Evaluation cost
---------------
``sample(t)`` is called every control step (1-2 kHz), so it is plain float arithmetic with
no numpy: it returns a tuple ``(pos, vel, acc)`` of three ``(x, z)`` float tuples
([m], [m/s], [m/s^2]); wrap with ``np.asarray`` where an array is needed. It costs
0.2-1 us a call in CPython. ``sample_many(ts)`` is the vectorised form for plots: it
returns three ``(n, 2)`` arrays. All profiles are right-continuous: at a switch time
the new phase's acceleration is returned; before a segment it holds its start, after it
its end, with zero velocity and acceleration.

How the thesis' numbers arise (section 5-6)
-------------------------------------------
The path is a triangle: pick (0, 0) -> apex (0.48, 0.66) -> place (0.96, 0), relative to
the grasp position, two straight legs, each at rest at its ends, each with a trapezoidal
speed profile along the leg and the path limits a = 3 m/s^2, v = 1.5 m/s. Each axis is
the path profile times the direction cosine (eq. 5-4..5-8), so all axes switch together.

* Leg length: the true one is sqrt(0.48^2 + 0.66^2) = 0.8161 m. Eq. 5-3 prints
  sqrt(0.96^2 + 0.66^2) = 0.82 (that square root is 1.165; 0.82 is the rounded true leg).
* Eq. 5-4..5-7 print 0.96/0.82 * 3 = 1.76 (that is 3.51); the values use the leg's
  0.48/L and 0.66/L. With L = 0.8161 (this module): a_x 1.7645, v_x 0.8823, a_z 2.4262,
  v_z 1.2131. The thesis' x values round from L = 0.82 (1.756, 0.878) but its a_z = 2.43
  rounds from L = 0.8161 (0.82 would give 2.41). Eq. 5-7 has the unit m/s^2 for a speed.
  Every printed peak is within 0.4 % of the exact ones.
* t_acc = v/a = 0.5 s (eq. 5-8) for the path and for each axis.
* Eq. 5-9, ``0.96/2 = 1/2 a_x t_acc + v_x t_cruise``, lacks a t_acc: a trapezoid covers
  d = a t_acc^2 + v t_cruise (two ramps of a t_acc^2 / 2). Solved with the rounded
  1.76 / 0.88 it gives 0.0455 s; the exact geometry gives L/v - t_acc = 0.0441 s; with
  L = 0.82, 0.0467 s. No consistent reading gives the printed 0.0451 s (off by 2.3 % from
  the exact value).

Construction used: :class:`PickAndPlacePath` by default fixes the *timing* of each leg to
the thesis' t_acc = v/a = 0.5 s and t_cruise = 0.0451 s (``THESIS_T_CRUISE_S``) and
scales the profile to the true leg length, so the legs stay straight and the end points
exact. Then the path peaks are L/(t_acc (t_acc + t_cruise)) = 2.994 m/s^2 and 1.497 m/s,
just inside the limits, and the per-axis peaks are a_x 1.761, v_x 0.881, a_z 2.422,
v_z 1.211 (all within 0.4 % of the thesis); duration 2 x 1.0451 = 2.090 s < 3 s (G5).
``t_cruise_s=None`` gives the time-optimal profile from the limits instead
(t_cruise 0.0441 s, peaks exactly 3 m/s^2 and 1.5 m/s, duration 2.088 s).

Shake (thesis 6-4)
------------------
Acceleration blocks +a, -a, -a, +a of equal length T/4 per cycle along a unit direction:
the velocity returns to zero after every cycle (a T/4 - a T/4 - a T/4 + a T/4 = 0) and so
does the displacement (block displacements a b^2/2, a b^2/2, -a b^2/2, -a b^2/2 with
b = T/4), so the palm ends where it started, at rest. The displacement stays in
[0, a b^2] along the direction, the speed in [-a b, a b]. :meth:`Shake.for_path` shakes
along the path's largest acceleration *vector* (thesis: "the direction of the maximum
acceleration on the trajectory ... equal to the maximum acceleration"), i.e. along the
first leg with the path's peak acceleration magnitude (3 m/s^2 from the limits, 2.994 m/s^2
with the thesis timing), not the per-axis maximum (2.43 m/s^2 along z).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np
from sdh_control.validation import require_finite, require_positive

__all__ = [
    "THESIS_A_PATH_MAX",
    "THESIS_V_PATH_MAX",
    "THESIS_T_CRUISE_S",
    "THESIS_APEX",
    "THESIS_PLACE",
    "Segment",
    "TrapezoidProfile",
    "LinearSegment",
    "synchronised_segment",
    "synchronised_segment_timed",
    "PickAndPlacePath",
    "largest_acceleration_direction",
    "Shake",
    "Hold",
    "PalmTrajectory",
]

THESIS_A_PATH_MAX = 3.0  # [m/s^2] path acceleration limit (thesis 5-6)
THESIS_V_PATH_MAX = 1.5  # [m/s] path speed limit (thesis 5-6)
THESIS_T_CRUISE_S = 0.0451  # [s] cruise time per leg printed in thesis 5-6
THESIS_APEX = (0.48, 0.66)  # [m] apex relative to the pick point
THESIS_PLACE = (0.96, 0.0)  # [m] place point relative to the pick point

Vec2 = tuple[float, float]
Sample = tuple[Vec2, Vec2, Vec2]
_ZERO2: Vec2 = (0.0, 0.0)




def _vec2(name: str, value: Sequence[float]) -> Vec2:
    try:
        x, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of floats (x, z), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(z)):
        raise ValueError(f"{name} must be finite, got {(x, z)}")
    return (x, z)


def _hold_many(pos: Vec2, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.tile(np.asarray(pos, float), (n, 1)), np.zeros((n, 2)), np.zeros((n, 2))


class Segment(Protocol):
    """What :class:`PalmTrajectory` needs from a phase (times local, from 0)."""

    @property
    def duration(self) -> float: ...  # [s]

    @property
    def start_pos(self) -> Vec2: ...  # [m]

    @property
    def end_pos(self) -> Vec2: ...  # [m]

    def sample_local(self, tau: float) -> Sample: ...

    def sample_many_local(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


# --------------------------------------------------------------------------- one axis
@dataclass(frozen=True, slots=True)
class TrapezoidProfile:
    """Rest-to-rest trapezoidal velocity profile of one coordinate, starting at t = 0.

    Parameters
    ----------
    start : position at t = 0 [m]
    distance : signed displacement [m]
    v_max : speed limit [m/s], positive
    a_max : acceleration limit [m/s^2], positive

    The profile is time-optimal under the limits: accelerate with ``a_max`` for ``t_acc``,
    cruise at ``v_max`` for ``t_cruise``, decelerate for ``t_acc``. When
    ``|distance| < v_max^2 / a_max`` it is triangular: ``t_cruise = 0``,
    ``t_acc = sqrt(|distance| / a_max)`` and the peak speed ``v_peak < v_max``.
    """

    start: float
    distance: float
    v_max: float
    a_max: float
    t_acc: float = field(init=False)  # [s]
    t_cruise: float = field(init=False)  # [s]
    duration: float = field(init=False)  # [s]
    v_peak: float = field(init=False)  # [m/s] speed reached (<= v_max)
    a_peak: float = field(init=False)  # [m/s^2] a_max, or 0 for a zero distance
    end: float = field(init=False)  # [m]
    _a: float = field(init=False, repr=False)  # signed acceleration
    _v: float = field(init=False, repr=False)  # signed cruise velocity
    _s_acc: float = field(init=False, repr=False)  # signed distance after the ramp
    _t_dec: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = require_finite(self.start, "start")
        distance = require_finite(self.distance, "distance")
        v_max = require_positive(self.v_max, "v_max")
        a_max = require_positive(self.a_max, "a_max")
        d = abs(distance)
        if d >= v_max * v_max / a_max:
            t_acc = v_max / a_max
            t_cruise = max(0.0, d / v_max - t_acc)
            v_peak = v_max
        else:
            t_acc = math.sqrt(d / a_max)
            t_cruise = 0.0
            v_peak = a_max * t_acc
        sign = 1.0 if distance >= 0.0 else -1.0
        a_peak = a_max if d > 0.0 else 0.0
        s = object.__setattr__
        s(self, "start", start)
        s(self, "distance", distance)
        s(self, "v_max", v_max)
        s(self, "a_max", a_max)
        s(self, "t_acc", t_acc)
        s(self, "t_cruise", t_cruise)
        s(self, "duration", 2.0 * t_acc + t_cruise)
        s(self, "v_peak", v_peak)
        s(self, "a_peak", a_peak)
        s(self, "end", start + distance)
        s(self, "_a", sign * a_peak)
        s(self, "_v", sign * v_peak)
        s(self, "_s_acc", 0.5 * sign * a_peak * t_acc * t_acc)
        s(self, "_t_dec", t_acc + t_cruise)

    @classmethod
    def from_timing(cls, start: float, distance: float, t_acc: float,
                    t_cruise: float) -> "TrapezoidProfile":
        """Profile with the given ramp and cruise times [s] covering ``distance`` [m].

        Limits follow: ``v_max = |distance| / (t_acc + t_cruise)``, ``a_max = v_max / t_acc``.
        """
        t_acc = require_positive(t_acc, "t_acc")
        t_cruise = require_finite(t_cruise, "t_cruise")
        if t_cruise < 0.0:
            raise ValueError(f"t_cruise must be non-negative, got {t_cruise}")
        d = abs(require_finite(distance, "distance"))
        if d == 0.0:
            raise ValueError("distance must be nonzero for a timed profile, got 0.0")
        v = d / (t_acc + t_cruise)
        return cls(start, distance, v, v / t_acc)

    def sample(self, t: float) -> tuple[float, float, float]:
        """(position [m], velocity [m/s], acceleration [m/s^2]) at time ``t`` [s]."""
        if t < 0.0:
            return (self.start, 0.0, 0.0)
        if t >= self.duration:
            return (self.end, 0.0, 0.0)
        a = self._a
        if t < self.t_acc:
            return (self.start + 0.5 * a * t * t, a * t, a)
        if t < self._t_dec:
            return (self.start + self._s_acc + self._v * (t - self.t_acc), self._v, 0.0)
        r = self.duration - t
        return (self.end - 0.5 * a * r * r, a * r, -a)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: three arrays shaped like ``ts``."""
        t = np.asarray(ts, dtype=float)
        a, v = self._a, self._v
        r = self.duration - t
        before = t < 0.0
        ramp = (~before) & (t < self.t_acc)
        cruise = (t >= self.t_acc) & (t < self._t_dec)
        dec = (t >= self._t_dec) & (t < self.duration)
        after = t >= self.duration
        pos = np.select(
            [before, ramp, cruise, dec, after],
            [self.start, self.start + 0.5 * a * t * t,
             self.start + self._s_acc + v * (t - self.t_acc), self.end - 0.5 * a * r * r,
             self.end])
        vel = np.select([ramp, cruise, dec], [a * t, v, a * r], 0.0)
        acc = np.select([ramp, cruise, dec], [a, 0.0, -a], 0.0)
        return pos, vel, acc


# ------------------------------------------------------------------- straight segment
@dataclass(frozen=True, slots=True)
class LinearSegment:
    """Straight rest-to-rest move in the x-z plane along a path-length profile.

    ``path`` is the trapezoid of the arc length s(t) (start 0, distance = segment length);
    each axis is ``start + u s(t)`` with the unit direction u, so the axis peaks are the
    path peaks times the direction cosines (thesis eq. 5-4..5-8). Times are local (from 0).
    Build it with :func:`synchronised_segment` or :func:`synchronised_segment_timed`.
    """

    start: Vec2  # [m]
    end: Vec2  # [m]
    path: TrapezoidProfile
    length: float = field(init=False)  # [m]
    direction: Vec2 = field(init=False)  # unit vector, (0, 0) for a zero length

    def __post_init__(self) -> None:
        start = _vec2("start", self.start)
        end = _vec2("end", self.end)
        dx, dz = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dz)
        if self.path.start != 0.0 or abs(self.path.distance - length) > 1e-9 * max(1.0, length):
            raise ValueError(
                f"path must run from 0 to the segment length {length}, got "
                f"{self.path.start} + {self.path.distance}")
        s = object.__setattr__
        s(self, "start", start)
        s(self, "end", end)
        s(self, "length", length)
        s(self, "direction", (dx / length, dz / length) if length > 0.0 else _ZERO2)

    @property
    def duration(self) -> float:
        """[s]"""
        return self.path.duration

    @property
    def start_pos(self) -> Vec2:
        return self.start

    @property
    def end_pos(self) -> Vec2:
        return self.end

    @property
    def t_acc(self) -> float:
        """Ramp time [s] (all axes switch together)."""
        return self.path.t_acc

    @property
    def t_cruise(self) -> float:
        """Cruise time [s]."""
        return self.path.t_cruise

    @property
    def axis_a_peak(self) -> Vec2:
        """Peak |acceleration| per axis (x, z) [m/s^2]."""
        ux, uz = self.direction
        return (abs(ux) * self.path.a_peak, abs(uz) * self.path.a_peak)

    @property
    def axis_v_peak(self) -> Vec2:
        """Peak |velocity| per axis (x, z) [m/s]."""
        ux, uz = self.direction
        return (abs(ux) * self.path.v_peak, abs(uz) * self.path.v_peak)

    def sample(self, t: float) -> Sample:
        """((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]) at local time ``t`` [s]."""
        if t < 0.0:
            return (self.start, _ZERO2, _ZERO2)
        if t >= self.path.duration:
            return (self.end, _ZERO2, _ZERO2)
        s, sd, sdd = self.path.sample(t)
        ux, uz = self.direction
        x0, z0 = self.start
        return ((x0 + ux * s, z0 + uz * s), (ux * sd, uz * sd), (ux * sdd, uz * sdd))

    sample_local = sample

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: three ``(n, 2)`` arrays."""
        t = np.asarray(ts, dtype=float).ravel()
        s, sd, sdd = self.path.sample_many(t)
        u = np.asarray(self.direction)
        pos = np.asarray(self.start) + s[:, None] * u
        pos[t >= self.path.duration] = self.end
        return pos, sd[:, None] * u, sdd[:, None] * u

    sample_many_local = sample_many


def synchronised_segment(start_xz: Sequence[float], end_xz: Sequence[float],
                         a_path: float = THESIS_A_PATH_MAX,
                         v_path: float = THESIS_V_PATH_MAX) -> LinearSegment:
    """Time-optimal straight move with path limits ``a_path`` [m/s^2], ``v_path`` [m/s]."""
    start, end = _vec2("start_xz", start_xz), _vec2("end_xz", end_xz)
    length = math.hypot(end[0] - start[0], end[1] - start[1])
    return LinearSegment(start, end, TrapezoidProfile(0.0, length, v_path, a_path))


def synchronised_segment_timed(start_xz: Sequence[float], end_xz: Sequence[float],
                               t_acc: float, t_cruise: float) -> LinearSegment:
    """Straight move with the given ramp and cruise times [s] (limits follow from them)."""
    start, end = _vec2("start_xz", start_xz), _vec2("end_xz", end_xz)
    length = math.hypot(end[0] - start[0], end[1] - start[1])
    return LinearSegment(start, end, TrapezoidProfile.from_timing(0.0, length, t_acc, t_cruise))


# -------------------------------------------------------------------- pick and place
@dataclass(frozen=True, slots=True)
class PickAndPlacePath:
    """The thesis' triangular pick-and-place path: pick -> apex -> place, two straight legs.

    Parameters
    ----------
    x0, z0 : start point (palm grasp position) in the world [m]
    t0 : start time [s]; before it the palm is at the start, after the end at the place
    apex, place : points relative to the start [m]
    a_path_max, v_path_max : path limits [m/s^2], [m/s]
    t_cruise_s : cruise time per leg [s] with ramps ``t_acc = v_path_max / a_path_max``
        (default: the thesis' 0.0451 s, see the module docstring); ``None`` for the
        time-optimal profile under the limits. A cruise time too short for the limits
        raises ValueError.
    """

    x0: float = 0.0
    z0: float = 0.0
    t0: float = 0.0
    apex: Vec2 = THESIS_APEX
    place: Vec2 = THESIS_PLACE
    a_path_max: float = THESIS_A_PATH_MAX
    v_path_max: float = THESIS_V_PATH_MAX
    t_cruise_s: float | None = THESIS_T_CRUISE_S
    legs: tuple[LinearSegment, LinearSegment] = field(init=False)
    _t1: float = field(init=False, repr=False)
    _dur: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        x0, z0 = require_finite(self.x0, "x0"), require_finite(self.z0, "z0")
        t0 = require_finite(self.t0, "t0")
        apex, place = _vec2("apex", self.apex), _vec2("place", self.place)
        a = require_positive(self.a_path_max, "a_path_max")
        v = require_positive(self.v_path_max, "v_path_max")
        p0 = (x0, z0)
        p1 = (x0 + apex[0], z0 + apex[1])
        p2 = (x0 + place[0], z0 + place[1])
        if self.t_cruise_s is None:
            legs = (synchronised_segment(p0, p1, a, v), synchronised_segment(p1, p2, a, v))
        else:
            t_c = require_finite(self.t_cruise_s, "t_cruise_s")
            if t_c < 0.0:
                raise ValueError(f"t_cruise_s must be non-negative, got {t_c}")
            legs = (synchronised_segment_timed(p0, p1, v / a, t_c),
                    synchronised_segment_timed(p1, p2, v / a, t_c))
            for i, leg in enumerate(legs, 1):
                if leg.path.v_peak > v * (1.0 + 1e-9):
                    raise ValueError(
                        f"t_cruise_s={t_c} is too short for leg {i}: path speed "
                        f"{leg.path.v_peak:.4g} m/s exceeds v_path_max={v}")
        s = object.__setattr__
        for name, value in (("x0", x0), ("z0", z0), ("t0", t0), ("apex", apex),
                            ("place", place), ("a_path_max", a), ("v_path_max", v)):
            s(self, name, value)
        s(self, "legs", legs)
        s(self, "_t1", legs[0].duration)
        s(self, "_dur", legs[0].duration + legs[1].duration)

    # -- geometry and timing
    @property
    def duration(self) -> float:
        """Both legs [s]."""
        return self._dur

    @property
    def t_end(self) -> float:
        """Absolute end time [s]."""
        return self.t0 + self._dur

    @property
    def start_pos(self) -> Vec2:
        return self.legs[0].start

    @property
    def apex_pos(self) -> Vec2:
        return self.legs[0].end

    @property
    def end_pos(self) -> Vec2:
        return self.legs[1].end

    @property
    def t_acc(self) -> Vec2:
        """Ramp time per leg [s]."""
        return (self.legs[0].t_acc, self.legs[1].t_acc)

    @property
    def t_cruise(self) -> Vec2:
        """Cruise time per leg [s]."""
        return (self.legs[0].t_cruise, self.legs[1].t_cruise)

    @property
    def a_max(self) -> Vec2:
        """Peak |acceleration| per axis (x, z) over both legs [m/s^2]."""
        (a1x, a1z), (a2x, a2z) = self.legs[0].axis_a_peak, self.legs[1].axis_a_peak
        return (max(a1x, a2x), max(a1z, a2z))

    @property
    def v_max(self) -> Vec2:
        """Peak |velocity| per axis (x, z) over both legs [m/s]."""
        (v1x, v1z), (v2x, v2z) = self.legs[0].axis_v_peak, self.legs[1].axis_v_peak
        return (max(v1x, v2x), max(v1z, v2z))

    @property
    def leg_boundaries(self) -> tuple[float, float, float]:
        """Absolute (start, apex, end) times [s]."""
        return (self.t0, self.t0 + self._t1, self.t0 + self._dur)

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Absolute times where the acceleration changes [s] (for plot shading)."""
        out: list[float] = []
        t = self.t0
        for leg in self.legs:
            for tk in (t, t + leg.t_acc, t + leg.t_acc + leg.t_cruise, t + leg.duration):
                if not out or tk > out[-1]:
                    out.append(tk)
            t += leg.duration
        return tuple(out)

    # -- evaluation
    def sample_local(self, tau: float) -> Sample:
        """Sample at ``tau = t - t0`` [s]."""
        if tau < self._t1:
            return self.legs[0].sample(tau)
        return self.legs[1].sample(tau - self._t1)

    def sample(self, t: float) -> Sample:
        """((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]) at absolute time ``t`` [s]."""
        return self.sample_local(t - self.t0)

    def sample_many_local(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = np.asarray(taus, dtype=float).ravel()
        first = tau < self._t1
        pos, vel, acc = np.empty((tau.size, 2)), np.empty((tau.size, 2)), np.empty((tau.size, 2))
        pos[first], vel[first], acc[first] = self.legs[0].sample_many(tau[first])
        second = ~first
        pos[second], vel[second], acc[second] = self.legs[1].sample_many(tau[second] - self._t1)
        return pos, vel, acc

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: three ``(n, 2)`` arrays."""
        return self.sample_many_local(np.asarray(ts, dtype=float) - self.t0)


def largest_acceleration_direction(path: PickAndPlacePath | LinearSegment
                                   ) -> tuple[np.ndarray, float]:
    """Unit vector (x, z) and magnitude [m/s^2] of the path's largest acceleration vector.

    The candidates are, leg by leg in time order, the ramp-up (+a u) and the ramp-down
    (-a u) accelerations; on a tie the earliest wins. For the thesis triangle that is the
    first leg's start: along (0.48, 0.66)/0.816, up and towards the place box.
    """
    legs = (path,) if isinstance(path, LinearSegment) else tuple(path.legs)
    best_vec, best_mag = None, 0.0
    for leg in legs:  # the ramp-down (-a u) never beats its own ramp-up (+a u)
        if leg.path.a_peak > best_mag * (1.0 + 1e-12):
            best_vec, best_mag = leg.direction, leg.path.a_peak
    if best_vec is None:
        raise ValueError("path has no acceleration (all legs have zero length)")
    return np.array(best_vec), best_mag


# ---------------------------------------------------------------------------- shake
@dataclass(frozen=True, slots=True)
class Shake:
    """Excitation: bang-bang acceleration +a, -a, -a, +a (blocks of T/4) along a direction.

    Zero velocity at the start and zero net velocity and displacement after every cycle
    (module docstring). The displacement lies in [0, a T^2/16] along ``direction``.

    Parameters
    ----------
    start : palm position, held before, after and returned to after each cycle [m]
    direction : shake direction (x, z); normalised here, must be nonzero
    accel : peak acceleration a [m/s^2]
    period_s : cycle length T [s]
    n_cycles : number of cycles
    t0 : absolute start time [s] (used by :meth:`sample`)
    """

    start: Vec2
    direction: Vec2
    accel: float
    period_s: float = 0.4
    n_cycles: int = 2
    t0: float = 0.0
    block_s: float = field(init=False)  # [s] T/4
    duration: float = field(init=False)  # [s]

    def __post_init__(self) -> None:
        start = _vec2("start", self.start)
        ux, uz = _vec2("direction", self.direction)
        norm = math.hypot(ux, uz)
        if norm == 0.0:
            raise ValueError("direction must be nonzero, got (0.0, 0.0)")
        accel = require_positive(self.accel, "accel")
        period = require_positive(self.period_s, "period_s")
        n = self.n_cycles
        if isinstance(n, bool) or not isinstance(n, (int, float)) or int(n) != n or n < 1:
            raise ValueError(f"n_cycles must be a positive integer, got {self.n_cycles}")
        s = object.__setattr__
        s(self, "start", start)
        s(self, "direction", (ux / norm, uz / norm))
        s(self, "accel", accel)
        s(self, "period_s", period)
        s(self, "n_cycles", int(self.n_cycles))
        s(self, "t0", require_finite(self.t0, "t0"))
        s(self, "block_s", 0.25 * period)
        s(self, "duration", period * int(self.n_cycles))

    @classmethod
    def for_path(cls, path: PickAndPlacePath, *, accel: float | None = None,
                 period_s: float = 0.4, n_cycles: int = 2,
                 t0: float | None = None) -> "Shake":
        """Shake at the path's start along its largest acceleration (thesis 6-4).

        ``accel`` defaults to that acceleration's magnitude; ``t0`` to ``path.t0 - duration``
        so that the shake ends when the transport starts.
        """
        u, a = largest_acceleration_direction(path)
        duration = float(period_s) * n_cycles
        return cls(path.start_pos, (float(u[0]), float(u[1])), a if accel is None else accel,
                   period_s, n_cycles, path.t0 - duration if t0 is None else t0)

    @property
    def start_pos(self) -> Vec2:
        return self.start

    @property
    def end_pos(self) -> Vec2:
        return self.start

    @property
    def t_end(self) -> float:
        """Absolute end time [s]."""
        return self.t0 + self.duration

    @property
    def peak_velocity(self) -> float:
        """Largest speed a T/4 [m/s]."""
        return self.accel * self.block_s

    @property
    def peak_displacement(self) -> float:
        """Largest displacement a (T/4)^2 [m]."""
        return self.accel * self.block_s * self.block_s

    def sample_local(self, tau: float) -> Sample:
        """Sample at ``tau = t - t0`` [s]."""
        if tau < 0.0 or tau >= self.duration:
            return (self.start, _ZERO2, _ZERO2)
        a, b = self.accel, self.block_s
        c = tau % self.period_s
        k = int(c / b)
        if k > 3:
            k = 3
        r = c - k * b
        if k == 0:
            s, v, acc = 0.5 * a * r * r, a * r, a
        elif k == 1:
            q = b - r
            s, v, acc = a * b * b - 0.5 * a * q * q, a * q, -a
        elif k == 2:
            s, v, acc = a * b * b - 0.5 * a * r * r, -a * r, -a
        else:
            q = b - r
            s, v, acc = 0.5 * a * q * q, -a * q, a
        ux, uz = self.direction
        x0, z0 = self.start
        return ((x0 + ux * s, z0 + uz * s), (ux * v, uz * v), (ux * acc, uz * acc))

    def sample(self, t: float) -> Sample:
        """((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]) at absolute time ``t`` [s]."""
        return self.sample_local(t - self.t0)

    def sample_many_local(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = np.asarray(taus, dtype=float).ravel()
        a, b = self.accel, self.block_s
        active = (tau >= 0.0) & (tau < self.duration)
        c = np.mod(tau, self.period_s)
        k = np.minimum(np.floor(c / b), 3.0)
        r = c - k * b
        q = b - r
        blocks = [k == 0, k == 1, k == 2, k == 3]
        s = np.select(blocks, [0.5 * a * r * r, a * b * b - 0.5 * a * q * q,
                               a * b * b - 0.5 * a * r * r, 0.5 * a * q * q])
        v = np.select(blocks, [a * r, a * q, -a * r, -a * q])
        acc = np.select(blocks, [a, -a, -a, a])
        s, v, acc = (np.where(active, w, 0.0) for w in (s, v, acc))
        u = np.asarray(self.direction)
        return np.asarray(self.start) + s[:, None] * u, v[:, None] * u, acc[:, None] * u

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: three ``(n, 2)`` arrays."""
        return self.sample_many_local(np.asarray(ts, dtype=float) - self.t0)


# ----------------------------------------------------------------------------- hold
@dataclass(frozen=True, slots=True)
class Hold:
    """Stand still at ``pos`` [m] for ``duration_s`` [s] (a filler phase)."""

    pos: Vec2
    duration_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos", _vec2("pos", self.pos))
        d = require_finite(self.duration_s, "duration_s")
        if d < 0.0:
            raise ValueError(f"duration_s must be non-negative, got {d}")
        object.__setattr__(self, "duration_s", d)

    @property
    def duration(self) -> float:
        return self.duration_s

    @property
    def start_pos(self) -> Vec2:
        return self.pos

    @property
    def end_pos(self) -> Vec2:
        return self.pos

    def sample_local(self, tau: float) -> Sample:
        return (self.pos, _ZERO2, _ZERO2)

    def sample_many_local(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _hold_many(self.pos, np.asarray(taus).size)


# ------------------------------------------------------------------ the composition
@dataclass(frozen=True, slots=True)
class PalmTrajectory:
    """Carriage set-point as phases in time: ``((t_start, segment), ...)``.

    Each segment (:class:`Segment`: ``duration``, ``start_pos``, ``end_pos``,
    ``sample_local``) is evaluated at ``t - t_start``; its own ``t0`` (if any) is ignored.
    Phases must be in time order, not overlap, and join without a position jump (1e-9 m).
    Before the first phase the palm holds its start, between and after phases the previous
    end, with zero velocity and acceleration.
    """

    phases: tuple[tuple[float, Segment], ...]
    _starts: tuple[float, ...] = field(init=False, repr=False)
    _segs: tuple[Segment, ...] = field(init=False, repr=False)
    _durs: tuple[float, ...] = field(init=False, repr=False)
    _ends: tuple[Vec2, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        phases = tuple((float(t), seg) for t, seg in self.phases)
        if not phases:
            raise ValueError("phases must not be empty")
        for i, (t, seg) in enumerate(phases):
            require_finite(t, f"phases[{i}] t_start")
            if i:
                t_prev, prev = phases[i - 1]
                if t < t_prev + prev.duration - 1e-12:
                    raise ValueError(
                        f"phases[{i}] starts at {t} s, before phase {i - 1} ends at "
                        f"{t_prev + prev.duration} s")
                jump = math.hypot(seg.start_pos[0] - prev.end_pos[0],
                                  seg.start_pos[1] - prev.end_pos[1])
                if jump > 1e-9:
                    raise ValueError(
                        f"phases[{i}] starts {jump:.3g} m away from where phase {i - 1} ends")
        s = object.__setattr__
        s(self, "phases", phases)
        s(self, "_starts", tuple(t for t, _ in phases))
        s(self, "_segs", tuple(seg for _, seg in phases))
        s(self, "_durs", tuple(float(seg.duration) for _, seg in phases))
        s(self, "_ends", tuple(tuple(seg.end_pos) for _, seg in phases))

    @classmethod
    def from_timed(cls, *segments) -> "PalmTrajectory":
        """Phases placed at each segment's own ``t0`` (e.g. a Shake and a PickAndPlacePath)."""
        return cls(tuple((seg.t0, seg) for seg in segments))

    @classmethod
    def back_to_back(cls, t_start: float, segments: Sequence[Segment]) -> "PalmTrajectory":
        """Phases one after the other from ``t_start`` [s]."""
        phases, t = [], float(t_start)
        for seg in segments:
            phases.append((t, seg))
            t += seg.duration
        return cls(tuple(phases))

    @property
    def t_start(self) -> float:
        return self._starts[0]

    @property
    def t_end(self) -> float:
        """End of the last phase [s]."""
        return self._starts[-1] + self._durs[-1]

    def phase_index(self, t: float) -> int:
        """Index of the phase active at ``t`` [s], -1 when holding."""
        i = bisect_right(self._starts, t) - 1
        return i if i >= 0 and t - self._starts[i] < self._durs[i] else -1

    def sample(self, t: float) -> Sample:
        """((x, z) [m], (vx, vz) [m/s], (ax, az) [m/s^2]) at absolute time ``t`` [s]."""
        i = bisect_right(self._starts, t) - 1
        if i < 0:
            return (self._segs[0].start_pos, _ZERO2, _ZERO2)
        tau = t - self._starts[i]
        if tau < self._durs[i]:
            return self._segs[i].sample_local(tau)
        return (self._ends[i], _ZERO2, _ZERO2)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: three ``(n, 2)`` arrays."""
        t = np.asarray(ts, dtype=float).ravel()
        pos, vel, acc = _hold_many(self._segs[0].start_pos, t.size)
        for t_s, seg, d, end in zip(self._starts, self._segs, self._durs, self._ends):
            pos[t >= t_s + d] = end
            vel[t >= t_s + d] = 0.0
            acc[t >= t_s + d] = 0.0
            m = (t >= t_s) & (t < t_s + d)
            if m.any():
                pos[m], vel[m], acc[m] = seg.sample_many_local(t[m] - t_s)
        return pos, vel, acc
