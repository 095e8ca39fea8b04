"""The event engine of one owner: blackboard, per-topic index, evaluation, action runs, outcomes.

One engine per owner (the Monitor, each component). It is driven by one loop: messages are fed on
the loop (the bridge's hand-off calls ``feed``), so the blackboard and every event's state have a
single writer and need no locks. Evaluation runs inline in ``feed``; triggered actions run as tasks
of the engine's task group, so a slow action never delays evaluation. Deadline events
(``topic.silent_for``) are forward-only deadlines on the loop (``aiosugar._core.deadline``),
pushed by the topic's messages. Callable events are polled by one loop timer per check rate
(``_Ticker``, on the tick grid of ``aiosugar._core.ticks``), not one task per event.

This module is longer than most because the engine's evaluation path (feed → blackboard → index →
condition → trigger) is kept in one place on purpose: it is the hot path, and its single-writer
argument is easiest to check when every write to an event's state is in this file. Running an
event's actions is in ``runner``, the blackboard in ``blackboard``, the outcomes in ``outcomes``.
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import json
import logging
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable, Mapping
from typing import Any

import anyio
from anyio.abc import TaskGroup

from aiosugar._core.callables import is_pending
from aiosugar._core.deadline import Deadline
from aiosugar._core.exceptions import EngineStoppedError
from aiosugar._core.log import RateLimitedLog
from aiosugar._core.resources import AsyncResource
from aiosugar._core.ticks import Ticker
from aiosugar._engine.action import Action, ActionBinder
from aiosugar._engine.blackboard import Blackboard, Entry
from aiosugar._engine.events import Event
from aiosugar._engine.listeners import RunListeners
from aiosugar._engine.outcomes import ActionOutcome, EventRun, EventStats, Trigger
from aiosugar._engine.owner import Owner
from aiosugar._engine.runner import EventRunner, run_action
from aiosugar._engine.topics import Topic, resolve_name
from aiosugar._engine.waiters import RunWaiters
from aiosugar.ros.abc import RosNode, Subscription

log = logging.getLogger("aiosugar.engine")
_limited = RateLimitedLog(log)


class _Watch:
    """One event as this engine evaluates it: resolved keys, idempotency record, edge state."""

    def __init__(self, event: Event, actions: list[Action], keys: dict[str, str],
                 arg_topics: list[tuple[Topic, str]]) -> None:
        self.event = event
        self.actions = actions
        #: condition topic name → blackboard key
        self.keys = keys
        #: the topic name when the condition reads one topic only (the fast path of evaluation)
        self.single = next(iter(keys)) if len(keys) == 1 else None
        #: condition topic name → the longest TTL its leaves give it (data older is not passed on)
        self.ttl: dict[str, float] = {}
        for topic in event.topics():
            self.ttl[topic.name] = max(topic.data_timeout, self.ttl.get(topic.name, 0.0))
        #: topics read only by dynamic action arguments, with their keys
        self.arg_topics = arg_topics
        #: key → reception id that last fired this event (a merged record: one per topic)
        self.processed: dict[str, int] = {}
        self.edge = False
        self.last_msg: Any = None
        self.stats = EventStats()
        self.runner: EventRunner | None = None
        #: the deadline of a deadline event (``topic.silent_for``), None for other events
        self.deadline: Deadline | None = None
        #: the running evaluation of an ``async def`` callable (the event skips ticks meanwhile)
        self.polling: asyncio.Task[None] | None = None
        #: ticks skipped by the running evaluation, logged when it ends
        self.skipped = 0


class _Ticker:
    """Polls the callable events of one engine that share a check rate, on one grid of loop time.

    One ``Ticker`` (a ``call_at`` chain) serves the whole group: one loop wake-up per tick for
    every event of the rate, not one per event. Sync callables run inline in the timer callback
    (no task, no generator). The grid is the multiples of the period in loop time, so same-rate
    groups of other engines in the process wake with this one; it does not drift, and after an
    overrun the missed ticks are skipped (logged at debug), not run as a burst. An event whose
    ``async def`` callable still runs skips the tick; the others are not delayed by it. Events
    that became inert (or whose engine stopped) leave the group; an empty group is disarmed.
    """

    __slots__ = ("_poll", "_ticker", "watches")

    def __init__(self, period: float, poll: Callable[[_Watch], None], name: str) -> None:
        self.watches: list[_Watch] = []
        self._poll = poll
        self._ticker = Ticker(period, self._fire, name, log)

    @property
    def period(self) -> float:
        return self._ticker.period

    def add(self, watch: _Watch) -> None:
        self.watches.append(watch)
        self._ticker.start()

    def _fire(self) -> None:
        try:
            for watch in tuple(self.watches):  # a callable may add events to the group
                runner = watch.runner
                if watch.polling is not None:  # stays in the group until it ends, so stop() finds it
                    watch.skipped += 1
                elif runner is None or runner.inert:
                    self.watches.remove(watch)
                else:
                    self._poll(watch)
        finally:  # an error (the loop's handler logs it) must not end the group's polling
            if not self.watches:
                self._ticker.stop()

    def stop(self) -> list[asyncio.Task[None]]:
        """Disarm and cancel the running evaluations; returns them, to be awaited."""
        self._ticker.stop()
        running = []
        for watch in self.watches:
            task = watch.polling
            if task is not None:
                task.cancel()
                running.append(task)
                # reset here: a task cancelled before its first step never runs its ``finally``
                watch.polling, watch.skipped = None, 0
        self.watches.clear()
        return running


#: the topic on which every engine with a node (and tracing on) publishes each completed run as an
#: ``aiosugar_interfaces/msg/RunTrace``, while something subscribes to it (``aiosugar trace``)
RUNS_TOPIC = "/aiosugar/runs"


class EventEngine(Owner, AsyncResource):
    """Evaluates events over the owner's blackboard and runs their actions.

    ``node`` (a bridge node) makes the engine subscribe to the topics its events need and publish
    an ``aiosugar_interfaces/msg/ActionTrace`` per action run on ``~/action_trace`` and an
    ``aiosugar_interfaces/msg/RunTrace`` per completed run on ``RUNS_TOPIC``, each only while a
    subscription is matched with it (``trace=False``: neither publisher is made); without one, feed
    messages yourself with ``feed(topic, msg)``. Topic names resolve in the node's namespace
    (or ``namespace``). Sync actions run in worker threads, at most ``sync_workers`` at a time.
    Leaving ``async with`` (``aclose``) cancels running actions and waits up to ``shutdown_grace`` seconds.
    ``clock`` (monotonic seconds) ages blackboard entries and times deadlines; replace it to test
    TTLs (deadline timers sleep on the loop's clock, so a replaced clock should advance like it,
    e.g. the loop's own ``time`` shifted by the test). ``on_outcome`` is called with every action's
    outcome as soon as it is known, before it is traced, reported in a run or returned by
    ``execute`` (it may replace the outcome's result or error), ``on_run`` with every completed run
    and ``on_discard`` with every trigger a busy policy dropped or replaced (on the loop; they must
    not block). ``unsubscribed``: topic keys the engine does not subscribe to (the caller feeds them).
    Actions are bound to this owner when added or executed (``ActionBinder``: system actions to
    ``node``, once each; ``rebind`` is the owner's own binding, applied first).

    A deadline event (``Event(topic.silent_for(s))``) is armed when the engine starts (or when it
    is added to a running engine): it fires once ``s`` seconds after the last message of the topic,
    or after the start if none came, and is re-armed by the next message. Its trigger carries the
    topic's last message if still within its ``data_timeout`` (otherwise actions reading it get
    ``MissingTriggerData``), no receptions (``trigger.id`` is ""), and ``stats.evaluations`` counts
    the timer's expiries.
    """

    def __init__(self, node: RosNode | None = None, *, owner: str | None = None, namespace: str = "/",
                 sync_workers: int = 10, shutdown_grace: float = 5.0, trace: bool = True,
                 clock: Callable[[], float] = time.monotonic,
                 on_outcome: Callable[[ActionOutcome], None] | None = None,
                 on_run: Callable[[EventRun], None] | None = None,
                 on_discard: Callable[[Trigger], None] | None = None,
                 unsubscribed: Iterable[str] = (),
                 rebind: Callable[[Action], Action] | None = None) -> None:
        if sync_workers < 1:
            raise ValueError(f"sync_workers must be >= 1, not {sync_workers}")
        self.node = node
        self.owner = owner or (node.fully_qualified_name if node else "engine")
        self._namespace = node.namespace if node else namespace
        self._node_name = node.name if node else "aiosugar"
        self._limiter = anyio.CapacityLimiter(sync_workers)
        self._grace = shutdown_grace
        self._tracing = trace and node is not None
        self._clock = clock
        self._board = Blackboard()
        self._watches: dict[str, _Watch] = {}
        self._index: dict[str, list[_Watch]] = {}
        #: blackboard key → the deadlines that its messages push back
        self._deadlines: dict[str, list[Deadline]] = {}
        #: check rate → the ticker polling the callable events of that rate (while running)
        self._tickers: dict[float, _Ticker] = {}
        self._topics: dict[str, Topic] = {}
        self._subscriptions: dict[str, Subscription] = {}
        self._tg: TaskGroup | None = None
        self._host: asyncio.Task[None] | None = None
        self._listeners = RunListeners()
        self._waiters = RunWaiters()
        self._on_outcome = on_outcome
        self._on_run = on_run
        #: runs completed so far (the last one's ``seq``)
        self._completed = 0
        self._on_discard = on_discard
        #: topic keys the engine does not subscribe to: whoever made it feeds them
        self._unsubscribed = frozenset(unsubscribed)
        #: every action added or executed runs as this binds it (see ``ActionBinder``)
        self._bind = ActionBinder(node, rebind)
        self._trace: Any = None
        self._run_trace: Any = None

    # -- declaration -------------------------------------------------------------------------

    def add(self, event: Event, actions: Action | Iterable[Action]) -> None:
        """Watch ``event`` and run ``actions`` (in order) when it fires."""
        if not isinstance(event, Event):
            raise TypeError(f"expected an Event, not {event!r}")
        actions = [actions] if isinstance(actions, Action) else list(actions)
        for action in actions:
            if not isinstance(action, Action):
                raise TypeError(f"event '{event.name}': expected Action objects, not {action!r}")
        actions = [self._bind(action) for action in actions]
        known = self._watches.get(event.id)
        keys = known.keys if known else {topic.name: self._register(topic) for topic in event.topics()}
        arg_topics = [(topic, self._register(topic)) for action in actions for topic in action.topics()
                      if topic.name not in keys]
        if known is not None:
            known.actions.extend(actions)
            known.arg_topics.extend(arg_topics)
            return
        watch = _Watch(event, actions, keys, arg_topics)
        self._watches[event.id] = watch
        if event.deadline is not None:
            watch.deadline = self._deadline(watch, event.deadline.seconds)
        for key in dict.fromkeys(keys.values()):
            if watch.deadline is not None:
                self._deadlines.setdefault(key, []).append(watch.deadline)
            else:
                self._index.setdefault(key, []).append(watch)
        if self._tg is not None:
            self._activate(watch)

    def _register(self, topic: Topic) -> str:
        key = topic.key(self._namespace, self._node_name)
        known = self._topics.setdefault(key, topic)
        if known.ros_msg_type is not topic.ros_msg_type:
            raise TypeError(f"topic '{key}' is used with two message types: {known.msg_type} and "
                            f"{topic.msg_type}")
        self._board.watch(key, topic.data_timeout)
        if self._tg is not None:
            self._subscribe(key)
        return key

    # -- lifecycle ---------------------------------------------------------------------------

    async def start(self) -> None:
        """Subscribe, arm the events and start running actions; ``RuntimeError`` if it runs already.
        A start that fails stops what it started (``aclose``) and raises the failure."""
        if self._host is not None:
            raise RuntimeError(f"engine {self.owner} is already running")
        ready: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._host = asyncio.get_running_loop().create_task(self._run(ready),
                                                            name=f"aiosugar-engine:{self.owner}")
        try:
            await ready
        except BaseException as exc:
            try:
                await self.aclose()
            except BaseException as stopped:
                if _sole(stopped) is not exc:  # the engine task's failure is the one raised here
                    raise
            raise

    async def _run(self, ready: asyncio.Future[None]) -> None:
        """The engine task: hosts the task group of action runs; stops the tickers when it ends."""
        try:
            async with anyio.create_task_group() as tg:
                self._tg = tg
                if self._tracing and self._trace is None:
                    from aiosugar_interfaces.msg import ActionTrace

                    self._trace = self.node.publisher("~/action_trace", ActionTrace, 100)
                if self._tracing and self._run_trace is None:
                    from aiosugar_interfaces.msg import RunTrace

                    self._run_trace = self.node.publisher(RUNS_TOPIC, RunTrace, 100)
                for key in self._topics:
                    self._subscribe(key)
                for watch in self._watches.values():
                    self._activate(watch)
                ready.set_result(None)
                await anyio.sleep_forever()
        except BaseException as exc:
            if not ready.done():  # failed while starting: start() raises it (not its group)
                ready.set_exception(_sole(exc))
            elif not isinstance(exc, asyncio.CancelledError):
                log.exception("%s: the engine task failed; its events no longer run", self.owner)
            raise
        finally:  # also when the task group failed: no callable is polled for dead runners
            running = [task for ticker in self._tickers.values() for task in ticker.stop()]
            self._tickers.clear()
            if running:
                await asyncio.wait(running)

    async def aclose(self) -> None:
        """Stop: cancel running actions and wait up to ``shutdown_grace`` s for them; waiters of
        ``wait_for`` get ``EngineStoppedError``; a failure of the engine task is raised here.
        Closing an engine that is not running does nothing."""
        host, self._host = self._host, None
        if host is None:  # never started (or already stopped): nothing to stop
            return
        self._tg = None
        for subscription in self._subscriptions.values():
            subscription.close()
        self._subscriptions.clear()
        for watch in self._watches.values():
            watch.runner = None  # messages fed after this are evaluated by nobody
            if watch.deadline is not None:
                watch.deadline.cancel()
        host.cancel()
        done, _ = await asyncio.wait({host}, timeout=self._grace)
        if not done:
            log.error("%s: actions still running %s s after shutdown began; left behind", self.owner,
                      self._grace)
        self._listeners.close()
        self._waiters.fail_all(EngineStoppedError(f"engine {self.owner} stopped"))
        self._waiters = RunWaiters()
        if done and not host.cancelled() and host.exception() is not None:
            raise host.exception()  # type: ignore[misc]

    def _activate(self, watch: _Watch) -> None:
        assert self._tg is not None
        watch.runner = EventRunner(watch.event, watch.actions, self._limiter, self._traced, self._finished,
                                   watch.stats, self.owner, self._on_discard)
        self._tg.start_soon(watch.runner.serve, name=f"aiosugar-event:{watch.event.name}")
        rate = watch.event.check_rate
        if rate is not None:
            if rate not in self._tickers:
                self._tickers[rate] = _Ticker(1.0 / rate, self._poll,
                                              f"{self.owner}: callable events at {rate:g} Hz")
            self._tickers[rate].add(watch)
        if watch.deadline is not None:  # silent since the owner started watching
            watch.deadline.push()

    def _subscribe(self, key: str) -> None:
        if self.node is None or key in self._subscriptions or key in self._unsubscribed:
            return
        topic = self._topics[key]
        self._subscriptions[key] = self.node.subscribe(key, topic.ros_msg_type, topic.qos_profile,
                                                       handler=functools.partial(self._feed_key, key))

    # -- evaluation --------------------------------------------------------------------------

    def feed(self, topic: Topic | str, msg: Any) -> None:
        """Deliver ``msg`` of ``topic`` (a Topic or a name, resolved in the engine's namespace)."""
        name = topic.name if isinstance(topic, Topic) else topic
        key = resolve_name(name, self._namespace, self._node_name)
        if key not in self._topics:
            log.debug("%s: no event watches '%s'; message ignored", self.owner, key)
            return
        self._feed_key(key, msg)

    def _feed_key(self, key: str, msg: Any) -> None:
        now = self._clock()
        entry = self._board.put(key, msg, now)
        for watch in self._index.get(key, ()):
            self._evaluate(watch, entry, now)
        if self._deadlines:  # push deadlines back: O(1), the timer is only armed if it is not
            for deadline in self._deadlines.get(key, ()):
                deadline.push(now)

    def _evaluate(self, watch: _Watch, fed: Entry, now: float) -> None:
        runner = watch.runner
        if runner is None or runner.inert:
            return
        watch.stats.evaluations += 1
        if watch.single is not None:  # one topic: the entry just fed is the whole view, and fresh
            valid = fresh = {watch.single: fed}
        else:
            valid, fresh = self._views(watch, now)
        event = watch.event
        try:
            if event.topic is not None:  # on-any: the message just fed is new
                fire = True
                if event.on_change:
                    msg = next(iter(fresh.values())).msg
                    fire, watch.last_msg = msg != watch.last_msg, msg
            elif event.on_change:
                assert event.condition is not None
                value = event.condition.evaluate(valid, now)
                fire = value and not watch.edge
                watch.edge = value
            else:
                assert event.condition is not None
                fire = event.condition.evaluate(fresh, now)
        except Exception as exc:
            watch.stats.evaluation_errors += 1
            watch.edge = False
            _limited.log(logging.WARNING, f"eval:{self.owner}:{event.id}",
                         "%s: evaluating event '%s' raised %r; counted as False", self.owner, event.name, exc)
            return
        if not fire:
            return
        if watch.single is not None:  # no comprehensions: each is a call on the way to the action
            receptions = {watch.keys[watch.single]: fed.reception}
            data = {watch.single: fed.msg}
        else:
            receptions = {watch.keys[name]: entry.reception for name, entry in fresh.items()}
            data = {name: entry.msg for name, entry in valid.items()}
        watch.processed.update(receptions)
        if watch.arg_topics:
            data = self._with_arg_topics(watch, data, now)
        runner.submit(Trigger(event, data, receptions, now))

    def _views(self, watch: _Watch, now: float) -> tuple[dict[str, Entry], dict[str, Entry]]:
        """The event's valid entries (within TTL) and, among them, those it has not fired on."""
        valid: dict[str, Entry] = {}
        fresh: dict[str, Entry] = {}
        for name, key in watch.keys.items():
            entry = self._board.get(key, now)
            if entry is None or now - entry.stamp > watch.ttl[name]:
                continue
            valid[name] = entry
            if watch.processed.get(key) != entry.reception:
                fresh[name] = entry
        return valid, fresh

    def _with_arg_topics(self, watch: _Watch, data: dict[str, Any], now: float) -> dict[str, Any]:
        if not watch.arg_topics:
            return data
        for topic, key in watch.arg_topics:
            entry = self._board.get(key, now)
            if entry is not None and now - entry.stamp <= topic.data_timeout:
                data[topic.name] = entry.msg
        return data

    def _deadline(self, watch: _Watch, seconds: float) -> Deadline:
        """The deadline of a deadline event: armed while the event can fire, each expiry counted
        as an evaluation, firing the event when it passes."""

        def active() -> bool:
            return watch.runner is not None and not watch.runner.inert

        def checked() -> None:
            watch.stats.evaluations += 1

        return Deadline(seconds, functools.partial(self._expired, watch), clock=self._clock,
                        active=active, on_check=checked)

    def _expired(self, watch: _Watch) -> None:
        """The deadline of ``watch`` passed: fire it with the topic's last message, if still valid."""
        runner = watch.runner
        assert runner is not None  # the deadline is active only while the runner is
        now = self._clock()
        data: dict[str, Any] = {}
        (name, key), = watch.keys.items()
        entry = self._board.get(key, now)
        if entry is not None and now - entry.stamp <= watch.ttl[name]:
            data[name] = entry.msg
        runner.submit(Trigger(watch.event, self._with_arg_topics(watch, data, now), {}, now))

    def _poll(self, watch: _Watch) -> None:
        """One tick of a callable event, by the rule for hooks (``call_hook``) without its
        coroutine: the callable is called now, and a pending result is awaited in a task."""
        call = watch.event.callable
        assert call is not None
        watch.stats.evaluations += 1
        try:
            value = call()
        except Exception as exc:
            self._polled(watch, None, exc)
            return
        if is_pending(value):
            watch.polling = asyncio.get_running_loop().create_task(
                self._await_poll(watch, value), name=f"aiosugar-poll:{watch.event.name}")
        else:
            self._polled(watch, value)

    async def _await_poll(self, watch: _Watch, pending: Awaitable[Any]) -> None:
        """Await an ``async def`` callable; the event skips the ticks that pass meanwhile."""
        value: Any = None
        error: Exception | None = None
        try:
            value = await pending
        except Exception as exc:
            error = exc
        finally:
            watch.polling = None
            if watch.skipped:
                log.debug("%s: callable of event '%s' overran: %d tick(s) skipped", self.owner,
                          watch.event.name, watch.skipped)
                watch.skipped = 0
        self._polled(watch, value, error)

    def _polled(self, watch: _Watch, value: Any, error: Exception | None = None) -> None:
        """Act on a callable's result; an ``error`` or a result that is not a bool counts as False."""
        event = watch.event
        if error is None and not isinstance(value, bool):
            error = TypeError(f"returned {value!r}, not a bool")
        if error is not None:
            watch.stats.evaluation_errors += 1
            _limited.log(logging.WARNING, f"eval:{self.owner}:{event.id}",
                         "%s: callable of event '%s' failed: %r; counted as False", self.owner,
                         event.name, error)
            value = False
        fire = value and not (event.on_change and watch.edge)
        watch.edge = value
        runner = watch.runner
        if fire and runner is not None and not runner.inert:
            now = self._clock()
            runner.submit(Trigger(event, self._with_arg_topics(watch, {}, now), {}, now))

    # -- actions and outcomes ----------------------------------------------------------------

    def _traced(self, outcome: ActionOutcome, trigger: Trigger | None) -> None:
        """Hand the outcome to ``on_outcome``, then publish it on the trace topic (when the engine
        has one and a subscription is matched with it: the topic is volatile, so an unmatched
        message reaches nobody): every outcome passes here once, before anyone else sees it."""
        if self._on_outcome is not None:
            self._on_outcome(outcome)
        if self._trace is None or not self._trace.get_subscription_count():
            return
        try:
            self._trace.publish(self._trace_msg(outcome, trigger))
        except Exception as exc:  # a trace must never stop the engine
            _limited.log(logging.ERROR, f"trace:{self.owner}",
                         "%s: publishing the action trace failed: %r", self.owner, exc, exc_info=exc)

    async def execute(self, action: Action, data: Mapping[str, Any] | None = None) -> ActionOutcome:
        """Run ``action`` now (not through an event), with ``data`` for its dynamic arguments."""
        outcome = await run_action(self._bind(action), data or {}, self._limiter, self.owner)
        self._traced(outcome, None)
        return outcome

    def _finished(self, run: EventRun) -> None:
        self._completed += 1
        run.owner, run.seq = self.owner, self._completed
        self._listeners.publish(run)
        self._waiters.resolve(run)
        if self._on_run is not None:
            self._on_run(run)
        if self._run_trace is not None and self._run_trace.get_subscription_count():
            try:
                self._run_trace.publish(self._run_msg(run))
            except Exception as exc:  # a trace must never stop the engine
                _limited.log(logging.ERROR, f"run-trace:{self.owner}",
                             "%s: publishing the run trace failed: %r", self.owner, exc, exc_info=exc)

    def runs(self) -> AsyncIterator[EventRun]:
        """Every completed run from now on, in completion order; ends when the engine stops.

        An iterator more than 10,000 runs behind loses the oldest (logged).
        """
        return self._listeners.listen()

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event`` to complete; ``TimeoutError`` if none within ``timeout`` s.
        A task calling it again gets the run right after the one it got last, even one that
        completed between its two calls, so a loop of ``wait_for`` sees every run (up to
        ``aiosugar._engine.waiters.BACKLOG`` behind, the oldest skipped beyond, logged)."""
        if event.id not in self._watches:
            raise ValueError(f"event '{event.name}' is not watched by {self.owner}")
        if self._host is None:
            raise EngineStoppedError(f"engine {self.owner} is not running: use 'async with engine' first")
        return await self._waiters.wait(event.id, timeout, lambda: (
            f"event '{event.name}' did not run within {timeout} s ({self._watches[event.id].stats})"))

    def watches(self, event: Event) -> bool:
        """True when ``event`` was added to this engine."""
        return event.id in self._watches

    def stats(self, event: Event) -> EventStats:
        return self._watches[event.id].stats

    def describe_events(self) -> list[dict[str, Any]]:
        """Every watched event as plain data (JSON-ready), in the order they were added: id, name,
        trigger kind, blackboard keys of its topics, busy policy, whether it can fire now
        (``armed``), its counters, and per topic its blackboard entry's ``state``: ``fresh``
        (within the event's TTL and not fired on yet), ``processed`` (within the TTL, already
        fired on), ``expired`` (older than the TTL) or ``empty`` (nothing received, or dropped
        once expired), with its ``age`` in seconds. Read only: nothing is evaluated, dropped or
        counted by reading it."""
        now = self._clock()
        events = []
        for watch in self._watches.values():
            event = watch.event
            entries = []
            for name, key in watch.keys.items():
                entry = self._board.peek(key)
                ttl = watch.ttl[name]
                age = None if entry is None else max(0.0, now - entry.stamp)
                if entry is None or age is None:
                    state = "empty"
                elif age > ttl:
                    state = "expired"
                elif watch.processed.get(key) == entry.reception:
                    state = "processed"
                else:
                    state = "fresh"
                entries.append({"topic": key, "type": self._topics[key].msg_type, "state": state,
                                "age": age, "ttl": ttl})
            runner = watch.runner
            events.append({"id": event.id, "name": event.name, "kind": event.kind,
                           "topics": list(dict.fromkeys(watch.keys.values())), "busy": event.busy,
                           "queue_size": event.queue_size, "on_change": event.on_change,
                           "handle_once": event.handle_once,
                           "armed": runner is not None and not runner.inert,
                           "stats": dataclasses.asdict(watch.stats), "entries": entries})
        return events

    def _run_msg(self, run: EventRun) -> Any:
        from aiosugar_interfaces.msg import RunTrace

        return RunTrace(owner=run.owner, seq=run.seq, event=run.event.name, event_id=run.event.id,
                        trigger_id=run.trigger.id, start=_wall_stamp(run.trigger.stamp),
                        actions=[self._trace_msg(outcome, run.trigger) for outcome in run.outcomes])

    def _trace_msg(self, outcome: ActionOutcome, trigger: Trigger | None) -> Any:
        from aiosugar_interfaces.msg import ActionTrace

        msg = ActionTrace(event=trigger.event.name if trigger else "",
                          event_id=trigger.event.id if trigger else "",
                          trigger_id=trigger.id if trigger else "", action=outcome.action,
                          owner=self.owner, success=outcome.ok, start=_wall_stamp(outcome.started),
                          end=_wall_stamp(outcome.ended))
        if outcome.ok:
            msg.result_json = _json_or_repr(outcome.result)
        else:
            kind = type(outcome.error).__name__ if outcome.error else "Cancelled"
            msg.error_json = json.dumps({"type": kind, "message": str(outcome.error or "")})
        return msg


def _sole(exc: BaseException) -> BaseException:
    """The one exception an exception group holds (the task group's wrapping of a start that
    failed, such as a subscription refused with ``TopicTypeError``); ``exc`` itself otherwise."""
    while isinstance(exc, BaseExceptionGroup) and len(exc.exceptions) == 1:
        exc = exc.exceptions[0]
    return exc


def _wall_stamp(monotonic: float) -> Any:
    from builtin_interfaces.msg import Time

    wall = monotonic + time.time() - time.monotonic()
    return Time(sec=int(wall), nanosec=int((wall % 1.0) * 1e9))


def _json_or_repr(value: Any) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return json.dumps(repr(value))
