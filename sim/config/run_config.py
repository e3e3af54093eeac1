"""The configuration of a run, resolved in one place: defaults, presets, explicit values.

Every command builds its :class:`~sim.config.scenario_config.ScenarioConfig` here (:func:`resolve`): the
pick (``python -m sim.pick``), every sweep run, the experiments and the bench. The layers,
later ones winning:

1. the defaults, one per parameter, in the configuration classes themselves
   (:class:`~sim.config.scenario_config.ScenarioConfig`, :class:`~sdh_control.config.ControllerConfig`,
   :class:`~sdh_control.sequence_config.SequenceConfig`);
2. a run file written by :func:`save_config` (``--config``), if any;
3. named presets, data in ``sim/data/presets/<name>.toml`` (``thesis``: the thesis' settings),
   and the sensor preset named by ``sensor`` (``sim/data/sensors/<name>.toml``; it replaces
   the sensor section as a whole);
4. the values given explicitly, by their flat names (:data:`PARAMETERS`: ``kp``, ``gamma``,
   ``hold_s``, ``dt_s``, ...; the names of sweep files and ``sim.pick.run``).

The control rate is the run's: the controller's ``rate_hz`` is ``1 / dt_s``, set here and
nowhere else (a run file or a preset may not set it).

A run file (:func:`save_config`, :func:`load_config`) holds the resolved configuration in
full, the product's data included, and reads back to an equal configuration (same
:func:`run_key`)::

    dt_s = 0.0005
    presettle_s = 0.3
    ground_truth_estimate = false
    record_every = 1
    [product]            # id, kind and the product's fields (sim.physics.products)
    [controller]         # ControllerConfig without rate_hz; [controller.nominal] its object model
    [sequence]           # SequenceConfig
    [sensor]             # SensorConfig, only when not ideal (sim.physics.sensor_config)

The run key of a run with the ideal sensor is that of the same run before the sensor model
existed (the sensor section is left out of it), so earlier results files stay valid.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sdh_control.config import ControllerConfig
from sdh_control.sequence_config import SequenceConfig
from sim.config.scenario_config import ScenarioConfig
from sim.physics.sensor_config import SensorConfig, load_sensor_preset
from sim.loader import ConfigError, build, coerce, field_hints, read_toml, shipped_files, suggest, to_table, write_toml
from sim.physics.products import (
    Product,
    get_product,
    load_inventory,
    load_product_file,
    product_from_mapping,
    product_to_mapping,
)
from sim.physics.world_config import WorldConfig
from sim.config.feasibility import check_simulatable

__all__ = [
    "PARAMETERS", "check_value", "presets", "load_preset", "resolve", "config_to_mapping",
    "config_from_mapping", "save_config", "load_config", "run_key",
]

_SECTION_CLASSES = {"scenario": ScenarioConfig, "controller": ControllerConfig, "sequence": SequenceConfig,
                    "sensor": SensorConfig}
_NOT_FLAT = {"scenario": ("product", "controller", "sequence", "sensor"), "controller": ("rate_hz", "nominal"),
             "sequence": (), "sensor": ()}
#: flat parameter name -> its section ("scenario", "controller" or "sequence")
_SECTION_OF: dict[str, str] = {
    f.name: section for section, cls in _SECTION_CLASSES.items()
    for f in dataclasses.fields(cls) if f.name not in _NOT_FLAT[section]
}
_SPECIAL = {"product": "str", "product_file": "str", "thesis": "bool", "preset": "str", "sensor": "str"}

#: every flat parameter with its type ("float", "float | None", "bool", "int", "str")
PARAMETERS: dict[str, str] = {
    **_SPECIAL,
    **{f.name: str(f.type) for section, cls in _SECTION_CLASSES.items()
       for f in dataclasses.fields(cls) if f.name in _SECTION_OF and _SECTION_OF[f.name] == section},
}
assert len(_SECTION_OF) == sum(1 for s, c in _SECTION_CLASSES.items() for f in dataclasses.fields(c)
                               if f.name not in _NOT_FLAT[s]), "a parameter name in two sections"


def check_value(name: str, value: Any) -> Any:
    """``value`` of the flat parameter ``name`` in canonical form (integers of float fields as
    floats, ``"none"`` of optional ones as None); raises :class:`ConfigError` naming it."""
    if name not in PARAMETERS:
        raise ConfigError(f"unknown parameter {name!r}{suggest(name, PARAMETERS)}")
    if name in _SPECIAL:
        kind = _SPECIAL[name]
        if kind == "str" and (not isinstance(value, str) or not value):
            raise ConfigError(f"must be a non-empty string, got {value!r}", field=name)
        if kind == "bool" and not isinstance(value, bool):
            raise ConfigError(f"must be true or false, got {value!r}", field=name)
        return value
    hint = field_hints(_SECTION_CLASSES[_SECTION_OF[name]])[name]
    return coerce(hint, value, name, finite=True)


# ---------------------------------------------------------------- presets


def presets() -> dict[str, Path]:
    """The shipped presets, ``{name: path}`` (``sim/data/presets/*.toml``)."""
    return shipped_files("presets")


@functools.lru_cache(maxsize=None)
def _preset_tables(name: str) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    known = presets()
    if name not in known:
        raise ConfigError(f"unknown preset {name!r}{suggest(name, known)}; known presets: {', '.join(known)}")
    source = f"preset {known[name]}"
    data = read_toml(known[name], "preset")
    out: dict[str, dict[str, Any]] = {"scenario": {}, "controller": {}, "sequence": {}}
    for key, value in data.items():
        if key == "description":
            continue
        if key in ("controller", "sequence") and isinstance(value, Mapping):
            items = [(f"{key}.{k}", k, v) for k, v in value.items()]
        else:
            items = [(key, key, value)]
        for where, pname, v in items:
            section = key if key in ("controller", "sequence") else "scenario"
            if _SECTION_OF.get(pname) != section:
                raise ConfigError(f"is not a parameter a preset can set{suggest(pname, _SECTION_OF)}",
                                  field=where, source=source)
            out[section][pname] = coerce(field_hints(_SECTION_CLASSES[section])[pname], v, where, finite=True)
    return tuple((s, tuple(t.items())) for s, t in out.items())


def load_preset(name: str) -> dict[str, dict[str, Any]]:
    """A shipped preset as ``{"scenario": {...}, "controller": {...}, "sequence": {...}}``
    (validated names and types; read once)."""
    return {section: dict(items) for section, items in _preset_tables(name)}


# ---------------------------------------------------------------- resolution


def _product(values: Mapping[str, Any], base: Product | None, base_dir: Path,
             files: dict[str, dict[str, Product]]) -> Product:
    pid = values.get("product")
    pfile = values.get("product_file")
    if pfile is None:
        if pid is None:
            return base if base is not None else get_product("nominal_ball")
        return get_product(pid)
    path = str((base_dir / pfile).resolve())
    if path not in files:
        files[path] = load_product_file(path)
    user = files[path]
    if pid is None:
        if len(user) != 1:
            raise ConfigError(f"product_file {pfile!r} defines {len(user)} products; name one with 'product'")
        return next(iter(user.values()))
    inventory = load_inventory()
    inventory.update(user)
    return get_product(pid, inventory)


def _assemble(tables: Mapping[str, Mapping[str, Any]], product: Product) -> ScenarioConfig:
    """The validated configuration of the resolved tables."""
    scenario = dict(tables["scenario"])
    dt_s = coerce(float, scenario.get("dt_s", ScenarioConfig.dt_s), "dt_s")
    WorldConfig(dt_s=dt_s)  # the step first: the controller's rate comes from it
    scenario["dt_s"] = dt_s
    if "rate_hz" in tables["controller"]:
        raise ConfigError("is the run's 1/dt_s (the controller runs once per physics step); set dt_s",
                          field="controller.rate_hz")
    controller = build(ControllerConfig, tables["controller"], prefix="controller", given={"rate_hz": 1.0 / dt_s})
    sequence = build(SequenceConfig, tables["sequence"], prefix="sequence")
    sensor = build(SensorConfig, tables.get("sensor", {}), prefix="sensor")
    config = build(ScenarioConfig, scenario, given={"product": product, "controller": controller, "sequence": sequence,
                                                    "sensor": sensor})
    check_simulatable(config)  # what cannot be simulated is refused before any work
    return config


def _tables_of(config: ScenarioConfig) -> dict[str, dict[str, Any]]:
    return {
        "scenario": {f.name: getattr(config, f.name) for f in dataclasses.fields(config)
                     if f.name not in _NOT_FLAT["scenario"]},
        "controller": {f.name: getattr(config.controller, f.name) for f in dataclasses.fields(config.controller)
                       if f.name != "rate_hz"},
        "sequence": {f.name: getattr(config.sequence, f.name) for f in dataclasses.fields(config.sequence)},
        "sensor": {f.name: getattr(config.sensor, f.name) for f in dataclasses.fields(config.sensor)},
    }


def resolve(
    params: Mapping[str, Any] | None = None,
    *,
    base: ScenarioConfig | None = None,
    base_dir: str | Path = ".",
    files: dict[str, dict[str, Product]] | None = None,
) -> ScenarioConfig:
    """The validated configuration of a run: ``base`` (default: the defaults), then the
    presets named in ``params`` (``thesis = true``, ``preset = "<name>"``), then the other
    ``params`` (flat names, :data:`PARAMETERS`; ``product_file`` relative to ``base_dir``;
    ``files`` caches parsed product files). Raises ValueError (one line, naming the field)."""
    values = {name: check_value(name, v) for name, v in (params or {}).items()}
    tables = _tables_of(base) if base is not None else {"scenario": {}, "controller": {}, "sequence": {}, "sensor": {}}
    names = (["thesis"] if values.get("thesis") else []) + ([values["preset"]] if values.get("preset") else [])
    for name in names:
        for section, table in load_preset(name).items():
            tables[section].update(table)
    if values.get("sensor"):
        tables["sensor"] = load_sensor_preset(values["sensor"])
    for name, v in values.items():
        if name in _SECTION_OF:
            tables[_SECTION_OF[name]][name] = v
    product = _product(values, None if base is None else base.product, Path(base_dir), {} if files is None else files)
    return _assemble(tables, product)


# ---------------------------------------------------------------- run files


def config_to_mapping(config: ScenarioConfig) -> dict[str, Any]:
    """The configuration as TOML-ready tables (the run file's form, module docstring)."""
    top = to_table(config, exclude=_NOT_FLAT["scenario"])
    return {
        **top,
        "product": {"id": config.product.product_id, **product_to_mapping(config.product)},
        "controller": to_table(config.controller, exclude=("rate_hz",)),
        "sequence": to_table(config.sequence),
        **({} if config.sensor.is_ideal else {"sensor": to_table(config.sensor)}),
    }


def config_from_mapping(data: Mapping[str, Any], *, source: str = "<config>") -> ScenarioConfig:
    """The configuration of a parsed run file (:func:`config_to_mapping`'s form)."""
    try:
        known = [n for n, s in _SECTION_OF.items() if s == "scenario"] + ["product", "controller", "sequence", "sensor"]
        for key in data:
            if key not in known:
                raise ConfigError(f"is not a known key{suggest(key, known)}; known keys: {', '.join(known)}",
                                  field=str(key))
        product_table = data.get("product")
        if not isinstance(product_table, Mapping) or "id" not in product_table:
            raise ConfigError("must be a table with the product's id, kind and fields", field="product")
        product = product_from_mapping(product_table["id"], {k: v for k, v in product_table.items() if k != "id"})
        tables = {"scenario": {k: v for k, v in data.items() if k not in ("product", "controller", "sequence", "sensor")}}
        for section in ("controller", "sequence", "sensor"):
            table = data.get(section, {})
            if not isinstance(table, Mapping):
                raise ConfigError(f"must be a table, got {table!r}", field=section)
            tables[section] = dict(table)
        return _assemble(tables, product)
    except ConfigError as err:
        raise err.within(source=source) from None
    except ValueError as err:
        raise ConfigError(" ".join(str(err).split()), source=source) from None


def save_config(config: ScenarioConfig, path: str | Path) -> Path:
    """Write the run file of ``config`` to the new file ``path`` (an existing file is never
    replaced: :class:`ConfigError`)."""
    header = (f"# sdh-control run configuration (run key {run_key(config)}); "
              "python -m sim.pick --config FILE reruns it")
    return write_toml(path, config_to_mapping(config), header=header)


def load_config(path: str | Path) -> ScenarioConfig:
    """The configuration of a run file; raises ValueError naming the file and the field."""
    return config_from_mapping(read_toml(path, "config file"), source=f"config file {path}")


# ---------------------------------------------------------------- run keys


def _canonical(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # derived fields (compare=False, e.g. a net's layout) are not configuration
        out = {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value) if f.compare}
        kind = getattr(value, "kind", None)
        if isinstance(kind, str):
            out["kind"] = kind
        return out
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else repr(float(value))  # JSON has no inf
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


#: controller flags added after runs were stored (eq. RS1, the squeeze's re-closing, the load's
#: descent gate, all of 2026-12-18's third change): off, they leave the run key as it was
_ADDED_FLAGS = ("slip_rolling_free", "squeeze_reclose", "load_descent_gate")


def run_key(config: ScenarioConfig) -> str:
    """16 hex digits of the SHA-256 of the canonical JSON of the full configuration (defaults
    and product data included, so a changed default or product never matches an old run)."""
    data = _canonical(config)
    if config.sensor.is_ideal:
        del data["sensor"]  # the key of the same run before the sensor model existed
    for name in _ADDED_FLAGS:  # a run that leaves a flag added since off has the key it had before
        if not getattr(config.controller, name):
            del data["controller"][name]
    for name in ("touchdown_rise_window_s", "load_tug_unseen_m"):  # and so do the rise since the lowering's
        if getattr(config.sequence, name) is None:                   # start and the unpaced lift-off
            del data["sequence"][name]
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
