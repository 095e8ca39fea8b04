"""Prebuilt actions: publish, call a service, send an action goal, change a component's
parameters or configuration (system actions), start, stop and restart a component (lifecycle
actions), shut the system down, log.

They run on the owner's ROS node (in a launched system that owner is the Monitor). A
``SystemAction`` declared in a recipe is bound to an owner's node when the owner's engine takes
it: its publishers and clients are created then, once, and reused by every run.
"""

from ._component.system_actions import (
    ComponentMethodAction,
    LifecycleAction,
    ShutdownAction,
    SystemAction,
    log,
    publish_message,
    reconfigure,
    restart,
    send_action_goal,
    send_srv_request,
    shutdown,
    start,
    stop,
    trigger_action_server,
    trigger_service,
    update_parameter,
    update_parameters,
)

__all__ = [
    "ComponentMethodAction",
    "LifecycleAction",
    "ShutdownAction",
    "SystemAction",
    "log",
    "publish_message",
    "reconfigure",
    "restart",
    "send_action_goal",
    "send_srv_request",
    "shutdown",
    "start",
    "stop",
    "trigger_action_server",
    "trigger_service",
    "update_parameter",
    "update_parameters",
]
