"""Input checks shared by the parameter dataclasses and functions of both packages: each
returns the value (a float, a bool, a float array) or raises a one-line ValueError naming the
field. They only reject: an accepted value comes back with the same numbers.

Two speeds. The scalar checks have a fast path for a plain ``float`` and the vector checks
for a ``float64`` array of the right shape (a sum of the entries, which is finite exactly
when every entry is, unless it overflows: then the entries are checked one by one), so a
public call made every control tick (2 kHz) pays a few hundred nanoseconds per argument; the
slow path explains what is wrong. Strings and bools are never numbers here: ``"100"`` and
``True`` are refused where a number is due, and only ``True`` / ``False`` (Python or numpy
bools) where a flag is.

Where they are used: every public entry point of ``sdh_control`` checks its arguments with
these at its top (the guards), the config dataclasses in ``__post_init__``; the compiled numba
kernels (:mod:`sdh_control.planar_kernels`, :mod:`sdh_control.control_kernels`) stay unchecked
and are reached only through checked entry points (``tests/test_api_inputs.py``). Where checked
finite inputs can still overflow (a velocity of 1e308), :func:`require_finite_result` refuses
the result instead, so no NaN or inf reaches a torque.

Why not a library: pydantic's validated dataclasses and beartype check types (not finiteness,
shapes or signs) and pydantic costs microseconds per field, which the 2 kHz loop builds
several of per tick; numpy's own conversions accept ``"100"`` and ``True`` as numbers. So
these few helpers are written here, once, for both packages.
"""

from __future__ import annotations

import dataclasses
import math
from numbers import Integral, Real

import numpy as np

__all__ = [
    "unchecked_constructor",
    "require_finite",
    "require_positive",
    "require_nonnegative",
    "require_real",
    "require_bool",
    "require_int",
    "require_finite_array",
    "require_finite_vector",
    "require_finite_pair",
    "require_setpoint",
    "require_type",
    "require_finite_result",
    "UnknownNameError",
]

_isfinite = math.isfinite
_ndarray = np.ndarray
_float64 = np.dtype(np.float64)


