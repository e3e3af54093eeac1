"""Issue 17: outcomes named right (diverged = exit 3 with its reason, in picks and sweeps),
unsimulatable inputs refused up front with a reason from the hand, bounded sizes, explicit
product selection and safe names."""

from __future__ import annotations

import time

import numpy as np
import pytest
from user_items import ball_toml

import sim.batch.sweep_runner as sweep_mod
import sim.pick as pick_mod
from sdh_control.model import HandModel
from sim.cli import safe_text
from sim.config.run_config import resolve
from sim.loader import MAX_TOML_BYTES, MAX_TOML_DEPTH, ConfigError, read_toml
from sim.physics.product_kinds import MAX_HANGING_BALLS, MAX_NET_NODES
from sim.physics.products import get_product, load_inventory, load_product_file, product_from_mapping, product_to_mapping
from sim.physics.sensors import PadSensors
from sim.pick import main as pick_main
from sim.config.feasibility import check_simulatable, max_grip_force_n, max_grip_radius_m
from sim.run.monitor import FLOOR_CHECK_EVERY, GraspMonitor


def _file(tmp_path, text, name="mine.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------- up-front refusals (exit 2)


@pytest.mark.parametrize("fields, reason", [
    (dict(radius="40"), "radius_m must be below 1 (the unit is metres: 40 mm would be 0.04)"),
    (dict(radius="0.2"), "too big for the open hand"),
    (dict(mass="20.0"), "too heavy for the finger torques"),
    (dict(mass="1e308"), "mass_kg must be below 1000"),
    (dict(k="1.0"), "too soft to stop it on the floor"),
    (dict(mass="100.0"), "too heavy for the finger torques"),
])
def test_unsimulatable_items_are_refused_before_any_work(tmp_path, capsys, fields, reason):
    path = _file(tmp_path, ball_toml(**fields))
    t0 = time.perf_counter()
    assert pick_main(["--product-file", str(path), "--quiet"]) == 2
    assert time.perf_counter() - t0 < 20
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and reason in err, err


def test_limits_follow_from_the_hand():
    model = HandModel()
    g, lim = model.geometry(), model.limits
    # the open proximal angle asin((a - e - r) / c) - 0.25 reaches the lower limit at r_max
    r = max_grip_radius_m()
    assert np.arcsin((g.a - g.e - r) / g.c) - 0.25 == pytest.approx(lim.lower_rad[0], abs=1e-12)
    assert 0.06 < r < 0.1  # the teddy bear (60 mm) fits
    # nominal ball: the proximal joint's 2.1 N m over its lever c cos(theta) + d (0.1058 m), both fingers
    assert max_grip_force_n(0.05) == pytest.approx(2 * 2.1 / (g.c * np.cos(-0.40711) + 0.02628), rel=1e-4)
    for pid in load_inventory():
        check_simulatable(resolve({"product": pid}))  # every shipped item passes


def test_kinetic_above_static_gripper_friction_is_refused(tmp_path, capsys):
    assert pick_main(["--mu-kinetic", "1.5", "--quiet"]) == 2
    assert "mu_kinetic 1.5 exceeds mu_static 1" in capsys.readouterr().err
    text = ball_toml().replace("mu_kinetic = 0.8", "mu_kinetic = 1.2")
    with pytest.raises(ValueError, match="gripper_friction.mu_kinetic must not exceed mu_static"):
        load_product_file(_file(tmp_path, text))
    assert get_product("net_with_oranges").item_friction.mu_kinetic > 0.30  # the thesis' orange pair stays


@pytest.mark.parametrize("flag, value", [("--fps", "1e9"), ("--fps", "0"), ("--json", "/no/such/folder/x.json"),
                                         ("--plot", "/no/such/folder/x.png")])
def test_bad_flags_and_output_paths_are_refused_first(capsys, flag, value):
    assert pick_main([flag, value, "--quiet"]) == 2
    assert capsys.readouterr().err.startswith(f"error: {flag}")


def test_unwritable_output_is_refused_before_the_simulation(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    for flag in ("--json", "--plot", "--animate"):
        path = tmp_path / "d" if flag == "--json" else tmp_path / f"x{'.png' if flag == '--plot' else '.gif'}" / "y"
        t0 = time.perf_counter()
        assert pick_main([flag, str(path), "--quiet"]) == 2
        assert time.perf_counter() - t0 < 20


# ---------------------------------------------------------------- bounded sizes


def test_bounded_nets_pendulums_and_toml(tmp_path):
    net = product_to_mapping(get_product("net_with_oranges"))
    tiny = {**net, "package": {**net["package"], "node_spacing_m": 1e-9}}
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"more than {MAX_NET_NODES}"):
        product_from_mapping("n", tiny)
    with pytest.raises(ValueError, match="at most 100 oranges"):
        product_from_mapping("n", {**net, "arrangement": {**net["arrangement"], "rows": [1, 10**8]}})
    assert time.perf_counter() - t0 < 5
    pend = product_to_mapping(get_product("pendulum"))
    chain = [0.11] + [0.05] * 126  # 127 balls crashed inside pybullet
    with pytest.raises(ValueError, match=f"at most {MAX_HANGING_BALLS} hanging balls"):
        product_from_mapping("p", {**pend, "branches_m": [chain]})
    deep = _file(tmp_path, "x = " + "[" * 5000 + "]" * 5000, "deep.toml")
    with pytest.raises(ConfigError, match=f"deeper than {MAX_TOML_DEPTH}"):
        read_toml(deep, "product file")
    big = _file(tmp_path, "# " + "x" * MAX_TOML_BYTES + "\n", "big.toml")
    with pytest.raises(ConfigError, match="larger than"):
        read_toml(big, "product file")
    with pytest.raises(ConfigError, match="not a regular file"):
        read_toml("/dev/zero", "product file")


# ---------------------------------------------------------------- outcomes: diverged, exit 3


def test_monitor_names_nan_and_the_floor():
    g = HandModel().geometry()
    mon = GraspMonitor(0.05, g, [0.05, 0.01], floor_z_m=0.0)
    assert mon.divergence(1.0, [0.0, 0.0, float("nan")], [0.0] * 6, [0.0] * 4, 0.0).startswith("non-finite state")
    assert mon.divergence(1.0, [0.0] * 3, [0.0] * 6, [0.0] * 4, float("nan")).startswith("non-finite state")
    through = np.array([[0.0, 0.0, 0.049], [0.0, 0.0, -16.0]])
    assert mon.through_floor(0.0, through).startswith("the item fell through the box floor at t = 0.0000 s (sphere 1")
    assert mon.through_floor(0.0005, through) is None  # every FLOOR_CHECK_EVERY-th call only
    fresh = GraspMonitor(0.05, g, [0.05, 0.01], floor_z_m=0.0)
    assert fresh.through_floor(1.0, np.array([[0.0, 0.0, 0.049], [0.0, 0.0, 0.0]])) is None  # sunk, not through
    for _ in range(FLOOR_CHECK_EVERY - 1):
        fresh.through_floor(1.0, through)
    assert fresh.through_floor(2.5, np.array([[0.0, 0.0, np.nan], [0.0, 0.0, 0.0]])) == "non-finite state at t = 2.5000 s"


def _failing_sensors(monkeypatch, after: int):
    real = PadSensors.measure
    calls = {"n": 0}

    def measure(self):
        calls["n"] += 1
        if calls["n"] > after:
            raise ValueError("q must be 6 finite numbers")  # what a NaN state makes the measurement say
        return real(self)

    monkeypatch.setattr(PadSensors, "measure", measure)


def test_a_nan_state_is_diverged_exit_3_in_a_pick(monkeypatch, capsys):
    _failing_sensors(monkeypatch, after=5)
    assert pick_main(["--quiet"]) == 3
    out = capsys.readouterr()
    assert "sensing failed at t = 0.0025 s: q must be 6 finite numbers" in out.err + out.out


def test_a_nan_state_is_diverged_in_a_sweep(monkeypatch):
    _failing_sensors(monkeypatch, after=5)
    rec = sweep_mod._execute(resolve({"product": "nominal_ball"}), 10)
    assert rec["status"] == "diverged" and "sensing failed" in rec["reason"]


def test_a_simulation_that_raises_is_diverged_not_bad_input(monkeypatch, capsys):
    def boom(config, progress=None, memory=None):
        raise RuntimeError("pybullet went away")

    monkeypatch.setattr(pick_mod, "run_scenario", boom)
    assert pick_main(["--quiet"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["diverged: the simulation failed: RuntimeError: pybullet went away"]


# ---------------------------------------------------------------- explicit selection, safe names


def test_explicit_product_wins_and_replacing_needs_the_flag(tmp_path):
    mine = _file(tmp_path, ball_toml("my_ball", mass="0.3"))
    assert pick_mod.config_of(product="nominal_ball", product_file=mine).product == get_product("nominal_ball")
    assert pick_mod.config_of(product_file=mine).product.product_id == "my_ball"
    shadow = _file(tmp_path, ball_toml("nominal_ball", mass="0.3"), "shadow.toml")
    with pytest.raises(ValueError, match="is a shipped product; to replace it for this run, set replaces_shipped"):
        pick_mod.config_of(product="nominal_ball", product_file=shadow)
    flagged = _file(tmp_path, ball_toml("nominal_ball", mass="0.3").replace('kind = "ball"\n',
                                                                          'kind = "ball"\nreplaces_shipped = true\n'))
    assert pick_mod.config_of(product="nominal_ball", product_file=flagged).product.mass_kg == 0.3
    stray = _file(tmp_path, ball_toml("new_ball").replace('kind = "ball"\n', 'kind = "ball"\nreplaces_shipped = true\n'),
                  "stray.toml")
    with pytest.raises(ValueError, match="no shipped product has this id"):
        load_product_file(stray)


def test_names_are_printed_safely(tmp_path, capsys):
    assert safe_text("ok \x1b[2J\x07name") == "ok \\x1b[2J\\x07name"
    assert pick_main(["--json", "/no/\x1b[2Jdir/x.json", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\\x1b[2Jdir" in err
    with pytest.raises(ValueError, match="control characters"):
        load_product_file(_file(tmp_path, ball_toml(name="\\u001b[31mred")))
