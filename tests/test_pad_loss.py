"""PadLossWatch: the loss window with pads read every tick, with late frames, and with frames
that stop coming."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdh_control.measurement import Measurement
from sdh_control.pad_loss import PadLossWatch
from sdh_control.tactile import PadReading

ON, OFF = PadReading(1.0, (0.02, 0.0), True), PadReading(0.0, (0.0, 0.0), False)
DT, PERIOD, DELAY, WINDOW = 0.0005, 0.033, 0.033, 0.02


def _meas(t: float, touch2: bool, frame_s: float | None) -> Measurement:
    pads = (OFF, ON, OFF, ON if touch2 else OFF)  # the distal pads, finger 2's as told
    return Measurement(t, np.zeros(6), np.zeros(6), pads, pad_time_s=frame_s)


def _first_loss(missing: tuple[float, float], framed: bool,
                stall_after_s: float = math.inf) -> tuple[float, float] | None:
    """Finger 2 missing from the samples taken in ``missing`` (every tick, or SDH-2-like
    frames); frames stop after ``stall_after_s`` of sampling time. Returns (tick, lost_at)."""
    watch = PadLossWatch(WINDOW)
    for k in range(int(1.5 / DT)):
        t = k * DT
        frame = min(max(math.floor((t - DELAY) / PERIOD) * PERIOD, 0.0), stall_after_s) if framed else None
        sampled = t if frame is None else frame
        lost = watch.update(_meas(t, not missing[0] <= sampled < missing[1], frame))
        if lost is not None:
            return t, lost
    return None


@pytest.mark.parametrize("gap_s, lost", [(0.015, False), (0.03, True)])
def test_every_tick_the_window_is_ticks(gap_s, lost):
    """Pads read every tick: a loss once finger 2 felt nothing for 20 ms, at the time it went."""
    out = _first_loss((1.0, 1.0 + gap_s), framed=False)
    if not lost:
        assert out is None
        return
    assert out[1] == pytest.approx(1.0, abs=DT) and out[0] - out[1] == pytest.approx(WINDOW, abs=DT)


def test_one_late_frame_without_contact_is_no_loss_two_are():
    """Frames every 33 ms, 33 ms late: one frame missing finger 2 is held for 33 ms of ticks,
    more than the window, but spans no sampled time without contact; two frames are 33 ms of
    it, a loss at the second one's arrival, reported at the first one's sampling time."""
    assert _first_loss((1.0, 1.0 + PERIOD), framed=True) is None
    tick, lost_at = _first_loss((1.0, 1.0 + 2 * PERIOD), framed=True)
    first = math.ceil(1.0 / PERIOD) * PERIOD  # the first frame sampled in the gap
    assert lost_at == pytest.approx(first, abs=1e-9)
    assert tick == pytest.approx(first + PERIOD + DELAY, abs=DT)


def test_frames_that_stop_coming_after_a_missing_one_are_a_loss():
    """The sensor stops after a frame that missed finger 2: no newer frame ever says the item
    is there, so the ticks decide, the window plus the last frame interval after that frame
    arrived."""
    first = math.ceil(1.0 / PERIOD) * PERIOD
    tick, lost_at = _first_loss((1.0, math.inf), framed=True, stall_after_s=first)
    assert lost_at == pytest.approx(first, abs=1e-9)
    assert tick == pytest.approx(first + DELAY + WINDOW + PERIOD, abs=DT)


def test_bad_window_is_refused():
    with pytest.raises(ValueError, match="loss_window_s"):
        PadLossWatch(0.0)


def test_the_lag_is_the_newest_frame_s_age_on_arrival_plus_the_frame_interval():
    """0 before any frame and with pads read every tick; the first frame's age once it arrives;
    then its age plus the interval since the frame before (33 + 33 ms here)."""
    watch = PadLossWatch(WINDOW)
    assert watch.lag_s == 0.0
    watch.clock(_meas(0.1, True, None))
    assert watch.lag_s == 0.0
    watch.clock(_meas(0.1, True, 0.1 - DELAY))
    assert watch.lag_s == pytest.approx(DELAY, abs=1e-12)
    watch.update(_meas(0.1 + PERIOD, True, 0.1 - DELAY + PERIOD))
    assert watch.lag_s == pytest.approx(DELAY + PERIOD, abs=1e-12)


def test_before_a_frame_interval_is_known_only_the_frames_decide():
    """The watch's first frame misses finger 2 and the next, 33 ms later, feels it again: no
    loss (the ticks' fallback waits for a known frame interval, else it would call the 20 ms
    window a loss before the second frame came)."""
    watch = PadLossWatch(WINDOW)
    for k in range(200):
        t = 1.0 + k * DT
        frame = 1.0 - DELAY if t < 1.0 + PERIOD else 1.0 - DELAY + PERIOD
        assert watch.update(_meas(t, frame > 1.0 - DELAY, frame)) is None
