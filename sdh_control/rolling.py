"""The sliding slip: the pads' COP slip with the motion of rolling taken out (eq. RS1).

A pad's COP moves for two reasons. The item slides along the pad (the slip the grip force
must stop), or the pad rolls on the item without any sliding: when a finger turns while it
holds a round item, the point of contact moves along the pad by the item's radius times the
turn. The fingers turn whenever the grip force changes (a soft item is squeezed thinner, the
pads tilt) and whenever the computed torque moves the item, so the thesis' slip
``eta = d COP / dt`` reads rolling as sliding (measured on the 0.05 kg ball in the load phase:
a COP rate of 15.5 mm/s on both pads while the pads turned at 0.30 rad/s about a 50 mm ball,
i.e. 14.7 mm/s of rolling, and the probe raised the reference from 2.45 to 4.4 N on it).

Eq. RS1, planar, for an item that is locally a sphere of radius ``rho_i`` at contact ``i``
(the estimator's sphere, :func:`sdh_control.estimation.sphere_centre`) between two flat pads.
With ``t_i`` the contact tangent (the inward normal ``n_i`` turned by +90 degrees in the
(x, z) plane), ``Omega_i`` the pad's angular rate in that plane and ``omega`` the item's own
spin, the contact point moves, without sliding, along ``t_i`` at ``rho_i (omega - Omega_i)``.
With ``s_i = +-1`` the sign between the pad's ``u`` axis and ``t_i``, the COP rate measured
along ``u`` gives ``a_i = s_i eta_i + rho_i Omega_i``, which equals ``rho_i omega`` when
neither pad slides. The spin is not measured (a ball spinning between still pads moves both
COPs without sliding), so it is removed by least squares over the two contacts:

    sigma = a - rho (rho . a) / (rho . rho),     eta_i,s = s_i sigma_i

``eta_s`` is the sliding slip along each pad's ``u`` axis: zero for any rolling of the item
between the pads (pad turns and item spin), the COP rate itself where the pads do not turn
and the item does not spin, and a slide on one pad only shows as half of it on each, so the
seeking's sum ``|eta_1| + |eta_2|`` still sees all of it. A slide of the item along both
pads in the same world direction is kept whole. Not in the thesis.

The rolling rate ``rho_i Omega_i`` goes through the same first-order low-pass as the COP rate
(:func:`sdh_control.tactile.slip_step`, over the same intervals: every tick, or each new pad
frame), as the increment of a rolling coordinate ``Lambda_i = sum rho_i Delta(angle of n_i)``,
so that the two are subtracted as equals. With pad frames the COP is the one at the frame's
sampling time, so the angle is too: the joints are read every tick, and the pads' angles of
the ticks since are kept until a frame sampled at or after them arrives (the angle of the last
tick at or before the frame's sampling time; the tick the frame arrives before 2026-12-24,
which read a finger's turn during the frame's age as a slide).
"""

from __future__ import annotations

import math
from collections import deque

from sdh_control.estimation import ObjectEstimate
from sdh_control.model import PAD_FRAMES, HandModel
from sdh_control.tactile import slip_step
from sdh_control.validation import require_type

__all__ = ["sliding_slip", "RollingSlip"]


def sliding_slip(
    eta: tuple[float, float], roll_rate: tuple[float, float], rho: tuple[float, float], sign: tuple[float, float]
) -> tuple[float, float]:
    """Eq. RS1: the sliding slip of the two fingers [m/s] from their COP slip ``eta`` along the
    pads' ``u`` axes [m/s], their rolling rates ``rho_i Omega_i`` [m/s], the contact radii
    ``rho`` [m] (positive) and the signs ``s_i`` between ``u`` and the contact tangent."""
    a1 = sign[0] * eta[0] + roll_rate[0]
    a2 = sign[1] * eta[1] + roll_rate[1]
    k = (rho[0] * a1 + rho[1] * a2) / (rho[0] * rho[0] + rho[1] * rho[1])
    return sign[0] * (a1 - rho[0] * k), sign[1] * (a2 - rho[1] * k)


