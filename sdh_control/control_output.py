"""What the grasp controller is asked to do and what it answers, per tick: :class:`ControllerMode`
and :class:`ControlOutput` (:class:`sdh_control.grasp_controller.GraspController` uses them;
the pick sequencer chooses the mode)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from sdh_control.computed_torque import CTResult
from sdh_control.estimation import ObjectEstimate
from sdh_control.validation import unchecked_constructor

__all__ = ["ControllerMode", "GRASP_MODES", "ControlOutput"]


class ControllerMode(Enum):
    """What the controller does this tick (the caller, usually the pick sequencer, chooses)."""

    HOLD_OPEN = "hold_open"
    CLOSE = "close"
    SQUEEZE = "squeeze"
    LOAD = "load"
    MOVE = "move"
    PLACE = "place"
    OPEN = "open"


#: the modes of :meth:`GraspController.grasp` (computed torque on the object pose)
GRASP_MODES = (ControllerMode.SQUEEZE, ControllerMode.LOAD, ControllerMode.MOVE)


@dataclass(frozen=True)
class ControlOutput:
    """One tick of the controller.

    Attributes
    ----------
    tau_nm: finger torques [N m] (4,).
    fn_ref_n: reference gripping force [N] (NaN while closing).
    slip_raw, slip_filtered: per finger, the slip the controller acts on [m/s] (2,) each: in
        the grasp modes with ``slip_rolling_free`` the sliding slip of eq. RS1
        (:mod:`sdh_control.rolling`), otherwise (while closing and placing too) the sum of its
        pads' COP rates.
    mass_kg: the current mass estimate [kg].
    estimate: the object estimate (None while closing).
    ct: the computed-torque result (None while closing or without contact).
    gqm: grasp isotropy Q2 of the current grasp (NaN without one).
    slipping: a slip event is in progress.
    """

    tau_nm: np.ndarray
    fn_ref_n: float
    slip_raw: tuple[float, float]
    slip_filtered: tuple[float, float]
    mass_kg: float
    estimate: ObjectEstimate | None
    ct: CTResult | None
    gqm: float
    slipping: bool


_OUTPUT = unchecked_constructor(ControlOutput)  # every tick's output, from the controller's own values
