"""The closed-loop pick and place (sim.run.scenario): physics-necessary outcomes, the defaults on
the inventory, determinism.

Fast core (default suite): one full pick of the nominal ball with the defaults and two short
runs that lose it. Everything else runs full picks and is marked ``slow``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdh_control.computed_torque import ComputedTorque, grip_internal_force
from sdh_control.config import ControllerConfig
from sdh_control.grasp import force_bounds, internal_force_in_null_space
from sdh_control.grasp_kinematics import grasp_kinematics
from sdh_control.model import HandModel, PadPoint
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PHASES
from sim.analysis.metrics import run_metrics
from sim.config.scenario_config import ScenarioConfig
from sim.physics.products import get_product, product_ids
from sim.run.scenario import run_scenario

NOMINAL = get_product("nominal_ball")
BOUNDS = force_bounds(NOMINAL.evaluation_mass_kg, NOMINAL.gripper_friction.mu_static,
                      NOMINAL.gripper_friction.mu_kinetic)  # 2.45 N, 3.82 N, 5.74 N
WEAK_N = 1.0  # constant grip force well below m g / mu_s = 2.45 N
ITEMS = [p for p in product_ids() if "net" not in p]  # every ball and the pendulum
NOT_HELD: dict[str, str] = {}  # every ball and the pendulum are held with the defaults


#: these tests check the pick up to the hold above the place box (placing: tests/test_placing.py)
HOLD = SequenceConfig(place=False)


def _run(**controller) -> object:
    return run_scenario(ScenarioConfig(product=NOMINAL, controller=ControllerConfig(**controller), sequence=HOLD))


@pytest.fixture(scope="module")
def nominal():
    """The nominal ball with every default but the placing (the main command's run up to the hold)."""
    return run_scenario(ScenarioConfig(product=NOMINAL, sequence=HOLD))


@pytest.fixture(scope="module")
def weak():
    return _run(constant_force_n=WEAK_N)


def _rows(result, phase: str) -> np.ndarray:
    return result.series["phase"] == PHASES.index(phase)


# ------------------------------------------------------------------ physics-necessary outcomes


def test_weak_constant_force_loses_the_ball_during_the_lift(weak):
    assert WEAK_N < 0.5 * BOUNDS.fn_min_static_n  # the premise: friction cannot carry m g
    assert not weak.held and not weak.diverged
    assert weak.lost_at_s is not None
    # lost once the floor no longer carries it: in the load phase (tugs, lift-off) or the
    # transport, never before the palm moves
    assert weak.phases["load"] <= weak.lost_at_s < weak.phases.get("hold", math.inf)
    s = weak.series
    assert np.all(s["fn_ref"][_rows(weak, "load")] == WEAK_N)  # no adaptation


def test_defaults_hold_the_nominal_ball_below_fn_max(nominal):
    assert nominal.held and not nominal.diverged and nominal.lost_at_s is None
    assert list(nominal.phases) == ["settle", "close", "squeeze", "load", "transport", "hold"]
    assert list(nominal.phases.values()) == sorted(nominal.phases.values())
    m = run_metrics(nominal)
    # peak reference within the human margin (f_n,max 5.74 N) and at least the kinetic minimum
    # it needed to survive the transport (3.82 N)
    assert m["fn_ref_peak_n"] <= BOUNDS.fn_max_n
    assert m["fn_ref_peak_n"] >= BOUNDS.fn_min_kinetic_n
    # the seeking never lowers its reference (the load phase's); in the move the applied one is
    # the larger of it and the feed-forward kappa f_lift max(1, |g + a_z| / g) (eq. RF2), so it
    # never drops below kappa times the lift-off's and ends at or below its peak
    fn, phase = nominal.series["fn_ref"], nominal.series["phase"]
    load, move = fn[phase == PHASES.index("load")], fn[phase >= PHASES.index("transport")]
    assert np.all(np.diff(load) >= 0.0)
    kappa = ControllerConfig().feedforward_margin
    assert move.min() >= kappa * load[-1] - 1e-12 and move.max() > move[-1] >= move.min()


def test_every_grasp_row_has_a_reference_and_the_squeeze_ramps_from_the_felt_force(nominal):
    """Rows are recorded with the phase their controller output belongs to: the step on which
    the fingers close on the item is a close row (no reference), and the squeeze starts from
    the force felt at that moment, but not below the squeeze floor (the ramp's start), and ends
    at f_n,init."""
    s = nominal.series
    sq = _rows(nominal, "squeeze")
    assert np.all(np.isnan(s["fn_ref"][s["phase"] < PHASES.index("squeeze")]))
    assert np.all(np.isfinite(s["fn_ref"][s["phase"] >= PHASES.index("squeeze")]))
    first = np.flatnonzero(sq)[0]
    start = max(s["fn_meas"][first - 1], ControllerConfig().squeeze_start_min_n)  # the gentle touch: 0.45 N
    assert s["fn_ref"][first] == pytest.approx(start, abs=0.05)  # ramp start [N]
    assert s["fn_ref"][np.flatnonzero(sq)[-1]] == pytest.approx(ControllerConfig().fn_init_n, abs=1e-9)


@pytest.mark.parametrize("phase", ["squeeze", "load_top", "hold"])
def test_internal_force_does_not_push_the_item_sideways(nominal, phase):
    """With the palm still the item stays on the palm centre line (measured: squeeze 6e-11 m,
    top of the lift 1e-10 m, hold 2.4e-5 m): tolerance 1 mm."""
    s = nominal.series
    if phase == "load_top":  # the pause at the top of the lift: item in the air, palm still
        load = _rows(nominal, "load")
        rows = load & (np.abs(s["palm_z"] - s["palm_z"][load].max()) < 1e-6)
    else:
        rows = _rows(nominal, phase)
    assert rows.sum() > 100
    dx = s["item_x"][rows] - s["palm_x"][rows]
    assert np.max(np.abs(dx)) < 1e-3


def _recorded_grasp(model: HandModel, s: dict, i: int):
    """Contacts (pad points) of recorded row ``i``, from the true contact points."""
    q = np.array([s["palm_x"][i], s["palm_z"][i], s["q_1"][i], s["q_2"][i], s["q_3"][i], s["q_4"][i]])
    model.update(q)
    contacts = []
    for f in (1, 2):
        point = np.array([s[f"c{f}_x"][i], 0.0, s[f"c{f}_z"][i]])
        best = None
        for pad in (f"f{f}_proximal_pad", f"f{f}_distal_pad"):
            local = model.placement(pad).actInv(point)
            if best is None or abs(local[0]) < abs(best[1][0]):
                best = (pad, local)
        assert abs(best[1][0]) < 1e-3  # the contact lies on that pad's face
        contacts.append(PadPoint(best[0], float(best[1][1])))
    return q, (contacts[0], contacts[1])


def test_grip_internal_force_is_in_the_null_space_on_recorded_grasps(nominal):
    """f_int(f_n,ref) of recorded grasps (squeeze to hold) gives no object wrench:
    |G f_int| < 1e-9 (1 + |f_int|); the computed torque's object wrench does not depend on
    f_n,ref, only the contact forces do, by exactly f_int."""
    model = HandModel()
    ct = ComputedTorque(model)
    s = nominal.series
    ok = (s["phase"] >= PHASES.index("squeeze")) & np.isfinite(s["fn_ref"])
    ok &= np.isfinite(s["c1_x"]) & np.isfinite(s["c2_x"])
    rows = np.flatnonzero(ok)[np.linspace(0, ok.sum() - 1, 25).astype(int)]
    for i in rows:
        q, contacts = _recorded_grasp(model, s, i)
        centre = np.array([s["item_x"][i], 0.0, s["item_z"][i]])
        kin = grasp_kinematics(model, contacts, centre)
        fn = float(s["fn_ref"][i])
        f_int = grip_internal_force(kin, fn)
        assert internal_force_in_null_space(kin.G, f_int, tol=1e-9)
        assert np.linalg.norm(kin.G @ f_int) < 1e-9
        assert f_int[0] + f_int[2] == pytest.approx(fn, abs=1e-12)  # the squeeze is f_n,ref
        assert min(f_int[0], f_int[2]) > 0.0
        d = kin.points[1] - kin.points[0]
        x = np.array([centre[0], centre[2], math.atan2(d[2], d[0])])
        zero = np.zeros(3)
        args = (q, np.zeros(6), contacts, x, zero, x, zero, zero)
        r0 = ct.compute(*args, 0.0, kinematics=kin)
        r1 = ct.compute(*args, fn, kinematics=kin)
        np.testing.assert_allclose(r1.wrench, r0.wrench, atol=1e-12)
        np.testing.assert_allclose(r1.contact_forces - r0.contact_forces, f_int, atol=1e-12)
        np.testing.assert_allclose(kin.G @ (r1.contact_forces - r0.contact_forces), 0.0, atol=1e-9)


@pytest.mark.slow
def test_constant_max_force_holds_the_ball():
    """1.5 f_n,min,kin = 5.74 N, constant, no adaptation: held."""
    r = _run(constant_force_n=BOUNDS.fn_max_n)
    assert r.held and not r.diverged
    fn = r.series["fn_ref"][r.series["phase"] >= PHASES.index("load")]
    assert np.all(fn == BOUNDS.fn_max_n)


# ------------------------------------------------------------------ defaults on the inventory


def test_inventory_selection():
    assert len(ITEMS) == 12 and "pendulum" in ITEMS and "nominal_ball" in ITEMS
    assert set(NOT_HELD) <= set(ITEMS)


@pytest.mark.slow
@pytest.mark.parametrize(
    "product_id",
    [pytest.param(p, marks=pytest.mark.xfail(strict=True, reason=NOT_HELD[p])) if p in NOT_HELD else p
     for p in ITEMS],
)
def test_defaults_hold_every_item(product_id, request):
    if product_id == "nominal_ball":
        r = request.getfixturevalue("nominal")
    else:
        r = run_scenario(ScenarioConfig(product=get_product(product_id), sequence=HOLD))
    assert not r.diverged, r.diverged_reason
    assert r.held, f"lost at {r.lost_at_s} s: {r.lost_reason}"


# ------------------------------------------------------------------ determinism

_VOLATILE = ("wall_time_s", "real_time_factor")


def _assert_same(a, b) -> None:
    ma, mb = run_metrics(a), run_metrics(b)
    for k in _VOLATILE:
        ma.pop(k)
        mb.pop(k)
    assert ma == mb
    assert a.series.keys() == b.series.keys()
    for k in a.series:
        x, y = a.series[k], b.series[k]
        assert x.shape == y.shape and x.dtype == y.dtype, k
        assert np.array_equal(x, y, equal_nan=True), k
        assert x.tobytes() == y.tobytes(), k  # bit-identical, NaN payloads and signs included
    assert (a.steps, a.phases, a.lost_at_s, a.reanchors) == (b.steps, b.phases, b.lost_at_s, b.reanchors)


def test_same_inputs_same_outputs_short_run(weak):
    _assert_same(weak, _run(constant_force_n=WEAK_N))


@pytest.mark.slow
def test_same_inputs_same_outputs_full_pick(nominal):
    _assert_same(nominal, run_scenario(ScenarioConfig(product=NOMINAL, sequence=HOLD)))


def test_load_tugs_validation() -> None:
    with pytest.raises(ValueError, match="load_tugs"):
        SequenceConfig(load_tugs=-1)
    with pytest.raises(ValueError, match="load_tug_accel_m_s2"):
        SequenceConfig(load_tugs=1, load_tug_accel_m_s2=float("nan"))
    with pytest.raises(ValueError, match="load_tug_slip_m"):
        SequenceConfig(load_tugs=1, load_tug_slip_m=0.0)
