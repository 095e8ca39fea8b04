"""The event engine's semantics, fed real ROS messages directly (deterministic, clock in hand).

Evaluation is inline in ``feed``, so trigger counters are exact right after each call.
"""

import asyncio
import itertools
import logging
import threading
import time

import pytest
from aiosugar_interfaces.msg import ComponentStatus
from rclpy.node import Node
from std_msgs.msg import Bool, Float32, Float64MultiArray

from aiosugar import Action, Event, EventEngine, MissingTriggerData, Topic
from tests._support.engine_helpers import Clock, Recorder, take_runs
from tests._support.waiting import matched, until

A = Topic("a", "Float32")
B = Topic("b", "Float32")
ARR = Topic("float_array", "Float64MultiArray")


def f(x: float) -> Float32:
    return Float32(data=float(x))


def arr(*data: float) -> Float64MultiArray:
    return Float64MultiArray(data=[float(x) for x in data])


async def test_level_triggered_fires_on_every_matching_reception() -> None:
    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        for x in (0, 2, 3, 0, 5):
            engine.feed("a", f(x))
        assert engine.stats(event).triggers == 3


async def test_on_change_fires_on_rising_edges_only_including_the_first_evaluation() -> None:
    event = Event(A.msg.data > 1.0, on_change=True)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        for x in (2, 3, 0, 4, 5, 0):
            engine.feed("a", f(x))
        assert engine.stats(event).triggers == 2  # 2 (first evaluation, from False) and 4


async def test_on_change_with_equality_on_an_alternating_array() -> None:
    event = Event(ARR.msg.data == [30.0, 40.0], on_change=True)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        for _ in range(3):
            engine.feed("float_array", arr(1, 2, 3, 4))
            engine.feed("float_array", arr(30, 40))
        assert engine.stats(event).triggers == 3


async def test_on_any_fires_per_message_and_with_on_change_when_it_differs() -> None:
    every, changed = Event(ARR), Event(ARR, on_change=True)
    engine = EventEngine()
    engine.add(every, Recorder().action())
    engine.add(changed, Recorder().action())
    async with engine:
        for msg in (arr(1), arr(1), arr(30, 40), arr(30, 40), arr(1)):
            engine.feed("float_array", msg)
        assert engine.stats(every).triggers == 5
        assert engine.stats(changed).triggers == 3


async def test_two_topics_partial_presence_and_idempotency() -> None:
    both = Event((A.msg.data > 1.0) & (B.msg.data > 1.0))
    engine = EventEngine()
    engine.add(both, Recorder().action())
    async with engine:
        engine.feed("a", f(2))  # B never seen: its leaf is False
        assert engine.stats(both).triggers == 0
        engine.feed("b", f(2))
        assert engine.stats(both).triggers == 1
        engine.feed("a", f(3))  # B's reception already fired this event
        assert engine.stats(both).triggers == 0 + 1
        engine.feed("b", f(3))  # a fresh pair
        assert engine.stats(both).triggers == 2


async def test_idempotency_record_is_merged_across_triggers() -> None:
    either = Event((A.msg.data > 1.0) | (B.msg.data > 1.0))
    engine = EventEngine()
    engine.add(either, Recorder().action())
    async with engine:
        engine.feed("b", f(5))
        engine.feed("a", f(5))  # fires on A; B's reception stays processed (Sugarcoat forgot it)
        engine.feed("a", f(0))  # A false, B already fired: no re-fire from the old B
        assert engine.stats(either).triggers == 2


async def test_not_over_a_missing_topic_is_true() -> None:
    event = Event((A.msg.data > 1.0) & ~(B.msg.data > 2.0))
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        engine.feed("a", f(2))
        assert engine.stats(event).triggers == 1
        engine.feed("b", f(5))
        engine.feed("a", f(3))
        assert engine.stats(event).triggers == 1


async def test_ttl_expires_data_lazily() -> None:
    clock = Clock()
    short = Topic("b", "Float32", data_timeout=0.5)
    event = Event((A.msg.data > 1.0) & (short.msg.data > 1.0))
    engine = EventEngine(clock=clock)
    engine.add(event, Recorder().action())
    async with engine:
        engine.feed("b", f(2))
        clock.now += 0.6
        engine.feed("a", f(2))
        assert engine.stats(event).triggers == 0
        engine.feed("b", f(2))
        assert engine.stats(event).triggers == 1


