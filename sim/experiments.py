"""``python -m sim.experiments E1 [E2 ...]``: the thesis' chapter-6 experiments, rerunnable.

Each experiment writes its figures (PNG), a ``table.md`` and a ``summary.json`` into
``out/experiments/<id>/`` (``--out`` to change). Sweeps (E1, E2) go through
:mod:`sim.batch.sweep_runner`, so they run in parallel (``--workers``) and resume when rerun.

=====  =====================================================================================
E1     nominal ball, mu_stat 2.0, constant 4.91 N, Kp x Kd (195 runs): mean GQM, t%(GQM%>95%),
       GQM%_comb heatmaps with the optimum (thesis Fig. 6-3 to 6-5)
E2     the other balls, Kp, Kd in {50, 100, 500, 1000, 5000}: the Table 6-1 equivalent
E3     nominal ball, constant 2.45 N: raw slip, its PSD, the 250 Hz low-pass (Fig. 6-10 to 6-12)
E4     constant f_n,min,kin 3.82 N: the baseline (thesis Fig. 6-13)
E5     ESC gamma in {10, 30, 50, 70, 90} from 2.45 N against f_n,max (Fig. 6-15 to 6-17)
E6     pendulum: constant 3.82 N vs ESC gamma 50 (Fig. 6-18)
E7     simplified net and the full net with oranges, gamma 50 (Fig. 6-20)
E8     pendulum with excitation, gamma 50 (Fig. 6-22)
INV    every product with our default settings and with the thesis' (held, peak f_n,ref, excess)
ORACLE per item, the smallest constant reference holding it through the default pick (sim.batch.oracle)
GRIP   every item under several grip controllers against its limit and oracle (sim.batch.grip_compare)
SENSOR the balls under sdh2 sensing, frame rate, delay and noise varied (:mod:`sim.sensor_experiment`)
=====  =====================================================================================

The thesis runs use the ``thesis`` preset (``sim/data/presets/thesis.toml``); E5 to E8 also run our
defaults. Runs are resolved by :func:`sim.config.run_config.resolve`, run by :func:`sim.batch.pool.run_batch`.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sim.analysis.metrics import grasped_mask, item_bounds, run_metrics
from sim.batch.grip_compare import grip_experiment, random_experiment
from sim.batch.oracle import oracle_experiment
from sim.batch.pool import run_batch
from sim.batch.results_store import sweep_results
from sim.batch.sweep_file import load_sweep
from sim.batch.sweep_runner import run_sweep
from sim.batch.sweep_table import gqm_table
from sim.cli import InputError, OneLineParser, interruptible
from sim.config.run_config import resolve
from sim.config.scenario_config import ScenarioConfig
from sim.run.scenario import RunResult, run_scenario
from sim.sensor_experiment import ExperimentOptions, checked_options, run_sensor_experiment

__all__ = ["EXPERIMENTS", "main", "run_experiment"]


def _config(product: str, opts: ExperimentOptions, *, thesis: bool, excite: bool = False,
            mu_static: float | None = None, mu_kinetic: float | None = None, **ctl: Any) -> ScenarioConfig:
    """One run's configuration, resolved as a sweep's (:func:`sim.config.run_config.resolve`).
    Every experiment runs the thesis' pick, which ends holding the item above the place box:
    no placing, for our defaults too (placing is measured on its own, docs/results.md)."""
    return resolve({"product": product, "thesis": thesis, "excite": excite, "mu_static": mu_static,
                    "mu_kinetic": mu_kinetic, "place": False,
                    **({"sensor": opts.sensor} if opts.sensor else {}), **ctl})


def _run_many(configs: dict[str, ScenarioConfig], workers: int) -> dict[str, RunResult]:
    names = list(configs)
    results: dict[int, RunResult] = {}
    run_batch(run_scenario, [configs[n] for n in names], results.__setitem__, workers=min(workers, len(names)))
    return {n: results[i] for i, n in enumerate(names)}


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def _shade_phases(ax, result: RunResult) -> None:
    starts = sorted(result.phases.items(), key=lambda kv: kv[1])
    colours = {"squeeze": "#f4e4c1", "load": "#dcefd6", "excite": "#f7d6e0", "transport": "#d9edf2", "hold": "#eeeeee"}
    for i, (name, t0) in enumerate(starts):
        t1 = starts[i + 1][1] if i + 1 < len(starts) else result.sim_time_s
        if name in colours:
            ax.axvspan(t0, t1, color=colours[name], alpha=0.5, lw=0)


def _series_figure(results: dict[str, RunResult], title: str, path: Path, *, slip: bool = False) -> Path:
    """GQM and f_n,ref (with the measured force and the bounds) of several runs."""
    n = 3 if slip else 2
    fig = Figure(figsize=(11, 3.2 * n))
    axes = fig.subplots(n, 1, sharex=True)
    first = next(iter(results.values()))
    _shade_phases(axes[0], first)
    b = item_bounds(first)
    for name, r in results.items():
        s = r.series
        line, = axes[0].plot(s["t"], s["gqm"], lw=1.2, label=name)
        axes[1].plot(s["t"], s["fn_ref"], lw=1.4, color=line.get_color(), label=f"{name}: f_n,ref")
        axes[1].plot(s["t"], s["fn_meas"], lw=0.8, ls=":", color=line.get_color())
        if r.lost_at_s is not None:
            for ax in axes:
                ax.axvline(r.lost_at_s, color=line.get_color(), lw=1, ls="--")
        if slip:
            axes[2].plot(s["t"], s["slip_f_1"], lw=0.8, color=line.get_color(), label=f"{name}: finger 1")
    for val, lab, ls in ((b.fn_min_static_n, "f_n,min,stat", ":"), (b.fn_min_kinetic_n, "f_n,min,kin", "--"),
                         (b.fn_max_n, "f_n,max", "-.")):
        axes[1].axhline(val, color="k", lw=0.8, ls=ls, label=f"{lab} {val:.2f} N")
    axes[0].set_ylabel("GQM Q2 [-]")
    axes[1].set_ylabel("gripping force [N]")
    axes[0].legend(fontsize=8, loc="best")
    axes[1].legend(fontsize=7, loc="upper left", ncol=2)
    if slip:
        axes[2].set_ylabel("filtered slip [m/s]")
        axes[2].legend(fontsize=8)
    axes[-1].set_xlabel("time [s] (dotted: measured f_n; dashed vertical: item lost)")
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


_ROW_METRICS = (
    "held", "lost_at_s", "fn_ref_final_n", "fn_ref_peak_n", "fn_max_n", "excess_ratio", "gqm_mean",
    "gqm_min", "slip_peak_m_s", "wall_time_s",
)


def _row(name: str, r: RunResult, extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """A table row: the run's name and its main metrics (plus the ``extra`` metric names)."""
    m = run_metrics(r)
    return {"run": name, **{k: m[k] for k in _ROW_METRICS + extra}}


