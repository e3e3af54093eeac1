"""Runs that share their start: a pick forked where the grasp starts (sweeps over the gains).

Runs whose configurations differ only in the computed-torque gains (``controller.kp``,
``controller.kd``; :func:`sim.scenario.same_start`) are identical until the fingers have
closed on the item and the grasp starts: the gains act only from then on. In the thesis' E1
(195 gain pairs) that start is 0.52 s of the 3.4 s simulated and about 0.12 s of wall time
per run, world building and the item's settling included.

:class:`SharedStarts` simulates such a start once and keeps it paused in a forked *template*
process. Each run is then a fork of the template: it sets its gains and simulates the rest,
and only ``finish(result, arg)`` (small: a sweep's metrics) comes back through a pipe. A
fork copies the whole process, pybullet's in-process DIRECT physics server included, so a
branched run is bit-identical to the same run from scratch (tested on every series of the
run). pybullet's ``saveState``/``restoreState`` would be cheaper but does not promise that.

Forking needs POSIX and a process without other Python threads (:func:`available`); where
it is not available (Windows, a Dask worker's thread pool) runs are simulated from scratch,
with the same results. A branched run's ``wall_time_s`` counts the shared start in full.

A template waits on its pipe; it exits when told (:meth:`SharedStarts.close`) or when the
process that made it exits (end of file on the pipe). A run whose process dies (a crash in C
code) is reported as a ``RuntimeError`` and the template serves the next one.
"""

from __future__ import annotations

import os
import signal
import threading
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
    pid: int
    conn: Connection | None  # None: the start cannot be shared (the run ends before the grasp)


def _describe(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.WEXITSTATUS(status)}" if os.WIFEXITED(status) else f"status {status}"


def _send(conn: Connection, msg: tuple) -> None:
    try:
        conn.send(msg)
    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result or exception
        try:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        except OSError:  # the requesting process is gone
            pass


def _template_main(
    config: ScenarioConfig, conn: Connection, finish: Callable[[RunResult, Any], Any], runner: Callable[..., RunResult],
) -> None:
    """In the template process: simulate the start, then fork one child per request."""
    job: dict[str, Any] = {}

    def serve(start_wall_s: float) -> tuple[ScenarioConfig, float]:
        conn.send(("ready",))
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                os._exit(0)
            if msg is None:
                os._exit(0)
            variant, arg = msg
            pid = os.fork()
            if pid == 0:  # the run: go on from here with its gains
                job["arg"] = arg
                return variant, start_wall_s
            _, status = os.waitpid(pid, 0)
            if status != 0:  # it died before answering (it exits 0 after its answer)
                _send(conn, ("died", _describe(status)))

    try:
        result = runner(config, branch=serve)
        reply = ("done", finish(result, job["arg"])) if "arg" in job else ("ended",)
    except BaseException as exc:  # noqa: BLE001 - reported to the requesting process
        reply = ("raise", exc)
    _send(conn, reply)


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
        self.started = 0  # templates made (shared starts simulated)
        _ALL.add(self)

    def run(self, config: ScenarioConfig, arg: Any = None) -> Any:
        """``finish(run_scenario(config), arg)``, forked from a shared start when one fits
        or can be made; simulated here from scratch where forking is not available."""
        if not available():
            return self.finish(self.runner(config), arg)
        template = self._find(config)
        if template is None or template.conn is None:
            return self.finish(self.runner(config), arg)
        try:
            template.conn.send((config, arg))
            kind, *rest = template.conn.recv()
        except (EOFError, OSError):
            self._drop(template)
            raise RuntimeError("the process holding the shared start died") from None
        if kind == "done":
            return rest[0]
        if kind == "raise":
            raise rest[0]
        if kind == "died":
            raise RuntimeError(f"the run's process died ({rest[0]})")
        raise RuntimeError(rest[0])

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
            self._seen = [*self._seen[-7:], config]
            return None
        self._seen.remove(seen)
        while len(self._templates) >= self.size:
            self._drop(self._templates[0])
        t = self._make(config)
        self._templates.append(t)
        return t

    def _make(self, config: ScenarioConfig) -> _Template:
        mine, theirs = Pipe()
        pid = os.fork()
        if pid == 0:  # the template
            try:
                mine.close()  # (the fork hook closed the other templates' pipes: each sees its maker exit)
                os.setpgid(0, 0)  # its own process group, with its runs: close(kill=True) stops all
                _template_main(config, theirs, self.finish, self.runner)
            finally:
                os._exit(0)
        theirs.close()
        self.started += 1
        try:
            kind, *rest = mine.recv()
        except (EOFError, OSError):
            kind = "died"
        if kind == "ready":
            return _Template(config, pid, mine)
        # the run ended (or failed) before its grasp started: nothing to share
        mine.close()
        os.waitpid(pid, 0)
        return _Template(config, pid, None)

    def _drop(self, t: _Template, kill: bool = False) -> None:
        if t in self._templates:
            self._templates.remove(t)
        if t.conn is None:
            return
        if kill:
            try:
                os.killpg(t.pid, signal.SIGKILL)
            except OSError:  # already gone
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


def _after_fork_in_child() -> None:
    for shared in list(_ALL):
        shared._forget()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
