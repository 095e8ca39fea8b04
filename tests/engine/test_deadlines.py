"""Deadline events, ``Event(topic.silent_for(seconds))``: building, JSON, routing, engine semantics, ROS.

Engine tests shift the loop's clock forward (``shifted``) and give the same clock to the engine, so
silences of seconds pass without waiting: the deadline timers and the engine's stamps agree.
"""

import asyncio
import math
import pickle
import time

import pytest
from std_msgs.msg import Float32

from aiosugar import (
    Action,
    Bridge,
    Event,
    EventEngine,
    Launcher,
    MissingTriggerData,
    SilentFor,
    Topic,
    actions,
)
from aiosugar._engine.conditions import Condition, condition_from_dict, trigger_from_dict
from aiosugar._launch.routing import route
from tests._support.engine_helpers import Recorder, take_runs
from tests._support.waiting import matched
from tests.launch.test_launcher import Recipe, Worker

A = Topic("a", "Float32", data_timeout=10.0)
B = Topic("b", "Float32", data_timeout=10.0)


def f(x: float) -> Float32:
    return Float32(data=float(x))


class ShiftedClock:
    """The loop's own clock plus an offset the test moves forward (``advance``)."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._time = loop.time
        self.offset = 0.0

    def __call__(self) -> float:
        return self._time() + self.offset

    def advance(self, seconds: float) -> None:
        self.offset += seconds


@pytest.fixture
async def shifted(monkeypatch) -> ShiftedClock:
    loop = asyncio.get_running_loop()
    clock = ShiftedClock(loop)
    monkeypatch.setattr(loop, "time", clock)
    return clock


async def timers_due() -> None:
    """Return once the loop has run every timer due by now (due timers run in order of due time)."""
    loop = asyncio.get_running_loop()
    done = loop.create_future()
    loop.call_at(loop.time(), done.set_result, None)
    await done


# -- building ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seconds", [0, -1.0, math.nan, math.inf, True, "2", None])
def test_seconds_must_be_positive_and_finite(seconds) -> None:
    with pytest.raises(ValueError, match="silent_for needs a positive, finite number of seconds"):
        A.silent_for(seconds)


def test_a_deadline_is_an_event_of_its_own() -> None:
    silent = A.silent_for(2)
    assert silent == SilentFor(A, 2.0) and silent.seconds == 2.0 and silent.topics() == (A,)
    event = Event(silent, name="quiet")
    assert (event.kind, event.deadline, event.condition, event.topics()) == ("deadline", silent, None, (A,))
    for combine in (lambda: silent & B, lambda: silent | B, lambda: ~silent, lambda: B & silent,
                    lambda: B | silent, lambda: (B.msg.data > 1.0) & silent,
                    lambda: (B.msg.data > 1.0) | silent, lambda: silent & (B.msg.data > 1.0)):
        with pytest.raises(TypeError, match=r"cannot be combined with &, \| or ~"):
            combine()
    with pytest.raises(TypeError, match="no truth value"):
        bool(silent)
    with pytest.raises(ValueError, match="check_rate applies to callable events only"):
        Event(silent, check_rate=10)


def test_json_and_pickle_round_trips() -> None:
    event = Event(A.silent_for(1.5), on_change=True, handle_once=True, keep_event_delay=0.25,
                  name="a quiet", busy="queue")
    for again in (Event.from_json(event.to_json()), pickle.loads(pickle.dumps(event))):
        assert (again.id, again.name, again.kind, again.deadline, again.on_change, again.handle_once,
                again.keep_event_delay, again.busy) == (event.id, "a quiet", "deadline", A.silent_for(1.5),
                                                        True, True, 0.25, "queue")
    assert SilentFor.from_json(A.silent_for(3).to_json()) == A.silent_for(3)
    data = A.silent_for(3).to_dict()
    assert data == {"kind": "silent_for", "topic": A.to_dict(), "seconds": 3.0}
    assert trigger_from_dict(data) == A.silent_for(3)
    assert isinstance(trigger_from_dict((A.msg.data > 1.0).to_dict()), Condition)


def test_json_refuses_misplaced_or_invalid_deadlines() -> None:
    silent = A.silent_for(1.0).to_dict()
    with pytest.raises(ValueError, match="not a condition"):
        condition_from_dict({"kind": "all", "of": [(B.msg.data > 1.0).to_dict(), silent]})
    with pytest.raises(ValueError, match="not a condition"):
        Condition.from_json(A.silent_for(1.0).to_json())
    with pytest.raises(ValueError, match="positive, finite"):
        SilentFor.from_dict({**silent, "seconds": -2})
    with pytest.raises(ValueError, match="expected kind, topic and seconds"):
        SilentFor.from_dict({"kind": "silent_for", "seconds": 1.0})
    deadline = Event(A.silent_for(1.0)).to_dict()
    with pytest.raises(ValueError, match="cannot carry"):
        Event.from_dict({**deadline, "kind": "condition"})
    with pytest.raises(ValueError, match="cannot carry"):
        Event.from_dict({**Event(A.msg.data > 1.0).to_dict(), "kind": "deadline"})


def test_routing_treats_a_deadline_as_a_topic_event() -> None:
    worker = Worker("deadline_worker")
    event = Event(A.silent_for(2.0), name="a quiet")
    component, system = Action(worker.on_value, args=(1.0,)), actions.publish_message(B, f(1))
    recipe = Action(Recipe().note_level, args=(A.msg.data,))
    plan = route({event: [component, system, recipe]}, [worker])
    assert [(r.event, r.actions) for r in plan.components["deadline_worker"]] == [(event, (component,))]
    assert [r.actions for r in plan.monitor] == [(system,)]
    assert [r.actions for r in plan.launcher] == [(recipe,)]
    assert plan.bridges == []
    assert "a quiet (deadline)" in plan.describe()


# -- the engine, with a shifted loop clock ----------------------------------------------------------


@pytest.mark.parametrize("on_change", [False, True])
async def test_fires_once_per_silence_and_rearms_on_the_next_message(shifted: ShiftedClock,
                                                                      on_change: bool) -> None:
    event = Event(A.silent_for(2.0), on_change=on_change)
    recorder = Recorder()
    engine = EventEngine(clock=shifted)
    engine.add(event, recorder.action(A.msg.data))
    async with engine:
        engine.feed("a", f(1))
        shifted.advance(1.5)
        await timers_due()
        engine.feed("a", f(2))  # pushes the deadline back: 2 s from now
        shifted.advance(1.5)
        await timers_due()  # the first timer expired, found the deadline ahead and slept again
        assert (engine.stats(event).triggers, engine.stats(event).evaluations) == (0, 1)
        shifted.advance(0.6)
        run = await engine.wait_for(event, timeout=5)
        assert run.ok and run.results == [2.0] and run.data["a"].data == 2.0 and run.trigger.id == ""
        shifted.advance(60)  # still silent: no second firing until a message re-arms it
        await timers_due()
        assert engine.stats(event).triggers == 1
        engine.feed("a", f(3))
        shifted.advance(2.0)
        run = await engine.wait_for(event, timeout=5)
        assert run.results == [3.0]
    assert (engine.stats(event).triggers, engine.stats(event).runs) == (2, 2)
    assert recorder.calls == [2.0, 3.0]


async def test_silent_since_the_start_and_expired_data_is_missing_trigger_data(shifted: ShiftedClock) -> None:
    short = Topic("short", "Float32", data_timeout=0.5)
    never, stale = Event(A.silent_for(1.0)), Event(short.silent_for(2.0))
    engine = EventEngine(clock=shifted)
    engine.add(never, [Action(Recorder(), args=(A.msg.data,)), Action(Recorder(), args=(B.msg.data,))])
    engine.add(stale, Action(Recorder(), args=(short.msg.data,)))
    async with engine:
        engine.feed("short", f(1))
        engine.feed("b", f(7))  # an argument topic: passed on, but it does not re-arm anything
        runs = engine.runs()
        shifted.advance(2.0)
        never_run, stale_run = sorted(await take_runs(runs, 2, timeout=5), key=lambda run: run.event != never)
    assert isinstance(never_run.outcomes[0].error, MissingTriggerData)
    assert never_run.outcomes[1].result == 7.0 and never_run.data == {"b": f(7)}
    assert isinstance(stale_run.outcomes[0].error, MissingTriggerData) and stale_run.data == {}


async def test_handle_once_fires_once(shifted: ShiftedClock) -> None:
    event = Event(A.silent_for(1.0), handle_once=True)
    engine = EventEngine(clock=shifted)
    engine.add(event, Recorder().action())
    async with engine:
        shifted.advance(1.0)
        await engine.wait_for(event, 5)
        engine.feed("a", f(1))
        shifted.advance(5.0)
        await timers_due()
        assert engine.stats(event).triggers == 1
        assert engine._watches[event.id].deadline.handle is None  # no timer left armed


@pytest.mark.parametrize("busy", ["drop", "queue"])
async def test_busy_policies_apply_to_deadlines(shifted: ShiftedClock, busy: str) -> None:
    event = Event(A.silent_for(1.0), busy=busy)
    entered, gate = asyncio.Event(), asyncio.Event()

    async def slow(value: float) -> float:
        entered.set()
        await gate.wait()
        return value

    engine = EventEngine(clock=shifted)
    engine.add(event, Action(slow, args=(A.msg.data,)))
    async with engine:
        engine.feed("a", f(1))
        shifted.advance(1.0)
        await asyncio.wait_for(entered.wait(), 5)  # the first run holds the event busy
        engine.feed("a", f(2))
        shifted.advance(1.0)
        await timers_due()
        assert engine.stats(event).triggers == 2
        runs = engine.runs()
        gate.set()
        done = await take_runs(runs, 1 if busy == "drop" else 2, timeout=5)
    assert [run.results for run in done] == ([[1.0]] if busy == "drop" else [[1.0], [2.0]])
    assert (engine.stats(event).dropped, engine.stats(event).runs) == ((1, 1) if busy == "drop" else (0, 2))


async def test_messages_do_not_reschedule_the_timer(shifted: ShiftedClock) -> None:
    event = Event(A.silent_for(2.0))
    engine = EventEngine(clock=shifted)
    engine.add(event, Recorder().action())
    async with engine:
        deadline = engine._watches[event.id].deadline
        armed = deadline.handle
        for i in range(1000):  # 1.5 s of 666 Hz traffic
            engine.feed("a", f(i))
            shifted.advance(0.0015)
        assert deadline.handle is armed and not armed.cancelled()
        assert deadline.due == pytest.approx(shifted() + 2.0, abs=0.01)
        await timers_due()
        assert engine.stats(event).evaluations == 0
    assert armed.cancelled() and deadline.handle is None  # leaving the engine disarms it


async def test_armed_when_added_to_a_running_engine_and_on_each_start(shifted: ShiftedClock) -> None:
    event = Event(A.silent_for(1.0))
    engine = EventEngine(clock=shifted)
    async with engine:
        engine.add(event, Recorder().action())
        shifted.advance(1.0)
        await engine.wait_for(event, 5)
    shifted.advance(10.0)  # not watching: nothing fires, and the next start arms it afresh
    async with engine:
        await timers_due()
        assert engine.stats(event).triggers == 1
        shifted.advance(1.0)
        await engine.wait_for(event, 5)


# -- over ROS -----------------------------------------------------------------------------------


async def test_fires_after_a_publisher_process_stops_publishing(ros: Bridge, peer) -> None:
    chatter = Topic("/deadline_chatter", "Float64", qos_profile=1000, data_timeout=30.0)
    heard = Event(chatter, busy="queue", name="chatter heard")
    silent = Event(chatter.silent_for(0.5), name="chatter silent")
    engine = EventEngine(ros.create_node("deadline_watcher"))

    async def note(value: float) -> float:
        return value

    engine.add(heard, Action(note, args=(chatter.msg.data,)))
    engine.add(silent, Action(note, args=(chatter.msg.data,)))
    async with engine:
        runs = engine.runs()
        peer("talker.py", "/deadline_chatter", "20")
        last_heard = None
        async with asyncio.timeout(30):
            async for run in runs:  # before the first message arrives, a deadline may fire without data
                if run.event == heard:
                    last_heard = run.trigger.stamp
                elif run.results == [19.0]:
                    break
        assert engine.stats(heard).triggers == 20 and run.trigger.stamp - last_heard >= 0.5
        with pytest.raises(TimeoutError):  # the talker stays up but silent: the deadline does not re-fire
            await engine.wait_for(silent, timeout=1.5)


async def test_through_a_launcher_the_actions_run_in_the_component_and_the_launcher() -> None:
    level = Topic("deadline_level", "Float32", data_timeout=30.0)
    worker, recipe = Worker("deadline_worker"), Recipe()
    quiet = Event(level.silent_for(0.3), name="level quiet")
    launcher = Launcher()
    launcher.add_pkg([worker], events_actions={quiet: [Action(worker.on_value, args=(level.msg.data,)),
                                                       Action(recipe.note_level, args=(level.msg.data,))]})
    async with launcher:
        iterators = (launcher._monitor.engine.runs(), worker.engine.runs())
        pub = launcher._monitor.node.publisher("deadline_level", Float32, 10)
        await matched(pub, count=2)
        pub.publish(Float32(data=4.0))
        started = time.monotonic()
        monitor_run, component_run = await asyncio.gather(*(_first_ok(runs) for runs in iterators))
    assert monitor_run.results == ["level 4.0"] and component_run.results == [8.0]
    assert min(run.trigger.stamp for run in (monitor_run, component_run)) - started >= 0.3 - 0.05
    assert worker.values[-1] == 4.0 and recipe.levels[-1] == 4.0


async def _first_ok(runs, timeout: float = 20.0):
    """The first successful run (a deadline may fire without data before the first message)."""
    async with asyncio.timeout(timeout):
        async for run in runs:
            if run.ok:
                return run
    raise AssertionError("the engine stopped before a successful run")
