"""The grip-controller comparison (sim.batch.grip_compare): the limit rule, the table's
counts and medians, and the rows built for every item and controller (the simulation replaced
by a recorded outcome)."""

from __future__ import annotations

import statistics

import pytest

from sim.batch import grip_compare
from sim.batch.grip_compare import CONTROLLERS, ORACLE_LIMIT_FACTOR, compare_grips, grip_table, item_limit
from sim.batch.oracle import OracleResult


def test_the_limit_is_f_n_max_or_above_it_1_15_times_the_oracle() -> None:
    assert item_limit(5.74, 3.47) == 5.74
    assert item_limit(5.74, None) == 5.74
    assert item_limit(5.74, 7.58) == pytest.approx(ORACLE_LIMIT_FACTOR * 7.58, rel=1e-12)
    assert ORACLE_LIMIT_FACTOR == 1.15


def test_rows_for_every_item_and_controller_and_the_oracle(monkeypatch) -> None:
    seen, picked = [], []

    def fake(job):
        config, picks = job
        seen.append(config)
        picked.append(picks)
        c = config.controller
        peak = 5.0 if c.constant_force_n is None else 1.3 * c.constant_force_n
        return {"held": c.constant_force_n is None or c.constant_force_n > 2.0, "placed": True,
                "fn_measured_peak_n": peak, "fn_max_n": 5.7375, "lost_at_s": None, "diverged": False}

    monkeypatch.setattr(grip_compare, "_run", fake)
    oracle = OracleResult("nominal_ball", oracle_n=3.47, fn_measured_peak_n=3.52, fn_max_n=5.7375)
    rows = compare_grips(["nominal_ball"], {"nominal_ball": oracle})
    assert [r["controller"] for r in rows] == [*CONTROLLERS, "oracle (constant)"]
    assert len(seen) == len(CONTROLLERS)
    by = {r["controller"]: r for r in rows}
    # the baselines know the item: f_n,min,stat = m g / mu_s, f_n,min,kin = m (g + a) / mu_k
    assert seen[0].controller.constant_force_n == pytest.approx(0.25 * 9.81 / 1.0, rel=1e-12)
    assert seen[1].controller.constant_force_n == pytest.approx(0.25 * (9.81 + 2.43) / 0.8, rel=1e-12)
    assert by["constant f_n,min,stat"]["held"] is True and by["defaults"]["peak_over_oracle"] == pytest.approx(5.0 / 3.47)
    assert by["oracle (constant)"]["peak_over_limit"] == pytest.approx(3.52 / 5.7375)
    assert seen[2].controller.gamma == 50.0 and seen[2].sequence.load_phase is True  # the thesis' ESC, our pick
    names = list(CONTROLLERS)
    prev, new = seen[names.index("previous defaults")].controller, seen[names.index("defaults")].controller
    assert (prev.reference_is_total_normal, prev.close_clearance_rad) == (False, None)
    assert (new.reference_is_total_normal, new.close_clearance_rad) == (True, 0.25)
    # the memory row is the second of two picks of the defaults; every other row one pick
    assert picked == [2 if n == "defaults with memory" else 1 for n in names]
    assert seen[names.index("defaults with memory")] == seen[names.index("defaults")]


def test_table_counts_and_medians_over_held_items() -> None:
    rows = [
        {"product": p, "controller": "c", "held": h, "placed": None, "fn_measured_peak_n": pk, "limit_n": 5.0,
         "oracle_n": 2.0, "peak_over_limit": pk / 5.0, "peak_over_oracle": pk / 2.0}
        for p, h, pk in (("a", True, 4.0), ("b", True, 6.0), ("c", False, 1.0), ("d", True, 3.0))
    ]
    text = grip_table(rows)
    median = statistics.median([2.0, 3.0, 1.5])  # the lost item's 0.5 is left out
    assert f"| c | 3/4 | 2/4 | {median:.2f} |" in text
    assert text.count("\n| a | c | yes |") == 1 and "| c | c | no |" in text


def test_the_figure_draws_every_row_with_a_peak(tmp_path) -> None:
    rows = [{"product": p, "controller": c, "held": h, "peak_over_limit": v}
            for p, c, h, v in (("a", "x", True, 0.8), ("a", "y", False, 0.4), ("b", "x", True, 1.6), ("b", "y", True, None))]
    path = grip_compare.grip_figure(rows, tmp_path / "g.png")
    assert path.stat().st_size > 10_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
