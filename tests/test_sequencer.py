"""The pick sequence (sdh_control.sequencer) on its own: synthetic measurements and a scripted
controller, so every phase rule is checked against its definition in SequenceConfig. These run
without placing (``place=False``: the pick ends with the hold); the placing phases:
tests/test_placing.py.

The scripted controller reports both pads touching when the measurement says so, and a
filtered slip chosen by the test; the sequence's decisions (phase starts, tugs, loss, close
timeout, set-points, the arguments it passes to the controller) are compared with what the
parameters prescribe, to one control period where a start falls between ticks.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sdh_control.grasp_controller import ControllerMode, ControlOutput
from sdh_control.grasp_pose import grasp_pose
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel
from sdh_control.pick_path import PickAndPlacePath, Shake
from sdh_control.profiles import synchronised_segment
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PHASES, Phase, PickSequence, Status
from sdh_control.tactile import PadReading

DT = 0.001
PALM = (0.0, 0.3)
ON, OFF = PadReading(1.0, (0.02, 0.0), True), PadReading(0.0, (0.0, 0.0), False)


def meas(t: float, touch: tuple[bool, bool] = (True, True)) -> Measurement:
    pads = (OFF, ON if touch[0] else OFF, OFF, ON if touch[1] else OFF)
    return Measurement(t, np.array([PALM[0], PALM[1], 0.1, -0.1, 0.1, -0.1]), np.zeros(6), pads)


class ScriptedController:
    """Stands in for GraspController: records its calls; ``slip(t)`` is each finger's filtered
    slip [m/s]; ``grasps`` says whether start_grasp succeeds."""

    def __init__(self, slip=lambda t: 0.0, grasps: bool = True) -> None:
        self.config = SimpleNamespace(dt_s=DT, squeeze_reclose=True)
        self.slip, self.grasps = slip, grasps
        self.calls: list[tuple] = []

    def _out(self, t: float) -> ControlOutput:
        s = self.slip(t)
        return ControlOutput(np.full(4, t), 1.0, (0.0, 0.0), (s, -s), 0.25, None, None, math.nan, False)

    def hold_open(self, m):
        self.calls.append((ControllerMode.HOLD_OPEN, m.time_s))
        return self._out(m.time_s)

    def close(self, m):
        self.calls.append((ControllerMode.CLOSE, m.time_s))
        return self._out(m.time_s), m.finger_in_contact(1) and m.finger_in_contact(2)

    def start_grasp(self, m):
        return self.grasps

    def grasp(self, m, setpoint, mode, *, ramp, probing, external_position):
        self.calls.append((mode, m.time_s, ramp, probing, external_position))
        return self._out(m.time_s)


def run(cfg: SequenceConfig, ctl=None, touch=lambda t: (t >= 0.25, t >= 0.25), t_max: float = 10.0, **step_kw):
    """Ticks until the sequence ends; returns the sequence, its ticks and their times."""
    ctl = ScriptedController() if ctl is None else ctl
    seq = PickSequence(ctl, PALM, cfg)
    ticks, times = [], []
    for k in range(int(t_max / DT)):
        t = k * DT
        tick = seq.step(meas(t, touch(t)), **step_kw)
        ticks.append(tick)
        times.append(t)
        if tick.status is not Status.RUNNING:
            break
    return seq, ticks, np.array(times)


@pytest.fixture(scope="module")
def default_run():
    return run(SequenceConfig(place=False))


def test_phases_in_order_with_their_durations(default_run):
    seq, ticks, times = default_run
    cfg = SequenceConfig(place=False)
    assert ticks[-1].status is Status.DONE and ticks[-1].output is None and seq.phase is Phase.HOLD
    order = [p.value for p in dict.fromkeys(t.phase for t in ticks)]
    assert order == ["settle", "close", "squeeze", "load", "transport", "hold"]
    assert list(PHASES) == [p.value for p in Phase]
    st = seq.phase_starts
    assert list(st) == order and list(st.values()) == sorted(st.values())
    assert st["close"] == pytest.approx(cfg.settle_s, abs=DT)
    assert st["squeeze"] == pytest.approx(0.25, abs=DT)  # both pads touch from 0.25 s
    assert cfg.squeeze_s <= st["load"] - st["squeeze"] < cfg.squeeze_s + DT
    # no slip: one tug (the first always runs), then the lift and the pause at its top
    lift = synchronised_segment(PALM, (PALM[0], PALM[1] + cfg.load_lift_m), a_path=0.5, v_path=cfg.load_speed_m_s)
    assert seq.tugs == 1
    tug_end = st["load"] + cfg.load_tug_period_s
    assert st["transport"] - tug_end == pytest.approx(lift.duration + cfg.load_hold_s, abs=DT)
    assert st["hold"] - st["transport"] == pytest.approx(PickAndPlacePath().duration, abs=1e-12)
    assert times[-1] - st["hold"] == pytest.approx(cfg.hold_s, abs=DT)
    # each tick's phase is the latest one started at its time (a start between ticks shows on
    # the first tick at or after it; the squeeze from the tick after the pads touch)
    for tick, t in zip(ticks, times):
        started = [p for p, s in st.items() if s <= t and not (p == "squeeze" and s == t)]
        assert tick.phase.value == started[-1]


def test_modes_and_controller_arguments(default_run):
    seq, ticks, times = default_run
    cfg, st = SequenceConfig(place=False), seq.phase_starts
    mode = {"settle": ControllerMode.HOLD_OPEN, "close": ControllerMode.CLOSE, "squeeze": ControllerMode.SQUEEZE,
            "load": ControllerMode.LOAD, "transport": ControllerMode.MOVE, "hold": ControllerMode.MOVE}
    assert all(t.mode is mode[t.phase.value] for t in ticks)
    calls = seq.controller.calls
    assert [c[0] for c in calls] == [t.mode for t in ticks[:-1]]  # once per tick, not at the end
    lift_end = st["load"] + cfg.load_tug_period_s + synchronised_segment(
        PALM, (PALM[0], PALM[1] + cfg.load_lift_m), a_path=0.5, v_path=cfg.load_speed_m_s).duration
    for c in calls:
        if c[0] is ControllerMode.SQUEEZE:
            assert c[2] == pytest.approx((c[1] - st["squeeze"]) / (0.5 * cfg.squeeze_s), abs=1e-12)
        if len(c) > 2:
            # probing while the palm lifts (during the tugs too), never after the lift
            assert c[3] == (st["load"] <= c[1] < lift_end + DT / 2)
            assert c[4] is None


def test_setpoints_equal_the_trajectory(default_run):
    seq, ticks, times = default_run
    cfg, st = SequenceConfig(place=False), seq.phase_starts
    tug = Shake(PALM, (0.0, 1.0), cfg.load_tug_accel_m_s2, cfg.load_tug_period_s, 1, st["load"])
    path = PickAndPlacePath(x0=PALM[0], z0=PALM[1] + cfg.load_lift_m, t0=st["transport"])
    n = {"rest": 0, "tug": 0, "path": 0}
    for tick, t in zip(ticks, times):
        if t < st["load"]:
            assert tick.setpoint == (PALM, (0.0, 0.0), (0.0, 0.0))
            n["rest"] += 1
        elif t < st["load"] + cfg.load_tug_period_s - DT / 2:
            np.testing.assert_allclose(np.array(tick.setpoint), np.array(tug.sample(t)), rtol=0, atol=1e-12)
            n["tug"] += 1
        elif st["transport"] <= t < st["hold"]:
            np.testing.assert_allclose(np.array(tick.setpoint), np.array(path.sample(t)), rtol=0, atol=1e-12)
            n["path"] += 1
    assert min(n.values()) > 100
    # the tug and the path end where they started / at the place box, at rest
    assert ticks[-1].setpoint[0] == pytest.approx(path.end_pos, abs=1e-12)


@pytest.mark.parametrize("slip, sliding_tugs, tugs", [
    (0.02, 99, 6),    # 0.02 m/s x 0.4 s = 8 mm > 2 mm each tug: tug again, at most load_tugs
    (0.004, 99, 1),   # 1.6 mm < 2 mm: the item followed the first tug
    (0.02, 2, 3),     # slid during the first two tugs only: a third one, then the lift
])
def test_tug_repeat_rule(slip, sliding_tugs, tugs):
    cfg = SequenceConfig(place=False)
    load_at = 0.25 + cfg.squeeze_s  # squeeze from the touch at 0.25 s
    period = cfg.load_tug_period_s
    ctl = ScriptedController(slip=lambda t: slip if t < load_at + sliding_tugs * period - 0.01 else 0.0)
    seq, ticks, times = run(cfg, ctl)
    assert seq.tugs == tugs and ticks[-1].status is Status.DONE
    lift = synchronised_segment(PALM, (PALM[0], PALM[1] + cfg.load_lift_m), a_path=0.5, v_path=cfg.load_speed_m_s)
    st = seq.phase_starts
    assert st["transport"] - st["load"] == pytest.approx(tugs * period + lift.duration + cfg.load_hold_s, abs=2 * DT)
    # every tug returns the palm to its start: the set-point between tugs is the start at rest
    for k in range(1, tugs):
        i = int(np.searchsorted(times, st["load"] + k * period - DT / 2))
        assert ticks[i].setpoint[0] == pytest.approx(PALM, abs=1e-9)


def test_no_load_phase_and_excitation():
    seq, ticks, _ = run(SequenceConfig(place=False, load_phase=False, excite=True))
    st = seq.phase_starts
    assert list(st) == ["settle", "close", "squeeze", "excite", "transport", "hold"] and seq.tugs == 0
    assert st["transport"] - st["excite"] == pytest.approx(0.8, abs=1e-12)  # 2 cycles of 0.4 s
    assert not any(c[3] for c in seq.controller.calls if len(c) > 2)  # no probing without the lift
    seq, _, _ = run(SequenceConfig(place=False, load_tugs=0))
    assert list(seq.phase_starts) == ["settle", "close", "squeeze", "load", "transport", "hold"] and seq.tugs == 0


@pytest.mark.parametrize("gap_s, lost", [(0.015, False), (0.03, True)])
def test_loss_window(gap_s, lost):
    """Finger 2's pads feel nothing from 1.0 s for ``gap_s``: lost once that lasts
    loss_window_s (20 ms), reported with the time the contact went."""
    cfg = SequenceConfig(place=False)

    def touch(t):
        return (t >= 0.25, t >= 0.25 and not (1.0 <= t < 1.0 + gap_s))

    seq, ticks, times = run(cfg, touch=touch)
    if not lost:
        assert ticks[-1].status is Status.DONE
        return
    assert ticks[-1].status is Status.LOST and seq.status is Status.LOST
    assert ticks[-1].lost_at_s == pytest.approx(1.0, abs=DT)
    assert times[-1] - ticks[-1].lost_at_s == pytest.approx(cfg.loss_window_s, abs=DT)
    assert ticks[-1].output is not None and "lost contact" in ticks[-1].reason
    with pytest.raises(RuntimeError, match="ended"):
        seq.step(meas(times[-1] + DT))


@pytest.mark.parametrize("reclose", [True, False])
def test_a_touch_that_fades_in_the_squeeze_is_no_loss_with_reclosing(reclose):
    """Finger 2 feels nothing for 50 ms (2.5 loss windows) early in the squeeze: with the
    controller's ``squeeze_reclose`` the item still sits on the floor while the fingers close
    on, and the pick goes on (DONE); without it that is a loss, as in any grasped phase."""
    _, ticks, times = run(SequenceConfig(place=False))
    t_sq = next(t for t, k in zip(times, ticks) if k.phase is Phase.SQUEEZE)
    ctl = ScriptedController()
    ctl.config.squeeze_reclose = reclose
    gap = (t_sq + 0.05, t_sq + 0.1)
    _, ticks, _ = run(SequenceConfig(place=False), ctl, touch=lambda t: (t >= 0.25, t >= 0.25 and not gap[0] <= t < gap[1]))
    assert ticks[-1].status is (Status.DONE if reclose else Status.LOST)


def test_no_loss_check_before_the_squeeze():
    """The hand is open and closing without contact for 0.15 s: no loss."""
    seq, ticks, _ = run(SequenceConfig(place=False), touch=lambda t: (t >= 0.25, t >= 0.25))
    assert ticks[-1].status is Status.DONE


@pytest.mark.parametrize("grasps", [True, False])
def test_close_timeout(grasps):
    """Never both pads (or no valid grasp): the pick ends once the close has lasted longer
    than close_timeout_s."""
    cfg = SequenceConfig(place=False, close_timeout_s=0.5)
    touch = (lambda t: (True, False)) if grasps else (lambda t: (True, True))
    seq, ticks, times = run(cfg, ScriptedController(grasps=grasps), touch=touch)
    assert ticks[-1].status is Status.NO_GRASP and ticks[-1].phase is Phase.CLOSE
    t_close = seq.phase_starts["close"]
    assert ticks[-1].lost_at_s == times[-1]
    assert cfg.close_timeout_s < times[-1] - t_close <= cfg.close_timeout_s + DT
    assert "without feeling" in ticks[-1].reason


def test_external_position_reaches_the_controller():
    seq = PickSequence(ScriptedController(), PALM, SequenceConfig(place=False, settle_s=0.001))
    for k in range(3):
        seq.step(meas(k * DT))  # settle, close (both touch), squeeze
    seq.step(meas(3 * DT), external_position=(0.01, 0.2))
    assert seq.controller.calls[-1][0] is ControllerMode.SQUEEZE
    assert seq.controller.calls[-1][4] == (0.01, 0.2)


def test_grasp_pose_from_the_urdf_dimensions():
    """The distal phalanx vertical touching a 50 mm ball at its equator: the pad face
    (e from the phalanx axis) at x = -r for finger 1, the contact d = 26.28 mm below the
    distal joint; the palm b + c cos(theta) + d above the centre."""
    model = HandModel()
    g = model.geometry()
    pose = grasp_pose(g, 0.05)
    assert g.a - g.c * math.sin(pose.proximal_rad) - g.e == pytest.approx(0.05, abs=1e-12)
    assert pose.contact_m == pytest.approx(0.02628, abs=1e-12)
    x, z = pose.palm_xz((0.1, 0.05))
    assert x == 0.1 and z - 0.05 == pytest.approx(pose.contact_m + g.b + g.c * math.cos(pose.proximal_rad), abs=1e-12)
    th = pose.finger_angles(0.25)
    assert th == (pose.proximal_rad - 0.25, 0.25 - pose.proximal_rad, pose.proximal_rad - 0.25, 0.25 - pose.proximal_rad)


@pytest.mark.parametrize("missing_frames, lost", [(1, False), (2, True)])
def test_with_pad_frames_the_loss_window_is_the_frames_own_time(missing_frames, lost):
    """SDH-2-like frames (sampled every 33 ms, delivered 33 ms late): finger 2 is missing from
    ``missing_frames`` consecutive frames from 1.0 s. One frame is held for 33 ms of ticks but
    spans no sampled time without contact, so it is no loss with the 20 ms window; two are 33 ms
    of sampled time without contact, a loss, reported at the first missing frame's sampling
    time."""
    period, delay = 0.033, 0.033
    gap = (1.0, 1.0 + missing_frames * period)  # the frames sampled in it miss finger 2

    def frame_meas(t: float) -> Measurement:
        ts = max(math.floor((t - delay) / period) * period, 0.0)  # the newest delivered frame
        touch = (ts >= 0.25, ts >= 0.25 and not gap[0] <= ts < gap[1])
        m = meas(t, touch)
        return Measurement(m.time_s, m.q, m.v, m.pads, pad_time_s=ts)

    seq = PickSequence(ScriptedController(), PALM, SequenceConfig(place=False))
    for k in range(int(10.0 / DT)):
        tick = seq.step(frame_meas(k * DT))
        if tick.status is not Status.RUNNING:
            break
    assert tick.status is (Status.LOST if lost else Status.DONE)
    if lost:
        first_missing = math.ceil(1.0 / period) * period
        assert tick.lost_at_s == pytest.approx(first_missing, abs=1e-9)


def test_with_late_frames_the_tugs_and_the_lift_are_paced_by_the_lag():
    """Eq. L1: frames every 33 ms, 33 ms late (lag D = 66 ms as the frames show it) slow the
    first tug by k = max(1, a T / 4 * D / 5 mm) = 1.98: its period times k, its acceleration
    over k^2 (the same 15 mm height); pads read every tick leave it as configured, and so does
    the default (off)."""
    period, delay = 0.033, 0.033
    cfg = SequenceConfig(place=False, load_tug_unseen_m=0.005)

    def tug_of(framed: bool, lift: bool = False):
        """The first tug (or, with ``lift``, the lift after it: no slip, so one tug)."""
        seq = PickSequence(ScriptedController(), PALM, cfg)
        for k in range(int(3.0 / DT)):
            t = k * DT
            m = meas(t, (t >= 0.25, t >= 0.25))
            if framed:
                m = Measurement(m.time_s, m.q, m.v, m.pads, pad_time_s=max(math.floor((t - delay) / period) * period, 0.0))
            seq.step(m)
            segment = None if seq.trajectory is None else seq.trajectory.phases[0][1]
            if seq.phase is Phase.LOAD and (not lift or not isinstance(segment, Shake)):
                return segment
        raise AssertionError("no tug")

    plain, paced = tug_of(False), tug_of(True)
    assert (plain.period_s, plain.accel) == (cfg.load_tug_period_s, cfg.load_tug_accel_m_s2)
    k = 0.25 * cfg.load_tug_accel_m_s2 * cfg.load_tug_period_s * (period + delay) / cfg.load_tug_unseen_m
    assert paced.period_s == pytest.approx(cfg.load_tug_period_s * k, rel=0.02)  # the lag to within a tick
    assert paced.accel * paced.period_s ** 2 == pytest.approx(plain.accel * plain.period_s ** 2, rel=1e-12)
    top = (PALM[0], PALM[1] + cfg.load_lift_m)  # the lift at the speed over k
    expected = synchronised_segment(PALM, top, a_path=0.5, v_path=cfg.load_speed_m_s / k).duration
    assert tug_of(True, lift=True).duration == pytest.approx(expected, rel=0.02)
    assert tug_of(False, lift=True).duration == synchronised_segment(PALM, top, a_path=0.5, v_path=cfg.load_speed_m_s).duration
    cfg = SequenceConfig(place=False)
    assert cfg.load_tug_unseen_m is None and tug_of(True).period_s == cfg.load_tug_period_s
