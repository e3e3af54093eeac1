"""Input checks shared by the parameter dataclasses and functions of both packages: each
returns the value as a float or raises a one-line ValueError naming the field."""

from __future__ import annotations

import math

__all__ = ["require_finite", "require_positive", "require_nonnegative"]


def _as_float(value: object, name: str, what: str) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def require_finite(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number, else ValueError naming ``name``."""
    if type(value) is float and math.isfinite(value):  # the usual case, checked every tick
        return value
    v = _as_float(value, name, "finite")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def require_positive(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number > 0, else ValueError naming ``name``."""
    v = _as_float(value, name, "positive and finite")
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def require_nonnegative(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number >= 0, else ValueError naming ``name``."""
    v = _as_float(value, name, "finite and non-negative")
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return v
