"""The picture of one pick-and-place run (PNG, PDF or SVG): grasp quality, forces, slip, paths, phases.

Left, four panels over time (shared axis, phases shaded, their names on top, the loss time
as a red line): (1) the GQM (grasp isotropy index Q2); (2) the reference gripping force
f_n,ref, the measured f_n (pads) and pybullet's total normal force with the three bounds
(thesis eqs 4-12 to 4-14) as dashed lines; (3) raw and filtered slip of both fingers;
(4) palm and item position. Right: the x-z scene (boxes, palm and item paths, the gripper and
item at the grasp and at the end) and a text summary of the run. Every legend stands outside
its panel's data (to the right of the time panels), the raw slip is drawn thin but opaque under
the filtered one, and the terms are defined at the foot of the figure.

Drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot, no global state.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from matplotlib.transforms import blended_transform_factory

from sdh_control.grasp import ForceBounds
from sdh_control.model import HandModel
from sim.analysis.animate import (
    BOX_COLOUR,
    FINGER_COLOURS,
    box_outlines,
    default_boxes,
    gripper_outlines,
    item_links,
    phase_spans,
)
from sim.output_paths import FIGURE_SUFFIXES

__all__ = ["plot_run", "PHASE_COLOURS", "outcome_text", "GLOSSARY"]

#: the terms of the figure, printed at its foot
GLOSSARY = (
    "GQM (Q2): grasp isotropy index sigma_min/sigma_max of the grasp's H matrix (0 to 1, higher is better).  "
    "f_n,ref: the controller's reference gripping force; f_n measured: the pads' force; f_n true: pybullet's "
    "normal force.\nf_n,min,stat / f_n,min,kin: least force that holds the item with static / kinetic "
    "friction; f_n,max: largest force before the item is crushed (thesis eqs 4-12 to 4-14, true item).  "
    "slip: speed of the pad's centre of pressure (raw, and through the 250 Hz low-pass).  "
    "Shaded: phases (name on top, shading from each start time).")

PHASE_COLOURS = {
    "settle": "#e8e8e8",
    "close": "#d9e6f5",
    "squeeze": "#f7e3c6",
    "load": "#dff2d8",
    "excite": "#f5d9e6",
    "transport": "#d8efef",
    "hold": "#ecebd5",
    "steady": "#f0e6d2",
    "lower": "#e4dcf2",
    "release": "#f2dcdc",
    "open": "#dcecf2",
    "retreat": "#efefef",
}


def outcome_text(result) -> str:
    """One line: ``held``, ``LOST at 1.234 s (reason)`` or ``DIVERGED (reason)``."""
    if result.diverged:
        return f"DIVERGED ({result.diverged_reason})" if result.diverged_reason else "DIVERGED"
    if result.lost_at_s is not None:
        reason = f" ({result.lost_reason})" if result.lost_reason else ""
        return f"LOST at {result.lost_at_s:.3f} s{reason}"
    return "held" if result.held else "not held"


def _finite(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[np.isfinite(a)]


def _shade_phases(ax, spans, names: bool) -> None:
    t_lo, t_hi = spans[0][1], spans[-1][2]
    width = max(t_hi - t_lo, 1e-9)
    trans = blended_transform_factory(ax.transData, ax.transAxes)
    for name, t0, t1 in spans:
        ax.axvspan(t0, t1, color=PHASE_COLOURS.get(name, "#eeeeee"), alpha=0.7, lw=0, zorder=0)
        ax.axvline(t0, color="0.55", lw=0.6, zorder=0.5)
        if names:
            narrow = (t1 - t0) / width < 0.07
            ax.text(0.5 * (t0 + t1), 1.02, name, transform=trans, ha="center", va="bottom",
                    fontsize=8.5, rotation=90 if narrow else 0, color="0.25", clip_on=False)


def _time_panels(axes, result, bounds: ForceBounds | None) -> None:
    s = result.series
    t = np.asarray(s["t"], dtype=float)
    ax_q, ax_f, ax_s, ax_p = axes
    # (1) GQM
    gqm = np.asarray(s["gqm"], dtype=float)
    ax_q.plot(t, gqm, color="k", lw=1.2, label="GQM (Q2)")
    g = _finite(gqm)
    if len(g):
        g_lo, g_hi = float(np.min(g)), float(np.max(g))
        pad = max(0.05 * g_hi, 0.1 * (g_hi - g_lo), 1e-6)
        ax_q.set_ylim(max(0.0, g_lo - pad), g_hi + pad)
        ax_q.axhline(float(np.mean(g)), color="0.4", ls=":", lw=1.0, label=f"mean {np.mean(g):.4f}")
    else:
        ax_q.set_ylim(0.0, 1.0)
        ax_q.text(0.5, 0.5, "no grasp: GQM undefined", transform=ax_q.transAxes, ha="center", va="center",
                  color="0.4")
    ax_q.set_ylabel("GQM Q2 [-]")
    # (2) forces
    ax_f.plot(t, s["fn_true"], color="tab:orange", lw=3.0, alpha=0.55, label="f_n true (pybullet)")
    ax_f.plot(t, s["fn_meas"], color="tab:blue", lw=1.2, label="f_n measured (pads)")
    ax_f.plot(t, s["fn_ref"], color="k", lw=1.5, label="f_n,ref")
    if bounds is not None:
        for value, name, colour in (
            (bounds.fn_min_static_n, "f_n,min,stat", "tab:green"),
            (bounds.fn_min_kinetic_n, "f_n,min,kin", "tab:purple"),
            (bounds.fn_max_n, "f_n,max", "tab:brown"),
        ):
            ax_f.axhline(value, color=colour, ls="--", lw=1.2, label=f"{name} = {value:.2f} N")
    ax_f.set_ylabel("gripping force [N]")
    f_all = np.concatenate([_finite(s[k]) for k in ("fn_true", "fn_meas", "fn_ref")] + [np.zeros(1)])
    top = float(np.max(f_all))
    if bounds is not None:
        top = max(top, bounds.fn_max_n)
    ax_f.set_ylim(min(0.0, float(np.min(f_all))), 1.12 * top if top > 0 else 1.0)
    # (3) slip
    for f, colour in zip((1, 2), FINGER_COLOURS):
        ax_s.plot(t, s[f"slip_f_{f}"], color=colour, lw=2.2, alpha=0.45, zorder=2, label=f"finger {f} filtered")
    for f, colour in zip((1, 2), ("navy", "darkred")):
        ax_s.plot(t, s[f"slip_raw_{f}"], color=colour, lw=0.7, ls=(0, (2, 1)), zorder=3,
                  label=f"finger {f} raw (dashed, on top)")
    ax_s.axhline(0.0, color="0.5", lw=0.5)
    ax_s.set_ylabel("slip speed [m/s]")
    # (4) positions
    ax_p.plot(t, s["palm_x"], color="tab:blue", lw=1.3, label="palm x")
    ax_p.plot(t, s["palm_z"], color="tab:green", lw=1.3, label="palm z")
    ax_p.plot(t, s["item_x"], color="tab:blue", lw=1.3, ls="--", label="item x")
    ax_p.plot(t, s["item_z"], color="tab:green", lw=1.3, ls="--", label="item z")
    ax_p.set_ylabel("position [m]")
    ax_p.set_xlabel("time [s]")
    if result.lost_at_s is not None:
        for ax in axes:
            ax.axvline(result.lost_at_s, color="red", lw=1.8, zorder=5,
                       label=f"lost at {result.lost_at_s:.3f} s" if ax is ax_f else None)
    for ax in axes:
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7.5, borderaxespad=0.0, framealpha=0.9)


def _draw_snapshot(ax, model: HandModel, s, i: int, radii: np.ndarray, alpha: float, colour: str,
                   links: np.ndarray | None = None) -> None:
    if not (0 <= i < len(s["t"])):
        return
    q = [s[k][i] for k in ("q_1", "q_2", "q_3", "q_4")]
    if not np.all(np.isfinite(q)) or not np.isfinite(s["palm_x"][i]):
        return
    out = gripper_outlines(model, (s["palm_x"][i], s["palm_z"][i]), q)
    for poly in (out.palm, *out.knuckles, *out.phalanges):
        ax.add_patch(Polygon(poly, closed=True, fc=colour, ec="0.2", lw=0.5, alpha=alpha, zorder=3))
    for xz, r in zip(s["spheres_xz"][i], radii):
        if np.all(np.isfinite(xz)):
            ax.add_patch(Circle((float(xz[0]), float(xz[1])), float(r), fc="orange", ec="0.3", lw=0.5,
                                alpha=alpha, zorder=2))
    if links is not None:
        xz = s["spheres_xz"][i]
        for a, b in links:
            ax.plot([xz[a, 0], xz[b, 0]], [xz[a, 1], xz[b, 1]], color="0.15", lw=0.8, alpha=alpha, zorder=2.5)


def _scene_panel(ax, result, spans) -> None:
    s = result.series
    boxes = default_boxes()
    for box in boxes:
        for poly in box_outlines(box):
            ax.add_patch(Polygon(poly, closed=True, fc=BOX_COLOUR, ec="none", alpha=0.8, zorder=1))
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    t = np.asarray(s["t"], dtype=float)
    radii = np.asarray(s["radii_m"], dtype=float)
    model = HandModel()
    starts = {name: t0 for name, t0, _ in spans}
    t_grasp = starts.get("squeeze", t[0])
    i_grasp = int(np.clip(np.searchsorted(t, t_grasp), 0, len(t) - 1))
    product = getattr(result.config, "product", None)
    links = item_links(product) if product is not None else None
    if links is not None and (len(links) == 0 or int(links.max()) >= len(radii)):
        links = None
    _draw_snapshot(ax, model, s, i_grasp, radii, 0.45, "0.55", links)
    _draw_snapshot(ax, model, s, len(t) - 1, radii, 0.8, "0.45", links)
    ax.plot(s["palm_x"], s["palm_z"], color="0.2", lw=1.2, label="palm path", zorder=4)
    ax.plot(s["item_x"], s["item_z"], color="darkorange", lw=1.2, label="item path (gripped body)", zorder=4)
    ax.plot(s["item_x"][:1], s["item_z"][:1], "o", color="darkorange", ms=5, zorder=5)
    if result.lost_at_s is not None:
        j = int(np.clip(np.searchsorted(t, result.lost_at_s), 0, len(t) - 1))
        ax.plot(s["item_x"][j], s["item_z"][j], "x", color="red", ms=10, mew=2.5, zorder=6, label="lost")
    x_lo = min(b.centre_x_m - b.length_m / 2 for b in boxes) - 0.06
    x_hi = max(b.centre_x_m + b.length_m / 2 for b in boxes) + 0.06
    z_top = _finite(np.concatenate([s["palm_z"], [boxes[0].height_m]]))
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-0.04, float(np.max(z_top)) + 0.1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("x-z: pick box (x = 0), place box (x = 0.96 m); gripper at grasp and end", fontsize=9.5)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.85)


def _summary(result, bounds: ForceBounds | None, spans) -> str:
    s = result.series
    cfg = result.config
    product = getattr(cfg, "product", None)
    lines = []
    if product is not None:
        mass = getattr(product, "evaluation_mass_kg", math.nan)
        gf = getattr(product, "gripper_friction", None)
        mu = f", mu {gf.mu_static:g}/{gf.mu_kinetic:g}" if gf is not None else ""
        lines.append(f"item      {getattr(product, 'name', '?')} ({type(product).__name__}), {mass:.3f} kg{mu}")
    ctl = getattr(cfg, "controller", cfg)
    const = getattr(ctl, "constant_force_n", None)
    high = f"constant f_n,ref {const:g} N" if const is not None else f"ESC gamma {getattr(ctl, 'gamma', math.nan):g} N/m"
    lines.append(f"control   Kp {getattr(ctl, 'kp', math.nan):g}, Kd {getattr(ctl, 'kd', math.nan):g}, {high}")
    lines.append(f"outcome   {outcome_text(result)}")
    lines.append("phase starts " + ", ".join(f"{n} {t0:.2f}" for n, t0, _ in spans) + " s")
    if bounds is not None:
        lines.append(f"bounds    {bounds.fn_min_static_n:.2f} / {bounds.fn_min_kinetic_n:.2f} / "
                     f"{bounds.fn_max_n:.2f} N (stat / kin / max)")
    grasped = np.isfinite(np.asarray(s["fn_ref"], dtype=float))
    if np.any(grasped):
        fn = np.asarray(s["fn_meas"], dtype=float)[grasped]
        ref = np.asarray(s["fn_ref"], dtype=float)[grasped]
        lines.append(f"grasped   f_n mean {np.mean(fn):.2f} N (min {np.min(fn):.2f}, max {np.max(fn):.2f}); "
                     f"f_n,ref end {ref[-1]:.2f} N")
        g = _finite(np.asarray(s["gqm"], dtype=float)[grasped])
        if len(g):
            lines.append(f"          GQM mean {np.mean(g):.4f} (min {np.min(g):.4f})")
    slip = np.concatenate([_finite(s["slip_f_1"]), _finite(s["slip_f_2"]), np.zeros(1)])
    pen = np.concatenate([_finite(s["pen_max"]), np.zeros(1)])
    lines.append(f"          max |slip| {np.max(np.abs(slip)) * 1000:.1f} mm/s, max penetration "
                 f"{np.max(pen) * 1000:.2f} mm")
    wall = getattr(result, "wall_time_s", math.nan)
    lines.append(f"time      sim {result.sim_time_s:.3f} s, wall {wall:.1f} s, {len(s['t'])} recorded rows")
    wrapped = []
    for line in lines:
        wrapped.extend(textwrap.wrap(line, width=56, subsequent_indent=" " * 10, break_on_hyphens=False))
    return "\n".join(wrapped)


def plot_run(result, bounds: ForceBounds | None, path: str | Path, *, title: str | None = None,
             dpi: float = 120) -> Path:
    """Write the figure of one run (15 x 10 inches): PNG, PDF or SVG by the suffix of ``path``.

    Parameters
    ----------
    result : a :class:`sim.run.scenario.RunResult`.
    bounds : the true item's gripping-force bounds (dashed lines); None draws none.
    path : output file (``.png``, ``.pdf`` or ``.svg``).
    title : first part of the title (default: the product's name); the outcome follows.
    dpi : resolution [1/inch].

    Returns the path written.
    """
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise ValueError(f"plot path must end in .png, .pdf or .svg, got suffix {path.suffix!r}")
    if bounds is not None and not isinstance(bounds, ForceBounds):
        raise ValueError(f"bounds must be a ForceBounds or None, got {type(bounds).__name__}")
    s = result.series
    t = np.asarray(s["t"], dtype=float)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError("result.series['t'] must be a non-empty 1-D array")
    t_end = max(float(t[-1]), float(result.sim_time_s))
    reached = {k: v for k, v in result.phases.items() if v <= t_end}  # not the planned ones after a loss
    spans = phase_spans(reached, t_end) or [("run", float(t[0]), t_end)]

    fig = Figure(figsize=(15, 10), dpi=dpi)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(4, 2, width_ratios=(1.55, 1.0), left=0.06, right=0.985, top=0.9, bottom=0.115,
                          hspace=0.12, wspace=0.42)
    ax0 = fig.add_subplot(gs[0, 0])
    axes = [ax0] + [fig.add_subplot(gs[k, 0], sharex=ax0) for k in range(1, 4)]
    for k, ax in enumerate(axes):
        _shade_phases(ax, spans, names=(k == 0))
        if k < 3:
            ax.tick_params(labelbottom=False)
    _time_panels(axes, result, bounds)
    ax0.set_xlim(float(t[0]), t_end + 0.01 * max(t_end - float(t[0]), 1e-3))

    ax_xz = fig.add_subplot(gs[0:2, 1])
    _scene_panel(ax_xz, result, spans)
    ax_txt = fig.add_subplot(gs[2:4, 1])
    ax_txt.axis("off")
    ax_txt.text(0.0, 1.0, _summary(result, bounds, spans), transform=ax_txt.transAxes, va="top", ha="left",
                family="monospace", fontsize=9)

    product = getattr(getattr(result.config, "product", None), "name", "run")
    head = title if title is not None else product
    colour = "red" if (result.diverged or result.lost_at_s is not None) else "black"
    fig.suptitle(f"{head}: {outcome_text(result)}", fontsize=14, color=colour)
    glossary = "\n".join(textwrap.fill(part, width=230) for part in GLOSSARY.split("\n"))
    fig.text(0.06, 0.008, glossary, fontsize=7.5, color="0.25", ha="left", va="bottom")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
