"""Tests for sdh_control.tactile: pad geometry, force/COP reading, COP slip filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdh_control.tactile import (
    DEFAULT_CONTACT_THRESHOLD_N,
    DISTAL_PAD,
    PROXIMAL_PAD,
    TAXEL_PITCH_M,
    PadGeometry,
    PadReading,
    SlipFilter,
    SlipFilterParams,
    read_pad,
)

# --------------------------------------------------------------------------- geometry


def test_sdh_pad_dimensions_match_the_datasheet_figures():
    # sdh-facts.md: 13 x 6 and 14 x 6 taxels, 3.4 mm pitch, 44.2 / 47.6 x 20.4 mm.
    assert DISTAL_PAD.shape == (13, 6) and PROXIMAL_PAD.shape == (14, 6)
    assert PadGeometry.distal() is DISTAL_PAD and PadGeometry.proximal() is PROXIMAL_PAD
    assert TAXEL_PITCH_M == 3.4e-3
    assert DISTAL_PAD.length_m == pytest.approx(44.2e-3, rel=1e-12)
    assert PROXIMAL_PAD.length_m == pytest.approx(47.6e-3, rel=1e-12)
    assert DISTAL_PAD.width_m == pytest.approx(20.4e-3, rel=1e-12)
    assert DISTAL_PAD.taxel_area_m2 == pytest.approx(3.4e-3**2, rel=1e-12)
    assert DISTAL_PAD.n_taxels + PROXIMAL_PAD.n_taxels == 162  # x 3 fingers = 486 (facts)
    assert DISTAL_PAD.centre_m == pytest.approx((22.1e-3, 10.2e-3), rel=1e-12)


def test_taxel_centres_follow_the_corner_origin_convention():
    g = PadGeometry("test", 4, 3, pitch_m=2e-3)
    c = g.taxel_centres_m
    assert c.shape == (4, 3, 2)
    for i in range(4):
        for j in range(3):
            assert c[i, j, 0] == pytest.approx((i + 0.5) * 2e-3, abs=1e-15)
            assert c[i, j, 1] == pytest.approx((j + 0.5) * 2e-3, abs=1e-15)
    np.testing.assert_allclose(g.u_edges_m, [0, 2e-3, 4e-3, 6e-3, 8e-3], atol=1e-15)
    np.testing.assert_allclose(g.v_edges_m, [0, 2e-3, 4e-3, 6e-3], atol=1e-15)
    assert g.contains(0.0, 0.0) and g.contains(8e-3, 6e-3) and not g.contains(-1e-9, 1e-3)
    with pytest.raises(ValueError):
        g.taxel_u_m[0] = 1.0  # precomputed arrays are read-only


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(name="", rows=2, cols=2), "name"),
        (dict(name="p", rows=0, cols=2), "rows"),
        (dict(name="p", rows=2.5, cols=2), "rows"),
        (dict(name="p", rows=2, cols=-1), "cols"),
        (dict(name="p", rows=2, cols=2, pitch_m=-1.0), "pitch_m"),
        (dict(name="p", rows=2, cols=2, pitch_m=float("nan")), "pitch_m"),
    ],
)
def test_geometry_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PadGeometry(**kwargs)


# --------------------------------------------------------------------------- read_pad


def test_zero_pressure_is_no_contact_with_zero_force():
    r = read_pad(DISTAL_PAD, np.zeros(DISTAL_PAD.shape))
    assert r.force_n == 0.0 and r.in_contact is False
    assert r.cop_m == (0.0, 0.0)


def test_uniform_pressure_gives_area_times_pressure_and_the_pad_centre():
    p = 1.0e4
    r = read_pad(PROXIMAL_PAD, np.full(PROXIMAL_PAD.shape, p))
    assert r.force_n == pytest.approx(p * 47.6e-3 * 20.4e-3, rel=1e-12)
    assert r.cop_m == pytest.approx(PROXIMAL_PAD.centre_m, abs=1e-15)
    assert r.in_contact


@settings(max_examples=60, deadline=None)
@given(
    i1=st.integers(0, 12),
    j1=st.integers(0, 5),
    i2=st.integers(0, 12),
    j2=st.integers(0, 5),
    p1=st.floats(1.0, 1e6),
    p2=st.floats(1.0, 1e6),
)
def test_cop_is_the_force_weighted_mean_of_taxel_centres(i1, j1, i2, j2, p1, p2):
    g = DISTAL_PAD
    arr = np.zeros(g.shape)
    arr[i1, j1] += p1
    arr[i2, j2] += p2
    c = g.taxel_centres_m
    expected = (p1 * c[i1, j1] + p2 * c[i2, j2]) / (p1 + p2)
    r = read_pad(g, arr)
    assert r.cop_m == pytest.approx(tuple(expected), abs=1e-12)
    assert r.force_n == pytest.approx((p1 + p2) * g.taxel_area_m2, rel=1e-12)


def test_contact_threshold_and_negative_noise():
    g = DISTAL_PAD
    arr = np.zeros(g.shape)
    p_thr = DEFAULT_CONTACT_THRESHOLD_N / g.taxel_area_m2
    arr[3, 2] = 0.99 * p_thr
    r = read_pad(g, arr)
    assert not r.in_contact and r.force_n == pytest.approx(0.99 * DEFAULT_CONTACT_THRESHOLD_N)
    assert r.cop_m == pytest.approx(tuple(g.taxel_centres_m[3, 2]), abs=1e-15)  # still defined
    arr[3, 2] = 1.01 * p_thr
    assert read_pad(g, arr).in_contact
    assert not read_pad(g, arr, threshold_n=0.06).in_contact
    # negative (noise) values are treated as zero
    arr[0, 0] = -1e5
    r2 = read_pad(g, arr)
    assert r2.force_n == pytest.approx(1.01 * DEFAULT_CONTACT_THRESHOLD_N, rel=1e-12)
    assert r2.cop_m == pytest.approx(tuple(g.taxel_centres_m[3, 2]), abs=1e-15)


@pytest.mark.parametrize(
    "arr, kwargs, field",
    [
        (np.zeros((6, 13)), {}, "pressures_pa"),
        (np.zeros(78), {}, "pressures_pa"),
        (np.full((13, 6), np.nan), {}, "pressures_pa"),
        (np.where(np.eye(13, 6) > 0, np.inf, 0.0), {}, "pressures_pa"),
        (np.zeros((13, 6)), {"threshold_n": 0.0}, "threshold_n"),
        (np.zeros((13, 6)), {"threshold_n": float("nan")}, "threshold_n"),
    ],
)
def test_read_pad_rejects_bad_input_naming_the_field(arr, kwargs, field):
    with pytest.raises(ValueError, match=field):
        read_pad(DISTAL_PAD, arr, **kwargs)


def test_single_nan_taxel_is_rejected():
    arr = np.ones(DISTAL_PAD.shape)
    arr[7, 4] = np.nan
    with pytest.raises(ValueError, match="pressures_pa"):
        read_pad(DISTAL_PAD, arr)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(force_n=-1.0, cop_m=(0.0, 0.0), in_contact=False), "force_n"),
        (dict(force_n=1.0, cop_m=(float("nan"), 0.0), in_contact=True), "cop_m"),
        (dict(force_n=1.0, cop_m=(0.0,), in_contact=True), "cop_m"),
        (dict(force_n=1.0, cop_m=(0.0, 0.0), in_contact=1), "in_contact"),
    ],
)
def test_pad_reading_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PadReading(**kwargs)


# --------------------------------------------------------------------------- slip filter


def test_filter_params_alpha_and_validation():
    p = SlipFilterParams()
    assert (p.cutoff_hz, p.rate_hz) == (250.0, 2000.0)
    assert p.alpha == pytest.approx(1.0 - math.exp(-2.0 * math.pi * 250.0 / 2000.0), rel=1e-14)
    assert p.time_constant_s == pytest.approx(1.0 / (2.0 * math.pi * 250.0), rel=1e-14)
    assert p.dt_s == 5e-4
    with pytest.raises(ValueError, match="cutoff_hz"):
        SlipFilterParams(cutoff_hz=1000.0, rate_hz=2000.0)  # at Nyquist
    with pytest.raises(ValueError, match="cutoff_hz"):
        SlipFilterParams(cutoff_hz=-1.0)
    with pytest.raises(ValueError, match="rate_hz"):
        SlipFilterParams(rate_hz=float("inf"))
    with pytest.raises(ValueError, match="params"):
        SlipFilter(params=(250.0, 2000.0))  # type: ignore[arg-type]


@pytest.mark.parametrize("rate_hz", [2000.0, 10000.0])
def test_step_response_time_constant(rate_hz):
    """COP ramp starting at t0 -> step in raw slip; the filtered output's 63.2 % crossing is at
    t0 + 1/(2 pi f_c) (tolerance 2 %). At 2 kHz tau is only 1.27 samples, so the crossing is
    located by interpolating ln(1 - y/v) (linear in t for a first-order response) between the
    bracketing samples. The samples also equal the continuous response 1 - exp(-(t - t0)/tau)
    (tolerance 1e-12: exact ZOH discretisation)."""
    params = SlipFilterParams(cutoff_hz=250.0, rate_hz=rate_hz)
    tau = params.time_constant_s
    dt = params.dt_s
    f = SlipFilter(params)
    v = 0.02  # [m/s]
    k0 = 20
    n = k0 + int(10 * tau / dt) + 5
    t = np.arange(n) * dt
    cop = 0.01 + v * np.maximum(t - t[k0], 0.0)
    out = np.array([f.update(c, True) for c in cop])
    raw, filt = out[:, 0], out[:, 1]
    np.testing.assert_allclose(raw[k0 + 1 :], v, rtol=1e-9)
    assert np.all(raw[: k0 + 1] == 0.0)
    y = filt / v
    expected = 1.0 - np.exp(-(t[k0:] - t[k0]) / tau)
    np.testing.assert_allclose(y[k0:], expected, atol=1e-12)
    target = 1.0 - math.exp(-1.0)
    k = int(np.argmax(y >= target))
    assert k > k0
    l0, l1 = math.log(1.0 - y[k - 1]), math.log(1.0 - y[k])
    t_cross = t[k - 1] + (math.log(1.0 - target) - l0) / (l1 - l0) * dt - t[k0]
    assert t_cross == pytest.approx(tau, rel=0.02)
    assert y[-1] == pytest.approx(1.0, abs=1e-4)  # unit DC gain


def test_no_spike_at_contact_and_reset_on_loss():
    f = SlipFilter()
    assert f.update(float("nan"), False) == (0.0, 0.0)  # COP ignored when out of contact
    assert f.update(0.03, True) == (0.0, 0.0)  # first sample after contact: raw 0
    raw, filt = f.update(0.0301, True)
    assert raw == pytest.approx(0.0001 * 2000.0, rel=1e-9) and filt == pytest.approx(
        f.params.alpha * raw, rel=1e-12
    )
    assert f.update(0.0301, False) == (0.0, 0.0)  # contact lost: reset
    assert (f.raw, f.filtered) == (0.0, 0.0)
    assert f.update(0.005, True) == (0.0, 0.0)  # re-contact elsewhere: no jump-induced spike
    assert f.update(0.005, True) == (0.0, 0.0)
    with pytest.raises(ValueError, match="cop_m"):
        f.update(float("inf"), True)


def test_low_pass_alpha_is_the_zero_order_hold_factor() -> None:
    """``1 - exp(-2 pi f_c dt)`` to 1e-15 for the control rate and a 33 ms frame; the control-rate
    filter's factor is that function's at its sample period (one equation, one function)."""
    import math

    from sdh_control.tactile import SlipFilterParams, low_pass_alpha

    for fc, dt in ((250.0, 5e-4), (250.0, 1.0 / 30.0), (50.0, 1e-3)):
        assert low_pass_alpha(fc, dt) == pytest.approx(1.0 - math.exp(-2.0 * math.pi * fc * dt), abs=1e-15)
    p = SlipFilterParams(250.0, 2000.0)
    assert p.alpha == low_pass_alpha(250.0, p.dt_s)
