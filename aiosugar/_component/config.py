"""Component configuration: attrs classes validated on every assignment, loadable from files.

Subclass ``ComponentConfig`` with more ``attrs`` fields for a component's own settings; fields
may be nested attrs classes, lists and dicts of them, ``Optional``/``Union``/``Literal``, enums
and numpy arrays (see ``aiosugar._component.typed`` for the rules). A file (YAML, JSON or TOML,
by extension) holds one section per component name plus an optional common section ``/**``; a
component reads the common section, then its own (its own wins). A top-level key that is not a
field of the component's config class is reported and skipped (the common section serves
components of several classes); every other value is built into its field's type, or the whole
file is refused with a ``ConfigError`` naming each wrong value by its key path.

Updates (``updated``: files, ``set_params``, ``reconfigure`` with a dict, ROS parameters) name
fields by name or by dotted path (``limits.speed``); a mapping given for a nested attrs config
updates the fields it names and keeps the others, anything else replaces the field's value.
"""

from __future__ import annotations

import json
import logging
import stat
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin

import attrs
import yaml

from aiosugar._component import typed
from aiosugar._core.exceptions import ConfigError

log = logging.getLogger("aiosugar.config")

RUN_TYPES = ("timed", "event", "server", "action_server")

COMMON_SECTION = "/**"

C = TypeVar("C", bound="ComponentConfig")


