"""Runs that share their start: a pick forked where the grasp starts (sweeps over the gains).

Runs whose configurations differ only in the computed-torque gains (``controller.kp``,
``controller.kd``; :func:`sim.scenario.same_start`) are identical until the fingers have
closed on the item and the grasp starts: the gains act only from then on. In the thesis' E1
(195 gain pairs) that start is 0.52 s of the 3.4 s simulated and about 0.12 s of wall time
per run, world building and the item's settling included.

:class:`SharedStarts` simulates such a start once and keeps it paused in a forked *template*
process. Each run is then a fork of the template: it sets its gains and simulates the rest,
and only ``finish(result, arg)`` (small: a sweep's record) comes back through a pipe. A fork
copies the whole process, pybullet's in-process DIRECT physics server included, so a
branched run is bit-identical to the same run from scratch (tested on every series of the
run). pybullet's ``saveState``/``restoreState`` would be cheaper but does not promise that.

Forking needs POSIX and a process without other Python threads (:func:`available`; native
thread pools must be fork-safe, as OpenBLAS is); where it is not available (Windows, a Dask
worker's thread pool) runs are simulated from scratch, with the same results. A branched
run's ``wall_time_s`` counts the shared start in full, as if it had run alone.

The protocol: every request carries a sequence number. The run's process answers with it
(its result, or the exception it raised), then the template reports the run's exit status
with it; the caller returns only on the template's report and drops anything older, so a
reply can never be taken for another run's. A run whose process dies before answering (a
crash in C code, a kill) is simulated again from scratch in the caller, so a crash takes the
same path as without sharing. Templates and runs die with the process that made them (Linux:
``PR_SET_PDEATHSIG``; elsewhere a template exits at end of file on its pipe once idle).
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import threading
import traceback
import weakref
from dataclasses import dataclass
from multiprocessing.connection import Connection, Pipe
from typing import Any, Callable

from sim.scenario import RunResult, ScenarioConfig, run_scenario, same_start

__all__ = ["SharedStarts", "available"]


def available() -> bool:
    """True when this process can fork safely: POSIX and no other Python thread."""
    return hasattr(os, "fork") and threading.active_count() == 1


@dataclass
class _Template:
    config: ScenarioConfig  # the configuration whose start it holds
    pid: int = 0
    conn: Connection | None = None  # None: not shareable (the start never reaches the grasp)
    start_wall_s: float = 0.0  # wall time of the shared start [s]


class _Reply:
    """What a request got: the run's answer (if it gave one) and its exit status."""

    def __init__(self) -> None:
        self.answer: tuple | None = None
        self.status: int | None = None


def _describe(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.WEXITSTATUS(status)}" if os.WIFEXITED(status) else f"status {status}"


