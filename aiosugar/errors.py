"""Every error aiosugar raises on purpose, in one hierarchy.

Each class also derives from the built-in exception a caller would catch without knowing
aiosugar (``RuntimeError``, ``TimeoutError``, ``ValueError``, ``LookupError``), so
``except TimeoutError`` keeps working; ``except AiosugarError`` catches all of them::

    AiosugarError
    ├── BridgeError                  the rclpy bridge (aiosugar.ros.errors)
    │   ├── BridgeClosedError        + RuntimeError: the bridge is not running
    │   ├── UnknownTypeError         + ValueError: no installed interface of that name
    │   ├── TopicTypeError           + TypeError: a topic this process already has as another type
    │   ├── GraphTimeoutError        + TimeoutError: the ROS graph did not reach a state in time
    │   │   └── ServiceUnavailableError  no server before the deadline
    │   ├── CallTimeoutError         + TimeoutError: no response before the deadline
    │   ├── ServerLostError          every server that had the request left the graph
    │   │   └── GoalLostError        the server of an accepted goal left the graph
    │   ├── GoalRejectedError        the action server refused the goal
    │   └── GoalFailedError          the goal ended aborted or canceled
    ├── EngineStoppedError           + RuntimeError: the engine is not running
    ├── MissingTriggerData           + LookupError: a dynamic argument had no valid message
    ├── ComponentStateError          + RuntimeError: a method called in a state it does not run in
    ├── ConfigError                  + ValueError, TypeError: a config value refused, by key path
    ├── RemoteActionError            + RuntimeError: an action failed in another process
    │   └── ResultNotSendableError   + TypeError: a component action's result cannot cross a process
    ├── ProcessExitedError           + RuntimeError: a component's process ended while needed
    └── BringupError                 + RuntimeError: the system could not be brought up
        └── NameConflictError        nodes of the launcher's names already run in the domain

Bad arguments in a recipe raise the built-in ``TypeError``/``ValueError`` at once, with a message
naming what was wrong; they are not part of this hierarchy. Errors raised by user code (an
action, a condition, a hook) reach the caller as they were raised, or, from another process, as
a ``RemoteActionError`` whose ``kind`` is the original type's name.
"""

from ._core.exceptions import (
    AiosugarError,
    BringupError,
    ComponentStateError,
    ConfigError,
    EngineStoppedError,
    MissingTriggerData,
    NameConflictError,
    ProcessExitedError,
    RemoteActionError,
    ResultNotSendableError,
)
from .ros.errors import (
    BridgeClosedError,
    BridgeError,
    CallTimeoutError,
    GoalFailedError,
    GoalLostError,
    GoalRejectedError,
    GraphTimeoutError,
    ServerLostError,
    ServiceUnavailableError,
    TopicTypeError,
    UnknownTypeError,
)

__all__ = [
    "AiosugarError",
    "BridgeClosedError",
    "BridgeError",
    "BringupError",
    "CallTimeoutError",
    "ComponentStateError",
    "ConfigError",
    "EngineStoppedError",
    "GoalFailedError",
    "GoalLostError",
    "GoalRejectedError",
    "GraphTimeoutError",
    "MissingTriggerData",
    "NameConflictError",
    "ProcessExitedError",
    "RemoteActionError",
    "ResultNotSendableError",
    "ServerLostError",
    "ServiceUnavailableError",
    "TopicTypeError",
    "UnknownTypeError",
]
