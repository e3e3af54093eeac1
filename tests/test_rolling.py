"""The sliding slip (sdh_control.rolling, eq. RS1) against the true slide of a planar ball
between two turning flat pads, computed from the material velocities of pad and ball."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdh_control.estimation import ObjectEstimate
from sdh_control.measurement import Measurement
from sdh_control.grasp_kinematics import GraspKinematics
from sdh_control.model import PAD_FRAMES, HandModel, PadPoint
from sdh_control.rolling import RollingSlip, sliding_slip
from sdh_control.tactile import PadReading

PADS = ("f1_distal_pad", "f2_distal_pad")


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def _perp(a: np.ndarray) -> np.ndarray:
    """(x, z) turned by +90 degrees, from x toward z."""
    return np.array([-a[1], a[0]])


def _scene(t: float, p: dict) -> dict:
    """Two flat pads (origin o_i, normal angle alpha_i) and a ball (centre c, spin angle
    theta) at time t; the contact is the foot of the perpendicular from c on each pad."""
    c = p["c0"] + p["c_dot"] * t
    out = {"c": c, "theta": p["omega"] * t, "pads": []}
    for i in range(2):
        alpha = p["alpha0"][i] + p["Omega"][i] * t
        o = p["o0"][i] + p["o_dot"][i] * t
        n = np.array([math.cos(alpha), math.sin(alpha)])  # inward normal: pad -> ball
        rho = float((c - o) @ n)
        contact = c - rho * n
        out["pads"].append({"alpha": alpha, "o": o, "n": n, "rho": rho, "p": contact})
    return out


def _true_slide(t: float, p: dict) -> np.ndarray:
    """Pad material velocity minus ball material velocity at each contact, along t_i = J n_i."""
    s = _scene(t, p)
    out = np.empty(2)
    for i, pad in enumerate(s["pads"]):
        v_pad = p["o_dot"][i] + p["Omega"][i] * _perp(pad["p"] - pad["o"])
        v_ball = p["c_dot"] + p["omega"] * _perp(pad["p"] - s["c"])
        out[i] = (v_pad - v_ball) @ _perp(pad["n"])
    return out


def _estimate(s: dict, pad_1: str = PADS[0]) -> ObjectEstimate:
    points = np.zeros((2, 3))
    rot = np.zeros((2, 3, 3))
    for i, pad in enumerate(s["pads"]):
        points[i, [0, 2]] = pad["p"]
        rot[i, 0, 0], rot[i, 2, 0] = pad["n"]
        rot[i, 0, 1], rot[i, 2, 1] = _perp(pad["n"])
        rot[i, 1, 2] = -1.0
    centre = np.array([s["c"][0], 0.0, s["c"][1]])
    z = np.zeros
    kin = GraspKinematics((PadPoint(pad_1, 0.0), PadPoint(PADS[1], 0.0)), centre, points, rot, z((3, 4)), z((4, 4)),
                          z((4, 2)), z((2, 3)))
    return ObjectEstimate(True, np.array([centre[0], centre[2], 0.0]), z(3), math.nan, kin.contacts, kin)


def _cop_u(s: dict, hand: HandModel) -> np.ndarray:
    """Each COP along its pad's u axis (from the pad origin): s_i (p_i - o_i) . t_i."""
    return np.array([hand.pad_tangent_sign(PADS[i]) * (pad["p"] - pad["o"]) @ _perp(pad["n"])
                     for i, pad in enumerate(s["pads"])])


