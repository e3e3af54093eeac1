"""``python -m sim.pick``: one pick and place of an item, with numbers, plots and a video.

Exit status: 0 when the simulation ran (held or lost is in the output), 2 for bad input
(one line on stderr naming the problem, before any simulation), 3 when the simulation diverged
(a non-finite state, the item through a floor, runaway penetration, a failing step; the reason
is printed), 130 when interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

from sdh_control.config import ControllerConfig
from sdh_control.memory import ProductMemory
from sdh_control.grasp_pose import APPROACH_OPENING_RAD
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PHASES
from sim.analysis.bound_flags import exceeded_bounds
from sim.analysis.metrics import item_bounds, run_metrics
from sim.cli import EXIT_BAD_INPUT, EXIT_DIVERGED, InputError, OneLineParser, check_output_path, interruptible, safe_text
from sim.config.run_config import load_config, load_preset, resolve, save_config
from sim.config.scenario_config import ScenarioConfig
from sim.loader import one_line
from sim.output_paths import ANIMATION_SUFFIXES, FIGURE_SUFFIXES, check_output
from sim.physics.products import load_inventory, load_product_file
from sim.progress import SimTimeBar, progress_bar, wrote
from sim.run.scenario import RunResult, planned_sim_time_s, run_scenario

__all__ = ["main", "run", "run_repeated", "config_of", "summary_text", "build_parser", "SimulationFailed", "MAX_FPS"]

#: the most animation frames per second: beyond a 120 Hz display's rate frames only cost
#: memory (1e9 fps asked for 12 GiB)
MAX_FPS = 120.0
#: most picks of one --repeat
MAX_REPEAT = 20


class SimulationFailed(RuntimeError):
    """The simulation raised after its configuration was accepted: reported as diverged (exit 3)."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m sim.pick", description="Pick and place one item with the simulated SDH.")
    p.add_argument("--config", type=Path, metavar="PATH",
                   help="run file written by --save-config: rerun that run (options given here change it)")
    p.add_argument("--save-config", type=Path, metavar="PATH",
                   help="write the run's full configuration to this new TOML file (never overwrites)")
    p.add_argument("--product", help="product id (default nominal_ball, or the one product of --product-file)")
    p.add_argument("--product-file", type=Path, help="TOML file with your own products")
    p.add_argument("--list-products", action="store_true", help="list the products and exit")
    p.add_argument("--gamma", type=float, help=f"extremum-seeking gain [N/m] (default {ControllerConfig.gamma:g})")
    p.add_argument("--kp", type=float, help=f"computed-torque Kp [1/s^2] (default {ControllerConfig.kp:g})")
    p.add_argument("--kd", type=float, help=f"computed-torque Kd [1/s] (default {ControllerConfig.kd:g})")
    p.add_argument("--fn-init", type=float, help=f"initial reference gripping force [N] (default {ControllerConfig.fn_init_n:g})")
    p.add_argument("--constant-force", type=float, metavar="N", help="no high level: hold this reference [N]")
    p.add_argument("--excite", action="store_true", help="shake before transport (thesis 6-4)")
    p.add_argument("--gentle-close", action=argparse.BooleanOptionalAction, default=None,
                   help="close fast, then slowly near the expected contact (the default: close_clearance_rad = the "
                        f"approach's opening {APPROACH_OPENING_RAD:g} rad; sdh_control.closing); --no-gentle-close: "
                        f"at a constant {ControllerConfig.close_speed_rad_s:g} rad/s (the thesis')")
    p.add_argument("--no-load-phase", action="store_true", help="no slow lift-off before transport")
    p.add_argument("--no-place", action="store_true",
                   help="do not place the item: hold it above the place box (the pick before placing)")
    p.add_argument("--hold-s", type=float, metavar="S",
                   help=f"hold the item above the place box for S seconds (implies --no-place; default "
                        f"{SequenceConfig.hold_s:g}); the JSON's fn_ref_hold_growth says how much the reference grew")
    p.add_argument("--thesis", action="store_true",
                   help="the thesis' settings (sim/data/presets/thesis.toml): " + ", ".join(
                       f"{k} {v:g}" if isinstance(v, float) else f"{k} {str(v).lower()}"
                       for table in load_preset("thesis").values() for k, v in table.items()))
    p.add_argument("--preset", metavar="NAME",
                   help="apply a preset of sim/data/presets (e.g. gated_probe, the minimal-grip research candidate)")
    p.add_argument("--mu-static", type=float, help="gripper-item static friction (default the product's)")
    p.add_argument("--mu-kinetic", type=float, help="gripper-item kinetic friction (default the product's)")
    p.add_argument("--dt", type=float, help=f"time step [s], 0.0001 to below 0.002 with the 250 Hz slip filter (default {ScenarioConfig.dt_s:g})")
    p.add_argument("--ground-truth", action="store_true", help="feed the true item position to the controller (comparison only)")
    p.add_argument("--sensor", metavar="NAME",
                   help="tactile sensor model: a preset of sim/data/sensors (ideal, sdh2; default ideal)")
    p.add_argument("--json", metavar="PATH|-", help="write the metrics as JSON ('-' for stdout)")
    p.add_argument("--series", type=Path, metavar="PATH",
                   help="write the time series, units in the column names (.csv, or .parquet)")
    p.add_argument("--plot", type=Path, metavar="PATH", help="write the figure of the run (.png, .pdf or .svg)")
    p.add_argument("--animate", type=Path, metavar="PATH",
                   help="write an animation of the run (.gif, or .mp4 with the ffmpeg of imageio-ffmpeg)")
    p.add_argument("--fps", type=float, default=25.0, help="animation frames per second (default 25)")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.add_argument("--repeat", type=int, default=1, metavar="N",
                   help=f"pick the item N times (at most {MAX_REPEAT}), each pick starting from what the one "
                        "before learned (product memory, thesis 7-2; sdh_control.memory); the later picks are "
                        "the JSON's 'repeats' (default 1)")
    return p


