"""The sensors' one synthesis call per tick (sim.physics.pad_kernel.pads_frames_into) against
its reference forms: pad by pad with the public single-patch kernel, and the taxel integrals
against the form before the chord ends were shared (bit for bit: the outputs are
fingerprinted)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from sdh_control.model import PAD_FRAMES
from sdh_control.tactile import read_pad
from sim.physics.pad_kernel import GL_NODES, GL_WEIGHTS, patch_into, patch_radius, taxel_integrals_into
from sim.physics.pad_synthesis import MIN_PATCH_RADIUS_PITCHES, contact_patch_radius
from sim.physics.sensors import PAD_GEOMETRY, TrueContact, _PadFrames

GEOMETRY = tuple(PAD_GEOMETRY[p] for p in PAD_FRAMES)


@numba.njit(cache=False, error_model="numpy")
def _integrals_reference(out, u_edges, v_edges, pitch, u, v, a, nodes, weights):
    """taxel_integrals_into as it was before round 6: the chord primitive at every column edge."""
    n_rows, n_cols = out.shape
    out[:, :] = 0.0
    lo, hi = max(u - a, 0.0), min(u + a, u_edges[n_rows])
    if not hi > lo or v - a >= v_edges[n_cols] or v + a <= 0.0:
        return 0.0
    a2 = a * a
    n_e = n_cols + 1
    dv = np.empty(n_e)
    breaks = np.empty(n_rows + 1 + 2 + 2 * n_e)
    nb = 0
    for i in range(n_rows + 1):
        b = u_edges[i]
        if lo <= b <= hi:
            breaks[nb] = b
            nb += 1
    breaks[nb], breaks[nb + 1] = lo, hi
    nb += 2
    for j in range(n_e):
        d = v_edges[j] - v
        dv[j] = d
        if d * d < a2:
            du = math.sqrt(a2 - d * d)
            for b in (u - du, u + du):
                if lo <= b <= hi:
                    breaks[nb] = b
                    nb += 1
    br = np.sort(breaks[:nb])
    prim = np.empty(n_e)
    total = 0.0
    for k in range(nb - 1):
        half = 0.5 * (br[k + 1] - br[k])
        if not half > 1e-12 * a:
            continue
        mid = br[k] + half
        row = min(int(mid * (1.0 / pitch)), n_rows - 1)
        for g in range(nodes.shape[0]):
            x = mid + half * nodes[g] - u
            w2 = max(a2 - x * x, 0.0)
            w = math.sqrt(w2)
            for j in range(n_e):
                t = min(max(dv[j], -w), w)
                s = w2 - t * t
                s = math.sqrt(s) if s > 0.0 else 0.0
                prim[j] = w2 * math.atan2(t, s) + t * s
            hw = 0.5 * half * weights[g]
            for j in range(n_cols):
                val = hw * (prim[j + 1] - prim[j])
                out[row, j] += val
                total += val
    return total


def test_taxel_integrals_bit_identical_to_the_reference_form():
    """Sharing the chord's end values changes no bit: 3000 random patches on both pads, partly
    off the pad, from a point-size floor to wider than the pad."""
    rng = np.random.default_rng(6)
    for _ in range(3000):
        g = GEOMETRY[int(rng.integers(0, 2))]
        u = rng.uniform(-0.005, g.length_m + 0.005)
        v = rng.uniform(-0.005, g.width_m + 0.005)
        a = rng.choice([rng.uniform(0.5 * g.pitch_m, 3 * g.pitch_m), rng.uniform(1e-4, 0.03)])
        new, ref = np.empty(g.shape), np.empty(g.shape)
        t_new = taxel_integrals_into(new, g.u_edges_m, g.v_edges_m, g.pitch_m, u, v, a, GL_NODES, GL_WEIGHTS)
        t_ref = _integrals_reference(ref, g.u_edges_m, g.v_edges_m, g.pitch_m, u, v, a, GL_NODES, GL_WEIGHTS)
        assert t_new == t_ref
        assert new.tobytes() == ref.tobytes()


def _contact(pad, u, v, force, pen, radius):
    return TrueContact(pad.replace("_pad", "_link"), pad, u, v, force, pen, 1, -1, radius,
                       (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("seed", range(5))
def test_all_pads_in_one_call_equal_pad_by_pad(seed):
    """Each pad's frame is the sum, in contact order, of its contacts' patches and its reading
    read_pad's (exactly); untouched pads are zero; off-face contacts are ignored; more contacts
    than the table holds grow it."""
    rng = np.random.default_rng(seed)
    contacts = []
    for _ in range(int(rng.integers(0, 12))):
        pad = PAD_FRAMES[int(rng.integers(0, 4))]
        g = PAD_GEOMETRY[pad]
        contacts.append(_contact(pad, rng.uniform(0, g.length_m), rng.uniform(0, g.width_m), rng.uniform(0.1, 5.0),
                                 rng.choice([0.0, rng.uniform(1e-6, 2e-3)]), rng.choice([0.0, rng.uniform(0.01, 0.05)])))
    contacts.append(contacts[0]._replace(pad=None) if contacts else _contact(PAD_FRAMES[0], 0.01, 0.01, 1.0, 1e-3, 0.04)
                    ._replace(pad=None))
    frames = _PadFrames(GEOMETRY, capacity=2)
    readings = frames.synthesise(contacts, {p: i for i, p in enumerate(PAD_FRAMES)})
    for i, pad in enumerate(PAD_FRAMES):
        g = PAD_GEOMETRY[pad]
        expected, scratch = np.zeros(g.shape), np.empty(g.shape)
        mine = [c for c in contacts if c.pad == pad]
        for c in mine:
            a = contact_patch_radius(max(c.penetration_m, 1e-9), c.radius_m if c.radius_m > 0 else g.pitch_m,
                                     MIN_PATCH_RADIUS_PITCHES * g.pitch_m)
            patch_into(scratch, g.u_edges_m, g.v_edges_m, g.pitch_m, g.taxel_area_m2, c.u_m, c.v_m,
                       c.normal_force_n, a, GL_NODES, GL_WEIGHTS)
            expected += scratch
        assert frames.frames[i].tobytes() == expected.tobytes()
        ref = read_pad(g, expected)
        assert tuple(readings[i].tolist()) == (ref.force_n, *ref.cop_m, float(len(mine)))
        if mine:
            assert readings[i, 0] == pytest.approx(sum(c.normal_force_n for c in mine), rel=1e-12)


def test_patch_radius_compiled_is_the_public_one():
    """The sensors' compiled patch radius is contact_patch_radius' (sqrt(2 R d - d^2), capped
    at R, floored)."""
    for d, r, floor in ((1e-3, 0.04, 0.0), (0.05, 0.04, 0.0), (1e-9, 0.04, 2.55e-3), (0.0, 0.02, 0.0)):
        a = patch_radius(d, r, floor)
        assert a == contact_patch_radius(d, r, floor)
        assert a == pytest.approx(max(math.sqrt(2 * r * min(d, r) - min(d, r) ** 2), floor), rel=1e-15)