async def test_multi_topic_on_change_fires_on_the_edge_not_on_every_fresh_pair() -> None:
    event = Event((A.msg.data > 1.0) & (B.msg.data > 1.0), on_change=True)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        for x in (2, 3, 4):
            engine.feed("a", f(x))
            engine.feed("b", f(x))
        assert engine.stats(event).triggers == 1
        engine.feed("a", f(0))
        engine.feed("a", f(5))
        assert engine.stats(event).triggers == 2


async def test_composed_events_over_two_topics() -> None:
    status = Topic("publisher_component/status", "ComponentStatus")
    flag = Topic("bool_topic", "Bool")
    presence_and_equal = Event(status & (ARR.msg.data == [1.0, 2.0, 3.0, 4.0]))
    true_or_contains = Event(flag.msg.data.is_true() | ARR.msg.data.contains_all([2.0, 3.0]))
    not_false = Event(~flag.msg.data.is_false())
    engine = EventEngine()
    for event in (presence_and_equal, true_or_contains, not_false):
        engine.add(event, Recorder().action())
    async with engine:
        engine.feed(status, ComponentStatus())
        engine.feed(flag, Bool(data=True))
        engine.feed(ARR, arr(1, 2, 3, 4))
        counts = [engine.stats(e).triggers for e in (presence_and_equal, true_or_contains, not_false)]
        assert counts == [1, 2, 1]


@pytest.mark.parametrize(("condition", "fires"), [
    (lambda s: s.msg.status == ComponentStatus.STATUS_HEALTHY, True),
    (lambda s: s.msg.status != ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL, True),
    (lambda s: s.msg.status > -1, True),
    (lambda s: s.msg.status < ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL, True),
    (lambda s: s.msg.status == ComponentStatus.STATUS_GENERAL_FAILURE, False),
])
async def test_status_code_comparisons(condition, fires: bool) -> None:
    status = Topic("publisher_component/status", "ComponentStatus")
    event = Event(condition(status))
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        engine.feed(status, ComponentStatus(status=ComponentStatus.STATUS_HEALTHY))
        assert engine.stats(event).triggers == int(fires)


async def test_handle_once() -> None:
    event = Event(A.msg.data > 1.0, handle_once=True, busy="queue")
    recorder = Recorder()
    engine = EventEngine()
    engine.add(event, recorder.action(A.msg.data))
    async with engine:
        runs = engine.runs()
        for x in (2, 3, 4):
            engine.feed("a", f(x))
        await take_runs(runs, 1)
        engine.feed("a", f(5))
    assert recorder.calls == [2.0]


async def test_actions_of_one_trigger_run_in_order_with_dynamic_arguments() -> None:
    order: list[str] = []

    async def first(x: float) -> None:
        await asyncio.sleep(0.01)
        order.append(f"first {x}")

    def second(x: float, y: float) -> str:
        order.append(f"second {x} {y}")
        return "done"

    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, [Action(first, args=A.msg.data),
                       Action(second, args=(A.msg.data,), kwargs={"y": B.msg.data})])
    async with engine:
        engine.feed("b", f(7))
        waiter = asyncio.ensure_future(engine.wait_for(event, 10))
        await asyncio.sleep(0)
        engine.feed("a", f(2))
        run = await waiter
    assert order == ["first 2.0", "second 2.0 7.0"]
    assert run.results == [None, "done"] and run.ok
    assert run.data["a"].data == 2.0 and run.data["b"].data == 7.0


async def test_missing_dynamic_argument_is_an_error_outcome() -> None:
    recorder = Recorder()
    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, [Action(recorder, args=(B.msg.data,)), recorder.action("after")])
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        (run,) = await take_runs(runs, 1)
    assert isinstance(run.outcomes[0].error, MissingTriggerData)
    assert "no valid message on 'b'" in str(run.outcomes[0].error)
    assert run.outcomes[1].ok and recorder.calls == ["after"]


async def test_busy_drop_is_the_default_and_counted() -> None:
    release = asyncio.Event()

    async def slow() -> None:
        await release.wait()

    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, Action(slow))
    async with engine:
        runs = engine.runs()
        for x in (2, 3, 4, 5):
            engine.feed("a", f(x))
        release.set()
        await take_runs(runs, 1)
        assert engine.stats(event).dropped == 3
        assert engine.stats(event).runs == 1