def config_of(
    *,
    config: Path | None = None,
    product: str | None = None,
    product_file: Path | None = None,
    gamma: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
    fn_init: float | None = None,
    constant_force: float | None = None,
    excite: bool | None = None,
    load_phase: bool | None = None,
    place: bool | None = None,
    hold_s: float | None = None,
    thesis: bool = False,
    mu_static: float | None = None,
    mu_kinetic: float | None = None,
    dt: float | None = None,
    ground_truth: bool | None = None,
    gentle_close: bool | None = None,
    preset: str | None = None,
    sensor: str | None = None,
) -> ScenarioConfig:
    """The run's configuration (:func:`sim.config.run_config.resolve`): the run file ``config`` (or
    the defaults), the thesis' preset if ``thesis``, then every option given (None: not given;
    ``gentle_close`` True sets ``close_clearance_rad`` to the approach's opening, False unsets it)."""
    options = {"product": product, "product_file": None if product_file is None else str(product_file),
               "gamma": gamma, "kp": kp, "kd": kd, "fn_init_n": fn_init, "constant_force_n": constant_force,
               "excite": excite, "load_phase": load_phase, "hold_s": hold_s,
               "place": False if hold_s is not None and place is None else place, "mu_static": mu_static, "mu_kinetic": mu_kinetic,
               "dt_s": dt, "ground_truth_estimate": ground_truth, "sensor": sensor,
               "close_clearance_rad": None if gentle_close is None else (APPROACH_OPENING_RAD if gentle_close else "none")}
    params = {name: v for name, v in options.items() if v is not None}
    if thesis:
        params["thesis"] = True
    if preset is not None:
        params["preset"] = preset
    return resolve(params, base=None if config is None else load_config(config))


