"""Tests for sim.physics.pad_synthesis: patch radius, taxel integration, force and COP, sensor noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import integrate

from sdh_control.tactile import DISTAL_PAD, PROXIMAL_PAD, SlipFilter, read_pad
from sim.physics.pad_synthesis import (
    MIN_PATCH_RADIUS_PITCHES,
    SensorNoise,
    contact_patch_radius,
    synthesise_patch,
    synthesise_pressures,
)

PITCH = DISTAL_PAD.pitch_m
QUARTER_TAXEL = 0.25 * PITCH  # 0.85 mm
FLOOR = MIN_PATCH_RADIUS_PITCHES * PITCH

forces = st.floats(0.1, 20.0)
penetrations = st.floats(1e-5, 2e-3)
radii = st.floats(0.01, 0.06)
pads = st.sampled_from([DISTAL_PAD, PROXIMAL_PAD])


def _ideal_centroid_on_pad(g, u, v, a, n=1200):
    """Centroid of the Hertz profile restricted to the pad (fine midpoint grid; independent)."""
    xs = np.linspace(max(u - a, 0.0), min(u + a, g.length_m), n + 1)
    ys = np.linspace(max(v - a, 0.0), min(v + a, g.width_m), n + 1)
    xm, ym = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
    x, y = np.meshgrid(xm, ym, indexing="ij")
    p = np.sqrt(np.maximum(a * a - (x - u) ** 2 - (y - v) ** 2, 0.0))
    return float((p * x).sum() / p.sum()), float((p * y).sum() / p.sum())


# --------------------------------------------------------------------------- patch radius


def test_patch_radius_sphere_on_flat():
    assert contact_patch_radius(1e-3, 0.04) == pytest.approx(math.sqrt(2 * 0.04 * 1e-3 - 1e-6))
    assert contact_patch_radius(0.0, 0.04, 2e-3) == 2e-3  # floor
    assert contact_patch_radius(0.1, 0.04) == pytest.approx(0.04)  # depth capped at R
    r = synthesise_patch(DISTAL_PAD, 0.02, 0.01, 1.0, 1e-6, 0.04)
    assert r.patch_radius_m == pytest.approx(FLOOR)
    assert FLOOR == pytest.approx(2.55e-3)


# --------------------------------------------------------------------------- force


@settings(max_examples=150, deadline=None)
@given(
    g=pads,
    su=st.floats(0.0, 1.0),
    sv=st.floats(0.0, 1.0),
    force=forces,
    pen=penetrations,
    radius=radii,
)
def test_total_force_is_conserved(g, su, sv, force, pen, radius):
    """sum(p) * taxel_area == F for any contact point on the pad (brief: 2 %; the model
    normalises, so the tolerance is 1e-9 relative)."""
    p = synthesise_pressures(g, su * g.length_m, sv * g.width_m, force, pen, radius)
    assert p.shape == g.shape and np.all(p >= 0.0)
    assert p.sum() * g.taxel_area_m2 == pytest.approx(force, rel=1e-9)
    assert read_pad(g, p).force_n == pytest.approx(force, rel=1e-9)


@pytest.mark.parametrize(
    "u, v, a",
    [
        (0.0227, 0.0171, 0.0039),  # inside, small patch crossing several edges
        (0.0015, 0.0190, 0.0091),  # corner, mostly off the pad
    ],
)
def test_taxel_integrals_match_adaptive_quadrature(u, v, a):
    """Each taxel's share of the force equals nested adaptive quadrature of the Hertz profile
    over the taxel square within 1e-4 of the total (observed ~1e-5)."""
    g = DISTAL_PAD
    res = synthesise_patch(g, u, v, 1.0, 0.0, 1.0, min_patch_radius_m=a)
    share = res.pressures_pa * g.taxel_area_m2 * res.on_pad_fraction  # of the ideal patch
    full = 2.0 * math.pi * a**3 / 3.0
    ref = np.zeros(g.shape)
    for i in range(g.rows):
        for j in range(g.cols):
            u0, u1 = i * PITCH, (i + 1) * PITCH
            v0, v1 = j * PITCH, (j + 1) * PITCH
            lo, hi = max(u0, u - a), min(u1, u + a)
            if hi <= lo or v1 <= v - a or v0 >= v + a:
                continue

            def inner(x, v0=v0, v1=v1):
                w2 = a * a - (x - u) ** 2
                if w2 <= 0.0:
                    return 0.0
                w = math.sqrt(w2)
                y0, y1 = max(v0, v - w), min(v1, v + w)
                if y1 <= y0:
                    return 0.0
                f = lambda y: math.sqrt(max(w2 - (y - v) ** 2, 0.0))  # noqa: E731
                return integrate.quad(f, y0, y1, epsabs=1e-14, epsrel=1e-9)[0]

            ref[i, j] = integrate.quad(inner, lo, hi, epsabs=1e-16, epsrel=1e-9, limit=100)[0]
    assert res.on_pad_fraction == pytest.approx(ref.sum() / full, abs=1e-5)
    np.testing.assert_allclose(share, ref / full, atol=1e-4)


def test_off_pad_fraction_and_full_force_on_the_pad():
    g = DISTAL_PAD
    inside = synthesise_patch(g, 0.022, 0.0102, 3.0, 5e-4, 0.04)
    assert inside.on_pad_fraction == pytest.approx(1.0, abs=1e-9)
    # centre on the u = 0 edge, patch fits across: exactly half lies on the pad
    half = synthesise_patch(g, 0.0, 0.0102, 3.0, 5e-4, 0.04)
    assert half.on_pad_fraction == pytest.approx(0.5, abs=1e-6)
    assert half.pressures_pa.sum() * g.taxel_area_m2 == pytest.approx(3.0, rel=1e-12)
    gone = synthesise_patch(g, -0.02, 0.0102, 3.0, 5e-4, 0.04)
    assert gone.on_pad_fraction == 0.0 and not gone.pressures_pa.any()
    zero = synthesise_pressures(g, 0.022, 0.0102, 0.0, 5e-4, 0.04)
    assert not zero.any() and not read_pad(g, zero).in_contact


# --------------------------------------------------------------------------- COP


@settings(max_examples=120, deadline=None)
@given(g=pads, su=st.floats(0.0, 1.0), sv=st.floats(0.0, 1.0), pen=penetrations, radius=radii)
def test_cop_of_a_patch_on_the_pad_is_at_the_contact(g, su, sv, pen, radius):
    """Patch wholly on the pad: |COP - p| < quarter taxel (brief); the binned-parabola
    analysis bounds it by ~0.03 pitch per axis, so also < 0.15 mm (observed max 0.13 mm)."""
    a = contact_patch_radius(pen, radius, FLOOR)
    assume(2.0 * a < g.width_m)
    u = a + su * (g.length_m - 2 * a)
    v = a + sv * (g.width_m - 2 * a)
    r = read_pad(g, synthesise_pressures(g, u, v, 2.0, pen, radius))
    err = math.hypot(r.cop_m[0] - u, r.cop_m[1] - v)
    assert err < QUARTER_TAXEL
    assert err < 0.15e-3


@settings(max_examples=40, deadline=None)
@given(su=st.floats(0.0, 1.0), sv=st.floats(0.0, 1.0), pen=penetrations, radius=radii)
def test_cop_of_a_partly_off_pad_patch_is_the_on_pad_centroid(su, sv, pen, radius):
    """Centre at least a/2 inside every edge: the COP is within a quarter taxel of the centroid
    of the on-pad part of the ideal patch (it moves inward by up to a/8 per cut edge, which for
    large patches exceeds a quarter taxel, so the contact point itself is not the reference)."""
    g = DISTAL_PAD
    a = contact_patch_radius(pen, radius, FLOOR)
    assume(a < g.width_m)
    u = 0.5 * a + su * (g.length_m - a)
    v = 0.5 * a + sv * (g.width_m - a)
    ref = _ideal_centroid_on_pad(g, u, v, a)
    r = read_pad(g, synthesise_pressures(g, u, v, 2.0, pen, radius))
    assert math.hypot(r.cop_m[0] - ref[0], r.cop_m[1] - ref[1]) < QUARTER_TAXEL


def test_cop_shift_of_a_patch_cut_at_half_radius_is_a_eighth():
    """Analytic: the u-marginal of a Hertz patch is the parabola a^2 - x^2; cut at x = -a/2
    (centre a/2 inside the u = 0 edge, patch fitting across the pad) its centroid is at +a/8,
    more than a quarter taxel here. Tolerance 0.1 mm (taxel binning)."""
    g = DISTAL_PAD
    a = contact_patch_radius(1e-3, 0.04)  # 8.9 mm < width / 2 = 10.2 mm
    assert a / 8 > QUARTER_TAXEL
    r = read_pad(g, synthesise_pressures(g, a / 2, g.width_m / 2, 5.0, 1e-3, 0.04))
    assert r.cop_m[0] - a / 2 == pytest.approx(a / 8, abs=1e-4)
    assert r.cop_m[1] == pytest.approx(g.width_m / 2, abs=1e-12)


def test_patch_floor_rationale():
    """Reproduces the module docstring: sweeping a point contact over one taxel, the COP error
    is 0.27 pitch with a quarter-pitch floor (> a quarter taxel) and 0.013 pitch with the
    default 0.75-pitch floor (tolerance 0.005 pitch); the COP rate ripple is < 12 %."""
    g = DISTAL_PAD
    us = np.linspace(5 * PITCH, 6 * PITCH, 201)

    def cop_errors(floor):
        return np.array(
            [
                read_pad(g, synthesise_pressures(g, u, 0.0102, 1.0, 0.0, 0.04,
                                                 min_patch_radius_m=floor)).cop_m[0] - u
                for u in us
            ]
        )

    e_quarter = cop_errors(0.25 * PITCH)
    e_default = cop_errors(FLOOR)
    assert np.abs(e_quarter).max() / PITCH == pytest.approx(0.272, abs=0.005)
    assert np.abs(e_quarter).max() > QUARTER_TAXEL
    assert np.abs(e_default).max() / PITCH == pytest.approx(0.013, abs=0.005)
    assert np.abs(np.gradient(e_default, us)).max() < 0.12


@pytest.mark.parametrize(
    "pen, radius, rate_tol",
    [(1e-3, 0.04, 0.03), (1e-5, 0.04, 0.12)],  # a = 2.6 pitch; a = floor (0.75 pitch)
)
def test_cop_and_slip_track_a_sliding_contact(pen, radius, rate_tol):
    """Contact swept along u at 50 mm/s, sampled at 2 kHz: COP within a quarter taxel of the
    contact (observed < 0.05 mm), raw slip within rate_tol of the sweep speed at every sample
    after the first (taxel-binning ripple: 1.6 % / 11 % observed), its mean within 0.5 %, and
    the filtered slip settles to the speed within rate_tol."""
    g = DISTAL_PAD
    speed, dt = 0.05, 1.0 / 2000.0
    a = contact_patch_radius(pen, radius, FLOOR)
    t = np.arange(0.0, (g.length_m - 2 * a - 2e-3) / speed, dt)
    u_path = a + 1e-3 + speed * t
    slip = SlipFilter()
    buf = np.empty(g.shape)
    cop, raw, filt = [], [], []
    for u in u_path:
        reading = read_pad(g, synthesise_pressures(g, u, 0.0102, 4.0, pen, radius, out=buf))
        assert reading.in_contact
        r, f = slip.update(reading.cop_m[0], reading.in_contact)
        cop.append(reading.cop_m[0])
        raw.append(r)
        filt.append(f)
    cop, raw, filt = np.array(cop), np.array(raw), np.array(filt)
    assert np.abs(cop - u_path).max() < QUARTER_TAXEL
    assert raw[0] == 0.0  # contact onset
    np.testing.assert_allclose(raw[1:], speed, rtol=rate_tol)
    assert raw[1:].mean() == pytest.approx(speed, rel=0.005)
    np.testing.assert_allclose(filt[20:], speed, rtol=rate_tol)


# --------------------------------------------------------------------------- buffers, noise


def test_out_buffer_is_written_in_place():
    g = PROXIMAL_PAD
    buf = np.full(g.shape, -1.0)
    got = synthesise_pressures(g, 0.03, 0.01, 2.0, 3e-4, 0.03, out=buf)
    assert got is buf
    np.testing.assert_array_equal(buf, synthesise_pressures(g, 0.03, 0.01, 2.0, 3e-4, 0.03))
    with pytest.raises(ValueError, match="out"):
        synthesise_pressures(g, 0.03, 0.01, 2.0, 3e-4, 0.03, out=np.empty((13, 6)))
    with pytest.raises(ValueError, match="out"):
        synthesise_pressures(g, 0.03, 0.01, 2.0, 3e-4, 0.03, out=np.empty(g.shape, np.float32))


def test_sensor_noise_is_deterministic_and_has_the_stated_statistics():
    g = DISTAL_PAD
    noise = SensorNoise(std_pa=200.0)
    args = (g, 0.02, 0.01, 5.0, 5e-4, 0.04)
    a1 = synthesise_pressures(*args, noise=noise, rng=np.random.default_rng(7))
    a2 = synthesise_pressures(*args, noise=noise, rng=np.random.default_rng(7))
    a3 = synthesise_pressures(*args, noise=noise, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    assert np.all(a1 >= 0.0)
    # std on a loaded array (no clipping at 0): within 3 % over 1e5 samples
    big = np.full((100, 1000), 1e5)
    SensorNoise(std_pa=200.0).apply(big, np.random.default_rng(1))
    assert big.std() == pytest.approx(200.0, rel=0.03)
    assert big.mean() == pytest.approx(1e5, abs=5.0)
    # quantisation and saturation
    q = np.array([[0.0, 149.0, 151.0, 1e6, -3.0]])
    SensorNoise(quantisation_pa=100.0, full_scale_pa=5e5).apply(q, None)
    np.testing.assert_array_equal(q, [[0.0, 100.0, 200.0, 5e5, 0.0]])
    ideal = synthesise_pressures(*args, noise=SensorNoise())
    np.testing.assert_array_equal(ideal, synthesise_pressures(*args))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(std_pa=-1.0), "std_pa"),
        (dict(quantisation_pa=float("nan")), "quantisation_pa"),
        (dict(full_scale_pa=0.0), "full_scale_pa"),
    ],
)
def test_sensor_noise_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SensorNoise(**kwargs)


def test_noise_without_generator_is_rejected():
    with pytest.raises(ValueError, match="rng"):
        synthesise_pressures(DISTAL_PAD, 0.02, 0.01, 1.0, 1e-4, 0.04, noise=SensorNoise(1.0))


@pytest.mark.parametrize(
    "args, kwargs, field",
    [
        ((float("nan"), 0.01, 1.0, 1e-4, 0.04), {}, "u_m"),
        ((0.02, float("inf"), 1.0, 1e-4, 0.04), {}, "v_m"),
        ((0.02, 0.01, -1.0, 1e-4, 0.04), {}, "force_n"),
        ((0.02, 0.01, 1.0, -1e-4, 0.04), {}, "penetration_m"),
        ((0.02, 0.01, 1.0, 1e-4, 0.0), {}, "radius_m"),
        ((0.02, 0.01, 1.0, 1e-4, 0.04), {"min_patch_radius_m": 0.0}, "min_patch_radius_m"),
    ],
)
def test_synthesis_validation_names_the_field(args, kwargs, field):
    with pytest.raises(ValueError, match=field):
        synthesise_pressures(DISTAL_PAD, *args, **kwargs)
    with pytest.raises(ValueError, match="geometry"):
        synthesise_pressures((13, 6), 0.02, 0.01, 1.0, 1e-4, 0.04)  # type: ignore[arg-type]
