"""What the controllers consume each tick: the measurement a real SDH driver delivers.

The joints are read every tick; the pads come as the newest frame the tactile system has
delivered, with its own sampling time (``pad_time_s``; :mod:`sdh_control.pad_frames`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sdh_control.model import PAD_FRAMES
from sdh_control.tactile import PadReading
from sdh_control.validation import require_finite, require_finite_array

__all__ = ["Measurement"]

_F64, _SHAPE = np.dtype(np.float64), (6,)


@dataclass(frozen=True)
class Measurement:
    """One sample of the hand's sensors.

    Attributes
    ----------
    time_s: sample time [s].
    q: joint positions ``[carriage_x, carriage_z, f1_proximal, f1_distal, f2_proximal,
        f2_distal]`` [m, rad]; the carriage is the arm's reported palm position.
    v: joint velocities [m/s, rad/s], same order.
    pads: one reading per pad, in ``PAD_FRAMES`` order (force, COP in the pad frame, contact).
    pad_time_s: sampling time of the frame ``pads`` come from [s], at most ``time_s``; None
        when the pads are sampled every tick at ``time_s`` (the ideal sensor).
    """

    time_s: float
    q: np.ndarray
    v: np.ndarray
    pads: tuple[PadReading, ...]
    pad_time_s: float | None = None

    def __post_init__(self) -> None:
        require_finite(self.time_s, "time_s")
        if self.pad_time_s is not None:
            t = require_finite(self.pad_time_s, "pad_time_s")
            if t > self.time_s:
                raise ValueError(f"pad_time_s must not be later than time_s {self.time_s!r}, got {t!r}")
            object.__setattr__(self, "pad_time_s", t)
        q, v = self.q, self.v
        # the common case in one test: two float64 arrays of six finite numbers (a sum of
        # finite numbers that overflows is checked number by number below)
        if not (type(q) is np.ndarray and type(v) is np.ndarray and q.dtype is _F64 and v.dtype is _F64
                and q.shape == _SHAPE and v.shape == _SHAPE and math.isfinite(sum(q.tolist()) + sum(v.tolist()))):
            self._check_joints()
        pads = self.pads
        if not (type(pads) is tuple and len(pads) == 4 and type(pads[0]) is PadReading and type(pads[1]) is PadReading
                and type(pads[2]) is PadReading and type(pads[3]) is PadReading):
            if not isinstance(pads, (tuple, list)) or not all(isinstance(p, PadReading) for p in pads):
                raise ValueError(f"pads must be a tuple of PadReading, got {pads!r}")
            if len(pads) != len(PAD_FRAMES):
                raise ValueError(f"pads must hold {len(PAD_FRAMES)} readings, got {len(pads)}")

    def _check_joints(self) -> None:
        """``q`` and ``v`` as float arrays of six finite numbers, or a ValueError naming them."""
        for name in ("q", "v"):
            value = getattr(self, name)
            if type(value) is not np.ndarray:  # a list of numbers: no strings, objects or None
                require_finite_array(value, name)
            arr = np.asarray(value, dtype=float)
            if arr.shape != _SHAPE or not all(map(math.isfinite, arr.tolist())):
                raise ValueError(f"{name} must be 6 finite numbers, got {arr!r}")
            object.__setattr__(self, name, arr)

    @property
    def pad_age_s(self) -> float:
        """Age of the pad frame [s]: ``time_s - pad_time_s`` (0 when sampled every tick)."""
        return 0.0 if self.pad_time_s is None else self.time_s - self.pad_time_s

    def pad(self, name: str) -> PadReading:
        """The reading of one pad by frame name."""
        return self.pads[PAD_FRAMES.index(name)]

    def finger_in_contact(self, finger: int) -> bool:
        """True when either pad of the finger feels contact."""
        i = 2 * (finger - 1)
        return self.pads[i].in_contact or self.pads[i + 1].in_contact

    @property
    def grip_force_n(self) -> float:
        """Measured gripping force: the sum of all pads' normal forces [N]."""
        a, b, c, d = self.pads  # four, checked at construction; no generator every tick
        return 0 + a.force_n + b.force_n + c.force_n + d.force_n  # sum()'s order and start
