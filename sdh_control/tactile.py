"""Tactile pads: taxel geometry, force and centre of pressure (COP), filtered COP slip.

Thesis sections 2-3 (capacitive arrays, COP-based slip) and 6-2 (first-order low-pass on the
raw slip, 250 Hz cut-off from its power spectral density). Pads of the Weiss DSA 9205 family on
the SDH: distal 13 x 6 taxels, proximal 14 x 6, pitch 3.4 mm; the cells measure normal pressure.

Pad frame (docs/conventions.md): origin at the corner of taxel (0, 0) on the pad's inner face,
x = inward pad normal, y = along the phalanx towards the tip, z = x cross y. A point on the face
has pad coordinates ``(0, u, v)``. Taxel ``(i, j)`` (row ``i`` along the phalanx, column ``j``
across it) covers ``u in [i p, (i + 1) p]``, ``v in [j p, (j + 1) p]``, centre
``((i + 0.5) p, (j + 0.5) p)``. Choice: ``v`` is measured from the grid corner as the
conventions say (not centred across the pad), so ``v`` lies in ``[0, width_m]`` and the pad's
centre line (the plane of the planar model) is ``v = width_m / 2`` (``PadGeometry.centre_m``).

This module is what a real SDH driver would also feed: it only sees a ``(rows, cols)`` array of
taxel pressures [Pa]. Everything here runs every control step (1-2 kHz): the geometry arrays are
computed once, ``read_pad`` uses row/column sums (the grid is a tensor product), and
``slip_step`` is plain Python float arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sdh_control.validation import (require_bool, require_finite, require_finite_array, require_finite_pair,
                                    require_nonnegative, require_positive, require_type)

__all__ = ["TAXEL_PITCH_M", "DEFAULT_CONTACT_THRESHOLD_N", "PadGeometry", "DISTAL_PAD", "PROXIMAL_PAD", "PadReading",
           "read_pad", "SlipFilterParams", "SlipState", "SlipFilter", "slip_step", "low_pass_alpha"]

TAXEL_PITCH_M: float = 3.4e-3
"""Taxel pitch of the SDH's DSA 9205 pads [m] (sdh-facts.md)."""

DEFAULT_CONTACT_THRESHOLD_N: float = 0.05
"""Default contact threshold on a pad's total normal force [N]. 0.05 N is about 4.3 kPa on a
single 3.4 mm taxel: well above float noise and a sensor's zero offset, and about 2 % of the
nominal item's static minimum grip force (2.45 N), so contact is flagged early in the close
phase. The real sensor's sensitivity is *unverified* here."""



