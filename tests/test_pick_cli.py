"""``python -m sim.pick``: exit codes (0 ran, 2 bad input, 3 diverged), one-line errors, JSON
on stdout, plot and animation files, user product files.

Most calls are in-process (``sim.pick.main(argv)``); two go through a subprocess for the real
exit status and stderr. One full pick runs in the default suite (JSON + PNG + GIF at once).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from user_items import ball_toml

import sim.pick as pick
from sim.analysis.animate import frame_indices
from sim.analysis.metrics import run_metrics
from sim.physics.products import product_ids

ROOT = Path(__file__).resolve().parents[1]
JSON_KEYS = (
    "fn_measured_peak_by_phase",
    "product", "held", "lost_at_s", "sim_time_s", "wall_time_s", "real_time_factor",
    "fn_ref_initial_n", "fn_ref_final_n", "fn_ref_peak_n", "fn_measured_peak_n",
    "fn_min_static_n", "fn_min_kinetic_n", "fn_max_n", "excess_ratio", "gqm_mean", "gqm_min",
    "slip_peak_m_s", "phases", "controller", "diverged",
)
def ball_file(path: Path, pid: str = "my_ball", mass=0.3, radius=0.045, k=6874.0, d=67.8) -> Path:
    path.write_text(ball_toml(pid, name=pid.replace("_", " "), description="a user item", mass=mass, radius=radius, k=k, d=d))
    return path


def subprocess_pick(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    return subprocess.run([sys.executable, "-m", "sim.pick", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def assert_one_error_line(err: str, token: str) -> None:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and err.endswith("\n")
    assert token in lines[0], lines[0]
    assert "Traceback" not in err


# ------------------------------------------------------------------ listing


def test_list_products(capsys):
    assert pick.main(["--list-products"]) == 0
    out, err = capsys.readouterr()
    ids = [line.split()[0] for line in out.splitlines()]
    assert ids == list(product_ids()) and len(ids) == 14
    assert err == ""


def test_list_products_with_user_file(tmp_path, capsys):
    f = ball_file(tmp_path / "mine.toml")
    assert pick.main(["--list-products", "--product-file", str(f)]) == 0
    ids = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert ids == list(product_ids()) + ["my_ball"]


# ------------------------------------------------------------------ bad input: exit 2, one line


def _bad_inputs(tmp: Path) -> list[tuple[list[str], str]]:
    bad_toml = tmp / "bad.toml"
    bad_toml.write_text('[products.x]\nkind = "ball"\nmass_kg = = 1\n')
    bad_item = ball_file(tmp / "neg.toml", mass=-0.1)
    (tmp / "d.png").mkdir(exist_ok=True)
    return [
        (["--product", "no_such_item"], "unknown product 'no_such_item'"),
        (["--gamma", "nan"], "--gamma"),
        (["--gamma", "abc"], "--gamma"),
        (["--kp", "-1"], "kp"),
        (["--dt", "0.1"], "dt"),
        (["--product-file", str(tmp / "missing.toml")], "missing.toml"),
        (["--product-file", str(tmp)], "cannot read product file"),  # a directory: unreadable
        (["--product-file", str(bad_toml)], "invalid TOML"),
        (["--product-file", str(bad_item)], "mass_kg"),
        (["--plot", str(tmp / "x.jpg")], "--plot"),
        (["--animate", str(tmp / "x.avi")], "--animate"),
        (["--series", str(tmp / "x.txt")], "--series"),
        (["--plot", str(tmp / "d.png")], "is a directory"),
        (["--fps", "0"], "--fps"),
        (["--no-such-option"], "--no-such-option"),
        (["--repeat", "0"], "--repeat"),
        (["--repeat", "21"], "--repeat"),
        (["--hold-s", "nan"], "--hold-s"),
        (["--hold-s", "-1"], "hold_s"),
    ]


@pytest.mark.parametrize("case", range(17))
def test_bad_input_exit_2_one_line(case, tmp_path, capsys):
    argv, token = _bad_inputs(tmp_path)[case]
    assert pick.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert_one_error_line(err, token)
    assert not (tmp_path / "x.jpg").exists()


def test_bad_input_subprocess(tmp_path):
    proc = subprocess_pick("--product", "no_such_item", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert_one_error_line(proc.stderr, "unknown product 'no_such_item'")


# ------------------------------------------------------------------ diverged: exit 3


def test_diverged_exit_3_subprocess(tmp_path):
    """A soft user ball (200 N/m, 100 g: resting it sinks 5 mm, so it is simulatable) squeezed
    with a constant 30 N (15 N a finger would sink 75 mm into it) trips the divergence monitor
    (penetration beyond half the radius); the file alone selects it."""
    f = ball_file(tmp_path / "mush.toml", pid="mush", mass=0.1, radius=0.05, k=200.0, d=1.0)
    proc = subprocess_pick("--product-file", str(f), "--constant-force", "30", "--json", "-", cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    m = json.loads(proc.stdout)
    assert m["product"] == "mush" and m["diverged"] is True and m["held"] is False
    assert "penetration" in m["diverged_reason"]
    assert "Traceback" not in proc.stderr


def test_exit_code_follows_diverged_flag(tmp_path, monkeypatch, capsys):
    """The mapping alone: the same (real) result with the flag flipped."""
    import dataclasses

    f = ball_file(tmp_path / "mush.toml", pid="mush", mass=0.1, radius=0.05, k=200.0, d=1.0)
    real = pick.run(product_file=f, constant_force=30.0)
    assert real.diverged
    monkeypatch.setattr(pick, "run", lambda **kw: real)
    assert pick.main(["--quiet"]) == 3
    monkeypatch.setattr(pick, "run", lambda **kw: dataclasses.replace(real, diverged=False, diverged_reason=None))
    assert pick.main(["--quiet"]) == 0
    capsys.readouterr()


# ------------------------------------------------------------------ a full pick: JSON, PNG, GIF


@pytest.fixture(scope="module")
def full_cli(tmp_path_factory):
    """``--json - --plot p.png --animate a.gif --fps 5`` on the nominal ball, in-process, with the
    run's result captured by wrapping ``sim.pick.run``."""
    tmp = tmp_path_factory.mktemp("pick")
    captured = {}
    real_run = pick.run

    def spy(**kw):
        captured["result"] = real_run(**kw)
        return captured["result"]

    mp = pytest.MonkeyPatch()
    mp.setattr(pick, "run", spy)
    import io
    out, err = io.StringIO(), io.StringIO()
    mp.setattr(sys, "stdout", out)
    mp.setattr(sys, "stderr", err)
    try:
        code = pick.main(["--json", "-", "--plot", str(tmp / "p.png"), "--animate", str(tmp / "a.gif"),
                          "--fps", "5", "--series", str(tmp / "s.csv")])
    finally:
        mp.undo()
    return dict(code=code, out=out.getvalue(), err=err.getvalue(), result=captured["result"], tmp=tmp)


