"""Acknowledged delivery of the triggers the Monitor forwards to a component over a bridge topic.

A callable event with a component action is evaluated by the Monitor and run by the component
(see ``aiosugar._launch.routing``). Both ends of one bridge topic ``/event_bridge/e_{event id}_{component}``:

- ``BridgeLink`` (the Monitor): each trigger gets a sequence number (from 1) and is kept until the
  component acknowledges that it is done with it. A publish is not a delivery: the subscription
  of a process that died stays matched until its discovery lease ends, and the topic is volatile.
- ``BridgeInbox`` (the component, while active): answers each number on ``<bridge topic>/ack``
  twice: ``received`` (sent after the run it starts has started; a number it already has is not
  fed again: each runs once per inbox) and ``done`` (``seq | ACK_DONE``) when its run ended or its
  event's busy policy dropped or coalesced it there.

The Monitor sends only while it knows the component's reader matched: a probe (sequence number 0)
repeated with backoff until it is answered, then every trigger not done yet, in order. It probes
again when a trigger is not ``received`` within ``RESEND_S`` (the component was deactivated) and
when the launcher reports the component's process back after a respawn. An inbox takes no
trigger before the first probe it answers (a new reader can match while the Monitor still sends
to the old one): one reliable writer delivers in order, so the component gets them in the order
they fired.

Across a respawn (the launcher reports the process ``down`` when it dies and ``back`` once its new
process is attached; what fires from then on waits, as for any live component, until it is
active and answers a probe):

- every trigger forwarded before the death and not ``done`` is sent again, in order, to the new
  process: one queued there but not started, and one whose run the death cut short (its actions
  run again from the first: a run whose end the component could not report is not known to
  have happened);
- a trigger that fires while the process is down follows the event's busy policy: ``queue``
  keeps it (in order, after those), ``drop`` counts it as dropped, ``latest`` and ``restart``
  keep only the newest (the others counted as coalesced);
- a component given up on (its respawn budget spent): what it had pending, and every later
  trigger, is counted as dropped.

At most ``BRIDGE_BACKLOG`` triggers wait per link (sent and not done, or held); a trigger beyond
that, one the component does not take within ``BRIDGE_MATCH_TIMEOUT_S`` while its process is
alive (not active, for instance), and those pending when the Monitor stops are counted as
dropped in the Monitor's stats of the event and logged. Each drop is logged.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
from collections import OrderedDict, deque
from typing import Any

from std_msgs.msg import UInt64

from aiosugar._core.log import RateLimitedLog
from aiosugar._engine.events import Event
from aiosugar._engine.outcomes import EventStats, Trigger
from aiosugar._engine.topics import Topic
from aiosugar.ros.abc import RosNode, Subscription
from aiosugar.ros.qos import reliable

log = logging.getLogger("aiosugar.monitor")
_limited = RateLimitedLog(log)

#: Bridge and acknowledgement topics: reliable and volatile (transient-local would replay old
#: triggers each time the component is activated again), deep enough for the backlog's bursts.
BRIDGE_QOS = reliable(1000)
#: seconds a trigger waits for the (alive) component to take it before it is counted as dropped
BRIDGE_MATCH_TIMEOUT_S = 30.0
#: triggers one link keeps at most (forwarded and not done, or held); beyond: dropped and logged
BRIDGE_BACKLOG = 10_000
#: seconds after which a trigger the component has not received makes the Monitor probe again
RESEND_S = 0.5
#: the probe's first and longest interval (seconds): doubling from the first to the longest
_PROBE_FIRST_S = 0.02
_PROBE_MAX_S = 0.1
#: sequence number of the probe; triggers count from 1
PROBE = 0
#: set in an acknowledgement of a trigger the component is done with (else: received)
ACK_DONE = 1 << 63


#: the namespace of bridge topics
BRIDGE_PREFIX = "/event_bridge/"


def bridge_topic(event: Event, component: str) -> str:
    """The topic the Monitor signals ``event`` on to ``component``."""
    return f"{BRIDGE_PREFIX}e_{event.id}_{component}"


def is_bridge_event(event: Event) -> bool:
    """True for the component's side of a bridge (an on-any event on a bridge topic)."""
    return event.topic is not None and event.topic.name.startswith(BRIDGE_PREFIX)


def ack_topic(bridge_topic: str) -> str:
    return f"{bridge_topic}/ack"


