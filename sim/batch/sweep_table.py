"""The thesis' section 6-1-1 measures of a sweep's results (GQM%, t%, GQM%_comb)."""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import numpy as np

from sdh_control.grasp import gqm_percent, gqm_percent_comb, time_above

__all__ = ["gqm_table"]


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
