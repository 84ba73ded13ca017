"""The config mechanism of every warp_quad config: dataclasses built from nested dicts, YAML and `key=value` overrides.

A config is a dataclass with a default and a docstring for every field; its `__post_init__` validates it, so a
config that exists is valid, and errors name the field (`sim.dt must be > 0, got -1`). Around that:

- `from_dict(cls, data)` builds one from a nested mapping (YAML, a checkpoint, overrides): unknown keys and values
  of the wrong type are errors naming the dotted key; ints are accepted for floats, lists for tuples, and numbers
  YAML leaves as text (`1e-4`, `2E3`) for number fields.
- `to_dict(cfg)` is the way back (tuples become lists, for YAML).
- `parse_overrides(["sim.dt=0.004"])` turns command-line items into a nested mapping (values parsed as YAML);
  `apply_overrides(cfg, items_or_mapping)` returns a new, validated config with them merged in.
- `changes_of(cls, data)` checks a nested mapping of changes to a `cls` (keys known, values of the field types) and
  returns it as a plain dict, without building a `cls` (a run config's env section is checked so before its EnvConfig
  is built).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import types
import typing
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration value is out of range, of the wrong type, or unknown; the message names it."""


# --------------------------------------------------------------------------------------- validation helpers


def require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def is_integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_positive(name: str, value) -> None:
    require(is_number(value) and value > 0, f"{name} must be > 0 and finite, got {value!r}")


def check_positive_int(name: str, value) -> None:
    require(is_integer(value) and value > 0, f"{name} must be a positive integer, got {value!r}")


def check_nonnegative(name: str, value) -> None:
    require(is_number(value) and value >= 0, f"{name} must be >= 0 and finite, got {value!r}")


def check_choice(name: str, value, allowed: tuple[str, ...]) -> None:
    require(value in allowed, f"{name} must be one of {', '.join(allowed)}; got {value!r}")


def check_range_pair(name: str, value, lo_bound: float | None = None) -> None:
    require(
        isinstance(value, (tuple, list)) and len(value) == 2 and all(is_number(v) for v in value),
        f"{name} must be a pair [low, high], got {value!r}",
    )
    require(value[0] <= value[1], f"{name} must have low <= high, got {list(value)}")
    if lo_bound is not None:
        require(value[0] >= lo_bound, f"{name} must be >= {lo_bound}, got {list(value)}")


# --------------------------------------------------------------------------------------- dicts and types


def _plain(value):
    """A config value as YAML holds it: dataclasses as dicts, tuples as lists."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def to_dict(cfg) -> dict:
    """Plain nested dict of a config dataclass (tuples become lists)."""
    return _plain(cfg)


# a number as people write it; YAML 1.1 (PyYAML) reads 1e-4, 3e-4, 2E3 and +1e5 as strings
_NUMBER_TEXT = re.compile(r"\s*[+-]?(?:[0-9][0-9_]*\.?[0-9_]*|\.[0-9][0-9_]*)(?:[eE][+-]?[0-9]+)?\s*")


def number_from_text(value, kind):
    """``value`` as a float (kind float) or an int (kind int, when whole: 2e6) if it is a number written as text
    (``"1e-4"``, ``"2E3"``); anything else is returned unchanged, for the type check to name."""
    if kind not in (float, int) or not isinstance(value, str) or not _NUMBER_TEXT.fullmatch(value):
        return value
    number = float(value.replace("_", ""))
    if kind is float:
        return number
    return int(number) if math.isfinite(number) and number == int(number) and abs(number) < 2**63 else value


def _coerce(value, hint, name: str):
    """`value` as the field type `hint`, or a ConfigError naming the field."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        return _coerce(value, options[0] if len(options) == 1 else Any, name)
    if hint is Any:
        return value
    if dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value
        require(isinstance(value, dict), f"{name} must be a mapping of {hint.__name__} fields, got {value!r}")
        return from_dict(hint, value, where=name)
    base = origin or hint
    value = number_from_text(value, base)
    if base is bool:
        require(isinstance(value, bool), f"{name} must be true or false, got {value!r}")
    elif base is int:
        require(is_integer(value), f"{name} must be of type int, got {value!r}")
    elif base is float:
        require(
            isinstance(value, (int, float)) and not isinstance(value, bool),
            f"{name} must be of type float, got {value!r}",
        )
        return float(value)
    elif base is str:
        require(isinstance(value, str), f"{name} must be of type str, got {value!r}")
    elif base in (tuple, list):
        require(isinstance(value, (tuple, list)), f"{name} must be a list, got {value!r}")
        if base is list and args:
            return [_coerce(v, args[0], f"{name}[{i}]") for i, v in enumerate(value)]
        # numbers written as text become numbers (floats in an untyped tuple, a range pair), the rest stays
        hints = list(args) if args and args[-1] is not Ellipsis else [args[0] if args else float] * len(value)
        if len(hints) == len(value):
            return base(number_from_text(v, typing.get_origin(h) or h) for v, h in zip(value, hints))
        return base(value)
    elif base is dict:
        require(isinstance(value, dict), f"{name} must be a mapping, got {value!r}")
    return value


