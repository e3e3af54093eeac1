"""sim.analysis.metrics.run_metrics on real (short) runs: definitions, the true item's bounds,
NaN -> None, standard JSON."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from sdh_control.config import ControllerConfig
from sdh_control.grasp import force_bounds
from sdh_control.sequencer import PHASES
from sim.analysis.metrics import GRASPED_PHASES, item_bounds, run_metrics
from sim.config.scenario_config import ScenarioConfig
from sim.physics.products import BallProduct, Friction, get_product
from sim.run.scenario import run_scenario

CLI_KEYS = (
    "product", "held", "lost_at_s", "sim_time_s", "wall_time_s", "real_time_factor",
    "fn_ref_initial_n", "fn_ref_final_n", "fn_ref_peak_n", "fn_measured_peak_n",
    "fn_min_static_n", "fn_min_kinetic_n", "fn_max_n", "excess_ratio", "gqm_mean", "gqm_min",
    "slip_peak_m_s", "phases", "controller", "diverged",
)


@pytest.fixture(scope="module")
def short_run():
    """The nominal ball at a constant 1.0 N: lost early in the lift (about 1.2 s simulated); the
    closing at the constant 0.6 rad/s (not the default gentle closing), whose touch is checked."""
    cfg = ScenarioConfig(product=get_product("nominal_ball"),
                         controller=ControllerConfig(constant_force_n=1.0, close_clearance_rad=None))
    return run_scenario(cfg)


@pytest.fixture(scope="module")
def diverged_run():
    """An absurdly soft ball (30 N/m; built directly, past the up-front refusal of sim.config.
    feasibility): its weight sinks it 82 mm, more than its radius, so it is through the box floor
    when the scenario starts -> diverged at t = 0, nothing grasped, so the force and GQM
    statistics have no data (NaN)."""
    soft = BallProduct(product_id="mush", name="Mush", description="", gripper_friction=Friction(1.0, 0.8),
                       mass_kg=0.25, radius_m=0.05, stiffness_n_per_m=30.0, damping_n_s_per_m=1.0)
    return run_scenario(ScenarioConfig(product=soft))


def _grasped(result) -> np.ndarray:
    return np.isin(result.series["phase"], [PHASES.index(p) for p in GRASPED_PHASES])


def test_definitions(short_run):
    m = run_metrics(short_run)
    s = short_run.series
    g = _grasped(short_run)
    assert g.sum() > 1000
    assert m["product"] == "nominal_ball"
    assert m["held"] is False and m["diverged"] is False
    assert m["lost_at_s"] == short_run.lost_at_s and m["lost_reason"] == short_run.lost_reason
    assert m["phases"] == short_run.phases
    assert m["steps"] == short_run.steps and m["sim_time_s"] == short_run.sim_time_s
    assert m["real_time_factor"] == pytest.approx(short_run.sim_time_s / short_run.wall_time_s, rel=1e-12)
    assert m["fn_ref_initial_n"] == 1.0
    # f_n,ref figures: what the controller chose, after the squeeze ramp (which starts from the
    # force the closing fingers touched with, 3.3 N here)
    after = g & (s["phase"] != PHASES.index("squeeze"))
    assert np.nanmax(s["fn_ref"][g & ~after]) > 3.0
    fn = s["fn_ref"][after]
    assert m["fn_ref_peak_n"] == np.nanmax(fn) == 1.0
    assert m["fn_ref_final_n"] == fn[np.isfinite(fn)][-1] == 1.0  # constant force: no adaptation
    assert m["fn_measured_peak_n"] == np.nanmax(s["fn_meas"][g])
    gq = s["gqm"][g]
    assert m["gqm_mean"] == pytest.approx(np.nanmean(gq), rel=1e-12)
    assert m["gqm_min"] == np.nanmin(gq) and m["gqm_peak"] == np.nanmax(gq)
    assert 0.0 < m["gqm_min"] <= m["gqm_mean"] <= m["gqm_peak"] < 1.0
    assert 0.0 <= m["t_percent_gqm_above_95"] <= 100.0
    slip = max(np.nanmax(np.abs(s["slip_f_1"][g])), np.nanmax(np.abs(s["slip_f_2"][g])))
    assert m["slip_peak_m_s"] == slip
    assert m["penetration_peak_m"] == np.nanmax(s["pen_max"])
    assert m["controller"]["constant_force_n"] == 1.0 and m["controller"]["gamma"] == 70.0
    assert m["controller"]["nominal"] == {"mass_kg": 0.25, "radius_m": 0.05, "inertia_kg_m2": pytest.approx(2.5e-4)}
    for key in CLI_KEYS:
        assert key in m, key


def test_excess_ratio(short_run):
    m = run_metrics(short_run)
    assert m["excess_ratio"] == pytest.approx(m["fn_ref_peak_n"] / m["fn_min_kinetic_n"], rel=1e-12)


def test_bounds_are_the_true_items(short_run):
    m = run_metrics(short_run)
    p = short_run.config.product
    b = force_bounds(p.evaluation_mass_kg, p.gripper_friction.mu_static, p.gripper_friction.mu_kinetic)
    assert (m["fn_min_static_n"], m["fn_min_kinetic_n"], m["fn_max_n"]) == (
        b.fn_min_static_n, b.fn_min_kinetic_n, b.fn_max_n)
    assert m["fn_min_static_n"] == pytest.approx(2.4525, abs=1e-12)
    assert m["fn_max_n"] == pytest.approx(5.7375, abs=1e-12)
    assert m["friction"] == {"mu_static": 1.0, "mu_kinetic": 0.8}


def test_bounds_follow_the_runs_friction_and_whole_item_mass(short_run):
    cfg = dataclasses.replace(short_run.config, mu_static=2.0, mu_kinetic=1.6)
    b = item_bounds(dataclasses.replace(short_run, config=cfg))
    assert b.fn_min_static_n == pytest.approx(0.25 * 9.81 / 2.0, rel=1e-12)
    assert b.fn_min_kinetic_n == pytest.approx(0.25 * (9.81 + 2.43) / 1.6, rel=1e-12)
    # the pendulum: the bounds carry the whole item (2 x 0.125 kg), not the gripped ball
    pend = dataclasses.replace(short_run.config, product=get_product("pendulum"))
    b = item_bounds(dataclasses.replace(short_run, config=pend))
    assert b.fn_min_static_n == pytest.approx(0.25 * 9.81, rel=1e-12)


def test_json_standard(short_run):
    m = run_metrics(short_run)
    text = json.dumps(m, allow_nan=False)
    assert json.loads(text) == json.loads(json.dumps(m))


def test_nan_becomes_none(diverged_run):
    assert diverged_run.diverged and not diverged_run.held
    assert diverged_run.diverged_reason.startswith("the item fell through the box floor at t = 0.0000 s")
    m = run_metrics(diverged_run)
    for key in ("fn_ref_peak_n", "fn_ref_final_n", "excess_ratio", "gqm_mean", "gqm_min",
                "slip_peak_m_s", "fn_measured_peak_n", "mass_estimate_final_kg"):
        assert m[key] is None, key
    assert m["diverged"] is True and m["diverged_reason"] == diverged_run.diverged_reason
    json.dumps(m, allow_nan=False)


def test_nan_series_become_none(short_run):
    """A run whose GQM and slip were never finite (e.g. no valid grasp estimate)."""
    s = dict(short_run.series)
    for k in ("gqm", "slip_f_1", "slip_f_2"):
        s[k] = np.full_like(s[k], np.nan)
    m = run_metrics(dataclasses.replace(short_run, series=s))
    assert m["gqm_mean"] is None and m["gqm_min"] is None and m["slip_peak_m_s"] is None
    assert m["t_percent_gqm_above_95"] is None
    assert m["fn_ref_peak_n"] == run_metrics(short_run)["fn_ref_peak_n"]  # untouched series stay
    assert not any(isinstance(v, float) and not math.isfinite(v) for v in m.values())
    json.dumps(m, allow_nan=False)


def test_place_keys_of_a_lost_run(short_run):
    """Every placing metric is reported; a run lost before the place box is not placed, with
    the reason, and has no touch-down (the item never reached the place box floor)."""
    from sim.analysis.placing import PLACE_KEYS

    m = run_metrics(short_run)
    assert set(PLACE_KEYS) <= set(m) and m["scenario"]["place"] is True
    assert m["placed"] is False and m["place_reason"] == "the item was lost"
    assert m["touchdown_true_s"] is None and m["touchdown_detected_s"] is None and m["release_drop_m"] is None
    assert np.all(short_run.series["floor_fn"] == 0.0)


def test_measured_peak_by_phase(short_run):
    """Phase name -> max of fn_meas over that phase's rows (exactly), for every phase from the
    close on that has rows, in phase order; the grasped phases' entries give the overall peak."""
    m = run_metrics(short_run)
    s = short_run.series
    by = m["fn_measured_peak_by_phase"]
    ran = [p for i, p in enumerate(PHASES) if i >= PHASES.index("close") and np.any(s["phase"] == i)]
    assert list(by) == ran and ran[:3] == ["close", "squeeze", "load"]
    for name, peak in by.items():
        assert peak == float(np.nanmax(s["fn_meas"][s["phase"] == PHASES.index(name)])), name
    assert m["fn_measured_peak_n"] == max(v for k, v in by.items() if k in GRASPED_PHASES)
    # the close's peak is the touch, F = d v (sdh_control.closing, C1): 67.8 N s/m times the
    # pad's 49 mm/s at 0.6 rad/s = 3.3 N (0.15 N: the stiffness term of the first ticks)
    d = short_run.config.product.damping_n_s_per_m
    assert by["close"] == pytest.approx(d * 0.049, abs=0.15)


