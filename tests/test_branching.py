"""sim.branching: runs forked from a shared start equal the same runs from scratch.

Tiny runs (the nominal ball at dt 2 ms with short phases, under a second each).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading

import numpy as np
import pytest

from sdh_control.computed_torque import ComputedTorque
from sdh_control.grasp_controller import GraspController
from sdh_control.model import HandModel
from sim.branching import SharedStarts, available
from sim.scenario import run_scenario, same_start
from sim.sweep import build_config

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="branching forks (POSIX)")

BASE = dict(product="nominal_ball", thesis=True, mu_static=2.0, constant_force_n=4.91, dt_s=0.002,
            slip_cutoff_hz=200.0, settle_s=0.05, squeeze_s=0.1, hold_s=0.05)


def config(**changes):
    return build_config({**BASE, **changes})


def _whole(result, arg):
    return result


def assert_same_run(a, b) -> None:
    """Every recorded series bit-equal, and the outcome, phases and configuration."""
    assert set(a.series) == set(b.series)
    for k in b.series:
        assert np.array_equal(a.series[k], b.series[k], equal_nan=True), k
    assert (a.held, a.lost_at_s, a.lost_reason, a.diverged, a.steps, a.phases, a.config) == (
        b.held, b.lost_at_s, b.lost_reason, b.diverged, b.steps, b.phases, b.config)


@pytest.fixture(autouse=True)
def _single_thread():
    if not available():
        pytest.skip("this test process has other threads (forking is off)")


def test_branched_runs_equal_runs_from_scratch():
    gains = [(100.0, 500.0), (500.0, 500.0), (1.0, 100.0), (10000.0, 0.1)]
    shared = SharedStarts(_whole)
    try:
        got = [shared.run(config(kp=kp, kd=kd)) for kp, kd in gains]
        # the first run of a start goes from scratch; the others fork from one template
        assert shared.started == 1
    finally:
        shared.close()
    for (kp, kd), branched in zip(gains, got):
        alone = run_scenario(config(kp=kp, kd=kd))
        assert_same_run(branched, alone)
        assert branched.config.controller.kp == kp and branched.config.controller.kd == kd
        # a branched run's wall time counts the shared start
        assert branched.wall_time_s > 0


def test_different_starts_get_their_own_templates_and_the_oldest_is_dropped():
    shared = SharedStarts(lambda r, arg: (r.config.mu_static, r.held, r.steps), size=1)
    try:
        for mu in (2.0, 2.0, 1.5, 1.5, 2.0, 2.0):
            out = shared.run(config(mu_static=mu, kp=200.0))
            alone = run_scenario(config(mu_static=mu, kp=200.0))
            assert out == (mu, alone.held, alone.steps)
        assert shared.started == 3 and len(shared._templates) == 1
    finally:
        shared.close()
    assert shared._templates == []


def test_a_run_that_ends_before_its_grasp_is_simulated_from_scratch():
    # fingers that never reach the item: the close phase times out before any grasp
    slow = dict(close_speed_rad_s=0.05, close_timeout_s=0.05)
    shared = SharedStarts(_whole)
    try:
        got = [shared.run(config(kp=kp, **slow)) for kp in (1.0, 2.0, 3.0)]
        assert shared.started == 1 and shared._templates[0].conn is None
    finally:
        shared.close()
    for kp, r in zip((1.0, 2.0, 3.0), got):
        assert r.lost_reason == "fingers closed without feeling the item" and "squeeze" not in r.phases
        assert_same_run(r, run_scenario(config(kp=kp, **slow)))


def _deadly(result, arg):
    if arg == "die":
        os.kill(os.getpid(), signal.SIGKILL)  # like a segfault in pybullet
    if arg == "raise":
        raise ArithmeticError("finish failed")
    return result.steps


def test_a_dying_run_is_reported_and_the_template_serves_the_next():
    shared = SharedStarts(_deadly)
    try:
        steps = shared.run(config(kp=100.0), "ok")  # from scratch
        assert shared.run(config(kp=100.0), "ok") == steps  # forked
        with pytest.raises(RuntimeError, match="died .*signal 9"):
            shared.run(config(kp=100.0), "die")
        with pytest.raises(ArithmeticError, match="finish failed"):  # the run's own exception
            shared.run(config(kp=100.0), "raise")
        assert shared.run(config(kp=100.0), "ok") == steps and shared.started == 1
    finally:
        shared.close()


def test_close_kill_stops_templates_at_once():
    shared = SharedStarts(_whole)
    shared.run(config())
    shared.run(config(kp=5.0))
    pid = shared._templates[0].pid
    shared.close(kill=True)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    shared.close()  # idempotent


def test_with_threads_runs_go_from_scratch():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert not available()
        shared = SharedStarts(_whole)
        r = [shared.run(config(kp=kp)) for kp in (1.0, 2.0)]
        assert shared.started == 0 and r[1].config.controller.kp == 2.0
    finally:
        stop.set()
        thread.join()


def test_same_start_allows_only_the_gains_to_differ():
    base = config()
    assert same_start(base, config(kp=1.0, kd=2.0))
    assert not same_start(base, config(mu_static=1.0))
    assert not same_start(base, config(gamma=10.0))
    assert not same_start(base, dataclasses.replace(base, hold_s=1.0))
    with pytest.raises(ValueError, match="only controller.kp and controller.kd"):
        run_scenario(base, branch=lambda wall: (config(mu_static=1.0), wall))


def test_retuned_gains_are_validated_and_used():
    ctl = GraspController(HandModel())
    ctl.set_gains(250.0, 750.0)
    assert (ctl.config.kp, ctl.config.kd) == (250.0, 750.0)
    assert np.array_equal(ctl.ct._kp, [250.0] * 3) and np.array_equal(ctl.ct._kd, [750.0] * 3)
    with pytest.raises(ValueError, match="kp"):
        ctl.set_gains(-1.0, 1.0)
    assert ctl.config.kp == 250.0  # unchanged by the refused call
    with pytest.raises(ValueError, match="CTGains"):
        ComputedTorque(HandModel()).set_gains((1.0, 2.0))
