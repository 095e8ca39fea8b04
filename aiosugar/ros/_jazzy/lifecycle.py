"""Lifecycle nodes whose transitions run on the loop, with ``def`` or ``async def`` hooks."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import ChangeState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from ..._core.callables import call_hook
from ..abc import LifecycleNode as LifecycleNodeABC
from .inbox import Inbox
from .node import JazzyNode
from .services import LoopService

log = logging.getLogger("aiosugar.ros")

#: Hook name run while the state machine is in each transition state.
_HOOKS = {
    State.TRANSITION_STATE_CONFIGURING: "on_configure",
    State.TRANSITION_STATE_CLEANINGUP: "on_cleanup",
    State.TRANSITION_STATE_SHUTTINGDOWN: "on_shutdown",
    State.TRANSITION_STATE_ACTIVATING: "on_activate",
    State.TRANSITION_STATE_DEACTIVATING: "on_deactivate",
    State.TRANSITION_STATE_ERRORPROCESSING: "on_error",
}


class JazzyLifecycleNode(JazzyNode, LifecycleNodeABC):
    """An rclpy ``LifecycleNode`` whose transitions are driven from the loop.

    rclpy runs transition callbacks inside the ``change_state`` service on the executor thread,
    and an invalid transition id raises out of the executor (the node then stops answering).
    Here ``change_state`` is answered on the loop: the request is checked against the transitions
    available in the current state (an invalid one gets ``success=False`` and a warning), the
    hook (``def`` or ``async def`` on ``hooks``, named ``on_configure``, ``on_activate``,
    ``on_deactivate``, ``on_cleanup``, ``on_shutdown``, ``on_error``) is awaited on the loop, and
    transitions are serialised. A hook returns ``TransitionCallbackReturn``, a bool, or None
    (success); one that raises is logged and counts as ERROR. rclpy's own handling of managed
    entities (lifecycle publishers) runs before the hook.
    """

    rcl: LifecycleNode

    def __init__(self, rcl: LifecycleNode, inbox: Inbox, on_destroy: Callable[[JazzyNode], None],
                 hooks: Any = None) -> None:
        super().__init__(rcl, inbox, on_destroy)
        self._hooks = hooks
        self._transition_lock = asyncio.Lock()
        #: called on the loop with the state's label when a transition starts (the transition
        #: state, e.g. ``activating``) and when it ends (the new primary state)
        self.state_listeners: list[Callable[[str], None]] = []
        original = rcl._service_change_state
        rcl._services.remove(original)
        service = LoopService(rcl._state_machine.service_change_state, ChangeState, original.srv_name,
                              self._on_change_state_request, original.callback_group,
                              original.qos_profile, inbox)
        rcl._service_change_state = service
        self.adopt_service(service)

    def close(self) -> None:
        """Destroy the node and its state machine: rclpy's ``LifecycleNode`` leaves the machine
        (which holds the node's handle) to the garbage collector, and until it runs the node,
        and the process's DDS participant with it, stay in the ROS graph."""
        super().close()
        self.rcl._state_machine.destroy_when_not_in_use()

    @property
    def state(self) -> LifecycleState:
        state_id, label = self.rcl._state_machine.current_state
        return LifecycleState(state_id=state_id, label=label)

    async def change_state(self, transition: int | str) -> bool:
        """Run one transition (by id or label); False when it is not valid now or its hook fails."""
        async with self._transition_lock:
            machine = self.rcl._state_machine
            transition_id = self._valid_transition(transition)
            if transition_id is None:
                shown = repr(transition)  # a peer's label: quoted in part only
                log.warning("%s: transition %s is not available in state '%s'; ignored",
                            self.fully_qualified_name,
                            shown if len(shown) <= 200 else f"{shown[:200]}... ({len(shown)} characters)",
                            self.state.label)
                return False
            initial = self.state
            machine.trigger_transition_by_id(transition_id, True)
            self._announce()  # the transition state (``activating`` ...): a slow hook shows as such
            try:
                code = await self._run_hook(initial)
            except asyncio.CancelledError:  # leave the transition state, or every later request fails
                machine.trigger_transition_by_label(TransitionCallbackReturn.FAILURE.to_label(), True)
                self._announce()
                raise
            machine.trigger_transition_by_label(code.to_label(), True)
            if code == TransitionCallbackReturn.ERROR:
                machine.trigger_transition_by_label((await self._run_hook(initial)).to_label(), True)
            self._announce()
            return code == TransitionCallbackReturn.SUCCESS

    def _announce(self) -> None:
        label = self.state.label
        for listener in list(self.state_listeners):
            try:
                listener(label)
            except Exception:
                log.exception("%s: a state listener failed", self.fully_qualified_name)

    def _valid_transition(self, transition: int | str) -> int | None:
        machine = self.rcl._state_machine
        if isinstance(transition, str):
            try:
                return machine.get_transition_by_label(transition)
            except _rclpy.RCLError:
                return None
        available = {description[0] for description in machine.available_transitions}
        return transition if transition in available else None

    async def _run_hook(self, previous: LifecycleState) -> TransitionCallbackReturn:
        name = _HOOKS.get(self.rcl._state_machine.current_state[0])
        if name is None:
            return TransitionCallbackReturn.SUCCESS
        try:
            code = getattr(self.rcl, name)(previous)  # rclpy's managed entities
            if code != TransitionCallbackReturn.SUCCESS:
                return code
            hook = getattr(self._hooks, name, None)
            if hook is None:
                return TransitionCallbackReturn.SUCCESS
            result = await call_hook(hook, previous)
        except Exception:
            log.exception("%s: %s raised; the transition fails", self.fully_qualified_name, name)
            return TransitionCallbackReturn.ERROR
        return _as_return_code(result, name)

    async def _on_change_state_request(self, request: ChangeState.Request) -> ChangeState.Response:
        transition: int | str = request.transition.label or request.transition.id
        return ChangeState.Response(success=await self.change_state(transition))


def _as_return_code(result: Any, hook: str) -> TransitionCallbackReturn:
    if result is None or result is True:
        return TransitionCallbackReturn.SUCCESS
    if result is False:
        return TransitionCallbackReturn.FAILURE
    if isinstance(result, TransitionCallbackReturn):
        return result
    log.error("%s returned %r: expected TransitionCallbackReturn, bool or None; treated as ERROR",
              hook, result)
    return TransitionCallbackReturn.ERROR
