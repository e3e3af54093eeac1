"""Pad frames as a real driver delivers them: timestamped, at their own rate, possibly late.

A real SDH-2 delivers full frames of all pads at up to 30 frames/s, each stamped with its
sampling time, while the joints are read every control tick. The controller is handed the
newest frame in every :class:`~sdh_control.measurement.Measurement` (``pads`` with
``pad_time_s``, the frame's sampling time; ``None`` when the pads are sampled every tick at
the measurement's own time, as in the ideal simulator).

:class:`PadSlipEstimator` turns the frames into the controller's COP slip: with
``pad_time_s`` None it is exactly the fixed-rate :class:`~sdh_control.tactile.SlipFilter` of
each pad (bit-identical to the controller before frames existed). With timestamps, a slip
update happens only when a new frame arrives, over the interval between the two frames'
sampling times ``dt_k = t_k - t_(k-1)`` (frames that are late, irregular or missing simply
give other intervals), with the same law as ``SlipFilter``::

    raw_k = (c_k - c_(k-1)) / dt_k,   alpha_k = 1 - exp(-2 pi f_c dt_k),
    filt_k = filt_(k-1) + alpha_k (raw_k - filt_(k-1))

(thesis 2-3, 6-2: the exact solution of the first-order low-pass for a piecewise-linear COP,
whatever the interval). Between frames the last estimate is held and its age
(``time_s - pad_time_s``) reported; the low level runs every tick on the held values.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from sdh_control.tactile import PadReading, SlipFilter, SlipFilterParams, SlipState, low_pass_alpha, slip_step
from sdh_control.validation import require_bool, require_finite

__all__ = ["PadFrame", "FrameSlipFilter", "PadSlipEstimator"]


class PadFrame(NamedTuple):
    """One frame of all pads: its sampling time [s] and one reading per pad (``PAD_FRAMES`` order)."""

    time_s: float
    pads: tuple[PadReading, ...]


class FrameSlipFilter(SlipState):
    """COP slip of one pad component from timestamped frames: :func:`~sdh_control.tactile.slip_step`
    over each frame interval (its own ``dt`` and ``alpha``).

    Contact changes reset it as :class:`~sdh_control.tactile.SlipFilter` does: out of contact
    both outputs are 0; the first frame in contact only stores the COP.
    """

    __slots__ = ("cutoff_hz", "_prev_t")

    def __init__(self, cutoff_hz: float) -> None:
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f"cutoff_hz must be positive and finite, got {cutoff_hz!r}")
        self.cutoff_hz = float(cutoff_hz)
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame; both outputs 0."""
        super().reset()
        self._prev_t = 0.0

    def update(self, cop_m: float, in_contact: bool, frame_time_s: float) -> tuple[float, float]:
        """Feed one new frame (sampled at ``frame_time_s`` [s], later than the previous one):
        the slip ``eta = d COP / dt`` over the frame interval and its first-order low-pass
        (thesis 2-3, 6-2); returns the raw and filtered slip [m/s]."""
        if type(in_contact) is not bool:
            require_bool(in_contact, "in_contact")
        if not in_contact:
            if self._has_prev or self._filt != 0.0:
                self.reset()
            return 0.0, 0.0
        c = float(cop_m)
        t = float(frame_time_s)
        if not (math.isfinite(c) and math.isfinite(t)):
            raise ValueError(f"cop_m and frame_time_s must be finite, got {cop_m!r}, {frame_time_s!r}")
        if self._has_prev:
            dt = t - self._prev_t
            if not dt > 0.0:
                raise ValueError(f"frame_time_s must increase, got {t!r} after {self._prev_t!r}")
            raw, filt = slip_step(self._prev, c, 1.0 / dt, self._filt, low_pass_alpha(self.cutoff_hz, dt))
        else:
            raw = filt = 0.0
            self._has_prev = True
        self._prev, self._prev_t = c, t
        self._raw, self._filt = raw, filt
        return raw, filt


class PadSlipEstimator:
    """The controller's COP slip of four pads, per tick, from the measurement's frame.

    Parameters
    ----------
    params: the slip low-pass (cut-off, and the control rate used when frames come every tick).
    """

    __slots__ = ("_fixed", "_frame", "_last_t", "_raw", "_filt", "age_s", "stepped", "inv_dt", "alpha", "_cutoff_hz")

    def __init__(self, params: SlipFilterParams) -> None:
        self._fixed = [SlipFilter(params) for _ in range(4)]
        self._cutoff_hz = params.cutoff_hz
        self.stepped = False
        """Whether the last update took a new step (every tick without frames; a new frame)."""
        self.inv_dt, self.alpha = params.rate_hz, params.alpha
        """The last step's ``1 / dt`` [1/s] and low-pass factor (eq. RS1 filters its rolling rate alike)."""
        self._frame = [FrameSlipFilter(params.cutoff_hz) for _ in range(4)]
        self._last_t: float | None = None
        self._raw = (0.0, 0.0)
        self._filt = (0.0, 0.0)
        self.age_s = 0.0
        """Age of the frame behind the current estimate at the last update [s]."""

    def update(self, time_s: float, pads: tuple[PadReading, ...], pad_time_s: float | None
               ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Raw and filtered slip per finger, the sums of its two pads' ``u`` COP rates [m/s]:
        a new estimate when the frame is new (every tick with ``pad_time_s`` None), else the
        held one. Raises ValueError for anything but four ``PadReading`` or a non-finite time."""
        if len(pads) != 4 or not all(type(p) is PadReading for p in pads):
            raise ValueError(f"pads must be four PadReading (one per pad), got {pads!r}")
        time_s = require_finite(time_s, "time_s")
        if pad_time_s is not None:
            pad_time_s = require_finite(pad_time_s, "pad_time_s")
        return self._update(time_s, pads, pad_time_s)

    def _update(self, time_s: float, pads: tuple[PadReading, ...], pad_time_s: float | None
                ) -> tuple[tuple[float, float], tuple[float, float]]:
        """:meth:`update` for checked arguments: a :class:`~sdh_control.measurement.Measurement`'s
        time, pads and frame time (the grasp controller's tick)."""
        if pad_time_s is None:
            f0, f1, f2, f3 = self._fixed
            p0, p1, p2, p3 = pads
            r0, y0 = f0.update(p0.cop_m[0], p0.in_contact)
            r1, y1 = f1.update(p1.cop_m[0], p1.in_contact)
            r2, y2 = f2.update(p2.cop_m[0], p2.in_contact)
            r3, y3 = f3.update(p3.cop_m[0], p3.in_contact)
            self.age_s = 0.0
            self.stepped = True
            return (r0 + r1, r2 + r3), (y0 + y1, y2 + y3)
        self.stepped = self._last_t is None or pad_time_s > self._last_t
        if self.stepped:
            if self._last_t is not None:
                dt = pad_time_s - self._last_t
                self.inv_dt, self.alpha = 1.0 / dt, low_pass_alpha(self._cutoff_hz, dt)
            raw = [0.0] * 4
            filt = [0.0] * 4
            for i, pad in enumerate(pads):
                raw[i], filt[i] = self._frame[i].update(pad.cop_m[0], pad.in_contact, pad_time_s)
            self._last_t = pad_time_s
            self._raw = (raw[0] + raw[1], raw[2] + raw[3])
            self._filt = (filt[0] + filt[1], filt[2] + filt[3])
        self.age_s = time_s - pad_time_s
        return self._raw, self._filt
