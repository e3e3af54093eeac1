"""The placing phases (lower, release, open, retreat) on their own: the touch-down detector and
the lowest safe palm height (sdh_control.placing) against their definitions, and the
sequencer's placing phases with synthetic measurements and a scripted controller (the style of
tests/test_sequencer.py)."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sdh_control.grasp_controller import ControllerMode, ControlOutput
from sdh_control.model import HandModel
from sdh_control.pick_path import PickAndPlacePath
from sdh_control.placing import (Stop, TouchdownDetector, approach_palm_z, fingertip_drop, lowest_palm_z,
                                 touchdown_slip_threshold, touchdown_speed)
from sdh_control.profiles import synchronised_segment
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PickSequence, Status
from tests.test_sequencer import DT, PALM, ScriptedController, meas

MODEL = HandModel()
GEOM = MODEL.geometry()


def _detector() -> TouchdownDetector:
    """The detector with the sequence's default thresholds."""
    c = SequenceConfig()
    return TouchdownDetector(c.touchdown_slip_m_s, c.touchdown_window_s, c.touchdown_hold_s, c.touchdown_rise_m,
                             c.touchdown_same_sign)


# ------------------------------------------------------------------ the detector
def _feed(det: TouchdownDetector, slip, rel_z=lambda t: -0.2, t_end=2.0, steady=lambda t: t >= 0.1):
    for k in range(int(t_end / DT)):
        t = k * DT
        if det.update(t, slip(t), rel_z(t), steady(t)):
            return t
    return None


def test_a_common_slip_step_is_detected_after_hold_s():
    """Both pads' slip steps to 5 mm/s at 1.0 s (above the 3 mm/s change): detected hold_s
    later, to one period."""
    det = _detector()
    t = _feed(det, lambda t: (0.005, 0.005) if t >= 1.0 else (0.0, 0.0))
    assert t == pytest.approx(1.0 + det.hold_s, abs=DT * 1.01) and det.detected_s == t
    assert "slid" in det.reason


@pytest.mark.parametrize("slip", [
    lambda t: (0.01, -0.01) if t >= 1.0 else (0.0, 0.0),  # the item turns: opposite COP motions cancel
    # a swing: 5 mm/s common slip, period 0.6 s -> at most 5e-3 * 2 pi / 0.6 * 10 ms = 0.52 mm/s in a window
    lambda t: (0.005 * math.sin(2 * math.pi * t / 0.6),) * 2,
    lambda t: (0.0029, 0.0029) if t >= 1.0 else (0.0, 0.0),  # a step below the threshold
    lambda t: (-0.012, 0.005) if t >= 1.0 else (0.0, 0.005),  # one pad slides alone (a hanging part tugs)
])
def test_no_touchdown_from_turning_swinging_or_small_slip(slip):
    assert _feed(_detector(), slip) is None


def test_nothing_is_detected_before_the_steady_lowering():
    """Slip steps at 0.5 s but the lowering is steady only from 1.5 s: the window refills from
    then, and a constant slip is no change."""
    det = _detector()
    assert _feed(det, lambda t: (0.02, 0.02) if t >= 0.5 else (0.0, 0.0), steady=lambda t: t >= 1.5) is None


def test_the_rise_fallback():
    """No slip; the estimate rises at 20 mm/s relative to the palm from 1.0 s: detected once
    it has risen rise_m (1 mm) above where the steady lowering began, i.e. after 50 ms."""
    det = _detector()
    t = _feed(det, lambda t: (0.0, 0.0), rel_z=lambda t: -0.2 + 0.02 * max(0.0, t - 1.0))
    assert t == pytest.approx(1.0 + det.rise_m / 0.02, abs=1.01 * DT) and "rose" in det.reason


# ------------------------------------------------------------------ the lowering's speed (eqs. P1, P2)
G = 9.81


