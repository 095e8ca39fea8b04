"""An rclpy executor that is one wait set, owned and served by the bridge's executor thread.

What it guarantees, by construction:

- Every rcl entity it waits on or takes from is held ("entered", rclpy's handle context) from the
  moment the wait set is built until it is rebuilt, so an entity destroyed from another thread
  (``Node.destroy_*``, ``destroy_node``, a closed subscription or action server) stays valid until
  the wait returns; rclpy then destroys it when the thread lets go of it, before the next build.
- Every change of the entity set (``Node.create_*``/``destroy_*``, ``add_waitable``,
  ``add_node``/``remove_node``) calls ``wake()``, which marks the set dirty and triggers the
  executor's guard condition: the wait returns and the set is rebuilt before the next wait.
  Messages alone never rebuild it.
- Only the thread that serves the wait set touches it; DDS threads never call into Python (no rmw
  listener callbacks are installed, unlike rclpy 7.1.6's EventsExecutor).
- Each wake-up takes everything that is ready (up to ``_TAKE_BATCH`` per entity, the rest on the
  next pass at once), so a burst costs one wait per batch, not one per message.

Callbacks run on the serving thread. A callback that raises is logged (rate-limited) and the
executor keeps serving; a callback that returns a coroutine is driven as an rclpy ``Task`` on the
same thread (rclpy's own executors do the same), resumed whenever the executor wakes.
Callback groups are not consulted: every callback runs on the one thread, in take order.
"""

from __future__ import annotations

import inspect
import logging
import threading
from contextlib import ExitStack
from typing import Any

from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.task import Task
from rclpy.waitable import NumberOfEntities

from ..._core.log import RateLimitedLog

log = logging.getLogger("aiosugar.ros")
_limited = RateLimitedLog(log)

#: at most this many messages, responses or requests are taken from one entity per wake-up
_TAKE_BATCH = 256
#: a wait with nothing ready ends after this long and waits again (a stop wakes it at once)
_WAIT_TIMEOUT_NS = 3600 * 10**9


class WaitSetExecutor(Executor):
    """Serves the entities of its nodes from one rcl wait set; see the module docstring."""

    def __init__(self, *, context: Context) -> None:
        self._dirty = True
        self._stopping = threading.Event()
        super().__init__(context=context)

    # Every entity change of rclpy nodes reaches one of these three.

    def wake(self) -> None:
        self._dirty = True
        super().wake()

    def add_node(self, node: Any) -> bool:
        self._dirty = True
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        self._dirty = True
        super().remove_node(node)

    def stop(self) -> None:
        """Make ``serve`` return soon (callable from any thread)."""
        self._stopping.set()
        super().wake()

    def serve(self) -> None:
        """Wait and dispatch until ``stop()`` or the context shuts down.

        An exception while building the wait set or waiting is raised to the caller (who may call
        ``serve`` again); exceptions of callbacks are logged here.
        """
        while not self._stopping.is_set() and self._context.ok():
            with ExitStack() as held:
                self._dirty = False  # before collecting: a change while collecting marks it again
                entities = _Entities(self, held)
                entities.fill()
                while not self._dirty and not self._stopping.is_set():
                    entities.wait_and_dispatch()
                    if not self._context.ok():
                        return
                    self._run_tasks()

    def run_coroutine(self, coro: Any) -> None:
        """Drive ``coro`` on this thread: now until it first suspends, then on every wake-up."""
        task = Task(coro, executor=self)
        task()
        if task.done():
            _log_task_failure(task)
        else:
            with self._tasks_lock:
                self._tasks.append((task, None, None))

    def _run_tasks(self) -> None:
        if not self._tasks:
            return
        with self._tasks_lock:
            tasks = list(self._tasks)
        for task, _entity, _node in tasks:
            if not task.done() and not task.executing():
                task()
        with self._tasks_lock:
            pending = []
            for entry in self._tasks:
                if entry[0].done():
                    _log_task_failure(entry[0])
                else:
                    pending.append(entry)
            self._tasks = pending


def _log_task_failure(task: Task) -> None:
    if not task.cancelled() and task.exception() is not None:
        exc = task.exception()
        _limited.log(logging.ERROR, "task", "an rclpy callback coroutine raised %r", exc, exc_info=exc)