def _markdown(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    keys = list(rows[0])

    def fmt(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(fmt(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- sweep experiments
def _sweep(name: str, out: Path, workers: int, progress) -> list[dict[str, Any]]:
    sweep = load_sweep(name)
    results_path = out / "results.jsonl"

    def prog(done: int, total: int, elapsed: float, rec: dict[str, Any]) -> None:
        if progress is not None:
            progress(f"{name}: {done}/{total} runs, {elapsed:.0f} s")

    run_sweep(sweep, results_path, workers=workers, progress=prog)
    return sweep_results(sweep, results_path)


def _heatmaps(rows: list[dict[str, Any]], path: Path, title: str) -> dict[str, Any]:
    kps = sorted({r["params"]["kp"] for r in rows})
    kds = sorted({r["params"]["kd"] for r in rows})
    grids = {k: np.full((len(kps), len(kds)), np.nan) for k in ("gqm_mean", "t_percent", "gqm_percent_comb")}
    for r in rows:
        i, j = kps.index(r["params"]["kp"]), kds.index(r["params"]["kd"])
        for k in grids:
            grids[k][i, j] = np.nan if r[k] is None else r[k]
    comb = np.nan_to_num(grids["gqm_percent_comb"], nan=-1.0)
    bi, bj = np.unravel_index(int(np.argmax(comb)), comb.shape)
    fig = Figure(figsize=(16, 5))
    axes = fig.subplots(1, 3)
    for ax, (k, lab) in zip(axes, (("gqm_mean", "mean GQM [-]"), ("t_percent", "t%(GQM% > 95%) [%]"),
                                     ("gqm_percent_comb", "GQM%_comb [%]"))):
        im = ax.imshow(grids[k], origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(kds)), [f"{v:g}" for v in kds], rotation=90, fontsize=7)
        ax.set_yticks(range(len(kps)), [f"{v:g}" for v in kps], fontsize=7)
        ax.set_xlabel("Kd [1/s]")
        ax.set_ylabel("Kp [1/s^2]")
        ax.set_title(lab)
        ax.plot(bj, bi, "s", ms=12, mfc="none", mec="k", mew=2)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(f"{title} (black square: best GQM%_comb at Kp {kps[bi]:g}, Kd {kds[bj]:g})")
    fig.tight_layout()
    _save(fig, path)
    return {"best_kp": kps[bi], "best_kd": kds[bj], "best_comb": float(comb[bi, bj])}


def e1(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    recs = _sweep("e1_gains", out, workers, progress)
    rows = gqm_table(recs)
    best = _heatmaps(rows, out / "e1_heatmaps.png", "E1: nominal ball, mu_stat 2.0, constant 4.91 N")
    first = next((r for r in rows if r["params"]["kp"] == 1 and r["params"]["kd"] == 100), None)
    held = sum(1 for r in rows if r["held"])
    summary = {
        "runs": len(rows), "held": held, "gqm_max_mean": rows[0]["gqm_ref"] if rows else None,
        "gqm_mean_kp1_kd100": first["gqm_mean"] if first else None, **best,
        "thesis": {"gqm_mean_kp1_kd100": 0.0373, "gqm_max": 0.0512, "best_kp": 500, "best_kd": 500},
    }
    table = [{"kp": r["params"]["kp"], "kd": r["params"]["kd"], "held": r["held"], "gqm_mean": r["gqm_mean"],
              "t_percent": r["t_percent"], "gqm_percent_comb": r["gqm_percent_comb"]} for r in rows]
    (out / "table.md").write_text(_markdown(table))
    return summary


def e2(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    recs = _sweep("e2_balls", out, workers, progress)
    by_product: dict[str, list] = {}
    for r in recs:
        by_product.setdefault(r["params"]["product"], []).append(r)
    table = []
    for product, prs in by_product.items():
        rows = gqm_table(prs)
        held = [r for r in rows if r["held"]]

        def comb(rows: list[dict[str, Any]], kp: float, kd: float) -> float | None:
            for r in rows:
                if r["params"]["kp"] == kp and r["params"]["kd"] == kd and r["held"]:
                    return r["gqm_percent_comb"]
            return None

        # only runs that held the item count: GQM%_comb of a lost run says nothing useful
        best = max(held, key=lambda r: r["gqm_percent_comb"] or 0.0) if held else None
        table.append({
            "product": product,
            "kp_opt": best["params"]["kp"] if best else None,
            "kd_opt": best["params"]["kd"] if best else None,
            "comb_opt": best["gqm_percent_comb"] if best else None,
            "comb_500_500": comb(rows, 500, 500), "comb_100_500": comb(rows, 100, 500),
            "held_runs": len(held), "runs": len(rows),
        })
    (out / "table.md").write_text(_markdown(table))
    return {"table": table}


def e3(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    cfg = _config("nominal_ball", opts, thesis=True, constant_force_n=2.45)
    r = run_scenario(cfg)
    s = r.series
    grasp = grasped_mask(s)
    t = s["t"][grasp]
    raw = s["slip_raw_1"][grasp]
    dt = cfg.dt_s
    # periodogram of the raw slip while grasped (Hann window), one-sided PSD [(m/s)^2 / Hz]
    x = raw - raw.mean()
    w = np.hanning(len(x))
    spec = np.fft.rfft(x * w)
    freqs = np.fft.rfftfreq(len(x), dt)
    psd = (np.abs(spec) ** 2) * 2 * dt / np.sum(w**2)
    cum = np.cumsum(psd)
    share_250 = float(cum[freqs <= 250.0][-1] / cum[-1]) if cum[-1] > 0 else math.nan
    fig = Figure(figsize=(11, 9))
    ax = fig.subplots(3, 1)
    ax[0].plot(t, raw, lw=0.6, label="raw slip, finger 1")
    ax[0].plot(t, s["slip_f_1"][grasp], lw=1.0, label="filtered (250 Hz)")
    if r.lost_at_s is not None:
        ax[0].axvline(r.lost_at_s, color="r", ls="--", label=f"lost at {r.lost_at_s:.3f} s")
    ax[0].set_ylabel("slip [m/s]")
    ax[0].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    ax[1].loglog(freqs[1:], psd[1:], lw=0.7)
    ax[1].axvline(250.0, color="k", ls="--", label="cut-off 250 Hz")
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel("PSD [(m/s)^2/Hz]")
    ax[1].legend(fontsize=8)
    ax[2].semilogx(freqs[1:], cum[1:] / cum[-1], lw=1)
    ax[2].axvline(250.0, color="k", ls="--")
    ax[2].set_xlabel("frequency [Hz]")
    ax[2].set_ylabel("cumulative share of power")
    fig.suptitle(f"E3: nominal ball, constant 2.45 N, mu (1.0; 0.8): {'held' if r.held else 'lost'}; "
                 f"{100 * share_250:.1f} % of the slip power below 250 Hz")
    fig.tight_layout()
    _save(fig, out / "e3_slip_psd.png")
    rows = [_row("constant 2.45 N", r)]
    (out / "table.md").write_text(_markdown(rows))
    return {"held": r.held, "lost_at_s": r.lost_at_s, "power_share_below_250hz": share_250, "rows": rows,
            "thesis": {"held": False, "cutoff_hz": 250}}


def _compare(configs: dict[str, ScenarioConfig], title: str, figure: Path, thesis: dict[str, Any],
             workers: int, *, slip: bool = False) -> dict[str, Any]:
    """Run a few configurations side by side: one figure, one table, the summary."""
    results = _run_many(configs, workers)
    _series_figure(results, title, figure, slip=slip)
    rows = [_row(n, r) for n, r in results.items()]
    (figure.parent / "table.md").write_text(_markdown(rows))
    return {"rows": rows, "thesis": thesis}


def e4(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    return _compare(
        {"constant 3.82 N": _config("nominal_ball", opts, thesis=True, constant_force_n=3.82),
         "constant 2.45 N": _config("nominal_ball", opts, thesis=True, constant_force_n=2.45)},
        "E4: nominal ball, constant f_n,min,kin 3.82 N (baseline) vs 2.45 N", out / "e4_baseline.png",
        {"held_at_3.82": True}, workers)


def e5(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    # the gamma grid of the shipped e5_gamma sweep, run here with its full time series
    configs = {f"gamma {g:g} (thesis settings)": _config("nominal_ball", opts, thesis=True, gamma=g) for g in (10, 30, 50, 70, 90)}
    configs["ours (defaults)"] = _config("nominal_ball", opts, thesis=False)
    return _compare(configs, "E5: nominal ball, ESC from 2.45 N: gamma sweep vs f_n,max", out / "e5_gamma.png",
                       {"gamma_10": "fails", "gamma_30_50": "below f_n,max", "gamma_70": "just above",
                        "gamma_90": "far above"}, workers)


def e6(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    return _compare(
        {"constant 3.82 N": _config("pendulum", opts, thesis=True, constant_force_n=3.82),
         "ESC gamma 50 (thesis settings)": _config("pendulum", opts, thesis=True, gamma=50.0),
         "ours (defaults)": _config("pendulum", opts, thesis=False)},
        "E6: pendulum, constant 3.82 N vs ESC", out / "e6_pendulum.png",
        {"constant": "lost", "esc_50": "held, large adaptation at lift-off"}, workers)


def e7(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    return _compare(
        {"simplified net, gamma 50 (thesis settings)": _config("simplified_net", opts, thesis=True, gamma=50.0),
         "full net, gamma 50 (thesis settings)": _config("net_with_oranges", opts, thesis=True, gamma=50.0),
         "pendulum, gamma 50 (thesis settings)": _config("pendulum", opts, thesis=True, gamma=50.0),
         "full net, ours (defaults)": _config("net_with_oranges", opts, thesis=False)},
        "E7: simplified and full net with oranges vs pendulum", out / "e7_nets.png",
        {"simplified_net": "held, less adaptation and lower final f_n than the pendulum"}, workers)


def e8(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    return _compare(
        {"excitation, gamma 50 (thesis settings)": _config("pendulum", opts, thesis=True, gamma=50.0, excite=True),
         "no excitation, gamma 50 (thesis settings)": _config("pendulum", opts, thesis=True, gamma=50.0),
         "excitation, ours (defaults)": _config("pendulum", opts, thesis=False, excite=True)},
        "E8: pendulum with excitation before transport", out / "e8_excitation.png",
        {"excitation": "adaptation during the shake, lower final f_n than E6"}, workers, slip=True)


def inventory(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:
    """Every product of the inventory with the default settings (issue 4's 'Must show'), and
    with the thesis' settings for comparison."""
    from sim.physics.products import product_ids

    configs = {}
    for pid in product_ids():
        configs[f"{pid} | defaults"] = _config(pid, opts, thesis=False)
        configs[f"{pid} | thesis"] = _config(pid, opts, thesis=True, gamma=50.0)
    results = _run_many(configs, workers)
    rows = []
    for name, r in results.items():
        row = _row(name, r, extra=("fn_min_kinetic_n",))
        pid, settings = name.split(" | ")
        rows.append({"product": pid, "settings": settings, **{k: v for k, v in row.items() if k != "run"}})
    (out / "table.md").write_text(_markdown(rows))
    return {"rows": rows}


def sensor(out: Path, workers: int, progress, opts: ExperimentOptions) -> dict[str, Any]:  # issue 18's grid, sim.sensor_experiment
    return run_sensor_experiment(out, workers, progress, opts.products)


EXPERIMENTS: dict[str, Callable[[Path, int, Any, ExperimentOptions], dict[str, Any]]] = {
    "E1": e1, "E2": e2, "E3": e3, "E4": e4, "E5": e5, "E6": e6, "E7": e7, "E8": e8, "INV": inventory,
    "ORACLE": oracle_experiment, "GRIP": grip_experiment, "SENSOR": sensor, "RANDOM": random_experiment,
}
THESIS_EXPERIMENTS = ("E1", "E2", "E3", "E4", "E5", "E6", "E7", "E8", "INV")  # 'all' (ORACLE, GRIP, SENSOR: an hour+)


def run_experiment(eid: str, out_root: Path, workers: int, progress=None, opts: ExperimentOptions | None = None
                   ) -> dict[str, Any]:
    """Run one experiment with the options ``opts``; returns its summary (also in ``summary.json``)."""
    if eid not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {eid!r}; known: {', '.join(EXPERIMENTS)}")
    out = out_root / eid
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = EXPERIMENTS[eid](out, workers, progress, ExperimentOptions() if opts is None else opts)
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


@interruptible
def main(argv: Sequence[str] | None = None) -> int:
    p = OneLineParser(prog="python -m sim.experiments", description="Rerun the thesis' experiments and ours.")
    p.add_argument("ids", nargs="+", help="experiment ids (E1 ... E8, INV, ORACLE, GRIP, RANDOM, SENSOR) or 'all' (E1-E8, INV)")
    p.add_argument("--out", type=Path, default=Path("out/experiments"), help="output folder")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--sensor", metavar="NAME", help="tactile sensor preset for E3-E8, INV and RANDOM (default ideal)")
    p.add_argument("--products", metavar="ID,ID", help="SENSOR's items (default: the inventory's balls)")
    try:
        args = p.parse_args(argv)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ids = list(THESIS_EXPERIMENTS) if args.ids == ["all"] else [i.upper() for i in args.ids]
    unknown = [i for i in ids if i not in EXPERIMENTS]
    if unknown or args.workers < 1:
        print(f"error: unknown experiment {unknown[0]!r}; known: {', '.join(EXPERIMENTS)}" if unknown
              else "error: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        opts = checked_options(args.sensor, args.products)
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {args.out} is not a folder")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from sim.progress import run_each

    run_each(ids, lambda eid, progress: run_experiment(eid, args.out, args.workers, progress=progress, opts=opts),
             folder_of=lambda eid: args.out / eid, desc="experiments", unit="exp")
    return 0


if __name__ == "__main__":
    sys.exit(main())
