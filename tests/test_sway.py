"""The steady stage before the lowering (sdh_control.sway): eqs. S1-S2 against their closed
forms, the stage's end on synthetic lateral loads (a swing that stops, one that never does,
none at all), and the palm damping a linear pendulum hung from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdh_control.measurement import Measurement
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sway import SwayDamper, lateral_load_n, sway_ratio, sway_speed
from sdh_control.tactile import PadReading

G = 9.81
M = 0.25  # the estimated mass [kg]
DT = 0.0005
W = M * G


def _damper(t0: float = 0.0, **over) -> SwayDamper:
    c = SequenceConfig(**over)
    return SwayDamper(c.sway_gain_m_s, c.sway_deadband, c.sway_settled, c.sway_speed_m_s, c.sway_accel_m_s2,
                      c.sway_window_s, c.sway_max_s, c.sway_filter_s, (0.96, 0.41), t0)


def _drive(d: SwayDamper, ratio, t_end: float = 10.0):
    """Feed the lateral load ``ratio(t) * W`` until the stage ends; the set-points."""
    sps = []
    for k in range(int(t_end / DT)):
        t = d.t0_s + k * DT
        sps.append(d.update(t, ratio(t) * W, M, G))
        if d.done_s is not None:
            break
    return sps


def test_sway_ratio_and_speed_closed_forms():
    """Eq. S1: r = f_lat / (m^ g); eq. S2: v* = clip(k sign(r) (|r| - r_d), +-v_max), zero
    inside the dead band (1e-15)."""
    assert sway_ratio(0.9, 0.25, 9.81) == pytest.approx(0.9 / (0.25 * 9.81), abs=1e-15)
    assert sway_ratio(-0.45, 0.5, 9.81) == pytest.approx(-0.45 / (0.5 * 9.81), abs=1e-15)
    assert sway_speed(0.2, 2.0, 0.02, 0.5) == pytest.approx(2.0 * 0.18, abs=1e-15)
    assert sway_speed(-0.2, 2.0, 0.02, 0.5) == pytest.approx(-2.0 * 0.18, abs=1e-15)
    assert sway_speed(0.019, 2.0, 0.02, 0.5) == 0.0 and sway_speed(-0.02, 2.0, 0.02, 0.5) == 0.0
    assert sway_speed(0.9, 2.0, 0.02, 0.5) == 0.5  # the speed limit
    for bad in (math.nan, math.inf, "x"):
        with pytest.raises(ValueError, match="lateral_n"):
            sway_ratio(bad, 0.25, 9.81)
    with pytest.raises(ValueError, match="mass_kg"):
        sway_ratio(0.1, 0.0, 9.81)
    with pytest.raises(ValueError, match="deadband"):
        sway_speed(0.1, 2.0, -0.01, 0.5)


def test_lateral_load_is_finger_two_less_finger_one():
    pads = (PadReading(1.0, (0.0, 0.0), True), PadReading(0.5, (0.0, 0.0), True),
            PadReading(2.0, (0.0, 0.0), True), PadReading(0.25, (0.0, 0.0), True))
    m = Measurement(0.0, np.zeros(6), np.zeros(6), pads)
    assert lateral_load_n(m) == pytest.approx((2.0 + 0.25) - (1.0 + 0.5), abs=1e-15)
    with pytest.raises(ValueError, match="meas"):
        lateral_load_n("not a measurement")


def test_no_sway_waits_the_window_and_stands_still():
    """0.3 % of the weight (the nominal ball after the transport): the palm never moves and
    the stage ends after sway_window_s, to one tick."""
    d = _damper(t0=4.0)
    sps = _drive(d, lambda t: 0.003)
    assert d.done_s - d.t0_s == pytest.approx(d.window_s, abs=1.01 * DT) and not d.timed_out
    assert d.travel_m == 0.0 and all(sp == ((0.96, 0.41), (0.0, 0.0), (0.0, 0.0)) for sp in sps)


def test_a_swing_that_dies_ends_the_stage_a_window_after_it_falls_below_settled():
    """A swing of 0.3 of the weight (period 0.8 s) that drops to 0.04 (below sway_settled
    0.08) at 1.0 s: the filtered sway (0.05 s) falls below 0.08 within 0.1 s, so the stage
    ends between 1.0 + window and 1.1 + window plus the palm's stop (at most v_max / a_max)."""
    d = _damper()
    _drive(d, lambda t: (0.3 if t < 1.0 else 0.04) * math.sin(2 * math.pi * t / 0.8))
    stop = d.speed_max_m_s / d.accel_max_m_s2
    assert 1.0 + d.window_s <= d.done_s <= 1.1 + d.window_s + stop and not d.timed_out
    assert d.peak_ratio > 0.25 and d.travel_m > 0.0


