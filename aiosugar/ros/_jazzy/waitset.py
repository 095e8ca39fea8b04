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
  next pass at once), so a burst costs one wait per batch, not one per message. The first message
  of each ready subscription is taken before anything else, so its hand-off to the loop waits for
  no other work of the wake-up (the rest of the burst, other entities, the refill of the set).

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
from rclpy.event_handler import EventHandler
from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.task import Task
from rclpy.waitable import NumberOfEntities

from ..._core.log import RateLimitedLog

log = logging.getLogger("aiosugar.ros")
_limited = RateLimitedLog(log)

_MESSAGE_ONLY = Subscription.CallbackType.MessageOnly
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
        self.wake()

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
                # a stop and a context shut down both wake the wait through ``wake()`` (rclpy's
                # executor registers it as the context's shutdown callback), which marks the set
                # dirty: they are checked by the outer loop
                while not self._dirty:
                    entities.wait_and_dispatch()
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
        subs = _hold(held, subs)
        clients = _hold(held, clients)
        services = _hold(held, services)
        timers = _hold(held, timers)
        guards = _hold(held, [guard, *guards])
        self._waitables: list[Any] = []
        count = NumberOfEntities(len(subs), len(guards), len(timers), len(clients), len(services))
        for waitable in waitables:
            try:
                held.enter_context(waitable)
            except _rclpy.InvalidHandle:  # destroyed before it could be held: gone at the next build
                continue
            self._waitables.append(waitable)
            count += waitable.get_num_entities()
        held.enter_context(executor._context.handle)
        ws = self._wait_set = _rclpy.WaitSet(count.num_subscriptions, count.num_guard_conditions,
                                             count.num_timers, count.num_clients, count.num_services,
                                             count.num_events, executor._context.handle)
        held.callback(ws.destroy_when_not_in_use)
        #: what ``fill`` adds, in wait-set order: plain entities as (add, handle); QoS event handlers
        #: as (handler, event handle), their wait-set index noted in the handler as rclpy does;
        #: other waitables add their own entities
        self._adds = [*((ws.add_subscription, sub.handle) for sub in subs),
                      *((ws.add_client, client.handle) for client in clients),
                      *((ws.add_service, service.handle) for service in services),
                      *((ws.add_timer, timer.handle) for timer in timers),
                      *((ws.add_guard_condition, gc.handle) for gc in guards)]
        self._event_handlers: list[tuple[Any, Any]] = []
        self._other_waitables: list[Any] = []
        for waitable in self._waitables:
            event = getattr(waitable, "_EventHandler__event", None) if isinstance(waitable, EventHandler) \
                else None
            if event is not None:
                self._event_handlers.append((waitable, event))
            else:
                self._other_waitables.append(waitable)
        #: each kind's entities by rcl pointer; a ready pointer found in none belongs to a waitable
        self._sub_by = {sub.handle.pointer: (sub, sub.handle.take_message) for sub in subs}
        self._client_by = {client.handle.pointer: client for client in clients}
        self._service_by = {service.handle.pointer: service for service in services}
        self._timer_by = {timer.handle.pointer: timer for timer in timers}
        self._guard_by = {gc.handle.pointer: gc for gc in guards}
        #: only kinds the set holds are asked for; the executor's own guard (first, no callback)
        #: only ends the wait, for ``wake()``, which marks the set dirty, or a task to run
        self._ask_subs = count.num_subscriptions > 0
        self._ask_clients = count.num_clients > 0
        self._ask_services = count.num_services > 0
        self._ask_timers = count.num_timers > 0
        self._ask_guards = count.num_guard_conditions > 1
        #: events come only from waitables; rclpy's wait set lists ready events by index only
        self._event_indices = range(count.num_events)

    def fill(self) -> None:
        """Put every held entity in the wait set (``rcl_wait`` clears those that were not ready)."""
        ws = self._wait_set
        ws.clear_entities()
        for add, handle in self._adds:
            add(handle)
        if self._event_handlers:
            add_event = ws.add_event
            for handler, event in self._event_handlers:  # held: valid even if its destruction is asked
                handler._event_index = add_event(event)
        for waitable in self._other_waitables:
            try:
                waitable.add_to_wait_set(ws)
            except _rclpy.InvalidHandle:
                # its destruction was requested (the wake that follows it may still be on its
                # way): left out of this wait, and the set is rebuilt after it
                self._executor._dirty = True
            except Exception as exc:
                _failed("waitable", exc)

    def wait_and_dispatch(self) -> None:
        """Wait (the GIL released), take what is ready, then fill the wait set again.

        The first message of each ready subscription is taken first: its callback's hand-off to
        the loop is the first thing a wake-up does. The rest (the rest of a burst, timers, guards,
        responses, requests, waitables, the refill) runs after it, overlapping the loop's wake-up.
        Waitables are asked only when a ready entity is none of the plain ones or an event is ready.
        """
        ws = self._wait_set
        ws.wait(_WAIT_TIMEOUT_NS)
        get_ready = ws.get_ready_entities
        foreign = False
        more: list[tuple[Any, Any]] = []
        if self._ask_subs:
            for pointer in get_ready("subscription"):
                if (entry := self._sub_by.get(pointer)) is None:
                    foreign = True
                elif self._take_messages(*entry, 1):
                    more.append(entry)
            for entry in more:
                self._take_messages(*entry, _TAKE_BATCH - 1)
        if self._ask_timers:
            for pointer in get_ready("timer"):
                if (timer := self._timer_by.get(pointer)) is None:
                    foreign = True
                else:
                    self._call_timer(timer)
        if self._ask_guards:
            for pointer in get_ready("guard_condition"):
                if (gc := self._guard_by.get(pointer)) is None:
                    foreign = True
                elif gc.callback is not None:
                    self._call(gc.callback, "guard condition")
        if self._ask_clients:
            for pointer in get_ready("client"):
                if (client := self._client_by.get(pointer)) is None:
                    foreign = True
                else:
                    self._take_responses(client)
        if self._ask_services:
            for pointer in get_ready("service"):
                if (service := self._service_by.get(pointer)) is None:
                    foreign = True
                else:
                    self._take_requests(service)
        if foreign or self._event_ready(ws):
            for waitable in [w for w in self._waitables if self._is_ready(w, ws)]:
                self._serve_waitable(waitable)
        self.fill()

    def _event_ready(self, ws: Any) -> bool:
        is_ready = ws.is_ready
        return any(is_ready("event", index) for index in self._event_indices)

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

    def _take_messages(self, sub: Any, take: Any, count: int) -> bool:
        """Take up to ``count`` messages with ``take``; whether the last take found one."""
        msg_type, raw = sub.msg_type, sub.raw
        callback, message_only = sub._callback, sub._callback_type is _MESSAGE_ONLY
        for _ in range(count):
            try:
                msg_info = take(msg_type, raw)
            except Exception as exc:
                _failed("subscription take", exc)
                return False
            if msg_info is None:
                return False
            try:
                result = callback(msg_info[0]) if message_only else callback(*msg_info)
            except Exception as exc:
                _failed("subscription", exc)
                continue
            if result is not None and inspect.iscoroutine(result):
                self._executor.run_coroutine(result)
        return True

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
        except _rclpy.InvalidHandle:  # its destruction was asked since the fill: nothing to serve
            return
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
