"""The grip-controller comparison the thesis only scored on paper (its 7-2 "controller
selection"): every inventory item under several grip-force controllers, against the item's
limit and its oracle (:mod:`sim.batch.oracle`).

Controllers (:data:`CONTROLLERS`): the constant references f_n,min,stat and f_n,min,kin of the
true item (baselines that know the item's mass and friction, eq. 4-12 and 4-13), the thesis'
extremum seeking (the ``thesis`` preset, with the load phase and placing of our pick so that
every row runs the same pick), the previous defaults (the ``previous_defaults`` preset: the
squeeze-only reference and the constant-speed closing), the defaults before the sliding slip
and the 0.5 N start (the ``before_rolling`` preset: those of the second change of 2026-12-18;
the row of the ``before_deadband`` preset, one change earlier, is in docs/results.md), our defaults, our defaults with the
product memory (the second of two picks, eq. M1), and the ``gated_probe`` research preset; and
the oracle's own pick.

Per row: held, the measured grip's peak from first contact to the end
(:func:`sim.analysis.metrics.peak_from_first_contact`: the close and the release included),
the item's limit and peak / limit, peak / oracle. The limit is f_n,max, or 1.15 times the oracle
where the oracle is above f_n,max (a hanging load's swing needs more than the thesis' f_n,max,
which ignores it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from sdh_control.grasp import ForceBounds
from sim.analysis.metrics import config_bounds, peak_from_first_contact, run_metrics
from sim.batch.oracle import OracleResult, find_oracles
from sim.batch.pool import failure_reason, run_batch
from sim.config.run_config import resolve
from sim.config.scenario_config import ScenarioConfig
from sim.run.scenario import run_scenario

__all__ = ["CONTROLLERS", "MEMORY_PICKS", "RANDOM_CONTROLLERS", "random_experiment", "ORACLE_LIMIT_FACTOR", "item_limit", "compare_grips", "grip_table", "grip_figure",
           "grip_experiment"]

#: where the oracle is above f_n,max, the limit is this factor times the oracle [-]
ORACLE_LIMIT_FACTOR = 1.15

#: controller name -> the run's flat parameters, given the true item's force bounds
CONTROLLERS: dict[str, Callable[[ForceBounds], dict[str, Any]]] = {
    "constant f_n,min,stat": lambda b: {"constant_force_n": b.fn_min_static_n},
    "constant f_n,min,kin": lambda b: {"constant_force_n": b.fn_min_kinetic_n},
    "thesis ESC": lambda b: {"thesis": True, "load_phase": True, "place": True},
    "previous defaults": lambda b: {"preset": "previous_defaults"},
    "defaults before the sliding slip": lambda b: {"preset": "before_rolling"},
    "defaults": lambda b: {},
    "defaults with memory": lambda b: {MEMORY_PICKS: 2},
    "gated_probe preset": lambda b: {"preset": "gated_probe"},
}

#: a controller's key that makes the row the last of this many picks of the item, each starting
#: from the product memory the one before left (eq. M1; not a run parameter)
MEMORY_PICKS = "memory_picks"


def item_limit(fn_max_n: float, oracle_n: float | None) -> float:
    """The item's grip limit [N]: f_n,max, or 1.15 times the oracle where that is above it."""
    if oracle_n is not None and oracle_n > fn_max_n:
        return ORACLE_LIMIT_FACTOR * oracle_n
    return fn_max_n


def _run(job: tuple[ScenarioConfig, int]) -> dict[str, Any]:
    """The last of ``picks`` picks of one configuration, each from the memory the one before
    left (one pick: no memory); a pick that was not held leaves none."""
    config, picks = job
    result = run_scenario(config)
    for _ in range(picks - 1):
        result = run_scenario(config, memory=result.memory)
    m = run_metrics(result)
    out = {k: m[k] for k in ("held", "placed", "fn_max_n", "lost_at_s", "diverged")}
    return {**out, "fn_measured_peak_n": peak_from_first_contact(m)}


