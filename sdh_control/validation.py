"""Input checks shared by the parameter dataclasses: one-line errors naming the field."""

from __future__ import annotations

import math

__all__ = ["require_positive", "require_nonnegative"]


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def require_positive(value: float, name: str) -> float:
    """``value`` if it is a finite number > 0, else ValueError naming ``name``."""
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return value


def require_nonnegative(value: float, name: str) -> float:
    """``value`` if it is a finite number >= 0, else ValueError naming ``name``."""
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return value
