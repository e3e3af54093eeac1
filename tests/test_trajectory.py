"""Tests for sdh_control.trajectory: thesis 5-6 numbers, invariants, derivatives."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdh_control.pick_path import THESIS_T_CRUISE_S, PickAndPlacePath, Shake, largest_acceleration_direction
from sdh_control.profiles import LinearSegment, TrapezoidProfile, synchronised_segment, synchronised_segment_timed
from sdh_control.trajectory import Hold, PalmTrajectory

LEG = math.hypot(0.48, 0.66)  # true leg length [m]


def rel(a, b):
    return abs(a - b) / abs(b)


def fd_checks(obj, t_lo, t_hi, switches, h=1e-5, n=4001):
    """Derivative and continuity checks of obj.sample over [t_lo, t_hi].

    Returns the worst |vel - d pos/dt| (central difference, step h) and the worst
    |acc - d vel/dt| at points farther than 2 h from every switch time.
    """
    ts = np.linspace(t_lo, t_hi, n)
    sw = np.asarray(switches)
    err_v, err_a = 0.0, 0.0
    for t in ts:
        (p_m, v_m, _), (p_p, v_p, _) = obj.sample(t - h), obj.sample(t + h)
        _, v, a = obj.sample(t)
        dv = (np.subtract(p_p, p_m)) / (2 * h)
        err_v = max(err_v, float(np.max(np.abs(dv - v))))
        if np.min(np.abs(sw - t)) > 2 * h:
            da = (np.subtract(v_p, v_m)) / (2 * h)
            err_a = max(err_a, float(np.max(np.abs(da - a))))
    return err_v, err_a


# ---------------------------------------------------------------- TrapezoidProfile
def test_trapezoid_basic_numbers():
    p = TrapezoidProfile(1.0, 2.0, v_max=1.0, a_max=2.0)
    assert p.t_acc == pytest.approx(0.5, abs=1e-15)
    assert p.t_cruise == pytest.approx(1.5, abs=1e-15)  # 2 = 1*0.5 + 1*t_c
    assert p.duration == pytest.approx(2.5, abs=1e-15)
    assert p.sample(p.duration) == (3.0, 0.0, 0.0)
    assert p.sample(-1.0) == (1.0, 0.0, 0.0)
    assert p.sample(1.25) == pytest.approx((2.0, 1.0, 0.0), abs=1e-15)


def test_trapezoid_triangular_case():
    p = TrapezoidProfile(0.0, -0.1, v_max=1.5, a_max=3.0)  # 0.1 < v^2/a = 0.75
    assert p.t_cruise == 0.0
    assert p.t_acc == pytest.approx(math.sqrt(0.1 / 3.0), rel=1e-14)
    assert p.v_peak == pytest.approx(3.0 * p.t_acc, rel=1e-14)
    pos, vel, acc = p.sample(p.t_acc)  # the peak, decelerating from here
    assert pos == pytest.approx(-0.05, abs=1e-15)
    assert vel == pytest.approx(-p.v_peak, rel=1e-14)
    assert acc == 3.0


def test_trapezoid_zero_distance_holds():
    p = TrapezoidProfile(0.3, 0.0, 1.0, 1.0)
    assert p.duration == 0.0 and p.a_peak == 0.0
    assert p.sample(0.0) == (0.3, 0.0, 0.0)


@pytest.mark.parametrize("field,kwargs", [
    ("v_max", dict(v_max=-1.0)), ("v_max", dict(v_max=0.0)), ("a_max", dict(a_max=math.inf)),
    ("a_max", dict(a_max=math.nan)), ("distance", dict(distance=math.nan)),
    ("start", dict(start=math.inf)),
])
def test_trapezoid_validation(field, kwargs):
    args = dict(start=0.0, distance=1.0, v_max=1.0, a_max=1.0) | kwargs
    with pytest.raises(ValueError, match=field):
        TrapezoidProfile(**args)


def test_from_timing_validation():
    with pytest.raises(ValueError, match="t_acc"):
        TrapezoidProfile.from_timing(0.0, 1.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="t_cruise"):
        TrapezoidProfile.from_timing(0.0, 1.0, 0.5, -0.1)
    with pytest.raises(ValueError, match="distance"):
        TrapezoidProfile.from_timing(0.0, 0.0, 0.5, 0.1)


@settings(max_examples=150, deadline=None)
@given(start=st.floats(-5, 5), distance=st.floats(-5, 5).filter(lambda d: abs(d) > 1e-6),
       v_max=st.floats(0.05, 5), a_max=st.floats(0.05, 20))
def test_trapezoid_properties(start, distance, v_max, a_max):
    p = TrapezoidProfile(start, distance, v_max, a_max)
    # time-optimal duration under the limits
    d = abs(distance)
    t_opt = d / v_max + v_max / a_max if d >= v_max**2 / a_max else 2 * math.sqrt(d / a_max)
    assert p.duration == pytest.approx(t_opt, rel=1e-12)
    assert abs(p.sample(p.duration)[0] - (start + distance)) <= 1e-12 * (1 + abs(start))
    # symmetry: half the distance at half time
    assert p.sample(0.5 * p.duration)[0] == pytest.approx(start + distance / 2, abs=1e-9)
    pos, vel, acc = p.sample_many(np.linspace(-0.1, p.duration + 0.1, 501))
    assert np.max(np.abs(vel)) <= v_max * (1 + 1e-12)
    assert np.max(np.abs(acc)) <= a_max * (1 + 1e-12)
    assert np.all(np.sign(vel) * np.sign(distance) >= 0)  # never moves backwards
    # continuity at the switches: left and right limits agree (jump <= a * 2e-12)
    for ts in (p.t_acc, p.t_acc + p.t_cruise):
        l, r = p.sample(ts - 1e-12), p.sample(ts + 1e-12)
        assert abs(l[0] - r[0]) < 1e-9 and abs(l[1] - r[1]) < 1e-9


def test_trapezoid_sample_many_matches_sample():
    p = TrapezoidProfile(0.2, -0.7, 0.9, 2.5)
    ts = np.linspace(-0.2, p.duration + 0.2, 777)
    many = np.stack(p.sample_many(ts), axis=1)
    single = np.array([p.sample(t) for t in ts])
    np.testing.assert_allclose(many, single, rtol=0, atol=1e-12)


# -------------------------------------------------------------- synchronised segment
def test_synchronised_segment_direction_cosines():
    seg = synchronised_segment((0.1, 0.2), (0.1 + 0.48, 0.2 + 0.66), 3.0, 1.5)
    ux, uz = 0.48 / LEG, 0.66 / LEG
    assert seg.axis_a_peak == pytest.approx((3.0 * ux, 3.0 * uz), rel=1e-14)
    assert seg.axis_v_peak == pytest.approx((1.5 * ux, 1.5 * uz), rel=1e-14)
    assert seg.t_acc == pytest.approx(0.5, rel=1e-14)
    assert seg.t_cruise == pytest.approx(LEG / 1.5 - 0.5, rel=1e-12)
    pos, vel, acc = seg.sample_many(np.linspace(0, seg.duration, 1001))
    # straight: every sample on the line, velocity and acceleration along it
    rel_pos = pos - np.array([0.1, 0.2])
    assert np.max(np.abs(rel_pos[:, 0] * uz - rel_pos[:, 1] * ux)) < 1e-14
    assert np.max(np.abs(vel[:, 0] * uz - vel[:, 1] * ux)) < 1e-14
    assert np.max(np.abs(acc[:, 0] * uz - acc[:, 1] * ux)) < 1e-14
    assert np.max(np.hypot(*acc.T)) == pytest.approx(3.0, rel=1e-12)


def test_linear_segment_rejects_wrong_profile():
    with pytest.raises(ValueError, match="path"):
        LinearSegment((0, 0), (1, 0), TrapezoidProfile(0.0, 2.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="start_xz"):
        synchronised_segment((0, math.nan), (1, 0))


def test_timed_segment_reproduces_timing():
    seg = synchronised_segment_timed((0, 0), (0.3, -0.4), t_acc=0.2, t_cruise=0.3)
    assert seg.t_acc == pytest.approx(0.2, rel=1e-12)
    assert seg.t_cruise == pytest.approx(0.3, rel=1e-10)
    assert seg.sample(seg.duration)[0] == (0.3, -0.4)


# ---------------------------------------------------------------- pick and place
@pytest.fixture(scope="module")
def path():
    return PickAndPlacePath(x0=0.12, z0=0.05, t0=0.3)


def test_thesis_peaks_per_axis(path):
    ax, az = path.a_max
    vx, vz = path.v_max
    assert rel(ax, 1.76) < 0.01 and rel(vx, 0.88) < 0.01
    assert rel(az, 2.43) < 0.01 and rel(vz, 1.21) < 0.01
    # the path limits hold: peaks are at most 3 m/s^2 and 1.5 m/s along the path
    assert math.hypot(ax, az) <= 3.0 + 1e-12 and math.hypot(vx, vz) <= 1.5 + 1e-12


def test_thesis_timing(path):
    for t_acc, t_cruise in zip(path.t_acc, path.t_cruise):
        assert rel(t_acc, 0.5) < 0.01
        assert rel(t_cruise, 0.0451) < 0.02
    assert path.duration < 3.0
    assert path.duration == pytest.approx(2 * (2 * 0.5 + THESIS_T_CRUISE_S), rel=1e-12)


def test_limits_timing_is_time_optimal():
    p = PickAndPlacePath(t_cruise_s=None)
    assert p.t_cruise[0] == pytest.approx(LEG / 1.5 - 0.5, rel=1e-12)  # 0.0441 s
    assert p.a_max == pytest.approx((3 * 0.48 / LEG, 3 * 0.66 / LEG), rel=1e-14)
    assert rel(p.a_max[0], 1.76) < 0.01 and rel(p.a_max[1], 2.43) < 0.01
    assert p.duration < PickAndPlacePath().duration


def test_too_short_cruise_rejected():
    with pytest.raises(ValueError, match="t_cruise_s"):
        PickAndPlacePath(t_cruise_s=0.01)  # needs >= 0.0441 s for 1.5 m/s


def test_end_points_and_holds(path):
    x0, z0 = 0.12, 0.05
    assert path.sample(path.t0 - 5.0) == ((x0, z0), (0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(path.sample(path.t0)[0], (x0, z0), atol=1e-9)
    np.testing.assert_allclose(path.sample(path.leg_boundaries[1])[0],
                               (x0 + 0.48, z0 + 0.66), atol=1e-9)
    np.testing.assert_allclose(path.sample(path.leg_boundaries[1])[1], (0, 0), atol=1e-9)
    end = path.sample(path.t_end)
    np.testing.assert_allclose(end[0], (x0 + 0.96, z0), atol=1e-9)
    assert end[1] == (0.0, 0.0) and end[2] == (0.0, 0.0)
    np.testing.assert_allclose(path.sample(path.t_end + 10)[0], (x0 + 0.96, z0), atol=1e-9)


def test_switch_times(path):
    t0, ta, tc = path.t0, 0.5, THESIS_T_CRUISE_S
    leg = 2 * ta + tc
    expect = [t0, t0 + ta, t0 + ta + tc, t0 + leg, t0 + leg + ta, t0 + leg + ta + tc,
              t0 + 2 * leg]
    np.testing.assert_allclose(path.switch_times, expect, atol=1e-12)
    np.testing.assert_allclose(path.leg_boundaries, (t0, t0 + leg, t0 + 2 * leg), atol=1e-12)


def test_path_derivatives_and_continuity(path):
    # vel = d pos/dt (h = 1e-5 s): error <= a_jump * h / 2 ~ 2e-5 m/s at a switch,
    # round-off ~1e-11 elsewhere; acc = d vel/dt away from switches (vel piecewise linear).
    err_v, err_a = fd_checks(path, path.t0 - 0.1, path.t_end + 0.1, path.switch_times)
    assert err_v < 5e-5
    assert err_a < 1e-6
    # continuity: left and right limits at every switch agree
    for ts in path.switch_times:
        (pl, vl, _), (pr, vr, _) = path.sample(ts - 1e-12), path.sample(ts + 1e-12)
        assert np.max(np.abs(np.subtract(pl, pr))) < 1e-9
        assert np.max(np.abs(np.subtract(vl, vr))) < 1e-9


def test_path_sample_many_matches_sample(path):
    ts = np.linspace(path.t0 - 0.2, path.t_end + 0.2, 999)
    pos, vel, acc = path.sample_many(ts)
    for arr, k in ((pos, 0), (vel, 1), (acc, 2)):
        single = np.array([path.sample(t)[k] for t in ts])
        np.testing.assert_allclose(arr, single, rtol=0, atol=1e-12)


def test_path_integrates_its_acceleration(path):
    # trapezoid rule integration of acc from rest reproduces vel and pos (dt = 1e-4 s)
    ts = np.linspace(path.t0, path.t_end, 20901)
    pos, vel, acc = path.sample_many(ts)
    dt = ts[1] - ts[0]
    v_int = np.concatenate([[[0, 0]], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * dt, axis=0)])
    assert np.max(np.abs(v_int - vel)) < 3.0 * dt  # one step of a jump at most
    assert np.max(np.abs(v_int[-1])) < 1e-9 + 3.0 * dt


# -------------------------------------------------------------------------- shake
def test_largest_acceleration_direction(path):
    u, a = largest_acceleration_direction(path)
    np.testing.assert_allclose(u, (0.48 / LEG, 0.66 / LEG), atol=1e-14)
    assert a == pytest.approx(math.hypot(*path.a_max), rel=1e-12)
    u2, a2 = largest_acceleration_direction(PickAndPlacePath(t_cruise_s=None))
    assert a2 == pytest.approx(3.0, rel=1e-14)


def test_shake_block_pattern_integrates_to_zero():
    # exact piecewise integration of +a, -a, -a, +a with blocks b: v and s back to 0
    a, b = 3.0, 0.1
    v = s = 0.0
    for ak in (a, -a, -a, a):
        s += v * b + 0.5 * ak * b * b
        v += ak * b
    assert abs(v) < 1e-15 and abs(s) < 1e-15


@pytest.fixture(scope="module")
def shake(path):
    return Shake.for_path(path, period_s=0.4, n_cycles=3)


def test_shake_zero_net_motion(shake, path):
    assert shake.start == path.start_pos
    assert shake.t_end == pytest.approx(path.t0, abs=1e-12)
    p0, v0, _ = shake.sample(shake.t0)
    assert p0 == pytest.approx(shake.start, abs=1e-15) and v0 == pytest.approx((0, 0), abs=1e-15)
    for k in range(1, shake.n_cycles + 1):  # left limit at the end of every cycle
        pos, vel, _ = shake.sample(shake.t0 + k * shake.period_s - 1e-13)
        assert np.max(np.abs(np.subtract(pos, shake.start))) < 1e-9
        assert np.max(np.abs(vel)) < 1e-9
    assert shake.sample(shake.t_end) == (shake.start, (0.0, 0.0), (0.0, 0.0))


def test_shake_peaks_and_direction(shake, path):
    u, a = largest_acceleration_direction(path)
    ts = np.linspace(shake.t0, shake.t_end, 24001)
    pos, vel, acc = shake.sample_many(ts)
    assert np.max(np.hypot(*acc.T)) == pytest.approx(a, rel=1e-12)
    assert np.max(np.hypot(*vel.T)) == pytest.approx(a * 0.1, rel=1e-3)
    d = pos - np.asarray(shake.start)
    assert np.max(np.hypot(*d.T)) == pytest.approx(a * 0.01, rel=1e-6)
    for arr in (d, vel, acc):  # all motion along u
        assert np.max(np.abs(arr[:, 0] * u[1] - arr[:, 1] * u[0])) < 1e-12
    assert np.min(d @ u) > -1e-12  # displacement in [0, a b^2] along u
    np.testing.assert_allclose(shake.sample(shake.t0 + 0.01)[2], a * u, atol=1e-12)


def test_shake_derivatives(shake):
    b = shake.block_s
    sw = shake.t0 + b * np.arange(4 * shake.n_cycles + 1)
    err_v, err_a = fd_checks(shake, shake.t0 - 0.05, shake.t_end + 0.05, sw)
    assert err_v < 5e-5 and err_a < 1e-6


def test_shake_sample_many_matches_sample(shake):
    ts = np.linspace(shake.t0 - 0.1, shake.t_end + 0.1, 613)
    pos, vel, acc = shake.sample_many(ts)
    for arr, k in ((pos, 0), (vel, 1), (acc, 2)):
        single = np.array([shake.sample(t)[k] for t in ts])
        np.testing.assert_allclose(arr, single, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs,field", [
    (dict(direction=(0.0, 0.0)), "direction"), (dict(accel=-3.0), "accel"),
    (dict(period_s=0.0), "period_s"), (dict(n_cycles=0), "n_cycles"),
    (dict(n_cycles=1.5), "n_cycles"), (dict(start=(0, math.inf)), "start"),
])
def test_shake_validation(kwargs, field):
    args = dict(start=(0, 0), direction=(1, 1), accel=3.0) | kwargs
    with pytest.raises(ValueError, match=field):
        Shake(**args)


# --------------------------------------------------------------- palm trajectory
def test_palm_trajectory_composition(shake, path):
    start = path.start_pos
    hold = Hold(start, 0.25)
    traj = PalmTrajectory.back_to_back(shake.t0 - 0.25, [hold, shake, path])
    assert traj.t_end == pytest.approx(path.t_end, abs=1e-12)
    assert traj.sample(-10.0) == (start, (0.0, 0.0), (0.0, 0.0))
    assert traj.phase_index(shake.t0 + 0.05) == 1 and traj.phase_index(path.t_end + 1) == -1
    # identical to the parts within each phase
    for t in np.linspace(shake.t0, path.t_end, 57):
        ref = shake.sample(t) if t < shake.t_end else path.sample(t)
        np.testing.assert_allclose(np.array(traj.sample(t)), np.array(ref), atol=1e-12)
    np.testing.assert_allclose(traj.sample(path.t_end + 1)[0], path.end_pos, atol=1e-12)
    sw = list(path.switch_times) + list(shake.t0 + shake.block_s * np.arange(9))
    err_v, err_a = fd_checks(traj, shake.t0 - 0.5, path.t_end + 0.5, sw, n=3001)
    assert err_v < 5e-5 and err_a < 1e-6
    ts = np.linspace(shake.t0 - 0.5, path.t_end + 0.5, 701)
    pos, vel, acc = traj.sample_many(ts)
    for arr, k in ((pos, 0), (vel, 1), (acc, 2)):
        np.testing.assert_allclose(arr, [traj.sample(t)[k] for t in ts], rtol=0, atol=1e-12)


def test_palm_trajectory_gap_holds_and_from_timed(path):
    sh = Shake.for_path(path, t0=path.t0 - 1.0)  # ends 0.2 s before the path starts
    traj = PalmTrajectory.from_timed(sh, path)
    assert traj.sample(path.t0 - 0.1) == (path.start_pos, (0.0, 0.0), (0.0, 0.0))


def test_palm_trajectory_validation(path, shake):
    with pytest.raises(ValueError, match="phases"):
        PalmTrajectory(())
    with pytest.raises(ValueError, match="before phase 0 ends"):
        PalmTrajectory(((0.0, Hold((0.12, 0.05), 1.0)), (0.5, path)))
    with pytest.raises(ValueError, match="m away"):
        PalmTrajectory(((0.0, Hold((0.0, 0.0), 1.0)), (1.0, path)))