@pytest.mark.parametrize(("busy", "expected"), [("queue", [2.0, 3.0, 4.0, 5.0]), ("latest", [2.0, 5.0])])
async def test_busy_queue_and_latest(busy: str, expected: list[float]) -> None:
    release = asyncio.Event()
    seen: list[float] = []

    async def slow(x: float) -> None:
        seen.append(x)
        await release.wait()

    event = Event(A.msg.data > 1.0, busy=busy)
    engine = EventEngine()
    engine.add(event, Action(slow, args=A.msg.data))
    async with engine:
        runs = engine.runs()
        for x in (2, 3, 4, 5):
            engine.feed("a", f(x))
        release.set()
        await take_runs(runs, len(expected))
    assert seen == expected


async def test_busy_restart_cancels_the_running_actions() -> None:
    started = asyncio.Event()

    async def long(x: float) -> float:
        started.set()
        if x < 3:
            await asyncio.sleep(60)
        return x

    event = Event(A.msg.data > 1.0, busy="restart")
    engine = EventEngine()
    engine.add(event, [Action(long, args=A.msg.data), Action(lambda: "second")])
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        await started.wait()
        engine.feed("a", f(3))
        first, second = await take_runs(runs, 2)
    assert [o.cancelled for o in first.outcomes] == [True, True]
    assert second.results == [3.0, "second"]
    assert engine.stats(event).restarted == 1


async def test_keep_event_delay_is_a_minimum_spacing_after_the_actions() -> None:
    event = Event(A.msg.data > 1.0, keep_event_delay=0.2)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        (first,) = await take_runs(runs, 1)
        async with asyncio.timeout(10):
            while engine.stats(event).runs < 2:
                engine.feed("a", f(2))
                await asyncio.sleep(0.01)
        (second,) = await take_runs(runs, 1)
    assert second.outcomes[0].started - first.outcomes[0].ended >= 0.2
    assert engine.stats(event).dropped > 0


async def test_sync_actions_run_in_worker_threads_and_do_not_block_evaluation() -> None:
    threads: list[threading.Thread] = []

    def blocking() -> None:
        threads.append(threading.current_thread())
        time.sleep(0.5)

    slow_event, fast_event = Event(A.msg.data > 1.0), Event(B.msg.data > 1.0)
    engine = EventEngine()
    engine.add(slow_event, Action(blocking))
    fast = Recorder()
    engine.add(fast_event, fast.action())
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        engine.feed("b", f(2))
        first, second = await take_runs(runs, 2)
    assert first.event == fast_event and second.event == slow_event
    assert threads and threads[0] is not threading.main_thread()


async def test_action_errors_and_timeouts_are_outcomes(caplog) -> None:
    def broken() -> None:
        raise ValueError("broken action")

    async def hangs() -> None:
        await asyncio.sleep(60)

    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, [Action(broken), Action(hangs, timeout=0.05), Action(lambda: "still runs")])
    with caplog.at_level(logging.ERROR, logger="aiosugar.engine"):
        async with engine:
            runs = engine.runs()
            engine.feed("a", f(2))
            (run,) = await take_runs(runs, 1)
    assert isinstance(run.outcomes[0].error, ValueError)
    assert isinstance(run.outcomes[1].error, TimeoutError) and "within 0.05 s" in str(run.outcomes[1].error)
    assert run.outcomes[2].result == "still runs" and not run.ok
    assert "broken action" in caplog.text


async def test_evaluation_errors_count_as_false_with_a_rate_limited_warning(caplog) -> None:
    from aiosugar._engine.conditions import Leaf

    event = Event(Leaf(A, ("data",), "greater_than", "x"))  # hand-built: bypasses validation
    engine = EventEngine()
    engine.add(event, Recorder().action())
    with caplog.at_level(logging.WARNING, logger="aiosugar.engine"):
        async with engine:
            for _ in range(50):
                engine.feed("a", f(2))
    assert engine.stats(event).evaluation_errors == 50 and engine.stats(event).triggers == 0
    assert caplog.text.count("counted as False") == 1