@pytest.mark.parametrize("mass_kg", [0.01, 0.0374, 0.05, 0.1069, 0.25, 1.0])
def test_touchdown_speed_keeps_the_first_contact_within_n_weights(mass_kg):
    """Eq. P1: ``v = clip(n m g / d, v_min, v_max)`` (1e-15); between the clips the first
    contact's Kelvin-Voigt force ``d v`` is exactly n weights of the estimated mass, and below
    the clip (the fast items) less."""
    c = SequenceConfig()
    n, d, lo, hi = c.lower_impact_weights, c.lower_damping_n_s_per_m, c.lower_speed_min_m_s, c.lower_speed_m_s
    v = touchdown_speed(mass_kg, G, n, d, lo, hi)
    assert v == pytest.approx(min(max(n * mass_kg * G / d, lo), hi), rel=1e-15)
    assert lo <= v <= hi
    if lo < v < hi:
        assert d * v == pytest.approx(n * mass_kg * G, rel=1e-12)
    elif v == hi:
        assert d * v <= n * mass_kg * G
    # the lightest inventory ball's estimate at the end of its transport (0.0374 kg,
    # docs/results.md) on its true contact (67.8 N s/m): within the 2-weight target of its 0.05 kg
    if mass_kg == 0.0374:
        assert 67.8 * v <= 2.0 * 0.05 * G


def test_touchdown_speed_refuses_bad_input():
    with pytest.raises(ValueError, match="mass_kg"):
        touchdown_speed(0.0, G, 2.0, 136.0, 0.005, 0.02)
    with pytest.raises(ValueError, match="damping_n_s_per_m"):
        touchdown_speed(0.1, G, 2.0, math.nan, 0.005, 0.02)
    with pytest.raises(ValueError, match="must not exceed"):
        touchdown_speed(0.1, G, 2.0, 136.0, 0.03, 0.02)
    with pytest.raises(ValueError, match="lower_speed_min_m_s"):
        SequenceConfig(lower_speed_min_m_s=0.03)


def test_touchdown_slip_threshold_is_proportional_to_the_speed():
    """Eq. P2: exactly ``s_max`` at the fastest lowering (the placing of every item lowered at
    it is unchanged), ``s_max v / v_max`` below (1e-15)."""
    assert touchdown_slip_threshold(0.003, 0.02, 0.02) == 0.003
    assert touchdown_slip_threshold(0.003, 0.0054, 0.02) == pytest.approx(0.003 * 0.0054 / 0.02, rel=1e-15)


def test_the_stop_decelerates_to_rest_at_the_lowering_acceleration():
    """Eq. P4: from 20 mm/s down at 0.5 m/s^2 the palm stops after v / a = 40 ms and
    v^2 / (2 a) = 0.4 mm, the set-point p0 + v tau - a u tau^2 / 2 on the way, at rest after
    (1e-15)."""
    stop = Stop((0.96, 0.4), (0.0, -0.02), 0.5)
    assert stop.duration == pytest.approx(0.04, abs=1e-15)
    assert stop.end_pos == pytest.approx((0.96, 0.4 - 0.02 ** 2 / (2 * 0.5)), abs=1e-15)
    (x, z), (vx, vz), (ax, az) = stop.sample_local(0.01)
    assert (x, z) == pytest.approx((0.96, 0.4 - 0.02 * 0.01 + 0.5 * 0.5 * 0.01 ** 2), abs=1e-15)
    assert (vx, vz) == pytest.approx((0.0, -0.02 + 0.5 * 0.01), abs=1e-15) and (ax, az) == (0.0, 0.5)
    assert stop.sample_local(0.5) == (stop.end_pos, (0.0, 0.0), (0.0, 0.0))
    pos, vel, acc = stop.sample_many_local(np.array([0.0, 0.01, 0.5]))
    assert pos.shape == (3, 2) and tuple(vel[1]) == (vx, vz) and tuple(acc[2]) == (0.0, 0.0)
    with pytest.raises(ValueError, match="decel_m_s2"):
        Stop((0.0, 0.0), (0.0, -0.02), 0.0)


def test_the_same_sign_rule_refuses_a_turning_item():
    """With ``same_sign`` the rates must share their sign, not only their changes: the
    simplified net's recorded case (-16.2 and +1.2 mm/s, both falling by more than 3 mm/s in
    10 ms) is not a touch-down; a common slide is (detected hold_s after it, as without)."""
    c = SequenceConfig()
    det = TouchdownDetector(c.touchdown_slip_m_s, c.touchdown_window_s, c.touchdown_hold_s, c.touchdown_rise_m, True)
    turning = lambda t: (-0.0162, 0.0012) if t >= 1.0 else (-0.0107, 0.0056)  # noqa: E731
    assert _feed(det, turning) is None
    assert _feed(_detector(), turning) == pytest.approx(1.0 + c.touchdown_hold_s, abs=1.01 * DT)  # the default takes it
    det = TouchdownDetector(c.touchdown_slip_m_s, c.touchdown_window_s, c.touchdown_hold_s, c.touchdown_rise_m, True)
    assert _feed(det, lambda t: (0.005, 0.005) if t >= 1.0 else (0.0, 0.0)) == pytest.approx(1.0 + c.touchdown_hold_s,
                                                                                              abs=1.01 * DT)


