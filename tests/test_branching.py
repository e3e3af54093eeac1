"""sim.branching: runs forked from a shared start equal the same runs from scratch, and the
processes behind them behave (failures, interrupts, the pipe protocol, no leftovers).

Tiny runs (the nominal ball at dt 2 ms with short phases, under a second each).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from multiprocessing.connection import Pipe
from pathlib import Path

import numpy as np
import pytest

from sdh_control.computed_torque import ComputedTorque
from sdh_control.grasp_controller import GraspController
from sdh_control.model import HandModel
from sim.branching import SharedStarts, _await, available
from sim.scenario import run_scenario, same_start
from sim.sweep import build_config, load_results, run_sweep, sweep_from_mapping

BASE = dict(product="nominal_ball", thesis=True, mu_static=2.0, constant_force_n=4.91, dt_s=0.002,
            slip_cutoff_hz=200.0, settle_s=0.05, squeeze_s=0.1, hold_s=0.05)
TEST_PID = os.getpid()
PROC = Path("/proc")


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


def _children() -> list[int]:
    """Processes whose parent is this one (Linux /proc)."""
    out = []
    for d in PROC.iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == os.getpid():
                out.append(int(d.name))
    return out


def _gone(pid: int, timeout_s: float = 5.0) -> bool:
    """True once ``pid`` no longer exists (a reparented zombie is reaped by init)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.02)
    return False


@pytest.fixture
def forking():
    if not hasattr(os, "fork"):
        pytest.skip("branching forks (POSIX)")
    if not available():
        pytest.skip("this test process has other threads (forking is off)")


@pytest.fixture
def linux(forking):
    if not PROC.is_dir():
        pytest.skip("needs /proc")


def test_branched_runs_equal_runs_from_scratch(forking):
    gains = [(100.0, 500.0), (500.0, 500.0), (1.0, 100.0), (10000.0, 0.1)]
    shared = SharedStarts(_whole)
    try:
        got = [shared.run(config(kp=kp, kd=kd)) for kp, kd in gains]
        # the first run of a start goes from scratch; the others fork from one template
        assert (shared.started, shared.forked) == (1, 3)
        start_wall = shared._templates[0].start_wall_s
    finally:
        shared.close()
    assert start_wall > 0
    for (kp, kd), branched in zip(gains, got):
        alone = run_scenario(config(kp=kp, kd=kd))
        assert_same_run(branched, alone)
        assert branched.config.controller.kp == kp and branched.config.controller.kd == kd
    # a forked run's wall time counts the shared start in full
    assert all(r.wall_time_s > start_wall for r in got[1:])


def test_different_starts_get_their_own_templates_and_the_oldest_is_dropped(forking):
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


def test_a_start_that_never_reaches_the_grasp_is_not_shared(forking):
    # fingers that never reach the item: the close phase times out before any grasp
    slow = dict(close_speed_rad_s=0.05, close_timeout_s=0.05)
    shared = SharedStarts(_whole)
    try:
        got = [shared.run(config(kp=kp, **slow)) for kp in (1.0, 2.0, 3.0)]
        assert shared.started == 0 and shared._templates[0].conn is None
    finally:
        shared.close()
    for kp, r in zip((1.0, 2.0, 3.0), got):
        assert r.lost_reason == "fingers closed without feeling the item" and "squeeze" not in r.phases
        assert_same_run(r, run_scenario(config(kp=kp, **slow)))


def _troubled(result, arg):
    """A finish that misbehaves in a forked run only (in the test process it is well)."""
    if os.getpid() != TEST_PID:
        if arg == "die":
            os.kill(os.getpid(), signal.SIGKILL)  # like a segfault in pybullet
        if arg == "raise":
            raise ArithmeticError("finish failed")
        if arg == "unpicklable":
            return lambda: None
        if isinstance(arg, str) and arg.startswith("slow:"):
            Path(arg[5:]).write_text(str(os.getpid()))
            time.sleep(30)
    return result.steps