async def test_callable_events_basic_on_change_handle_once_and_dynamic_args() -> None:
    polls = 0

    def after_five() -> bool:
        nonlocal polls
        polls += 1
        return polls >= 5

    toggle = [False]

    async def toggling() -> bool:
        toggle[0] = not toggle[0]
        return toggle[0]

    level = Topic("float_test", "Float32")
    basic, changed = Event(after_five, check_rate=200), Event(toggling, on_change=True, check_rate=200)
    once = Event(lambda: True, handle_once=True, check_rate=200)
    dynamic = Event(lambda: True, check_rate=200, handle_once=True)
    got = Recorder()
    engine = EventEngine()
    for event in (basic, changed, once):
        engine.add(event, Recorder().action())
    engine.add(dynamic, Action(got, args=(level.msg.data,)))
    async with engine:
        engine.feed(level, f(45))
        waiters = [asyncio.ensure_future(engine.wait_for(e, 10)) for e in (basic, changed, once, dynamic)]
        await asyncio.gather(*waiters)
        async with asyncio.timeout(10):
            while engine.stats(changed).evaluations < 20:
                await asyncio.sleep(0.01)
    assert polls >= 5
    assert engine.stats(once).runs == 1
    assert got.calls == [45.0]
    assert engine.stats(changed).triggers <= engine.stats(changed).evaluations // 2 + 1


async def test_callable_with_a_non_bool_result_is_an_error(caplog) -> None:
    event = Event(lambda: 1, check_rate=200)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    with caplog.at_level(logging.WARNING, logger="aiosugar.engine"):
        async with engine:
            async with asyncio.timeout(10):
                while engine.stats(event).evaluation_errors < 3:
                    await asyncio.sleep(0.01)
    assert engine.stats(event).triggers == 0
    assert "returned 1, not a bool" in caplog.text


def _poll_tasks() -> list[asyncio.Task]:
    return [t for t in asyncio.all_tasks() if t.get_name().startswith("aiosugar-poll")]


async def test_callable_events_of_one_rate_share_one_ticker() -> None:
    fast = [Event(lambda: False, check_rate=100), Event(lambda: False, check_rate=100)]
    slow = Event(lambda: False, check_rate=20)
    engine = EventEngine()
    for event in (*fast, slow):
        engine.add(event, Recorder().action())
    async with engine:
        tickers = engine._tickers
        assert set(tickers) == {100.0, 20.0}
        assert [w.event for w in tickers[100.0].watches] == fast
        await until(lambda: engine.stats(fast[0]).evaluations >= 10)
        assert _poll_tasks() == []  # sync callables are evaluated in the timer callback
        counts = [engine.stats(e).evaluations for e in fast]
    assert abs(counts[0] - counts[1]) <= 1  # one grid: both are evaluated on every tick


async def test_a_slow_async_callable_skips_ticks_without_delaying_its_group(caplog) -> None:
    running = peak = 0
    started: list[float] = []
    quick_at: list[float] = []

    async def slow() -> bool:
        nonlocal running, peak
        running += 1
        peak = max(peak, running)
        started.append(asyncio.get_running_loop().time())
        await asyncio.sleep(0.05)  # five periods
        running -= 1
        return False

    def quick() -> bool:
        quick_at.append(asyncio.get_running_loop().time())
        return False

    slow_event, quick_event = Event(slow, check_rate=100), Event(quick, check_rate=100)
    engine = EventEngine()
    for event in (slow_event, quick_event):
        engine.add(event, Recorder().action())
    with caplog.at_level(logging.DEBUG, logger="aiosugar.engine"):
        async with engine:
            await until(lambda: len(started) >= 5)
            assert len(_poll_tasks()) == 1  # the slow one's evaluation, nothing queued
    assert peak == 1, "ticks of one event overlapped"
    assert min(b - a for a, b in itertools.pairwise(started)) >= 0.049  # skipped, not queued
    assert len(quick_at) >= 2 * len(started)  # the sync sibling kept its rate meanwhile
    assert "callable of event" in caplog.text and "tick(s) skipped" in caplog.text


async def test_an_overrunning_tick_skips_the_missed_ticks_of_the_group(caplog) -> None:
    at: list[float] = []

    def blocking_once() -> bool:  # one slow sync callable delays its whole group (and the loop)
        if len(at) == 3:
            time.sleep(0.045)
        return False

    def sibling() -> bool:
        at.append(asyncio.get_running_loop().time())
        return False

    engine = EventEngine(owner="grid")
    engine.add(Event(sibling, check_rate=100), Recorder().action())  # first: it stamps the tick
    engine.add(Event(blocking_once, check_rate=100), Recorder().action())
    with caplog.at_level(logging.DEBUG, logger="aiosugar.engine"):
        async with engine:
            await until(lambda: len(at) >= 10)
    assert "grid: callable events at 100 Hz overran" in caplog.text
    assert len(at) < (at[-1] - at[0]) / 0.01 + 2  # one evaluation per grid tick at most: no burst