def _run(p: dict, hand: HandModel, dt: float = 5e-4, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """The rolling filter fed by finite differences of the COP (no low-pass: alpha 1);
    returns its last sliding slip and the expected one, -s_i (P sigma)_i at mid-step."""
    roll = RollingSlip(hand)
    u_prev = None
    out = (0.0, 0.0)
    for k in range(n + 1):
        s = _scene(k * dt, p)
        u = _cop_u(s, hand)
        eta = (0.0, 0.0) if u_prev is None else tuple((u - u_prev) / dt)
        out = roll.update(_estimate(s), eta, eta, True, 1.0 / dt, 1.0)[1]
        u_prev = u
    t_mid = (n - 0.5) * dt
    sigma = _true_slide(t_mid, p)
    rho = np.array([pad["rho"] for pad in _scene(t_mid, p)["pads"]])
    proj = sigma - rho * (rho @ sigma) / (rho @ rho)
    sign = np.array([hand.pad_tangent_sign(pad) for pad in PADS])
    return np.array(out), -sign * proj


def _grasp(**kw) -> dict:
    """A ball of 50 mm between a pad on its left (normal +x) and one on its right (-x)."""
    p = {"c0": np.array([0.0, -0.2]), "c_dot": np.zeros(2), "omega": 0.0,
         "alpha0": [0.0, math.pi], "Omega": [0.0, 0.0],
         "o0": [np.array([-0.05, -0.18]), np.array([0.05, -0.22])], "o_dot": [np.zeros(2), np.zeros(2)]}
    p.update(kw)
    return p


def test_pad_tangent_sign_is_a_property_of_the_pad(hand) -> None:
    """The sign between each pad's u axis and its contact tangent is the same at any q
    (every joint turns about y), and the two fingers' pads are mirrored (-1 and +1)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        hand.update(hand.configuration((0.0, 0.2), rng.uniform(-0.8, 0.8, 4)))
        for pad in PAD_FRAMES:
            r = hand.placement(pad).rotation
            tangent = np.array([-r[2, 0], 0.0, r[0, 0]])
            assert hand.pad_tangent_sign(pad) == pytest.approx(float(r[:, 1] @ tangent), abs=1e-12)
    assert [hand.pad_tangent_sign(p) for p in PADS] == [-1.0, 1.0]


def test_pads_rolling_on_a_still_ball_are_no_slide(hand) -> None:
    """Both pads roll round a still, non-spinning ball (each turns about the ball's centre
    and moves its origin so that its material point at the contact stays still): the COPs
    move at rho Omega (25 mm/s here), the sliding slip is below 1e-9 m/s."""
    Om = (0.5, -0.5)
    p = _grasp(Omega=list(Om))
    # the pad origin moves so that the pad's material point at the contact has zero velocity
    for i in range(2):
        s = _scene(0.0, p)
        r = s["pads"][i]["p"] - s["pads"][i]["o"]
        p["o_dot"][i] = -Om[i] * _perp(r)
    out, expected = _run(p, hand, n=1)
    np.testing.assert_allclose(expected, 0.0, atol=1e-12)
    np.testing.assert_allclose(out, 0.0, atol=1e-6)  # first-order difference over 0.5 ms of a turn
    u0 = _cop_u(_scene(0.0, p), hand)
    u1 = _cop_u(_scene(5e-4, p), hand)
    assert np.abs((u1 - u0) / 5e-4).min() == pytest.approx(0.025, rel=1e-3)  # what eta alone reads


def test_a_spinning_ball_between_still_pads_is_no_slide(hand) -> None:
    """A ball spinning in place between still pads: the COPs do not move in this geometry,
    and the material velocities differ by omega rho on each pad in opposite senses, which
    the spin elimination removes: sliding slip 0."""
    out, expected = _run(_grasp(omega=2.0), hand)
    np.testing.assert_allclose(expected, 0.0, atol=1e-12)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_sliding_slip_matches_the_true_slide(hand, seed) -> None:
    """Random pad turns, pad motions, ball motion and spin: the sliding slip equals the true
    slide's spin-free part (-s_i (P sigma)_i) to 2e-4 m/s (first-order differences over
    0.5 ms of motions of up to ~0.1 m/s)."""
    rng = np.random.default_rng(seed)
    p = _grasp(c_dot=rng.normal(size=2) * 0.05, omega=rng.normal() * 2.0, Omega=list(rng.normal(size=2) * 0.5),
               o_dot=[rng.normal(size=2) * 0.05, rng.normal(size=2) * 0.05],
               alpha0=[rng.normal() * 0.2, math.pi + rng.normal() * 0.2])
    out, expected = _run(p, hand)
    assert np.abs(expected).max() > 1e-3  # a real slide
    np.testing.assert_allclose(out, expected, atol=2e-4)


def test_a_slide_on_one_pad_shows_as_half_on_each() -> None:
    """A slide of 10 mm/s on pad 1 alone, the pads still: the sum of the magnitudes the
    seeking uses stays 10 mm/s, shared half and half; a common slide is kept whole."""
    one = sliding_slip((0.01, 0.0), (0.0, 0.0), (0.05, 0.05), (-1.0, 1.0))
    assert one == pytest.approx((0.005, 0.005), abs=1e-15)
    assert abs(one[0]) + abs(one[1]) == pytest.approx(0.01, abs=1e-15)
    both = sliding_slip((0.01, 0.01), (0.0, 0.0), (0.05, 0.05), (-1.0, 1.0))  # both COPs down the u axes
    assert both == pytest.approx((0.01, 0.01), abs=1e-15)


def test_without_a_valid_estimate_the_cop_slip_passes_unchanged(hand) -> None:
    est = ObjectEstimate(False, np.full(3, np.nan), np.full(3, np.nan), math.nan, (None, None), None)
    assert RollingSlip(hand).update(est, (0.1, 0.2), (0.3, 0.4), True, 2000.0, 0.5) == ((0.1, 0.2), (0.3, 0.4))


def _rolling_frames(hand: HandModel, with_sampling_time: bool = True, switch_k: int | None = None,
                    invalid_k: int | None = None) -> np.ndarray:
    """Both pads start to roll on a still ball 50 ms in (0.5 rad/s, opposite senses), seen
    through pad frames sampled every 33 ms and delivered 33 ms late, joints every 0.5 ms tick.
    Pure rolling: the COP along u is ``-s_i rho phi_i(t)`` at the frame's sampling time (so
    that ``a_i = s_i eta_i + rho Omega_i = 0``); the joints turn each pad by ``phi_i`` (finger
    1's proximal joint by ``phi_1``, finger 2's by ``-phi_2``: the pads' turns per joint).
    ``switch_k``: finger 1's rolling comes from both its joints, half each (its distal pad turns
    by ``phi_1``, its proximal pad by half of it; the distal joint stops 20 ms after that tick,
    so a wrong pad's turn per joint would read 5.3 mm/s), and from the frame delivered at that tick on
    its contact is on its proximal pad (that frame's COP slip 0, as the pad slip estimator gives
    for a pad's first frame in contact), which then rolls at half the rate;
    ``invalid_k``: the frame delivered at that tick has no valid estimate, both pads still
    touching (e.g. contacts that face away from each other), so the COP slip goes on. Returns the filtered
    sliding slip of every tick after the first frame (the pads read every tick when
    ``with_sampling_time`` is False: the angles of the arrival tick)."""
    dt, frame, delay, rho, t_on = 5e-4, 66, 66, 0.05, 0.05
    sign = np.array([hand.pad_tangent_sign(pad) for pad in PADS])
    c = np.array([0.0, -0.2])

    def phi(t: float) -> np.ndarray:
        return np.array([0.5, -0.5]) * max(t - t_on, 0.0)

    def scene(t: float, half_1: bool = False) -> dict:
        pads = []
        for i, alpha0 in enumerate((0.0, math.pi)):
            turn = phi(t)[i] * (0.5 if (half_1 and i == 0) else 1.0)
            n = np.array([math.cos(alpha0 + turn), math.sin(alpha0 + turn)])
            pads.append({"n": n, "p": c - rho * n})
        return {"c": c, "pads": pads}

    roll = RollingSlip(hand)
    out = []
    cop_prev = t_prev = None
    eta = (0.0, 0.0)
    switched = False
    for k in range(600):
        t = k * dt
        sampled = (k - delay) // frame * frame if k >= delay else None  # the newest delivered frame's tick
        stepped = sampled is not None and (t_prev is None or sampled * dt > t_prev)
        inv_dt = 1.0 / dt
        if stepped:
            ts = sampled * dt
            first_switched = switch_k is not None and k >= switch_k and not switched
            switched = switched or first_switched
            cop = -sign * rho * phi(ts) * np.array([0.5 if switched else 1.0, 1.0])
            if cop_prev is not None:
                inv_dt = 1.0 / (ts - t_prev)
                eta = (0.0 if first_switched else (cop[0] - cop_prev[0]) * inv_dt, (cop[1] - cop_prev[1]) * inv_dt)
            cop_prev, t_prev = cop, ts
        split = switch_k is not None  # finger 1's two joints share its turn
        # (its distal joint stops 20 ms after the switch: only the proximal pad's own turn is right then)
        q2 = 0.5 * phi(min(t, switch_k * dt + 0.02))[0] if split else 0.0
        q = np.array([0.0, 0.3, phi(t)[0] * (0.5 if split else 1.0), q2, -phi(t)[1], 0.0])
        pads = tuple(PadReading(0.0, (0.0, 0.0), False) for _ in PAD_FRAMES)
        frame_time = None if (t_prev is None or not with_sampling_time) else t_prev
        est = _estimate(scene(t, switched), "f1_proximal_pad" if switched else PADS[0])
        if invalid_k is not None and stepped and invalid_k <= k < invalid_k + frame:
            est = ObjectEstimate(False, np.full(3, np.nan), np.full(3, np.nan), math.nan, est.contacts, None)
        res = roll.update(est, eta, eta, stepped, inv_dt, 1.0, Measurement(t, q, np.zeros(6), pads, frame_time))[1]
        if t_prev is not None:
            out.append(res)
    return np.array(out)


def test_with_late_frames_the_pads_angles_are_taken_at_the_frame_s_sampling_time(hand) -> None:
    """Pure rolling seen through late frames is no slide (below 1e-9 m/s at every tick) when
    the pads' angles are those of the frame's sampling time (from the joints then); at the
    tick the frame arrives (the angles 33 ms newer than the COP) the onset of the rolling
    reads as a slide: here 12.9 mm/s for a frame (the rolling of rho Omega = 25 mm/s began
    17 ms before the end of the frame interval), above the seeking's 6 mm/s dead band."""
    np.testing.assert_allclose(_rolling_frames(hand), 0.0, atol=1e-9)
    late = np.abs(_rolling_frames(hand, with_sampling_time=False)).max()
    assert late == pytest.approx(0.025 * 17 / 33, rel=0.01)  # rolling in 17 of the interval's 33 ms


def test_a_change_of_contact_pad_or_a_frame_without_estimate_reads_no_slide(hand) -> None:
    """The same pure rolling while finger 1's contact moves to its proximal pad, which turns at
    half its distal pad's rate (a frame that arrives 150 ms in: its rolling starts anew from
    the sampled angles, with that pad's own turn per joint), or while one frame
    (110 ms in) gives no valid estimate with both pads touching (the rolling moves on by the
    pads' turns and the last contact radius): the sliding slip stays below 1e-9 m/s (the
    tick without an estimate gives the COP slip itself, as every such tick does)."""
    np.testing.assert_allclose(_rolling_frames(hand, switch_k=300), 0.0, atol=1e-9)
    out = _rolling_frames(hand, invalid_k=220)
    blind = 264 - 66  # the tick the frame without an estimate arrives (ticks after: valid again)
    np.testing.assert_allclose(out[blind], 0.025, rtol=1e-9)  # no estimate: the COP slip as it is
    np.testing.assert_allclose(np.delete(out, blind, axis=0), 0.0, atol=1e-9)
