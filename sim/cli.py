"""What the command-line tools share: argument errors as one line and exit status 2."""

from __future__ import annotations

import argparse

__all__ = ["InputError", "OneLineParser"]


class InputError(ValueError):
    """Bad command-line input: the tool prints ``error: <message>`` and exits with 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`InputError` instead of printing the
    usage and exiting, so each tool reports them as one line."""

    def error(self, message: str) -> None:
        raise InputError(message)
