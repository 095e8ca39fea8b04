"""What a recipe set on a component after constructing it, so that it travels to its process.

A component process constructs its component again from the constructor arguments (its
``__init__`` runs there). Every public attribute (no leading underscore) that differs, when the
component is sent, from what the constructor left — assigned anew (``main_srv_name = ...``, an
instance's own ``max_request_bytes``), changed in place (``inputs.append(...)``), or set by the
launcher (its ``config_file``) — is sent with it and set on the new instance after its
``__init__``, so the component runs with the same state in any process.

"What the constructor left" is a digest of each public attribute's pickle, taken when the
outermost ``__init__`` returns. An attribute whose value cannot be pickled is constructed again
in the process; one assigned or changed after construction that cannot be pickled (a lambda
appended to ``run_listeners``) is refused when the component is sent (``ValueError`` naming it),
never dropped.

``node_name`` is the component's identity, set by its constructor only (its status and main
service names derive from it): setting it afterwards raises ``AttributeError`` in any placement.

While a launcher runs a component in a process of its own, the launcher's object is only its
declaration: a public attribute set on it then is refused (``RuntimeError``) rather than lost,
and what is changed in place on it is named (``moved``) when the process is respawned, which
runs as its predecessor did.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
from collections.abc import Callable
from typing import Any

#: the instance attribute holding the digests taken at construction
SNAPSHOT = "_declared_snapshot"
#: the instance attribute holding the public names assigned after construction
ASSIGNED = "_declared_assigned"
#: public attributes only the constructor sets: the component's identity
FIXED = frozenset({"node_name"})
#: the instance attribute holding, while a launcher runs the component in a process of its own,
#: the digests taken when it started
_ELSEWHERE = "_declared_elsewhere"
#: the instance attribute counting the ``__init__`` calls under way
_DEPTH = "_declared_init_depth"
#: the instance attribute set while digests are taken (a nested pickle of the instance, from
#: one of its own attributes, then leaves its changed attributes out: no digest recursion)
DIGESTING = "_declared_digesting"


def wrap_init(init: Callable[..., None]) -> Callable[..., None]:
    """``init`` taking the snapshot when the outermost ``__init__`` of an instance returns."""
    if getattr(init, "__aiosugar_declared__", False):
        return init

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        state = self.__dict__
        state[_DEPTH] = state.get(_DEPTH, 0) + 1
        try:
            init(self, *args, **kwargs)
        finally:
            state[_DEPTH] -= 1
        if state[_DEPTH] == 0:
            del state[_DEPTH]
            state[SNAPSHOT] = digests(self)
            state[ASSIGNED] = set()

    __init__.__aiosugar_declared__ = True  # type: ignore[attr-defined]
    return __init__


def note_assignment(instance: Any, name: str) -> None:
    """Record that public attribute ``name`` was assigned after construction; ``RuntimeError``
    while the component runs in a process of its own (see ``mark_elsewhere``)."""
    if name.startswith("_"):
        return
    assigned = instance.__dict__.get(ASSIGNED)
    if name in FIXED and assigned is not None:
        raise AttributeError(f"component '{instance.node_name}': '{name}' is set by the constructor only "
                             f"(what is derived from it, its status and main service names, would "
                             f"disagree): construct the component with the name it is to have")
    if _ELSEWHERE in instance.__dict__:
        raise RuntimeError(f"component '{instance.node_name}' runs in a process of its own: '{name}' set "
                           "on this object would not reach it; set it before 'async with launcher', "
                           "change its configuration with set_param / reconfigure, or call its actions "
                           "with launcher.execute")
    if assigned is not None:
        assigned.add(name)


def mark_elsewhere(instance: Any, elsewhere: bool) -> None:
    """Whether ``instance`` runs in a process of its own now (then it refuses public assignments,
    and ``moved`` names what is changed in place on it meanwhile)."""
    if elsewhere:
        instance.__dict__[_ELSEWHERE] = digests(instance)
    else:
        instance.__dict__.pop(_ELSEWHERE, None)


def moved(instance: Any, skip: frozenset[str] = frozenset()) -> list[str]:
    """The public attributes changed (in place: assignments are refused) since ``instance``
    was marked as running in a process of its own ([] when it is not)."""
    started: dict[str, bytes | None] | None = instance.__dict__.get(_ELSEWHERE)
    if started is None:
        return []
    now = digests(instance, skip)
    return sorted(name for name, digest in now.items() if started.get(name, b"") != digest)


def public(instance: Any, skip: frozenset[str]) -> dict[str, Any]:
    return {name: value for name, value in vars(instance).items()
            if not name.startswith("_") and name not in skip}


def digests(instance: Any, skip: frozenset[str] = frozenset()) -> dict[str, bytes | None]:
    """Each public attribute's pickle digest (None for one that does not pickle)."""
    instance.__dict__[DIGESTING] = True
    try:
        return {name: _digest(value) for name, value in public(instance, skip).items()}
    finally:
        del instance.__dict__[DIGESTING]


def changed(instance: Any, skip: frozenset[str], owner: str) -> dict[str, Any]:
    """The public attributes that differ from what construction left (all of them for an
    instance without a snapshot: one whose ``__init__`` was not wrapped); ``ValueError`` naming
    ``owner`` and the attribute for one assigned after construction that cannot be pickled."""
    snapshot: dict[str, bytes | None] | None = instance.__dict__.get(SNAPSHOT)
    assigned: set[str] = instance.__dict__.get(ASSIGNED, set())
    now = digests(instance, skip)
    found: dict[str, Any] = {}
    for name, digest in now.items():
        before = None if snapshot is None else snapshot.get(name, b"")
        if digest is None:
            if name in assigned or (snapshot is not None and snapshot.get(name, b"") is not None):
                raise ValueError(f"component '{owner}': its attribute '{name}' was set or changed after "
                                 f"construction and cannot be sent to its process: "
                                 f"{_why(getattr(instance, name))}")
            continue  # it did not pickle after construction either: constructed again there
        if snapshot is None or digest != before or name in assigned:
            found[name] = getattr(instance, name)
    return found


def _digest(value: Any) -> bytes | None:
    try:
        return hashlib.blake2b(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL), digest_size=16).digest()
    except Exception:  # whatever the value's own __reduce__ raises: it does not travel
        return None


def _why(value: Any) -> str:
    try:
        pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return "it does not pickle"
