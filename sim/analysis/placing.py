"""Metrics of the placing (the phases steady, lower, release, open, retreat; thesis 7-2), from the
simulator's truth recorded during the run: the normal force between the item and the place
box (``floor_fn``), the spheres' centres and radii (the item's lowest point), the true
gripper contact force (``fn_true``). None of this reaches the controller.

- ``placed``: the sequence released the item and retreated, and at the end of the run the
  item rests inside the place box (every sphere between its walls, the lowest point on the
  floor, no sphere faster than ``REST_SPEED_M_S`` over the last ``REST_WINDOW_S``) and no
  finger touches it; ``place_reason`` says why not;
- ``touchdown_true_s``: the first contact of any part of the item with the place box;
  ``touchdown_detected_s``: when the sequence felt it; ``touchdown_delay_s`` the difference;
- ``release_drop_m``: how far the item's lowest point falls from the start of the release (the
  grip force starts ramping down) to the end of the run;
- ``place_impact_n``: the peak item-floor normal force during the placing phases, and
  ``place_impact_ratio`` that over the item's weight;
- ``place_grip_peak_n``: the peak measured grip force (``fn_meas``) while holding the item at
  the place box (the steady stage, the lowering and the release), and ``place_grip_ratio``
  that over the item's f_n,max.

Without placing (``SequenceConfig.place`` false) every value is None.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sdh_control.sequencer import PHASES, PLACING_PHASES

__all__ = ["place_metrics", "lowest_point", "REST_SPEED_M_S", "REST_WINDOW_S", "PLACE_KEYS"]

REST_SPEED_M_S = 0.01  # "at rest": no sphere faster than this ...
REST_WINDOW_S = 0.05  # ... over the run's last 50 ms

#: the keys :func:`place_metrics` returns
PLACE_KEYS = ("placed", "place_reason", "touchdown_true_s", "touchdown_detected_s", "touchdown_delay_s",
              "release_drop_m", "place_impact_n", "place_impact_ratio", "place_grip_peak_n", "place_grip_ratio")


def lowest_point(series: dict[str, np.ndarray]) -> np.ndarray:
    """The item's lowest point per recorded row: the lowest sphere bottom (z - r) [m]."""
    return np.min(series["spheres_xz"][:, :, 1] - series["radii_m"][None, :], axis=1)


def _at_rest_inside(series: dict[str, np.ndarray], box: tuple[float, float, float]) -> str | None:
    """Why the item does not rest inside the box at the end of the run, or None."""
    t, xz, r = series["t"], series["spheres_xz"], series["radii_m"]
    last = xz[-1]
    x_min, x_max, floor = box
    if np.any(last[:, 0] - r < x_min) or np.any(last[:, 0] + r > x_max):
        return "the item is not between the place box's walls"
    if lowest_point(series)[-1] > floor + 0.002:
        return "the item does not rest on the place box floor"
    window = t >= t[-1] - REST_WINDOW_S
    i0 = int(np.argmax(window))
    span = t[-1] - t[i0]
    if span <= 0:
        return "the run ended before the item could be seen at rest"
    speed = np.linalg.norm(last - xz[i0], axis=1).max() / span
    if speed > REST_SPEED_M_S:
        return f"the item still moves at {speed * 1000:.0f} mm/s"
    if series["fn_true"][-1] > 0.0:
        return "a finger still touches the item"
    return None


def place_metrics(result, weight_n: float, fn_max_n: float) -> dict[str, Any]:
    """The placing metrics of a :class:`~sim.run.scenario.RunResult` (see the module
    docstring); ``weight_n`` the item's weight [N], ``fn_max_n`` its f_n,max [N]."""
    out: dict[str, Any] = dict.fromkeys(PLACE_KEYS)
    if not result.config.sequence.place:
        return out
    s = result.series
    t, phase, floor_fn = s["t"], s["phase"], s["floor_fn"]
    touched = floor_fn > 0.0
    out["touchdown_true_s"] = float(t[np.argmax(touched)]) if touched.any() else None
    det = result.touchdown_detected_s
    out["touchdown_detected_s"] = det
    if det is not None and out["touchdown_true_s"] is not None:
        out["touchdown_delay_s"] = det - out["touchdown_true_s"]
    placing = np.isin(phase, [PHASES.index(p) for p in PLACING_PHASES])
    if placing.any():
        out["place_impact_n"] = float(floor_fn[placing].max())
        out["place_impact_ratio"] = out["place_impact_n"] / weight_n
    gripping = np.isin(phase, [PHASES.index("steady"), PHASES.index("lower"), PHASES.index("release")])
    fn = s["fn_meas"][gripping]
    fn = fn[np.isfinite(fn)]
    if fn.size:
        out["place_grip_peak_n"] = float(fn.max())
        out["place_grip_ratio"] = out["place_grip_peak_n"] / fn_max_n
    t_release = result.phases.get("release")
    if t_release is not None and t.size:
        low = lowest_point(s)
        after = t >= t_release
        if after.any():
            out["release_drop_m"] = float(low[np.argmax(after)] - low[after].min())
    if result.diverged or result.lost_at_s is not None:
        reason = "the simulation diverged" if result.diverged else "the item was lost"
    elif result.place_reason is not None:
        reason = result.place_reason
    elif "retreat" not in result.phases:
        reason = "the placing did not finish"
    else:
        reason = _at_rest_inside(s, result.place_box)
    out["placed"] = reason is None
    out["place_reason"] = reason
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}
