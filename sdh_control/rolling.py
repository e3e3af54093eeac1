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
sampling time, so the angle is too. The joints are read every tick, and the finger joints of
every tick since the newest frame's sampling time are kept; a pad's angle at a frame's sampling
time is this tick's less the pad's turn since the last kept tick at or before it (each pad
turns by 1, -1 or 0 per finger joint). Before 2026-12-24 the angle was the arrival tick's, which
read a finger's turn during the frame's age as a slide. A frame without a valid estimate, while
a finger's pad still touches (its COP slip goes on), steps that finger's rolling blind: its
angle moved on by the joints, with the last contact radius.
"""

from __future__ import annotations

import math
from collections import deque

from sdh_control.estimation import ObjectEstimate
from sdh_control.measurement import Measurement
from sdh_control.model import PAD_FRAMES, HandModel, PadPoint
from sdh_control.tactile import slip_step
from sdh_control.validation import require_type

__all__ = ["sliding_slip", "pad_turn", "RollingSlip"]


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


def pad_turn(turn: tuple[float, ...], q_from: tuple[float, ...], q_to: tuple[float, ...]) -> float:
    """How far a pad's normal turned in the (x, z) plane between two finger-joint states [rad]:
    ``sum_j turn_j (q_to,j - q_from,j)``, ``turn`` the pad's turn per finger joint (1, -1 or 0:
    every joint turns about y, so the angle is linear in the joints)."""
    return sum(r * (b - a) for r, a, b in zip(turn, q_from, q_to))


class _RollFilter:
    """One finger's rolling coordinate and its low-passed rate (reset when its contact pad
    changes or the grasp is lost: the first sample after only stores). With pad frames it also
    keeps the finger joints of its last step's sampling time (``q``)."""

    __slots__ = ("pad", "angle", "coord", "raw", "filt", "q", "rho")

    def __init__(self) -> None:
        self.reset(None)

    def reset(self, pad: str | None) -> None:
        self.pad = pad
        self.angle = math.nan
        self.coord = 0.0
        self.raw = 0.0
        self.filt = 0.0
        self.q: tuple[float, ...] | None = None
        self.rho = math.nan

    def step(self, pad: str, angle: float, rho: float, inv_dt: float, alpha: float,
             q: tuple[float, ...] | None = None) -> None:
        if pad != self.pad or self.angle != self.angle:
            self.reset(pad)
            self.angle, self.q, self.rho = angle, q, rho
            return
        d = angle - self.angle
        d -= 2.0 * math.pi * round(d / (2.0 * math.pi))  # the turn since the last step, in (-pi, pi]
        self.angle, self.q, self.rho = angle, q, rho
        prev = self.coord
        self.coord = prev + rho * d
        self.raw, self.filt = slip_step(prev, self.coord, inv_dt, self.filt, alpha)

    def step_blind(self, pad: str, q: tuple[float, ...], turn: tuple[float, ...], inv_dt: float, alpha: float) -> None:
        """A frame without a valid estimate while this finger's pad still touches (its COP slip
        goes on): a step whose angle is the last one moved on by the pad's turn since (``turn``,
        per finger joint, from the joints ``q``), with the last contact radius."""
        if pad != self.pad or self.q is None or self.angle != self.angle:
            self.reset(None)
            return
        self.step(pad, self.angle + pad_turn(turn, self.q, q), self.rho, inv_dt, alpha, q)


