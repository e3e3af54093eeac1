"""Parameter sweeps of the pick-and-place scenario: ``python -m sim.sweep``.

A sweep file (TOML) names a base scenario and a grid; every grid point is one run of
:func:`sim.scenario.run_scenario`, executed in worker processes (one pybullet DIRECT client
each: every run builds its own World) or on a Dask ``distributed`` cluster, and appended
to a JSONL file as soon as it finishes. Rerunning a sweep onto the same file resumes it::

    [sweep]                       # optional
    name = "e1_gains"             # default: the file name
    description = "..."
    samples = 200                 # GQM samples kept per run (gqm_series / t_series)

    [base]                        # fixed parameters
    product = "nominal_ball"      # or product_file = "my_items.toml" (relative to this file)
    thesis = true                 # sim.pick.THESIS_SETTINGS, and load_phase = false
    mu_static = 2.0
    constant_force_n = 4.91

    [grid]                        # cartesian product of the lists
    kp = [1, 100, 500]
    kd = [100, 500]

    [[zip]]                       # optional: lists of equal length varied together
    mu_static = [1.0, 2.0]
    constant_force_n = [2.45, 4.91]

Parameters: every :class:`~sim.scenario.ScenarioConfig` field but ``product``, ``controller``
and ``sequence`` (``dt_s``, ``mu_static``, ``presettle_s``, ...), every
:class:`~sdh_control.sequencer.SequenceConfig` field (``load_phase``, ``excite``, ``hold_s``, ...), every
:class:`~sdh_control.grasp_controller.ControllerConfig` field but ``rate_hz`` (set from
``dt_s``) and ``nominal`` (``kp``, ``kd``, ``gamma``, ``fn_init_n``, ``constant_force_n``, ...),
and ``product``, ``product_file``, ``thesis``. ``thesis`` sets defaults; fields given
explicitly win. Optional fields (``constant_force_n``, ``mu_static``, ...) take ``"none"``.

Each JSONL line: ``key`` (16 hex digits of the SHA-256 of the canonical JSON of the run's
full resolved configuration, defaults and product data included, so a changed default or
product never resumes onto stale results), ``sweep``, ``index``, ``params``, ``status``
(``"ok"``, ``"diverged"``, ``"failed"``), ``reason``, ``metrics`` (:func:`sim.metrics.
run_metrics`), ``grasped_s`` (time in the grasped phases [s]) and ``t_series`` /
``gqm_series`` (about ``samples`` evenly spaced samples of the GQM in the grasped phases).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import signal
import threading
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from sdh_control.grasp import gqm_percent, gqm_percent_comb, time_above
from sdh_control.config import ControllerConfig
from sdh_control.sequencer import SequenceConfig
from sim.cli import one_line
from sim.metrics import grasped_mask, json_ready, run_metrics
from sim.pick import THESIS_SETTINGS
from sim.products import Product, get_product, load_inventory, load_product_file
from sim.config import ScenarioConfig
from sim.scenario import RunResult, run_scenario

__all__ = [
    "SweepRun", "Sweep", "SweepSummary", "SweepInterrupted", "PARAMETERS",
    "load_sweep", "sweep_from_mapping", "shipped_sweeps", "build_config", "run_key",
    "run_sweep", "load_results", "sweep_results", "gqm_table",
]

_SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(ScenarioConfig)
                    if f.name not in ("product", "controller", "sequence")}
_SEQUENCE_FIELDS = {f.name: f for f in dataclasses.fields(SequenceConfig)}
_CONTROLLER_FIELDS = {f.name: f for f in dataclasses.fields(ControllerConfig) if f.name not in ("rate_hz", "nominal")}
_SPECIAL = {"product": "str", "product_file": "str", "thesis": "bool"}

#: every sweep parameter with its type ("float", "float | None", "bool", "int", "str")
PARAMETERS: dict[str, str] = {
    **_SPECIAL,
    **{n: str(f.type) for n, f in _SCENARIO_FIELDS.items()},
    **{n: str(f.type) for n, f in _SEQUENCE_FIELDS.items()},
    **{n: str(f.type) for n, f in _CONTROLLER_FIELDS.items()},
}
assert not set(_SCENARIO_FIELDS) & set(_CONTROLLER_FIELDS)
assert not (set(_SCENARIO_FIELDS) | set(_CONTROLLER_FIELDS)) & set(_SEQUENCE_FIELDS)

_TOP_KEYS = ("sweep", "base", "grid", "zip")
_SWEEP_KEYS = ("name", "description", "samples")
_FAILED_POOL_LIMIT = 3  # pools broken with no started run to blame before each run goes alone


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C / SIGTERM during :func:`run_sweep`; ``summary`` has what was finished."""

    def __init__(self, summary: "SweepSummary") -> None:
        super().__init__("sweep interrupted")
        self.summary = summary


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its position, key, parameters (as written) and validated config."""

    index: int
    key: str
    params: dict[str, Any]
    config: ScenarioConfig


@dataclass(frozen=True)
class Sweep:
    """An expanded, validated sweep. ``runs`` is in grid order, without duplicate keys."""

    name: str
    description: str
    samples: int
    source: str
    runs: tuple[SweepRun, ...]


@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_sweep` did: counts of runs and the wall time [s]."""

    name: str
    out: str
    total: int
    done: int
    skipped: int
    failed: int
    diverged: int
    wall_s: float

    @property
    def runs_per_minute(self) -> float:
        return 60.0 * self.done / self.wall_s if self.wall_s > 0 else 0.0

    def line(self) -> str:
        """The one-line summary the CLI prints."""
        return (f"sweep {self.name}: {self.done} done, {self.skipped} skipped, {self.failed} failed, "
                f"{self.diverged} diverged of {self.total} runs in {self.wall_s:.1f} s "
                f"({self.runs_per_minute:.1f} runs/min) -> {self.out}")