def _frozen_array(values: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class PadGeometry:
    """Rectangular taxel grid on a phalanx's inner face.

    Parameters
    ----------
    name : str
        Label, e.g. ``"distal"``.
    rows : int
        Taxels along the phalanx (pad ``u``, pad frame ``y``).
    cols : int
        Taxels across the phalanx (pad ``v``, pad frame ``z``).
    pitch_m : float
        Taxel pitch [m]; taxels are squares of side ``pitch_m`` with no gap.

    The coordinate arrays (read-only) are computed once in ``__post_init__``.
    """

    name: str
    rows: int
    cols: int
    pitch_m: float = TAXEL_PITCH_M
    _u_edges: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _v_edges: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _u_centres: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _v_centres: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _centres: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        for fname in ("rows", "cols"):
            val = getattr(self, fname)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
                raise ValueError(f"{fname} must be a positive integer, got {val!r}")
            object.__setattr__(self, fname, int(val))
        object.__setattr__(self, "pitch_m", require_positive(self.pitch_m, "pitch_m"))
        p = self.pitch_m
        u_c = (np.arange(self.rows) + 0.5) * p
        v_c = (np.arange(self.cols) + 0.5) * p
        centres = np.empty((self.rows, self.cols, 2))
        centres[:, :, 0] = u_c[:, None]
        centres[:, :, 1] = v_c[None, :]
        object.__setattr__(self, "_u_edges", _frozen_array(np.arange(self.rows + 1) * p))
        object.__setattr__(self, "_v_edges", _frozen_array(np.arange(self.cols + 1) * p))
        object.__setattr__(self, "_u_centres", _frozen_array(u_c))
        object.__setattr__(self, "_v_centres", _frozen_array(v_c))
        object.__setattr__(self, "_centres", _frozen_array(centres))

    @classmethod
    def distal(cls) -> PadGeometry:
        """The SDH distal pad: 13 x 6 taxels, 3.4 mm pitch (44.2 x 20.4 mm)."""
        return DISTAL_PAD

    @classmethod
    def proximal(cls) -> PadGeometry:
        """The SDH proximal pad: 14 x 6 taxels, 3.4 mm pitch (47.6 x 20.4 mm)."""
        return PROXIMAL_PAD

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``: the shape of a pressure array."""
        return (self.rows, self.cols)

    @property
    def n_taxels(self) -> int:
        """Number of taxels."""
        return self.rows * self.cols

    @property
    def taxel_area_m2(self) -> float:
        """Area of one taxel [m^2]."""
        return self.pitch_m * self.pitch_m

    @property
    def length_m(self) -> float:
        """Active length along the phalanx (u) [m]."""
        return self.rows * self.pitch_m

    @property
    def width_m(self) -> float:
        """Active width across the phalanx (v) [m]."""
        return self.cols * self.pitch_m

    @property
    def centre_m(self) -> tuple[float, float]:
        """Centre of the active area ``(u, v)`` [m]; ``v`` of the planar model's contact line."""
        return (0.5 * self.length_m, 0.5 * self.width_m)

    @property
    def u_edges_m(self) -> NDArray[np.float64]:
        """(rows + 1,) taxel boundaries along the phalanx [m], from 0 to ``length_m``."""
        return self._u_edges

    @property
    def v_edges_m(self) -> NDArray[np.float64]:
        """(cols + 1,) taxel boundaries across the phalanx [m], from 0 to ``width_m``."""
        return self._v_edges

    @property
    def taxel_u_m(self) -> NDArray[np.float64]:
        """(rows,) taxel centre ``u = (i + 0.5) pitch`` [m]."""
        return self._u_centres

    @property
    def taxel_v_m(self) -> NDArray[np.float64]:
        """(cols,) taxel centre ``v = (j + 0.5) pitch`` [m]."""
        return self._v_centres

    @property
    def taxel_centres_m(self) -> NDArray[np.float64]:
        """(rows, cols, 2) taxel centres ``(u, v)`` in the pad frame [m]."""
        return self._centres

    def contains(self, u_m: float, v_m: float) -> bool:
        """Whether the pad point ``(u, v)`` [m] lies on the active area (edges included)."""
        return 0.0 <= u_m <= self.length_m and 0.0 <= v_m <= self.width_m


DISTAL_PAD: PadGeometry = PadGeometry("distal", 13, 6)
"""SDH distal pad (13 x 6 taxels, 3.4 mm pitch)."""

PROXIMAL_PAD: PadGeometry = PadGeometry("proximal", 14, 6)
"""SDH proximal pad (14 x 6 taxels, 3.4 mm pitch)."""


@dataclass(frozen=True)
class PadReading:
    """What a pad reports in one frame.

    Attributes
    ----------
    force_n : float
        Total normal force ``sum(p * taxel_area)`` [N], >= 0.
    cop_m : tuple[float, float]
        Centre of pressure ``(u, v)`` in the pad frame [m]; never NaN. It is the force-weighted
        mean of the taxel centres whenever any taxel is loaded (also below the contact
        threshold) and ``(0.0, 0.0)`` when the pad is entirely unloaded: use ``in_contact``.
    in_contact : bool
        ``force_n > threshold``.
    """

    force_n: float
    cop_m: tuple[float, float]
    in_contact: bool

    def __post_init__(self) -> None:
        # built for every pad every tick: the checks are plain-float ones, no generator
        if not (type(self.force_n) is float and self.force_n >= 0.0 and self.force_n != math.inf):
            require_nonnegative(self.force_n, "force_n")
        cop = self.cop_m
        if not (type(cop) is tuple and len(cop) == 2 and type(cop[0]) is float and type(cop[1]) is float
                and math.isfinite(cop[0]) and math.isfinite(cop[1])):
            require_finite_pair(cop, "cop_m")
        if not isinstance(self.in_contact, (bool, np.bool_)):
            raise ValueError(f"in_contact must be a bool, got {self.in_contact!r}")

@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pressure_moments(p: np.ndarray, u_centres: np.ndarray, v_centres: np.ndarray) -> tuple[float, float, float]:
    """Sum of the pressures, negative ones counted as zero [Pa], and its first moments about
    the pad frame's axes [Pa m] (compiled: a frame is read every control tick). NaN or inf
    anywhere makes the sum non-finite."""
    total = 0.0
    su = 0.0
    sv = 0.0
    bad = 0.0
    for i in range(p.shape[0]):
        for j in range(p.shape[1]):
            x = p[i, j]
            if not math.isfinite(x):
                bad += x
            elif x > 0.0:
                total += x
                su += x * u_centres[i]
                sv += x * v_centres[j]
    return total + bad, su, sv


@numba.njit(cache=True, nogil=True, error_model="numpy")
def pad_reading_values(
    p: np.ndarray, u_centres: np.ndarray, v_centres: np.ndarray, taxel_area_m2: float
) -> tuple[float, float, float]:
    """Pad force and centre of pressure (thesis 2-3, 6-2): total normal force [N] (non-finite
    when any pressure is) and centre of pressure (u, v)
    [m] of one frame of taxel pressures ``p`` [Pa]: the arithmetic of :func:`read_pad`
    without its checks (compiled, callable from other kernels)."""
    total, su, sv = _pressure_moments(p, u_centres, v_centres)
    if total > 0.0 and math.isfinite(total):
        return total * taxel_area_m2, su / total, sv / total
    return total * taxel_area_m2, 0.0, 0.0


def read_pad(
    geometry: PadGeometry,
    pressures_pa: ArrayLike,
    threshold_n: float = DEFAULT_CONTACT_THRESHOLD_N,
) -> PadReading:
    """Total normal force, COP and contact flag from one frame of taxel pressures.

    Parameters
    ----------
    geometry : PadGeometry
        The pad.
    pressures_pa : array_like, shape (rows, cols)
        Mean normal pressure on each taxel [Pa]. Negative values (sensor noise; a capacitive
        cell cannot pull) are treated as zero.
    threshold_n : float
        Contact threshold on the total force [N] (default ``DEFAULT_CONTACT_THRESHOLD_N``).

    Returns
    -------
    PadReading
        ``force_n = sum(p) * taxel_area``; ``cop_m`` = force-weighted mean of the taxel centres.

    Raises
    ------
    ValueError
        Wrong shape, NaN/inf pressures, or a threshold that is not positive and finite.
    """
    require_type(geometry, PadGeometry, "geometry")
    require_positive(threshold_n, "threshold_n")
    if type(pressures_pa) is not np.ndarray:  # strings and objects are no pressures
        require_finite_array(pressures_pa, "pressures_pa")
    p = np.asarray(pressures_pa, dtype=np.float64)
    if p.shape != (geometry.rows, geometry.cols):
        raise ValueError(
            f"pressures_pa must have shape {(geometry.rows, geometry.cols)}, got {p.shape}"
        )
    force, cop_u, cop_v = pad_reading_values(p, geometry._u_centres, geometry._v_centres, geometry.taxel_area_m2)
    if not math.isfinite(force):
        raise ValueError("pressures_pa must be finite (found NaN or inf)")
    return PadReading(force, (cop_u, cop_v), force > threshold_n)


@dataclass(frozen=True)
class SlipFilterParams:
    """First-order low-pass on the raw COP slip.

    Attributes
    ----------
    cutoff_hz : float
        Cut-off frequency ``f_c`` [Hz] (thesis: 250 Hz).
    rate_hz : float
        Sensor (sample) rate [Hz]; ``f_c`` must be below its Nyquist frequency ``rate_hz / 2``.
    """

    cutoff_hz: float = 250.0
    rate_hz: float = 2000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "cutoff_hz", require_positive(self.cutoff_hz, "cutoff_hz"))
        object.__setattr__(self, "rate_hz", require_positive(self.rate_hz, "rate_hz"))
        if not self.cutoff_hz < 0.5 * self.rate_hz:
            raise ValueError(
                f"cutoff_hz must be below the Nyquist frequency {0.5 * self.rate_hz!r} Hz, "
                f"got {self.cutoff_hz!r}"
            )

    @property
    def dt_s(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.rate_hz

    @property
    def time_constant_s(self) -> float:
        """``tau = 1 / (2 pi f_c)`` [s]."""
        return 1.0 / (2.0 * math.pi * self.cutoff_hz)

    @property
    def alpha(self) -> float:
        """Smoothing factor at the sample period: :func:`low_pass_alpha`."""
        return low_pass_alpha(self.cutoff_hz, self.dt_s)


def low_pass_alpha(cutoff_hz: float, dt_s: float) -> float:
    """The first-order low-pass's factor over a step of ``dt_s`` [s], ``alpha = 1 - exp(-2 pi f_c
    dt)`` (the exact zero-order-hold discretisation), for :func:`slip_step`: at the control rate
    (:attr:`SlipFilterParams.alpha`) and per pad-frame interval (``pad_frames``)."""
    return -math.expm1(-2.0 * math.pi * cutoff_hz * dt_s)


def slip_step(prev_cop: float, cop: float, inv_dt: float, filtered: float, alpha: float) -> tuple[float, float]:
    """The slip law (thesis 2-3, 6-2): ``eta = (c_k - c_{k-1}) inv_dt`` and its low-pass ``y_k =
    y_{k-1} + alpha (eta - y_{k-1})``, ``alpha = 1 - exp(-2 pi f_c dt)``; returns ``(eta, y_k)``.
    Run at the control rate (:class:`SlipFilter`) and per frame interval (``pad_frames``)."""
    raw = (cop - prev_cop) * inv_dt
    return raw, filtered + alpha * (raw - filtered)


class SlipState:
    """A slip filter's state: the previous COP, the last raw and filtered slip."""

    __slots__ = ("_prev", "_has_prev", "_raw", "_filt")

    def reset(self) -> None:
        """Forget the previous COP and set both outputs to 0."""
        self._prev = 0.0
        self._has_prev = False
        self._raw = 0.0
        self._filt = 0.0

    @property
    def raw(self) -> float:
        """Last raw slip [m/s]."""
        return self._raw

    @property
    def filtered(self) -> float:
        """Last filtered slip [m/s]."""
        return self._filt


class SlipFilter(SlipState):
    """:func:`slip_step` at the control rate, for one COP component. The backward difference
    is the exact mean COP velocity over ``(t_{k-1}, t_k]``; held over it, the exact solution of
    ``tau y' = x - y`` is the step's, so a piecewise-linear COP is filtered without error.
    Out of contact both outputs are 0; the first sample after (re)contact only stores the COP
    (no spike). One instance per pad and component (``u`` along the phalanx is the slip used).
    """

    __slots__ = ("params", "_inv_dt", "_alpha")

    def __init__(self, params: SlipFilterParams | None = None) -> None:
        self.params: SlipFilterParams = SlipFilterParams() if params is None else params
        if not isinstance(self.params, SlipFilterParams):
            raise ValueError(f"params must be a SlipFilterParams, got {type(params).__name__}")
        self._inv_dt = self.params.rate_hz
        self._alpha = self.params.alpha
        self.reset()

    def update(self, cop_m: float, in_contact: bool) -> tuple[float, float]:
        """Feed one sensor frame: the slip ``eta = d COP / dt`` (thesis 2-3, 6-2) and its
        first-order low-pass.

        Parameters
        ----------
        cop_m : float
            COP component [m] (e.g. ``reading.cop_m[0]``); ignored when not in contact.
        in_contact : bool
            The pad's contact flag.

        Returns
        -------
        (raw, filtered) : tuple[float, float]
            Raw and low-passed slip [m/s].
        """
        if in_contact is not True and in_contact is not False:
            in_contact = require_bool(in_contact, "in_contact")
        if not in_contact:
            if self._has_prev or self._filt != 0.0:
                self.reset()
            return 0.0, 0.0
        c = cop_m if type(cop_m) is float and math.isfinite(cop_m) else require_finite(cop_m, "cop_m")
        if self._has_prev:
            raw, filt = slip_step(self._prev, c, self._inv_dt, self._filt, self._alpha)
        else:
            raw = 0.0
            filt = 0.0
            self._has_prev = True
        self._prev = c
        self._raw = raw
        self._filt = filt
        return raw, filt
