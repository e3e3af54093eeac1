"""sim: the pybullet world that produces the measurements ``sdh_control`` consumes.

World, products, soft contacts, virtual tactile pads, the pick-and-place scenario, metrics,
plots and the command-line tools (``python -m sim.pick``).
"""

import os as _os
import sys as _sys


def _import_pybullet_quietly() -> None:
    """pybullet prints its build time on stderr when imported; the CLIs promise one-line
    error messages, so the import happens with fd 2 pointed at /dev/null."""
    if "pybullet" in _sys.modules:
        return
    try:
        _sys.stderr.flush()
        saved = _os.dup(2)
    except (OSError, ValueError, AttributeError):
        import pybullet  # noqa: F401
        return
    devnull = _os.open(_os.devnull, _os.O_WRONLY)
    try:
        _os.dup2(devnull, 2)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)
        _os.close(devnull)


_import_pybullet_quietly()

__all__: list[str] = []
