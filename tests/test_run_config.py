"""sim.config.run_config: one resolution of a run's configuration, presets as data, run files that
read back to the same run, the control rate defined once."""

from __future__ import annotations

import dataclasses
import pathlib

import pytest
import tomllib
from user_items import ball_toml

import sim.pick as pick
from sdh_control.computed_torque import CTGains
from sdh_control.config import ControllerConfig
from sdh_control.extremum_seeking import ESCParams
from sdh_control.sequence_config import SequenceConfig
from sdh_control.tactile import SlipFilterParams
from sim.config.run_config import (
    PARAMETERS,
    config_from_mapping,
    config_to_mapping,
    load_config,
    load_preset,
    presets,
    resolve,
    run_key,
    save_config,
)
from sim.config.scenario_config import ScenarioConfig
from sim.physics.products import get_product

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_one_default_per_parameter():
    c = ControllerConfig()
    assert (c.gamma, c.fn_init_n) == (ESCParams().gamma_n_per_m, ESCParams().fn_init_n) == (70.0, 0.5)
    assert (c.kp, c.kd) == (CTGains().kp, CTGains().kd) == (100.0, 500.0)
    assert (c.slip_cutoff_hz, c.rate_hz) == (SlipFilterParams().cutoff_hz, SlipFilterParams().rate_hz)
    assert ScenarioConfig.dt_s == 1.0 / c.rate_hz == 0.0005
    # the controller's parts are built from its flat fields, once
    assert c.esc_params == ESCParams(70.0, 0.5) and c.slip_filter_params == SlipFilterParams(250.0, 2000.0)
    assert c.ct_gains is c.ct_gains


def test_the_thesis_preset_is_data():
    assert "thesis" in presets()
    assert load_preset("thesis") == {
        "scenario": {},
        "controller": {"gamma": 50.0, "kp": 100.0, "kd": 500.0, "mass_rate": 0.0, "mass_rate_load": 0.0,
                       "reference_is_total_normal": False, "close_clearance_rad": None,
                       "slip_deadband_m_s": 0.0, "squeeze_start_min_n": 0.0, "slip_deadband_in_probe": True,
                       "slip_rolling_free": False, "squeeze_reclose": False, "load_descent_gate": False,
                       "fn_init_n": 2.45, "gamma_load": 150.0, "slip_gate_rising": False, "feedforward_margin": None},
        "sequence": {"load_phase": False, "place": False, "load_tug_slip_m": 0.004, "touchdown_rise_window_s": None},
    }
    t = resolve({"thesis": True})
    assert resolve({"preset": "thesis"}) == t
    assert (t.controller.gamma, t.controller.mass_rate, t.controller.mass_rate_load, t.sequence.load_phase) == (
        50.0, 0.0, 0.0, False)
    # explicit values win over the preset, and the rest is the defaults
    e = resolve({"thesis": True, "gamma": 70, "load_phase": True})
    assert (e.controller.gamma, e.sequence.load_phase, e.controller.kp) == (70.0, True, 100.0)
    thesis_law = dict(gamma=50.0, mass_rate=0.0, mass_rate_load=0.0, reference_is_total_normal=False,
                      close_clearance_rad=None, slip_deadband_m_s=0.0, squeeze_start_min_n=0.0,
                      slip_deadband_in_probe=True, slip_rolling_free=False, squeeze_reclose=False, load_descent_gate=False,
                      fn_init_n=2.45, gamma_load=150.0, slip_gate_rising=False, feedforward_margin=None)
    assert dataclasses.replace(e.controller, **thesis_law) == dataclasses.replace(ControllerConfig(), **thesis_law)
    with pytest.raises(ValueError, match=r"unknown preset 'thesys' \(did you mean 'thesis'\?\)"):
        resolve({"preset": "thesys"})


def test_the_pick_and_the_sweep_resolve_the_same_run():
    a = pick.config_of(product="pendulum", thesis=True, excite=True, kp=500, dt=0.001)
    b = resolve({"product": "pendulum", "thesis": True, "excite": True, "kp": 500.0, "dt_s": 0.001})
    assert a == b and run_key(a) == run_key(b)


