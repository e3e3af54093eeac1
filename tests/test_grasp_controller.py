"""GraspController without pybullet: hand-built measurements of a symmetric ball grasp.

The grasp: palm at (0, 0.3) m, proximal angles asin((a - e - R) / c) with R = 50 mm and the
distal angles opposite, so both distal phalanges hang vertical and their pads touch a 50 mm
ball whose centre lies on the palm centre line (the scenario's grasp pose). The pads report
force and COP as :func:`sdh_control.tactile.read_pad` would (``PadReading``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdh_control.computed_torque import ObjectModel
from sdh_control.config import ControllerConfig
from sdh_control.grasp_controller import ControllerMode, GraspController
from sdh_control.measurement import Measurement
from sdh_control.model import PAD_FRAMES, HandModel
from sdh_control.tactile import PadReading, SlipFilterParams

SQUEEZE, LOAD, MOVE = ControllerMode.SQUEEZE, ControllerMode.LOAD, ControllerMode.MOVE
A, C, E = 0.02858, 0.0865, 0.01283  # SDH geometry [m] (docs/model.md)
THETA = math.asin((A - E - 0.05) / C)  # proximal angle touching a 50 mm ball [rad]
Q_GRASP = np.array([0.0, 0.3, THETA, -THETA, THETA, -THETA])
U0, V0 = 0.021, 0.0102  # contact on the distal pads [m] (pad centre line)
PALM = ((0.0, 0.3), (0.0, 0.0), (0.0, 0.0))  # palm set-point: at rest at the grasp
DT = 1.0 / 2000.0
NO_CONTACT = PadReading(0.0, (0.0, 0.0), False)


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def meas(
    q: np.ndarray = Q_GRASP,
    forces: tuple[float, float] = (1.0, 1.0),
    u: tuple[float, float] = (U0, U0),
    touch: tuple[bool, bool] = (True, True),
    t: float = 0.0,
) -> Measurement:
    """Both distal pads (finger 1, finger 2) at COP ``u`` [m] with ``forces`` [N]."""
    pads = [NO_CONTACT] * 4
    for f in (0, 1):
        if touch[f]:
            pads[PAD_FRAMES.index(f"f{f + 1}_distal_pad")] = PadReading(forces[f], (u[f], V0), True)
    return Measurement(t, q, np.zeros(6), tuple(pads))


#: each test exercises one law: the rising gate and the feed-forward (defaults since the third
#: change of 2026-12-18) off unless a test sets them; FN0 the default initial reference
LAWS = dict(slip_gate_rising=False, feedforward_margin=None)
FN0 = ControllerConfig().fn_init_n


def grasped(hand: HandModel, **cfg) -> GraspController:
    ctl = GraspController(hand, ControllerConfig(**(LAWS | cfg)))
    assert ctl.start_grasp(meas())
    return ctl


# ---------------------------------------------------------------------------------- closing


def test_close_advances_reference_and_stops_finger_on_contact(hand):
    cfg = ControllerConfig()
    ctl = GraspController(hand, cfg)
    q_open = Q_GRASP.copy()
    q_open[2:] = [THETA - 0.25, -(THETA - 0.25), THETA - 0.25, -(THETA - 0.25)]
    g = hand.gravity(q_open)[hand.finger_idx]
    step = cfg.close_speed_rad_s * cfg.dt_s
    for n in range(1, 11):  # no contact: both fingers close
        out, both = ctl.close(meas(q_open, touch=(False, False)))
        assert not both and math.isnan(out.fn_ref_n) and out.ct is None
        # tau = g + Kp (q_ref - q), q_ref proximal +n step, distal -n step
        np.testing.assert_allclose(out.tau_nm - g, cfg.close_kp * n * step * np.array([1, -1, 1, -1]), rtol=1e-9, atol=1e-14)
    # finger 1 touches: its reference freezes at the measured angles, finger 2 keeps closing
    for n in range(11, 16):
        out, both = ctl.close(meas(q_open, touch=(True, False)))
        assert not both
        np.testing.assert_allclose(out.tau_nm[:2] - g[:2], 0.0, atol=1e-12)
        np.testing.assert_allclose(out.tau_nm[2:] - g[2:], cfg.close_kp * n * step * np.array([1, -1]), rtol=1e-9)
    out, both = ctl.close(meas(q_open, touch=(True, True)))
    assert both
    np.testing.assert_allclose(out.tau_nm - g, 0.0, atol=1e-12)
    # a stopped finger that stops feeling the item (pushed off it before the other finger
    # arrived) closes on from where it stopped; the other stays where it is
    out, both = ctl.close(meas(q_open, touch=(False, True)))
    assert not both
    np.testing.assert_allclose(out.tau_nm[:2] - g[:2], cfg.close_kp * step * np.array([1, -1]), rtol=1e-9)
    np.testing.assert_allclose(out.tau_nm[2:] - g[2:], 0.0, atol=1e-12)
    out, both = ctl.close(meas(q_open, touch=(True, True)))  # touches again: both stop there
    assert both
    np.testing.assert_allclose(out.tau_nm - g, 0.0, atol=1e-12)


def test_close_proximal_reference_is_capped(hand):
    cfg = ControllerConfig(close_speed_rad_s=50.0, close_clearance_rad=None)  # constant: 0.025 rad per tick
    ctl = GraspController(hand, cfg)
    q = Q_GRASP.copy()
    q[2:] = [1.1, 0.0, 1.1, 0.0]
    g = hand.gravity(q)[hand.finger_idx]
    for _ in range(20):  # 0.5 rad: the 1.2 rad cap is reached
        out, _ = ctl.close(meas(q, touch=(False, False)))
    np.testing.assert_allclose((out.tau_nm - g)[[0, 2]], cfg.close_kp * 0.1, rtol=1e-9)


def test_hold_open_is_gravity_compensation_at_rest(hand):
    ctl = GraspController(hand)
    out = ctl.hold_open(meas(touch=(False, False)))
    np.testing.assert_allclose(out.tau_nm, hand.gravity(Q_GRASP)[hand.finger_idx], atol=1e-12)


# ---------------------------------------------------------------------------------- grasp start


def test_start_grasp_needs_both_contacts(hand):
    ctl = GraspController(hand)
    with pytest.raises(RuntimeError, match="start_grasp"):
        ctl.grasp(meas(), PALM, SQUEEZE)
    assert ctl.start_grasp(meas(touch=(True, False))) is False
    assert ctl.start_grasp(meas(touch=(False, True))) is False
    assert ctl.start_grasp(meas(touch=(False, False))) is False
    assert ctl.x_offset is None
    assert ctl.start_grasp(meas()) is True
    # the ball centre sits on the palm centre line, 0.05 m from each vertical pad
    est = ctl.estimator.estimate(meas())
    assert est.radius_m == pytest.approx(0.05, abs=1e-9)
    assert ctl.x_offset[0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="mode"):
        ctl.grasp(meas(), PALM, "load")  # a string is no mode


def test_grasp_without_contact_gives_gravity_torques(hand):
    ctl = grasped(hand)
    out = ctl.grasp(meas(touch=(True, False)), PALM, MOVE)
    assert out.ct is None and not out.estimate.valid and math.isnan(out.gqm)
    np.testing.assert_allclose(out.tau_nm, hand.gravity(Q_GRASP)[hand.finger_idx], atol=1e-12)


def _framed(m: Measurement, frame_time_s: float) -> Measurement:
    return Measurement(m.time_s, m.q, m.v, m.pads, pad_time_s=frame_time_s)


def test_a_frame_that_misses_a_finger_holds_the_last_command(hand):
    """With pad frames, a frame whose pads miss finger 2 gives no valid estimate; the fingers
    keep the last grasp tick's torques (not gravity compensation alone, which would let a
    held item drop for the frame's 33 ms), and the next frame with both contacts grasps again."""
    ctl = grasped(hand)
    held = ctl.grasp(_framed(meas(t=0.0), 0.0), PALM, MOVE).tau_nm.copy()
    out = ctl.grasp(_framed(meas(touch=(True, False), t=0.0335), 0.033), PALM, MOVE)
    assert out.ct is None and not out.estimate.valid
    np.testing.assert_array_equal(out.tau_nm, held)
    assert np.abs(held - hand.gravity(Q_GRASP)[hand.finger_idx]).max() > 1e-3  # not the gravity torques
    back = ctl.grasp(_framed(meas(t=0.067), 0.066), PALM, MOVE)
    assert back.ct is not None and back.estimate.valid


