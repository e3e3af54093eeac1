"""Product memory: what one pick of an item learned starts the next pick of it (thesis 7-2).

The thesis' recommendation ("Controller selection", 7-2): the controller uses minimal a-priori
knowledge so it can pick an item the first time it meets it; "it is beneficial if the
parameters of the product are saved so the controller can use them the second time it
encounters the same object. This could for example be the final reference on the gripping
force. This force could be applied at the start of the task so there is no need to build up
the force based on slip measurements", and "if the value of the reference force is equal to
the reference value of the reference force at the end of the first run, it is known that this
is the minimum required gripping force".

:class:`ProductMemory` is that saved record, learned from the controller's own estimates (never
the item's true properties): the mass estimate and the reference at the end of the transport
(:meth:`ProductMemory.learn`). :func:`start_config` turns it into the next pick's controller
configuration (eq. M1): the reference starts at ``descent`` times the learned one, so each
repeat probes a little lower and the extremum seeking raises it again only if the pads slip
(a descent below 1 lets repeated picks walk down toward the smallest reference that holds,
the thesis' test of minimality); the mass estimate starts at the learned mass, so the lift-off
does not push a light item up against the pads (a nominal 0.25 kg model does).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sdh_control.computed_torque import ObjectModel
from sdh_control.config import ControllerConfig
from sdh_control.validation import require_positive, require_type

__all__ = ["ProductMemory", "start_config"]


@dataclass(frozen=True)
class ProductMemory:
    """What the controller learned about an item in one pick (its own estimates).

    Attributes
    ----------
    mass_kg: the online mass estimate at the end of the transport [kg].
    fn_ref_n: the reference gripping force the transport ended with [N].
    picks: how many picks this memory has learned from [-].
    """

    mass_kg: float
    fn_ref_n: float
    picks: int = 1

    def __post_init__(self) -> None:
        require_positive(self.mass_kg, "mass_kg")
        require_positive(self.fn_ref_n, "fn_ref_n")
        if type(self.picks) is not int or self.picks < 1:
            raise ValueError(f"picks must be a positive integer, got {self.picks!r}")

    @classmethod
    def learn(cls, sequence, previous: ProductMemory | None = None) -> ProductMemory | None:
        """The memory a finished :class:`~sdh_control.sequencer.PickSequence` leaves: its
        controller's mass estimate (frozen while placing) and the reference its transport
        ended with (:attr:`~sdh_control.sequencer.PickSequence.fn_transport_end_n`), or the
        seeking's own where that is lower: the feed-forward (eq. RF2) scales the seeking's
        reference by the path's load ratio, which the next pick's path applies again, so the
        seeking's is what the item needed at rest (without the feed-forward the two are equal).
        None if the pick never carried the item to the place (lost, no grasp): such a pick
        learned no reference that holds. ``previous``: the memory this pick started from (its
        count goes on)."""
        fn = sequence.fn_transport_end_n
        if fn is None or not math.isfinite(fn) or fn <= 0.0:
            return None
        ctl = sequence.controller
        if ctl.config.constant_force_n is None:
            fn = min(fn, ctl.esc.fn_ref_n)
        return cls(float(ctl.mass.mass_kg), float(fn), 1 if previous is None else previous.picks + 1)


def start_config(config: ControllerConfig, memory: ProductMemory) -> ControllerConfig:
    """Eq. M1 (thesis 7-2), the next pick's controller from the memory: the initial reference ``fn_init =
    descent f_learned`` with ``descent`` = ``config.memory_descent``, and the controller's
    nominal mass (where the mass estimate starts) the learned mass; everything else is
    ``config``'s. A constant reference (``constant_force_n``) is not adapted, so it is kept."""
    require_type(config, ControllerConfig, "config")
    require_type(memory, ProductMemory, "memory")
    fn_init = config.memory_descent * memory.fn_ref_n
    nominal = ObjectModel(mass_kg=memory.mass_kg, radius_m=config.nominal.radius_m)
    return dataclasses.replace(config, fn_init_n=fn_init, nominal=nominal)