def test_a_swing_that_never_dies_is_bounded_by_max_s():
    """A constant swing of 0.3 of the weight: the stage gives up at sway_max_s and ends once
    the palm has decelerated to rest (at most v_max / a_max later), timed out."""
    d = _damper(t0=2.0)
    sps = _drive(d, lambda t: 0.3 * math.sin(2 * math.pi * t / 0.8))
    assert d.timed_out
    assert d.max_s <= d.done_s - d.t0_s <= d.max_s + d.speed_max_m_s / d.accel_max_m_s2 + DT
    assert sps[-1].velocity == (0.0, 0.0) and sps[-1].acceleration == (0.0, 0.0)
    acc = np.array([sp.acceleration[0] for sp in sps])
    vel = np.array([sp.velocity[0] for sp in sps])
    assert np.abs(acc).max() <= d.accel_max_m_s2 * (1 + 1e-12) and np.abs(vel).max() <= d.speed_max_m_s * (1 + 1e-12)
    pos = np.array([sp.position[0] for sp in sps])  # the position integrates the velocity (trapezoid, exact here)
    np.testing.assert_allclose(np.diff(pos), 0.5 * (vel[1:] + vel[:-1]) * DT, atol=1e-15)


def _pendulum(gain_m_s: float, theta0: float = 0.5, L: float = 0.14, m_h: float = 0.125, m_g: float = 0.125):
    """A linear pendulum (length L, bob m_h) hung from the palm holding m_g: the hand feels
    f_lat = m_h g theta - m_g a_palm. Returns the damper and the bob's amplitude at the end
    (sqrt(theta^2 + (theta' / omega)^2)) [rad]."""
    d = _damper(sway_gain_m_s=gain_m_s)
    th, om, a_palm = theta0, 0.0, 0.0
    w2 = G / L
    for k in range(int(6.0 / DT)):
        t = k * DT
        f = m_h * G * th - m_g * a_palm
        sp = d.update(t, f, m_h + m_g, G)
        a_palm = sp.acceleration[0]
        om += (-w2 * th - a_palm / L) * DT  # semi-implicit Euler
        th += om * DT
        if d.done_s is not None:
            break
    return d, math.hypot(th, om / math.sqrt(w2))


@pytest.mark.parametrize("gain_m_s", [1.0, SequenceConfig().sway_gain_m_s, 4.0, 8.0])
def test_the_palm_damps_a_pendulum(gain_m_s):
    """Eq. S2's palm speed on a linear pendulum (L 0.14 m, equal masses) swinging at 0.5 rad
    (the linearised loop's damping ratio k (m_h / m) / (2 sqrt(g L)) is 0.43 at the default
    k = 2 m/s): the stage ends before sway_max_s, and since it ends only once both bounds of
    eq. S3 stayed within sway_settled for the window, the swing's own share (m_h / m) theta
    is within it: the amplitude is at most sway_settled / (m_h / m) = 0.2 rad, whatever the
    gain (at high gains the gripped mass's inertia alone would hide the swing). A gain 100
    times smaller leaves it swinging: timed out."""
    settled = SequenceConfig().sway_settled
    d, amp = _pendulum(gain_m_s)
    assert not d.timed_out and d.done_s < d.max_s
    assert amp <= settled / 0.5 and amp < 0.5 / 3
    d_weak, amp_weak = _pendulum(gain_m_s / 100)
    assert d_weak.timed_out and amp_weak > 0.4


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="gain_m_s"):
        _damper(sway_gain_m_s=0.0)
    with pytest.raises(ValueError, match="start"):
        SwayDamper(2.0, 0.02, 0.08, 0.5, 3.0, 0.25, 2.0, 0.05, (math.nan, 0.0), 0.0)
    with pytest.raises(ValueError, match="sway_damp"):
        SequenceConfig(sway_damp="yes")
