"""When the pads say the item is gone: :class:`PadLossWatch`.

A finger whose pads feel nothing for ``loss_window_s`` has lost the item. With pads read
every tick that is simply ticks. Pad frames that arrive late and every 33 ms (a real SDH-2)
need two clocks:

- the frames' own time (their sampling times): a loss when the frames have shown no contact
  on a finger over ``loss_window_s`` of sampling time, so one 33 ms frame that misses a
  finger is no loss (it spans no sampled time without contact) and two are;
- the ticks, for a sensor that stops delivering: a loss when a finger has been without
  contact for ``loss_window_s`` plus the last frame interval of ticks since the frame that
  first missed it arrived (no newer frame came to say otherwise); not before the watch has
  seen two frames (no interval known yet).

With pads read every tick both clocks are the ticks, and the rule is the window alone.

The watch also tells the pads' sensing lag as the frames show it (:attr:`PadLossWatch.lag_s`):
the newest frame's age when it arrived plus the interval since the frame before, how long a
slide can go on before a frame shows it (the pick's paced lift-off, eq. L1 of
:class:`sdh_control.sequence_config.SequenceConfig`).
"""

from __future__ import annotations

from sdh_control.measurement import Measurement
from sdh_control.validation import require_positive

__all__ = ["PadLossWatch"]


class PadLossWatch:
    """Watches both fingers' pad contact, tick by tick (see the module docstring).

    Parameters
    ----------
    loss_window_s: how long a finger may feel nothing [s].
    """

    __slots__ = ("window_s", "_since_frame", "_since_tick", "_last_frame_s", "_frame_dt_s", "_arrival_age_s")

    def __init__(self, loss_window_s: float) -> None:
        self.window_s = require_positive(loss_window_s, "loss_window_s")
        self._since_frame: list[float | None] = [None, None]  # the first frame without contact, per finger
        self._since_tick: list[float | None] = [None, None]  # the tick it arrived
        self._last_frame_s: float | None = None
        self._frame_dt_s = 0.0  # the last interval between two frames' sampling times
        self._arrival_age_s = 0.0  # the newest frame's age on arrival

    @property
    def lag_s(self) -> float:
        """The newest frame's age on arrival plus the last frame interval [s] (0 with pads read
        every tick, or before any frame)."""
        return self._arrival_age_s + self._frame_dt_s

    def clock(self, meas: Measurement) -> None:
        """Follow the frames' timing (:attr:`lag_s`) on a tick that asks for no verdict."""
        frame = meas.pad_time_s
        if frame is not None and (self._last_frame_s is None or frame > self._last_frame_s):
            if self._last_frame_s is not None:
                self._frame_dt_s = frame - self._last_frame_s
            self._arrival_age_s = meas.time_s - frame
            self._last_frame_s = frame

    def update(self, meas: Measurement) -> float | None:
        """This tick's verdict (and :meth:`clock`): None while the item is felt (or not yet long
        enough missed), else the time the contact went (the first frame's sampling time that missed it)."""
        self.clock(meas)
        tick = meas.time_s
        frame = tick if meas.pad_time_s is None else meas.pad_time_s
        gone = None
        w = self.window_s
        for f in (0, 1):
            if meas.finger_in_contact(f + 1):
                self._since_frame[f] = self._since_tick[f] = None
                continue
            if self._since_frame[f] is None:
                self._since_frame[f], self._since_tick[f] = frame, tick
            s = self._since_frame[f]
            # the ticks decide too once the frames' interval is known (pads read every tick: always)
            known = meas.pad_time_s is None or self._frame_dt_s > 0.0
            stalled = known and tick - self._since_tick[f] >= w + self._frame_dt_s
            if frame - s >= w or stalled:
                gone = s if gone is None else min(gone, s)
        return gone
