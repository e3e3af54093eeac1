"""The examples run as scripts (subprocess, like a user would) and say what they did."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "drive_controller.py"


def test_drive_controller_holds_the_ball(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    proc = subprocess.run([sys.executable, str(EXAMPLE)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == ""
    lines = proc.stdout.splitlines()
    # one line as each phase of the library's pick sequence ends, then the verdict
    assert [ln.split()[0] for ln in lines] == ["settle", "close", "squeeze", "load", "transport", "hold", "held:"]
    ends = [float(re.search(r"ends t = ([\d.]+) s", ln).group(1)) for ln in lines[:-1]]
    assert ends[0] == pytest.approx(0.1, abs=1e-9)  # SequenceConfig.settle_s
    assert ends[2] - ends[1] == pytest.approx(0.3, abs=1e-3)  # squeeze_s (printed to 1 ms)
    # the triangle path takes 2 x 1.0451 s (thesis timing) and the hold 0.5 s
    assert ends[4] - ends[3] == pytest.approx(2.0902, abs=1.5e-3)
    assert ends[5] - ends[4] == pytest.approx(0.5, abs=1.5e-3)
    m = re.match(r"held: f_n,ref = ([\d.]+) N, measured grip force = ([\d.]+) N, GQM = ([\d.]+), (\d) tug\(s\)$",
                 lines[-1])
    assert m, lines[-1]
    fn_ref, fn_meas, gqm = map(float, m.groups()[:3])
    # the reference adapted up from 2.45 N while lifting, and stays within f_n,max (5.74 N)
    assert 2.45 < fn_ref <= 5.74
    # the pads feel the reference within 15 %: the squeeze is exact in statics, the rest is the
    # object wrench's normal part
    assert abs(fn_meas - fn_ref) < 0.15 * fn_ref
    assert 0.0 < gqm < 1.0
    assert 1 <= int(m.group(4)) <= 6  # SequenceConfig.load_tugs


def test_drive_controller_uses_the_controller_through_sdh_control_only():
    """At module level the example imports only sdh_control (and the standard library / numpy);
    the simulator is imported inside the stand-in hardware class alone."""
    tree = ast.parse(EXAMPLE.read_text())
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    modules = {(n.module if isinstance(n, ast.ImportFrom) else n.names[0].name).split(".")[0] for n in top}
    assert modules <= {"__future__", "math", "sys", "numpy", "sdh_control"}
    hw = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "StandInHardware")
    sim_users = {f.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
                 for n in ast.walk(f) if isinstance(n, ast.ImportFrom) and n.module.startswith("sim")}
    assert sim_users == {"__init__"} and any(isinstance(f, ast.FunctionDef) and f.name == "__init__" for f in hw.body)
