"""Product memory (sdh_control.memory, eq. M1): learned from a finished sequence, applied to
the next pick's controller; and two real picks of one item (``sim.pick --repeat 2``)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

from sdh_control.config import ControllerConfig
from sdh_control.memory import ProductMemory, start_config
from sdh_control.sequencer import Status


def _sequence(fn, mass=0.3, status=Status.DONE, seek=math.inf, constant=None):
    return SimpleNamespace(fn_transport_end_n=fn, status=status,
                           controller=SimpleNamespace(mass=SimpleNamespace(mass_kg=mass), esc=SimpleNamespace(fn_ref_n=seek),
                                                      config=SimpleNamespace(constant_force_n=constant)))


def test_learn_takes_the_transport_end_reference_and_the_mass_estimate():
    m = ProductMemory.learn(_sequence(4.2, 0.31))
    assert (m.mass_kg, m.fn_ref_n, m.picks) == (0.31, 4.2, 1)
    assert ProductMemory.learn(_sequence(3.0), previous=m).picks == 2


def test_learn_takes_the_seeking_s_reference_below_the_feed_forward_s():
    """The transport ended at 4.96 N with the feed-forward's load ratio on top of the seeking's
    3.62 N: the memory keeps 3.62 N; a constant reference keeps the applied one."""
    assert ProductMemory.learn(_sequence(4.96, seek=3.62)).fn_ref_n == 3.62
    assert ProductMemory.learn(_sequence(3.82, seek=0.5, constant=3.82)).fn_ref_n == 3.82


@pytest.mark.parametrize("fn", [None, math.nan, 0.0, -1.0])
def test_a_pick_without_a_holding_reference_learns_nothing(fn):
    assert ProductMemory.learn(_sequence(fn)) is None


@pytest.mark.parametrize("kw, name", [({"mass_kg": 0.0, "fn_ref_n": 1.0}, "mass_kg"),
                                      ({"mass_kg": 0.1, "fn_ref_n": math.nan}, "fn_ref_n"),
                                      ({"mass_kg": 0.1, "fn_ref_n": 1.0, "picks": 0}, "picks")])
def test_memory_refuses_bad_values(kw, name):
    with pytest.raises(ValueError, match=name):
        ProductMemory(**kw)


def test_start_config_is_eq_m1():
    """fn_init = descent * learned reference (exactly), the nominal mass (and with it the solid
    ball's inertia 2/5 m r^2) the learned mass; every other field unchanged."""
    base = ControllerConfig(memory_descent=0.75, gamma=70.0)
    cfg = start_config(base, ProductMemory(mass_kg=0.4, fn_ref_n=6.0))
    assert cfg.fn_init_n == pytest.approx(4.5, rel=1e-15)
    assert cfg.nominal.mass_kg == 0.4
    assert cfg.nominal.inertia_kg_m2 == pytest.approx(0.4 * 0.4 * base.nominal.radius_m**2, rel=1e-15)
    assert cfg.gamma == 70.0 and cfg.kp == base.kp and cfg.memory_descent == 0.75


def test_memory_descent_must_be_positive():
    with pytest.raises(ValueError, match="memory_descent"):
        ControllerConfig(memory_descent=0.0)


def test_sequence_reports_no_transport_end_before_it_or_after_a_loss():
    from sdh_control.grasp_controller import GraspController
    from sdh_control.model import HandModel
    from sdh_control.sequencer import Phase, PickSequence

    seq = PickSequence(GraspController(HandModel()), (0.0, 0.3))
    assert seq.fn_transport_end_n is None
    seq.phase = Phase.LOWER
    assert seq.fn_transport_end_n is None  # the lowering has not begun: no reference held yet
    seq._fn_hold = 3.0  # as the lowering's start sets it
    assert seq.fn_transport_end_n == 3.0
    seq.status = Status.LOST
    assert seq.fn_transport_end_n is None


def test_repeat_two_picks_start_the_second_from_the_first(capsys):
    """The second pick of the nominal ball starts at memory_descent x the first's transport-end
    reference (to 1e-12) with the first's mass estimate, and both are in the JSON."""
    from sim import pick

    assert pick.main(["--product", "nominal_ball", "--repeat", "2", "--no-place", "--json", "-", "--quiet"]) == 0
    m = json.loads(capsys.readouterr().out)
    (second,) = m["repeats"]
    assert m["held"] and second["held"]
    assert m["memory_fn_ref_n"] > 0 and second["memory_fn_ref_n"] > 0
    descent = ControllerConfig.memory_descent
    assert second["controller"]["fn_init_n"] == pytest.approx(descent * m["memory_fn_ref_n"], rel=1e-12)
    assert second["controller"]["nominal"]["mass_kg"] == pytest.approx(m["memory_mass_kg"], rel=1e-12)
    # without placing the memory is the hold's last reference, or the seeking's own below it
    # (the feed-forward, eq. RF2, holds the applied one at kappa times the lift-off's at rest)
    kappa = ControllerConfig.feedforward_margin
    assert m["memory_fn_ref_n"] == pytest.approx(m["fn_ref_final_n"] / kappa, rel=1e-9)