def test_the_control_rate_is_the_run_step():
    c = resolve({"dt_s": 0.001})
    assert c.controller.rate_hz == 1000.0 and c.dt_s == 0.001
    with pytest.raises(ValueError, match=r"controller.rate_hz \(2000 Hz\) must be 1/dt_s \(1000 Hz\)"):
        ScenarioConfig(product=get_product("nominal_ball"), dt_s=0.001)  # never rewritten silently
    stepped = ScenarioConfig(product=get_product("nominal_ball")).with_step(0.001)
    assert stepped == c
    # the slip filter's Nyquist rule, checked in one place, names the field
    with pytest.raises(ValueError, match=r"slip_cutoff_hz \(250 Hz\) at rate_hz 400: .*Nyquist frequency 200.0 Hz"):
        resolve({"dt_s": 0.0025})
    assert resolve({"dt_s": 0.0025, "slip_cutoff_hz": 150}).controller.slip_filter_params.rate_hz == 400.0
    assert "rate_hz" not in PARAMETERS


@pytest.mark.parametrize("params", [
    {},
    {"thesis": True, "mu_static": 2.0, "constant_force_n": 4.91, "kp": 500},
    {"product": "net_with_oranges", "dt_s": 0.001, "excite": True},
    {"product": "pendulum", "ground_truth_estimate": True, "record_every": 3, "hold_s": 0.25},
])
def test_run_files_read_back_to_the_same_run(tmp_path, params):
    config = resolve(params)
    path = save_config(config, tmp_path / "run.toml")
    back = load_config(path)
    assert back == config and run_key(back) == run_key(config)
    assert path.read_text().startswith(f"# sdh-control run configuration (run key {run_key(config)})")
    assert "rate_hz" not in tomllib.loads(path.read_text())["controller"]


def test_a_run_file_holds_the_user_product(tmp_path):
    items = tmp_path / "items.toml"
    items.write_text(ball_toml("my_ball", name="My ball", description="", mass=0.3))
    config = pick.config_of(product_file=items, gamma=30)
    path = save_config(config, tmp_path / "run.toml")
    items.unlink()  # the run file alone reproduces the run
    assert load_config(path) == config and load_config(path).product.mass_kg == 0.3
    # options given with --config change that run
    changed = pick.config_of(config=path, kd=250)
    assert changed == dataclasses.replace(config, controller=dataclasses.replace(config.controller, kd=250.0))


def test_nothing_is_overwritten(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text("# mine\n")
    with pytest.raises(ValueError, match=r"^config file .*run.toml: exists already"):
        save_config(resolve({}), path)
    assert path.read_text() == "# mine\n"


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["controller"].update(rate_hz=1000.0), "controller.rate_hz is the run's 1/dt_s"),
    (lambda d: d["controller"].update(gama=1.0), "controller.gama is not a known field (did you mean 'gamma'?)"),
    (lambda d: d["sequence"].update(hold_s=-1.0), "sequence: hold_s must be positive and finite, got -1.0"),
    (lambda d: d.update(dt=0.001), "dt is not a known key (did you mean 'dt_s'?)"),
    (lambda d: d["product"].update(mass_kg="heavy"), "product 'nominal_ball': mass_kg must be a number"),
    (lambda d: d.pop("product"), "product must be a table"),
    (lambda d: d["controller"].update(kp=True), "controller.kp must be a number, got True"),
])
def test_bad_run_files_name_the_field(edit, needle):
    data = config_to_mapping(resolve({}))
    edit(data)
    with pytest.raises(ValueError) as err:
        config_from_mapping(data, source="config file run.toml")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("config file run.toml: ") and needle in msg, msg