# ---------------------------------------------------------------- parameters and configs


def _check_value(name: str, value: Any) -> Any:
    """``value`` for parameter ``name`` in canonical form (ints of float fields as floats);
    raises ValueError (without context) if its type or value is wrong."""
    kind = PARAMETERS[name].replace(" | None", "").replace("None | ", "")
    optional = kind != PARAMETERS[name]
    if optional and (value is None or (isinstance(value, str) and value.lower() == "none")):
        return None
    if "float" in kind:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            what = 'a number or "none"' if optional else "a number"
            raise ValueError(f"must be {what}, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"must be a finite number, got {value!r}")
        return float(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"must be true or false, got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"must be an integer, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str) or not value:
            raise ValueError(f"must be a non-empty string, got {value!r}")
        return value
    raise ValueError(f"has unsupported type {kind}")  # pragma: no cover


def _product(params: Mapping[str, Any], base_dir: Path, files: dict[str, dict[str, Product]]) -> Product:
    pid = params.get("product")
    pfile = params.get("product_file")
    if pfile is None:
        return get_product("nominal_ball" if pid is None else pid)
    path = str((base_dir / pfile).resolve())
    if path not in files:
        files[path] = load_product_file(path)
    user = files[path]
    if pid is None:
        if len(user) != 1:
            raise ValueError(f"product_file {pfile!r} defines {len(user)} products; name one with 'product'")
        return next(iter(user.values()))
    inventory = load_inventory()
    inventory.update(user)
    return get_product(pid, inventory)


def build_config(
    params: Mapping[str, Any], *, base_dir: str | Path = ".", _files: dict[str, dict[str, Product]] | None = None
) -> ScenarioConfig:
    """The validated :class:`ScenarioConfig` of one run's parameters (names as in
    :data:`PARAMETERS`; ``product_file`` relative to ``base_dir``). Raises ValueError."""
    for name in params:
        if name not in PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}{_suggest(name)}")
    values = {name: _check_value(name, v) for name, v in params.items()}
    thesis = values.get("thesis", False)
    ctl: dict[str, Any] = dict(THESIS_SETTINGS) if thesis else {}
    seq: dict[str, Any] = {"load_phase": False} if thesis else {}
    scen: dict[str, Any] = {}
    for name, v in values.items():
        if name in _CONTROLLER_FIELDS:
            ctl[name] = v
        elif name in _SEQUENCE_FIELDS:
            seq[name] = v
        elif name in _SCENARIO_FIELDS:
            scen[name] = v
    product = _product(values, Path(base_dir), {} if _files is None else _files)
    return ScenarioConfig(product=product, controller=ControllerConfig(**ctl), sequence=SequenceConfig(**seq), **scen)


