"""Stage settings: build a stage's config dataclass from a mapping, and parse ``--set``.

Every stage has one frozen config dataclass whose fields are documented where they are
defined. :func:`build_config` fills it from plain values, rejecting unknown keys (with the
nearest known key suggested) and values of the wrong type; the dataclass's own
``__post_init__`` checks ranges. :func:`parse_overrides` turns ``section.key=value`` strings
into one mapping per stage.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from typing import Any, Literal, get_args, get_origin

import yaml

from .errors import ConfigError


def config_fields(cls: type) -> dict[str, Any]:
    """Field name -> resolved type annotation of a config dataclass."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def build_config(cls: type, values: dict[str, Any], section: str):
    """An instance of the config dataclass ``cls`` with ``values`` over its defaults.

    A key the class lists in its ``renamed`` (old name -> new name) gets a line that gives the
    new name.

    Raises
    ------
    ConfigError
        For an unknown key, a value of the wrong type, or a value out of range.
    """
    fields = config_fields(cls)
    checked: dict[str, Any] = {}
    for key, value in values.items():
        if key not in fields:
            now = getattr(cls, "renamed", {}).get(key)
            if now is not None:
                raise ConfigError(f"{section}.{key} is now {section}.{now} (one name per quantity)")
            close = difflib.get_close_matches(key, list(fields), n=1, cutoff=0.6)
            hint = f" (did you mean {section}.{close[0]}?)" if close else ""
            known = ", ".join(fields) if fields else "none"
            raise ConfigError(f"unknown setting {section}.{key}{hint}; settings of {section}: {known}")
        checked[key] = _coerce(value, fields[key], f"{section}.{key}")
    return cls(**checked)


def _coerce(value: Any, kind: Any, where: str) -> Any:
    origin = get_origin(kind)
    if origin is Literal:
        choices = get_args(kind)
        if value not in choices:
            raise ConfigError(f"{where} must be one of {', '.join(map(str, choices))}, got {value!r}")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be a whole number, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{where} must be a finite number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be text, got {value!r}")
        return value
    raise ConfigError(f"{where}: settings of type {kind} cannot be set")  # pragma: no cover


def parse_overrides(items: list[str], sections: dict[str, type]) -> dict[str, dict[str, Any]]:
    """``["paths.climb_weight=2", ...]`` -> ``{"paths": {"climb_weight": 2.0}}``.

    Values are read as YAML scalars (``2``, ``2.5``, ``true``, ``text``) and checked against the
    field's type.

    Raises
    ------
    ConfigError
        For a malformed item, an unknown stage or setting, or a value of the wrong type.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        path, raw = item.split("=", 1)
        if path.count(".") != 1:
            raise ConfigError(f"--set {item!r}: expected section.key=value, e.g. paths.climb_weight=2")
        section, key = path.split(".")
        if section not in sections:
            close = difflib.get_close_matches(section, list(sections), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"--set {item!r}: unknown stage {section!r}{hint}; stages with settings: "
                f"{', '.join(sections)}"
            )
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        if isinstance(value, (dict, list)):
            raise ConfigError(f"--set {item!r}: the value must be a single number, word or boolean")
        fields = config_fields(sections[section])
        kind = fields.get(key)
        if kind is str or (get_origin(kind) is Literal and all(isinstance(c, str) for c in get_args(kind))):
            value = raw.strip()  # text stays text, even what YAML reads as a boolean or number (off, 1)
        if key in fields:
            value = _coerce(value, fields[key], f"{section}.{key}")
        build_config(sections[section], {key: value}, section)
        out.setdefault(section, {})[key] = value
    return out


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """Plain mapping of a config dataclass (JSON-ready)."""
    return dataclasses.asdict(cfg)