# ------------------------------------------------------------------ the lowest palm height
@pytest.mark.parametrize("q", [(0.3, -0.3, 0.3, -0.3), (0.2, -0.1, 0.35, -0.5), (0.0, 0.0, 0.1, 0.2)])
def test_fingertip_drop_against_the_model(q):
    """The pad face's end at the fingertip (the distal pad frame moved along its y axis to the
    phalanx end) lies within the computed drop, and no more than 2 e sin below it (the other
    corner); with the distal phalanges vertical the drop is b + c cos(theta) + l2."""
    qv = np.array([0.0, 0.5, *q])
    MODEL.update(qv)
    drop = fingertip_drop(GEOM, np.array(q))
    for f, (j, pad) in enumerate(((0, "f1_distal_pad"), (2, "f2_distal_pad"))):
        m = MODEL.placement(pad)
        tip = m.translation + (GEOM.l2 - GEOM.distal_pad_start) * m.rotation[:, 1]
        below = 0.5 - tip[2]
        slack = 2 * GEOM.e * abs(math.sin(q[j] + q[j + 1]))
        assert below <= drop + 1e-9
        assert below >= fingertip_drop(GEOM, np.array(q[j:j + 2] * 2)) - slack - 1e-9
    th = 0.3
    assert fingertip_drop(GEOM, np.array([th, -th, th, -th])) == pytest.approx(GEOM.b + GEOM.c * math.cos(th) + GEOM.l2, abs=1e-12)
    assert lowest_palm_z(GEOM, np.array(q), 0.1, 0.002) == pytest.approx(0.102 + drop, abs=1e-12)


# ------------------------------------------------------------------ the placing phases
class PlacingController(ScriptedController):
    """The scripted controller with the placing modes; ``place_slip(t)`` the two fingers'
    filtered slip while placing."""

    def __init__(self, place_slip=lambda t: (0.0, 0.0), mass_kg: float = 0.25, estimate=None) -> None:
        super().__init__()
        self.model = MODEL
        self.fn_ref_n = 4.0
        self.place_slip = place_slip
        self.mass = SimpleNamespace(mass_kg=mass_kg)  # the online mass estimate the lowering's speed follows
        self.estimate = estimate  # the object estimate the grasping ticks report (None: ScriptedController's)

    def grasp(self, m, setpoint, mode, *, ramp, probing, external_position):
        out = super().grasp(m, setpoint, mode, ramp=ramp, probing=probing, external_position=external_position)
        return out if self.estimate is None else dataclasses.replace(out, estimate=self.estimate)

    def place(self, m, setpoint, fn_ref_n):
        self.calls.append((ControllerMode.PLACE, m.time_s, fn_ref_n, setpoint))
        return ControlOutput(np.zeros(4), fn_ref_n, (0.0, 0.0), self.place_slip(m.time_s), 0.25, None, None, math.nan, False)

    def open(self, m, speed_rad_s, opening_rad):
        self.calls.append((ControllerMode.OPEN, m.time_s, speed_rad_s, opening_rad))
        return self._out(m.time_s)


def run_place(cfg: SequenceConfig, ctl: PlacingController, touch=lambda t: (t >= 0.25, t >= 0.25), t_max=12.0):
    seq = PickSequence(ctl, PALM, cfg)
    ticks, times = [], []
    for k in range(int(t_max / DT)):
        t = k * DT
        tick = seq.step(meas(t, touch(t)))
        ticks.append(tick)
        times.append(t)
        if tick.status is not Status.RUNNING:
            break
    return seq, ticks, np.array(times)


T_TOUCH = 5.0  # the synthetic touch-down: a common slip of 5 mm/s from then on


