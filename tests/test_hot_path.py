"""The control tick's unchecked paths (issue 14) against the checked public calls they stand
in for: the same numbers exactly (bit for bit), and the checks kept at the boundary."""

from __future__ import annotations

import numpy as np
import pytest

from sdh_control.computed_torque import ComputedTorque, CTGains
from sdh_control.grasp_kinematics import grasp_kinematics
from sdh_control.model import HandModel, PadPoint


@pytest.fixture(scope="module")
def hand() -> HandModel:
    return HandModel()


def _grasp(hand: HandModel, rng: np.random.Generator):
    q = hand.configuration((rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.4)),
                           [-0.7 + 0.3 * rng.random(), 0.5 + 0.4 * rng.random(), -0.7 + 0.3 * rng.random(),
                            0.5 + 0.4 * rng.random()])
    v = rng.normal(size=hand.nv)
    contacts = (PadPoint("f1_distal_pad", 0.01 + 0.03 * rng.random(), 0.01 * rng.random()),
                PadPoint("f2_proximal_pad", 0.01 + 0.03 * rng.random(), 0.01 * rng.random()))
    return q, v, contacts


def test_one_pass_frame_reads_equal_the_public_reads(hand: HandModel) -> None:
    """The estimator's fused read (model-owned buffers) gives exactly contact_frame_data and
    parent_frame_motions, and a later call does not change what an earlier public call returned."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, v, (a, b) = _grasp(hand, rng)
        hand.update(q, v)
        public = hand.contact_frame_data((a, b)) + (hand.parent_frame_motions((a.pad, b.pad)),)
        fused = hand._grasp_frame_data(a.pad, a.u_m, a.v_m, b.pad, b.u_m, b.v_m)
        assert len(fused) == len(public) == 6
        for got, want in zip(fused, public):
            np.testing.assert_array_equal(got, want)
        kept = [x.copy() for x in public]
        hand.update(*_grasp(hand, rng)[:2])
        hand._grasp_frame_data(b.pad, 0.02, 0.0, a.pad, 0.01, 0.0)
        for got, want in zip(public, kept):  # the public reads are copies, not the buffers
            np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", range(6))
def test_unchecked_computed_torque_equals_the_checked_one(hand: HandModel, seed: int) -> None:
    """ComputedTorque._compute (the grasp controller's tick) returns bit-identical results to
    compute with the same kinematics, mass estimate and palm acceleration."""
    rng = np.random.default_rng(100 + seed)
    q, v, contacts = _grasp(hand, rng)
    hand.update(q, v)
    kin = grasp_kinematics(hand, contacts)
    ct = ComputedTorque(hand, gains=CTGains((100.0, 200.0, 50.0), 30.0), reference_is_total_normal=bool(seed % 2))
    x = np.array([kin.object_position[0], kin.object_position[2], 0.1 * rng.normal()])
    x_dot, x_d, xd_d, xdd_d = (rng.normal(size=3) * s for s in (0.1, 0.01, 0.1, 1.0))
    x_d = x + x_d
    a_c = rng.normal(size=2)
    fn, mass = float(rng.uniform(0.5, 10.0)), float(rng.uniform(0.1, 1.0))
    want = ct.compute(q, v, contacts, x, x_dot, x_d, xd_d, xdd_d, fn, carriage_acc=a_c, kinematics=kin,
                      object_mass_kg=mass)
    got = ct._compute(q, v, x, x_dot, x_d, xd_d, xdd_d, fn, a_c, kin, mass)
    for name in ("tau_nm", "tau_unsaturated_nm", "tau_grip_nm", "wrench", "contact_forces", "acceleration_cmd",
                 "error"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert (got.saturated, got.grip_internal_n) == (want.saturated, want.grip_internal_n)
    again = ct._compute(q, v, x, x_dot, x_d, xd_d, xdd_d, fn, a_c, kin, mass)
    assert again.tau_nm is not got.tau_nm  # each result owns its arrays
    np.testing.assert_array_equal(again.tau_nm, got.tau_nm)


def test_unchecked_records_equal_the_checked_ones() -> None:
    """The tick's records built without __init__ are the same objects as the checked
    constructor's: equal, frozen, replaceable; a wrong number of values is refused."""
    import dataclasses

    from sdh_control.grasp_controller import ControlOutput
    from sdh_control.validation import unchecked_constructor

    values = (np.arange(4.0), 2.5, (0.1, -0.2), (0.01, 0.0), 0.3, None, None, 0.7, False)
    fast = unchecked_constructor(ControlOutput)(*values)
    slow = ControlOutput(*values)
    assert type(fast) is ControlOutput
    assert [getattr(fast, f.name) is getattr(slow, f.name) for f in dataclasses.fields(ControlOutput)] == [True] * 9
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.gqm = 1.0  # type: ignore[misc]
    assert dataclasses.replace(fast, gqm=0.5).gqm == 0.5
    pad = unchecked_constructor(PadPoint)("f1_distal_pad", 0.01, 0.002)
    assert pad == PadPoint("f1_distal_pad", 0.01, 0.002)
    with pytest.raises(ValueError):
        unchecked_constructor(PadPoint)("f1_distal_pad", 0.01)


def test_measurement_fast_check_keeps_every_refusal() -> None:
    """A Measurement's one-test check of two float64 arrays refuses what the per-joint checks
    refuse (NaN, inf, a wrong length) with the field named, converts other numbers to float
    arrays, and accepts finite joints whose sum overflows."""
    from sdh_control.measurement import Measurement
    from sdh_control.tactile import PadReading

    pads = tuple(PadReading(0.0, (0.0, 0.0), False) for _ in range(4))
    ok = np.arange(6.0)
    assert Measurement(0.0, ok, ok, pads).q is ok  # the caller's float array, not a copy
    big = np.full(6, 1e308)
    assert Measurement(0.0, big, -big, pads).v.tolist() == (-big).tolist()
    as_float = Measurement(0.0, np.arange(6), [0.5] * 6, pads)
    assert as_float.q.dtype == np.float64 and as_float.v.tolist() == [0.5] * 6
    for field, bad in (("q", np.array([0, 0, 0, 0, 0, np.nan])), ("v", np.array([np.inf] + [0.0] * 5)),
                       ("q", np.zeros(5)), ("v", np.zeros(7))):
        kw = dict(q=ok, v=ok)
        kw[field] = bad
        with pytest.raises(ValueError, match=f"^{field} must be 6 finite numbers"):
            Measurement(0.0, kw["q"], kw["v"], pads)