def _failed(what: str, exc: BaseException) -> None:
    _limited.log(logging.ERROR, what, "rclpy %s callback raised %r; the executor keeps serving", what, exc,
                 exc_info=exc)


class _Entities:
    """One build of the wait set: the entities held for it, and their dispatch."""

    def __init__(self, executor: WaitSetExecutor, held: ExitStack) -> None:
        self._executor = executor
        guard = executor._guard
        assert guard is not None, "the executor was shut down"
        subs: list[Any] = []
        clients: list[Any] = []
        services: list[Any] = []
        timers: list[Any] = []
        guards: list[Any] = []
        waitables: list[Any] = []
        for node in executor.get_nodes():
            subs.extend(node.subscriptions)
            clients.extend(node.clients)
            services.extend(node.services)
            timers.extend(node.timers)
            guards.extend(node.guards)
            waitables.extend(node.waitables)
        self._subs = _hold(held, subs)
        self._clients = _hold(held, clients)
        self._services = _hold(held, services)
        self._timers = _hold(held, timers)
        self._guards = _hold(held, [guard, *guards])
        self._waitables = []
        count = NumberOfEntities(len(self._subs), len(self._guards), len(self._timers), len(self._clients),
                                 len(self._services))
        for waitable in waitables:
            try:
                held.enter_context(waitable)
            except _rclpy.InvalidHandle:  # destroyed before it could be held: gone at the next build
                continue
            self._waitables.append(waitable)
            count += waitable.get_num_entities()
        held.enter_context(executor._context.handle)
        self._wait_set = _rclpy.WaitSet(count.num_subscriptions, count.num_guard_conditions, count.num_timers,
                                        count.num_clients, count.num_services, count.num_events,
                                        executor._context.handle)
        held.callback(self._wait_set.destroy_when_not_in_use)
        #: events come only from waitables; rclpy's wait set lists ready events by index only
        self._event_indices = range(count.num_events)
        #: the handles, in wait-set order, and each kind's entities by rcl pointer
        self._sub_handles = [sub.handle for sub in self._subs]
        self._client_handles = [client.handle for client in self._clients]
        self._service_handles = [service.handle for service in self._services]
        self._timer_handles = [timer.handle for timer in self._timers]
        self._guard_handles = [gc.handle for gc in self._guards]
        self._sub_by = {sub.handle.pointer: sub for sub in self._subs}
        self._client_by = {client.handle.pointer: client for client in self._clients}
        self._service_by = {service.handle.pointer: service for service in self._services}
        self._timer_by = {timer.handle.pointer: timer for timer in self._timers}
        #: the executor's own guard (first; no callback) only wakes the wait
        self._guard_by = {gc.handle.pointer: gc for gc in self._guards}
        #: the rcl pointers of every plain (non-waitable) entity
        self._plain = {*self._sub_by, *self._client_by, *self._service_by, *self._timer_by, *self._guard_by}

    def fill(self) -> None:
        """Put every held entity in the wait set (``rcl_wait`` clears those that were not ready)."""
        ws = self._wait_set
        ws.clear_entities()
        for handle in self._sub_handles:
            ws.add_subscription(handle)
        for handle in self._client_handles:
            ws.add_client(handle)
        for handle in self._service_handles:
            ws.add_service(handle)
        for handle in self._timer_handles:
            ws.add_timer(handle)
        for handle in self._guard_handles:
            ws.add_guard_condition(handle)
        for waitable in self._waitables:
            try:
                waitable.add_to_wait_set(ws)
            except _rclpy.InvalidHandle:
                # its destruction was requested (the wake that follows it may still be on its
                # way): left out of this wait, and the set is rebuilt after it
                self._executor._dirty = True
            except Exception as exc:
                _failed("waitable", exc)

    def wait_and_dispatch(self) -> None:
        """Wait (the GIL released), note what is ready, fill the wait set again, then take.

        The refill comes before the takes, so the thread goes back to waiting, and lets go of the
        GIL, as soon as its last hand-off to the loop is posted.
        """
        ws = self._wait_set
        ws.wait(_WAIT_TIMEOUT_NS)
        subs = ws.get_ready_entities("subscription")
        clients = ws.get_ready_entities("client")
        services = ws.get_ready_entities("service")
        timers = ws.get_ready_entities("timer")
        guards = ws.get_ready_entities("guard_condition")
        # Ready entities that are none of the plain ones belong to a waitable (action clients and
        # servers, QoS event handlers): only then are the waitables asked.
        is_ready, plain = ws.is_ready, self._plain
        ready = (subs, clients, services, timers, guards)
        for_waitables = (not all(map(plain.issuperset, ready))
                         or any(is_ready("event", index) for index in self._event_indices))
        ready_waitables = [w for w in self._waitables if self._is_ready(w, ws)] if for_waitables else []
        self.fill()
        for pointer in timers:
            if (timer := self._timer_by.get(pointer)) is not None:
                self._call_timer(timer)
        for pointer in subs:
            if (sub := self._sub_by.get(pointer)) is not None:
                self._take_messages(sub)
        for pointer in guards:
            if (gc := self._guard_by.get(pointer)) is not None and gc.callback is not None:
                self._call(gc.callback, "guard condition")
        for pointer in clients:
            if (client := self._client_by.get(pointer)) is not None:
                self._take_responses(client)
        for pointer in services:
            if (service := self._service_by.get(pointer)) is not None:
                self._take_requests(service)
        for waitable in ready_waitables:
            self._serve_waitable(waitable)

    @staticmethod
    def _is_ready(waitable: Any, ws: Any) -> bool:
        try:
            return bool(waitable.is_ready(ws))  # also notes, in the waitable, what take_data takes
        except Exception as exc:
            _failed("waitable", exc)
            return False

    def _call(self, fn: Any, what: str, *args: Any) -> None:
        try:
            result = fn(*args)
        except Exception as exc:
            _failed(what, exc)
            return
        if inspect.iscoroutine(result):
            self._executor.run_coroutine(result)

    def _call_timer(self, timer: Any) -> None:
        try:
            if not timer.handle.is_timer_ready():  # a cancelled timer can be reported ready
                return
            timer.handle.call_timer()
        except Exception as exc:
            _failed("timer", exc)
            return
        self._call(timer.callback, "timer")

    def _take_messages(self, sub: Any) -> None:
        handle, msg_type, raw = sub.handle, sub.msg_type, sub.raw
        callback = sub.callback
        message_only = sub._callback_type is Subscription.CallbackType.MessageOnly
        for _ in range(_TAKE_BATCH):
            try:
                msg_info = handle.take_message(msg_type, raw)
            except Exception as exc:
                _failed("subscription take", exc)
                return
            if msg_info is None:
                return
            try:
                result = callback(msg_info[0]) if message_only else callback(*msg_info)
            except Exception as exc:
                _failed("subscription", exc)
                continue
            if result is not None and inspect.iscoroutine(result):
                self._executor.run_coroutine(result)

    def _take_responses(self, client: Any) -> None:
        for _ in range(_TAKE_BATCH):
            try:
                header, response = client.handle.take_response(client.srv_type.Response)
            except Exception as exc:
                _failed("client take", exc)
                return
            if header is None:
                return
            try:
                future = client.get_pending_request(header.request_id.sequence_number)
            except KeyError:  # the caller gave up on this request
                continue
            try:
                future.set_result(response)
            except Exception as exc:
                _failed("client future", exc)

    def _take_requests(self, service: Any) -> None:
        for _ in range(_TAKE_BATCH):
            try:
                request, header = service.handle.service_take_request(service.srv_type.Request)
            except Exception as exc:
                _failed("service take", exc)
                return
            if header is None:
                return
            try:
                response = service.callback(request, service.srv_type.Response())
                if inspect.iscoroutine(response):
                    self._executor.run_coroutine(_respond_later(service, response, header))
                else:
                    service.send_response(response, header)
            except Exception as exc:
                _failed("service", exc)

    def _serve_waitable(self, waitable: Any) -> None:
        try:
            data = waitable.take_data()
            for future in waitable._futures:
                future._set_executor(self._executor)
            coro = waitable.execute(data)
        except Exception as exc:
            _failed("waitable", exc)
            return
        self._executor.run_coroutine(coro)


async def _respond_later(service: Any, response: Any, header: Any) -> None:
    service.send_response(await response, header)


def _hold(held: ExitStack, entities: list[Any]) -> list[Any]:
    """The entities whose handle could be entered (the others were destroyed meanwhile)."""
    kept = []
    for entity in entities:
        try:
            held.enter_context(entity.handle)
        except _rclpy.InvalidHandle:
            continue
        kept.append(entity)
    return kept