@pytest.fixture(scope="module")
def placed_run():
    ctl = PlacingController(place_slip=lambda t: (0.005, 0.005) if t >= T_TOUCH else (0.0, 0.0))
    seq, ticks, times = run_place(SequenceConfig(), ctl)
    return seq, ticks, times


def test_placing_phases_in_order(placed_run):
    seq, ticks, times = placed_run
    cfg, st = SequenceConfig(), seq.phase_starts
    assert ticks[-1].status is Status.DONE
    order = [p.value for p in dict.fromkeys(t.phase for t in ticks)]
    assert order == ["settle", "close", "squeeze", "load", "transport", "steady", "lower", "release", "open", "retreat"]
    assert list(st) == order and list(st.values()) == sorted(st.values())
    assert st["steady"] - st["transport"] == pytest.approx(PickAndPlacePath().duration, abs=DT)
    # the synthetic pads feel no sway: the steady stage is its window's wait, the palm still
    assert st["lower"] - st["steady"] == pytest.approx(cfg.sway_window_s, abs=1.01 * DT)
    assert seq.sway.travel_m == 0.0 and seq.sway.peak_ratio == 0.0 and not seq.sway.timed_out
    assert seq.touchdown.detected_s == pytest.approx(T_TOUCH + cfg.touchdown_hold_s, abs=1.01 * DT)
    assert st["release"] == seq.touchdown.detected_s
    assert st["open"] - st["release"] == pytest.approx(cfg.release_s, abs=DT)
    assert st["retreat"] - st["open"] == pytest.approx(cfg.open_rad / cfg.open_speed_rad_s, abs=1.5 * DT)
    stop = ticks[int(np.searchsorted(times, st["release"])) + 1].setpoint[0]
    up = synchronised_segment(stop, (stop[0], stop[1] + cfg.retreat_m), a_path=cfg.lower_accel_m_s2,
                              v_path=cfg.retreat_speed_m_s)
    assert times[-1] - st["retreat"] == pytest.approx(up.duration, abs=DT)


def test_placing_setpoints_and_controller_calls(placed_run):
    seq, ticks, times = placed_run
    cfg, st = SequenceConfig(), seq.phase_starts
    end = PickAndPlacePath(x0=PALM[0], z0=PALM[1] + cfg.load_lift_m).end_pos
    down = synchronised_segment(end, (end[0], lowest_palm_z(GEOM, meas(0).q[2:], 0.0, cfg.place_clearance_m)),
                                a_path=cfg.lower_accel_m_s2, v_path=cfg.lower_speed_m_s)
    t_down = times[np.searchsorted(times, st["lower"], side="right")]  # the tick after the steady stage ends
    felt = None
    for tick, t in zip(ticks, times):
        if st["steady"] <= t < t_down:
            assert tick.setpoint == (end, (0.0, 0.0), (0.0, 0.0))  # no sway: the palm stands still
        elif t_down <= t <= st["release"]:
            np.testing.assert_allclose(np.array(tick.setpoint), np.array(down.sample_local(t - t_down)), atol=1e-12)
            felt = tick.setpoint
    # from the touch-down the palm decelerates at lower_accel_m_s2 (eq. P4) to rest, then stays
    v = -felt[1][1]
    assert v == pytest.approx(cfg.lower_speed_m_s, rel=1e-12)
    stop = (felt[0][0], felt[0][1] - v * v / (2 * cfg.lower_accel_m_s2))
    for tick, t in zip(ticks, times):
        tau = t - st["release"]
        if 0.0 < tau < v / cfg.lower_accel_m_s2:
            assert tick.setpoint[1][1] == pytest.approx(-(v - cfg.lower_accel_m_s2 * tau), abs=1e-12)
            assert tick.setpoint[2][1] == pytest.approx(cfg.lower_accel_m_s2, abs=1e-12)
        elif st["release"] + v / cfg.lower_accel_m_s2 <= t < st["retreat"]:
            assert tick.setpoint[0] == pytest.approx(stop, abs=1e-12) and tick.setpoint[1:] == ((0.0, 0.0), (0.0, 0.0))
    assert stop[1] < end[1] - 0.01 and ticks[-1].setpoint[0] == pytest.approx((stop[0], stop[1] + cfg.retreat_m), abs=1e-12)
    calls = seq.controller.calls
    place = [c for c in calls if c[0] is ControllerMode.PLACE]
    opens = [c for c in calls if c[0] is ControllerMode.OPEN]
    # a phase started on a tick shows from the next one (as the squeeze does)
    assert [c[1] for c in place] == [t for t in times if st["steady"] <= t <= st["open"]]
    assert [c[1] for c in opens] == [t for t in times[:-1] if t > st["open"]]
    for c in place:  # the transport's reference while lowering, then a linear ramp to zero
        expect = 4.0 if c[1] <= st["release"] else 4.0 * max(0.0, 1.0 - (c[1] - st["release"]) / cfg.release_s)
        assert c[2] == pytest.approx(expect, abs=1e-12)
    assert all(c[2:] == (cfg.open_speed_rad_s, cfg.open_rad) for c in opens)