def test_without_frames_or_after_a_new_grasp_a_missing_finger_gets_gravity_torques(hand):
    """Pads read every tick: a tick that misses a finger after a valid one gives gravity
    compensation (the contact is gone at this tick); with frames, a new grasp forgets the
    last one's torques; and the placing holds them through such a frame too."""
    gravity = hand.gravity(Q_GRASP)[hand.finger_idx]
    ctl = grasped(hand)
    ctl.grasp(meas(t=0.0), PALM, MOVE)
    np.testing.assert_allclose(ctl.grasp(meas(touch=(True, False), t=0.0005), PALM, MOVE).tau_nm, gravity, atol=1e-12)
    ctl = grasped(hand)
    ctl.grasp(_framed(meas(t=0.0), 0.0), PALM, MOVE)
    assert ctl.start_grasp(meas(t=0.01))
    blind = ctl.grasp(_framed(meas(touch=(True, False), t=0.0335), 0.033), PALM, MOVE)
    np.testing.assert_allclose(blind.tau_nm, gravity, atol=1e-12)
    held = ctl.place(_framed(meas(t=0.04), 0.04), PALM, 1.0).tau_nm.copy()
    blind = ctl.place(_framed(meas(touch=(True, False), t=0.08), 0.073), PALM, 1.0).tau_nm
    np.testing.assert_array_equal(blind, held)
    assert blind is not ctl.place(_framed(meas(touch=(True, False), t=0.081), 0.073), PALM, 1.0).tau_nm  # each its own
    # the release's ramp asks for less than the held tick's reference: the grip is let go
    ramp = ctl.place(_framed(meas(touch=(True, False), t=0.09), 0.073), PALM, 0.5).tau_nm
    np.testing.assert_allclose(ramp, gravity, atol=1e-12)


