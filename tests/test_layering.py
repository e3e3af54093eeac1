"""The layer rule: the controller library never imports pybullet or the simulator, and
every public name of the package root resolves."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import sdh_control

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_importing_sdh_control_loads_neither_pybullet_nor_sim() -> None:
    code = "import sys, sdh_control; print('pybullet' in sys.modules, any(m == 'sim' or m.startswith('sim.') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["False", "False"]


def test_no_module_of_sdh_control_mentions_pybullet_or_sim_imports() -> None:
    for path in sorted((ROOT / "sdh_control").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert not name.startswith(("pybullet", "sim")), f"{path.name} imports {name}"


def test_public_api_resolves() -> None:
    assert len(sdh_control.__all__) == len(set(sdh_control.__all__))
    for name in sdh_control.__all__:
        assert getattr(sdh_control, name) is not None


def _imports(path: pathlib.Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def test_no_import_circles() -> None:
    """No module of either package imports itself back through others (the packages' modules,
    sub-folders included)."""
    modules = {".".join(p.relative_to(ROOT).with_suffix("").parts): p
               for pkg in ("sim", "sdh_control") for p in (ROOT / pkg).rglob("*.py")
               if p.stem not in ("__init__", "__main__")}
    assert len(modules) > 40 and "sim.physics.world" in modules
    graph = {m: {i for i in _imports(p) if i in modules and i != m} for m, p in modules.items()}
    state: dict[str, int] = {}

    def visit(m: str, trail: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            assert state.get(n) != 1, "import circle: " + " -> ".join(trail + [m, n])
            if n not in state:
                visit(n, trail + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_modules_stay_small() -> None:
    """One concept per module: no module of either package over 420 lines."""
    sizes = {str(p.relative_to(ROOT)): len(p.read_text().splitlines())
             for pkg in ("sim", "sdh_control") for p in (ROOT / pkg).rglob("*.py")}
    assert len(sizes) > 40
    assert {k: n for k, n in sizes.items() if n > 420} == {}


def test_no_circles_between_sub_packages() -> None:
    """The sub-packages (sim.physics, sim.run, sim.config, ...) form layers too: no package
    imports one that imports it back (top-level modules such as sim.loader count alone)."""
    def node(module: str) -> str:
        parts = module.split(".")
        return ".".join(parts[:2]) if len(parts) > 2 else module

    modules = {".".join(p.relative_to(ROOT).with_suffix("").parts): p
               for pkg in ("sim", "sdh_control") for p in (ROOT / pkg).rglob("*.py")
               if p.stem not in ("__init__", "__main__")}
    graph: dict[str, set[str]] = {}
    for m, p in modules.items():
        graph.setdefault(node(m), set()).update(node(i) for i in _imports(p) if i in modules and node(i) != node(m))
    assert {"sim.physics", "sim.config", "sim.run", "sim.batch", "sim.analysis"} <= set(graph)
    state: dict[str, int] = {}

    def visit(n: str, trail: list[str]) -> None:
        state[n] = 1
        for k in sorted(graph.get(n, ())):
            assert state.get(k) != 1, "package circle: " + " -> ".join(trail + [n, k])
            if k not in state:
                visit(k, trail + [n])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [])