@pytest.mark.parametrize("mass_kg", [0.25, 0.04])
def test_the_lowering_speed_follows_the_mass_estimate(mass_kg):
    """With the controller's mass estimate at 0.04 kg the palm lowers at eq. P1's speed
    (2 x 0.04 g / 136 = 5.8 mm/s) and a touch-down whose slip step is scaled with it (eq. P2:
    5 mm/s x v / v_max) is felt hold_s after it starts; at 0.25 kg the speed is the fastest,
    lower_speed_m_s, exactly (the other items' placing is unchanged)."""
    cfg = SequenceConfig()
    v = touchdown_speed(mass_kg, -MODEL.gravity_world[2], cfg.lower_impact_weights, cfg.lower_damping_n_s_per_m,
                        cfg.lower_speed_min_m_s, cfg.lower_speed_m_s)
    assert (v == cfg.lower_speed_m_s) is (mass_kg == 0.25)
    step = 0.005 * v / cfg.lower_speed_m_s
    ctl = PlacingController(place_slip=lambda t: (step, step) if t >= T_TOUCH else (0.0, 0.0), mass_kg=mass_kg)
    seq, ticks, times = run_place(cfg, ctl)
    assert seq.lower_speed_m_s == v and seq.touchdown.slip_m_s == pytest.approx(cfg.touchdown_slip_m_s * v / cfg.lower_speed_m_s)
    assert seq.touchdown.detected_s == pytest.approx(T_TOUCH + cfg.touchdown_hold_s, abs=1.01 * DT)
    st = seq.phase_starts
    cruise = [tk.setpoint[1][1] for tk, t in zip(ticks, times) if st["lower"] < t < st["release"] and tk.setpoint[2][1] == 0.0]
    assert cruise and all(vz == pytest.approx(-v, rel=1e-9) for vz in cruise)


def test_approach_palm_z():
    """Eq. P3: the palm height at which the estimated bottom stands the clearance above the
    floor, exactly the palm's offset from that bottom (1e-15)."""
    assert approach_palm_z(0.47, 0.06, 0.01, 0.005) == pytest.approx(0.47 - (0.06 - 0.01 - 0.005), abs=1e-15)
    assert approach_palm_z(0.3, 0.1, 0.0, 0.0) - 0.3 == pytest.approx(-0.1, abs=1e-15)
    with pytest.raises(ValueError, match="clearance_m"):
        approach_palm_z(0.3, 0.1, 0.0, -0.001)