def test_json_on_stdout(full_cli):
    assert full_cli["code"] == 0
    m = json.loads(full_cli["out"])  # stdout holds the JSON and nothing else
    for key in JSON_KEYS:
        assert key in m, key
    assert m["product"] == "nominal_ball" and m["held"] is True and m["diverged"] is False
    assert m["lost_at_s"] is None
    assert m == json.loads(json.dumps(run_metrics(full_cli["result"])))
    assert "error" not in full_cli["err"]


def test_plot_png(full_cli):
    p = full_cli["tmp"] / "p.png"
    assert p.stat().st_size > 20_000
    with Image.open(p) as im:
        assert im.format == "PNG" and im.size[0] > 800
        im.load()


def test_animation_gif_frames(full_cli):
    t = full_cli["result"].series["t"]
    n = len(frame_indices(t, 5.0))
    assert n == int((t[-1] - t[0]) * 5.0 + 1e-9) + 1 > 10
    with Image.open(full_cli["tmp"] / "a.gif") as im:
        assert im.format == "GIF" and im.n_frames == n


@pytest.mark.slow
def test_user_ball_runs_from_the_file_alone(tmp_path, capsys):
    """One custom ball (0.3 kg, 45 mm) in a file: ``--product-file`` alone picks it."""
    f = ball_file(tmp_path / "mine.toml")
    out_json = tmp_path / "m.json"
    assert pick.main(["--product-file", str(f), "--json", str(out_json)]) == 0
    out, _ = capsys.readouterr()
    m = json.loads(out_json.read_text())
    assert m["product"] == "my_ball" and m["diverged"] is False
    assert m["fn_min_static_n"] == pytest.approx(0.3 * 9.81 / 1.0, rel=1e-12)
    assert m["held"] is True
    assert "product        my_ball" in out and "HELD" in out  # the summary on stdout