def test_a_squeeze_that_closes_on_forgets_the_held_torques(hand):
    """With frames, a squeeze tick that closes on (a touch faded) moves the fingers: a later
    frame without an estimate in the load gets gravity compensation, not the torques from
    before the fingers closed on."""
    ctl = grasped(hand)
    ctl.grasp(_framed(meas(t=0.0), 0.0), PALM, SQUEEZE)
    ctl.grasp(_framed(meas(touch=(True, False), t=0.0335), 0.033), PALM, SQUEEZE)  # closes on
    out = ctl.grasp(_framed(meas(touch=(True, False), t=0.067), 0.066), PALM, LOAD)
    np.testing.assert_allclose(out.tau_nm, hand.gravity(Q_GRASP)[hand.finger_idx], atol=1e-12)


@pytest.mark.parametrize("reclose", [True, False])
def test_a_squeeze_that_lost_a_contact_closes_on(hand, reclose):
    """``squeeze_reclose``: squeezing without a valid estimate (finger 2's touch faded), the
    fingers close on exactly as ``close`` would (the untouched finger's proximal reference
    advances by the closing speed, tau = g + Kp (q_ref - q)); off, only gravity."""
    ctl = grasped(hand, squeeze_reclose=reclose)
    out = ctl.grasp(meas(touch=(True, False)), PALM, SQUEEZE, ramp=0.1)
    g = hand.gravity(Q_GRASP)[hand.finger_idx]
    assert out.ct is None and math.isnan(out.fn_ref_n)
    if not reclose:
        np.testing.assert_allclose(out.tau_nm, g, atol=1e-12)
        return
    twin = grasped(hand)
    ref, _ = twin.close(meas(touch=(True, False)))
    np.testing.assert_allclose(out.tau_nm, ref.tau_nm, rtol=0, atol=1e-15)
    assert out.tau_nm[2] - g[2] > 0.0 and out.tau_nm[3] - g[3] < 0.0  # finger 2 closes: proximal in, distal out
    np.testing.assert_allclose(out.tau_nm[:2], g[:2], atol=1e-12)  # finger 1 touches and holds still

# ---------------------------------------------------------------------------------- squeeze ramp


@pytest.mark.parametrize("f_start", [0.3, 3.3])  # below and above fn_init (an impact spike)
def test_squeeze_ramps_from_start_force_to_fn_init(hand, f_start):
    ctl = GraspController(hand)
    assert ctl.start_grasp(meas(forces=(f_start / 2, f_start / 2)))
    fn_init = ctl.config.fn_init_n
    f_start = max(f_start, ctl.config.squeeze_start_min_n)  # the default floor (0.5 N) lifts a light touch
    for r in (0.0, 0.25, 0.5, 1.0, 1.7, -0.3):
        out = ctl.grasp(meas(), PALM, SQUEEZE, ramp=r)
        rc = min(max(r, 0.0), 1.0)
        assert out.fn_ref_n == pytest.approx(f_start + rc * (fn_init - f_start), abs=1e-12)
        assert math.isfinite(out.gqm) and 0.0 < out.gqm < 1.0