def _die_with_parent(parent: int) -> None:
    """Be killed when the parent exits (Linux); exit now if it already has."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no usable libc
            pass
    if os.getppid() != parent:
        os._exit(0)


def _send(conn: Connection, msg: tuple) -> None:
    """Send ``msg``; an unpicklable payload (or an exception that would not unpickle) is
    replaced by its text; a gone caller is ignored."""
    try:
        data = pickle.dumps(msg)
        pickle.loads(data)
    except Exception as exc:  # noqa: BLE001 - reported as text instead
        kind, seq, payload = msg[0], msg[1], msg[2] if len(msg) > 2 else None
        text = f"{type(payload).__name__}: {payload}" if kind == "raise" else f"{type(exc).__name__}: {exc}"
        data = pickle.dumps(("error", seq, f"the run's result could not be sent back ({text})"))
    try:
        conn.send_bytes(data)
    except OSError:  # the requesting process is gone
        pass


def _template_main(
    config: ScenarioConfig, conn: Connection, finish: Callable[[RunResult, Any], Any], runner: Callable[..., RunResult],
) -> None:
    """In the template process: simulate the start, then fork one run per request."""
    job: dict[str, Any] = {}

    def serve(start_wall_s: float) -> tuple[ScenarioConfig, float]:
        conn.send(("ready", 0, start_wall_s))
        me = os.getpid()
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                os._exit(0)
            if msg is None:
                os._exit(0)
            seq, variant, arg = msg
            pid = os.fork()
            if pid == 0:  # the run: go on from here with its gains
                _die_with_parent(me)
                job["seq"], job["arg"] = seq, arg
                return variant, start_wall_s
            _, status = os.waitpid(pid, 0)
            _send(conn, ("end", seq, status))

    try:
        result = runner(config, branch=serve)
        if "seq" in job:
            reply = ("done", job["seq"], finish(result, job["arg"]))
        else:  # the template itself: the run ended before its grasp started
            reply = ("ended", 0, None)
    except BaseException as exc:  # noqa: BLE001 - reported to the requesting process
        reply = ("raise", job.get("seq", 0), exc, traceback.format_exc())
    _send(conn, reply)


def _await(conn: Connection, seq: int) -> _Reply:
    """Read the answers to request ``seq`` up to the template's report of the run's exit;
    older messages (left by an earlier request) are dropped."""
    reply = _Reply()
    while reply.status is None:
        msg = conn.recv()
        if msg[1] != seq:
            continue
        if msg[0] == "end":
            reply.status = msg[2]
        else:
            reply.answer = msg
    return reply


class SharedStarts:
    """Runs of ``finish(run_scenario(config), arg)`` that share their starts (see the
    module docstring): the first run of a start goes from scratch, the later ones are forked
    from its template. Keeps the ``size`` most recently used templates.

    Parameters
    ----------
    finish: called in the run's process with its :class:`~sim.scenario.RunResult` and the
        ``arg`` of :meth:`run`; its (picklable) return value is what :meth:`run` returns.
    size: templates kept at most (each is a paused copy of this process).
    runner: :func:`~sim.scenario.run_scenario` or a stand-in with its signature.
    """

    def __init__(
        self, finish: Callable[[RunResult, Any], Any], size: int = 2,
        runner: Callable[..., RunResult] = run_scenario,
    ) -> None:
        if not (isinstance(size, int) and size >= 1):
            raise ValueError(f"size must be a positive integer, got {size!r}")
        self.finish = finish
        self.size = size
        self.runner = runner
        self._templates: list[_Template] = []
        self._seen: list[ScenarioConfig] = []  # starts run once from scratch, not yet shared
        self._seq = 0
        self.started = 0  # templates made (shared starts simulated)
        self.forked = 0  # runs answered from a template
        _ALL.add(self)

    def run(self, config: ScenarioConfig, arg: Any = None) -> Any:
        """``finish(run_scenario(config), arg)``, forked from a shared start when one fits
        or can be made; simulated here from scratch where forking is not available."""
        if not available():
            return self.finish(self.runner(config), arg)
        template = self._find(config)
        if template is None:  # the first run of this start: from scratch, then remembered
            result = self.runner(config)
            self._remember(config, reaches_grasp="squeeze" in result.phases)
            return self.finish(result, arg)
        if template.conn is None:
            return self.finish(self.runner(config), arg)
        self._seq += 1
        try:
            template.conn.send((self._seq, config, arg))
            reply = _await(template.conn, self._seq)
        except (EOFError, OSError):  # the template died: this run from scratch, a new one next time
            self._drop(template, kill=True)
            self._remember(config, reaches_grasp=True)
            return self.finish(self.runner(config), arg)
        except BaseException:  # e.g. an interrupt mid-request: the pipe's state is unknown
            self._drop(template, kill=True)
            raise
        if reply.answer is None:  # its process died before answering: again, from scratch here
            return self.finish(self.runner(config), arg)
        self.forked += 1
        kind, _, payload, *more = reply.answer
        if kind == "done":
            return payload
        if kind == "raise":
            if more and hasattr(payload, "add_note"):
                payload.add_note("raised in the forked run:\n" + more[0].rstrip())
            raise payload
        raise RuntimeError(payload)

    def _remember(self, config: ScenarioConfig, reaches_grasp: bool) -> None:
        if reaches_grasp:
            self._seen = [*self._seen[-7:], config]
        else:  # its start never reaches the grasp: nothing to share
            self._add(_Template(config))

    def _find(self, config: ScenarioConfig) -> _Template | None:
        """The template of ``config``'s start; None the first time that start is seen here:
        that run goes from scratch, so this process has loaded every compiled kernel and
        lazily built table a run uses before a template copies it (a kernel first called
        in a forked run would be loaded again in every one, 0.1 s each)."""
        for t in self._templates:
            if same_start(t.config, config):
                self._templates.remove(t)
                self._templates.append(t)  # most recently used last
                return t
        seen = next((c for c in self._seen if same_start(c, config)), None)
        if seen is None:
            return None
        self._seen.remove(seen)
        return self._make(config)

    def _add(self, t: _Template) -> None:
        while len(self._templates) >= self.size:
            self._drop(self._templates[0])
        self._templates.append(t)

    def _make(self, config: ScenarioConfig) -> _Template:
        mine, theirs = Pipe()
        maker = os.getpid()
        # no signal handler may run between the fork and the template's registration (an
        # interrupt there would leave it untracked)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED) if _DEFERRED else None
        try:
            pid = os.fork()
            if pid == 0:  # the template
                try:
                    if blocked is not None:
                        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                    mine.close()  # (the fork hook closed the other templates' pipes: each sees its maker exit)
                    os.setpgid(0, 0)  # its own process group, with its runs: close(kill=True) stops all
                    _die_with_parent(maker)
                    _template_main(config, theirs, self.finish, self.runner)
                finally:
                    os._exit(0)
            theirs.close()
            self.started += 1
            t = _Template(config, pid, mine)
            self._add(t)  # tracked from now on: an interrupt while it starts still stops it
        except BaseException:
            if blocked is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            raise
        try:
            if blocked is not None:  # a signal held back is handled here, and stops the template
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            msg = mine.recv()
        except (EOFError, OSError):
            msg = ("died", 0, None)
        except BaseException:
            self._drop(t, kill=True)
            raise
        if msg[0] == "ready":
            t.start_wall_s = msg[2]
            return t
        # the run ended (or failed) before its grasp started: nothing to share
        self._drop(t)
        t = _Template(config)
        self._add(t)
        return t

    def _drop(self, t: _Template, kill: bool = False) -> None:
        if t in self._templates:
            self._templates.remove(t)
        if t.conn is None:
            return
        if kill:
            try:  # the group: the template and its run
                os.killpg(t.pid, signal.SIGKILL)
            except OSError:  # no group yet (or gone): the template alone
                try:
                    os.kill(t.pid, signal.SIGKILL)
                except OSError:
                    pass
        else:
            try:
                t.conn.send(None)
            except OSError:
                pass
        t.conn.close()
        t.conn = None
        try:
            os.waitpid(t.pid, 0)
        except ChildProcessError:
            pass

    def close(self, kill: bool = False) -> None:
        """Stop every template (idempotent): each after the run it is serving, or at once
        with the run (``kill``, e.g. on an interrupt)."""
        for t in list(self._templates):
            self._drop(t, kill)
        self._seen.clear()

    def _forget(self) -> None:
        """In a forked child: the templates are the parent's; close this copy of their pipes."""
        for t in self._templates:
            if t.conn is not None:
                t.conn.close()
        self._templates.clear()
        self._seen.clear()


_ALL: "weakref.WeakSet[SharedStarts]" = weakref.WeakSet()

#: the signals held back while a template is forked and registered
_DEFERRED = (
    {signal.SIGINT, signal.SIGTERM, signal.SIGALRM, signal.SIGHUP}
    if hasattr(signal, "pthread_sigmask") and hasattr(signal, "SIGALRM") else set()
)


def _after_fork_in_child() -> None:
    for shared in list(_ALL):
        shared._forget()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