def test_failures_of_forked_runs(forking):
    shared = SharedStarts(_troubled)
    try:
        steps = shared.run(config(kp=100.0), "ok")  # from scratch
        assert shared.run(config(kp=100.0), "ok") == steps and shared.forked == 1
        # a run whose process dies is simulated again from scratch, here
        assert shared.run(config(kp=100.0), "die") == steps and shared.forked == 1
        with pytest.raises(ArithmeticError, match="finish failed") as err:  # the run's own exception
            shared.run(config(kp=100.0), "raise")
        assert "raised in the forked run" in "".join(getattr(err.value, "__notes__", []))
        with pytest.raises(RuntimeError, match="could not be sent back"):
            shared.run(config(kp=100.0), "unpicklable")
        # the template served all of these and serves the next one
        assert shared.run(config(kp=100.0), "ok") == steps and shared.started == 1
        # a dead template: the run goes from scratch, a new template the time after
        os.kill(shared._templates[0].pid, signal.SIGKILL)
        assert shared.run(config(kp=100.0), "ok") == steps and shared._templates == []
        assert shared.run(config(kp=100.0), "ok") == steps and shared.started == 2
    finally:
        shared.close()


def test_replies_of_earlier_requests_are_dropped():
    theirs, mine = Pipe()
    for msg in (("done", 1, "stale"), ("end", 1, 0), ("end", 2, 9), ("done", 3, "mine"), ("end", 3, 0)):
        theirs.send(msg)
    reply = _await(mine, 3)
    assert reply.answer == ("done", 3, "mine") and reply.status == 0
    theirs.send(("end", 4, 9))  # died without answering
    reply = _await(mine, 4)
    assert reply.answer is None and reply.status == 9


class _Interrupt:
    """Raise KeyboardInterrupt in this process after ``delay_s`` (a Ctrl-C stand-in)."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s

    def __enter__(self):
        def handler(signum, frame):
            raise KeyboardInterrupt

        self.previous = signal.signal(signal.SIGALRM, handler)
        signal.setitimer(signal.ITIMER_REAL, self.delay_s)
        return self

    def __exit__(self, *exc):
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, self.previous)
        return False


def test_an_interrupt_mid_run_stops_the_template_and_the_run(linux, tmp_path):
    shared = SharedStarts(_troubled)
    shared.run(config(kp=100.0), "ok")
    shared.run(config(kp=100.0), "ok")
    template = shared._templates[0].pid
    pid_file = tmp_path / "run.pid"
    with pytest.raises(KeyboardInterrupt), _Interrupt(1.0):
        shared.run(config(kp=100.0), f"slow:{pid_file}")  # sleeps 30 s in its forked process
    assert shared._templates == [] and _gone(template)
    assert pid_file.exists() and _gone(int(pid_file.read_text()))
    assert _children() == []


def test_an_interrupt_while_a_template_starts_leaves_no_process(linux):
    shared = SharedStarts(_whole)
    shared.run(config(kp=100.0))  # from scratch: the next run makes the template
    with pytest.raises(KeyboardInterrupt), _Interrupt(0.01):
        shared.run(config(kp=100.0))
    assert shared._templates == [] and _children() == []
    assert shared.run(config(kp=100.0)).steps > 0  # and the next run still works


def test_close_kill_stops_templates_at_once(forking):
    shared = SharedStarts(_whole)
    shared.run(config())
    shared.run(config(kp=5.0))
    pid = shared._templates[0].pid
    shared.close(kill=True)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    shared.close()  # idempotent


def test_a_template_holds_no_pipe_of_another(linux):
    shared = SharedStarts(_whole)
    try:
        for mu in (2.0, 2.0, 1.5, 1.5):
            shared.run(config(mu_static=mu))
        first, second = shared._templates
        ino = os.fstat(first.conn.fileno()).st_ino  # this process's end of the first template's pipe
        held = set()
        for fd in (PROC / str(second.pid) / "fd").iterdir():
            try:
                held.add(os.stat(fd).st_ino)
            except OSError:
                continue
        assert ino not in held
    finally:
        shared.close()


def test_a_sweep_in_this_process_shares_starts_and_leaves_nothing(linux, tmp_path):
    sw = sweep_from_mapping({"base": BASE, "grid": {"kp": [100.0, 500.0, 1000.0]}})
    out = tmp_path / "s.jsonl"
    import sim.sweep as sweep_mod
    forked = sweep_mod._SHARED.forked
    assert run_sweep(sw, out, workers=1).done == 3
    assert _children() == []
    assert sweep_mod._SHARED.forked == forked + 2 and sweep_mod._SHARED._templates == []
    for rec in load_results(out):
        alone = sweep_mod._record_of(run_scenario(config(kp=rec["params"]["kp"])), sw.samples)
        strip = lambda m: {k: v for k, v in m.items() if k not in ("wall_time_s", "real_time_factor")}
        assert strip(rec["metrics"]) == strip(alone["metrics"])
        assert rec["gqm_series"] == alone["gqm_series"] and rec["t_series"] == alone["t_series"]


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