def test_two_stage_lowering_for_a_light_estimate():
    """Mass estimate 0.04 kg and an estimated gripped part whose bottom is 10 mm above the
    floor as the lowering begins: the palm goes down 5 mm (to eq. P3's height, the bottom
    lower_approach_clearance_m above the floor) at lower_speed_m_s, stops there, then goes on
    at eq. P1's speed; the touch-down, a slip step scaled with that speed (below the fast
    stage's 3 mm/s), is felt hold_s after it starts (the detector's step is eq. P2's in the
    slow stage)."""
    cfg = SequenceConfig()
    v = touchdown_speed(0.04, -MODEL.gravity_world[2], cfg.lower_impact_weights, cfg.lower_damping_n_s_per_m,
                        cfg.lower_speed_min_m_s, cfg.lower_speed_m_s)
    step = 0.005 * v / cfg.lower_speed_m_s
    assert step < cfg.touchdown_slip_m_s
    est = SimpleNamespace(valid=True, pose=np.array([0.9, 0.06, 0.0]), radius_m=0.05)  # bottom 0.01 m
    ctl = PlacingController(place_slip=lambda t: (step, step) if t >= T_TOUCH else (0.0, 0.0), mass_kg=0.04, estimate=est)
    seq, ticks, times = run_place(cfg, ctl)
    st = seq.phase_starts
    end = PickAndPlacePath(x0=PALM[0], z0=PALM[1] + cfg.load_lift_m).end_pos
    z_slow = approach_palm_z(end[1], 0.01, cfg.place_floor_z_m, cfg.lower_approach_clearance_m)
    assert z_slow == pytest.approx(end[1] - 0.005, abs=1e-12)
    lowering = [(tk.setpoint, t) for tk, t in zip(ticks, times) if st["lower"] <= t <= st["release"]]
    cruise = sorted({round(sp[1][1], 12) for sp, _ in lowering if sp[2][1] == 0.0 and sp[1][1] < 0.0})
    assert cruise == [round(-cfg.lower_speed_m_s, 12), round(-v, 12)]
    fast_end = max(t for sp, t in lowering if sp[1][1] == pytest.approx(-cfg.lower_speed_m_s, abs=1e-12))
    stop = [sp for sp, t in lowering if t > fast_end and sp[1][1] == 0.0]
    assert stop and stop[0][0][1] == pytest.approx(z_slow, abs=1e-12)
    assert seq.touchdown.slip_m_s == pytest.approx(cfg.touchdown_slip_m_s * v / cfg.lower_speed_m_s, rel=1e-15)
    assert seq.touchdown.detected_s == pytest.approx(T_TOUCH + cfg.touchdown_hold_s, abs=1.01 * DT)


def test_no_loss_check_once_released():
    """The pads feel nothing from the middle of the release on: the placing still ends DONE."""
    ctl = PlacingController(place_slip=lambda t: (0.005, 0.005) if t >= T_TOUCH else (0.0, 0.0))
    t_gone = T_TOUCH + 0.1
    seq, ticks, _ = run_place(SequenceConfig(), ctl, touch=lambda t: (0.25 <= t < t_gone,) * 2)
    assert ticks[-1].status is Status.DONE and seq.phase_starts["release"] < t_gone


def test_no_touchdown_stops_at_the_lowest_safe_height():
    """No slip, no estimate: the palm goes down to where the fingertips are place_clearance_m
    above the floor and the pick ends there, still holding the item (NOT_PLACED)."""
    cfg = SequenceConfig()
    seq, ticks, times = run_place(cfg, PlacingController())
    last = ticks[-1]
    assert last.status is Status.NOT_PLACED and seq.status is Status.NOT_PLACED
    z_low = lowest_palm_z(GEOM, meas(0).q[2:], cfg.place_floor_z_m, cfg.place_clearance_m)
    end = PickAndPlacePath(x0=PALM[0], z0=PALM[1] + cfg.load_lift_m).end_pos
    down = synchronised_segment(end, (end[0], z_low), a_path=cfg.lower_accel_m_s2, v_path=cfg.lower_speed_m_s)
    t_down = times[np.searchsorted(times, seq.phase_starts["lower"], side="right")]  # the tick after the steady stage
    assert times[-1] - t_down == pytest.approx(down.duration, abs=DT)
    assert last.setpoint[0][1] == pytest.approx(z_low, abs=1e-12) and "lowest safe palm height" in last.reason
    assert "release" not in seq.phase_starts and seq.touchdown.detected_s is None
    # the tip then stands place_clearance_m above the floor
    assert z_low - fingertip_drop(GEOM, meas(0).q[2:]) == pytest.approx(cfg.place_clearance_m, abs=1e-12)


def test_placing_off_keeps_the_hold():
    seq, ticks, _ = run_place(SequenceConfig(place=False), PlacingController())
    assert ticks[-1].status is Status.DONE and list(seq.phase_starts)[-1] == "hold"
    assert not any(c[0] in (ControllerMode.PLACE, ControllerMode.OPEN) for c in seq.controller.calls)