def test_squeeze_never_adapts(hand):
    """The floor still carries the item: slip in the squeeze does not raise the reference."""
    ctl = grasped(hand)
    for k in range(100):
        u = U0 + 0.02 * k * DT  # 20 mm/s slip on both pads
        out = ctl.grasp(meas(u=(u, u)), PALM, SQUEEZE, ramp=1.0)
        assert out.fn_ref_n == pytest.approx(FN0, abs=1e-12)
    assert abs(out.slip_filtered[0]) > 0.019
    assert ctl.esc.fn_ref_n == pytest.approx(FN0, abs=1e-12)
    assert out.mass_kg == ctl.config.nominal.mass_kg


# ---------------------------------------------------------------------------------- extremum seeking


def _slide(ctl, speed, n, mode=MOVE, probing=False, u0=U0):
    """Both distal COPs move along the pads at ``speed`` [m/s] for ``n`` ticks."""
    outs = []
    for k in range(n):
        u = u0 + speed * k * DT
        outs.append(ctl.grasp(meas(u=(u, u), t=k * DT), PALM, mode, probing=probing))
    return outs


@pytest.mark.parametrize("band", [None, 0.0])  # the default dead band (eq. RF4), none (eq. 4-46)
@pytest.mark.parametrize("speed", [0.01, -0.009])
def test_esc_rate_is_gamma_times_filtered_slip(hand, speed, band):
    ctl = grasped(hand) if band is None else grasped(hand, slip_deadband_m_s=band)
    gamma, eta_0 = ctl.config.gamma, ctl.config.slip_deadband_m_s
    assert eta_0 == (0.006 if band is None else 0.0)
    outs = _slide(ctl, speed, 200)
    fn = np.array([o.fn_ref_n for o in outs])
    eta = np.array([o.slip_filtered for o in outs])
    assert not any(o.ct.saturated for o in outs)
    # f_ref,k+1 - f_ref,k = gamma (max(|eta_1| - eta_0, 0) + max(|eta_2| - eta_0, 0)) dt (eq. RF4;
    # eq. 4-46 with eta_0 = 0), tick by tick
    excess = np.maximum(np.abs(eta[:-1]) - eta_0, 0.0).sum(axis=1)
    np.testing.assert_allclose(np.diff(fn), gamma * excess * DT, rtol=0, atol=1e-12)
    # the filtered slip converges to the COP speed (per finger: one pad in contact)
    np.testing.assert_allclose(eta[20:], speed, rtol=1e-3)
    # over the window (after the filter's rise) the reference grew by gamma * 2 (|speed| - eta_0) * T within 2 %
    growth = fn[-1] - fn[20]
    expected = gamma * 2 * (abs(speed) - eta_0) * (len(fn) - 21) * DT
    assert growth == pytest.approx(expected, rel=0.02)
    assert growth > 0


def test_load_probe_uses_gamma_load(hand):
    """At the probing gain the reference grows gamma_load / gamma times as fast as at the move
    gain (no dead band: eq. 4-46 for both); with the default band (in the probe too since the
    third change of 2026-12-18) both lose the same excess."""
    speed, n = 0.01, 200
    move = _slide(grasped(hand, slip_deadband_m_s=0.0), speed, n, mode=MOVE)
    probe = _slide(grasped(hand, slip_deadband_m_s=0.0), speed, n, mode=LOAD, probing=True)
    plain = _slide(grasped(hand, slip_deadband_m_s=0.0), speed, n, mode=LOAD, probing=False)
    cfg = ControllerConfig()
    g_move = move[-1].fn_ref_n - move[0].fn_ref_n
    assert probe[-1].fn_ref_n - probe[0].fn_ref_n == pytest.approx(g_move * cfg.gamma_load / cfg.gamma, rel=1e-9)
    assert plain[-1].fn_ref_n - plain[0].fn_ref_n == pytest.approx(g_move, rel=1e-9)
    banded = _slide(grasped(hand), speed, n, mode=LOAD, probing=True)
    banded_move = _slide(grasped(hand), speed, n, mode=MOVE)
    g_banded = banded_move[-1].fn_ref_n - banded_move[0].fn_ref_n
    assert 0 < g_banded < g_move
    assert banded[-1].fn_ref_n - banded[0].fn_ref_n == pytest.approx(g_banded * cfg.gamma_load / cfg.gamma, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-0.003, 0.003), min_size=5, max_size=40))