def _in_range(low: float, high: float) -> Any:
    def check(instance: Any, attribute: attrs.Attribute, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
            raise ValueError(f"{attribute.name} must be a number within {low:g}..{high:g}, not {value!r}")
    return check


def _run_type(value: Any) -> str:
    run_type = str(value).lower()
    if run_type not in RUN_TYPES:
        raise ValueError(f"run_type must be one of {RUN_TYPES}, not {value!r}")
    return run_type


@attrs.define(kw_only=True, on_setattr=[attrs.setters.convert, attrs.setters.validate])
class ComponentConfig:
    """``loop_rate`` (Hz) of the ``timed`` step; ``run_type``: ``timed`` (``_execution_step`` at
    ``loop_rate``), ``event`` (events only), ``server`` (the main service), ``action_server`` (the
    main action); ``wait_for_restart_time`` (s) bounds the restart of ``safe_restart``;
    ``status_rate`` (Hz) is the health status heartbeat."""

    loop_rate: float = attrs.field(default=100.0, validator=_in_range(1e-4, 1e9))
    run_type: str = attrs.field(default="timed", converter=_run_type)
    wait_for_restart_time: float = attrs.field(default=60.0, validator=_in_range(1e-3, 1e9))
    #: heartbeat rate (Hz) of the health status (it is also published on every change)
    status_rate: float = attrs.field(default=1.0, validator=_in_range(1e-3, 100.0))

    @classmethod
    def from_file(cls: type[C], path: str | Path, component_name: str) -> C:
        """The configuration of ``component_name`` in ``path`` (common section, then its own)."""
        return cls().updated_from_file(path, component_name)

    def updated_from_file(self: C, path: str | Path, component_name: str,
                          warned: set[tuple[str, str]] | None = None) -> C:
        """A copy of this configuration with the values ``path`` gives ``component_name``, typed
        and validated; ``ConfigError`` naming the file, the component and every wrong value. An
        unknown top-level key is logged (a warning) and skipped; with ``warned``, only one whose
        ``(path, key)`` is not in it yet, added then (a component warns once per file and key)."""
        values = read_sections(path, component_name)
        known = {field.name for field in attrs.fields(type(self))}
        unknown = sorted({key for key in values if key.partition(".")[0] not in known})
        for key in unknown:
            if warned is not None:
                if (str(path), key) in warned:
                    continue
                warned.add((str(path), key))
            log.warning("%s: unknown key '%s' for %s in %s; skipped", component_name, key,
                        type(self).__name__, path)
        try:
            return self.updated({key: value for key, value in values.items() if key not in unknown})
        except ConfigError as exc:
            raise ConfigError(f"config file {_shown_path(path)}, component '{component_name}': {exc}",
                              exc.errors) from None

    def updated(self: C, values: Mapping[str, Any]) -> C:
        """A copy of this configuration with ``values`` (by field name or dotted path) built into
        their fields' types and validated; ``ConfigError`` naming every wrong value by its path."""
        return updated(self, values)

    def to_dict(self) -> dict[str, Any]:
        return attrs.asdict(self)

    def to_plain(self) -> dict[str, Any]:
        """The configuration as plain data (what a file or JSON holds: arrays as lists, enums as
        their values, nested configs as mappings); ``updated`` takes it back."""
        return typed.unstructure(self)


def updated(config: Any, values: Mapping[str, Any], path: str = "") -> Any:
    """A copy of the attrs instance ``config`` with ``values`` applied (see ``ComponentConfig.updated``);
    ``path`` is where ``config`` sits, for the messages."""
    cls = type(config)
    fields = attrs.fields_dict(cls)
    kinds = typed.field_types(cls)
    errors: list[tuple[str, str]] = []
    grouped: dict[str, list[tuple[str, Any]]] = {}
    for key, value in values.items():
        if not isinstance(key, str):
            errors.append((path, f"a key must be a field name, not {typed.shown(key)}"))
            continue
        head, _, rest = key.partition(".")
        field = fields.get(head)
        if field is None:
            errors.append((typed.join(path, head), f"no such field in {cls.__name__} (its fields: "
                                                    f"{', '.join(fields)})"))
        elif not field.init:
            errors.append((typed.join(path, head), "is not settable (the class computes it)"))
        else:
            grouped.setdefault(head, []).append((rest, value))
    changes: dict[str, Any] = {}
    convert: list[str] = []
    for name, updates in grouped.items():
        field, where, current = fields[name], typed.join(path, name), getattr(config, name)
        try:
            nested = _nested_updates(updates, current, kinds[name], where)
            if nested is not None:
                changes[name] = updated(current, nested, where)
                continue
            for _, value in updates:  # one replacement: the last given wins
                if field.converter is not None:  # the converter decides what it takes
                    changes[name] = value
                    convert.append(name)
                else:
                    changes[name] = typed.structure(value, kinds[name], where)
        except ConfigError as exc:
            errors += exc.errors
    if errors:
        raise ConfigError(typed.message(errors), errors)
    try:
        return attrs.evolve(config, **{fields[name].alias or name: value for name, value in changes.items()})
    except (TypeError, ValueError) as exc:  # an attrs converter or validator refused
        kept = {field.name: getattr(config, field.name) for field in fields.values() if field.init}
        refusals = [(typed.join(path, sub) if sub else path, text)
                    for sub, text in typed.attributed(cls, {**kept, **changes}, exc, convert=convert)]
        raise ConfigError(typed.message(refusals), refusals) from None


def _nested_updates(updates: list[tuple[str, Any]], current: Any, kind: Any,
                    where: str) -> dict[str, Any] | None:
    """The updates of a nested attrs config (dotted paths, mappings for the config of its field's
    type), merged; None when the field's value is replaced instead."""
    target = _single_attrs_class(kind)
    if not any(rest for rest, _ in updates) and not (
            target is not None and isinstance(current, target)
            and all(isinstance(value, Mapping) for _, value in updates)):
        return None
    if not attrs.has(type(current)):
        reason = f"is not a nested configuration (it holds {typed.shown(current)}): it takes no dotted keys"
        raise ConfigError(f"{where}: {reason}", [(where, reason)])
    merged: dict[str, Any] = {}
    for rest, value in updates:
        if rest:
            merged[rest] = value
        elif isinstance(value, Mapping):
            merged.update(value)
        elif isinstance(value, type(current)):  # an instance: every field it has
            merged.update({field.name: getattr(value, field.name)
                           for field in attrs.fields(type(value)) if field.init})
        else:
            reason = f"expected a mapping of {type(current).__name__}'s fields, got {typed.shown(value)}"
            raise ConfigError(f"{where}: {reason}", [(where, reason)])
    return merged


def _single_attrs_class(kind: Any) -> type | None:
    """The attrs class ``kind`` is, alone or with None (``Optional``)."""
    if get_origin(kind) is Union or type(kind).__name__ == "UnionType":
        arms = [arm for arm in get_args(kind) if arm is not type(None)]
        kind = arms[0] if len(arms) == 1 else None
    return kind if isinstance(kind, type) and attrs.has(kind) else None


def _shown_path(path: str | Path) -> str:
    text = str(path)
    return text if len(text) <= 200 else f"{text[:200]}..."


#: the largest config file read (bytes)
MAX_CONFIG_BYTES = 1 << 20


def read_sections(path: str | Path, component_name: str) -> dict[str, Any]:
    """The common section of a config file merged with ``component_name``'s own."""
    path = Path(path)
    shown = str(path) if len(str(path)) <= 200 else f"{str(path)[:200]}..."
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".json", ".toml"):
        raise ValueError(f"config file {shown}: expected .yaml, .yml, .json or .toml")
    # a FIFO would block the reader and a device might never end: regular files of bounded size only
    info = path.stat()  # FileNotFoundError if there is none
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_CONFIG_BYTES:
        raise ValueError(f"config file {shown}: expected a regular file of at most "
                         f"{MAX_CONFIG_BYTES} bytes")
    text = path.read_text()
    if suffix in (".yaml", ".yml"):
        data = yaml.safe_load(text)
    elif suffix == ".json":
        data = json.loads(text)
    else:
        data = tomllib.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"config file {path}: expected a mapping of sections, got {type(data).__name__}")
    merged: dict[str, Any] = {}
    for section in (COMMON_SECTION, component_name):
        values = data.get(section, {})
        if not isinstance(values, dict):
            raise ValueError(f"config file {path}: section '{section}' must be a mapping")
        merged.update(values)
    return merged
