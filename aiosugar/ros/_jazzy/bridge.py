"""The Jazzy ``RosBridge``: one rclpy context and one executor thread for the process."""

from __future__ import annotations

import asyncio
from typing import Any, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..abc import RosBridge
from ..errors import BridgeClosedError
from ..executors import DEFAULT_EXECUTOR, ExecutorKind, check_executor_kind
from .executor import ExecutorThread
from .inbox import Inbox
from .lifecycle import JazzyLifecycleNode
from .node import JazzyNode

_Node = TypeVar("_Node", bound=JazzyNode)


#: hidden (leading underscore) so ``ros2 node list`` does not show it
_KEEPER_NODE = "_aiosugar_bridge"

class JazzyBridge(RosBridge):
    """Owns a private rclpy ``Context`` (so it embeds beside other rclpy users) and the thread.

    ``executor`` picks what runs in the thread: ``"waitset"`` (the default: the thread owns one
    rcl wait set, see ``waitset.py``; entities and peers that come and go cannot crash it),
    ``"events"`` (rclpy's C++ EventsExecutor: known to crash the process with SIGSEGV on entity
    churn in rclpy 7.1.6) or ``"single"`` (``SingleThreadedExecutor``); any other value raises
    ``ValueError`` here. rclpy's signal handlers are not installed: the application owns
    SIGINT/SIGTERM.
    """

    def __init__(self, *, domain_id: int | None = None, executor: ExecutorKind = DEFAULT_EXECUTOR,
                 args: list[str] | None = None, stop_timeout: float = 5.0) -> None:
        self._domain_id = domain_id
        self._executor_kind: ExecutorKind = check_executor_kind(executor)
        self._args = args
        self._stop_timeout = stop_timeout
        self._context: Context | None = None
        self._thread: ExecutorThread | None = None
        self._inbox: Inbox | None = None
        self._nodes: list[JazzyNode] = []
        self._keeper: Node | None = None

    @property
    def executor(self) -> ExecutorKind:
        """The executor kind this bridge runs (``"waitset"``, ``"events"`` or ``"single"``)."""
        return self._executor_kind

    @property
    def running(self) -> bool:
        return self._thread is not None

    async def start(self) -> None:
        if self._thread is not None:
            raise BridgeClosedError("bridge already started")
        loop = asyncio.get_running_loop()
        context = Context()
        rclpy.init(args=self._args, context=context, domain_id=self._domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            thread = ExecutorThread(context, self._executor_kind, loop)
            # A hidden node, never spun, keeps the DDS participant until aclose(): the participant
            # goes with the context's last node, and destroying it while the executor thread runs
            # can deadlock (Fast DDS waits for a listener that waits for the GIL).
            self._keeper = Node(_KEEPER_NODE, context=context, enable_rosout=False,
                                start_parameter_services=False)
        except BaseException:
            context.shutdown()
            raise
        self._context, self._inbox, self._thread = context, Inbox(loop), thread
        thread.start()

    async def aclose(self) -> None:
        thread, context = self._thread, self._context
        if thread is None or context is None:
            return
        self._thread = None
        self._context = None
        try:
            await thread.stop(self._stop_timeout)
        except TimeoutError:
            context.try_shutdown()  # wakes a stuck executor; its nodes are left to the process exit
            raise
        if self._inbox is not None:
            self._inbox.close(BridgeClosedError("the ROS bridge closed before an answer came"))
        for node in list(self._nodes):
            node.destroy()
        if self._keeper is not None:
            self._keeper.destroy_node()
            self._keeper = None
        context.try_shutdown()
        context.destroy()  # the participant goes now, not when the garbage collector gets to it

    def create_node(self, name: str, namespace: str = "", **node_options: Any) -> JazzyNode:
        thread, inbox = self._running()
        rcl = Node(name, namespace=namespace or None, context=self._context, **node_options)
        return self._register(JazzyNode(rcl, inbox, self._forget), thread)

    def create_lifecycle_node(self, name: str, namespace: str = "", hooks: Any = None,
                              **node_options: Any) -> JazzyLifecycleNode:
        thread, inbox = self._running()
        rcl = LifecycleNode(name, namespace=namespace or None, context=self._context, **node_options)
        node = JazzyLifecycleNode(rcl, inbox, self._forget, hooks)
        return self._register(node, thread)

    def _register(self, node: _Node, thread: ExecutorThread) -> _Node:
        self._nodes.append(node)
        thread.add_node(node.rcl)
        return node

    def _forget(self, node: JazzyNode) -> None:
        self._nodes.remove(node)
        if self._thread is not None:
            self._thread.remove_node(node.rcl)

    def _running(self) -> tuple[ExecutorThread, Inbox]:
        if self._thread is None or self._inbox is None:
            raise BridgeClosedError("the ROS bridge is not running: use 'async with Bridge()' first")
        return self._thread, self._inbox
