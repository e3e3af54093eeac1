"""``python -m sim.place_table``: bad input refused before any run (exit 2, one line), and the
table's rows formatted as docs/results.md shows them."""

from __future__ import annotations

import pytest

from sim.place_table import PLACE_COLUMNS, main, table_markdown


@pytest.mark.parametrize("argv, field", [
    (["--product", "no_such_item"], "--product"),
    (["--set", "sway_gain=1"], "sway_gain"),
    (["--set", "sway_gain_m_s=-1"], "sway_gain_m_s"),
    (["--set", "touchdown_same_sign=maybe"], "touchdown_same_sign"),
    (["--set", "novalue"], "--set"),
    (["--workers", "0"], "--workers"),
])
def test_bad_input_exits_2_naming_the_field(argv, field, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and field in err and "\n" not in err


def test_an_existing_json_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "rows.json"
    out.write_text("mine\n")
    assert main(["--product", "nominal_ball", "--json", str(out)]) == 2
    assert out.read_text() == "mine\n" and "not overwritten" in capsys.readouterr().err


def test_table_rows_in_the_units_of_the_table():
    """Seconds as ms for the delay, metres as mm for the drop, ratios to two places; the reason
    only for an item not placed; a missing value as '-'."""
    rows = [{"product": "a", "placed": True, "touchdown_delay_s": 0.0035, "release_drop_m": 0.0003,
             "place_impact_ratio": 1.0312, "place_grip_ratio": 1.0221, "steady_s": 0.25, "lower_s": 0.9615,
             "place_reason": None},
            {"product": "b", "placed": False, "touchdown_delay_s": None, "release_drop_m": None,
             "place_impact_ratio": None, "place_grip_ratio": None, "steady_s": None, "lower_s": None,
             "place_reason": "the item was lost"}]
    lines = table_markdown(rows).splitlines()
    assert len(lines) == 4 and lines[0].count("|") == len(PLACE_COLUMNS) + 1
    assert lines[2] == "| a | yes | 3.5 | 0.30 | 1.03 | 1.02 | 0.25 | 0.96 |  |"
    assert lines[3] == "| b | no | - | - | - | - | - | - | the item was lost |"
