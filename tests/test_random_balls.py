"""Seeded random balls (sim.physics.random_balls): deterministic, inside their ranges (log-
uniform draws cover both ends of a decade), a product file that reads back equal and is never
replaced by other balls."""

from __future__ import annotations

import math

import pytest

from sim.physics.random_balls import RandomBallRanges, random_ball_file, random_balls


def test_same_seed_same_balls_inside_the_ranges() -> None:
    a, b = random_balls(200, 7), random_balls(200, 7)
    assert a == b and random_balls(5, 8) != random_balls(5, 7)
    r = RandomBallRanges()
    masses = [x.mass_kg for x in a.values()]
    for ball in a.values():
        assert r.mass_kg[0] <= ball.mass_kg <= r.mass_kg[1]
        assert r.radius_m[0] <= ball.radius_m <= r.radius_m[1]
        assert r.stiffness_n_per_m[0] <= ball.stiffness_n_per_m <= r.stiffness_n_per_m[1]
        assert r.damping_n_s_per_m[0] <= ball.damping_n_s_per_m <= r.damping_n_s_per_m[1]
    # log-uniform: the median mass is the geometric mean of the range, within 15 % for 200 draws
    assert sorted(masses)[100] == pytest.approx(math.sqrt(0.03 * 1.0), rel=0.15)


def test_file_round_trip_and_never_replaced(tmp_path) -> None:
    from sim.physics.products import load_product_file

    path = random_ball_file(tmp_path / "balls.toml", 4, 3)
    assert load_product_file(path) == random_balls(4, 3)
    assert random_ball_file(path, 4, 3) == path  # the same balls: kept
    with pytest.raises(ValueError, match="does not hold"):
        random_ball_file(path, 4, 4)


def test_bad_ranges_and_counts_are_refused() -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        RandomBallRanges(mass_kg=(1.0, 0.1))
    with pytest.raises(ValueError, match="count"):
        random_balls(0, 1)


# ------------------------------------------------------------------ the generalisation check

#: the grip issue's target on 20 seeded random balls: all held, at least 19 within f_n,max
TARGET_HELD, TARGET_WITHIN = 20, 19
#: measured with the defaults of the third change of 2026-12-18 (docs/results.md, RANDOM): 17
#: held (the 31-32 mm, 0.6-0.65 kg balls are lost at the first tug: their contact sits 3.5 mm
#: from the distal pad's end, where the COP stops; and the 0.62 kg, 1510 N/m ball), 16 within
MEASURED_HELD, MEASURED_WITHIN = 17, 16


@pytest.fixture(scope="module")
def random_picks(tmp_path_factory):
    """The 20 seeded random balls (seed 0) of RANDOM, each picked once with the defaults:
    (held, peak measured grip from first contact / f_n,max) per ball."""
    from sim.batch.pool import run_batch
    from sim.config.run_config import resolve

    path = random_ball_file(tmp_path_factory.mktemp("random") / "balls.toml", 20, 0)
    configs = [resolve({"product_file": str(path), "product": pid}) for pid in random_balls(20, 0)]
    out: dict[int, tuple[bool, float]] = {}
    run_batch(_held_and_peak_ratio, configs, out.__setitem__, workers=2)
    return [out[i] for i in range(len(configs))]


def _held_and_peak_ratio(cfg) -> tuple[bool, float]:
    """One pick: held, and the measured grip's peak from first contact over f_n,max."""
    from sim.analysis.metrics import peak_from_first_contact, run_metrics
    from sim.run.scenario import run_scenario

    m = run_metrics(run_scenario(cfg))
    return bool(m["held"]), (peak_from_first_contact(m) or 0.0) / m["fn_max_n"]


@pytest.mark.slow
def test_random_balls_hold_at_least_what_was_measured(random_picks) -> None:
    """No regression from the measured generalisation (a count, exact: the runs are
    deterministic): at least 17 of 20 held and 16 within f_n,max."""
    held = sum(h for h, _ in random_picks)
    within = sum(h and r <= 1.0 for h, r in random_picks)
    assert held >= MEASURED_HELD and within >= MEASURED_WITHIN


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the grip issue's target is not reached: measured 17 held, 16 within")
def test_random_balls_all_held_and_19_within_their_limit(random_picks) -> None:
    """The grip issue's generalisation target (strict xfail: it fails loudly once reached)."""
    assert sum(h for h, _ in random_picks) == TARGET_HELD
    assert sum(h and r <= 1.0 for h, r in random_picks) >= TARGET_WITHIN