def test_numerical_failure_is_not_bad_input(capsys):
    code = pick.main(["--fn-init", "200", "--quiet"])
    err = capsys.readouterr().err
    assert code in (0, 3), err


def test_hold_s_holds_instead_of_placing():
    cfg = pick.config_of(hold_s=10.0)
    assert (cfg.sequence.hold_s, cfg.sequence.place) == (10.0, False)
    assert pick.config_of().sequence.place is True


def test_gentle_close_sets_the_clearance_to_the_approach_opening():
    from sdh_control.grasp_pose import APPROACH_OPENING_RAD

    assert pick.config_of().controller.close_clearance_rad == APPROACH_OPENING_RAD  # default: gentle
    assert pick.config_of(gentle_close=True).controller.close_clearance_rad == APPROACH_OPENING_RAD
    assert pick.config_of(gentle_close=False).controller.close_clearance_rad is None  # the constant speed
    assert pick.config_of(thesis=True).controller.close_clearance_rad is None
    assert pick.build_parser().parse_args(["--gentle-close"]).gentle_close is True
    assert pick.build_parser().parse_args(["--no-gentle-close"]).gentle_close is False
    assert pick.build_parser().parse_args([]).gentle_close is None


def test_summary_shows_the_peaks_by_phase(full_cli):
    m = run_metrics(full_cli["result"])
    lines = [ln for ln in pick.summary_text(m).splitlines() if ln.strip().startswith("by phase")]
    assert len(lines) == 1
    for name, v in m["fn_measured_peak_by_phase"].items():
        assert f"{name} {v:.2f}" in lines[0]


# ------------------------------------------------------------------ outputs (issue 16)


@pytest.mark.parametrize("argv", [["--plot", "x.jpg"], ["--series", "x.xlsx"], ["--animate", "x.webm"],
                                  ["--plot", "no/such/../x.tif"]])
def test_bad_output_is_refused_before_the_simulation(argv, tmp_path, monkeypatch, capsys):
    def no_run(**kw):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(pick, "run", no_run)
    monkeypatch.chdir(tmp_path)
    assert pick.main(argv) == 2
    assert_one_error_line(capsys.readouterr().err, argv[0])


def test_every_json_key_of_a_real_run_is_documented(full_cli):
    """docs/usage.md names every key the pick's JSON has, nested ones included (the controller's
    fields, friction, scenario; the phase names of ``phases`` and the peaks by phase)."""
    from test_usage_doc import missing

    from sim.batch.sweep_runner import _record_of

    m = json.loads(full_cli["out"])
    keys = set(m)
    for nested in ("controller", "friction", "scenario", "phases", "fn_measured_peak_by_phase"):
        keys |= set(m[nested])
    keys |= set(m["controller"]["nominal"])
    assert len(keys) > 60
    assert missing(keys) == []
    assert missing(_record_of(full_cli["result"], 10)) == []


