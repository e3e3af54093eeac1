"""High-level control: extremum-seeking grip force (thesis 4-3-2, eq. 4-46, 6-10) and the
excitation planner (thesis 6-4).

``f_n,ref_dot = gamma (|eta_1,f| + |eta_2,f|)``: in the thesis' law the reference gripping force
only grows, at a rate proportional to the filtered slip of both fingers (:meth:`ExtremumSeeking.relax`,
eq. RF3, opt-in, lets it come down while the grasp is secure). It starts from a configurable
initial reference (default 0.5 N since the third change of 2026-12-18, light enough for the
lightest items; the thesis' 2.45 N, the nominal item's static minimum, crushes them) and is clamped only by the hardware: the largest force the finger torque limits
allow at the current grasp. ``f_n,max`` (the 50 % human margin) is for evaluation only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sdh_control.pick_path import PickAndPlacePath, Shake
from sdh_control.validation import require_bool, require_finite, require_int, require_nonnegative, require_positive, require_type

__all__ = ["ESCParams", "ExtremumSeeking", "plan_excitation"]


@dataclass(frozen=True)
class ESCParams:
    """Extremum-seeking parameters.

    Attributes
    ----------
    gamma_n_per_m: adaptation gain [N/m] (slip in m/s -> force rate in N/s); thesis 10..90,
        best 50 on the nominal ball (its setting: the ``thesis`` preset of ``sim``); 70 here,
        the default controller's (with the load phase and the mass estimate).
    fn_init_n: initial reference [N] (0.5 since the third change of 2026-12-18: below every
        item's f_n,max, the 0.05 kg ball's 1.15 N included; the lift-off's probe finds the rest;
        the thesis' 2.45 N = m_nom g / mu_nom of the nominal ball is the ``thesis`` preset's).
    deadband_m_s: the slip dead band ``eta_0`` of eq. RF4 [m/s]: a finger's filtered slip
        raises the reference only by what it exceeds this (0: the thesis' law). 6 mm/s, the
        default since the second change of 2026-12-18 (docs/results.md, "The dead band and the
        squeeze floor as defaults"): the COP creep of a load settling on the soft contact and
        a hanging load's swing stay below it, a slide does not.
    deadband_in_probe: the band applies also to a step with a probing gain (``gamma`` given to
        :meth:`ExtremumSeeking.update`, the load phase's lift-off); True since the third change
        of 2026-12-18 (with the sliding slip of eq. RS1 the probe's slides are tens of mm/s,
        and below the band only the soft contact's creep is left); False: the probe feels every
        slip.
    """

    gamma_n_per_m: float = 70.0
    fn_init_n: float = 0.5
    deadband_m_s: float = 0.006
    deadband_in_probe: bool = True

    def __post_init__(self) -> None:
        require_nonnegative(self.gamma_n_per_m, "gamma_n_per_m")
        require_positive(self.fn_init_n, "fn_init_n")
        require_nonnegative(self.deadband_m_s, "deadband_m_s")
        require_bool(self.deadband_in_probe, "deadband_in_probe")


class ExtremumSeeking:
    """The slip-driven grip-force adaptation law, integrated at the control rate."""

    def __init__(self, params: ESCParams | None = None) -> None:
        if params is not None:
            require_type(params, ESCParams, "params")
        self.params = ESCParams() if params is None else params
        self.fn_ref_n = self.params.fn_init_n

    def reset(self) -> None:
        self.fn_ref_n = self.params.fn_init_n

    def update(
        self, eta1_f: float, eta2_f: float, dt_s: float, fn_limit_n: float = math.inf,
        gamma: float | None = None,
    ) -> float:
        """Eq. 4-46 / 6-10, ``f_n,ref_dot = gamma (|eta_1,f| + |eta_2,f|)``, with the dead band of
        eq. RF4, ``f_n,ref_dot = gamma (max(|eta_1,f| - eta_0, 0) + max(|eta_2,f| - eta_0, 0))``
        (``deadband_m_s`` = eta_0; 0: the thesis' law exactly; with ``deadband_in_probe`` False,
        not for a step with a probing ``gamma``), integrated over
        ``dt_s`` [s] with the filtered slips [m/s]; returns ``f_n,ref`` [N],
        whose increase stops at ``fn_limit_n`` (the hardware's largest achievable gripping
        force); the reference never decreases.
        ``gamma`` [N/m] overrides the gain for this step (e.g. a probing gain while lifting)."""
        require_finite(eta1_f, "eta1_f")
        require_finite(eta2_f, "eta2_f")
        require_positive(dt_s, "dt_s")
        if fn_limit_n != math.inf:  # no limit; NaN, negatives and strings fail below
            require_nonnegative(fn_limit_n, "fn_limit_n")
        if gamma is not None:
            require_nonnegative(gamma, "gamma")
        if not math.isfinite((abs(eta1_f) + abs(eta2_f)) * dt_s * (self.params.gamma_n_per_m if gamma is None else gamma)):
            raise ValueError(f"eta1_f, eta2_f, dt_s ({eta1_f!r}, {eta2_f!r}, {dt_s!r}) overflow the reference's step")
        g = self.params.gamma_n_per_m if gamma is None else gamma
        band = self.params.deadband_m_s if (gamma is None or self.params.deadband_in_probe) else 0.0
        rate = g * (max(abs(eta1_f) - band, 0.0) + max(abs(eta2_f) - band, 0.0))  # band 0: eq. 4-46 exactly
        # the hardware limit stops the increase; it never lowers the reference (a swinging load
        # can use up the torque budget for a moment, and letting go then would drop the item)
        self.fn_ref_n = max(self.fn_ref_n, min(self.fn_ref_n + rate * dt_s, fn_limit_n))
        return self.fn_ref_n


    def relax(self, target_n: float, rate_per_s: float, dt_s: float) -> float:
        """Eq. RF3, the reference's leak while the grasp is secure: ``f_n,ref`` decays toward
        ``target_n`` [N] as ``exp(-rate dt)`` (never below it, never raised by it); returns
        ``f_n,ref``. With it the seeking can come down again, so that repeated small slips of
        a long hold do not ratchet the grip up (the thesis' law only grows)."""
        require_nonnegative(target_n, "target_n")
        require_nonnegative(rate_per_s, "rate_per_s")
        require_positive(dt_s, "dt_s")
        if self.fn_ref_n > target_n:
            self.fn_ref_n = target_n + (self.fn_ref_n - target_n) * math.exp(-rate_per_s * dt_s)
        return self.fn_ref_n


def plan_excitation(path: PickAndPlacePath, t0: float, period_s: float = 0.4, n_cycles: int = 2) -> Shake:
    """The shake before transport (thesis 6-4): along the direction of the path's largest
    acceleration, with that acceleration, zero net displacement and velocity."""
    require_type(path, PickAndPlacePath, "path")
    require_finite(t0, "t0")
    require_positive(period_s, "period_s")
    require_int(n_cycles, "n_cycles", 1)
    return Shake.for_path(path, period_s=period_s, n_cycles=n_cycles, t0=t0)
