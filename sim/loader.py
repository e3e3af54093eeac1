"""The one TOML loader of the simulator: products, sweeps, presets and run configurations.

Every file goes through :func:`read_toml` (one-line errors naming the file) and every table
becomes a frozen dataclass through :func:`build`, which checks the keys against the class'
fields (with a "did you mean" hint), converts TOML values to the field types (integers of
float fields to floats, lists to tuples, tables to nested dataclasses) and lets the class'
own ``__post_init__`` validate the values, once. :func:`to_table` is the inverse (a
dataclass as TOML-ready tables; ``None`` is left out, since TOML has no null), and
:func:`write_toml` writes it without ever replacing an existing file.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w  # writing TOML: the standard library only reads it
import tomllib

__all__ = ["ConfigError", "read_toml", "coerce", "build", "to_table", "write_toml", "suggest", "field_hints", "one_line",
           "shipped_files", "MAX_TOML_BYTES", "MAX_TOML_DEPTH"]


class ConfigError(ValueError):
    """A bad configuration value; the message is one line: ``source: field reason``."""

    def __init__(self, reason: str, *, field: str | None = None, source: str | None = None) -> None:
        self.reason = reason
        self.field = field
        self.source = source
        super().__init__(" ".join(self._message().splitlines()))

    def _message(self) -> str:
        msg = f"{self.field} {self.reason}" if self.field else self.reason
        return f"{self.source}: {msg}" if self.source is not None else msg

    def within(self, prefix: str | None = None, *, source: str | None = None) -> "ConfigError":
        """A copy with the field nested under ``prefix`` and the source filled in."""
        out = copy.copy(self)
        if prefix:
            out.field = f"{prefix}.{self.field}" if self.field else prefix
        if source is not None:
            out.source = source
        out.args = (" ".join(out._message().splitlines()),)
        return out

    def __str__(self) -> str:
        return self.args[0]


def suggest(name: str, known: typing.Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest known name, or ``""``."""
    close = difflib.get_close_matches(str(name), list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


#: the largest TOML file read [bytes]: the shipped inventory is 10 kB; a megabyte is a
#: hundred inventories, and more (a 10^8-row list, /dev/zero) would exhaust memory
MAX_TOML_BYTES = 1_000_000
#: the deepest nesting of tables and arrays: the shipped files nest 3 deep; deeper input made
#: tomllib raise RecursionError
MAX_TOML_DEPTH = 16


def _depth(value: Any) -> int:
    """Nesting depth of parsed TOML (iteratively: no recursion on hostile input)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, Mapping):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
        else:
            continue
        deepest = max(deepest, d + 1)
        if deepest > MAX_TOML_DEPTH:
            break
    return deepest


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The parsed TOML file; a missing, unreadable, special (FIFO, device), oversized
    (:data:`MAX_TOML_BYTES`), too deeply nested (:data:`MAX_TOML_DEPTH`) or invalid file
    raises :class:`ConfigError` as ``<what> <path>: ...``."""
    import os
    import stat

    path = Path(path)
    source = f"{what} {path}"
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError("cannot read it: it is a directory", source=source)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError("cannot read it: not a regular file (a FIFO, device or socket)", source=source)
        with path.open("rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
    except OSError as err:
        raise ConfigError(f"cannot read it: {err.strerror or err}", source=source) from None
    if len(data) > MAX_TOML_BYTES:
        raise ConfigError(f"is larger than {MAX_TOML_BYTES} bytes", source=source)
    try:
        parsed = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"invalid TOML: {' '.join(str(err).split())}", source=source) from None
    except RecursionError:
        raise ConfigError(f"nests tables or arrays deeper than {MAX_TOML_DEPTH} levels", source=source) from None
    if _depth(parsed) > MAX_TOML_DEPTH:
        raise ConfigError(f"nests tables or arrays deeper than {MAX_TOML_DEPTH} levels", source=source)
    return parsed


@functools.lru_cache(maxsize=None)
def field_hints(cls: type) -> dict[str, Any]:
    """The resolved type of each field of a dataclass."""
    return typing.get_type_hints(cls)


def _optional(hint: Any) -> tuple[Any, bool]:
    """``(inner, True)`` for ``X | None``, else ``(hint, False)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def coerce(hint: Any, value: Any, name: str, *, finite: bool = False, error: type[ConfigError] = ConfigError) -> Any:
    """A TOML value as the field type ``hint`` (float, int, bool, str, their ``| None``,
    ``tuple[X, ...]``, nested dataclasses); other types pass unchanged. ``"none"`` stands for
    ``None`` of an optional field. With ``finite`` a float must be finite."""
    inner, optional = _optional(hint)
    if optional and (value is None or (isinstance(value, str) and value.lower() == "none")):
        return None
    if dataclasses.is_dataclass(inner):
        if isinstance(value, inner):
            return value
        if not isinstance(value, Mapping):
            raise error(f"must be a table, got {value!r}", field=name)
        return build(inner, value, prefix=name, error=error)
    if inner is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            what = 'a number or "none"' if optional else "a number"
            raise error(f"must be {what}, got {value!r}", field=name)
        if finite and not math.isfinite(value):
            raise error(f"must be a finite number, got {value!r}", field=name)
        return float(value)
    if inner is bool:
        if not isinstance(value, bool):
            raise error(f"must be true or false, got {value!r}", field=name)
        return value
    if inner is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"must be an integer, got {value!r}", field=name)
        return value
    if inner is str:
        if not isinstance(value, str):
            raise error(f"must be a string, got {value!r}", field=name)
        return value
    if typing.get_origin(inner) is tuple and isinstance(value, list):
        args = typing.get_args(inner)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(args[0], v, f"{name}[{i}]", finite=finite, error=error) for i, v in enumerate(value))
    return value


def build(cls: type, table: Mapping[str, Any], *, prefix: str | None = None,
          given: Mapping[str, Any] | None = None, error: type[ConfigError] = ConfigError,
          exclude: typing.Collection[str] = ()) -> Any:
    """``cls(**table)`` with strict keys: unknown keys (with a hint) and missing required
    fields raise ``error`` naming the dotted field; ``given`` supplies fields not read from
    the table, ``exclude`` names fields a table may not set. A ``ValueError`` of the class'
    own validation is re-raised as ``error`` under ``prefix``."""
    given = dict(given or {})
    hints = field_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init and f.name not in given and f.name not in exclude]
    known = [f.name for f in fields]

    def qualified(name: str) -> str:
        return f"{prefix}.{name}" if prefix else name

    for key in table:
        if key not in known:
            raise error(f"is not a known field{suggest(key, known)}; known fields: {', '.join(known)}",
                        field=qualified(str(key)))
    for f in fields:
        if f.name not in table and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise error("is missing", field=qualified(f.name))
    kwargs = {f.name: coerce(hints[f.name], table[f.name], qualified(f.name), error=error)
              for f in fields if f.name in table}
    kwargs.update(given)
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise err.within(prefix) from None
    except ValueError as err:
        text = " ".join(str(err).split())
        raise error(text if prefix is None else f"{prefix}: {text}") from None


def to_table(obj: Any, *, exclude: typing.Collection[str] = ()) -> dict[str, Any]:
    """A dataclass as TOML-ready tables: its init fields, nested dataclasses as tables,
    tuples as lists; ``None`` left out where it is the field's default (it reads back as
    that), else written ``"none"`` (an optional field whose default is set, e.g. the gentle
    closing's clearance)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        if not f.init or f.name in exclude:
            continue
        value = _plain(getattr(obj, f.name))
        if value is not None:
            out[f.name] = value
        elif f.default is not None and f.default is not dataclasses.MISSING:
            out[f.name] = "none"
    return out


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_table(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # numpy scalars
        return value.item()
    return value


def write_toml(path: str | Path, data: Mapping[str, Any], *, header: str = "") -> Path:
    """Write ``data`` as TOML to a new file ``path`` (never replacing an existing one:
    raises :class:`ConfigError`). The writer is ``tomli-w``: TOML's standard library
    module only reads, and tomli-w writes floats with ``repr``, so they read back exactly."""
    path = Path(path)
    text = (header + "\n" if header else "") + tomli_w.dumps(dict(data))
    try:
        with path.open("x", encoding="utf-8") as fh:
            fh.write(text)
    except FileExistsError:
        raise ConfigError("exists already; choose a new file name (nothing was overwritten)",
                          source=f"config file {path}") from None
    except OSError as err:
        raise ConfigError(f"cannot write it: {err.strerror or err}", source=f"config file {path}") from None
    return path


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name when it has none)."""
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


def shipped_files(folder: str) -> dict[str, Path]:
    """The TOML files shipped in ``sim/data/<folder>``: ``{name: path}``, by name."""
    from importlib import resources

    root = resources.files("sim").joinpath("data").joinpath(folder)
    return {Path(str(p)).stem: Path(str(p)) for p in sorted(root.iterdir(), key=lambda p: p.name)
            if p.name.endswith(".toml")}