def test_hold_growth_is_the_references_relative_change_over_the_hold():
    """``f_ref,end / f_ref,start - 1`` over the hold's finite rows, exactly; NaN without a hold."""
    from sim.analysis.metrics import hold_growth

    hold, move = PHASES.index("hold"), PHASES.index("transport")
    phase = np.array([move, move, hold, hold, hold, hold])
    ref = np.array([9.0, 4.0, 4.0, np.nan, 4.5, 4.2])
    assert hold_growth({"phase": phase, "fn_ref": ref}) == 4.2 / 4.0 - 1.0
    assert math.isnan(hold_growth({"phase": np.full(4, move), "fn_ref": np.ones(4)}))


def test_no_hold_no_growth(short_run):
    assert run_metrics(short_run)["fn_ref_hold_growth"] is None


@pytest.mark.slow
def test_the_pendulums_reference_does_not_ratchet_over_a_long_hold():
    """Issue 12: held for 10 s above the place box, the defaults' reference grows by less than 5 %
    (measured +3.9 %; the defaults before the dead band +88.9 %) and the item stays held."""
    from sim.config.run_config import resolve

    m = run_metrics(run_scenario(resolve({"product": "pendulum", "hold_s": 10.0, "place": False})))
    assert m["held"] and 0.0 <= m["fn_ref_hold_growth"] < 0.05
