"""The parameters of the pick's phases (:class:`SequenceConfig`), run by
:class:`sdh_control.sequencer.PickSequence`."""

from __future__ import annotations

from dataclasses import dataclass

from sdh_control.validation import require_finite, require_positive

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
        follow), at most ``load_tugs`` times (2 mm since the third change of 2026-12-18: the
        sliding slip of eq. RS1 no longer counts the pads' rolling, which made up much of the
        4 mm before). The pads slide back on the way down, so the
        probing adaptation stays on the pads. 0 switches it off. Measured (docs/results.md):
        without tugs the 1 kg ball is lost at lift-off; with them every ball is held.
    load_tug_unseen_m: eq. L1, the lift-off paced by the pads' sensing lag: with pad frames
        that come late (the lag ``D``, the newest frame's age on arrival plus the frame interval,
        as the frames show it: :attr:`sdh_control.pad_loss.PadLossWatch.lag_s`), each tug and
        the lift are slowed by ``k = max(1, v D / load_tug_unseen_m)``, ``v = a T / 4`` the
        tug's peak speed: the tug's period times ``k``, its acceleration over ``k^2`` (the same
        height), the lift's speed over ``k``. The probe raises the reference while the pads slide
        at ``v``, and a slide it does not see yet for ``D`` carries the reference about
        ``2 gamma_load v D`` beyond what stops it; this bounds ``v D`` [m]. 5 mm makes an SDH-2
        (30 frames/s, 33 ms late, ``D`` 66 ms) tug at half speed. With pads read every tick
        ``D`` is 0 and ``k`` 1. None (the default): off. Opt-in since 2026-12-24: measured with
        SDH-2 frames at 5 mm it lowers the median peak grip by about 40 % but holds fewer items
        (docs/results.md, "The lift-off's probe under SDH-2 frames").
    excite: shake before transport (thesis 6-4).
    hold_s: hold at the place location [s] (without ``place``).
    loss_window_s: a finger without pad contact this long means the item is lost [s], timed by
        the pads' frames (their sampling times: a single 33 ms frame that misses a finger is
        no loss; with pads read every tick, the ticks'), or, when frames stop coming, this
        plus the last frame interval of ticks (:class:`sdh_control.pad_loss.PadLossWatch`).
    place: after the transport, lower the item onto the place box floor, release it and
        retreat (thesis 7-2, "Placement"; phases steady, lower, release, open, retreat) instead of
        holding it there for ``hold_s``.
    place_floor_z_m: the place box floor's height in the world [m] (the cell's layout, not the
        item's: the lowering stops without a touch-down where the fingertips would come
        ``place_clearance_m`` [m] close to it, :func:`sdh_control.placing.lowest_palm_z`).
    sway_damp: before the lowering, the ``steady`` stage (:class:`sdh_control.sway.SwayDamper`,
        eqs. S1-S3): the palm moves sideways at ``sway_gain_m_s`` [m/s] times the sway (the
        pads' sideways load over the estimated weight, low-passed over ``sway_filter_s`` [s])
        beyond ``sway_deadband``, at most ``sway_speed_m_s`` [m/s] and ``sway_accel_m_s2``
        [m/s^2], until the sway has stayed within ``sway_settled`` for ``sway_window_s`` [s]
        (as felt, and with the palm's acceleration credited to the whole estimated mass) and
        the palm has come to rest, or at most ``sway_max_s`` [s]. Measured (docs/results.md,
        "Placing"): the pendulum's swing after the transport (0.37 of the weight) is damped in
        1.85 s and its impact falls from 6.26 to 1.08 weights; the balls show 0.003 and only
        wait the window.
    lower_speed_m_s, lower_accel_m_s2: the lowering's fastest speed [m/s] and acceleration
        [m/s^2]. The computed torque's damping presses the stopped item onto the floor with
        about ``m Kd v`` until the palm stops: 20 mm/s keeps that at one weight with Kd = 500.
    lower_impact_weights, lower_damping_n_s_per_m, lower_speed_min_m_s: the lowering's speed
        is :func:`sdh_control.placing.touchdown_speed` (eq. P1) of the controller's mass
        estimate as the lowering begins, ``clip(n m^ g / d, v_min, lower_speed_m_s)``: the first
        floor contact's force ``d v`` stays within ``lower_impact_weights`` = n estimated
        weights on a contact of damping ``lower_damping_n_s_per_m`` = d [N s/m], assumed: 136
        N s/m, the highest-damping foam of thesis Table 5-4, twice the nominal ball's 67.8;
        never slower than ``lower_speed_min_m_s`` [m/s] (the lowering's time). Measured
        (docs/results.md, "Placing"): the 50 g ball arrives at 5.4 mm/s instead of 20.
    lower_approach_clearance_m: when eq. P1's speed is below ``lower_speed_m_s``, the palm
        first approaches at ``lower_speed_m_s`` until the estimated bottom of the gripped part
        (the object estimate's centre less its radius) is this far above the floor [m] (eq.
        P3, :func:`sdh_control.placing.approach_palm_z`), stops, and goes on at eq. P1's speed.
    touchdown_slip_m_s, touchdown_window_s, touchdown_hold_s, touchdown_rise_m: the
        touch-down detector (:class:`sdh_control.placing.TouchdownDetector`): each finger's
        filtered slip ``eta_i,f`` changed the same way by more than ``touchdown_slip_m_s``
        [m/s] (at the fastest lowering; in proportion to the lowering's speed, eq. P2,
        :func:`sdh_control.placing.touchdown_slip_threshold`) over ``touchdown_window_s`` [s], for
        ``touchdown_hold_s`` [s], while the rates themselves share their sign (with
        ``touchdown_same_sign``: not an item turning in the pads); or the estimated item risen
        by ``touchdown_rise_m`` [m] relative to the palm since the steady lowering began, or
        with ``touchdown_rise_window_s`` (0.25 s since the third change of 2026-12-18; None:
        since the start) within that long.
    release_s: after the touch-down the palm stops and the grip force reference ramps
        linearly to zero over this time [s].
    open_rad, open_speed_rad_s: then the fingers open by this angle [rad] at this speed
        [rad/s] (joint space) ...
    retreat_m, retreat_speed_m_s: ... and the palm moves straight up by ``retreat_m`` [m] at
        ``retreat_speed_m_s`` [m/s]; then ``Status.DONE``.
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
    load_tug_slip_m: float = 0.002
    load_tug_unseen_m: float | None = None
    excite: bool = False
    hold_s: float = 0.5
    loss_window_s: float = 0.02
    place: bool = True
    place_floor_z_m: float = 0.0
    place_clearance_m: float = 0.002
    sway_damp: bool = True
    sway_gain_m_s: float = 2.0
    sway_deadband: float = 0.02
    sway_settled: float = 0.1
    sway_speed_m_s: float = 0.5
    sway_accel_m_s2: float = 3.0
    sway_window_s: float = 0.25
    sway_max_s: float = 2.0
    sway_filter_s: float = 0.05
    lower_speed_m_s: float = 0.02
    lower_accel_m_s2: float = 0.5
    lower_impact_weights: float = 2.0
    lower_damping_n_s_per_m: float = 136.0
    lower_speed_min_m_s: float = 0.005
    lower_approach_clearance_m: float = 0.005
    touchdown_slip_m_s: float = 0.003
    touchdown_window_s: float = 0.01
    touchdown_hold_s: float = 0.002
    touchdown_rise_m: float = 0.001
    touchdown_rise_window_s: float | None = 0.25
    touchdown_same_sign: bool = False
    release_s: float = 0.2
    open_rad: float = 0.3
    open_speed_rad_s: float = 1.0
    retreat_m: float = 0.05
    retreat_speed_m_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("settle_s", "close_timeout_s", "squeeze_s", "load_lift_m", "load_speed_m_s", "load_hold_s",
                     "load_tug_accel_m_s2", "load_tug_period_s", "load_tug_slip_m", "hold_s", "loss_window_s",
                     "place_clearance_m", "sway_gain_m_s", "sway_deadband", "sway_settled", "sway_speed_m_s", "sway_accel_m_s2",
                     "sway_window_s", "sway_max_s", "sway_filter_s", "lower_speed_m_s", "lower_accel_m_s2", "lower_impact_weights",
                     "lower_damping_n_s_per_m", "lower_speed_min_m_s", "lower_approach_clearance_m", "touchdown_slip_m_s",
                     "touchdown_window_s",
                     "touchdown_hold_s", "touchdown_rise_m", "release_s", "open_rad", "open_speed_rad_s", "retreat_m",
                     "retreat_speed_m_s"):
            require_positive(getattr(self, name), name)
        require_finite(self.place_floor_z_m, "place_floor_z_m")
        for name in ("touchdown_rise_window_s", "load_tug_unseen_m"):
            if getattr(self, name) is not None:
                require_positive(getattr(self, name), name)
        if self.lower_speed_min_m_s > self.lower_speed_m_s:
            raise ValueError(f"lower_speed_min_m_s ({self.lower_speed_min_m_s:g}) must not exceed lower_speed_m_s "
                             f"({self.lower_speed_m_s:g})")
        for name in ("load_phase", "excite", "place", "sway_damp", "touchdown_same_sign"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not (isinstance(self.load_tugs, int) and not isinstance(self.load_tugs, bool) and self.load_tugs >= 0):
            raise ValueError(f"load_tugs must be a non-negative integer, got {self.load_tugs!r}")
