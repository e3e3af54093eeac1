"""Smoke test of the benchmark: it runs and reports every figure the issue asks for.
No timed assertions (machines are noisy); only structure and consistency."""

from __future__ import annotations

import json

import pytest

from sim import bench


@pytest.mark.slow
def test_bench_quick_reports_all_figures(capsys) -> None:
    assert bench.main(["--quick", "--json", "-"]) == 0
    res = json.loads(capsys.readouterr().out)
    for key in ("bare_step_us", "loop_step_us", "overhead_ratio", "real_time_factor", "sweep_runs_per_min", "peak_rss_mb"):
        assert key in res
    assert res["bare_step_us"] > 0
    # the loop includes the bare step, so the ratio is at least 1
    assert res["overhead_ratio"] >= 1.0
    assert res["loop_step_us"] == pytest.approx(sum(res["stages_us"].values()), rel=1e-9)
    assert res["real_time_factor"]["nominal_ball@2000"] > 0
    assert res["sweep_runs_per_min"]["1"] > 0
    assert res["peak_rss_mb"] > 10
    # the I/O floor: fingers pressed on the ball (two pad contacts at least), ratio above 1
    assert res["io_floor_contacts"] >= 2
    assert res["floor_ratio"] == pytest.approx((res["io_floor_us"] + res["io_floor_step_us"]) / res["io_floor_step_us"])
    assert res["floor_ratio"] > 1.0
    assert res["stack_floor_ratio"] == pytest.approx(
        (res["io_floor_us"] + res["model_floor_us"] + res["io_floor_step_us"]) / res["io_floor_step_us"])
    assert res["stack_floor_ratio"] > res["floor_ratio"]
    assert res["overhead_floor_ratio"] == pytest.approx(
        (res["bare_step_us"] + res["io_floor_us"] + res["model_floor_us"]) / res["bare_step_us"])
    b = res["beyond_step_us"]  # the parts add up to the loop's cost beyond the step
    assert b["pybullet_io"] + b["pinocchio"] + b["rest"] == pytest.approx(res["loop_step_us"] - res["bare_step_us"])
    assert b["allowed"] == res["bare_step_us"]


def test_beyond_step_splits_the_overhead() -> None:
    figures = {"loop_step_us": 170.0, "bare_step_us": 40.0, "io_floor_us": 16.0, "model_floor_us": 15.0}
    assert bench.beyond_step(figures) == {"pybullet_io": 16.0, "pinocchio": 15.0, "rest": 99.0, "allowed": 40.0}


def test_io_floor_grips_the_ball_and_measures_positive_costs() -> None:
    res = bench.measure_io_floor(repeats=1, steps=50)
    assert res["io_floor_contacts"] >= 2  # both fingers touch
    assert res["io_floor_us"] > 0 and res["io_floor_step_us"] > 0 and res["model_floor_us"] > 0


def test_bench_rejects_bad_repeats(capsys) -> None:
    assert bench.main(["--repeats", "0"]) == 2
    assert "repeats" in capsys.readouterr().err