def run(*, save_config_to: Path | None = None, progress=None, progress_for=None, memory: ProductMemory | None = None,
        **options) -> RunResult:
    """Run the configuration of :func:`config_of` (same keywords); with ``save_config_to``,
    first write it there (a new file). ``progress`` is called with the simulated time [s]
    (:func:`sim.run.scenario.run_scenario`); ``progress_for(config)``, if given, makes it once
    the configuration is resolved (the CLI's bar, whose total is the run's planned time).
    ``memory``: start the controller from an earlier pick's product memory (eq. M1)."""
    cfg = config_of(**options)
    if save_config_to is not None:
        save_config(cfg, save_config_to)
    if progress_for is not None:
        progress = progress_for(cfg)
    try:
        return run_scenario(cfg, progress=progress, memory=memory)
    except Exception as exc:  # noqa: BLE001 - e.g. pybullet.error: the simulation's fault, not the input's
        raise SimulationFailed(f"the simulation failed: {type(exc).__name__}: {one_line(exc)}") from exc


def run_repeated(*, repeat: int, save_config_to: Path | None = None, **options) -> list[RunResult]:
    """``repeat`` picks of the same configuration (:func:`run`'s keywords), each starting from the
    product memory the pick before it left (thesis 7-2); a pick that was not held learned
    nothing, and the next starts afresh."""
    if type(repeat) is not int or not 1 <= repeat <= MAX_REPEAT:
        raise InputError(f"--repeat must be an integer from 1 to {MAX_REPEAT}, got {repeat!r}")
    results = [run(save_config_to=save_config_to, **options)]
    while len(results) < repeat:
        results.append(run(memory=results[-1].memory, **options))
    return results


def summary_text(metrics: dict[str, Any]) -> str:
    """A few readable lines about a run."""
    def f(key: str, fmt: str = "{:.2f}") -> str:
        v = metrics.get(key)
        return "n/a" if v is None else fmt.format(v)

    if metrics["diverged"]:
        outcome = f"DIVERGED: {metrics['diverged_reason']}"
    elif metrics["held"]:
        outcome = "HELD to the place location"
    else:
        outcome = f"LOST at {f('lost_at_s', '{:.3f}')} s ({metrics['lost_reason']})"
    if metrics.get("placed") is not None:
        outcome += ("; PLACED in the place box" if metrics["placed"] else f"; NOT PLACED ({metrics['place_reason']})")
    ctl = metrics["controller"]
    exceeded = exceeded_bounds(metrics)
    lines = [
        f"product        {metrics['product']}",
        f"outcome        {outcome}",
        *([f"BOUNDS EXCEEDED {'; '.join(exceeded)}"] if exceeded else []),
        f"controller     Kp {ctl['kp']:g}, Kd {ctl['kd']:g}, "
        + (f"constant f_n,ref {ctl['constant_force_n']:g} N" if ctl["constant_force_n"] is not None
           else f"ESC gamma {ctl['gamma']:g} N/m from {ctl['fn_init_n']:g} N"),
        f"f_n,ref        initial {f('fn_ref_initial_n')} N, final {f('fn_ref_final_n')} N, peak {f('fn_ref_peak_n')} N "
        f"(excess ratio {f('excess_ratio')} of f_n,min,kin)",
        f"f_n measured   peak {f('fn_measured_peak_n')} N, mean {f('fn_measured_mean_n')} N",
        *(["  by phase     " + ", ".join(f"{k} {'n/a' if v is None else format(v, '.2f')}"
                                          for k, v in sorted(metrics["fn_measured_peak_by_phase"].items(),
                                                             key=lambda kv: PHASES.index(kv[0]))) + " N"]
          if metrics.get("fn_measured_peak_by_phase") else []),
        f"item bounds    f_n,min,stat {f('fn_min_static_n')} N, f_n,min,kin {f('fn_min_kinetic_n')} N, "
        f"f_n,max {f('fn_max_n')} N",
        f"grasp quality  GQM mean {f('gqm_mean', '{:.4f}')}, min {f('gqm_min', '{:.4f}')}, "
        f"t%(GQM% > 95%) {f('t_percent_gqm_above_95', '{:.1f}')} %",
        f"slip           peak filtered {f('slip_peak_m_s', '{:.4f}')} m/s, raw {f('slip_raw_peak_m_s', '{:.4f}')} m/s; "
        f"peak penetration {f('penetration_peak_m', '{:.2e}')} m",
        *([f"placing        touch-down true {f('touchdown_true_s', '{:.4f}')} s, felt {f('touchdown_detected_s', '{:.4f}')} s; "
           f"release drop {f('release_drop_m', '{:.4f}')} m; floor impact {f('place_impact_n')} N "
           f"({f('place_impact_ratio')} x weight); peak grip {f('place_grip_peak_n')} N "
           f"({f('place_grip_ratio')} x f_n,max)"] if metrics.get("placed") is not None else []),
        *([f"hold           the reference grew {100.0 * metrics['fn_ref_hold_growth']:+.1f} % over the hold"]
          if metrics.get("fn_ref_hold_growth") is not None else []),
        "phase starts   " + ", ".join(f"{k} {v:.2f}" for k, v in sorted(metrics["phases"].items(),
                                                                    key=lambda kv: PHASES.index(kv[0]))) + " s",
        f"time           sim {f('sim_time_s')} s, wall {f('wall_time_s')} s, real-time factor {f('real_time_factor')}",
    ]
    for k, rep in enumerate(metrics.get("repeats", ()), start=2):
        rf = lambda key: "n/a" if rep.get(key) is None else f"{rep[key]:.2f}"  # noqa: E731
        state = "DIVERGED" if rep["diverged"] else ("held" if rep["held"] else "LOST")
        if rep.get("placed") is not None:
            state += ", placed" if rep["placed"] else ", not placed"
        lines.append(f"pick {k:<9d} {state}; from memory f_n,ref {rep['controller']['fn_init_n']:.2f} N, "
                     f"mass {rep['controller']['nominal']['mass_kg']:.3f} kg; peak measured {rf('fn_measured_peak_n')} N, "
                     f"final f_n,ref {rf('fn_ref_final_n')} N")
    return "\n".join(lines)