def test_esc_never_lowers_the_reference(hand, steps):
    ctl = grasped(hand)
    u = U0
    prev = -math.inf
    for k, du in enumerate(steps):
        u += du * 1e-2  # COP moves of up to 30 um per tick, either way
        out = ctl.grasp(meas(u=(u, U0 - (u - U0))), PALM, MOVE)
        assert out.fn_ref_n >= prev
        prev = out.fn_ref_n
    assert ctl.esc.fn_ref_n >= prev


def test_no_slip_no_adaptation(hand):
    ctl = grasped(hand)
    outs = [ctl.grasp(meas(), PALM, MOVE) for _ in range(50)]
    assert {o.fn_ref_n for o in outs} == {FN0}
    assert all(o.slip_filtered == (0.0, 0.0) for o in outs)


def test_constant_force_disables_adaptation(hand):
    ctl = grasped(hand, constant_force_n=3.82)
    out = ctl.grasp(meas(), PALM, SQUEEZE, ramp=1.0)
    assert out.fn_ref_n == pytest.approx(3.82, abs=1e-12)
    outs = _slide(ctl, 0.02, 100, mode=LOAD, probing=True) + _slide(ctl, 0.02, 100)
    assert {o.fn_ref_n for o in outs} == {3.82}
    assert ctl.esc.fn_ref_n == FN0  # the adaptation law is not even integrated


def test_esc_clamped_by_torque_limits(hand):
    """With a huge gain the reference stops at the largest force the joint limits allow."""
    ctl = grasped(hand, gamma=1e6)
    outs = _slide(ctl, 0.01, 60)
    last = outs[-1]
    assert last.fn_ref_n < 1e3
    # at the clamp the gripping torques drive one joint to its limit; the clamp is computed
    # from the previous tick's torques, the COPs keep moving and the reference never
    # decreases, so the demand may pass the limit a little (saturation clips it): -1e-3..+5e-3
    ratio = np.max(np.abs(last.ct.tau_unsaturated_nm) / hand.limits.effort_nm)
    assert 1.0 - 1e-3 <= ratio <= 1.0 + 5e-3
    # the reference never went down
    assert np.all(np.diff([o.fn_ref_n for o in outs]) >= 0.0)
    # and the reference stays there (within 1 %) while the slip goes on
    assert np.ptp([o.fn_ref_n for o in outs[-5:]]) < 0.01 * last.fn_ref_n


# ---------------------------------------------------------------------------------- mass estimate


def test_mass_estimate_follows_vertical_error(hand):
    ctl = grasped(hand)
    low = ((0.0, 0.3 - 0.001), (0.0, 0.0), (0.0, 0.0))  # palm set-point 1 mm below: e_z = +1 mm
    m0 = ctl.config.nominal.mass_kg
    n = 20
    for _ in range(n):
        out = ctl.grasp(meas(), low, MOVE)
    assert out.ct.error[1] == pytest.approx(0.001, abs=1e-12)
    # m_dot = -rate e_z: the item sits above the desired pose, so it is lighter than assumed
    assert out.mass_kg == pytest.approx(m0 - ctl.config.mass_rate * 0.001 * DT * n, abs=1e-12)


def test_mass_estimate_load_rate(hand):
    ctl = grasped(hand)
    ctl.grasp(meas(), PALM, LOAD)  # entering the load mode re-captures the pose (e = 0)
    assert ctl.mass.mass_kg == ctl.config.nominal.mass_kg
    low = ((0.0, 0.3 - 0.002), (0.0, 0.0), (0.0, 0.0))
    for _ in range(10):
        out = ctl.grasp(meas(), low, LOAD)
    assert out.ct.error[1] == pytest.approx(0.002, abs=1e-12)
    rate = ctl.config.mass_rate_load
    assert out.mass_kg == pytest.approx(0.25 - rate * 0.002 * DT * 10, abs=1e-12)


# ---------------------------------------------------------------------------------- slip events


