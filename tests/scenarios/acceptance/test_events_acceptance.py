"""Sugarcoat's event test scenarios, end to end: a publisher process, the engine on a bridge node."""

import asyncio

from aiosugar_interfaces.msg import ActionTrace, ComponentStatus

from aiosugar import Action, Bridge, Event, EventEngine, Topic

STATUS = Topic("publisher_component/status", "ComponentStatus")
ARRAY = Topic("float_array", "Float64MultiArray")
FLAG = Topic("bool_topic", "Bool")
LEVEL = Topic("float_test", "Float32")

SIMPLE = {
    "on_any_status": Event(STATUS),
    "status_healthy": Event(STATUS.msg.status == ComponentStatus.STATUS_HEALTHY),
    "status_not_algorithm_failure": Event(
        STATUS.msg.status != ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL),
    "status_greater": Event(STATUS.msg.status > -1),
    "status_less": Event(STATUS.msg.status < ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL),
    "contains_any": Event(ARRAY.msg.data.contains_any([1.0, 10.0])),
    "contains_all": Event(ARRAY.msg.data.contains_all([1, 2, 3])),
    "on_any_on_change": Event(ARRAY, on_change=True),
    "equals_on_change": Event(ARRAY.msg.data == [30.0, 40.0], on_change=True),
}
COMPOSED = {
    "presence_and_equals": Event(STATUS & (ARRAY.msg.data == [1.0, 2.0, 3.0, 4.0])),
    "true_or_contains_all": Event(FLAG.msg.data.is_true() | ARRAY.msg.data.contains_all([2.0, 3.0])),
    "not_false": Event(~FLAG.msg.data.is_false()),
}


async def test_simple_and_composed_events_fire_from_another_process(ros: Bridge, peer) -> None:
    node = ros.create_node("monitor")
    engine = EventEngine(node)
    def recorder(name: str):
        async def record() -> str:
            return name
        return record

    events = {**SIMPLE, **COMPOSED}
    for name, event in events.items():
        engine.add(event, Action(recorder(name), name=name))
    async with engine:
        waits = [asyncio.ensure_future(engine.wait_for(event, timeout=20)) for event in events.values()]
        peer("sugarcoat_publisher.py")
        runs = await asyncio.gather(*waits)
    assert [run.results[0] for run in runs] == list(events)
    assert engine.stats(SIMPLE["equals_on_change"]).triggers <= engine.stats(SIMPLE["contains_any"]).triggers


async def test_dynamic_argument_and_action_trace(ros: Bridge, peer) -> None:
    node = ros.create_node("component_a")
    traces = node.subscribe("/component_a/action_trace", ActionTrace, 100)
    engine = EventEngine(node)
    event = Event(LEVEL, name="level_seen", handle_once=True)

    def check_level(value: float) -> bool:
        return value == 45.0

    engine.add(event, Action(check_level, args=(LEVEL.msg.data,)))
    async with engine:
        waiter = asyncio.ensure_future(engine.wait_for(event, timeout=20))
        peer("sugarcoat_publisher.py")
        run = await waiter
        trace = await asyncio.wait_for(anext(traces), 10)
    assert run.results == [True]
    assert (trace.event, trace.owner, trace.success, trace.result_json) == (
        "level_seen", "/component_a", True, "true")
    assert trace.action.endswith("check_level") and trace.trigger_id.startswith("/float_test#")


async def test_trace_can_be_turned_off(ros: Bridge) -> None:
    def publishers(node) -> dict:
        return dict(node.rcl.get_publisher_names_and_types_by_node(node.name, "/"))

    quiet, loud = ros.create_node("quiet"), ros.create_node("loud")
    async with EventEngine(quiet, trace=False), EventEngine(loud):
        assert "/quiet/action_trace" not in publishers(quiet)
        assert "/loud/action_trace" in publishers(loud)
