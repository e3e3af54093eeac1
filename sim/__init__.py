"""sim: the pybullet world that produces the measurements ``sdh_control`` consumes.

World, products, soft contacts, virtual tactile pads, the pick-and-place scenario, metrics,
plots and the command-line tools (``python -m sim.pick``).
"""

__all__: list[str] = []