def _as_float(value: object, name: str, what: str) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def require_finite(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number, else ValueError naming ``name``."""
    if type(value) is float and _isfinite(value):  # the usual case, checked every tick
        return value
    v = _as_float(value, name, "finite")
    if not _isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def require_positive(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number > 0, else ValueError naming ``name``."""
    if type(value) is float and value > 0.0 and value != math.inf:  # NaN fails ``> 0``
        return value
    v = _as_float(value, name, "positive and finite")
    if not (_isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def require_nonnegative(value: float, name: str) -> float:
    """``value`` as a float if it is a finite number >= 0, else ValueError naming ``name``."""
    if type(value) is float and value >= 0.0 and value != math.inf:
        return value
    v = _as_float(value, name, "finite and non-negative")
    if not (_isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return v


def require_real(value: object, name: str) -> float:
    """``value`` as a float if it is a real number (int, float, numpy scalar; not a bool or a
    string), finite or not, else ValueError naming ``name``: the type check of a config field
    whose range is checked separately."""
    if type(value) is float:
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def require_bool(value: object, name: str) -> bool:
    """``value`` if it is ``True`` or ``False`` (a Python or numpy bool), else ValueError
    naming ``name`` (``"no"``, ``0`` or None are not flags)."""
    if value is True or value is False:
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    raise ValueError(f"{name} must be true or false, got {value!r}")


def require_int(value: object, name: str, minimum: int | None = None) -> int:
    """``value`` as an int if it is an integer (not a bool; a float only if integral, e.g.
    from TOML) of at least ``minimum``, else ValueError naming ``name``."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, (Integral, np.integer)):
        v = int(value)
    elif isinstance(value, (float, np.floating)) and _isfinite(value) and float(value).is_integer():
        v = int(value)
    else:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return v


def _all_finite(values: list) -> bool:
    # a finite sum means finite entries; an infinite one may be an overflow of finite ones
    return _isfinite(sum(values)) or all(map(_isfinite, values))


def require_finite_array(value: object, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float array (of ``shape`` if given) with only finite entries, else
    ValueError naming ``name``. A float64 array is returned as it is (no copy); strings,
    bools and objects are refused, not converted."""
    if type(value) is _ndarray and value.dtype == _float64:
        arr = value
    else:
        if isinstance(value, (str, bytes)):
            raise ValueError(f"{name} must be an array of numbers, got {value!r}")
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None
        if arr.dtype.kind not in "iuf":
            raise ValueError(f"{name} must be an array of numbers, got {value!r}")
        arr = arr.astype(np.float64, copy=False)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not _all_finite(arr.ravel().tolist()):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr!r}")
    return arr


def require_finite_result(out: np.ndarray, inputs: str) -> np.ndarray:
    """``out`` (a float array a computation returned) if all its entries are finite, else
    ValueError: the finite ``inputs`` (their names) are too large for it. The guard behind
    an entry point whose checked inputs can still overflow (a velocity of 1e308)."""
    if not _all_finite(out.ravel().tolist()):
        raise ValueError(f"{inputs} give non-finite results (finite but too large)")
    return out


def require_finite_vector(value: object, name: str, n: int) -> np.ndarray:
    """``value`` as a float array of shape ``(n,)`` with finite entries, else ValueError
    naming ``name`` (the per-tick form of :func:`require_finite_array`)."""
    if type(value) is _ndarray and value.shape == (n,) and value.dtype == _float64 and _all_finite(value.tolist()):
        return value
    return require_finite_array(value, name, (n,))


def require_finite_pair(value: object, name: str) -> tuple[float, float]:
    """``value`` as a pair of finite floats ``(x, z)``, else ValueError naming ``name``."""
    try:
        a, b = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of finite numbers (x, z), got {value!r}") from None
    if type(a) is float and type(b) is float and _isfinite(a) and _isfinite(b):
        return (a, b)
    return (require_finite(a, f"{name}[0]"), require_finite(b, f"{name}[1]"))


def require_setpoint(value: object, name: str) -> None:
    """Check a palm set-point ``((x, z), (vx, vz), (ax, az))`` [m, m/s, m/s^2]: three pairs
    of finite numbers, else ValueError naming ``name`` and the part (called every tick: plain
    float checks; the value itself is used as given)."""
    try:
        (px, pz), (vx, vz), (ax, az) = value  # type: ignore[misc]
        # math.isfinite raises TypeError for a string or None
        if _isfinite(px) and _isfinite(pz) and _isfinite(vx) and _isfinite(vz) and _isfinite(ax) and _isfinite(az):
            return
    except (TypeError, ValueError):
        pass
    try:
        parts = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{name} must be (position, velocity, acceleration), each (x, z), got {value!r}") from None
    if len(parts) != 3:
        raise ValueError(f"{name} must be (position, velocity, acceleration), each (x, z), got {value!r}")
    for part, label in zip(parts, ("position", "velocity", "acceleration")):
        require_finite_pair(part, f"{name} {label}")
    raise ValueError(f"{name} must hold finite numbers, got {value!r}")  # not reached for a bad part


def require_type(value: object, cls: type | tuple[type, ...], name: str) -> None:
    """ValueError naming ``name`` unless ``value`` is an instance of ``cls``."""
    if not isinstance(value, cls):
        what = cls.__name__ if isinstance(cls, type) else " or ".join(c.__name__ for c in cls)
        raise ValueError(f"{name} must be a {what}, got {type(value).__name__}")


class UnknownNameError(KeyError, ValueError):
    """An unknown joint, frame or pad name: a ValueError like every other bad input, and the
    KeyError a lookup by name has always raised."""

    def __str__(self) -> str:  # KeyError's own quotes the message
        return str(self.args[0]) if self.args else ""


def unchecked_constructor(cls: type):
    """A positional constructor of the frozen dataclass ``cls`` that fills every field (all
    given, in field order) without the generated ``__init__`` (one ``object.__setattr__``
    per field) and without ``__post_init__``: for records the library builds every control
    tick from values it computed or checked itself (check once, at the boundary). The object
    is the same as the checked constructor's: frozen, equal, ``dataclasses.replace`` works;
    a wrong number of values is a ValueError.

    The constructor's code is generated for ``cls``'s fields, as ``dataclasses`` generates
    ``__init__``: one store into the instance's ``__dict__`` per field (a third of the cost of
    updating it from a ``zip``)."""
    names = tuple(f.name for f in dataclasses.fields(cls))
    if not all(n.isidentifier() and not n.startswith("__") for n in names):
        raise ValueError(f"{cls.__name__}: field names must be plain identifiers, got {names!r}")
    unpack = "".join(f"{n}, " for n in names)
    stores = "".join(f"    d[{n!r}] = {n}\n" for n in names)
    src = f"def build(*values):\n    {unpack}= values\n    obj = new(cls)\n    d = obj.__dict__\n{stores}    return obj\n"
    namespace = {"new": object.__new__, "cls": cls}
    exec(src, namespace)  # noqa: S102 - code built from the dataclass' own field names, checked above
    build = namespace["build"]
    build.__qualname__ = build.__name__ = f"unchecked_{cls.__name__}"
    return build
