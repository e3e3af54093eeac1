"""The gentle closing (sdh_control.closing, eq. C2) against its closed form, and
GraspController.close driven by it (hand-built measurements without contact)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdh_control.closing import gentle_close_speed, slow_down_travel
from sdh_control.config import ControllerConfig
from sdh_control.grasp_controller import GraspController
from sdh_control.grasp_pose import APPROACH_OPENING_RAD
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel
from sdh_control.tactile import PadReading

C, FAST, SLOW, TAU, RU = APPROACH_OPENING_RAD, 0.6, 0.05, 0.15, 0.02
LAW = dict(clearance_rad=C, omega_fast_rad_s=FAST, omega_slow_rad_s=SLOW, tau_s=TAU, margin_rad=RU)


def w(s: float) -> float:
    return gentle_close_speed(s, **LAW)


def test_slow_down_travels_closed_form() -> None:
    s1, s2 = slow_down_travel(C, FAST, SLOW, TAU, RU)
    assert s2 == pytest.approx(0.25 - 0.02, abs=1e-15)
    assert s1 == pytest.approx(0.23 - 0.15 * 0.55, abs=1e-15)  # 0.1475 rad


def test_limits_and_linear_part() -> None:
    s1, s2 = slow_down_travel(C, FAST, SLOW, TAU, RU)
    for s in (-1.0, 0.0, 0.5 * s1, s1):
        assert w(s) == pytest.approx(FAST, abs=1e-12)
    for s in (s2, s2 + 1e-3, C, 2.0):
        assert w(s) == pytest.approx(SLOW, abs=1e-12)
    for s in np.linspace(s1, s2, 7):  # slope -1/tau between the two travels
        assert w(s) == pytest.approx(SLOW + (C - s - RU) / TAU, abs=1e-12)


def test_continuous_and_non_increasing() -> None:
    s = np.linspace(-0.1, 0.4, 5001)
    ws = np.array([w(x) for x in s])
    assert np.all(np.diff(ws) <= 1e-15)
    # Lipschitz with constant 1/tau: no jump anywhere, the kinks included
    assert np.max(np.abs(np.diff(ws))) <= (s[1] - s[0]) / TAU + 1e-12
    assert ws.min() == pytest.approx(SLOW, abs=1e-15) and ws.max() == pytest.approx(FAST, abs=1e-15)


def test_closing_time_closed_form() -> None:
    """ds/dt = w(s) and dw/ds = -1/tau: s1 / fast, then tau ln(fast / w) in the linear part."""
    s1, s2 = slow_down_travel(C, FAST, SLOW, TAU, RU)
    dt, s, t = 1e-5, 0.0, 0.0
    while s < s2 - 0.01:  # up to 0.01 rad before the slow travel
        s += w(s) * dt  # explicit Euler, as the controller integrates its reference
        t += dt
    w_end = SLOW + 0.01 / TAU
    t_closed = s1 / FAST + TAU * math.log(FAST / w_end)
    assert t == pytest.approx(t_closed, abs=1e-4)  # Euler at 10 us


def _free(q: np.ndarray) -> Measurement:
    pads = (PadReading(0.0, (0.0, 0.0), False),) * 4
    return Measurement(0.0, q, np.zeros(6), pads)


def test_controller_follows_the_law_without_contact() -> None:
    hand = HandModel()
    cfg = ControllerConfig(close_clearance_rad=C)
    ctl = GraspController(hand, cfg)
    q = np.array([0.0, 0.3, 0.5, -0.5, 0.5, -0.5])
    g = hand.gravity(q)[hand.finger_idx]
    s = 0.0
    for _ in range(600):  # 0.3 s at 2 kHz: into the slow-down
        s += w(s) * cfg.dt_s
        out, both = ctl.close(_free(q))
        assert not both
        # tau = g + Kp (q_ref - q): proximal +s, distal -s (the pad orientation kept)
        np.testing.assert_allclose(out.tau_nm - g, cfg.close_kp * s * np.array([1, -1, 1, -1]), rtol=1e-12, atol=1e-14)
    assert slow_down_travel(C, FAST, SLOW, TAU, RU)[0] < s < C - RU


def test_default_is_the_gentle_closing_from_the_approach_opening() -> None:
    from sdh_control.grasp_pose import APPROACH_OPENING_RAD

    cfg = ControllerConfig()
    assert cfg.close_clearance_rad == APPROACH_OPENING_RAD == 0.25
    assert (cfg.close_slow_rad_s, cfg.close_approach_tau_s, cfg.close_margin_rad) == (SLOW, TAU, RU)


@pytest.mark.parametrize(
    ("kw", "token"),
    [
        (dict(close_clearance_rad=0.0), "close_clearance_rad"),
        (dict(close_clearance_rad=math.nan), "close_clearance_rad"),
        (dict(close_slow_rad_s=0.0), "close_slow_rad_s"),
        (dict(close_approach_tau_s=-0.1), "close_approach_tau_s"),
        (dict(close_margin_rad=-0.01), "close_margin_rad"),
        (dict(close_clearance_rad=0.25, close_slow_rad_s=0.7), "close_slow_rad_s"),
    ],
)
def test_bad_closing_config_raises_naming_field(kw, token) -> None:
    with pytest.raises(ValueError, match=token):
        ControllerConfig(**kw)
