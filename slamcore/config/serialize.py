"""Config <-> plain data: JSON/TOML round trips and dotted `--set a.b=v` overrides.

Every failure is a `ConfigError` naming the dotted key at fault.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import tomllib

from slamcore.errors import ConfigError, SlamError

T = TypeVar("T")

#: Keys that earlier versions wrote into run manifests and this one no longer has (dotted).
#: `drop_retired` removes them so old run folders stay readable; nothing else is tolerated.
#: mapping.pose_tether: the odometry tether in bundle adjustment, off in every preset and
#: measured as not helping (its decision page on the docs).
RETIRED_KEYS: tuple[str, ...] = ("system.mixed_precision", "mesh.level", "mapping.pose_tether")
#: Keys that earlier versions wrote under another name (dotted old -> new key of the same
#: section); `drop_retired` renames them.
RENAMED_KEYS: dict[str, str] = {"eval.n_points": "eval.samples"}


def to_dict(cfg: Any) -> dict[str, Any]:
    """Nested plain dict of a config dataclass (JSON-serialisable)."""
    return dataclasses.asdict(cfg)


def to_json(cfg: Any) -> str:
    return json.dumps(to_dict(cfg), indent=2, sort_keys=True)


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


#: Turns (dotted key, what is wrong) into the exception to raise: the one JSON-to-dataclass
#: coercion serves configs (ConfigError) and file formats (e.g. FormatError naming the file).
Fail = Callable[[str, str], SlamError]


def config_fail(key: str, problem: str) -> SlamError:
    return ConfigError(f"config key '{key}' {problem}")


_SCALARS = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def coerce(value: Any, annotation: Any, key: str, fail: Fail = config_fail) -> Any:
    """Check/convert a plain (JSON/TOML) value to the annotated type, or raise `fail(key)`.

    Handles Optional, Literal, nested dataclasses, fixed tuples, bool/int/float/str."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        return coerce(value, next(a for a in args if a is not type(None)), key, fail)
    if origin is typing.Literal:
        if value in args and type(value) is type(args[0]):
            return value
        raise fail(key, f"must be one of {', '.join(map(str, args))}, got {value!r}")
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise fail(key, f"must be a table of settings (an object), got {value!r}")
        return build(annotation, value, key + ".", fail)  # type: ignore[arg-type]
    if origin is tuple:
        if not isinstance(value, list) or len(value) != len(args):
            raise fail(key, f"must be a list of {len(args)}, got {value!r}")
        return tuple(coerce(v, a, f"{key}[{i}]", fail) for i, (v, a) in enumerate(zip(value, args)))
    ok = {bool: isinstance(value, bool),
          int: isinstance(value, int) and not isinstance(value, bool),
          float: isinstance(value, (int, float)) and not isinstance(value, bool),
          str: isinstance(value, str)}
    if annotation not in ok:
        raise fail(key, f"has an unsupported type {annotation!r}")
    if not ok[annotation]:
        raise fail(key, f"must be {_SCALARS[annotation]}, got {value!r}")
    return float(value) if annotation is float else value


def build(cls: type[T], data: dict[str, Any], prefix: str = "", fail: Fail = config_fail,
          require_all: bool = False) -> T:
    """`cls(**data)` with every value coerced; unknown keys (and, with `require_all`, missing
    ones) raise `fail`."""
    types_ = _field_types(cls)
    unknown = sorted(set(data) - set(types_))
    if unknown:
        raise fail(prefix + unknown[0], f"is not a known key (valid: {', '.join(sorted(types_))})")
    if require_all:
        missing = [f.name for f in dataclasses.fields(cls)  # type: ignore[arg-type]
                   if f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING and f.name not in data]
        if missing:
            raise fail(prefix + missing[0], "is missing")
    kwargs = {k: coerce(v, types_[k], prefix + k, fail) for k, v in data.items()}
    return cls(**kwargs)


def drop_retired(data: dict[str, Any]) -> dict[str, Any]:
    """A copy of the plain config `data` without the `RETIRED_KEYS` it carries and with its
    `RENAMED_KEYS` under their new names."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for old, new in RENAMED_KEYS.items():
        section, key = old.split(".")
        if isinstance(out.get(section), dict) and key in out[section]:
            out[section].setdefault(new.split(".")[1], out[section].pop(key))
    for dotted in RETIRED_KEYS:
        section, key = dotted.split(".")
        if isinstance(out.get(section), dict):
            out[section].pop(key, None)
    return out


def from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Rebuild a config dataclass from `to_dict` output; unknown keys raise `ConfigError`."""
    return build(cls, data)


def from_json(cls: type[T], text: str) -> T:
    return from_dict(cls, json.loads(text))


def merge(cfg: T, data: dict[str, Any], prefix: str = "") -> T:
    """Return `cfg` with the (nested) values in `data` replaced, validated by type."""
    types_ = _field_types(type(cfg))
    changes: dict[str, Any] = {}
    for key, value in data.items():
        dotted = prefix + key
        if key not in types_:
            raise config_fail(dotted, f"is not a known key (valid: {', '.join(sorted(types_))})")
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{dotted}' is a section; set '{dotted}.<key>'")
            changes[key] = merge(current, value, dotted + ".")
        else:
            changes[key] = coerce(value, types_[key], dotted)
    return dataclasses.replace(cfg, **changes)  # type: ignore[type-var]


def config_changes(old: dict[str, Any], new: dict[str, Any], prefix: str = "",
                   ) -> dict[str, list[Any]]:
    """Dotted keys whose values differ between two plain configs: {key: [old, new]}."""
    out: dict[str, list[Any]] = {}
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out.update(config_changes(a, b, f"{prefix}{key}."))
        elif a != b:
            out[prefix + key] = [a, b]
    return out


def parse_scalar(text: str) -> Any:
    """Parse the VALUE of `--set KEY=VALUE` as TOML does (numbers, true/false, "strings");
    bare words are taken as strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_override(item: str) -> dict[str, Any]:
    """`a.b.c=v` -> {"a": {"b": {"c": v}}}."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override '{item}' must look like section.key=value")
    nested: dict[str, Any] = {}
    node = nested
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = parse_scalar(value.strip())
    return nested


def apply_overrides(cfg: T, items: list[str]) -> T:
    """Apply `--set` overrides in order."""
    for item in items:
        cfg = merge(cfg, parse_override(item))
    return cfg


def load_toml(cfg: T, path: Path) -> T:
    """Merge a TOML file's tables into `cfg`."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"config file {path} does not exist") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {path} is not a text (TOML) file") from exc
    except OSError as exc:  # a folder, permissions
        raise ConfigError(f"config file {path} cannot be read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from exc
    return merge(cfg, data)