def test_pick_cli_save_and_rerun_a_config(tmp_path, capsys):
    path = tmp_path / "run.toml"
    assert pick.main(["--thesis", "--dt", "0.001", "--constant-force", "3.82", "--save-config", str(path),
                      "--json", str(tmp_path / "a.json"), "--quiet"]) == 0
    assert pick.main(["--config", str(path), "--json", str(tmp_path / "b.json"), "--quiet"]) == 0
    a, b = ((tmp_path / n).read_text() for n in ("a.json", "b.json"))
    strip = lambda t: {k: v for k, v in __import__("json").loads(t).items() if k not in ("wall_time_s", "real_time_factor")}
    assert strip(a) == strip(b)
    # a second save to the same file: exit 2 before any run, the file kept
    before = path.read_text()
    assert pick.main(["--save-config", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: config file") and "exists already" in err and err.count("\n") == 1
    assert path.read_text() == before
    bad = tmp_path / "bad.toml"
    bad.write_text("dt_s = 0.001\n[product]\nid = 'nominal_ball'\n")
    assert pick.main(["--config", str(bad), "--quiet"]) == 2
    assert "product 'nominal_ball': kind is missing" in capsys.readouterr().err


def test_gentle_closing_parameters_are_flat_sweep_parameters():
    for name in ("close_clearance_rad", "close_slow_rad_s", "close_approach_tau_s", "close_margin_rad"):
        assert name in PARAMETERS, name
    assert PARAMETERS["close_clearance_rad"] == "float | None"
    c = resolve({"close_clearance_rad": 0.25, "close_slow_rad_s": 0.1, "close_margin_rad": 0}).controller
    assert (c.close_clearance_rad, c.close_slow_rad_s, c.close_margin_rad) == (0.25, 0.1, 0.0)
    assert resolve({"close_clearance_rad": "none"}).controller.close_clearance_rad is None
    with pytest.raises(ValueError, match="close_slow_rad_s"):
        resolve({"close_clearance_rad": 0.25, "close_slow_rad_s": 1.0})  # above close_speed_rad_s


def test_the_former_defaults_presets_are_the_defaults_with_former_values():
    """``before_rolling`` differs from the defaults in exactly the eight controller fields and
    the one sequence field of the third change of 2026-12-18, set to their former values;
    ``before_deadband`` from it in the three fields of the second change; ``previous_defaults``
    from that in the two of the first (each keeps its former run keys)."""
    r = resolve({"preset": "before_rolling"})
    third = dict(slip_rolling_free=False, squeeze_reclose=False, load_descent_gate=False, fn_init_n=2.45,  # (and 2 sequence fields)
                 gamma_load=150.0, slip_deadband_in_probe=False, slip_gate_rising=False, feedforward_margin=None)
    assert r.controller == dataclasses.replace(ControllerConfig(), **third)
    assert all(getattr(ControllerConfig(), k) != v for k, v in third.items())  # the defaults did change
    assert r.sequence.load_tug_slip_m == 0.004 and SequenceConfig().load_tug_slip_m == 0.002
    assert r.sequence.touchdown_rise_window_s is None and SequenceConfig().touchdown_rise_window_s == 0.25
    assert dataclasses.replace(r.sequence, load_tug_slip_m=0.002, touchdown_rise_window_s=0.25) == SequenceConfig()
    c = resolve({"preset": "before_deadband"})
    second = dict(slip_deadband_m_s=0.0, squeeze_start_min_n=0.0, slip_deadband_in_probe=True)
    assert c.controller == dataclasses.replace(r.controller, **second) and c.sequence == r.sequence
    prev = resolve({"preset": "previous_defaults"}).controller
    assert prev == dataclasses.replace(c.controller, reference_is_total_normal=False, close_clearance_rad=None)


def test_presets_keep_their_run_keys_across_new_fields():
    """A field added since leaves the key of a run that does not use it as it was (the stores
    and the sensor-noise streams seeded from the key stay valid): the keys of the shipped
    presets as measured on fc44982, before the third change's three flags existed."""
    before = {"thesis": "7f238349e44b036d", "previous_defaults": "2cc4719314cc6032",
              "before_deadband": "d7483e57084ab351", "gated_probe": "1f8bf107317943b0",
              "before_rolling": "7f8c16d069ba3837"}  # (fc44982's defaults)
    assert {name: run_key(resolve({"preset": name})) for name in before} == before
    on = resolve({"preset": "thesis", "slip_rolling_free": True})
    assert run_key(on) != before["thesis"]  # using the new field is another run