def test_slip_event_recaptures_desired_pose(hand):
    ctl = grasped(hand)
    offset0 = ctl.x_offset.copy()
    outs = _slide(ctl, 0.02, 60)  # 20 mm/s > slip_on 5 mm/s: a slip event
    assert outs[-1].slipping and ctl.reanchors == 0
    assert abs(outs[-1].ct.error[1]) > 1e-4  # the estimated centre moved with the COPs
    m_slip = outs[-1].mass_kg
    assert m_slip == outs[15].mass_kg  # no mass update while slipping
    u_end = U0 + 0.02 * 59 * DT
    rest = [ctl.grasp(meas(u=(u_end, u_end)), PALM, MOVE) for _ in range(30)]
    assert not rest[-1].slipping and ctl.reanchors == 1
    # the item now sits elsewhere on the pads and is held there: zero pose error
    np.testing.assert_allclose(rest[-1].ct.error, 0.0, atol=1e-12)
    # re-captured where the item sits now: 59 ticks at 20 mm/s down the vertical pads
    assert ctl.x_offset[1] == pytest.approx(rest[-1].estimate.pose[1] - 0.3, abs=1e-12)
    assert offset0[1] - ctl.x_offset[1] == pytest.approx(0.02 * 59 * DT, rel=1e-6)


def test_no_slip_events_in_squeeze(hand):
    ctl = grasped(hand)
    _slide(ctl, 0.02, 60, mode=SQUEEZE)
    assert not ctl.slipping and ctl.reanchors == 0


# ---------------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    "field, value, token",
    [
        ("kp", -1.0, "kp"),
        ("kd", math.nan, "kd"),
        ("gamma", -5.0, "gamma"),
        ("fn_init_n", 0.0, "fn_init_n"),
        ("constant_force_n", -1.0, "constant_force_n"),
        ("constant_force_n", math.inf, "constant_force_n"),
        ("gamma_load", -1.0, "gamma_load"),
        ("mass_rate", math.nan, "mass_rate"),
        ("mass_rate_load", -1.0, "mass_rate_load"),
        ("slip_on_m_s", 0.0, "slip_on_m_s"),
        ("slip_off_m_s", 0.01, "slip_off_m_s"),  # not below slip_on
        ("slip_cutoff_hz", 1500.0, "cutoff_hz"),  # above Nyquist at 2 kHz
        ("rate_hz", 0.0, "rate_hz"),
        ("close_speed_rad_s", 0.0, "close_speed_rad_s"),
        ("close_kp", -8.0, "close_kp"),
        ("close_kd", -0.1, "close_kd"),
        ("nominal", "ball", "nominal"),
    ],
)
def test_bad_config_raises_naming_field(field, value, token):
    with pytest.raises(ValueError, match=token) as err:
        ControllerConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_config_defaults_and_dt():
    cfg = ControllerConfig()
    assert (cfg.kp, cfg.kd, cfg.gamma, cfg.gamma_load, cfg.fn_init_n) == (100.0, 500.0, 70.0, 800.0, 0.5)
    assert (cfg.slip_rolling_free, cfg.squeeze_reclose, cfg.load_descent_gate, cfg.slip_gate_rising) == (True,) * 4
    assert cfg.feedforward_margin == 1.0 and cfg.slip_deadband_in_probe is True
    assert cfg.constant_force_n is None and cfg.nominal == ObjectModel()
    assert cfg.dt_s == pytest.approx(1 / 2000, abs=1e-15)
    assert SlipFilterParams(cfg.slip_cutoff_hz, cfg.rate_hz).cutoff_hz == 250.0


def test_proximal_pad_contact_gives_finite_torques(hand):
    """A contact on a proximal pad leaves the distal joint out of the contact Jacobian (J
    singular): the law falls back to least squares and stays finite."""
    pads = [NO_CONTACT] * 4
    pads[PAD_FRAMES.index("f1_proximal_pad")] = PadReading(1.0, (0.02, V0), True)
    pads[PAD_FRAMES.index("f2_distal_pad")] = PadReading(1.0, (U0, V0), True)
    m = Measurement(0.0, Q_GRASP, np.zeros(6), tuple(pads))
    ctl = GraspController(hand)
    assert ctl.start_grasp(m)
    out = ctl.grasp(m, PALM, MOVE)
    assert np.all(np.isfinite(out.tau_nm))