class BridgeLink:
    """The Monitor's end of one bridge: numbers, sends, holds and resends one event's triggers
    to one component until it is done with them (see the module's docstring)."""

    def __init__(self, node: RosNode, topic: str, component: str, event_name: str, busy: str,
                 stats: EventStats | None = None) -> None:
        """``stats``: the event's counters, where drops and coalesced triggers are counted."""
        self.topic = topic
        self.component = component
        self._event = event_name
        self._busy = busy
        self.stats = stats or EventStats()
        self._publisher = node.publisher(topic, UInt64, BRIDGE_QOS)
        self._acks: Subscription = node.subscribe(ack_topic(topic), UInt64, BRIDGE_QOS, handler=self._on_ack)
        self._numbers = itertools.count(1)
        #: ``unmatched`` (the reader is not known to be matched: probing), ``up``, ``down`` (its
        #: process died, not back yet), ``gone`` (given up on), ``closed``
        self.state = "unmatched"
        #: sent and not done yet
        self._sent: set[int] = set()
        #: sent and not received yet → loop time it was sent, oldest first
        self._unreceived: OrderedDict[int, float] = OrderedDict()
        #: sequence numbers not sent yet, in order
        self._held: deque[int] = deque()
        self._matched = asyncio.Event()
        self._pump: asyncio.Task[None] | None = None
        self._deadline = 0.0

    @property
    def pending(self) -> int:
        """Triggers forwarded and not done, or held."""
        return len(self._sent) + len(self._held)

    # -- the Monitor's action --------------------------------------------------------------------

    async def signal(self) -> int:
        """The Monitor's action for the event: ``forward``."""
        return self.forward()

    def forward(self) -> int:
        """One trigger of the event: its sequence number (sent, held or counted as dropped)."""
        number = next(self._numbers)
        state = self.state
        if state in ("gone", "closed"):
            self._drop(1, f"component '{self.component}' was given up on")
        elif self.pending >= BRIDGE_BACKLOG:
            self._drop(1, f"{BRIDGE_BACKLOG} triggers are already waiting for component '{self.component}'")
        elif state == "down":
            self._while_down(number)
        elif state == "unmatched":
            self._held.append(number)
            self._start_pump()
        else:
            self._send(number)
            self._start_pump()
        return number

    def _while_down(self, number: int) -> None:
        if self._busy == "queue":
            self._held.append(number)
        elif self._busy == "drop":
            self._drop(1, f"component '{self.component}' is down (being respawned) and the event is "
                          "busy='drop'")
        else:  # latest, restart: the newest one waits
            if self._held:
                self._held[-1] = number
                self.stats.coalesced += 1
                log.debug("%s: event '%s': trigger held for component '%s' replaced by a newer one",
                          self.topic, self._event, self.component)
            else:
                self._held.append(number)

    def _drop(self, count: int, why: str) -> None:
        self.stats.dropped += count
        _limited.log(logging.WARNING, f"bridge-drop:{self.topic}:{why}",  # rate-limited per reason
                     "event '%s': %d trigger(s) for component '%s' dropped: %s (%d dropped so far)",
                     self._event, count, self.component, why, self.stats.dropped)

    # -- what the launcher knows -------------------------------------------------------------

    def down(self) -> None:
        """The component's process died: hold what fires, by the busy policy, until it is back."""
        if self.state in ("gone", "closed"):
            return
        self.state = "down"
        self._stop_pump()

    def back(self) -> None:
        """The component has a process again: once it answers a probe (active), send it every
        trigger not done, in order."""
        if self.state in ("gone", "closed"):
            return
        self.state = "unmatched"
        self._stop_pump()
        self._start_pump()

    def gone(self) -> None:
        """The component was given up on: what it had pending, and what comes later, is dropped."""
        if self.state in ("gone", "closed"):
            return
        self.state = "gone"
        self._stop_pump()
        self._discard_pending(f"component '{self.component}' was given up on")

    async def aclose(self) -> None:
        """Stop (the Monitor stops): what is still pending is counted as dropped."""
        self.state = "closed"
        pump, self._pump = self._pump, None
        if pump is not None:
            pump.cancel()
            await asyncio.gather(pump, return_exceptions=True)
        self._acks.close()
        self._discard_pending("the Monitor stopped before the component was done with them")

    def _discard_pending(self, why: str) -> None:
        count = self.pending
        self._sent.clear()
        self._unreceived.clear()
        self._held.clear()
        if count:
            self._drop(count, why)

    # -- sending and acknowledgements --------------------------------------------------------

    def _send(self, number: int) -> None:
        self._sent.add(number)
        self._unreceived[number] = asyncio.get_running_loop().time()
        self._publisher.publish(UInt64(data=number))

    def _flush(self) -> None:
        """The reader is matched: every trigger not done, then the held ones, in order."""
        self.state = "up"
        self._unreceived.clear()
        for number in sorted(self._sent):
            self._send(number)
        while self._held:
            self._send(self._held.popleft())
        self._matched.set()  # the pump watches receipts from now on

    def _on_ack(self, msg: UInt64) -> None:
        value = int(msg.data)
        number = value & ~ACK_DONE
        if value & ACK_DONE:
            self._sent.discard(number)
            self._unreceived.pop(number, None)
        elif number == PROBE:
            if self.state == "unmatched":
                self._flush()
        else:
            self._unreceived.pop(number, None)

    def _start_pump(self) -> None:
        if self._pump is None or self._pump.done():
            self._deadline = asyncio.get_running_loop().time() + BRIDGE_MATCH_TIMEOUT_S
            self._pump = asyncio.get_running_loop().create_task(self._run_pump(),
                                                                name=f"aiosugar-bridge:{self.topic}")

    def _stop_pump(self) -> None:
        if self._pump is not None:
            self._pump.cancel()
            self._pump = None

    async def _run_pump(self) -> None:
        """Probe while unmatched (backoff, until ``BRIDGE_MATCH_TIMEOUT_S``); while up, watch that
        what was sent is received within ``RESEND_S`` (else probe again); end when all is received."""
        loop = asyncio.get_running_loop()
        interval = _PROBE_FIRST_S
        while self.pending:
            now = loop.time()
            if self.state == "up":
                if not self._unreceived:
                    return
                oldest = next(iter(self._unreceived.values()))
                if now - oldest >= RESEND_S:
                    log.debug("%s: not received within %g s; probing component '%s' again", self.topic,
                              RESEND_S, self.component)
                    self.state = "unmatched"
                    self._deadline = now + BRIDGE_MATCH_TIMEOUT_S
                    interval = _PROBE_FIRST_S
                    continue
                timeout = RESEND_S - (now - oldest)
            elif self.state == "unmatched":
                if now >= self._deadline:
                    self._discard_pending(f"component '{self.component}' did not take them within "
                                          f"{BRIDGE_MATCH_TIMEOUT_S} s")
                    return
                self._publisher.publish(UInt64(data=PROBE))
                timeout, interval = interval, min(interval * 2, _PROBE_MAX_S)
            else:
                return
            self._matched.clear()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(timeout):
                    await self._matched.wait()


