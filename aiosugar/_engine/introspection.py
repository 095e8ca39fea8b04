"""Introspection over ROS: one owner's ``<node>/describe`` service (and the launcher's
``<monitor node>/describe_system``), ``aiosugar_interfaces/srv/Describe``.

A request names the JSON schema version it reads (0: the latest, ``SCHEMA_VERSION``); the
response carries the document in that version. What holds for every such server:

- answering changes nothing: the document is built from reads only (no evaluation, no expiry,
  no counter moves);
- a version the server does not have is answered ``success`` false with an ``error_msg`` naming
  the versions it has; a document that cannot be built (a bug) is answered ``success`` false with
  the error's type and first line, never left unanswered;
- the request is one ``uint32``, so no request is large; the response is bounded by
  ``MAX_JSON_CHARS`` (a larger document is refused, ``success`` false, not cut).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable
from typing import Any

from aiosugar_interfaces.srv import Describe

log = logging.getLogger("aiosugar.introspection")

#: the JSON schema version of describe documents this aiosugar writes
SCHEMA_VERSION = 1
#: the versions a server answers (0 in a request means ``SCHEMA_VERSION``)
VERSIONS = (1,)
#: the longest document a describe server sends (characters)
MAX_JSON_CHARS = 4 << 20


def plain(value: Any) -> Any:
    """``value`` as JSON-ready data: non-finite floats become None (JSON has no Infinity), tuples
    lists, anything JSON cannot hold its ``repr``."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, dict):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [plain(item) for item in value]
    return repr(value)


def reply(request: Describe.Request, build: Callable[[], dict[str, Any]], what: str) -> Describe.Response:
    """The response to ``request``: ``build()`` (the document of ``SCHEMA_VERSION``) as JSON, or
    a refusal (module docstring). ``what`` names the server in errors and logs."""
    version = int(request.version) or SCHEMA_VERSION
    if version not in VERSIONS:
        return Describe.Response(success=False, version=0, json="", error_msg=(
            f"{what} has no describe schema version {version} (it has: "
            f"{', '.join(map(str, VERSIONS))}; 0 asks for the latest)"))
    try:
        text = json.dumps(plain({"version": version, **build()}), ensure_ascii=False, allow_nan=False)
    except Exception as exc:  # a bug: answered, and logged, rather than left to the caller's deadline
        log.exception("%s: describing failed", what)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return Describe.Response(success=False, version=version, json="",
                                 error_msg=f"{what}: describing failed: {type(exc).__name__}: {first}")
    if len(text) > MAX_JSON_CHARS:
        return Describe.Response(success=False, version=version, json="", error_msg=(
            f"{what}: its description is {len(text)} characters, more than the {MAX_JSON_CHARS} a "
            "describe answer carries"))
    return Describe.Response(success=True, version=version, json=text, error_msg="")