def test_series_csv_is_the_recorded_series(full_cli):
    import pandas as pd

    df = pd.read_csv(full_cli["tmp"] / "s.csv")
    s = full_cli["result"].series
    assert len(df) == len(s["t"]) > 1000
    assert np.array_equal(df["t_s"].to_numpy(), s["t"])  # written exactly (round-trip repr)
    assert np.array_equal(df["fn_measured_n"].to_numpy(), s["fn_meas"], equal_nan=True)
    assert df["phase"].iloc[0] == "settle" and df["phase"].iloc[-1] == "retreat"
    assert "wrote " + str(full_cli["tmp"] / "s.csv") in full_cli["err"]


def test_parquet_series_round_trips(full_cli, tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    from sim.analysis.series_table import series_frame, write_series

    out = write_series(full_cli["result"].series, tmp_path / "s.parquet")
    back = pd.read_parquet(out)
    ref = series_frame(full_cli["result"].series)
    assert list(back.columns) == list(ref.columns)
    assert np.array_equal(back["gqm"].to_numpy(), ref["gqm"].to_numpy(), equal_nan=True)


def test_summary_flags_every_bound_exceeded(full_cli):
    """Every bound the metrics exceed is flagged in the summary with its numbers; the real run's
    metrics with its measured peak and placing grip raised 10 % above f_n,max (the nominal ball
    itself stays within since the 2026-12-18 defaults) flag exactly those."""
    from sim.analysis.bound_flags import exceeded_bounds

    real = run_metrics(full_cli["result"])
    over = 1.1 * real["fn_max_n"]
    for m in (real, dict(real, fn_measured_peak_n=over, place_grip_peak_n=over)):
        flags = exceeded_bounds(m)
        expected = [k for k in ("fn_ref_peak_n", "fn_measured_peak_n", "place_grip_peak_n")
                    if m[k] is not None and m[k] > m["fn_max_n"]]
        assert len(flags) == len(expected) + (m["fn_ref_final_n"] < m["fn_min_kinetic_n"])
        text = pick.summary_text(m)
        assert ("BOUNDS EXCEEDED" in text) == bool(flags)
        assert all(f"{m[k]:.2f} N > f_n,max {m['fn_max_n']:.2f} N" in text for k in expected)
    assert len(expected) >= 2  # the raised copy does exceed f_n,max: the check is not vacuous
    ok = dict(real, fn_ref_peak_n=1.0, fn_measured_peak_n=1.0, place_grip_peak_n=1.0, fn_ref_final_n=real["fn_max_n"])
    assert exceeded_bounds(ok) == [] and "BOUNDS" not in pick.summary_text(ok)
    assert "phase starts" in text


def test_mp4_without_any_ffmpeg_is_refused_before_the_simulation(tmp_path, monkeypatch, capsys):
    import sim.analysis.animate as animate_mod

    def no_run(**kw):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(pick, "run", no_run)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    monkeypatch.setattr(animate_mod.shutil, "which", lambda name: None)
    assert pick.main(["--animate", str(tmp_path / "run.mp4")]) == 2
    assert_one_error_line(capsys.readouterr().err, "MP4 needs ffmpeg")


def test_json_never_overwrites_a_file_that_is_not_a_picks_json(tmp_path, capsys):
    """Nothing a user wrote is overwritten: an existing notes file given as --json is refused
    before the simulation (exit 2, one line), and left as it was."""
    from sim import pick

    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    assert pick.main(["--product", "nominal_ball", "--quiet", "--json", str(notes)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--json" in err[0] and "not overwritten" in err[0]
    assert notes.read_text() == "my notes\n"
    old = tmp_path / "old.json"
    old.write_text('{"held": true, "fn_measured_peak_n": 1.0}\n')
    pick._check_not_foreign(old)  # a pick's own JSON may be replaced