class BridgeInbox:
    """The component's end of one bridge, while it is active: feeds each new sequence number to
    the component's engine once, and acknowledges it (received, then done)."""

    def __init__(self, node: RosNode, topic: Topic, feed: Any) -> None:
        """``feed(topic, msg)`` hands a new trigger to the engine (which does not subscribe itself)."""
        self.topic = topic
        self._node = node
        self._feed = feed
        self._ack = node.publisher(ack_topic(topic.name), UInt64, BRIDGE_QOS)
        #: whether a probe came: triggers before it are not taken (the Monitor sends them again,
        #: in order, once the probe is answered), so they run in the order they fired
        self._probed = False
        #: received, not done yet
        self._pending: set[int] = set()
        #: received, to acknowledge at the end of this loop iteration (after the runs they start)
        self._receipts: list[int] = []
        #: the most recent ones done (a resent number is acknowledged again, not run again)
        self._done: OrderedDict[int, None] = OrderedDict()
        self._subscription: Subscription = node.subscribe(topic.name, UInt64, BRIDGE_QOS,
                                                          handler=self._on_trigger)

    def _on_trigger(self, msg: UInt64) -> None:
        number = int(msg.data)
        if number == PROBE:
            self._probed = True
            self._acknowledge(number)
        elif not self._probed:
            log.debug("%s: trigger %d before the first probe: not taken", self.topic.name, number)
        elif number in self._done:
            self._acknowledge(number | ACK_DONE)
        else:
            if not self._receipts:
                asyncio.get_running_loop().call_soon(self._acknowledge_receipts)
            self._receipts.append(number)
            if number not in self._pending:
                self._pending.add(number)
                self._feed(self.topic, msg)

    def _acknowledge_receipts(self) -> None:
        receipts, self._receipts = self._receipts, []
        for number in receipts:
            self._acknowledge(number)

    def finished(self, trigger: Trigger) -> None:
        """The trigger's run ended, or the event's busy policy dropped or coalesced it."""
        msg = trigger.data.get(self.topic.name)
        if msg is None:
            return
        number = int(msg.data)
        if number in self._pending:
            self._pending.discard(number)
            self._done[number] = None
            if len(self._done) > BRIDGE_BACKLOG:
                self._done.popitem(last=False)
            self._acknowledge(number | ACK_DONE)

    def stop(self) -> None:
        """No more triggers (the component is being deactivated)."""
        self._subscription.close()

    def close(self) -> None:
        """After the engine stopped: what was received and not run was discarded with it (logged)
        and is acknowledged as done, so the Monitor does not send it again."""
        self._subscription.close()
        self._acknowledge_receipts()
        if self._pending:
            log.warning("%s: %d forwarded trigger(s) discarded by the deactivation", self.topic,
                        len(self._pending))
            for number in sorted(self._pending):
                self._acknowledge(number | ACK_DONE)
            self._pending.clear()
        self._node.unpublish(self._ack)

    def _acknowledge(self, value: int) -> None:
        try:
            self._ack.publish(UInt64(data=value))
        except Exception as exc:  # the Monitor sends it again: logged, not fatal
            _limited.log(logging.ERROR, f"bridge-ack:{self.topic.name}", "%s: acknowledgement failed: %r",
                         self.topic.name, exc)
