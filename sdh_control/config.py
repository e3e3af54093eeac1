"""Parameters of the hand-side controller (:class:`~sdh_control.grasp_controller.GraspController`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from sdh_control.computed_torque import CTGains, ObjectModel
from sdh_control.extremum_seeking import ESCParams
from sdh_control.grasp_pose import APPROACH_OPENING_RAD
from sdh_control.tactile import SlipFilterParams
from sdh_control.validation import require_bool, require_nonnegative, require_positive, require_real

__all__ = ["ControllerConfig"]


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the hand-side controller (units in brackets).

    Flat, as a driver sets them; the parameters of the parts (:attr:`ct_gains`,
    :attr:`esc_params`, :attr:`slip_filter_params`) are built from them here, once, and
    their defaults are the parts' own (one default per parameter). In the simulator the
    control rate is the run's: :class:`sim.config.scenario_config.ScenarioConfig` requires
    ``rate_hz == 1 / dt_s`` and :func:`sim.config.run_config.resolve` sets it so.

    Attributes
    ----------
    kp, kd: computed-torque gains [1/s^2], [1/s] (thesis inventory choice 100 / 500).
    gamma: extremum-seeking gain [N/m] in the move mode.
    fn_init_n: initial reference gripping force [N] (``ESCParams.fn_init_n``, 0.5 since the
        third change of 2026-12-18; the thesis' 2.45, the nominal item's static minimum).
    constant_force_n: if set, no high level: the reference stays at this value [N].
    gamma_load: extremum-seeking gain while probing in the load mode [N/m] (800 since the third
        change of 2026-12-18: from 0.5 N the probe must reach a 1 kg item's force within the
        slide the pads allow; 150 before).
    mass_rate, mass_rate_load: gains of the online mass estimate [kg/(m s)] (0: off).
    slip_on_m_s, slip_off_m_s: filtered slip that starts / ends a slip event [m/s].
    slip_cutoff_hz: slip low-pass cut-off [Hz] (thesis 250); rate_hz: control rate [Hz].
    nominal: the controller's own object model (never the true item).
    compensate_finger_squeeze: see :class:`~sdh_control.computed_torque.ComputedTorque`.
    reference_is_total_normal: the reference is the pads' total normal force, the load's
        share included (eq. RF1, see :class:`~sdh_control.computed_torque.ComputedTorque`;
        the default since 2026-12-18, False: the thesis' squeeze-only reference).
    slip_gate_drop_m: if set, the slip raises the reference only while the item sits more
        than this far below its desired height (pose error ``e_z < -slip_gate_drop_m``) [m]:
        the friction is short of the load. A pad that rolls on an item the fingers push up
        (a mass estimate above the true mass) moves its COP as a slide would, and is not a
        reason to squeeze harder. None: every slip counts (the thesis' law).
    slip_gate_rising: the slip raises the reference only while the summed filtered slip
        ``|eta_1,f| + |eta_2,f|`` is not falling: once it falls the pads are catching the
        item up, the grip already suffices, and raising it further during the catch-up
        would only overshoot. True since the third change of 2026-12-18 (False: the thesis').
    slip_gate_signed: only a finger's slip in the sliding sense (positive filtered slip: the
        item sliding down the pads) raises the reference; a pad that rolls on an item that
        sinks because the mass estimate is short moves its COP the other way.
    feedforward_margin: if set, the anticipatory feed-forward of the move mode (eq. RF2 of
        :meth:`~sdh_control.grasp_controller.GraspController.grasp`): the reference found by
        the seeking (at the transport's start the lift-off's probe's), scaled by the known path's
        load ratio ``|g + a_z(t)| / g`` and by this margin [-]; 1.0 since the third change of
        2026-12-18 (with the 0.5 N start the reference the probe found at lift-off is close to
        the item's own need); None: off (the thesis').
    leak_per_s: rate of the reference's leak (eq. RF3,
        :meth:`~sdh_control.extremum_seeking.ExtremumSeeking.relax`) once no slip event has
        been seen for ``secure_s`` [1/s]; toward ``fn_init_n`` while lifting and toward the
        feed-forward's level at rest (``f_lift kappa``) in the move mode. 0: off (the thesis).
    secure_s: time without a slip event before the leak acts [s].
    close_speed_rad_s: closing speed of the proximal joints [rad/s] (with the gentle closing:
        its fast speed).
    close_clearance_rad: if set, the gentle closing (:func:`sdh_control.closing.gentle_close_speed`,
        eq. C2): how far the approach opened the fingers beyond its planned grasp [rad]
        (default :data:`sdh_control.grasp_pose.APPROACH_OPENING_RAD`, the shipped approach's,
        since 2026-12-18); None: the constant ``close_speed_rad_s`` (the thesis').
    close_slow_rad_s: the gentle closing's speed near the expected contact [rad/s].
    close_approach_tau_s: the gentle closing's slow-down time constant [s].
    close_margin_rad: the gentle closing's contact uncertainty ``r_u`` [rad]: the last part
        of the clearance closed at ``close_slow_rad_s``.
    close_kp, close_kd: joint PD of the closing motion [N m/rad], [N m s/rad]
        (``kd dt / I_distal`` must stay well below 1: 0.06 gives 0.2 at 2 kHz).
    load_mass_always: let the mass estimate integrate during the load mode even while the
        pads slip (integral action on the height: the item leaves the floor once the fingers
        carry its weight, whatever the nominal model says). With gamma_load and
        mass_rate_load 150 it holds the 0.5 kg ball (peak f_n,ref 7.8 N < its f_n,max 11.5 N)
        and keeps the nominal ball at 5.72 N (< 5.74 N); off, the nominal ball peaks at
        4.1 N but the 0.5 kg ball is lost (docs/results.md).
    slip_deadband_m_s: the extremum seeking's slip dead band (eq. RF4,
        :meth:`~sdh_control.extremum_seeking.ExtremumSeeking.update`): a finger's filtered slip
        raises the reference only by what it exceeds this [m/s] (default 0.006 since the second
        change of 2026-12-18; 0: the thesis' law). The COP
        creeps by a few mm/s as the load shifts on the soft contact, and a hanging load's swing
        moves it back and forth; neither is the item sliding away.
    slip_deadband_in_probe: the dead band applies also while the load phase's lift-off probes
        (with ``gamma_load``); True (the default since the third change of 2026-12-18,
        ``ESCParams.deadband_in_probe``); False: only at the move gain ``gamma`` (the
        transport, the hold, the pause after the lift).
    squeeze_start_min_n: the squeeze's ramp starts from the force the pads feel when the grasp
        is captured, but not below this [N] (default 0.5 since the second change of 2026-12-18;
        0: from the felt force, the thesis'). Pads that report a light
        touch late (a frame's age, the taxels' response) see it decayed, and a ramp from that
        reference lets the contact go (docs/results.md, SENSOR).
    slip_rolling_free: the slip the controller acts on is the sliding slip of eq. RS1
        (:mod:`sdh_control.rolling`): the COP motion of the pads rolling on the item (the
        fingers turn as the grip tightens or the item is moved; the item spins) is taken out.
        False: the thesis' COP rate, which reads rolling as slip.
    squeeze_reclose: while the squeeze has no valid grasp estimate (a finger's pads stopped
        feeling the item: the light touch that ended the closing faded on a soft item), the
        fingers close on as in the closing until both feel it again. False: the fingers only
        carry their own weight until then, and the item is lost (measured on a 54 mm,
        1171 N/m ball: lost 20 ms into the squeeze).
    load_descent_gate: in the load mode, while the palm's set-point moves down (a tug's way
        back), neither the seeking nor the mass estimate is updated: the palm pushes the item
        onto the floor it came from, and the floor, not a short grip, slides it up the pads and
        above its desired height (measured on the nominal ball: the way back of the first tug
        raised the reference from 3.75 to 4.62 N and lowered the mass estimate by 0.03 kg).
        False: every tick counts.
    memory_descent: with a product memory (:func:`sdh_control.memory.start_config`, eq. M1),
        the next pick's initial reference is this fraction of the reference the last pick's
        transport ended with [-] (below 1: each repeat probes lower; 1: the thesis' "final
        reference applied at the start").
    """

    kp: float = CTGains.kp
    kd: float = CTGains.kd
    gamma: float = ESCParams.gamma_n_per_m
    fn_init_n: float = ESCParams.fn_init_n
    constant_force_n: float | None = None
    gamma_load: float = 800.0
    mass_rate: float = 100.0
    mass_rate_load: float = 150.0
    slip_on_m_s: float = 0.005
    slip_off_m_s: float = 0.001
    slip_cutoff_hz: float = SlipFilterParams.cutoff_hz
    rate_hz: float = SlipFilterParams.rate_hz
    nominal: ObjectModel = field(default_factory=ObjectModel)
    compensate_finger_squeeze: bool = True
    reference_is_total_normal: bool = True
    slip_gate_drop_m: float | None = None
    slip_gate_rising: bool = True
    slip_gate_signed: bool = False
    feedforward_margin: float | None = 1.0
    leak_per_s: float = 0.0
    secure_s: float = 0.1
    close_speed_rad_s: float = 0.6
    close_clearance_rad: float | None = APPROACH_OPENING_RAD
    close_slow_rad_s: float = 0.05
    close_approach_tau_s: float = 0.15
    close_margin_rad: float = 0.02
    close_kp: float = 8.0
    close_kd: float = 0.06
    load_mass_always: bool = True
    memory_descent: float = 0.8
    squeeze_start_min_n: float = 0.5
    slip_deadband_m_s: float = ESCParams.deadband_m_s
    slip_deadband_in_probe: bool = ESCParams.deadband_in_probe
    slip_rolling_free: bool = True
    squeeze_reclose: bool = True
    load_descent_gate: bool = True

    def __post_init__(self) -> None:
        for name, f in self.__dataclass_fields__.items():  # types first: "100" is no gain, "no" no flag
            value = getattr(self, name)
            if f.type == "bool":
                require_bool(value, name)
            elif f.type in ("float", "float | None") and value is not None and name not in ("kp", "kd"):
                require_real(value, name)  # kp, kd may be per axis: CTGains checks them
        require_nonnegative(self.slip_deadband_m_s, "slip_deadband_m_s")
        require_nonnegative(self.squeeze_start_min_n, "squeeze_start_min_n")
        self.ct_gains, self.esc_params  # validate kp, kd, gamma, fn_init_n
        require_positive(self.rate_hz, "rate_hz")
        require_positive(self.slip_cutoff_hz, "slip_cutoff_hz")
        try:
            self.slip_filter_params  # the Nyquist rule lives in SlipFilterParams
        except ValueError as err:
            raise ValueError(f"slip_cutoff_hz ({self.slip_cutoff_hz:g} Hz) at rate_hz {self.rate_hz:g}: {err}") from None
        if self.constant_force_n is not None:
            require_positive(self.constant_force_n, "constant_force_n")
        for name in ("gamma_load", "mass_rate", "mass_rate_load", "close_kd"):
            require_nonnegative(getattr(self, name), name)
        for name in ("slip_on_m_s", "slip_off_m_s", "close_speed_rad_s", "close_kp"):
            require_positive(getattr(self, name), name)
        for name in ("close_slow_rad_s", "close_approach_tau_s"):
            require_positive(getattr(self, name), name)
        require_nonnegative(self.close_margin_rad, "close_margin_rad")
        require_nonnegative(self.leak_per_s, "leak_per_s")
        require_positive(self.memory_descent, "memory_descent")
        require_positive(self.secure_s, "secure_s")
        if self.feedforward_margin is not None:
            require_positive(self.feedforward_margin, "feedforward_margin")
        if self.slip_gate_drop_m is not None:
            require_nonnegative(self.slip_gate_drop_m, "slip_gate_drop_m")
        if self.close_clearance_rad is not None:
            require_positive(self.close_clearance_rad, "close_clearance_rad")
            if self.close_slow_rad_s > self.close_speed_rad_s:
                raise ValueError("close_slow_rad_s must not exceed close_speed_rad_s with the gentle closing")
        if self.slip_off_m_s >= self.slip_on_m_s:
            raise ValueError("slip_off_m_s must be below slip_on_m_s")
        if not isinstance(self.nominal, ObjectModel):
            raise ValueError("nominal must be an ObjectModel")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @cached_property
    def ct_gains(self) -> CTGains:
        """The computed-torque gains."""
        return CTGains(self.kp, self.kd)

    @cached_property
    def esc_params(self) -> ESCParams:
        """The extremum-seeking parameters (move-mode gain and initial reference)."""
        return ESCParams(self.gamma, self.fn_init_n, self.slip_deadband_m_s, self.slip_deadband_in_probe)

    @cached_property
    def slip_filter_params(self) -> SlipFilterParams:
        """The slip low-pass at the control rate."""
        return SlipFilterParams(self.slip_cutoff_hz, self.rate_hz)