def _check_finite(args: argparse.Namespace) -> None:
    for name in ("gamma", "kp", "kd", "fn_init", "constant_force", "mu_static", "mu_kinetic", "dt", "fps", "hold_s"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise InputError(f"--{name.replace('_', '-')} must be a finite number, got {v}")
    if not 0 < args.fps <= MAX_FPS:
        raise InputError(f"--fps must be in (0, {MAX_FPS:g}], got {args.fps:g}")
    if args.json is not None and args.json != "-":
        check_output(args.json, None, "--json")
        _check_not_foreign(Path(args.json))
    if args.plot is not None:
        check_output(args.plot, FIGURE_SUFFIXES, "--plot")
    if args.series is not None:
        from sim.analysis.series_table import SERIES_SUFFIXES, check_series_path

        check_output(args.series, SERIES_SUFFIXES, "--series")
        check_series_path(args.series)
    if args.animate is not None and check_output(args.animate, ANIMATION_SUFFIXES, "--animate") == ".mp4":
        from sim.analysis.animate import ffmpeg_path

        ffmpeg_path()  # ValueError when no ffmpeg can be found
    for flag, path in (("--json", None if args.json in (None, "-") else args.json), ("--plot", args.plot),
                       ("--animate", args.animate), ("--series", args.series)):
        if path is not None:
            check_output_path(Path(path), flag)


def _check_not_foreign(path: Path) -> None:
    """An existing ``--json`` file is replaced only if it is a pick's JSON (an object with the
    pick's ``held`` key): a file of the user's own is never overwritten."""
    if not path.is_file() or path.stat().st_size == 0:
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8", errors="strict"))
    except (ValueError, UnicodeDecodeError):
        old = None
    if not (isinstance(old, dict) and "held" in old and "fn_measured_peak_n" in old):
        raise InputError(f"--json {safe_text(path)} exists and is not a pick's JSON; it is not overwritten "
                         "(give another path or remove it)")


@interruptible
def main(argv: Sequence[str] | None = None) -> int:
    bars: list[SimTimeBar] = []
    args = None
    try:
        args = build_parser().parse_args(argv)
        _check_finite(args)
        if args.list_products:
            inventory = load_inventory()
            if args.product_file is not None:
                inventory.update(load_product_file(args.product_file))
            for pid, prod in inventory.items():
                print(f"{pid:22s} {prod.kind:9s} {prod.mass_kg:.3f} kg  {safe_text(prod.name)}")
            return 0

        def progress_for(cfg: ScenarioConfig) -> SimTimeBar:
            bars.append(SimTimeBar(planned_sim_time_s(cfg), desc=cfg.product.product_id))
            return bars[-1]
        results = run_repeated(
            repeat=args.repeat, config=args.config, save_config_to=args.save_config, product=args.product,
            product_file=args.product_file, gamma=args.gamma, kp=args.kp, kd=args.kd, fn_init=args.fn_init,
            constant_force=args.constant_force, excite=True if args.excite else None,
            load_phase=False if args.no_load_phase else None, place=False if args.no_place else None,
            hold_s=args.hold_s, thesis=args.thesis, preset=args.preset, mu_static=args.mu_static,
            mu_kinetic=args.mu_kinetic, dt=args.dt, ground_truth=True if args.ground_truth else None,
            gentle_close=args.gentle_close, sensor=args.sensor,
            progress_for=None if args.quiet else progress_for,
        )
        result = results[0]
        for bar, res in zip(bars, results):
            bar(res.sim_time_s)
            bar.close(finished=True)
    except KeyboardInterrupt:
        for bar in bars:
            bar.close(finished=False)
        raise
    except SimulationFailed as exc:
        for bar in bars:
            bar.close(finished=False)
        print(f"diverged: {safe_text(one_line(exc))}", file=sys.stderr)
        return EXIT_DIVERGED
    except (InputError, ValueError, FileNotFoundError, OSError) as exc:
        for bar in bars:
            bar.close(finished=False)
        msg = one_line(exc)
        print(f"error: {safe_text(msg)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics = run_metrics(result)
    if len(results) > 1:
        metrics["repeats"] = [run_metrics(r) for r in results[1:]]
    if args.json is not None:
        text = json.dumps(metrics, indent=2, sort_keys=True)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
            if not args.quiet:
                wrote(args.json, "metrics, JSON")
    if args.series is not None:
        from sim.analysis.series_table import write_series

        write_series(result.series, args.series)
        if not args.quiet:
            wrote(args.series, "time series")
    if args.plot is not None:
        from sim.analysis.plots import plot_run

        plot_run(result, item_bounds(result), args.plot)
        if not args.quiet:
            wrote(args.plot, "figure")
    if args.animate is not None:
        from sim.analysis.animate import animate_run

        frames = None if args.quiet else progress_bar(total=None, desc="animation", unit="frame")

        def frame_done(done: int, total: int) -> None:
            frames.total = total
            frames.update(done - frames.n)

        try:
            animate_run(result, args.animate, fps=args.fps, progress=None if frames is None else frame_done)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        finally:
            if frames is not None:
                frames.close()
        if not args.quiet:
            wrote(args.animate, "animation")
    if not args.quiet and args.json != "-":
        print(summary_text(metrics))
    bad = next((r for r in results if r.diverged), None)
    if bad is not None and (args.quiet or args.json == "-" or bad is not result):
        print(f"diverged: {bad.diverged_reason}", file=sys.stderr)  # the summary says it otherwise
    return EXIT_DIVERGED if bad is not None else 0


if __name__ == "__main__":
    sys.exit(main())