class RollingSlip:
    """Eq. RS1 applied every tick to the pad slip estimator's output.

    Parameters
    ----------
    model: the hand model. Read once: the sign between each pad's ``u`` axis and its contact
        tangent, and each pad's turn per finger joint (the angular rate of its normal in the
        (x, z) plane per joint rate, the y row of its frame's angular Jacobian negated: 1, -1
        or 0, the same at every ``q``, every joint turns about y).
    """

    __slots__ = ("_sign", "_turn", "_fi", "_fingers", "_history")

    def __init__(self, model: HandModel) -> None:
        require_type(model, HandModel, "model")
        self._sign = {pad: model.pad_tangent_sign(pad) for pad in PAD_FRAMES}
        self._fi = model.finger_idx
        self._turn: dict[str, tuple[float, ...]] = {}
        for a, b in zip(PAD_FRAMES[0::2], PAD_FRAMES[1::2]):  # each finger's two pads
            jac = model.contact_frame_data((PadPoint(a, 0.0), PadPoint(b, 0.0)))[3]
            for pad, row in ((a, jac[0, 4]), (b, jac[1, 4])):
                self._turn[pad] = tuple(-float(row[j]) for j in self._fi)
        self._fingers = (_RollFilter(), _RollFilter())
        # (time, finger angles) of every tick since the newest frame's sampling time, with pad
        # frames only (at most 8192 ticks: a stalled sensor)
        self._history: deque[tuple[float, tuple[float, ...]]] = deque(maxlen=8192)

    def reset(self) -> None:
        """Forget the rolling (a new grasp, or no valid estimate); the joints' history is kept."""
        for f in self._fingers:
            f.reset(None)

    def _sampled(self, sample_time_s: float) -> tuple[float, ...] | None:
        """The finger angles of the last kept tick at or before ``sample_time_s`` (None if no
        kept tick is that old), the ticks before it forgotten (sampling times only increase)."""
        h = self._history
        while len(h) > 1 and h[1][0] <= sample_time_s:
            h.popleft()
        return h[0][1] if h and h[0][0] <= sample_time_s else None

    def _angle_then(self, pad: str, angle_now: float, q_now: tuple[float, ...], q_then: tuple[float, ...]) -> float:
        """The pad normal's angle at the sampled tick: this tick's less the pad's turn since."""
        return angle_now - pad_turn(self._turn[pad], q_then, q_now)

    def update(
        self, est: ObjectEstimate, raw: tuple[float, float], filt: tuple[float, float],
        stepped: bool, inv_dt: float, alpha: float, meas: Measurement | None = None,
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """The sliding slip (raw, filtered) [m/s] per finger for this tick's estimate and COP
        slip. ``stepped``: the slip estimator took a new step this tick (with frames: a new
        frame came), over the interval ``1 / inv_dt`` [s] with low-pass factor ``alpha``;
        otherwise the rolling rates are held as the COP slip is. ``meas``: this tick's
        measurement; with pad frames (its ``pad_time_s``) the pads' angles are taken at the
        frame's sampling time, from the joints of the last tick at or before it (a finger whose
        sampled tick is no longer kept starts its rolling anew). None: the pads are read every
        tick. Without a valid estimate (or a contact radius that is not positive) the COP slip
        is returned unchanged."""
        framed = meas is not None and meas.pad_time_s is not None
        if framed:  # every tick, valid estimate or not: the joints at each frame's sampling time
            q_now = tuple(meas.q[self._fi].tolist())
            if self._history and meas.time_s < self._history[-1][0]:
                self._history.clear()  # a clock that started again (a new pick): no older ticks
            self._history.append((meas.time_s, q_now))
        kin = est.kinematics
        rh = None
        if est.valid and kin is not None:
            cx, _, cz = kin.object_position.tolist()  # plain floats: a tick's few scalar operations
            (p1x, _, p1z), (p2x, _, p2z) = kin.points.tolist()
            (n1x, n1z), (n2x, n2z) = kin.rotations[:, ::2, 0].tolist()  # the inward normals (x, z)
            rh = ((cx - p1x) * n1x + (cz - p1z) * n1z, (cx - p2x) * n2x + (cz - p2z) * n2z)
            if not (0.0 < rh[0] < math.inf and 0.0 < rh[1] < math.inf):
                rh = None
        q_then = self._sampled(meas.pad_time_s) if framed and stepped else None
        if rh is None:  # no grasp to roll on this tick
            if not framed:
                self.reset()
            elif stepped:  # a finger whose pad still touches keeps its rolling (its COP slip goes on)
                for f, contact in zip(self._fingers, est.contacts):
                    if contact is None or q_then is None:
                        f.reset(None)
                    else:
                        f.step_blind(contact.pad, q_then, self._turn[contact.pad], inv_dt, alpha)
            return raw, filt
        pad1, pad2 = est.contacts[0].pad, est.contacts[1].pad
        f1, f2 = self._fingers
        if stepped:
            a1, a2 = math.atan2(n1z, n1x), math.atan2(n2z, n2x)
            if framed and q_then is None:  # no angles of that time: the next frame starts anew
                self.reset()
            elif framed:
                f1.step(pad1, self._angle_then(pad1, a1, q_now, q_then), rh[0], inv_dt, alpha, q_then)
                f2.step(pad2, self._angle_then(pad2, a2, q_now, q_then), rh[1], inv_dt, alpha, q_then)
            else:
                f1.step(pad1, a1, rh[0], inv_dt, alpha)
                f2.step(pad2, a2, rh[1], inv_dt, alpha)
        sg = (self._sign[pad1], self._sign[pad2])
        return (sliding_slip(raw, (f1.raw, f2.raw), rh, sg), sliding_slip(filt, (f1.filt, f2.filt), rh, sg))