def from_dict(cls, data: dict | None, where: str = ""):
    """A validated `cls` from a nested mapping; `where` is the dotted prefix errors name keys with."""
    data = {} if data is None else data
    prefix = f"{where}." if where else ""
    require(isinstance(data, dict), f"{where or cls.__name__} must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [key for key in data if key not in names]
    if unknown:
        raise ConfigError(f"unknown key {prefix + str(unknown[0])!r} for {cls.__name__}; allowed: {', '.join(names)}")
    return cls(**{key: _coerce(value, hints[key], prefix + key) for key, value in data.items()})


def merge(base: dict, update: dict) -> dict:
    """Recursive dict merge; `update` wins."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def changes_of(cls, data: dict | None, where: str = "") -> dict:
    """`data`, a nested mapping of changes to a `cls`, checked and as a plain dict: unknown keys and values of the
    wrong type are errors naming the dotted key (as `from_dict`'s), values are coerced to the field types (numbers
    written as text, lists for tuples), and None (keep cls's value) and empty sections are dropped. Nothing is
    built, so the checks of values together (ranges, combinations) run where the config it changes is built."""
    data = {} if data is None else data
    prefix = f"{where}." if where else ""
    require(isinstance(data, dict), f"{where or cls.__name__} must be a mapping of {cls.__name__} fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [key for key in data if key not in names]
    if unknown:
        raise ConfigError(f"unknown key {prefix + str(unknown[0])!r} for {cls.__name__}; allowed: {', '.join(names)}")
    out = {}
    for key, value in data.items():
        hint = hints[key]
        if value is None:
            continue
        if dataclasses.is_dataclass(hint):
            require(
                isinstance(value, dict), f"{prefix + key} must be a mapping of {hint.__name__} fields, got {value!r}"
            )
            value = changes_of(hint, value, where=prefix + key)
            if value:
                out[key] = value
        else:
            out[key] = _plain(_coerce(value, hint, prefix + key))
    return out


# --------------------------------------------------------------------------------------- YAML and overrides


def load_yaml(path: str | os.PathLike) -> dict:
    """Read a YAML mapping, with errors that name the file."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"config file {str(path)!r} is a directory, expected a YAML file")
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"config file {str(path)!r} is not a text file (not UTF-8): expected YAML") from None
    except OSError as err:
        raise ConfigError(f"config file {str(path)!r} cannot be read: {err.strerror}") from None
    except yaml.YAMLError as err:  # one line: the file, the line and the problem
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {' '.join(str(err).split())}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a mapping at the top level, got {type(data).__name__}")
    return data


def parse_override(item: str) -> tuple[list[str], Any]:
    """'sim.dt=0.004' -> (['sim', 'dt'], 0.004); the value is parsed as a YAML scalar or list."""
    key, sep, raw = item.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(parts):
        raise ConfigError(f"override {item!r} must look like key.sub=value or key=value (e.g. sim.dt=0.004)")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as err:
        raise ConfigError(f"override {item!r}: cannot parse value {raw!r}: {err}") from None
    return parts, value


def nest(items: list[tuple[list[str], Any]]) -> dict:
    """[(['sim', 'dt'], 0.004), (['seed'], 3)] -> {'sim': {'dt': 0.004}, 'seed': 3}."""
    nested: dict = {}
    for parts, value in items:
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override of {'.'.join(parts)!r} conflicts with another override of {part!r}")
        node[parts[-1]] = value
    return nested


def parse_overrides(items: list[str]) -> dict:
    """['sim.dt=0.004', 'task.name=walk2'] -> {'sim': {'dt': 0.004}, 'task': {'name': 'walk2'}}."""
    return nest([parse_override(item) for item in items])


def apply_overrides(cfg, overrides: list[str] | dict, source: str = ""):
    """A new config of cfg's class with `key=value` items (or a nested mapping) merged in, validated.

    A config class may define `override_base(self, update) -> dict` for the dict the update is merged onto (the
    task config drops the old task's defaults when the task changes); otherwise it is `to_dict(cfg)`.
    """
    update = parse_overrides(overrides) if isinstance(overrides, list) else overrides
    require(isinstance(update, dict), f"{source or 'overrides'}: expected a mapping of config keys, got {update!r}")
    try:
        return from_dict(type(cfg), merge(_override_base(cfg, update), update))
    except ConfigError as err:
        if source:
            raise ConfigError(f"{source}: {err}") from None
        raise


def _override_base(cfg, update: dict) -> dict:
    if hasattr(cfg, "override_base"):
        return cfg.override_base(update)
    base = to_dict(cfg)
    for f in dataclasses.fields(cfg):
        section = getattr(cfg, f.name)
        if dataclasses.is_dataclass(section) and isinstance(update.get(f.name), dict):
            base[f.name] = _override_base(section, update[f.name])
    return base
