"""docs/model.md section 3 maps every thesis equation to its one live function: every name in
that table resolves (library functions, test oracles, tests), and no row names two live
functions."""

from __future__ import annotations

import ast
import importlib
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NAME = re.compile(r"`([A-Za-z_][\w]*):([A-Za-z_][\w.]*)`")


def _table_rows() -> list[list[str]]:
    text = (ROOT / "docs" / "model.md").read_text()
    section = text.split("## 3. Thesis equations and the code that implements them", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if not line.startswith("| ") or line.startswith("| thesis eq.") or line.startswith("|---"):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        assert len(cells) == 6, f"a row of the equation table must have 6 cells: {line}"
        rows.append(cells)
    return rows


ROWS = _table_rows()


def _resolve(module: str, qualname: str) -> object:
    mod = importlib.import_module(module if module == "oracles" else f"sdh_control.{module}")
    obj: object = mod
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _test_names(path: pathlib.Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}


def test_the_table_covers_the_grasp_model() -> None:
    live = {cells[2] for cells in ROWS}
    for name in ("planar_kernels:contact_kinematics", "planar_kernels:planar_grasp_matrix", "planar_kernels:hand_object_jacobian",
                 "control_kernels:grip_internal", "planar_kernels:point_drifts", "grasp:isotropy_3", "grasp:grasp_quality"):
        assert f"`{name}`" in live
    assert len(ROWS) >= 25


@pytest.mark.parametrize("cells", ROWS, ids=[c[0] + " " + c[1][:30] for c in ROWS])
def test_every_name_in_the_equation_table_resolves(cells: list[str]) -> None:
    eq, _meaning, live, through, oracle, tests = cells
    live_names = NAME.findall(live)
    assert len(live_names) == 1 and live == f"`{live_names[0][0]}:{live_names[0][1]}`", f"{eq}: one live function, got {live!r}"
    for module, qualname in NAME.findall(" ".join((live, through, oracle))):
        assert _resolve(module, qualname) is not None
    for module, _ in NAME.findall(" ".join((live, through))):
        assert module != "oracles", f"{eq}: an oracle is not a live function"
    named = 0
    for part in tests.split(";"):
        file, _, names = part.partition(":")
        path = ROOT / "tests" / f"{file.strip()}.py"
        assert path.is_file(), f"{eq}: no test file {path.name}"
        defined = _test_names(path)
        for test in re.findall(r"`(test_\w+)`", names):
            assert test in defined, f"{eq}: {path.name} has no {test}"
            named += 1
    assert named >= 1, f"{eq}: no test named"


def test_the_table_names_no_removed_function() -> None:
    """Names the refactor removed from the library must not come back in the docs."""
    text = (ROOT / "docs" / "model.md").read_text()
    for gone in ("_fgc_finger_accelerations", "HandModel.point_jacobian", "HandModel.point_drift", "grasp:grasp_matrix",
                 "grasp:hand_object_jacobian", "grasp:internal_force`", "computed_torque:combined_dynamics",
                 "planar_grasp_matrix_fast"):
        assert gone not in text


EQUATION = re.compile(r"\d-\d+")


@pytest.mark.parametrize("cells", ROWS, ids=[c[0] + " " + c[1][:30] for c in ROWS])
def test_every_live_function_names_its_equation(cells: list[str]) -> None:
    """The live function's own docstring names (one of) the thesis equations of its row, so a
    reader of the code finds the equation without the table."""
    eq, live = cells[0], cells[2]
    numbers = EQUATION.findall(eq)
    if not numbers:  # our own additions (e.g. the sphere centre) have no thesis number
        return
    module, qualname = NAME.findall(live)[0]
    doc = _resolve(module, qualname).__doc__ or ""
    assert any(n in doc for n in numbers), f"{module}:{qualname} does not name {eq} in its docstring"