async def test_an_event_leaving_its_group_leaves_the_others_polling() -> None:
    polls = 0

    def counting() -> bool:
        nonlocal polls
        polls += 1
        return False

    once, kept = Event(lambda: True, handle_once=True), Event(counting)
    engine = EventEngine()
    engine.add(once, Recorder().action())
    engine.add(kept, Recorder().action())
    async with engine:
        await engine.wait_for(once, 10)  # handle_once: inert after its first run
        ticker = engine._tickers[once.check_rate]
        await until(lambda: [w.event for w in ticker.watches] == [kept])
        before = polls
        await until(lambda: polls >= before + 5)
        late = Event(lambda: True, handle_once=True)  # added to the running engine: joins the group
        engine.add(late, Recorder().action())
        assert [w.event for w in ticker.watches] == [kept, late]
        await engine.wait_for(late, 10)
    assert engine.stats(once).evaluations == 1 and engine.stats(once).runs == 1


async def test_shutdown_stops_tickers_and_cancels_running_evaluations() -> None:
    cancelled = asyncio.Event()
    in_flight = asyncio.Event()

    async def forever() -> bool:
        in_flight.set()
        try:
            await asyncio.sleep(60)
        finally:
            cancelled.set()
        return False

    hanging, quick = Event(forever, check_rate=50), Event(lambda: False, check_rate=50)
    engine = EventEngine()
    for event in (hanging, quick):
        engine.add(event, Recorder().action())
    for _ in range(2):  # and it polls again when entered again
        cancelled.clear()
        in_flight.clear()
        async with engine:
            await asyncio.wait_for(in_flight.wait(), 10)
            started = time.monotonic()
        assert time.monotonic() - started < 1.0
        assert cancelled.is_set() and engine._tickers == {} and _poll_tasks() == []
        evaluations = engine.stats(quick).evaluations
        await asyncio.sleep(0.1)
        assert engine.stats(quick).evaluations == evaluations


def test_bad_event_and_action_declarations() -> None:
    class Component(Node):
        def go_home(self) -> bool:
            return True

    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        component = Component("component", context=context)
        with pytest.raises(TypeError, match="is a component action"):
            Event(component.go_home)
        component.destroy_node()
    finally:
        context.shutdown()
    with pytest.raises(TypeError, match="must return bool"):
        Event(_returns_int)
    with pytest.raises(TypeError, match="called without arguments"):
        Event(lambda x: True)
    with pytest.raises(ValueError, match="busy must be one of"):
        Event(A, busy="ignore")
    with pytest.raises(ValueError, match="check_rate applies to callable events only"):
        Event(A, check_rate=5)
    with pytest.raises(ValueError, match="keep_event_delay"):
        Event(A, keep_event_delay=-1)
    with pytest.raises(TypeError, match="must be a Condition, a Topic or a callable"):
        Event(42)
    with pytest.raises(TypeError, match="arguments do not match"):
        Action(lambda x: x, args=(1, 2))
    with pytest.raises(ValueError, match="timeout"):
        Action(lambda: None, timeout=0)
    with pytest.raises(TypeError, match="expected Action objects"):
        EventEngine().add(Event(A), [lambda: None])


def _returns_int() -> int:
    return 1


def test_event_json_round_trip() -> None:
    event = Event((A.msg.data > 1.0) & B, on_change=True, handle_once=True, keep_event_delay=0.5,
                  name="both", busy="queue")
    again = Event.from_json(event.to_json())
    assert (again.id, again.name, again.kind, again.on_change, again.handle_once, again.keep_event_delay,
            again.busy) == (event.id, "both", "condition", True, True, 0.5, "queue")
    assert again.condition == event.condition
    on_any = Event.from_json(Event(ARR, on_change=True).to_json())
    assert on_any.kind == "on_any" and on_any.topic == ARR
    with pytest.raises(TypeError, match="cannot be serialised"):
        Event(lambda: True).to_json()