# ------------------------------------------------------------------ the simulator (slow)
def test_no_place_flag_and_sweep_name():
    """``--no-place`` and the flat name ``place`` (sweep files) switch placing off."""
    from sim.config.run_config import PARAMETERS, resolve
    from sim.pick import build_parser, config_of

    assert PARAMETERS["place"] == "bool"
    assert config_of().sequence.place is True and config_of(place=False).sequence.place is False
    assert resolve({"place": False}).sequence.place is False
    assert build_parser().parse_args(["--no-place"]).no_place is True


@pytest.mark.slow
@pytest.mark.parametrize("product", ["nominal_ball", "lightest_ball", pytest.param("pendulum", marks=pytest.mark.xfail(
    strict=True, reason="the third change of 2026-12-18: the pendulum's touch-down is felt 59.5 ms after its "
                        "hanging ball lands (30 ms allowed; 5 ms with the sliding slip in the placing, which "
                        "delays the balls' to 51-231 ms): docs/results.md"))])
def test_placing_in_the_simulator(product):
    """The pick placed on the place box floor: the touch-down felt within 30 ms of the first
    true contact, the item's lowest point falls at most 5 mm after the release, and for the
    ball the floor's peak force stays within twice its weight and the item ends at rest in
    the box, free of the fingers (the 50 g ball too: it is lowered at eq. P1's speed of its
    mass estimate, docs/results.md). The pendulum's swing is damped by the steady stage
    first, so its hanging ball too lands within twice the item's weight (6.3 weights without
    it); its gripped ball then topples off its landed partner once released (docs/results.md,
    "Placing"): its rest is not asserted."""
    from sim.analysis.metrics import run_metrics
    from sim.analysis.placing import PLACE_KEYS
    from sim.pick import run

    m = run_metrics(run(product=product))
    assert set(PLACE_KEYS) <= set(m) and m["held"]
    assert m["touchdown_true_s"] is not None and 0.0 <= m["touchdown_delay_s"] <= 0.030
    assert 0.0 <= m["release_drop_m"] <= 0.005
    # the reference is held, then ramped down, and the palm's stop is a ramp (eq. P4): no peak
    assert m["place_grip_peak_n"] <= 1.15 * m["fn_measured_peak_n"]
    assert m["place_impact_ratio"] <= 2.0
    if product != "pendulum":
        assert m["placed"] is True and m["place_reason"] is None
    m_off = run_metrics(run(product=product, place=False))
    assert m_off["placed"] is None and all(m_off[k] is None for k in PLACE_KEYS)
    assert m_off["phases"]["hold"] > 0


@pytest.mark.parametrize("window, creep_detected", [(None, True), (0.25, False)])
def test_the_rise_within_a_window_tells_the_floor_from_the_grasp_s_creep(window, creep_detected):
    """A grasp creeping up the palm at 1.6 mm/s (measured on the 0.5 kg ball) passes 1 mm in
    0.63 s of a lowering: a touch-down by the rise since the start, not within 0.25 s (0.4 mm);
    the floor stopping the item while the palm lowers at the slowest 5 mm/s is found within the
    window either way, 1 mm after it began (to 2.5 0.5 ms ticks: the first steady sample is the reference, and the rise must pass 1 mm)."""
    c = SequenceConfig()

    def detector():
        return TouchdownDetector(c.touchdown_slip_m_s, c.touchdown_window_s, c.touchdown_hold_s, c.touchdown_rise_m,
                                 False, rise_window_s=window)

    dt, creep = 5e-4, detector()
    assert creep.update(0.0, (0.0, 0.0), 0.0, False) is False
    hits = [creep.update(k * dt, (0.0, 0.0), 0.0016 * k * dt, True) for k in range(1, 1400)]
    assert any(hits) is creep_detected
    floor = detector()
    floor.update(0.0, (0.0, 0.0), 0.0, False)
    t_hit = next(k * dt for k in range(1, 2000) if floor.update(k * dt, (0.0, 0.0), 0.005 * k * dt, True))
    assert t_hit == pytest.approx(c.touchdown_rise_m / 0.005, abs=2.5 * dt) and floor.reason == "the item rose relative to the palm"
    assert SequenceConfig().touchdown_rise_window_s == 0.25
    with pytest.raises(ValueError, match="rise_window_s"):
        TouchdownDetector(0.003, 0.01, 0.002, 0.001, False, rise_window_s=0.0)