def _failed(exc: BaseException) -> dict[str, Any]:
    """A pick that raised (or whose worker died): not held, no peak, its reason kept."""
    return {"held": False, "placed": None, "fn_max_n": None, "lost_at_s": None, "diverged": True,
            "fn_measured_peak_n": None, "failed": failure_reason(exc)}


def compare_grips(
    products: Sequence[str],
    oracles: Mapping[str, OracleResult],
    *,
    controllers: Mapping[str, Callable[[ForceBounds], dict[str, Any]]] = CONTROLLERS,
    workers: int = 1,
    params: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """One row per item and controller (and one for the oracle's own pick); ``params``: flat
    run parameters for every run (e.g. ``product_file``)."""
    base = dict(params or {})
    jobs: list[tuple[str, str, tuple[ScenarioConfig, int]]] = []
    fn_max = {}
    for pid in products:
        bounds = config_bounds(resolve({**base, "product": pid}))
        fn_max[pid] = bounds.fn_max_n
        for name, ctl in controllers.items():
            params = {**base, "product": pid, **ctl(bounds)}
            picks = params.pop(MEMORY_PICKS, 1)
            jobs.append((pid, name, (resolve(params), picks)))
    outcomes: dict[int, dict[str, Any]] = {}
    run_batch(_run, [j[2] for j in jobs], outcomes.__setitem__, workers=min(workers, len(jobs)), on_error=_failed)
    rows = [_row(pid, name, outcomes[i], oracles.get(pid), fn_max[pid]) for i, (pid, name, _) in enumerate(jobs)]
    for pid in products:
        o = oracles.get(pid)
        if o is not None and o.oracle_n is not None:
            rows.append(_row(pid, "oracle (constant)", {"held": True, "placed": None,
                                                        "fn_measured_peak_n": o.fn_measured_peak_n}, o, fn_max[pid]))
    return rows


def _row(pid: str, name: str, out: Mapping[str, Any], oracle: OracleResult | None, fn_max_n: float
         ) -> dict[str, Any]:
    oracle_n = None if oracle is None else oracle.oracle_n
    limit = item_limit(fn_max_n, oracle_n)
    peak = out["fn_measured_peak_n"]
    return {"product": pid, "controller": name, "held": bool(out["held"]), "placed": out.get("placed"),
            "fn_measured_peak_n": peak, "limit_n": limit, "oracle_n": oracle_n,
            "peak_over_limit": None if peak is None else peak / limit,
            "peak_over_oracle": None if peak is None or oracle_n is None else peak / oracle_n,
            "failed": out.get("failed")}


def grip_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Per controller: held, held within the limit, the median of peak / oracle over the items
    it held (a lost item's peak says nothing about its grip); then every row."""
    import statistics

    names = list(dict.fromkeys(r["controller"] for r in rows))
    out = ["| controller | held | held within limit | median peak / oracle (held items) |", "|---|---|---|---|"]
    for name in names:
        sel = [r for r in rows if r["controller"] == name]
        within = sum(r["held"] and r["peak_over_limit"] is not None and r["peak_over_limit"] <= 1.0 for r in sel)
        ratios = [r["peak_over_oracle"] for r in sel if r["held"] and r["peak_over_oracle"] is not None]
        med = f"{statistics.median(ratios):.2f}" if ratios else "-"
        out.append(f"| {name} | {sum(r['held'] for r in sel)}/{len(sel)} | {within}/{len(sel)} | {med} |")
    out += ["", "| product | controller | held | peak N | limit N | peak / limit | peak / oracle |",
            "|---|---|---|---|---|---|---|"]

    def num(v: Any) -> str:
        return "-" if v is None else f"{v:.2f}"

    for r in rows:
        out.append(f"| {r['product']} | {r['controller']} | {'yes' if r['held'] else 'no'} | "
                   f"{num(r['fn_measured_peak_n'])} | {num(r['limit_n'])} | {num(r['peak_over_limit'])} | "
                   f"{num(r['peak_over_oracle'])} |")
    return "\n".join(out) + "\n"


#: the controllers of the random-ball check (no per-item baselines: they would know the item)
RANDOM_CONTROLLERS = {k: CONTROLLERS[k] for k in ("thesis ESC", "previous defaults", "defaults before the sliding slip",
                                                  "defaults", "defaults with memory", "gated_probe preset")}


def random_experiment(out: Path, workers: int, progress: Callable[[str], None] | None = None,
                      opts: Any = None, count: int = 20, seed: int = 0) -> dict[str, Any]:
    """``python -m sim.experiments RANDOM``: ``count`` seeded random balls
    (:mod:`sim.physics.random_balls`, written to ``out/random_balls.toml``) under the
    controllers that do not know the item; limit f_n,max (no oracle). An item the hand cannot
    take is listed as refused with its reason. ``opts.sensor``: the tactile model of every pick."""
    from sim.physics.random_balls import random_ball_file, random_balls

    path = random_ball_file(out / "random_balls.toml", count, seed)
    sensor = getattr(opts, "sensor", None)  # `--sensor sdh2`: every pick with that tactile model
    params = {"product_file": str(path), **({"sensor": sensor} if sensor else {})}
    refused, pids = {}, []
    for pid in random_balls(count, seed):
        try:
            resolve({**params, "product": pid})
            pids.append(pid)
        except ValueError as err:
            refused[pid] = " ".join(str(err).split())
    if progress is not None:
        progress(f"RANDOM: {len(pids) * len(RANDOM_CONTROLLERS)} picks ({len(refused)} balls refused)")
    rows = compare_grips(pids, {}, controllers=RANDOM_CONTROLLERS, workers=workers, params=params)
    text = grip_table(rows) + "".join(f"\nrefused: {pid}: {why}" for pid, why in refused.items())
    (out / "table.md").write_text(text + "\n")
    return {"rows": rows, "refused": refused, "seed": seed, "count": count}


def grip_figure(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Peak measured grip / the item's limit, per item (x) and controller (marker); hollow
    markers: the item was lost (its peak says little); the line at 1 is the limit."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    products = list(dict.fromkeys(r["product"] for r in rows))
    names = list(dict.fromkeys(r["controller"] for r in rows))
    fig = Figure(figsize=(11, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    markers = "os^vD<>Px*"
    for k, name in enumerate(names):
        pts = [(products.index(r["product"]) + (k - len(names) / 2) * 0.08, r["peak_over_limit"], r["held"])
               for r in rows if r["controller"] == name and r["peak_over_limit"] is not None]
        for held in (True, False):
            xs = [p[0] for p in pts if p[2] is held]
            ys = [p[1] for p in pts if p[2] is held]
            ax.scatter(xs, ys, marker=markers[k % len(markers)], s=28, label=name if held else None,
                       color=f"C{k}", facecolors=f"C{k}" if held else "none")
    ax.axhline(1.0, color="k", lw=1, ls="--")
    ax.set_yscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_yticks([0.2, 0.5, 1.0, 2.0, 5.0])
    ax.set_xticks(range(len(products)), [p.replace("_", " ") for p in products], rotation=35, ha="right", fontsize=8)
    ax.set_ylabel("peak measured grip / limit [-]")
    ax.set_title("Grip controllers: peak measured grip from first contact to the end, against the item's limit\n"
                 "(limit: f_n,max, or 1.15 x the oracle where that is higher; hollow: item lost; dashed: the limit)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def grip_experiment(out: Path, workers: int, progress: Callable[[str], None] | None = None,
                    opts: Any = None) -> dict[str, Any]:
    """``python -m sim.experiments GRIP``: the oracles (resumed from ``out/../ORACLE/probes.jsonl``,
    the ORACLE experiment's store), then every item under every controller; ``table.md``."""
    from sim.physics.products import product_ids

    pids = list(product_ids())
    if progress is not None:
        progress("GRIP: the oracles (resumed from the ORACLE experiment's probes)")
    oracles = {r.product: r for r in find_oracles(pids, out.parent / "ORACLE" / "probes.jsonl", workers=workers)}
    if progress is not None:
        progress(f"GRIP: {len(pids) * len(CONTROLLERS)} picks")
    rows = compare_grips(pids, oracles, workers=workers)
    (out / "table.md").write_text(grip_table(rows))
    grip_figure(rows, out / "grip_comparison.png")
    return {"rows": rows}
