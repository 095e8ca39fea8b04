"""What a component's results and trigger data look like in the launcher: one rule, every placement.

A component may run in the launcher's process or in a process of its own; what its actions
return reaches the recipe (``Launcher.execute``, ``Launcher.wait_for``'s ``run.results``) as the
same thing either way, because it is converted by the same rule in both placements:

- ``None``, ``bool``, ``int``, ``float`` and ``str`` arrive as they were returned;
- a ROS message arrives as a message of its type with the same fields (from a component
  process: serialised by rclpy there, rebuilt here);
- any other value arrives as what JSON makes of it, ``json.loads(json.dumps(value))``: lists
  and tuples arrive as lists, dicts as dicts whose keys are strings (``{1: "a"}`` arrives as
  ``{"1": "a"}``), nested at any depth;
- a value that is neither (a set, a NumPy array, a user's object, a message inside a list) is
  refused: the action's outcome is a ``ResultNotSendableError`` (``launcher.execute`` raises
  it), naming the component, the action and the value's type, in both placements.

The rule applies to every action a component runs (its events' actions and
``Launcher.execute`` of its methods), and to nothing else: the Monitor's and the launcher's own
actions run in the launcher's process wherever the components are, and their results are never
converted. The messages of a run's trigger (``run.data``) are the messages themselves in both
placements: from a component process they are serialised by rclpy with the run's report and
rebuilt as message objects of their types.

On a control line (``encode`` / ``decode``) a value travels as ``{"json": value}`` or, for a
message, ``{"msg": "pkg/msg/Name", "cdr": "<base64 of its serialised bytes>"}``.
"""

from __future__ import annotations

import base64
import json
from typing import Any

from aiosugar._core.exceptions import RemoteActionError, ResultNotSendableError
from aiosugar._engine.outcomes import ActionOutcome
from aiosugar.ros.messages import from_bytes, is_message, to_bytes

#: values that are their own JSON round trip
_PLAIN = (type(None), bool, int, float, str)


def crossed(value: Any, component: str, action: str) -> Any:
    """``value`` as it arrives from a component (see the module docstring);
    ``ResultNotSendableError`` naming ``component`` and ``action`` when it cannot cross."""
    if type(value) in _PLAIN or is_message(value):
        return value
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError, RecursionError) as exc:
        raise not_sendable(value, component, action, exc) from None


def not_sendable(value: Any, component: str, action: str, why: BaseException | str) -> ResultNotSendableError:
    reason = why if isinstance(why, str) else f"{type(why).__name__}: {why}"
    return ResultNotSendableError(
        ResultNotSendableError.__name__,
        f"component '{component}': the result of action '{action}' ({type(value).__name__}) cannot cross a "
        f"process: a component action returns None, a bool, a number, a string, a ROS message, or "
        f"lists and dicts (string keys) of the first four ({reason})")


def cross(outcome: ActionOutcome, component: str, action: str | None = None) -> ActionOutcome:
    """Make ``outcome``'s result what it is from anywhere (``crossed``), in place: a result that
    cannot cross makes the outcome that ``ResultNotSendableError`` (naming ``action``, by default
    the outcome's: a run names its actions, ``execute`` the method, as a component process does)."""
    if outcome.ok:
        try:
            outcome.result = crossed(outcome.result, component, action or outcome.action)
        except ResultNotSendableError as exc:
            outcome.result, outcome.error = None, exc
    return outcome


def encode(value: Any) -> dict[str, Any]:
    """A crossed value (``crossed``) as a control line carries it."""
    if is_message(value):
        msg_type, data = to_bytes(value)
        return {"msg": msg_type, "cdr": base64.b64encode(data).decode("ascii")}
    return {"json": value}


def decode(fields: Any) -> Any:
    """The value ``encode`` made ``fields`` of; ``ValueError`` (or ``UnknownTypeError``, a
    ``ValueError`` too) when they are malformed or name a message type not installed here."""
    if not isinstance(fields, dict):
        raise ValueError(f"an encoded value is an object, not {type(fields).__name__}")
    if "msg" in fields:
        try:
            data = base64.b64decode(str(fields["cdr"]), validate=True)
        except (KeyError, ValueError) as exc:
            raise ValueError(f"malformed message bytes: {exc!r}") from None
        return from_bytes(str(fields["msg"]), data)
    if "json" in fields:
        return fields["json"]
    raise ValueError(f"an encoded value has 'json' or 'msg', not {sorted(fields)}")


def encode_error(error: BaseException) -> dict[str, str]:
    """An error as a control line carries it: its type's name and its message."""
    if isinstance(error, RemoteActionError):  # already an error of another process: keep its kind
        return {"type": error.kind, "message": str(error).removeprefix(f"{error.kind}: ")}
    return {"type": type(error).__name__, "message": str(error)}


def remote_error(kind: str, message: str) -> RemoteActionError:
    """The error of another process, as its control line reported it: a ``RemoteActionError``
    whose ``kind`` is the type's name there (a ``ResultNotSendableError`` for a result that
    could not cross, as it is in the launcher's process)."""
    if kind == ResultNotSendableError.__name__:
        return ResultNotSendableError(kind, message)
    return RemoteActionError(kind, message)