def test_external_position_replaces_only_the_fed_back_centre(hand):
    """An object centre from another sensor (x, z) replaces the estimated centre in the
    computed torque's feedback: the pose error shifts by exactly the offset (1e-12 m), the
    angle error and the captured desired pose stay the estimate's; the estimate's own
    position gives the same torques bit for bit."""
    ref, same, shifted = grasped(hand), grasped(hand), grasped(hand)
    est = ref.estimator.estimate(meas())
    a = ref.grasp(meas(), PALM, SQUEEZE, ramp=1.0)
    b = same.grasp(meas(), PALM, SQUEEZE, ramp=1.0, external_position=(est.pose[0], est.pose[1]))
    assert a.tau_nm.tobytes() == b.tau_nm.tobytes()
    dx, dz = 0.002, -0.001
    c = shifted.grasp(meas(), PALM, SQUEEZE, ramp=1.0, external_position=(est.pose[0] + dx, est.pose[1] + dz))
    np.testing.assert_allclose(c.ct.error - a.ct.error, [dx, dz, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(shifted.x_offset, ref.x_offset)
    assert np.linalg.norm(c.tau_nm - a.tau_nm) > 1e-4  # and the law answers it


def test_the_reference_leaks_toward_its_floor_and_never_rises_by_it() -> None:
    """Eq. G7: ``f = f_0 + (f - f_0) exp(-lambda dt)`` above the target; unchanged at or below."""
    import math

    from sdh_control.extremum_seeking import ESCParams, ExtremumSeeking

    esc = ExtremumSeeking(ESCParams(70.0, 3.0))
    for _ in range(100):
        esc.relax(1.0, 2.0, 0.005)
    assert esc.fn_ref_n == pytest.approx(1.0 + 2.0 * math.exp(-2.0 * 0.5), rel=1e-12)
    assert esc.relax(5.0, 2.0, 0.005) == esc.fn_ref_n  # a target above: no rise


def test_feedforward_scales_the_seeking_s_reference_by_the_path_load_ratio() -> None:
    """Eq. RF2: ``f_seek max(1, |g + a_z| / g) kappa`` (g = 9.81 m/s^2, the model's)."""
    from sdh_control.config import ControllerConfig
    from sdh_control.grasp_controller import GraspController
    from sdh_control.model import HandModel

    ctl = GraspController(HandModel(), ControllerConfig(feedforward_margin=1.2))
    ctl.esc.fn_ref_n = 3.0
    g = 9.81
    assert ctl._feedforward(2.43) == pytest.approx(3.0 * (g + 2.43) / g * 1.2, rel=1e-9)
    assert ctl._feedforward(-2.0) == pytest.approx(3.0 * 1.2, rel=1e-12)  # lighter than at rest: not below


def test_a_slip_in_the_move_raises_the_applied_reference_at_once(hand) -> None:
    """With the feed-forward at the path's rest (ratio 1, kappa 1) the applied reference is the
    seeking's, and a slide raises it tick by tick as the seeking's law says (eq. RF4), not
    only once it passes a feed-forward of the lift-off's reference."""
    ctl = grasped(hand, feedforward_margin=1.0)
    pairs = []  # (the applied reference, the seeking's after the tick)
    for k in range(100):
        u = U0 + 0.02 * k * DT
        pairs.append((ctl.grasp(meas(u=(u, u), t=k * DT), PALM, MOVE).fn_ref_n, ctl.esc.fn_ref_n))
    assert pairs[-1][0] > pairs[0][0] + 0.08  # 70 N/m x 2 x (20 - 6 mm/s) x 50 ms = 0.098 N, less the filter's rise
    for (_, seek), (applied, _) in zip(pairs, pairs[1:]):
        assert applied == pytest.approx(seek, abs=1e-12)  # each tick applies the seeking's reference


def test_signed_gate_counts_only_the_sliding_sense(hand):
    """``slip_gate_signed``: a slide (positive slip) raises the reference at gamma |eta| as
    before; a roll the other way neither raises it nor starts a slip event."""
    up = _slide(grasped(hand, slip_gate_signed=True), 0.01, 200)
    down = _slide(grasped(hand, slip_gate_signed=True), -0.01, 200)
    plain = _slide(grasped(hand), 0.01, 200)
    assert up[-1].fn_ref_n == pytest.approx(plain[-1].fn_ref_n, rel=1e-12) and up[-1].fn_ref_n > up[0].fn_ref_n
    assert down[-1].fn_ref_n == down[0].fn_ref_n and not any(o.slipping for o in down)


@pytest.mark.parametrize("dz, grows", [(0.005, True), (-0.005, False)])
def test_drop_gate_needs_the_item_below_its_desired_height(hand, dz, grows):
    """``slip_gate_drop_m``: the slip counts only while the pose error ``e_z`` is below minus
    the gate (the item under its desired height: the desired pose raised by ``dz``)."""
    ctl = grasped(hand, slip_gate_drop_m=0.001)
    palm = ((PALM[0][0], PALM[0][1] + dz), PALM[1], PALM[2])
    outs = [ctl.grasp(meas(u=(U0 + 0.01 * k * DT,) * 2, t=k * DT), palm, MOVE) for k in range(100)]
    assert (outs[-1].fn_ref_n > outs[0].fn_ref_n) is grows
    assert bool(outs[-1].ct.error[1] < -0.001) is grows


def test_slip_dead_band_is_eq_rf4() -> None:
    """Eq. RF4: ``f_dot = gamma (max(|eta_1| - eta_0, 0) + max(|eta_2| - eta_0, 0))``; a zero band is
    eq. 4-46 exactly; the controller passes ``slip_deadband_m_s`` to the law."""
    from sdh_control.extremum_seeking import ESCParams, ExtremumSeeking

    esc = ExtremumSeeking(ESCParams(100.0, 2.0, deadband_m_s=0.005))
    assert esc.update(0.008, -0.003, 0.01) == pytest.approx(2.0 + 100.0 * 0.003 * 0.01, rel=1e-12)  # finger 1's excess
    before = esc.fn_ref_n
    assert esc.update(0.005, -0.0049, 0.01) == before  # both within the band: no change
    assert esc.update(-0.007, 0.009, 0.01) == pytest.approx(before + 100.0 * (0.002 + 0.004) * 0.01, rel=1e-12)
    thesis = ExtremumSeeking(ESCParams(100.0, 2.0, deadband_m_s=0.0))
    assert thesis.update(0.008, -0.003, 0.01) == 2.0 + 100.0 * (0.008 + 0.003) * 0.01
    assert ControllerConfig(slip_deadband_m_s=0.004).esc_params.deadband_m_s == 0.004
    with pytest.raises(ValueError, match="slip_deadband_m_s"):
        ControllerConfig(slip_deadband_m_s=-0.001)


@pytest.mark.parametrize("floor", [0.0, 0.5])
def test_the_squeeze_ramps_from_the_felt_force_or_the_floor(hand, floor):
    """The squeeze's reference at ramp 0 is the felt force, but not below ``squeeze_start_min_n``
    (a light touch reported late); at ramp 1 it is fn_init; halfway, the mean (to 1e-12)."""
    ctl = GraspController(hand, ControllerConfig(squeeze_start_min_n=floor, fn_init_n=2.45))
    light = meas(forces=(0.1, 0.1))
    assert ctl.start_grasp(light)
    start = max(light.grip_force_n, floor)
    refs = [ctl.grasp(light, PALM, SQUEEZE, ramp=r).fn_ref_n for r in (0.0, 0.5, 1.0)]
    assert refs[0] == pytest.approx(start, abs=1e-12)
    assert refs[1] == pytest.approx(0.5 * (start + 2.45), abs=1e-12)
    assert refs[2] == pytest.approx(2.45, abs=1e-12)
    assert (refs[0] == 0.5) is (floor == 0.5)


def test_the_dead_band_can_spare_the_probe() -> None:
    """With ``deadband_in_probe`` False a step at a probing gain integrates the whole slip
    (eq. 4-46), a step at the own gain the excess over the band (eq. RF4), to 1e-12."""
    from sdh_control.extremum_seeking import ESCParams, ExtremumSeeking

    esc = ExtremumSeeking(ESCParams(100.0, 2.0, deadband_m_s=0.005, deadband_in_probe=False))
    assert esc.update(0.008, 0.0, 0.01, gamma=300.0) == pytest.approx(2.0 + 300.0 * 0.008 * 0.01, rel=1e-12)
    before = esc.fn_ref_n
    assert esc.update(0.008, 0.0, 0.01) == pytest.approx(before + 100.0 * 0.003 * 0.01, rel=1e-12)
    both = ExtremumSeeking(ESCParams(100.0, 2.0, deadband_m_s=0.005, deadband_in_probe=True))
    assert both.update(0.008, 0.0, 0.01, gamma=300.0) == pytest.approx(2.0 + 300.0 * 0.003 * 0.01, rel=1e-12)
    assert ControllerConfig(slip_deadband_in_probe=True).esc_params.deadband_in_probe is True
    assert ControllerConfig().esc_params.deadband_in_probe is True  # the default since the third change