class _RollFilter:
    """One finger's rolling coordinate and its low-passed rate (reset when its contact pad
    changes or the grasp is lost: the first sample after only stores)."""

    __slots__ = ("pad", "angle", "coord", "raw", "filt")

    def __init__(self) -> None:
        self.reset(None)

    def reset(self, pad: str | None) -> None:
        self.pad = pad
        self.angle = math.nan
        self.coord = 0.0
        self.raw = 0.0
        self.filt = 0.0

    def step(self, pad: str, angle: float, rho: float, inv_dt: float, alpha: float) -> None:
        if pad != self.pad or self.angle != self.angle:
            self.reset(pad)
            self.angle = angle
            return
        d = angle - self.angle
        d -= 2.0 * math.pi * round(d / (2.0 * math.pi))  # the turn since the last step, in (-pi, pi]
        self.angle = angle
        prev = self.coord
        self.coord = prev + rho * d
        self.raw, self.filt = slip_step(prev, self.coord, inv_dt, self.filt, alpha)


class RollingSlip:
    """Eq. RS1 applied every tick to the pad slip estimator's output.

    Parameters
    ----------
    model: the hand model (the sign between each pad's ``u`` axis and its contact tangent is
        read from its frames once; the planar joints do not change it).
    """

    __slots__ = ("_sign", "_fingers", "_history")

    def __init__(self, model: HandModel) -> None:
        require_type(model, HandModel, "model")
        self._sign = {pad: model.pad_tangent_sign(pad) for pad in PAD_FRAMES}
        self._fingers = (_RollFilter(), _RollFilter())
        # (time, pad, angle, pad, angle) of the ticks since the newest frame (at most 8192: a stalled sensor)
        self._history: deque[tuple[float, str, float, str, float]] = deque(maxlen=8192)

    def reset(self) -> None:
        """Forget the rolling history (a new grasp, or no valid estimate)."""
        for f in self._fingers:
            f.reset(None)
        self._history.clear()

    def _sampled(self, sample_time_s: float) -> tuple[float, str, float, str, float]:
        """The kept tick at or before ``sample_time_s`` (the oldest kept one if none is), and
        the ticks before it forgotten (the frames' sampling times only increase)."""
        h = self._history
        while len(h) > 1 and h[1][0] <= sample_time_s:
            h.popleft()
        return h[0]

    def update(
        self, est: ObjectEstimate, raw: tuple[float, float], filt: tuple[float, float],
        stepped: bool, inv_dt: float, alpha: float, time_s: float = 0.0, sample_time_s: float | None = None,
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """The sliding slip (raw, filtered) [m/s] per finger for this tick's estimate and COP
        slip. ``stepped``: the slip estimator took a new step this tick (with frames: a new
        frame came), over the interval ``1 / inv_dt`` [s] with low-pass factor ``alpha``;
        otherwise the rolling rates are held as the COP slip is. ``time_s`` [s]: this tick's
        time; ``sample_time_s`` [s]: the pad frame's sampling time (None: the pads are read
        every tick, at this tick), where the pads' angles are taken. Without a valid estimate
        (or a contact radius that is not positive) the COP slip is returned unchanged."""
        kin = est.kinematics
        if not est.valid or kin is None:
            self.reset()
            return raw, filt
        cx, _, cz = kin.object_position.tolist()  # plain floats: a tick's few scalar operations
        (p1x, _, p1z), (p2x, _, p2z) = kin.points.tolist()
        (n1x, n1z), (n2x, n2z) = kin.rotations[:, ::2, 0].tolist()  # the inward normals (x, z)
        rh = ((cx - p1x) * n1x + (cz - p1z) * n1z, (cx - p2x) * n2x + (cz - p2z) * n2z)
        if not (0.0 < rh[0] < math.inf and 0.0 < rh[1] < math.inf):
            self.reset()
            return raw, filt
        pad1, pad2 = est.contacts[0].pad, est.contacts[1].pad
        f1, f2 = self._fingers
        a1, a2 = math.atan2(n1z, n1x), math.atan2(n2z, n2x)
        if sample_time_s is not None:  # the angles of the frame's sampling time
            self._history.append((time_s, pad1, a1, pad2, a2))
            if stepped:
                _, pad1, a1, pad2, a2 = self._sampled(sample_time_s)
        if stepped:
            f1.step(pad1, a1, rh[0], inv_dt, alpha)
            f2.step(pad2, a2, rh[1], inv_dt, alpha)
        pad1, pad2 = est.contacts[0].pad, est.contacts[1].pad
        sg = (self._sign[pad1], self._sign[pad2])
        return (sliding_slip(raw, (f1.raw, f2.raw), rh, sg), sliding_slip(filt, (f1.filt, f2.filt), rh, sg))
