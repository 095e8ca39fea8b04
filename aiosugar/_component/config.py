"""Component configuration: attrs classes validated on every assignment, loadable from files.

Subclass ``ComponentConfig`` with more ``attrs`` fields for a component's own settings. A file
(YAML, JSON or TOML, by extension) holds one section per component name plus an optional common
section ``/**``; a component reads the common section, then its own (its own wins). Unknown keys
are reported and skipped.
"""

from __future__ import annotations

import json
import logging
import stat
import tomllib
from pathlib import Path
from typing import Any, TypeVar

import attrs
import yaml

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

    def updated_from_file(self: C, path: str | Path, component_name: str) -> C:
        """A copy of this configuration with the values ``path`` gives ``component_name``."""
        values = read_sections(path, component_name)
        known = {field.name for field in attrs.fields(type(self))}
        for key in sorted(set(values) - known):
            log.warning("%s: unknown key '%s' for %s in %s; skipped", component_name, key,
                        type(self).__name__, path)
        return attrs.evolve(self, **{key: value for key, value in values.items() if key in known})

    def to_dict(self) -> dict[str, Any]:
        return attrs.asdict(self)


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