def _canonical(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
        kind = getattr(value, "kind", None)
        if isinstance(kind, str):
            out["kind"] = kind
        return out
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def run_key(config: ScenarioConfig) -> str:
    """16 hex digits of the SHA-256 of the canonical JSON of the full configuration."""
    text = json.dumps(_canonical(config), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(name, list(PARAMETERS), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


# ---------------------------------------------------------------- sweep files


def shipped_sweeps() -> dict[str, Path]:
    """The sweep files shipped in ``sim/data/sweeps``: ``{name: path}``."""
    folder = resources.files("sim").joinpath("data").joinpath("sweeps")
    return {Path(str(p)).stem: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name)
            if p.name.endswith(".toml")}


def load_sweep(path_or_name: str | Path) -> Sweep:
    """Read, expand and validate a sweep file (a path, or the name of a shipped sweep).

    Every run's configuration is built here, so a bad value stops the sweep before any
    simulation. Raises ValueError with one line naming the file and the problem.
    """
    path = Path(path_or_name)
    shipped = shipped_sweeps()
    if not path.exists() and path.suffix == "" and str(path_or_name) in shipped:
        path = shipped[str(path_or_name)]
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as err:
        raise ValueError(f"sweep file {path}: cannot read it: {err.strerror or err}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"sweep file {path}: invalid TOML: {' '.join(str(err).split())}") from None
    return sweep_from_mapping(data, source=str(path), base_dir=path.parent, default_name=path.stem)


def sweep_from_mapping(
    data: Mapping[str, Any], *, source: str = "<sweep>", base_dir: str | Path = ".", default_name: str = "sweep"
) -> Sweep:
    """Expand and validate a parsed sweep document (the TOML form of the module docstring)."""
    where = f"sweep file {source}"

    def fail(msg: str) -> ValueError:
        return ValueError(f"{where}: {' '.join(msg.split())}")

    for key in data:
        if key not in _TOP_KEYS:
            raise fail(f"unknown section [{key}]; expected one of {', '.join(_TOP_KEYS)}")
    meta = data.get("sweep", {})
    base = data.get("base", {})
    grid = data.get("grid", {})
    zips = data.get("zip", [])
    if isinstance(zips, Mapping):
        zips = [zips]
    for section, table in (("sweep", meta), ("base", base), ("grid", grid)):
        if not isinstance(table, Mapping):
            raise fail(f"[{section}] must be a table")
    if not isinstance(zips, list) or not all(isinstance(z, Mapping) for z in zips):
        raise fail("[[zip]] must be tables of lists")
    for key in meta:
        if key not in _SWEEP_KEYS:
            raise fail(f"unknown key {key!r} in [sweep]; expected one of {', '.join(_SWEEP_KEYS)}")
    name = meta.get("name", default_name)
    description = meta.get("description", "")
    samples = meta.get("samples", 200)
    if not isinstance(name, str) or not name.strip():
        raise fail(f"[sweep] name must be a non-empty string, got {name!r}")
    if not isinstance(description, str):
        raise fail(f"[sweep] description must be a string, got {description!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise fail(f"[sweep] samples must be an integer >= 2, got {samples!r}")

    seen: dict[str, str] = {}

    def check_name(pname: str, section: str) -> None:
        if pname not in PARAMETERS:
            raise fail(f"unknown parameter {pname!r} in [{section}]{_suggest(pname)}")
        if pname in seen:
            raise fail(f"parameter {pname!r} is in both [{seen[pname]}] and [{section}]")
        seen[pname] = section

    def checked(pname: str, value: Any, section: str) -> Any:
        try:
            return _check_value(pname, value)
        except ValueError as err:
            raise fail(f"parameter {pname!r} in [{section}] {err}") from None

    fixed: dict[str, Any] = {}
    for pname, value in base.items():
        check_name(pname, "base")
        if isinstance(value, (list, Mapping)):
            raise fail(f"parameter {pname!r} in [base] must be a single value, got {value!r} (lists go in [grid])")
        fixed[pname] = checked(pname, value, "base")
    axes: list[tuple[tuple[str, ...], list[tuple[Any, ...]]]] = []
    for pname, values in grid.items():
        check_name(pname, "grid")
        if not isinstance(values, list):
            raise fail(f"parameter {pname!r} in [grid] must be a list of values, got {values!r}")
        if not values:
            raise fail(f"parameter {pname!r} in [grid] has an empty list")
        axes.append(((pname,), [(checked(pname, v, "grid"),) for v in values]))
    for i, group in enumerate(zips):
        section = f"zip {i + 1}"
        if not group:
            raise fail(f"[[zip]] group {i + 1} is empty")
        columns = {}
        for pname, values in group.items():
            check_name(pname, section)
            if not isinstance(values, list) or not values:
                raise fail(f"parameter {pname!r} in [{section}] must be a non-empty list, got {values!r}")
            columns[pname] = [checked(pname, v, section) for v in values]
        lengths = sorted({len(v) for v in columns.values()})
        if len(lengths) != 1:
            raise fail(f"the lists of [[zip]] group {i + 1} differ in length: {lengths}")
        axes.append((tuple(columns), list(zip(*columns.values()))))
    if not axes:
        raise fail("empty grid: give at least one list in [grid] or [[zip]]")

    runs: list[SweepRun] = []
    keys: set[str] = set()
    files: dict[str, dict[str, Product]] = {}  # product files, read once per sweep
    for number, point in enumerate(itertools.product(*(values for _, values in axes)), 1):
        params = dict(fixed)
        varied = {}
        for (names, _), vals in zip(axes, point):
            varied.update(zip(names, vals))
        params.update(varied)
        try:
            config = build_config(params, base_dir=base_dir, _files=files)
        except ValueError as err:
            label = ", ".join(f"{k}={v!r}" for k, v in varied.items())
            msg = one_line(err)
            raise fail(f"run {number} ({label}): {msg}") from None
        key = run_key(config)
        if key in keys:
            continue  # the same configuration twice (e.g. a value equal to a default)
        keys.add(key)
        runs.append(SweepRun(index=len(runs), key=key, params=params, config=config))
    return Sweep(name=name, description=description, samples=samples, source=source, runs=tuple(runs))


# ---------------------------------------------------------------- one run (in a worker)


def _record_of(result: RunResult, samples: int) -> dict[str, Any]:
    """A finished run's record fields: status, metrics and about ``samples`` GQM samples."""
    config = result.config
    metrics = run_metrics(result)
    s = result.series
    idx = np.flatnonzero(grasped_mask(s))
    grasped_s = float(idx.size * config.dt_s * config.record_every)
    if idx.size > samples:
        idx = idx[np.round(np.linspace(0, idx.size - 1, samples)).astype(int)]
    return json_ready({
        "status": "diverged" if result.diverged else "ok",
        "reason": result.diverged_reason if result.diverged else None,
        "metrics": metrics,
        "grasped_s": grasped_s,
        "t_series": s["t"][idx].tolist(),
        "gqm_series": s["gqm"][idx].tolist(),
    })


def _execute(config: ScenarioConfig, samples: int) -> dict[str, Any]:
    """Run one configuration; never raises (an exception becomes ``status = "failed"``)."""
    try:
        return _record_of(run_scenario(config), samples)
    except Exception as exc:  # noqa: BLE001 - a sweep records every failure and goes on
        return _failed(exc)


def _failed(exc: BaseException) -> dict[str, Any]:
    text = " ".join(str(exc).split()) or "(no message)"
    return {"status": "failed", "reason": f"{type(exc).__name__}: {text}", "metrics": None,
            "grasped_s": 0.0, "t_series": [], "gqm_series": []}


_STARTED: Any = None  # in a pool worker: the queue on which it announces each run it starts


def _worker_init(started: Any = None) -> None:
    """Pool workers leave Ctrl-C to the parent, which stops them."""
    global _STARTED
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # a forked worker inherits the CLI's SIGTERM handler (which raises KeyboardInterrupt):
    # the pool's terminate() must end the worker
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _STARTED = started


def _execute_announced(key: str, config: ScenarioConfig, samples: int) -> dict[str, Any]:
    """:func:`_execute` in a pool worker, first telling the parent which run it starts (so
    that a worker killed by a crash in C code can be traced to its run)."""
    if _STARTED is not None:
        _STARTED.put(key)
    return _execute(config, samples)


# ---------------------------------------------------------------- the results file


def _scan(path: Path) -> tuple[list[dict[str, Any]], int]:
    """The complete records of a JSONL file and the byte length they take (a last line
    without its newline, left by a killed run, is not counted)."""
    if not path.exists():
        return [], 0
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    records = []
    for n, line in enumerate(data[:end].splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            raise ValueError(f"results file {path} line {n} is not valid JSON") from None
        if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
            raise ValueError(f"results file {path} line {n} is not a sweep result (no 'key')")
        records.append(rec)
    return records, end


def load_results(path: str | Path) -> list[dict[str, Any]]:
    """The records of a sweep's JSONL file in file order, the last one per key (a truncated
    last line is ignored). Raises ValueError for a line that is not a sweep result."""
    records, _ = _scan(Path(path))
    last = {rec["key"]: i for i, rec in enumerate(records)}
    return [rec for i, rec in enumerate(records) if last[rec["key"]] == i]


def sweep_results(sweep: Sweep, path: str | Path) -> list[dict[str, Any]]:
    """:func:`load_results` of ``path`` restricted to the runs of ``sweep`` (a results file may
    also hold runs of other grids)."""
    keys = {r.key for r in sweep.runs}
    return [r for r in load_results(path) if r["key"] in keys]


class _Appender:
    """Appends one JSON line per record, flushed and fsynced at once; opens the file at the
    first record (dropping a partial last line left by a killed run)."""

    def __init__(self, path: Path, valid_bytes: int) -> None:
        self.path = path
        self.valid_bytes = valid_bytes
        self.fd: int | None = None

    def write(self, record: dict[str, Any]) -> None:
        data = (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()
        if self.fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o644)
            os.ftruncate(self.fd, self.valid_bytes)
            os.lseek(self.fd, 0, os.SEEK_END)
        view = memoryview(data)
        while view:
            view = view[os.write(self.fd, view):]
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


# ---------------------------------------------------------------- execution


def _start_method(requested: str | None) -> str:
    """'fork' when it is safe (POSIX, this process has no other thread: forking a threaded
    process can deadlock), else 'forkserver' (POSIX) or 'spawn'."""
    if requested not in (None, "auto"):
        return requested
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and terminate this pool's own worker processes."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    workers: int | None = None,
    dask: Any = None,
    start_method: str | None = None,
    retry_failed: bool = False,
    progress: Callable[[int, int, float, dict[str, Any]], None] | None = None,
) -> SweepSummary:
    """Run the runs of ``sweep`` not yet in ``out`` and append each result to it at once.

    Parameters
    ----------
    sweep: from :func:`load_sweep`.
    out: the JSONL file (created, or resumed: runs whose key is present are skipped).
    workers: worker processes (default ``os.cpu_count()``); 1 runs in this process.
    dask: a Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``:
        run there instead (its workers must import ``sim``; one thread per worker).
    start_method: multiprocessing start method of the pool (default: 'fork' if this
        process has a single thread, else 'forkserver'; each run connects its own pybullet
        client in its worker).
    retry_failed: run again the runs recorded as failed.
    progress: called after each finished run with (finished, to_run, elapsed [s], record).

    Raises :class:`SweepInterrupted` on KeyboardInterrupt (the file keeps every finished run).
    """
    t0 = time.perf_counter()
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"results file {out} is a directory")
    existing, valid = _scan(out)
    folder = next((p for p in (out.parent, *out.parent.parents) if p.exists()), Path("."))
    if not os.access(out if out.exists() else folder, os.W_OK):
        raise ValueError(f"results file {out} is not writable")
    have = {r["key"]: r for r in existing}
    done_keys = {k for k, r in have.items() if not (retry_failed and r.get("status") == "failed")}
    pending = [r for r in sweep.runs if r.key not in done_keys]
    counts = {"done": 0, "failed": 0, "diverged": 0}
    skipped = len(sweep.runs) - len(pending)

    def summary() -> SweepSummary:
        return SweepSummary(sweep.name, str(out), len(sweep.runs), counts["done"], skipped,
                            counts["failed"], counts["diverged"], time.perf_counter() - t0)

    writer = _Appender(out, valid)

    def record(run: SweepRun, result: dict[str, Any]) -> None:
        rec = {"key": run.key, "sweep": sweep.name, "index": run.index, "params": run.params, **result}
        writer.write(rec)
        counts["done"] += 1
        if rec["status"] in ("failed", "diverged"):
            counts[rec["status"]] += 1
        if progress is not None:
            progress(counts["done"], len(pending), time.perf_counter() - t0, rec)

    n_workers = workers or os.cpu_count() or 1
    try:
        if not pending:
            pass
        elif dask is not None:
            _run_dask(dask, sweep, pending, record)
        elif n_workers <= 1:
            for run in pending:
                record(run, _execute(run.config, sweep.samples))
        else:
            _run_pool(n_workers, start_method, sweep, pending, record)
    except KeyboardInterrupt:
        raise SweepInterrupted(summary()) from None
    finally:
        writer.close()
    return summary()


def _collect(executor: Executor, submit, runs: Sequence[SweepRun], record, poll=None) -> list[SweepRun]:
    """Submit ``runs`` (``submit(executor, run)``), record each as it finishes; returns the
    runs lost to a broken pool. ``poll`` is called after every wait."""
    futures: dict[Future, SweepRun] = {submit(executor, r): r for r in runs}
    waiting = set(futures)
    lost: list[SweepRun] = []
    while waiting:
        finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
        if poll is not None:
            poll()
        for fut in sorted(finished, key=lambda f: futures[f].index):
            try:
                result = fut.result()
            except BrokenProcessPool:
                lost.append(futures[fut])
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. a Dask worker lost for good
                result = _failed(exc)
            record(futures[fut], result)
    return lost


def _pool_round(workers: int, method: str, sweep: Sweep, runs: Sequence[SweepRun], record) -> tuple[list[SweepRun], set[str]]:
    """One process pool over ``runs``: the runs lost if it broke, and the keys of the runs
    its workers had started."""
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["sim.sweep"])
    started_q = ctx.SimpleQueue()  # unbuffered: a message survives its sender's crash
    started: set[str] = set()

    def drain() -> None:
        while not started_q.empty():
            started.add(started_q.get())

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(started_q,))
    try:
        lost = _collect(pool, lambda ex, r: ex.submit(_execute_announced, r.key, r.config, sweep.samples),
                        runs, record, drain)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    drain()
    started_q.close()
    return lost, started


def _run_pool(workers: int, start_method: str | None, sweep: Sweep, pending: Sequence[SweepRun], record) -> None:
    """Run in process pools. A worker that dies (a crash in C code, a kill) breaks its pool:
    the runs it had started are then run again alone, and one that kills its worker again
    is recorded as failed; the other unfinished runs go to a fresh pool."""
    method = _start_method(start_method)
    runs = list(pending)
    for attempt in itertools.count(1):
        lost, started = _pool_round(min(workers, len(runs)), method, sweep, runs, record)
        if not lost:
            return
        suspects = [r for r in lost if r.key in started] or (lost if attempt >= _FAILED_POOL_LIMIT else [])
        for run in suspects:
            if _pool_round(1, method, sweep, [run], record)[0]:
                record(run, _failed(RuntimeError("the worker process died running it (a crash or a kill)")))
        blamed = {r.key for r in suspects}
        runs = [r for r in lost if r.key not in blamed]
        if not runs:
            return


def _run_dask(dask: Any, sweep: Sweep, pending: Sequence[SweepRun], record) -> None:
    try:
        import distributed
    except ImportError:
        raise ValueError("--dask needs the 'distributed' package (pip install 'sdh-control[dask]')") from None
    own = not isinstance(dask, distributed.Client)
    client = distributed.Client(dask) if own else dask
    executor = client.get_executor(pure=False)
    try:
        _collect(executor, lambda ex, r: ex.submit(_execute, r.config, sweep.samples), pending, record)
    finally:
        executor.shutdown(wait=False)  # cancels whatever is still queued
        if own:
            client.close()


# ---------------------------------------------------------------- post-processing


def gqm_table(
    results: Iterable[Mapping[str, Any]],
    *,
    threshold_percent: float = 95.0,
    normalise: str = "mean",
    lost_as_zero: bool = True,
) -> list[dict[str, Any]]:
    """Thesis 6-1-1 measures per run of a sweep, in run order.

    GQM% = 100 mean GQM / GQM_ref; ``t%`` = share of the run time with 100 GQM(t) / GQM_ref
    above ``threshold_percent`` (from the stored ``gqm_series``); GQM%_comb = (GQM% + t%) / 2
    (eq. 6-4). GQM_ref is the largest mean GQM of the sweep (``normalise="mean"``) or its
    largest instantaneous GQM (``"peak"``). With ``lost_as_zero`` the run time is the
    longest grasped time of the sweep and a run that lost the item (or diverged) counts
    GQM 0 after that; samples without a grasp (GQM None) count as 0. Failed runs get None.

    Row keys: key, index, params, status, held, gqm_mean, gqm_percent, t_percent,
    gqm_percent_comb, gqm_ref.
    """
    if normalise not in ("mean", "peak"):
        raise ValueError(f"normalise must be 'mean' or 'peak', got {normalise!r}")
    recs = sorted((r for r in results), key=lambda r: (r.get("index", 0), r["key"]))
    usable = [r for r in recs if r.get("status") != "failed" and r.get("metrics") is not None]
    horizon = max((float(r.get("grasped_s") or 0.0) for r in usable), default=0.0)
    means: dict[str, float] = {}
    weights: dict[str, float] = {}
    for r in usable:
        d = float(r.get("grasped_s") or 0.0)
        w = (d / horizon if horizon > 0 else 0.0) if lost_as_zero else 1.0
        weights[r["key"]] = w
        means[r["key"]] = float(r["metrics"].get("gqm_mean") or 0.0) * w
    if normalise == "mean":
        ref = max(means.values(), default=0.0)
    else:
        ref = max((float(r["metrics"].get("gqm_peak") or 0.0) for r in usable), default=0.0)
    rows = []
    for r in recs:
        row = {"key": r["key"], "index": r.get("index"), "params": r.get("params"), "status": r.get("status"),
               "held": None, "gqm_mean": None, "gqm_percent": None, "t_percent": None,
               "gqm_percent_comb": None, "gqm_ref": ref if ref > 0 else None}
        if r["key"] in means:
            row["held"] = bool(r["metrics"].get("held"))
            row["gqm_mean"] = means[r["key"]]
            if ref > 0:
                series = np.array([0.0 if g is None else g for g in r.get("gqm_series") or []], dtype=float)
                above = time_above(gqm_percent(series, ref), threshold_percent) if series.size else 0.0
                row["gqm_percent"] = gqm_percent(means[r["key"]], ref)
                row["t_percent"] = above * weights[r["key"]]
                row["gqm_percent_comb"] = gqm_percent_comb(row["gqm_percent"], row["t_percent"])
        rows.append(row)
    return rows


if __name__ == "__main__":  # python -m sim.sweep: the CLI imports this module as sim.sweep
    import sys

    import sim.sweep_cli

    # spawn / forkserver workers re-import the main module: let that be the CLI module
    # (this file is already imported there as sim.sweep; running it again would warn)
    sys.modules["__main__"] = sim.sweep_cli
    sys.exit(sim.sweep_cli.main())