async def test_shutdown_cancels_running_actions_and_abandons_hung_threads() -> None:
    running, cancelled = asyncio.Event(), asyncio.Event()
    in_thread = threading.Event()

    async def forever() -> None:
        running.set()
        try:
            await asyncio.sleep(60)
        finally:
            cancelled.set()

    def hung() -> None:
        in_thread.set()
        time.sleep(2)

    engine = EventEngine(shutdown_grace=1.0)
    engine.add(Event(A.msg.data > 1.0), [Action(forever)])
    engine.add(Event(B.msg.data > 1.0), [Action(hung)])
    async with engine:
        engine.feed("a", f(2))
        engine.feed("b", f(2))
        await asyncio.wait_for(running.wait(), 10)
        assert await asyncio.to_thread(in_thread.wait, 10)
        started = time.monotonic()
    assert cancelled.is_set()
    assert time.monotonic() - started < 1.0  # the hung thread was abandoned, not awaited


async def test_engine_on_a_node_subscribes_and_unsubscribes(ros, caplog) -> None:
    node = ros.create_node("owner", namespace="robot")
    event = Event(Topic("a", "Float32"))  # relative: resolves to /robot/a
    engine = EventEngine(node)
    engine.add(event, Recorder().action())
    pub = node.publisher("/robot/a", Float32, 10)
    async with engine:
        await matched(pub)
        waiter = asyncio.ensure_future(engine.wait_for(event, 10))
        await asyncio.sleep(0)
        pub.publish(f(1))
        assert (await waiter).trigger.receptions.keys() == {"/robot/a"}
    async with asyncio.timeout(10):
        while pub.get_subscription_count() > 0:
            await asyncio.sleep(0.01)
    with caplog.at_level(logging.ERROR):
        pub.publish(f(2))
    assert "raised" not in caplog.text


async def test_restart_waits_out_keep_event_delay() -> None:
    event = Event(A.msg.data > 1.0, busy="restart", keep_event_delay=0.2)
    engine = EventEngine()
    engine.add(event, Recorder().action(A.msg.data))
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        (first,) = await take_runs(runs, 1)
        engine.feed("a", f(3))  # during the delay: waits, as with "latest"
        engine.feed("a", f(4))
        (second,) = await take_runs(runs, 1)
    assert second.results == [4.0]
    assert second.outcomes[0].started - first.outcomes[0].ended >= 0.2
    assert (engine.stats(event).restarted, engine.stats(event).coalesced) == (0, 1)


async def test_engine_can_be_entered_again_and_stops_waiters_cleanly() -> None:
    from aiosugar import EngineStoppedError

    event = Event(A.msg.data > 1.0)
    engine = EventEngine()
    engine.add(event, Recorder().action())
    for _ in range(2):
        async with engine:
            runs = engine.runs()
            engine.feed("a", f(2))
            await take_runs(runs, 1)
            pending = asyncio.ensure_future(engine.wait_for(event, 10))
            await asyncio.sleep(0)
        with pytest.raises(EngineStoppedError, match="stopped"):
            await pending
    with pytest.raises(EngineStoppedError, match="not running"):
        await engine.wait_for(event, 1)


async def test_adding_actions_later_subscribes_their_argument_topics() -> None:
    event = Event(A.msg.data > 1.0)
    recorder = Recorder()
    engine = EventEngine()
    engine.add(event, recorder.action("first"))
    engine.add(event, recorder.action(B.msg.data))
    async with engine:
        runs = engine.runs()
        engine.feed("b", f(7))
        engine.feed("a", f(2))
        (run,) = await take_runs(runs, 1)
    assert run.ok and recorder.calls == ["first", 7.0]


async def test_actions_never_see_data_past_its_ttl() -> None:
    clock = Clock()
    short = Topic("a", "Float32", data_timeout=1.0)
    long_reader = Event(Topic("a", "Float32", data_timeout=10.0).msg.data > 100.0)
    either = Event(B.msg.data.is_in([1.0]) | (short.msg.data > 1.0))
    engine = EventEngine(clock=clock)
    engine.add(long_reader, Recorder().action())
    engine.add(either, Recorder().action())
    async with engine:
        runs = engine.runs()
        engine.feed("a", f(2))
        (first,) = await take_runs(runs, 1)
        clock.now += 5.0
        engine.feed("b", f(1))
        (second,) = await take_runs(runs, 1)
    assert "a" in first.data and "a" not in second.data


async def test_a_failing_start_is_raised_by_async_with(ros) -> None:
    node = ros.create_node("gone")
    engine = EventEngine(node)
    engine.add(Event(A), Recorder().action())
    node.destroy()
    with pytest.raises(Exception) as raised:
        async with asyncio.timeout(10):
            await engine.__aenter__()
    assert not isinstance(raised.value, TimeoutError), "start failure must be raised, not hang"
