"""The former name of the sweep command line: :mod:`sim.sweep` (``python -m sim.sweep``)."""

from sim.sweep import ProgressBar, build_parser, main, run

__all__ = ["main", "run", "build_parser", "ProgressBar"]

if __name__ == "__main__":
    import sys

    sys.exit(main())
