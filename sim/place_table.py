"""``python -m sim.place_table``: the placing table of docs/results.md ("Placing"), one command.

Every inventory item (or those given with ``--product``) is picked and placed with the
defaults (the full net ``net_with_oranges`` at a 1 ms step, as its pick is run elsewhere),
in parallel (:func:`sim.batch.pool.run_batch`, ``--workers``); ``--set NAME=VALUE`` changes
a parameter of the run file's flat names for every run (e.g. ``--set sway_damp=false`` for the
placing without the steady stage). Prints the Markdown table (the targets: placed; touch-down
felt within 30 ms; release drop at most 5 mm; floor impact at most twice the weight; the peak
grip while lowering and releasing against f_n,max), and with ``--json PATH`` writes the rows.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Sequence

from sim.analysis.metrics import json_ready, run_metrics
from sim.batch.pool import failure_reason, run_batch
from sim.cli import EXIT_BAD_INPUT, InputError, OneLineParser, check_output_path, interruptible, safe_text
from sim.config.run_config import resolve
from sim.physics.products import product_ids
from sim.run.scenario import run_scenario

__all__ = ["FINE_STEP", "PLACE_COLUMNS", "place_row", "table_markdown", "run", "main"]

#: items run at a finer step than the default (their pick needs it: docs/results.md)
FINE_STEP = {"net_with_oranges": 0.001}
#: the keys of a row, in the table's order
PLACE_COLUMNS = ("product", "placed", "touchdown_delay_s", "release_drop_m", "place_impact_ratio", "place_grip_ratio",
                 "steady_s", "lower_s", "place_reason")


def place_row(job: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    """Run one item (``job`` = product id, overrides) and return its row: the placing metrics,
    the steady stage's duration and the lowering's, start to touch-down (None without)."""
    product, overrides = job
    params = {"product": product, **({"dt_s": FINE_STEP[product]} if product in FINE_STEP else {}), **overrides}
    m = run_metrics(run_scenario(resolve(params)))
    ph = m["phases"]
    row = {k: m.get(k) for k in PLACE_COLUMNS if k in m}
    row["product"] = product
    row["steady_s"] = ph["lower"] - ph["steady"] if "steady" in ph and "lower" in ph else None
    end = m.get("touchdown_detected_s")
    row["lower_s"] = end - ph["lower"] if end is not None and "lower" in ph else None
    if m["lost_at_s"] is not None or m["diverged"]:
        row["place_reason"] = m["place_reason"] or m["lost_reason"] or m["diverged_reason"]
    return json_ready(row)


def _fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value * scale:.{digits}f}"


def table_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as the Markdown table of docs/results.md."""
    lines = ["| product | placed | detection delay ms | release drop mm | impact / weight | peak grip / f_n,max "
             "| steady s | lowering s | reason |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['product']} | {_fmt(r.get('placed'))} | {_fmt(r.get('touchdown_delay_s'), 1000, 1)} "
                     f"| {_fmt(r.get('release_drop_m'), 1000)} | {_fmt(r.get('place_impact_ratio'))} "
                     f"| {_fmt(r.get('place_grip_ratio'))} | {_fmt(r.get('steady_s'))} | {_fmt(r.get('lower_s'))} "
                     f"| {'' if r.get('placed') else (r.get('place_reason') or '')} |")
    return "\n".join(lines)


def run(*, products: Sequence[str], overrides: dict[str, Any], workers: int | None = None, on_row=None
        ) -> list[dict[str, Any]]:
    """The rows for ``products`` (in that order) with the flat parameter ``overrides``;
    ``on_row(row)`` is called as each finishes. A run that fails is a row with its reason."""
    rows: list[dict[str, Any] | None] = [None] * len(products)

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if on_row is not None:
            on_row(row)

    def failed(exc: BaseException) -> dict[str, Any]:
        return {"product": None, "placed": None, "place_reason": f"the run failed: {failure_reason(exc)}"}

    run_batch(place_row, [(p, dict(overrides)) for p in products], done, workers=workers, on_error=failed)
    for i, p in enumerate(products):
        rows[i] = {**rows[i], "product": p}
    return rows  # type: ignore[return-value]


def _value(text: str) -> Any:
    """A ``--set`` value: true/false, a number, else the text."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(text) if low.lstrip("+-").isdigit() else float(text)
    except ValueError:
        return text


def _overrides(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set must be NAME=VALUE, got {safe_text(item)!r}")
        out[name.strip()] = _value(value)
    return out


@interruptible
def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m sim.place_table", description=__doc__.splitlines()[0])
    parser.add_argument("--product", action="append", default=None, help="an item id (repeatable; default all)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a run-file parameter for every run (repeatable), e.g. sway_damp=false")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default the cores)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the rows here (JSON)")
    try:
        args = parser.parse_args(argv)
        known = product_ids()
        products = args.product or list(known)
        for p in products:
            if p not in known:
                raise InputError(f"--product: unknown item {safe_text(p)!r} (known: {', '.join(known)})")
        if args.workers is not None and args.workers < 1:
            raise InputError(f"--workers must be at least 1, got {args.workers}")
        overrides = _overrides(args.set)
        for p in products:  # every configuration is checked before any run
            resolve({"product": p, **overrides})
        if args.json is not None:
            check_output_path(args.json, "--json")
            if args.json.exists():
                raise InputError(f"--json {safe_text(args.json)} exists; it is not overwritten")
    except (InputError, ValueError) as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    rows = run(products=products, overrides=overrides, workers=args.workers,
               on_row=lambda r: print(f"{r['product']}: done", file=sys.stderr))
    print(table_markdown(rows))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
