"""Metrics of a pick-and-place run (issue 4, item 4): a flat, JSON-ready summary.

The f_n,ref figures (initial, final, peak, excess ratio) are those the controller chose, after
the squeeze ramp (which starts from the force the closing fingers touched with); a run lost
during the squeeze reports its squeeze values.

Force bounds are those of the *true* item with the run's friction (thesis 4-1-2); they are for
evaluation only, the controller never sees them. ``t%(GQM% > 95%)`` of a single run is taken
against that run's own peak GQM (a sweep normalises by its overall peak instead, eq. 6-4).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from sdh_control.grasp import ForceBounds, force_bounds
from sdh_control.sequencer import GRASPED_PHASES as _GRASPED
from sdh_control.sequencer import PHASES, Phase
from sim.analysis.placing import place_metrics
from sim.physics.world_config import WorldConfig
from sim.config.scenario_config import ScenarioConfig
from sim.run.scenario import RunResult

__all__ = ["run_metrics", "peak_by_phase", "item_bounds", "config_bounds", "peak_from_first_contact", "grasped_mask", "json_ready", "GRASPED_PHASES"]

#: phases in which the item is held by the computed-torque controller
#: the names of :data:`sdh_control.sequencer.GRASPED_PHASES`, in phase order
GRASPED_PHASES = tuple(p.value for p in Phase if p in _GRASPED)


def grasped_mask(series: dict[str, np.ndarray]) -> np.ndarray:
    """Rows of a run's time series recorded while the item is grasped (``GRASPED_PHASES``)."""
    return np.isin(series["phase"], [PHASES.index(p) for p in GRASPED_PHASES])


def item_bounds(result: RunResult) -> ForceBounds:
    """f_n,min,stat, f_n,min,kin and f_n,max of the run's true item (:func:`config_bounds`)."""
    return config_bounds(result.config)


def peak_from_first_contact(metrics: dict[str, Any]) -> float | None:
    """The measured grip's peak from first contact (the close) to the end of the pick [N]:
    the largest of ``fn_measured_peak_by_phase`` (``fn_measured_peak_n`` covers the grasped
    phases only, not the closing touch nor the release); None when no phase has a value."""
    values = [v for v in (metrics.get("fn_measured_peak_by_phase") or {}).values() if v is not None]
    return max(values) if values else None


def config_bounds(config: ScenarioConfig) -> ForceBounds:
    """f_n,min,stat, f_n,min,kin and f_n,max of the true item with the configuration's
    friction; an item's own damage limit (``max_grip_force_n``), where its data set one, is
    its f_n,max."""
    fr = config.friction
    product = config.product
    bounds = force_bounds(product.evaluation_mass_kg, fr.mu_static, fr.mu_kinetic)
    if product.max_grip_force_n is not None:
        bounds = dataclasses.replace(bounds, fn_max_n=product.max_grip_force_n)
    return bounds


def _finite_stat(x: np.ndarray, stat) -> float:
    """``stat`` (np.max, np.min, np.mean) of the finite samples of ``x``; NaN when none."""
    x = x[np.isfinite(x)]
    return float(stat(x)) if x.size else math.nan


def json_ready(value: Any) -> Any:
    """A JSON-ready copy of nested dicts, lists and scalars: numpy scalars become Python ones,
    NaN and inf become None (standard JSON), keys become strings."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def peak_by_phase(series: dict[str, np.ndarray], key: str = "fn_meas", first: str = "close") -> dict[str, float]:
    """Phase name -> max of the finite ``series[key]`` over that phase's rows, for the phases
    from ``first`` on that have rows (in phase order; NaN where a phase has no finite sample)."""
    phase = series["phase"]
    out: dict[str, float] = {}
    for i, name in enumerate(PHASES[PHASES.index(first):], start=PHASES.index(first)):
        rows = phase == i
        if rows.any():
            out[name] = _finite_stat(series[key][rows], np.max)
    return out


def hold_growth(series: dict[str, np.ndarray]) -> float:
    """How much the reference grew over the hold (the pick without placing: the item held above
    the place box), ``f_ref,end / f_ref,start - 1`` over the hold's finite samples [-]; NaN
    without a hold. A reference that ratchets up on a hanging load's swing shows here."""
    ref = series["fn_ref"][series["phase"] == PHASES.index("hold")]
    ref = ref[np.isfinite(ref)]
    return float(ref[-1] / ref[0] - 1.0) if ref.size and ref[0] > 0.0 else math.nan


