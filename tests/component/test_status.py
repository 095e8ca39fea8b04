"""Health status: setters and sources, publication on change and as a heartbeat, /diagnostics,
events on a status topic."""

import asyncio

from aiosugar_interfaces.msg import ComponentStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, component_action
from aiosugar._component.status import Status


def test_setters_replace_the_state_and_clear_sources_on_recovery() -> None:
    changes: list[ComponentStatus] = []
    status = Status("planner", on_change=changes.append)
    assert status.is_healthy
    status.set_fail_system(["map_server"], ["/map"])
    assert (status.code, list(status.msg.src_components), list(status.msg.src_topics)) == \
        (ComponentStatus.STATUS_FAILURE_SYSTEM_LEVEL, ["map_server"], ["/map"])
    status.set_fail_algorithm(["astar"])
    assert list(status.msg.src_algorithms) == ["astar"] and list(status.msg.src_components) == []
    status.set_fail_component()  # this component
    assert list(status.msg.src_components) == ["planner"]
    status.set_failure("lost")
    assert (status.code, status.msg.msg) == (ComponentStatus.STATUS_GENERAL_FAILURE, "lost")
    status.set_healthy()
    status.set_healthy()  # no change, no publication
    assert status.is_healthy and not (status.msg.src_algorithms or status.msg.src_components)
    assert [c.status for c in changes] == [3, 1, 2, 4, 0]


class Flaky(BaseComponent):
    def __init__(self) -> None:
        super().__init__("flaky", config=ComponentConfig(status_rate=20.0, run_type="event"))

    @component_action
    def break_algorithm(self) -> None:
        self.health_status.set_fail_algorithm(["astar"])

    @component_action
    def recover(self) -> None:
        self.health_status.set_healthy()


async def test_status_is_published_on_change_as_a_heartbeat_and_on_diagnostics() -> None:
    flaky = Flaky()
    launcher = Launcher()
    launcher.add_pkg([flaky], multiprocessing=True)
    async with launcher:
        node = launcher.monitor.node
        statuses = node.subscribe("/flaky/status", ComponentStatus, 10)
        diagnostics = node.subscribe("/diagnostics", DiagnosticArray, 10)
        async with asyncio.timeout(10):
            beats = [await anext(statuses) for _ in range(3)]  # nothing changes: the heartbeat
            assert all(beat.status == ComponentStatus.STATUS_HEALTHY for beat in beats)
            await launcher.execute(Action(flaky.break_algorithm))
            async for status in statuses:
                if status.status == ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL:
                    break
            assert list(status.src_algorithms) == ["astar"]
            async for array in diagnostics:
                (entry,) = array.status
                if entry.level == DiagnosticStatus.WARN:
                    break
            values = {kv.key: kv.value for kv in entry.values}
            assert entry.name == "/flaky" and values["src_algorithms"] == "astar"
            await launcher.execute(Action(flaky.recover))
            async for status in statuses:
                if status.status == ComponentStatus.STATUS_HEALTHY:
                    break
            assert list(status.src_algorithms) == []


async def test_an_event_on_a_status_topic_fires() -> None:
    flaky = Flaky()
    status = Topic("flaky/status", "ComponentStatus")
    failing = Event(status.msg.status == ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL, handle_once=True,
                    name="flaky failing")
    seen: list[list[str]] = []

    async def note(algorithms: list[str]) -> None:
        seen.append(list(algorithms))

    launcher = Launcher()
    launcher.add_pkg([flaky], multiprocessing=True,
                     events_actions={failing: Action(note, args=(status.msg.src_algorithms,))})
    async with launcher:
        waiter = asyncio.ensure_future(launcher.wait_for(failing, 20))
        await launcher.execute(Action(flaky.break_algorithm))
        await waiter
    assert seen == [["astar"]]
