"""The pick's phase sequence, as a real SDH driver runs it (thesis 5-6, 6; SPEC section 7).

:class:`SequenceConfig` holds the parameters of the phases: how long the hand waits, closes and
squeezes, the load phase's tugs and slow lift-off, the optional excitation, the hold at the
place location, and how long a finger may lack pad contact before the item counts as lost.
"""

from __future__ import annotations

from dataclasses import dataclass

from sdh_control.validation import require_positive

__all__ = ["SequenceConfig"]


@dataclass(frozen=True)
class SequenceConfig:
    """Parameters of the pick's phases (units in the names).

    Attributes
    ----------
    settle_s: wait with the hand open before closing [s].
    close_timeout_s: the fingers closing without both pads feeling the item this long ends the
        pick [s].
    squeeze_s: duration of the squeeze; the reference ramps over its first half [s].
    load_phase: lift the item slowly before transport (not in the thesis; the "load" phase of
        Romano et al. 2011).
    load_lift_m, load_speed_m_s: height [m] and speed [m/s] of that lift.
    load_hold_s: pause at the top of the lift [s].
    load_tugs, load_tug_accel_m_s2, load_tug_period_s, load_tug_slip_m: before the lift, tug the
        item straight up and back (one cycle of the excitation pattern: zero net motion; peak
        acceleration [m/s^2], period [s]) while probing, and again as long as the pads slid
        more than ``load_tug_slip_m`` [m] along the item during the last tug (it did not
        follow), at most ``load_tugs`` times. The pads slide back on the way down, so the
        probing adaptation stays on the pads. 0 switches it off. Measured (docs/results.md):
        without tugs the 1 kg ball is lost at lift-off; with them every ball is held.
    excite: shake before transport (thesis 6-4).
    hold_s: hold at the place location [s].
    loss_window_s: a finger without pad contact this long means the item is lost [s].
    """

    settle_s: float = 0.1
    close_timeout_s: float = 1.5
    squeeze_s: float = 0.3
    load_phase: bool = True
    load_lift_m: float = 0.02
    load_speed_m_s: float = 0.05
    load_hold_s: float = 0.1
    load_tugs: int = 6
    load_tug_accel_m_s2: float = 1.5
    load_tug_period_s: float = 0.4
    load_tug_slip_m: float = 0.004
    excite: bool = False
    hold_s: float = 0.5
    loss_window_s: float = 0.02

    def __post_init__(self) -> None:
        for name in ("settle_s", "close_timeout_s", "squeeze_s", "load_lift_m", "load_speed_m_s", "load_hold_s",
                     "load_tug_accel_m_s2", "load_tug_period_s", "load_tug_slip_m", "hold_s", "loss_window_s"):
            require_positive(getattr(self, name), name)
        for name in ("load_phase", "excite"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not (isinstance(self.load_tugs, int) and not isinstance(self.load_tugs, bool) and self.load_tugs >= 0):
            raise ValueError(f"load_tugs must be a non-negative integer, got {self.load_tugs!r}")