def run_metrics(result: RunResult) -> dict[str, Any]:
    """The run's scalar metrics as a JSON-ready dict (NaN -> None)."""
    s = result.series
    cfg = result.config
    ctl = cfg.controller
    phase = s["phase"]
    grasped = grasped_mask(s)
    # the reference the controller chose: after the squeeze ramp, which starts from whatever
    # force the closing fingers happened to touch with
    chosen = np.isin(phase, [PHASES.index(p) for p in GRASPED_PHASES if p != "squeeze"])
    fn_ref = s["fn_ref"][chosen if chosen.any() else grasped]
    fn_meas = s["fn_meas"][grasped]
    gqm = s["gqm"][grasped]
    gqm_peak = _finite_stat(gqm, np.max)
    if math.isfinite(gqm_peak) and gqm_peak > 0:
        finite = gqm[np.isfinite(gqm)]
        t_above = float(100.0 * np.mean(finite / gqm_peak * 100.0 > 95.0))
    else:
        t_above = math.nan
    bounds = item_bounds(result)
    fn_ref_peak = _finite_stat(fn_ref, np.max)
    finite_ref = fn_ref[np.isfinite(fn_ref)]
    slip_f = np.concatenate([np.abs(s["slip_f_1"][grasped]), np.abs(s["slip_f_2"][grasped])])
    slip_r = np.concatenate([np.abs(s["slip_raw_1"][grasped]), np.abs(s["slip_raw_2"][grasped])])
    fr = cfg.friction
    out: dict[str, Any] = {
        "product": cfg.product.product_id,
        "held": bool(result.held),
        "lost_at_s": result.lost_at_s,
        "lost_reason": result.lost_reason,
        "diverged": bool(result.diverged),
        "diverged_reason": result.diverged_reason,
        "sim_time_s": float(result.sim_time_s),
        "wall_time_s": float(result.wall_time_s),
        "real_time_factor": float(result.sim_time_s / result.wall_time_s) if result.wall_time_s > 0 else None,
        "steps": int(result.steps),
        "dt_s": float(cfg.dt_s),
        "fn_ref_initial_n": float(ctl.constant_force_n if ctl.constant_force_n is not None else ctl.fn_init_n),
        "fn_ref_final_n": float(finite_ref[-1]) if finite_ref.size else None,
        "fn_ref_peak_n": fn_ref_peak,
        "fn_measured_peak_n": _finite_stat(fn_meas, np.max),
        "fn_measured_mean_n": _finite_stat(fn_meas, np.mean),
        "fn_measured_peak_by_phase": peak_by_phase(s),
        "fn_ref_hold_growth": hold_growth(s),
        "fn_min_static_n": bounds.fn_min_static_n,
        "fn_min_kinetic_n": bounds.fn_min_kinetic_n,
        "fn_max_n": bounds.fn_max_n,
        "excess_ratio": fn_ref_peak / bounds.fn_min_kinetic_n if math.isfinite(fn_ref_peak) else None,
        "gqm_mean": _finite_stat(gqm, np.mean),
        "gqm_min": _finite_stat(gqm, np.min),
        "gqm_peak": gqm_peak,
        "t_percent_gqm_above_95": t_above,
        "slip_peak_m_s": _finite_stat(slip_f, np.max),
        "slip_raw_peak_m_s": _finite_stat(slip_r, np.max),
        "penetration_peak_m": _finite_stat(s["pen_max"], np.max),
        "mass_estimate_final_kg": float(s["mass_est"][grasped][-1]) if grasped.any() else None,
        "reanchors": int(result.reanchors),
        # what the pick learned for the next pick of the item (eq. M1); None unless held
        "memory_mass_kg": None if result.memory is None else result.memory.mass_kg,
        "memory_fn_ref_n": None if result.memory is None else result.memory.fn_ref_n,
        # the sequence records a planned phase's start when it plans it: only those reached
        "phases": {k: v for k, v in result.phases.items() if v <= result.sim_time_s},
        "friction": {"mu_static": fr.mu_static, "mu_kinetic": fr.mu_kinetic},
        "controller": {
            k: (dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v)
            for k, v in dataclasses.asdict(ctl).items()
        },
        **place_metrics(result, cfg.product.evaluation_mass_kg * -WorldConfig.gravity_m_s2, bounds.fn_max_n),
        "scenario": {
            "load_phase": cfg.sequence.load_phase,
            "excite": cfg.sequence.excite,
            "place": cfg.sequence.place,
            "ground_truth_estimate": cfg.ground_truth_estimate,
        },
    }
    return json_ready(out)
