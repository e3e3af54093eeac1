"""The steady stage before the lowering: damp a swinging load with the palm, from the pads.

The transport ends with a deceleration that sets anything hanging below the gripped part
swinging (the pendulum's lower ball at about 1 m/s sideways, the net's oranges). Lowered
like that, the hanging part strikes the floor with its swing speed (measured: 6.3 weights for
the pendulum, docs/results.md "Placing"). Passive damping is negligible (the pendulum's
amplitude falls by about 1 % per second), so waiting alone does not help.

What the hand feels of a swing: the rod or net pulls the gripped part sideways, so one
finger's pads press harder than the other's. :func:`lateral_load_n` is that difference
(finger 2 less finger 1: the sideways force the item exerts on the hand along +x, where
finger 2 sits). Over the estimated weight it is the *sway* (eq. S1, :func:`sway_ratio`):
about ``(m_hanging / m) theta`` for a hanging part at a small angle ``theta``, less the gripped
mass's inertia while the palm accelerates.

:class:`SwayDamper` moves the palm sideways at a speed proportional to the sway beyond a dead
band (eq. S2, :func:`sway_speed`): the palm follows the pull, as a hand steadying a swinging
bag does. For a pendulum of length ``L`` hanging from the palm, a palm speed ``v = k r`` with
``r = (m_h / m) theta`` gives ``L theta'' + (k m_h / m) theta' + g theta = 0``: a damping
ratio ``zeta = k (m_h / m) / (2 sqrt(g L))`` (0.43 for the pendulum with the default
``k`` = 2 m/s). The palm's speed follows that command within an acceleration limit. The stage
ends (eq. S3) once the sway has stayed within ``settled`` for a window, both as felt and with
the palm's acceleration credited to the whole estimated mass (the gripped share of the mass,
whose inertia hides the swing while the palm accelerates, is unknown: the two bound it), and
the palm has come to rest; or after a bounded time. An item without a hanging part shows no
sway once the transport has stopped (0.3 % of its weight for the nominal ball), so for it
the stage is the window's wait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sdh_control.measurement import Measurement
from sdh_control.trajectory import PalmSetpoint
from sdh_control.validation import require_finite, require_finite_pair, require_positive, require_type

__all__ = ["lateral_load_n", "sway_ratio", "sway_speed", "SwayDamper"]


def lateral_load_n(meas: Measurement) -> float:
    """The sideways force the item exerts on the hand along +x [N]: finger 2's pads' normal
    forces less finger 1's (finger 2 is on the +x side; with the pads upright their normals
    are horizontal)."""
    if type(meas) is not Measurement:
        require_type(meas, Measurement, "meas")
    p = meas.pads  # PAD_FRAMES order: f1 proximal, f1 distal, f2 proximal, f2 distal
    return (p[2].force_n + p[3].force_n) - (p[0].force_n + p[1].force_n)


def sway_ratio(lateral_n: float, mass_kg: float, gravity_m_s2: float) -> float:
    """Eq. S1 (ours), the sway ``r = f_lat / (m^ g)``: the lateral load ``lateral_n`` = f_lat
    [N] over the weight of the estimated mass ``mass_kg`` = m^ [kg] (``gravity_m_s2`` = g).
    A part hanging at a small angle theta gives about ``(m_hanging / m) theta``. The palm's own
    acceleration ``a`` adds ``-m_gripped a`` (the gripped part follows the palm at once, the
    hanging part only through its swing): that term is left in, as a damping of the palm's
    motion; subtracting ``m^ a`` instead over-corrects by ``m_hanging a``, a positive feedback
    (measured: the palm then oscillates at 3 m/s^2 around a stopped pendulum)."""
    f = require_finite(lateral_n, "lateral_n")
    m, g = require_positive(mass_kg, "mass_kg"), require_positive(gravity_m_s2, "gravity_m_s2")
    return f / (m * g)


def sway_speed(ratio: float, gain_m_s: float, deadband: float, speed_max_m_s: float) -> float:
    """Eq. S2 (ours), the palm's sideways speed command [m/s]:
    ``v* = clip(k sign(r) max(|r| - r_d, 0), -v_max, v_max)`` for the sway ``ratio`` = r (eq.
    S1), the gain ``gain_m_s`` = k [m/s per unit sway], the dead band ``deadband`` = r_d and
    the speed limit ``speed_max_m_s`` = v_max [m/s]."""
    r = require_finite(ratio, "ratio")
    k, r_d = require_positive(gain_m_s, "gain_m_s"), require_positive(deadband, "deadband")
    v_max = require_positive(speed_max_m_s, "speed_max_m_s")
    excess = abs(r) - r_d
    if excess <= 0.0:
        return 0.0
    return math.copysign(min(k * excess, v_max), r)


@dataclass
class SwayDamper:
    """The steady stage's palm motion (eqs. S1, S2) and its end (eq. S3).

    Parameters
    ----------
    gain_m_s, deadband, speed_max_m_s: eq. S2's k [m/s], r_d and v_max [m/s].
    settled: the sway counts as settled within this (eq. S3: ``abs(r)`` and ``abs(r + a/g)``,
        both low-passed over ``filter_s`` [s], the time constant of the sway S2 acts on).
    accel_max_m_s2: the palm's speed follows the command with at most this acceleration [m/s^2].
    window_s: the stage ends once the sway has stayed settled this long [s] and then the palm
        has decelerated to rest ...
    max_s: ... or, after this long [s], once the palm has come to rest (``timed_out``).
    start: the palm's position (x, z) [m] as the stage begins (the transport's end, at rest);
    t0_s: the stage's start [s].

    The defaults are :class:`~sdh_control.sequence_config.SequenceConfig`'s ``sway_*`` fields.
    Call :meth:`update` once per control tick; ``done_s`` is set on the tick the stage ends.
    """

    gain_m_s: float
    deadband: float
    settled: float
    speed_max_m_s: float
    accel_max_m_s2: float
    window_s: float
    max_s: float
    filter_s: float
    start: tuple[float, float]
    t0_s: float
    done_s: float | None = field(default=None, init=False)
    timed_out: bool = field(default=False, init=False)
    peak_ratio: float = field(default=0.0, init=False)  # the largest |sway| seen [1]
    travel_m: float = field(default=0.0, init=False)  # the palm's sideways path length [m]
    _x: float = field(default=math.nan, init=False, repr=False)
    _v: float = field(default=0.0, init=False, repr=False)
    _a: float = field(default=0.0, init=False, repr=False)
    _t: float = field(default=math.nan, init=False, repr=False)
    _quiet_since: float | None = field(default=None, init=False, repr=False)
    _stopping: bool = field(default=False, init=False, repr=False)
    _r_all: float = field(default=0.0, init=False, repr=False)  # the filtered sway less the whole mass's inertia
    _r: float = field(default=0.0, init=False, repr=False)  # the filtered sway (0: none assumed at the start)

    def __post_init__(self) -> None:
        for name in ("gain_m_s", "deadband", "settled", "speed_max_m_s", "accel_max_m_s2", "window_s", "max_s", "filter_s"):
            require_positive(getattr(self, name), name)
        self.start = require_finite_pair(self.start, "start")
        self.t0_s = require_finite(self.t0_s, "t0_s")
        self._x, self._t = self.start[0], self.t0_s

    def setpoint(self) -> PalmSetpoint:
        """The palm's set-point now: (x, z of the start), (v, 0), (a, 0)."""
        return PalmSetpoint((self._x, self.start[1]), (self._v, 0.0), (self._a, 0.0))

    def update(self, t: float, lateral_n: float, mass_kg: float, gravity_m_s2: float) -> PalmSetpoint:
        """One tick at ``t`` [s] with the measured lateral load ``lateral_n`` [N]
        (:func:`lateral_load_n`) and the mass estimate ``mass_kg`` [kg]: advance the palm by the
        time since the last tick and return its set-point for this tick."""
        t = require_finite(t, "t")
        if self.done_s is not None:
            return PalmSetpoint((self._x, self.start[1]), (0.0, 0.0), (0.0, 0.0))
        raw = sway_ratio(lateral_n, mass_kg, gravity_m_s2)
        dt = t - self._t
        self._t = t
        r = self._r = self._r + (raw - self._r) * min(1.0, dt / self.filter_s)
        self.peak_ratio = max(self.peak_ratio, abs(r))
        # the sway with the palm's acceleration a credited to the whole estimated mass: the
        # gripped mass's inertia -m_g a lies between none and -m^ a, so |r| and |r + a / g|
        # bound the swing's own share whatever the split (eq. S3)
        r_all = self._r_all = self._r_all + (raw + self._a / gravity_m_s2 - self._r_all) * min(1.0, dt / self.filter_s)
        if max(abs(r), abs(r_all)) > self.settled:
            self._quiet_since = None
        elif self._quiet_since is None:
            self._quiet_since = t
        if not self._stopping:  # the sway stayed within `settled` for the window, or the time is up
            late = t - self.t0_s >= self.max_s - 1e-12
            quiet = self._quiet_since is not None and t - self._quiet_since >= self.window_s - 1e-12
            self._stopping, self.timed_out = late or quiet, late and not quiet
        target = 0.0 if self._stopping else sway_speed(r, self.gain_m_s, self.deadband, self.speed_max_m_s)
        if dt > 0.0:
            dv = min(max(target - self._v, -self.accel_max_m_s2 * dt), self.accel_max_m_s2 * dt)
            self._a = dv / dt
            self._x += (self._v + 0.5 * dv) * dt  # the speed changes linearly over the tick
            self.travel_m += abs(self._v + 0.5 * dv) * dt
            self._v += dv
        if self._stopping and self._v == 0.0:  # the palm has come to rest: lower from here
            self.done_s, self._a = t, 0.0
        return self.setpoint()
