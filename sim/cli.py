"""What the command-line tools share: argument errors as one line and exit status 2."""

from __future__ import annotations

import argparse

__all__ = ["InputError", "OneLineParser", "one_line"]


class InputError(ValueError):
    """Bad command-line input: the tool prints ``error: <message>`` and exits with 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`InputError` instead of printing the
    usage and exiting, so each tool reports them as one line."""

    def error(self, message: str) -> None:
        raise InputError(message)


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name when it has none)."""
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__
